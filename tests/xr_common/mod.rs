//! Running the app's real OpenXR path against the project's headless runtime (xr-runtime/)
//! through the Khronos loader, with the core validation layer and Vulkan validation on.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The runtime library next to the binary under test (target/<profile>/, from `cargo build
/// -p graspxr-xr-runtime`), or its copy in deps/ (from `cargo test --workspace`), whichever
/// is newer: a stale runtime must not be tested.
pub fn runtime_library() -> PathBuf {
    let bin = PathBuf::from(env!("CARGO_BIN_EXE_graspxr"));
    let dir = bin.parent().expect("target dir");
    let name = "libgraspxr_xr_runtime.so";
    let newest = [dir.join(name), dir.join("deps").join(name)]
        .into_iter()
        .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
        .max_by_key(|(t, _)| *t)
        .map(|(_, p)| p);
    newest.unwrap_or_else(|| {
        panic!(
            "{} is missing: build the headless runtime first (cargo build -p graspxr-xr-runtime; scripts/test.sh does)",
            dir.join(name).display()
        )
    })
}

/// A scratch folder for one test, emptied first.
pub fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}

/// Writes a manifest naming the runtime by absolute path.
pub fn manifest(dir: &Path) -> PathBuf {
    let path = dir.join("runtime.json");
    let json = serde_json::json!({
        "file_format_version": "1.0.0",
        "runtime": {
            "name": "graspxr headless runtime",
            "library_path": runtime_library(),
        }
    });
    std::fs::write(&path, json.to_string()).expect("manifest");
    path
}

/// Whether the OpenXR core validation layer is installed (Debian openxr-layer-corevalidation).
pub fn core_validation_installed() -> bool {
    Path::new("/usr/share/openxr/1/api_layers/explicit.d").exists()
        && std::fs::read_dir("/usr/share/openxr/1/api_layers/explicit.d")
            .map(|d| {
                d.filter_map(|e| e.ok())
                    .any(|e| e.file_name().to_string_lossy().contains("core_validation"))
            })
            .unwrap_or(false)
}

pub struct Run {
    pub output: Output,
    pub text: String,
    pub report: serde_json::Value,
    pub out_dir: PathBuf,
}

impl Run {
    /// The runtime's event log, one JSON object per line.
    pub fn events(&self) -> Vec<serde_json::Value> {
        let path = self.out_dir.join("events.jsonl");
        std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .lines()
            .filter(|l| !l.trim().is_empty())
            .map(|l| serde_json::from_str(l).expect("event line"))
            .collect()
    }

    /// Lines the validation layers flagged as errors.
    pub fn validation_errors(&self) -> Vec<&str> {
        self.text
            .lines()
            .filter(|l| l.contains("VALID_ERROR") || l.contains("VUID-") && l.contains("rror"))
            .collect()
    }
}

/// One headset run at a time per test binary: each is a real-time loop plus software
/// rendering, and scripts time their presses in real time; several at once on two cores
/// would starve each other's frames.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `graspxr run --headset` with `args` against the runtime driven by `script` (TOML).
pub fn run_headset(name: &str, script: &str, args: &[&str]) -> Run {
    let _turn = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch(name);
    let (mut cmd, out_dir, report) = headset_command(&dir, script, args);
    let output = cmd.output().expect("graspxr runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    );
    assert!(
        output.status.success(),
        "graspxr run --headset failed ({}):\n{text}",
        output.status
    );
    // The layer announces itself when the loader puts it in the call chain.
    assert!(
        text.contains("Core Validation"),
        "the core validation layer did not load:\n{text}"
    );
    let report = serde_json::from_str(
        &std::fs::read_to_string(&report).unwrap_or_else(|e| panic!("report: {e}\n{text}")),
    )
    .expect("report json");
    Run {
        output,
        text,
        report,
        out_dir,
    }
}

/// The `graspxr run --headset` command of [`run_headset`] in the scratch folder `dir`
/// (runtime manifest, script, validation layers), for a test that runs it itself; with the
/// runtime's output folder and the report's path.
pub fn headset_command(dir: &Path, script: &str, args: &[&str]) -> (Command, PathBuf, PathBuf) {
    let manifest = manifest(dir);
    let script_path = dir.join("script.toml");
    std::fs::write(&script_path, script).expect("script");
    let out_dir = dir.join("xr-out");
    let report = dir.join("report.json");
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).expect("xdg");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_graspxr"));
    cmd.arg("run")
        .arg("--headset")
        .args(["--takes", dir.join("takes").to_str().expect("utf-8")])
        .args(["--report", report.to_str().expect("utf-8")])
        .args(args)
        .env("XR_RUNTIME_JSON", &manifest)
        .env("GRASPXR_XR_SCRIPT", &script_path)
        .env("GRASPXR_XR_OUT", &out_dir)
        .env("GRASPXR_VALIDATION", "1")
        .env("XDG_RUNTIME_DIR", &xdg)
        .env("XDG_CACHE_HOME", dir.join("cache"))
        .env("RUST_LOG", "warn");
    assert!(
        core_validation_installed(),
        "the OpenXR core validation layer is missing: apt-get install openxr-layer-corevalidation (scripts/test.sh does)"
    );
    cmd.env("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation");
    (cmd, out_dir, report)
}

/// The stage position of a world point, with the app's default placement
/// (world = stage − (0, 0.80, −0.35)).
pub fn stage(world: [f64; 3]) -> [f64; 3] {
    [world[0], world[1] + 0.80, world[2] - 0.35]
}

pub fn v3(p: [f64; 3]) -> String {
    format!("[{:.5}, {:.5}, {:.5}]", p[0], p[1], p[2])
}
