//! The OpenXR-tracked fingertip devices (`xr-hands`, `xr-controllers`): samples from the XR
//! frame thread become eq 1's u in the world frame without steps at the loop rate, tracking
//! loss holds the pose with feedback off, and contact force becomes controller vibration.

use glam::{DQuat, DVec3};
use graspxr::device::HapticDevice;
use graspxr::device::xr::{
    XrClock, XrFeed, XrFingertipDevice, XrGeometry, XrHand, XrSample, XrSource, XrVibration,
};
use graspxr::math::Pose;

fn stepped() -> XrGeometry {
    XrGeometry {
        clock: XrClock::Stepped { start_s: 0.0 },
        ..XrGeometry::default()
    }
}

fn stage_to_world() -> Pose {
    Pose::new(
        DQuat::from_axis_angle(DVec3::new(0.2, 1.0, 0.1).normalize(), 0.6),
        DVec3::new(0.1, -0.8, 0.35),
    )
}

fn hand_sample(t: f64, thumb: DVec3, index: DVec3) -> XrSample {
    XrSample {
        time_s: t,
        tracked: true,
        thumb_tip: Pose::from_translation(thumb),
        index_tip: Pose::new(DQuat::from_rotation_x(-0.5), index),
        grip: Pose::IDENTITY,
        trigger: 0.0,
    }
}

fn controller_sample(t: f64, grip: Pose, trigger: f32) -> XrSample {
    XrSample {
        time_s: t,
        tracked: true,
        thumb_tip: Pose::IDENTITY,
        index_tip: Pose::IDENTITY,
        grip,
        trigger,
    }
}

/// Reads `n` loop ticks of `dt`.
fn run(dev: &mut XrFingertipDevice, n: usize, dt: f64) -> graspxr::grasp::grasper::FingertipInput {
    let mut u = dev.read(dt).unwrap();
    for _ in 1..n {
        u = dev.read(dt).unwrap();
    }
    u
}

#[test]
fn stage_to_world_is_applied_exactly() {
    let w = stage_to_world();
    let (mut dev, mut feed) = XrFingertipDevice::new(XrSource::Hands, w, stepped());
    assert_eq!(dev.name(), "xr-hands");
    let (a, b) = (DVec3::new(0.02, 1.1, -0.3), DVec3::new(-0.03, 1.12, -0.32));
    assert!(feed.publish(hand_sample(0.0, a, b)));
    let u = dev.read(1e-3).unwrap();
    // The first tracked sample is taken as is (nothing to follow from yet).
    assert!(
        (u.thumb - w.transform_point(a)).length() < 1e-12,
        "{}",
        u.thumb
    );
    assert!((u.index - w.transform_point(b)).length() < 1e-12);
    let dir = u.index_dir.unwrap();
    let want = w.transform_vector(DQuat::from_rotation_x(-0.5) * DVec3::NEG_Z);
    assert!((dir - want).length() < 1e-12, "{dir} vs {want}");
    // A steady sample stays exact.
    feed.publish(hand_sample(0.1, a, b));
    let u = run(&mut dev, 100, 1e-3);
    assert!((u.thumb - w.transform_point(a)).length() < 1e-12);
}

#[test]
fn controller_trigger_closes_the_aperture_from_10_cm_to_zero() {
    let grip = Pose::new(DQuat::from_rotation_y(0.8), DVec3::new(0.2, 1.0, -0.4));
    let g = stepped();
    let (mut dev, mut feed) = XrFingertipDevice::new(
        XrSource::Controllers { hand: XrHand::Left },
        Pose::IDENTITY,
        g,
    );
    assert_eq!(dev.name(), "xr-controllers");
    let mut t = 0.001;
    for (trigger, aperture) in [(0.0f32, 0.10), (0.5, 0.05), (1.0, 0.0)] {
        // A fresh sample every 10 ms (a steady 100 Hz stream), 200 ms in all.
        let mut u = dev.read(1e-3).unwrap();
        for _ in 0..20 {
            feed.publish(controller_sample(t, grip, trigger));
            u = run(&mut dev, 10, 1e-3);
            t += 0.01;
        }
        let r = (u.thumb - u.index).length();
        assert!(
            (r - aperture).abs() < 1e-6,
            "trigger {trigger}: aperture {r}"
        );
        // Centre: grip plus the forward offset along the grip's −Z; axis: the grip's X.
        let forward = grip.rotation * DVec3::NEG_Z;
        let centre = grip.translation + forward * g.grip_forward_m;
        assert!(((u.thumb + u.index) * 0.5 - centre).length() < 1e-6);
        if aperture > 0.0 {
            let axis = (u.index - u.thumb).normalize();
            assert!((axis - grip.rotation * DVec3::X).length() < 1e-6, "{axis}");
        }
        assert!((u.index_dir.unwrap() - forward).length() < 1e-9);
    }
}

#[test]
fn a_60_hz_stream_read_at_1_khz_has_no_jumps() {
    let (mut dev, mut feed) = XrFingertipDevice::new(XrSource::Hands, Pose::IDENTITY, stepped());
    // The hand sweeps 20 cm back and forth at up to 0.5 m/s (a brisk reach).
    let speed = 0.5;
    let amp = 0.1;
    let w = speed / amp;
    let pos = |t: f64| DVec3::new(amp * (w * t).sin(), 1.0, -0.3);
    let dt = 1e-3;
    let frame = 1.0 / 60.0;
    let mut next_frame = 0.0;
    let mut t = 0.0;
    let mut prev: Option<DVec3> = None;
    let mut worst = 0.0f64;
    let mut worst_lag = 0.0f64;
    for _ in 0..3000 {
        if t >= next_frame {
            let p = pos(next_frame);
            feed.publish(hand_sample(next_frame, p, p + DVec3::X * 0.05));
            next_frame += frame;
        }
        t += dt;
        let u = dev.read(dt).unwrap();
        if let Some(p) = prev {
            worst = worst.max((u.thumb - p).length());
        }
        if t > 0.5 {
            worst_lag = worst_lag.max((u.thumb - pos(t)).length());
        }
        prev = Some(u.thumb);
    }
    // The hand moves at most 0.5 mm per ms; the staircase of 60 Hz samples has 8.3 mm steps.
    // The follower keeps every per-tick move within 1.6× the hand's own (numbers printed).
    let per_ms = speed * dt;
    println!(
        "largest move per 1 ms tick {:.3} mm (hand: {:.3} mm), worst lag {:.1} mm",
        worst * 1e3,
        per_ms * 1e3,
        worst_lag * 1e3
    );
    assert!(worst <= 1.6 * per_ms, "{worst}");
    assert!(worst_lag < 0.025, "{worst_lag}");
}

fn settled_hands(w: Pose) -> (XrFingertipDevice, XrFeed, DVec3, DVec3) {
    let (mut dev, mut feed) = XrFingertipDevice::new(XrSource::Hands, w, stepped());
    let (a, b) = (DVec3::new(0.0, 1.0, -0.3), DVec3::new(0.06, 1.0, -0.3));
    feed.publish(hand_sample(0.0, a, b));
    run(&mut dev, 10, 1e-3);
    (dev, feed, a, b)
}

#[test]
fn tracking_loss_holds_the_pose_with_forces_off_until_tracked_again() {
    let (mut dev, mut feed, a, b) = settled_hands(Pose::IDENTITY);
    let push = [DVec3::new(2.0, 0.0, 0.0), DVec3::ZERO];
    dev.write_forces(push).unwrap();
    assert!(dev.feedback_on());
    assert_eq!(
        feed.vibration()[1],
        XrVibration {
            amplitude: 0.5,
            stop: false
        }
    );
    assert_eq!(feed.vibration()[0], XrVibration::STOP);
    // Lost: the runtime says untracked (and gives garbage poses, which are ignored).
    let mut lost = XrSample::untracked(0.011);
    lost.thumb_tip.translation = DVec3::NAN;
    assert!(feed.publish(lost));
    let u = run(&mut dev, 50, 1e-3);
    assert!(dev.tracking_lost() && !dev.feedback_on());
    assert!((u.thumb - a).length() < 1e-9 && (u.index - b).length() < 1e-9);
    dev.write_forces(push).unwrap();
    assert_eq!(feed.vibration(), [XrVibration::STOP; 2]);
    // Back, at the same spot: feedback returns at once.
    feed.publish(hand_sample(0.062, a, b));
    run(&mut dev, 5, 1e-3);
    assert!(dev.feedback_on());
    dev.write_forces(push).unwrap();
    assert!(!feed.vibration()[1].stop);
    // Back 10 cm away: the follower glides over (no jump) and feedback waits until it is there.
    let away = DVec3::new(0.1, 0.0, 0.0);
    feed.publish(XrSample::untracked(0.07));
    run(&mut dev, 10, 1e-3);
    feed.publish(hand_sample(0.08, a + away, b + away));
    let u = dev.read(1e-3).unwrap();
    assert!((u.thumb - a).length() < 0.002, "jumped to {}", u.thumb);
    assert!(!dev.feedback_on());
    let u = run(&mut dev, 100, 1e-3);
    assert!(dev.feedback_on() && (u.thumb - (a + away)).length() < 0.005);
}

#[test]
fn stale_samples_count_as_loss() {
    let (mut dev, mut feed, a, _) = settled_hands(Pose::IDENTITY);
    assert!(dev.feedback_on());
    // No new sample: 140 ms later still fine, past 150 ms lost.
    run(&mut dev, 130, 1e-3);
    assert!(dev.feedback_on());
    let u = run(&mut dev, 20, 1e-3);
    assert!(dev.tracking_lost() && !dev.feedback_on());
    assert!((u.thumb - a).length() < 1e-9);
    dev.write_forces([DVec3::X * 3.0; 2]).unwrap();
    assert_eq!(feed.vibration(), [XrVibration::STOP; 2]);
    // An old sample arriving late is still stale.
    feed.publish(hand_sample(0.0, a, a + DVec3::X * 0.06));
    run(&mut dev, 1, 1e-3);
    assert!(dev.tracking_lost());
}

#[test]
fn vibration_is_proportional_to_force_and_off_without_force() {
    let (mut dev, mut feed) = XrFingertipDevice::new(
        XrSource::Controllers { hand: XrHand::Left },
        Pose::IDENTITY,
        stepped(),
    );
    feed.publish(controller_sample(
        0.0,
        Pose::from_translation(DVec3::Y),
        0.3,
    ));
    run(&mut dev, 5, 1e-3);
    for (f, amp) in [
        (0.0, None),
        (0.01, None),
        (1.0, Some(0.25)),
        (3.0, Some(0.75)),
        (9.0, Some(1.0)),
    ] {
        // The larger of the two fingertip forces drives the held controller.
        dev.write_forces([DVec3::new(0.0, f, 0.0), DVec3::new(0.0, 0.0, 0.5 * f)])
            .unwrap();
        let v = feed.vibration();
        assert_eq!(v[1], XrVibration::STOP, "the other controller stays still");
        match amp {
            None => assert_eq!(v[0], XrVibration::STOP, "{f} N"),
            Some(a) => {
                assert!(
                    !v[0].stop && (v[0].amplitude - a).abs() < 1e-6,
                    "{f} N: {:?}",
                    v[0]
                );
            }
        }
    }
    dev.zero_forces();
    assert_eq!(feed.vibration(), [XrVibration::STOP; 2]);
    // A loop that stops writing: after STALL_FRAMES XR frames the feed stops the controllers.
    dev.write_forces([DVec3::Y * 2.0; 2]).unwrap();
    assert!(!feed.vibration()[0].stop);
    for _ in 0..XrFeed::STALL_FRAMES {
        feed.vibration();
    }
    assert_eq!(feed.vibration(), [XrVibration::STOP; 2]);
    // Dropping the device stops them too.
    dev.write_forces([DVec3::Y * 2.0; 2]).unwrap();
    drop(dev);
    assert_eq!(feed.vibration(), [XrVibration::STOP; 2]);
}

#[test]
fn non_finite_samples_are_rejected_by_the_feed() {
    let (mut dev, mut feed, a, b) = settled_hands(Pose::IDENTITY);
    let mut bad = hand_sample(0.011, DVec3::new(f64::NAN, 0.0, 0.0), b);
    assert!(!feed.publish(bad));
    bad = hand_sample(0.011, a, b);
    bad.index_tip.rotation = DQuat::from_xyzw(0.0, 0.0, 0.0, 0.5);
    assert!(!feed.publish(bad));
    assert!(!feed.publish(hand_sample(f64::INFINITY, a, b)));
    let mut c = controller_sample(0.011, Pose::IDENTITY, f32::NAN);
    assert!(!feed.publish(c));
    c.trigger = 0.5;
    c.grip.translation = DVec3::INFINITY;
    assert!(!feed.publish(c));
    assert_eq!(feed.rejected(), 5);
    let u = run(&mut dev, 20, 1e-3);
    assert!(u.thumb.is_finite() && (u.thumb - a).length() < 1e-9);
}

#[test]
fn read_and_write_forces_do_not_allocate_after_warm_up() {
    let (mut dev, mut feed) = XrFingertipDevice::new(XrSource::Hands, stage_to_world(), stepped());
    let mut t = 0.0;
    for i in 0..100 {
        let p = DVec3::new(0.001 * i as f64, 1.0, -0.3);
        feed.publish(hand_sample(t, p, p + DVec3::X * 0.05));
        dev.read(1e-3).unwrap();
        dev.write_forces([DVec3::X; 2]).unwrap();
        t += 1e-3;
    }
    let info = allocation_counter::measure(|| {
        for i in 0..2000 {
            if i % 16 == 0 {
                let p = DVec3::new(0.001 * i as f64, 1.0, -0.3);
                feed.publish(hand_sample(t, p, p + DVec3::X * 0.05));
            }
            if i == 1000 {
                feed.publish(XrSample::untracked(t));
            }
            let u = dev.read(1e-3).unwrap();
            std::hint::black_box(u);
            dev.write_forces([DVec3::X * (i % 7) as f64; 2]).unwrap();
            std::hint::black_box(feed.vibration());
            t += 1e-3;
        }
        dev.zero_forces();
    });
    assert_eq!(info.count_total, 0, "{info:?}");
}
