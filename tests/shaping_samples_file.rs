//! The shaping-sample file (docs/formats/shaping-samples.md): lossless round trip,
//! atomic replacement, and a one-line error naming the file for each kind of bad input.

mod adapt_common;

use adapt_common::*;
use glam::DVec3;
use graspxr::grasp::adapt::{AdaptError, Hyper, SampleSet};
use proptest::prelude::*;
use std::path::{Path, PathBuf};

fn scratch_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("graspxr-shaping-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

fn good_set() -> SampleSet {
    let mut rng = SplitMix(9);
    random_set(&mut rng, 5, 4, 0.2, 0.05, Hyper::default())
}

fn good_json() -> serde_json::Value {
    let d = scratch_dir("template");
    let p = d.join("set.json");
    good_set().save(&p).expect("save");
    let v = serde_json::from_str(&std::fs::read_to_string(&p).expect("read")).expect("json");
    let _ = std::fs::remove_dir_all(&d);
    v
}

/// Loads `text` from a file and returns the error message, checking it is a File error
/// naming that file on a single line.
fn load_err(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write");
    let err = SampleSet::load(&p).expect_err("must be rejected");
    let msg = err.to_string();
    assert!(matches!(err, AdaptError::File { .. }), "{msg}");
    assert!(
        msg.contains(&p.display().to_string()),
        "no file name in: {msg}"
    );
    assert!(!msg.contains('\n'), "multi-line: {msg}");
    msg
}

#[test]
fn save_load_round_trip_is_exact() {
    let d = scratch_dir("roundtrip");
    let set = good_set();
    let p = d.join("mug.json");
    set.save(&p).expect("save");
    let back = SampleSet::load(&p).expect("load");
    assert_eq!(back, set);
    // Saving again over the file gives identical bytes and leaves no temporary behind.
    let first = std::fs::read(&p).expect("read");
    back.save(&p).expect("save again");
    assert_eq!(std::fs::read(&p).expect("read"), first);
    let names: Vec<_> = std::fs::read_dir(&d)
        .expect("list")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn invalid_set_is_not_saved_and_existing_file_survives() {
    let d = scratch_dir("nosave");
    let p = d.join("mug.json");
    let set = good_set();
    set.save(&p).expect("save");
    let before = std::fs::read(&p).expect("read");
    let mut bad = set.clone();
    bad.samples[1].fingers.fingers[2].phi = f64::NAN;
    let err = bad.save(&p).expect_err("NaN must not be written");
    assert!(err.to_string().contains("mug.json"), "{err}");
    assert_eq!(std::fs::read(&p).expect("read"), before);
    // Unwritable destination: error, not panic.
    let err = set
        .save(d.join("no-such-dir").join("x.json"))
        .expect_err("missing directory");
    assert!(err.to_string().contains("x.json"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn each_kind_of_bad_file_is_a_named_one_line_error() {
    let d = scratch_dir("bad");
    let good = good_json();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = good.clone();
        f(&mut v);
        serde_json::to_string_pretty(&v).expect("encode")
    };
    let cases: Vec<(&str, String, &str)> = vec![
        ("not-json.json", "{ \"format\": ".into(), "malformed JSON"),
        ("array.json", "[1, 2]".into(), "not a JSON object"),
        (
            "other-format.json",
            edit(&|v| v["format"] = "something-else".into()),
            "something-else",
        ),
        (
            "no-format.json",
            edit(&|v| {
                v.as_object_mut().expect("object").remove("format");
            }),
            "format",
        ),
        (
            "version-2.json",
            edit(&|v| v["version"] = 2.into()),
            "version 2",
        ),
        (
            "no-version.json",
            edit(&|v| {
                v.as_object_mut().expect("object").remove("version");
            }),
            "version",
        ),
        (
            "version-string.json",
            edit(&|v| v["version"] = "1".into()),
            "version",
        ),
        (
            "finger-count.json",
            edit(&|v| {
                v["samples"][2]["fingers"]
                    .as_array_mut()
                    .expect("array")
                    .pop();
            }),
            "sample 2 has 4 fingers but the prior has 5",
        ),
        (
            "null-value.json",
            edit(&|v| v["samples"][0]["fingers"][1]["phi"] = serde_json::Value::Null),
            "null",
        ),
        (
            "nan-literal.json",
            edit(&|v| v["hyper"]["sigma_f"] = 12345.0.into()).replace("12345.0", "NaN"),
            "no NaN",
        ),
        (
            "overflow.json",
            edit(&|v| v["samples"][0]["context"][0] = 12345.0.into()).replace("12345.0", "1e999"),
            "finite",
        ),
        (
            "empty-object.json",
            edit(&|v| v["object"] = "".into()),
            "object",
        ),
        (
            "empty-morphology.json",
            edit(&|v| v["morphology"] = "  ".into()),
            "morphology",
        ),
        (
            "no-samples-field.json",
            edit(&|v| {
                v.as_object_mut().expect("object").remove("samples");
            }),
            "samples",
        ),
        (
            "empty-prior.json",
            edit(&|v| v["prior"] = serde_json::json!([])),
            "prior",
        ),
        (
            "too-many-fingers.json",
            edit(&|v| {
                let f = v["prior"][0].clone();
                v["prior"] = serde_json::json!([f, f, f, f, f, f, f]);
            }),
            "prior",
        ),
        (
            "negative-length.json",
            edit(&|v| v["hyper"]["length_scale"] = (-0.01).into()),
            "length_scale",
        ),
        (
            "unknown-field.json",
            edit(&|v| v["hyperparams"] = 1.into()),
            "hyperparams",
        ),
        (
            "short-context.json",
            edit(&|v| v["samples"][1]["context"] = serde_json::json!([0.0, 1.0])),
            "line",
        ),
        ("empty-file.json", String::new(), "malformed JSON"),
    ];
    for (name, text, needle) in &cases {
        let msg = load_err(&d, name, text);
        assert!(msg.contains(needle), "{name}: expected {needle:?} in {msg}");
    }
    // A missing file is also a named error.
    let missing = d.join("missing.json");
    let err = SampleSet::load(&missing).expect_err("missing");
    assert!(err.to_string().contains("missing.json"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn empty_sample_list_is_a_valid_set() {
    let d = scratch_dir("empty");
    let mut set = good_set();
    set.samples.clear();
    let p = d.join("fresh.json");
    set.save(&p).expect("save");
    assert_eq!(SampleSet::load(&p).expect("load"), set);
    let _ = std::fs::remove_dir_all(&d);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Arbitrary finite doubles (subnormals, extremes, negative zero) survive the decimal
    /// text representation bit for bit.
    #[test]
    fn any_finite_values_round_trip(
        vals in proptest::collection::vec(any::<f64>().prop_filter("finite", |v| v.is_finite()), 12),
        name in "[a-zA-Z0-9 _\\-\u{e9}\u{263a}\"\\\\]{1,12}",
    ) {
        prop_assume!(!name.trim().is_empty());
        let d = scratch_dir("prop");
        let mut set = good_set();
        set.object = name;
        set.samples[0].context = DVec3::new(vals[0], vals[1], vals[2]);
        for (k, f) in set.samples[1].fingers.fingers.iter_mut().take(3).enumerate() {
            f.rho = vals[3 + 3 * k];
            f.phi = vals[4 + 3 * k];
            f.z = vals[5 + 3 * k];
        }
        let p = d.join("p.json");
        set.save(&p).expect("save");
        let back = SampleSet::load(&p).expect("load");
        for (a, b) in back.samples.iter().zip(&set.samples) {
            for k in 0..3 {
                prop_assert_eq!(a.context[k].to_bits(), b.context[k].to_bits());
            }
            for (fa, fb) in a.fingers.fingers().iter().zip(b.fingers.fingers()) {
                prop_assert_eq!(fa.rho.to_bits(), fb.rho.to_bits());
                prop_assert_eq!(fa.phi.to_bits(), fb.phi.to_bits());
                prop_assert_eq!(fa.z.to_bits(), fb.z.to_bits());
            }
        }
        prop_assert_eq!(back, set);
        let _ = std::fs::remove_dir_all(&d);
    }
}
