//! §6.1 retargeting and take replay, through the command line a user runs.

use graspxr::take::format::Take;
use std::path::Path;
use std::process::Command;

fn graspxr(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_graspxr"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("graspxr runs")
}

fn ok(out: &std::process::Output) -> String {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// A closed UV sphere OBJ (the replacement object).
fn write_ball(path: &Path, r: f64) {
    use std::fmt::Write;
    let (n, m) = (24usize, 12usize);
    let mut s = String::new();
    let _ = writeln!(s, "v 0 {} 0", -r);
    for i in 1..m {
        let th = std::f64::consts::PI * i as f64 / m as f64;
        for j in 0..n {
            let ph = std::f64::consts::TAU * j as f64 / n as f64;
            let _ = writeln!(
                s,
                "v {} {} {}",
                r * th.sin() * ph.cos(),
                -r * th.cos(),
                r * th.sin() * ph.sin()
            );
        }
    }
    let _ = writeln!(s, "v 0 {r} 0");
    let idx = |i: usize, j: usize| 2 + (i - 1) * n + (j % n);
    for j in 0..n {
        let _ = writeln!(s, "f 1 {} {}", idx(1, j), idx(1, j + 1));
    }
    for i in 1..m - 1 {
        for j in 0..n {
            let (a, b, c, d) = (idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j));
            let _ = writeln!(s, "f {a} {c} {b}\nf {a} {d} {c}");
        }
    }
    let top = 2 + (m - 1) * n;
    for j in 0..n {
        let _ = writeln!(s, "f {top} {} {}", idx(m - 1, j + 1), idx(m - 1, j));
    }
    std::fs::write(path, s).unwrap();
}

/// Vertex count of the mesh on the exported node `name`.
fn exported_vertices(glb: &Path, name: &str) -> usize {
    let doc = gltf::Gltf::open(glb).expect("exported GLB parses");
    let node = doc
        .nodes()
        .find(|n| n.name() == Some(name))
        .unwrap_or_else(|| panic!("no node {name}"));
    let mesh = node.mesh().expect("object node has a mesh");
    mesh.primitives()
        .map(|p| {
            p.get(&gltf::Semantic::Positions)
                .expect("positions")
                .count()
        })
        .sum()
}

#[test]
fn retargeted_takes_are_valid_and_replay_is_exact() {
    let dir = std::env::temp_dir().join(format!("graspxr-retarget-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let d = dir.to_str().unwrap();
    ok(&graspxr(&[
        "demo",
        "--scene",
        "assets/scenes/chess-pawn.toml",
        "--hand",
        "tripod",
        "--out",
        d,
    ]));
    let take = dir.join("take.gxtake");
    let original = Take::open(&take).unwrap();

    // Replaying the inputs in the same scene reproduces the recording exactly.
    let out = ok(&graspxr(&["replay", take.to_str().unwrap(), "--json"]));
    let report: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(
        report["frames"].as_u64(),
        Some(original.frames.len() as u64)
    );
    assert_eq!(report["max_tip_change_mm"].as_f64(), Some(0.0));
    assert_eq!(report["max_object_change_mm"].as_f64(), Some(0.0));

    // Swap the pawn for a 3 cm ball: same reference and object trajectories, new contacts.
    let ball = dir.join("ball.obj");
    write_ball(&ball, 0.015);
    for (dynamic, name) in [(false, "kinematic.gxtake"), (true, "dynamic.gxtake")] {
        let out2 = dir.join(name);
        let swap = format!("pawn={}", ball.display());
        let mut args = vec![
            "retarget",
            take.to_str().unwrap(),
            "--object",
            &swap,
            "--out",
            out2.to_str().unwrap(),
        ];
        if dynamic {
            args.push("--dynamic");
        }
        ok(&graspxr(&args));
        let t2 = Take::open(&out2).unwrap();
        assert!(!t2.truncated);
        assert_eq!(t2.frames.len(), original.frames.len());
        let moved = original
            .frames
            .iter()
            .zip(&t2.frames)
            .map(|(a, b)| {
                (a.output.compliant[0].translation - b.output.compliant[0].translation).length()
            })
            .fold(0.0, f64::max);
        assert!(moved > 1e-4, "retargeting changed nothing ({moved} m)");
        // Kinematic retargeting keeps the recorded object trajectory exactly.
        if !dynamic {
            assert!(
                original
                    .frames
                    .iter()
                    .zip(&t2.frames)
                    .all(|(a, b)| a.objects() == b.objects())
            );
        }
        assert!(t2.frames.iter().all(|r| {
            r.output.compliant[..r.output.n]
                .iter()
                .all(|p| p.is_finite())
        }));
        // The new take remembers the swap, so export draws (and replay touches) the ball.
        let pawn = t2.header.objects.iter().find(|o| o.name == "pawn").unwrap();
        assert_eq!(
            pawn.mesh.as_deref().map(|m| m.canonicalize().unwrap()),
            Some(ball.canonicalize().unwrap())
        );
        if !dynamic {
            let glb = dir.join("kinematic.glb");
            ok(&graspxr(&[
                "export",
                out2.to_str().unwrap(),
                "--glb",
                glb.to_str().unwrap(),
            ]));
            let ball_vertices = graspxr::geom::load::load_mesh(&ball)
                .unwrap()
                .vertices
                .len();
            assert_eq!(exported_vertices(&glb, "pawn"), ball_vertices);
            let replayed = ok(&graspxr(&["replay", out2.to_str().unwrap(), "--json"]));
            let r: serde_json::Value = serde_json::from_str(&replayed).unwrap();
            assert_eq!(r["frames"].as_u64(), Some(t2.frames.len() as u64));
        }
    }

    // A swap naming an object the scene lacks is a one-line error.
    let swap = format!("teapot={}", ball.display());
    let bad = graspxr(&[
        "retarget",
        take.to_str().unwrap(),
        "--object",
        &swap,
        "--out",
        "/tmp/never.gxtake",
    ]);
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("teapot") && err.trim().lines().count() == 1,
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_scene_and_take_files_give_one_line_errors() {
    let dir = std::env::temp_dir().join(format!("graspxr-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let scene = dir.join("broken.toml");
    std::fs::write(&scene, "name = \"x\"\n[[object]]\nname = 3\n").unwrap();
    let out = graspxr(&[
        "demo",
        "--scene",
        scene.to_str().unwrap(),
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    let last = err.trim().lines().last().unwrap_or_default().to_string();
    assert!(last.contains("broken.toml:3:"), "{err}");

    let take = dir.join("garbage.gxtake");
    std::fs::write(&take, b"definitely not a take").unwrap();
    let out = graspxr(&[
        "export",
        take.to_str().unwrap(),
        "--csv",
        dir.join("x.csv").to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("garbage.gxtake") && err.trim().lines().count() == 1,
        "{err}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
