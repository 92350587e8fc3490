//! Every shipped scene loads and builds a world as declared; bad files give one-line,
//! located errors (file name, and `:line:col` for syntax and schema errors).

use glam::DVec3;
use graspxr::grasp::shape::Morphology;
use graspxr::sim::{BodyKind, GROUND_INDEX, GROUND_NAME, Scene, SceneError, TaskKind, World};
use std::path::{Path, PathBuf};

fn scene_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenes")
        .join(name)
}

/// (file, default hand, task, [(object, mass_kg or None for fixed)]) without the ground.
#[allow(clippy::type_complexity)]
const SHIPPED: &[(&str, Morphology, TaskKind, &[(&str, Option<f64>)])] = &[
    (
        "lift-block.toml",
        Morphology::Human,
        TaskKind::Lift,
        &[("block-100g", Some(0.1)), ("block-300g", Some(0.3))],
    ),
    (
        "scratch.toml",
        Morphology::Finger,
        TaskKind::Scratch,
        &[("slab", None)],
    ),
    (
        "tap.toml",
        Morphology::Human,
        TaskKind::Tap,
        &[
            ("block-100g", Some(0.1)),
            ("block-300g", Some(0.3)),
            ("platform", None),
        ],
    ),
    (
        "hourglass.toml",
        Morphology::Human,
        TaskKind::Lift,
        &[("hourglass", Some(0.08))],
    ),
    (
        "chess-pawn.toml",
        Morphology::Human,
        TaskKind::Lift,
        &[("pawn", Some(0.05))],
    ),
    (
        "hammer.toml",
        Morphology::Tripod,
        TaskKind::Lift,
        &[("hammer", Some(0.35))],
    ),
];

#[test]
fn every_shipped_scene_loads_and_builds_a_world_as_declared() {
    let mut listed: Vec<String> = std::fs::read_dir(scene_path(""))
        .unwrap()
        .filter_map(|e| e.ok()?.file_name().into_string().ok())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    listed.sort();
    let mut expected: Vec<String> = SHIPPED.iter().map(|s| s.0.to_owned()).collect();
    expected.sort();
    assert_eq!(listed, expected, "every shipped scene is checked here");

    for &(file, hand, task, objects) in SHIPPED {
        let scene = Scene::load(&scene_path(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(scene.default_hand(), hand, "{file}");
        assert_eq!(scene.task.kind, task, "{file}");
        let world = World::new(&scene).unwrap_or_else(|e| panic!("{e}"));
        let got = world.objects();
        assert_eq!(got.len(), objects.len() + 1, "{file}: objects + ground");
        assert_eq!(got[GROUND_INDEX].name, GROUND_NAME);
        for (i, &(name, mass)) in objects.iter().enumerate() {
            let o = &got[i + 1];
            assert_eq!(o.name, name, "{file}");
            assert_eq!(world.index_of(name), Some(i + 1));
            match mass {
                Some(m) => {
                    assert_eq!(o.body, BodyKind::Dynamic, "{file}: {name}");
                    assert_eq!(o.mass_kg, m, "{file}: {name}");
                    let sim = world.simulated_mass_kg(i + 1);
                    assert!(
                        ((sim - m) / m).abs() < 1e-6,
                        "{file}: {name} simulates {sim} kg, declared {m} kg"
                    );
                }
                None => assert_eq!(o.body, BodyKind::Fixed, "{file}: {name}"),
            }
            assert!(o.bvh.triangle_count() > 0);
        }
        for t in &scene.task.targets {
            assert!(world.index_of(t).is_some(), "{file}: target {t}");
        }
        // The ground's top face is y = 0 wherever a fingertip comes down on it.
        let ground = &got[GROUND_INDEX];
        let pose = world.pose(GROUND_INDEX);
        for p in [
            DVec3::new(0.0, 0.3, 0.0),
            DVec3::new(0.37, 0.1, -0.21),
            DVec3::new(-0.9, 0.02, 0.9),
        ] {
            let c = ground
                .bvh
                .closest_point(pose.inverse_transform_point(p), 1.0, None)
                .expect("ground below the point");
            let top = pose.transform_point(c.point);
            assert!(top.y.abs() < 1e-12, "{file}: ground top at y = {}", top.y);
            assert!((c.distance - p.y).abs() < 1e-12);
        }
    }
}

const GOOD: &str = r#"name = "bad"
hands = ["pinch"]

[[object]]
name = "block"
mass_kg = 0.1
position = [0.0, 0.025, 0.0]
shape = { type = "box", half_extents = [0.025, 0.025, 0.025] }

[task]
kind = "lift"
targets = ["block"]
"#;

fn error_of(text: &str) -> String {
    let origin = Path::new("scenes/broken.toml");
    match Scene::from_toml(text, origin) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => {
            let s = e.to_string();
            assert!(!s.contains('\n'), "one line: {s}");
            assert!(s.starts_with("scenes/broken.toml"), "names the file: {s}");
            s
        }
    }
}

#[test]
fn the_template_of_the_bad_files_is_good() {
    Scene::from_toml(GOOD, Path::new("scenes/good.toml")).unwrap();
}

#[test]
fn syntax_error_gives_line_and_column() {
    let e = error_of(&GOOD.replace("mass_kg = 0.1", "mass_kg = = 0.1"));
    assert!(e.starts_with("scenes/broken.toml:6:"), "{e}");
}

#[test]
fn unknown_field_gives_line_and_column_and_the_expected_fields() {
    let e = error_of(&GOOD.replace("mass_kg = 0.1", "mas_kg = 0.1"));
    assert!(e.starts_with("scenes/broken.toml:6:1:"), "{e}");
    assert!(e.contains("mas_kg") && e.contains("mass_kg"), "{e}");
}

#[test]
fn wrong_type_gives_line_and_column() {
    let e = error_of(&GOOD.replace("mass_kg = 0.1", "mass_kg = \"light\""));
    assert!(e.starts_with("scenes/broken.toml:6:"), "{e}");
}

#[test]
fn negative_mass_is_refused_at_its_line() {
    let e = error_of(&GOOD.replace("mass_kg = 0.1", "mass_kg = -0.1"));
    assert!(e.starts_with("scenes/broken.toml:6:11:"), "{e}");
    assert!(e.contains("mass_kg") && e.contains("positive"), "{e}");
}

#[test]
fn missing_mesh_file_names_the_resolved_path() {
    let e = error_of(&GOOD.replace(
        r#"shape = { type = "box", half_extents = [0.025, 0.025, 0.025] }"#,
        r#"shape = { type = "mesh", path = "meshes/nope.obj" }"#,
    ));
    assert!(
        e.contains("scenes/meshes/nope.obj") && e.contains("relative to the scene file"),
        "{e}"
    );
}

#[test]
fn unknown_hand_lists_the_known_ones() {
    let e = error_of(&GOOD.replace(r#"["pinch"]"#, r#"["pinch", "octopus"]"#));
    assert!(e.starts_with("scenes/broken.toml:2:"), "{e}");
    assert!(e.contains("octopus") && e.contains("tripod"), "{e}");
}

#[test]
fn task_target_that_is_not_an_object_is_refused() {
    let e = error_of(&GOOD.replace(r#"targets = ["block"]"#, r#"targets = ["blok"]"#));
    assert!(e.starts_with("scenes/broken.toml:12:"), "{e}");
    assert!(e.contains("blok") && e.contains("block"), "{e}");
}

#[test]
fn other_semantic_errors_are_one_line() {
    for (from, to) in [
        ("kind = \"lift\"", "kind = \"tap\""),     // no platform
        ("name = \"block\"", "name = \"ground\""), // reserved name
        ("mass_kg = 0.1", "body = \"fixed\"\nmass_kg = 0.1"), // fixed with a mass
        ("mass_kg = 0.1", "mass_kg = nan"),
        ("[0.025, 0.025, 0.025]", "[0.025, -0.025, 0.025]"),
        (
            "position = [0.0, 0.025, 0.0]",
            "friction = { static = 0.2, dynamic = 0.5 }",
        ),
        ("hands = [\"pinch\"]", "hands = []"),
        ("targets = [\"block\"]", "targets = []"),
    ] {
        error_of(&GOOD.replace(from, to));
    }
}

#[test]
fn unreadable_file_names_the_path() {
    let e = Scene::load(Path::new("no/such/scene.toml")).unwrap_err();
    assert!(matches!(e, SceneError::Read { .. }));
    assert!(e.to_string().starts_with("no/such/scene.toml: "), "{e}");
}

#[test]
fn garbage_never_panics() {
    for text in [
        "",
        "\u{0}",
        "[[object]]",
        "name = 1",
        "hands = [1]",
        "[task]\nkind = 3",
        "🦀 = [",
    ] {
        assert!(Scene::from_toml(text, Path::new("g.toml")).is_err());
    }
}

/// A mesh object: the path is relative to the scene file; a convex mesh gets its hull.
#[test]
fn mesh_object_loads_relative_to_the_scene_file() {
    let dir = std::env::temp_dir().join(format!("graspxr-scene-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("meshes")).unwrap();
    // A 4 cm cube in centimetres, scaled to metres by the scene.
    let obj = "v -2 -2 -2\nv 2 -2 -2\nv 2 2 -2\nv -2 2 -2\nv -2 -2 2\nv 2 -2 2\nv 2 2 2\nv -2 2 2\n\
               f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 4 7 3\nf 4 8 7\nf 1 5 8\nf 1 8 4\nf 2 3 7\nf 2 7 6\n";
    std::fs::write(dir.join("meshes/cube.obj"), obj).unwrap();
    let text = GOOD.replace(
        r#"shape = { type = "box", half_extents = [0.025, 0.025, 0.025] }"#,
        r#"shape = { type = "mesh", path = "meshes/cube.obj", scale = 0.01 }"#,
    );
    let path = dir.join("mesh.toml");
    std::fs::write(&path, text).unwrap();
    let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let world = World::new(&scene).unwrap_or_else(|e| panic!("{e}"));
    let i = world.index_of("block").unwrap();
    assert!((world.simulated_mass_kg(i) - 0.1).abs() < 1e-9);
    let (lo, hi) = world.objects()[i].bvh.bounds();
    assert!((hi - lo - DVec3::splat(0.04)).length() < 1e-6, "{lo} {hi}");
    let spec = &scene.objects[i].parts[0].shape;
    let mesh = graspxr::sim::shape::proxy_mesh(spec).unwrap();
    let shapes = graspxr::sim::shape::collider_shapes(spec, &mesh).unwrap();
    assert!(
        shapes[0].as_convex_polyhedron().is_some(),
        "a convex mesh is its own hull"
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// A concave mesh (an L of two cubes) goes through VHACD; the body still weighs its mass.
#[test]
fn concave_mesh_object_is_decomposed_and_keeps_its_mass() {
    let dir = std::env::temp_dir().join(format!("graspxr-scene-l-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // An L-shaped prism: profile in x–y extruded along z (units: cm).
    let profile = [(0, 0), (4, 0), (4, 2), (2, 2), (2, 4), (0, 4)];
    let mut obj = String::new();
    for z in [0, 2] {
        for (x, y) in profile {
            obj += &format!("v {x} {y} {z}\n");
        }
    }
    // Caps (fan from vertex 1 is valid for this L: it is star-shaped from the corner).
    for k in 2..6 {
        obj += &format!("f 1 {} {}\n", k + 1, k);
        obj += &format!("f 7 {} {}\n", k + 6, k + 7);
    }
    for k in 0..6 {
        let (a, b) = (k + 1, (k + 1) % 6 + 1);
        obj += &format!("f {a} {b} {}\nf {a} {} {}\n", b + 6, b + 6, a + 6);
    }
    std::fs::write(dir.join("l.obj"), obj).unwrap();
    let text = GOOD.replace(
        r#"shape = { type = "box", half_extents = [0.025, 0.025, 0.025] }"#,
        r#"shape = { type = "mesh", path = "l.obj", scale = 0.01 }"#,
    );
    let path = dir.join("l.toml");
    std::fs::write(&path, text).unwrap();
    let scene = Scene::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let world = World::new(&scene).unwrap_or_else(|e| panic!("{e}"));
    let i = world.index_of("block").unwrap();
    assert!((world.simulated_mass_kg(i) - 0.1).abs() < 1e-9);
    assert!(world.objects()[i].bvh.mesh().is_closed());
    let spec = &scene.objects[i].parts[0].shape;
    let mesh = graspxr::sim::shape::proxy_mesh(spec).unwrap();
    let shapes = graspxr::sim::shape::collider_shapes(spec, &mesh).unwrap();
    assert_eq!(shapes.len(), 1);
    assert!(
        shapes[0].as_compound().is_some(),
        "VHACD pieces, not the hull"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn preshapes_override_theta_d_per_hand_and_bad_ones_are_refused_at_their_line() {
    let text = format!(
        "{GOOD}\n[[task.preshape]]\nhand = \"pinch\"\nphi_deg = [0.0, 170.0]\nrho_m = [-0.005, 0.0]\n"
    );
    let s = Scene::from_toml(&text, Path::new("scenes/ok.toml")).expect("valid preshape");
    let shape = s.task.shape_for(Morphology::Pinch);
    assert_eq!(shape.n, 2);
    assert!((shape.fingers[1].phi - 170f64.to_radians()).abs() < 1e-12);
    assert_eq!(shape.fingers[0].rho, -0.005);
    assert_eq!(shape.fingers[1].sigma, 0.5, "unset fields keep θ_d");
    // A hand without a preshape keeps θ_d.
    assert_eq!(
        s.task.shape_for(Morphology::Human),
        Morphology::Human.default_shape()
    );
    for (bad, what) in [
        (
            "hand = \"pinch\"\nphi_deg = [0.0]",
            "needs 2 finite numbers",
        ),
        (
            "hand = \"pinch\"\nsigma = [0.5, -0.5]",
            "sigma must be positive",
        ),
        ("hand = \"octopus\"", "unknown hand"),
        ("hand = \"pinch\"\nphi = [0.0, 1.0]", "unknown field"),
    ] {
        let e = error_of(&format!("{GOOD}\n[[task.preshape]]\n{bad}\n"));
        assert!(e.contains(what), "{bad}: {e}");
        assert!(
            e.starts_with("scenes/broken.toml:"),
            "has a line and column: {e}"
        );
    }
    let twice = format!(
        "{GOOD}\n[[task.preshape]]\nhand = \"pinch\"\n\n[[task.preshape]]\nhand = \"pinch\"\n"
    );
    assert!(error_of(&twice).contains("two task.preshape entries"));
}
