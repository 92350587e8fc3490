//! `graspxr calibrate` live: the right controller (through OpenXR, the headless runtime) and
//! a scripted haptic arm touch the same six points; the rigid transform comes back.

mod xr_common;
use glam::{DQuat, DVec3};
use xr_common::*;

#[test]
fn calibration_through_the_headset_recovers_a_known_transform() {
    let dir = scratch("xr-calibrate");
    // The truth: device frame → stage.
    let rot = DQuat::from_axis_angle(DVec3::new(0.3, 1.0, -0.2).normalize(), 35f64.to_radians());
    let shift = DVec3::new(0.42, 0.95, -0.31);
    let points = [
        DVec3::new(0.00, 0.00, 0.00),
        DVec3::new(0.12, 0.01, 0.02),
        DVec3::new(0.02, 0.10, -0.03),
        DVec3::new(-0.05, 0.04, 0.11),
        DVec3::new(0.09, 0.08, 0.09),
        DVec3::new(-0.08, 0.11, -0.06),
    ];
    // ±0.2 mm of "tracking noise", fixed so the run is repeatable.
    let noise = [
        [0.15, -0.10, 0.05],
        [-0.20, 0.10, 0.00],
        [0.05, 0.20, -0.15],
        [-0.10, -0.05, 0.20],
        [0.00, 0.15, -0.20],
        [0.20, -0.20, 0.10],
    ]
    .map(|n| DVec3::from_array(n) * 1e-3);
    let (hold, travel) = (1.0, 0.5);
    let mut device = format!("move_s = {travel}\n");
    let mut script = String::from(
        "[display]\nwidth = 64\nheight = 64\nrate_hz = 30.0\npace = \"free\"\n[session]\nexit_request_at = 30.0\n",
    );
    for (i, p) in points.iter().enumerate() {
        device.push_str(&format!(
            "[[point]]\nposition = {}\nhold_s = {hold}\n",
            v3(p.to_array())
        ));
        let at = (rot * *p + shift + noise[i]).to_array();
        let t0 = i as f64 * (hold + travel);
        // Held still over the device's hold; the trigger pulled in its middle.
        for (t, trigger) in [
            (t0, 0.0),
            (t0 + 0.55, 0.0),
            (t0 + 0.6, 1.0),
            (t0 + 0.75, 1.0),
            (t0 + 0.8, 0.0),
            (t0 + hold, 0.0),
        ] {
            script.push_str(&format!(
                "[[controllers.right]]\nt = {t:.3}\ngrip = {}\naim = {}\ntrigger = {trigger}\n",
                v3(at),
                v3(at)
            ));
        }
    }
    let device_script = dir.join("points.toml");
    std::fs::write(&device_script, device).unwrap();
    let script_path = dir.join("script.toml");
    std::fs::write(&script_path, script).unwrap();
    let out = dir.join("calibration.json");
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_graspxr"));
    cmd.args(["calibrate", "--points", "6", "--device", "scripted"])
        .arg("--device-script")
        .arg(&device_script)
        .arg("--out")
        .arg(&out)
        .env("XR_RUNTIME_JSON", manifest(&dir))
        .env("GRASPXR_XR_SCRIPT", &script_path)
        .env("GRASPXR_XR_OUT", dir.join("xr-out"))
        .env("XDG_RUNTIME_DIR", &xdg);
    assert!(
        core_validation_installed(),
        "apt-get install openxr-layer-corevalidation"
    );
    cmd.env("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation");
    let o = cmd.output().expect("graspxr calibrate runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "calibrate failed:\n{text}");
    assert!(!text.contains("VALID_ERROR"), "{text}");
    assert!(
        text.contains("Core Validation"),
        "the core validation layer did not load:\n{text}"
    );
    assert!(text.contains("RMS"), "no RMS line:\n{text}");
    let cal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let q = &cal["device_to_stage"]["rotation_xyzw"];
    let f = |v: &serde_json::Value, i: usize| v[i].as_f64().unwrap();
    let got = DQuat::from_xyzw(f(q, 0), f(q, 1), f(q, 2), f(q, 3));
    let t = &cal["device_to_stage"]["translation_m"];
    let got_t = DVec3::new(f(t, 0), f(t, 1), f(t, 2));
    let angle_deg = got.angle_between(rot).to_degrees();
    let shift_mm = (got_t - shift).length() * 1e3;
    let rms = cal["rms_mm"].as_f64().unwrap();
    assert_eq!(cal["pairs"].as_array().unwrap().len(), 6);
    assert!(angle_deg < 0.1, "rotation off by {angle_deg:.4}°");
    assert!(shift_mm < 0.5, "translation off by {shift_mm:.3} mm");
    assert!(
        rms > 0.01 && rms <= 0.5,
        "RMS {rms:.3} mm (the noise is 0.1–0.3 mm)"
    );
}
