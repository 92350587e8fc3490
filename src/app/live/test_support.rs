//! Synthetic records and shapes for the parts' unit tests (no loop, no scene).

use crate::grasp::pipeline::PipelineOutput;
use crate::grasp::proxy::ProxyContact;
use crate::grasp::{FingerShape, HandShape};
use crate::math::Pose;
use crate::record::{MAX_OBJECTS, TickRecord};
use glam::DVec3;

/// A tripod prior: three fingers around the grasp axis.
pub fn prior() -> HandShape {
    let f = |phi: f64| FingerShape {
        sigma: 0.5,
        rho: 0.01,
        phi,
        z: 0.0,
    };
    HandShape::from_fingers(&[f(0.0), f(2.1), f(-2.1)]).expect("3 fingers")
}

/// Tick `tick` of a loop with two objects and the hand open in the air.
pub fn record(tick: u64) -> TickRecord {
    TickRecord {
        tick,
        time_s: tick as f64 * 1e-3,
        phase: 0,
        input: crate::grasp::grasper::FingertipInput {
            thumb: DVec3::X,
            index: DVec3::Y,
            index_dir: None,
        },
        output: PipelineOutput::empty(prior()),
        applied_forces: [DVec3::ZERO; 2],
        object_count: 2,
        objects: [Pose::IDENTITY; MAX_OBJECTS],
    }
}

/// Every finger touching `object`, the compliant tips 2–3 cm off the grasp axis.
pub fn contact_record(object: usize) -> TickRecord {
    let mut r = record(100);
    let out = &mut r.output;
    for (i, phi) in [0.1f64, 2.0, -2.2].into_iter().enumerate() {
        let rho = 0.02 + 0.005 * i as f64;
        out.compliant[i] = Pose::from_translation(DVec3::new(
            rho * phi.cos(),
            rho * phi.sin(),
            0.003 * i as f64,
        ));
        out.contacts[i] = Some(ProxyContact {
            object,
            normal: DVec3::X,
            point: out.compliant[i].translation,
            depth: 0.0,
            sliding: false,
            twisting: false,
        });
    }
    r.objects[object] = Pose::from_translation(DVec3::new(0.0, 0.0, -0.01));
    r
}
