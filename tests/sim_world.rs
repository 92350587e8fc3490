//! Physics sanity of `sim::World`: resting contact, lifting force, torque from an
//! off-centre force, ignored loads, contact force on the tap platform; plus the step cost
//! and allocation count the RT tick will pay (printed with `--nocapture`).

use glam::DVec3;
use graspxr::math::Pose;
use graspxr::sim::{GROUND_INDEX, Scene, World};
use std::path::Path;
use std::time::Instant;

const DT: f64 = 1e-3;
const HALF: f64 = 0.025;

fn one_block(mass_kg: f64, y: f64, gravity: &str) -> (World, usize) {
    let text = format!(
        r#"name = "t"
hands = ["pinch"]
gravity = {gravity}
[[object]]
name = "block"
mass_kg = {mass_kg}
position = [0.0, {y}, 0.0]
shape = {{ type = "box", half_extents = [{HALF}, {HALF}, {HALF}] }}
[task]
kind = "lift"
targets = ["block"]
"#
    );
    let scene = Scene::from_toml(&text, Path::new("test.toml")).unwrap();
    let world = World::new(&scene).unwrap();
    let i = world.index_of("block").unwrap();
    (world, i)
}

fn run(world: &mut World, seconds: f64, mut each: impl FnMut(&mut World)) {
    for _ in 0..(seconds / DT).round() as usize {
        each(world);
        world.step(DT);
    }
}

#[test]
fn block_dropped_from_10_cm_rests_on_the_ground_within_1_s() {
    let (mut w, i) = one_block(0.1, HALF + 0.1, "[0, -9.81, 0]");
    run(&mut w, 1.0, |_| {});
    let bottom = w.pose(i).translation.y - HALF;
    assert!(bottom.abs() < 1e-3, "bottom at {bottom} m");
    let (v, omega) = w.velocity(i);
    assert!(v.length() < 1e-2 && omega.length() < 1e-1, "{v} {omega}");
}

#[test]
fn weight_plus_one_newton_lifts_as_newton_says() {
    let m = 0.3;
    let (mut w, i) = one_block(m, HALF, "[0, -9.81, 0]");
    run(&mut w, 0.1, |_| {});
    let y0 = w.pose(i).translation.y;
    let t = 0.5;
    run(&mut w, t, |w| {
        let c = w.center_of_mass(i);
        w.apply_load(i, DVec3::new(0.0, m * 9.81 + 1.0, 0.0), DVec3::ZERO, c);
    });
    let rise = w.pose(i).translation.y - y0;
    let expected = 0.5 * (1.0 / m) * t * t;
    assert!(
        (rise - expected).abs() < 0.2 * expected,
        "rose {rise} m, expected {expected} m"
    );
}

#[test]
fn off_centre_force_turns_the_block_the_right_way() {
    let (mut w, i) = one_block(0.1, 0.5, "[0, 0, 0]");
    let c = w.center_of_mass(i);
    // +Y force on the +X face: torque (x, 0, 0) × (0, F, 0) = +Z.
    w.apply_load(i, DVec3::Y, DVec3::ZERO, c + DVec3::new(HALF, 0.0, 0.0));
    w.step(DT);
    let (v, omega) = w.velocity(i);
    assert!(omega.z > 0.0, "{omega}");
    assert!(omega.x.abs() < 1e-9 && omega.y.abs() < 1e-9, "{omega}");
    assert!(v.y > 0.0);
    // A free torque alone spins without moving the centre.
    let (mut w, i) = one_block(0.1, 0.5, "[0, 0, 0]");
    w.apply_load(i, DVec3::ZERO, DVec3::new(0.0, -1e-3, 0.0), DVec3::ZERO);
    w.step(DT);
    let (v, omega) = w.velocity(i);
    assert!(omega.y < 0.0 && v.length() < 1e-12, "{v} {omega}");
}

#[test]
fn loads_last_one_step() {
    let (mut w, i) = one_block(0.1, 0.5, "[0, 0, 0]");
    let c = w.center_of_mass(i);
    w.apply_load(i, DVec3::X, DVec3::ZERO, c);
    w.step(DT);
    let v1 = w.velocity(i).0;
    run(&mut w, 0.01, |_| {});
    let v2 = w.velocity(i).0;
    assert!((v1.x - DT / 0.1).abs() < 1e-9, "{v1}");
    assert!((v2 - v1).length() < 1e-12, "{v1} then {v2}");
}

#[test]
fn loads_on_fixed_bodies_and_non_finite_loads_are_ignored() {
    let (mut w, i) = one_block(0.1, 0.5, "[0, 0, 0]");
    let ground = w.pose(GROUND_INDEX);
    for bad in [f64::NAN, f64::INFINITY] {
        let v = DVec3::new(bad, 0.0, 0.0);
        w.apply_load(i, v, DVec3::ZERO, DVec3::ZERO);
        w.apply_load(i, DVec3::Y, v, DVec3::ZERO);
        w.apply_load(i, DVec3::Y, DVec3::ZERO, v);
    }
    w.apply_load(GROUND_INDEX, DVec3::Y * 100.0, DVec3::X, DVec3::ZERO);
    w.apply_load(99, DVec3::Y, DVec3::ZERO, DVec3::ZERO);
    w.step(DT);
    let (v, omega) = w.velocity(i);
    assert_eq!((v, omega), (DVec3::ZERO, DVec3::ZERO));
    assert!(w.pose(i).translation.is_finite());
    assert_eq!(w.pose(GROUND_INDEX), ground);
    assert_eq!(w.velocity(GROUND_INDEX), (DVec3::ZERO, DVec3::ZERO));
    // Bad steps and indices do nothing.
    w.step(f64::NAN);
    w.step(-1.0);
    assert_eq!(w.pose(99), Pose::IDENTITY);
}

#[test]
fn block_resting_on_the_tap_platform_weighs_m_g_on_it() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/tap.toml");
    let mut w = World::new(&Scene::load(&path).unwrap()).unwrap();
    let platform = w.index_of("platform").unwrap();
    for (name, m, half) in [("block-100g", 0.1, 0.025), ("block-300g", 0.3, 0.03)] {
        let b = w.index_of(name).unwrap();
        w.reset();
        let top = w.pose(platform).translation.y + 0.03;
        w.set_pose(
            b,
            Pose::from_translation(DVec3::new(0.1, top + half + 0.002, 0.0)),
        );
        run(&mut w, 0.5, |_| {});
        let f = w.contact_force_between(b, platform);
        let mg = m * 9.81;
        assert!(
            (f - mg).abs() < 0.05 * mg,
            "{name}: {f} N on the platform, m·g = {mg} N"
        );
        assert_eq!(w.contact_force_between(b, GROUND_INDEX), 0.0);
        assert!(w.contact_force_between(platform, b) == f);
    }
}

#[test]
fn reset_restores_the_scene() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/lift-block.toml");
    let mut w = World::new(&Scene::load(&path).unwrap()).unwrap();
    let start: Vec<Pose> = (0..w.objects().len()).map(|i| w.pose(i)).collect();
    run(&mut w, 0.05, |w| {
        w.apply_load(
            1,
            DVec3::new(5.0, 5.0, 0.0),
            DVec3::ZERO,
            DVec3::new(0.0, 0.05, 0.0),
        )
    });
    assert_ne!(w.pose(1), start[1]);
    w.reset();
    for (i, p) in start.iter().enumerate() {
        assert_eq!(w.pose(i), *p);
        assert_eq!(w.velocity(i), (DVec3::ZERO, DVec3::ZERO));
    }
}

/// What the haptic tick pays per physics step on the lift scene (both blocks held up by
/// fingertip-like loads, so contacts and forces are live). Prints the numbers.
#[test]
fn lift_scene_step_cost_and_allocations() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/lift-block.toml");
    let mut w = World::new(&Scene::load(&path).unwrap()).unwrap();
    let load = |w: &mut World| {
        for i in 1..w.objects().len() {
            let c = w.center_of_mass(i);
            w.apply_load(
                i,
                DVec3::new(0.0, 0.5, 0.0),
                DVec3::ZERO,
                c + DVec3::X * 0.01,
            );
        }
    };
    run(&mut w, 0.3, load); // warm-up: contacts found, caches sized
    let mut times = Vec::with_capacity(1000);
    let mut allocs = Vec::with_capacity(1000);
    for _ in 0..1000 {
        load(&mut w);
        let t = Instant::now();
        let n = allocation_counter::measure(|| w.step(DT)).count_total;
        times.push(t.elapsed().as_secs_f64() * 1e6);
        allocs.push(n);
    }
    times.sort_by(f64::total_cmp);
    allocs.sort_unstable();
    println!(
        "lift-block step: median {:.1} µs, p99 {:.1} µs; allocations per step: median {}, max {}",
        times[500], times[990], allocs[500], allocs[999]
    );
    // The calls the tick makes besides `step` never allocate.
    let n = allocation_counter::measure(|| {
        let mut acc = 0.0;
        for i in 0..w.objects().len() {
            acc += w.pose(i).translation.y + w.velocity(i).0.y + w.center_of_mass(i).y;
            acc += w.contact_force_between(i, GROUND_INDEX);
            w.apply_load(i, DVec3::Y, DVec3::X, DVec3::ZERO);
        }
        std::hint::black_box(acc);
    })
    .count_total;
    assert_eq!(n, 0);
}

/// Scenes are authored at rest: left alone for 1 s, nothing falls over or drifts (the
/// hammer may settle by a few millimetres onto its handle).
#[test]
fn shipped_scenes_stay_put_when_left_alone() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes");
    for file in [
        "lift-block",
        "scratch",
        "tap",
        "hourglass",
        "chess-pawn",
        "hammer",
    ] {
        let scene = Scene::load(&dir.join(format!("{file}.toml"))).unwrap();
        let mut w = World::new(&scene).unwrap();
        let start: Vec<Pose> = (0..w.objects().len()).map(|i| w.pose(i)).collect();
        run(&mut w, 1.0, |_| {});
        for (i, p) in start.iter().enumerate() {
            let q = w.pose(i);
            let moved = (q.translation - p.translation).length();
            let turned = q.rotation.angle_between(p.rotation);
            let name = &w.objects()[i].name;
            println!(
                "{file}: {name} moved {:.2} mm, turned {:.2}°",
                moved * 1e3,
                turned.to_degrees()
            );
            assert!(
                moved < 5e-3 && turned < 0.1,
                "{file}: {name} moved {moved} m, turned {turned} rad"
            );
            assert!(
                w.velocity(i).0.length() < 1e-2,
                "{file}: {name} still moving"
            );
        }
    }
}
