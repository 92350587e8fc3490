//! `graspxr study run --task 3 --trials 4` end to end (issue 11): takes, trials.csv,
//! study.json, report.json, report.md and the plots, all from the simulated participant.

use graspxr::app::study::{LOG_RATE_HZ, StudyOptions, run};
use graspxr::study::protocol::StudyTask;
use graspxr::study::trial::read_csv;
use std::path::PathBuf;

#[test]
fn study_run_task_3_with_4_trials_writes_everything() {
    let out = std::env::temp_dir().join(format!("graspxr-study-run-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = StudyOptions {
        task: StudyTask::Tap,
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/tap.toml"),
        hand: None,
        trials: 4,
        seed: 1,
        out: out.clone(),
        samples: None,
        rate_hz: 1000.0,
        threads: 2,
        progress: false,
    };
    let report = run(&opts).unwrap();

    let rows = read_csv(&out.join("trials.csv")).unwrap();
    let firsts = rows.iter().filter(|r| r.attempt == 1).count();
    assert_eq!(firsts, 4, "one first attempt per trial");
    // A failed first attempt is repeated once, and flagged.
    for r in rows.iter().filter(|r| r.attempt == 1 && !r.outcome.is_ok()) {
        assert!(r.repeated);
        assert!(
            rows.iter()
                .any(|s| s.block == r.block && s.trial == r.trial && s.attempt == 2)
        );
    }
    for r in &rows {
        let take = graspxr::take::Take::open(out.join(&r.take)).unwrap();
        assert_eq!(take.header.rate_hz, LOG_RATE_HZ);
        let dt = take.frames[1].time_s - take.frames[0].time_s;
        assert!((dt - 0.01).abs() < 1e-9, "take logged at 100 Hz, dt {dt}");
        // A tap happened on every successful trial; its response is absent only where the
        // block force never settled back within the take (docs/formats/trials-csv.md).
        if r.outcome.is_ok() {
            assert!(r.metrics.tap_peak_force_n.is_some(), "{r:?}");
        }
    }

    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let comps = json["comparisons"].as_array().unwrap();
    let tap = comps
        .iter()
        .find(|c| c["metric"] == "tap_response_ms")
        .expect("tap_response_ms compared");
    assert_eq!(tap["a"], "haptics");
    assert_eq!(tap["b"], "no_haptics");
    for k in [
        "mean_a", "mean_b", "n_a", "n_b", "paired", "effect", "p_value",
    ] {
        assert!(tap.get(k).is_some(), "{k} missing");
    }
    let ok = |c: &str| {
        rows.iter()
            .filter(|r| {
                r.condition.name() == c && r.outcome.is_ok() && r.metrics.tap_response_ms.is_some()
            })
            .count() as u64
    };
    assert!(tap["n_a"].as_u64().unwrap() <= ok("haptics"));
    assert!(tap["n_b"].as_u64().unwrap() <= ok("no_haptics"));
    assert_eq!(report.comparisons.len(), comps.len());

    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("tap_response_ms"));
    assert!(!report.plots.is_empty());
    for p in &report.plots {
        assert!(md.contains(&format!("]({p})")), "{p} not in report.md");
        let bytes = std::fs::read(out.join(p)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{p}");
    }
    // `study report DIR` on its own gives the same numbers.
    let again = graspxr::study::report::report(&out).unwrap();
    assert_eq!(again.comparisons, report.comparisons);
    let _ = std::fs::remove_dir_all(&out);
}
