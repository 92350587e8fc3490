//! With no usable Vulkan driver, `graspxr render` fails with one line naming the packages
//! to install, and `graspxr demo` says so in one line and still writes its other outputs.
//! (No driver is simulated by pointing the loader at a driver manifest that does not exist.)

mod render_common;
use graspxr::take::TakeHeader;
use graspxr::take::format::TakeWriter;
use std::process::Command;

fn no_driver(cmd: &mut Command) -> &mut Command {
    cmd.env("VK_ICD_FILENAMES", "/nonexistent/graspxr-no-icd.json")
        .env("VK_DRIVER_FILES", "/nonexistent/graspxr-no-icd.json")
        .env("RUST_LOG", "warn")
}

#[test]
fn render_without_a_driver_fails_with_one_line_naming_the_fix() {
    let (_, records) = render_common::lift_records(300, 100);
    let dir = std::env::temp_dir().join(format!("graspxr-novk-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let take = dir.join("t.gxtake");
    let mut header = TakeHeader::new("lift-block", "human", records[0].output.n, 1500.0);
    header.notes = "render test".into();
    let mut w = TakeWriter::create(&take, &header).unwrap();
    for r in &records {
        w.append(r).unwrap();
    }
    w.finish().unwrap();
    let out = no_driver(&mut Command::new(env!("CARGO_BIN_EXE_graspxr")))
        .args(["render", take.to_str().unwrap(), "--out"])
        .arg(dir.join("frames"))
        .args(["--size", "32x32"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "stderr: {stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "stderr: {stderr}");
    assert!(
        lines[0].contains("mesa-vulkan-drivers") && !stderr.contains("panicked"),
        "stderr: {stderr}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn demo_without_a_driver_says_so_once_and_writes_the_rest() {
    let dir = std::env::temp_dir().join(format!("graspxr-novk-demo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = no_driver(&mut Command::new(env!("CARGO_BIN_EXE_graspxr")))
        .args(["demo", "--rate", "500", "--render-size", "32x32", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "stderr: {stderr}");
    let said: Vec<&str> = stderr
        .lines()
        .filter(|l| l.contains("Vulkan") || l.contains("vulkan"))
        .collect();
    assert_eq!(said.len(), 1, "stderr: {stderr}");
    assert!(said[0].contains("no frames rendered"), "{}", said[0]);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    let outputs = summary["outputs"].as_object().unwrap();
    for k in ["take", "glb", "csv", "summary"] {
        assert!(outputs.contains_key(k), "{k} missing from {outputs:?}");
    }
    assert!(!outputs.contains_key("frames"));
    assert!(!dir.join("frames").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
