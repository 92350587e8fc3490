//! The device → stage fit over recorded point pairs (Kabsch, with the checks that make a
//! bad point set an error instead of a wrong transform).

use glam::DVec3;

use super::file::{Calibration, PairRecord, rfc3339_now};
use super::{CalibrateError, MIN_PAIRS, MIN_SPAN_M, PointPair};
use crate::math::rigid_fit;

/// RMS spread of the centred points along their second principal direction, metres: ~0 when
/// they are collinear or coincident (the rotation about their line is then undetermined).
fn second_span(points: &[DVec3]) -> f64 {
    let n = points.len().max(1) as f64;
    let c = points.iter().copied().sum::<DVec3>() / n;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    for p in points {
        let d = *p - c;
        let v = nalgebra::Vector3::new(d.x, d.y, d.z);
        m += v * v.transpose();
    }
    let mut ev: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    (ev[1].max(0.0) / n).sqrt()
}

/// Fits device → stage to `pairs` for `device`. Refuses fewer than [`MIN_PAIRS`] pairs,
/// non-finite points, and point sets whose second principal span (2 × RMS spread across
/// their main line) is under [`MIN_SPAN_M`]. Residuals are reported per pair, RMS and max.
pub fn solve(pairs: &[PointPair], device: &str) -> Result<Calibration, CalibrateError> {
    if pairs.len() < MIN_PAIRS {
        return Err(CalibrateError::TooFewPairs { got: pairs.len() });
    }
    if let Some(i) = pairs
        .iter()
        .position(|p| !(p.device.is_finite() && p.tracked.is_finite()))
    {
        return Err(CalibrateError::NonFinite { index: i + 1 });
    }
    let from: Vec<DVec3> = pairs.iter().map(|p| p.device).collect();
    let to: Vec<DVec3> = pairs.iter().map(|p| p.tracked).collect();
    let span = 2.0 * second_span(&from).min(second_span(&to));
    if span < MIN_SPAN_M {
        return Err(CalibrateError::Degenerate {
            span_mm: span * 1e3,
        });
    }
    let (pose, rms) = rigid_fit(&from, &to).ok_or(CalibrateError::Degenerate {
        span_mm: span * 1e3,
    })?;
    let records: Vec<PairRecord> = pairs
        .iter()
        .map(|p| PairRecord {
            device_m: p.device.to_array(),
            tracked_m: p.tracked.to_array(),
            residual_mm: (pose.transform_point(p.device) - p.tracked).length() * 1e3,
        })
        .collect();
    let max_mm = records.iter().map(|r| r.residual_mm).fold(0.0, f64::max);
    Ok(Calibration {
        version: Calibration::VERSION,
        device: device.to_string(),
        device_kind: None,
        arms: Vec::new(),
        device_to_stage: pose.into(),
        rms_mm: rms * 1e3,
        max_mm,
        pairs: records,
        created: rfc3339_now(),
    })
}
