//! Task 4 (§6.2) through `graspxr study run` at a small size: the simulated participant's
//! varied grasps of the hourglass and the chess pawn, adaptive shaping vs θ_d over paired
//! trials the model never sampled. Guards the issue-11 result (the full run is 40 trials,
//! README "Study"): every test trial lifts, the hold's force-balance CV is ≥ 30 % lower with
//! adaptation, paired p < 0.05, and the model learnt only from the training grasps.

use graspxr::app::study::{StudyOptions, run};
use graspxr::study::protocol::{Condition, StudyTask};
use graspxr::study::report::Comparison;
use graspxr::study::trial::read_csv;
use std::path::PathBuf;

fn study(
    scene: &str,
) -> (
    Vec<graspxr::study::trial::TrialRow>,
    Vec<Comparison>,
    String,
) {
    let out = std::env::temp_dir().join(format!(
        "graspxr-study-task4-{scene}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&out);
    let opts = StudyOptions {
        task: StudyTask::Adapt,
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("assets/scenes")
            .join(format!("{scene}.toml")),
        hand: None,
        trials: 6,
        seed: 1,
        out: out.clone(),
        samples: None,
        rate_hz: 1000.0,
        threads: 2,
        progress: false,
    };
    let report = run(&opts).unwrap();
    let rows = read_csv(&out.join("trials.csv")).unwrap();
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    let _ = std::fs::remove_dir_all(&out);
    (rows, report.comparisons, md)
}

fn check(scene: &str) {
    let (rows, comps, md) = study(scene);
    let tests: Vec<_> = rows.iter().filter(|r| r.block > 0).collect();
    let training: Vec<_> = rows.iter().filter(|r| r.block == 0).collect();
    assert!(training.iter().all(|r| r.condition == Condition::Training));
    // Every test trial lifted on its first attempt (the hourglass used to fail them all).
    for r in &tests {
        assert!(r.outcome.is_ok() && r.attempt == 1, "{scene}: {r:?}");
        assert!(r.metrics.force_balance_cv.is_some(), "{scene}: {r:?}");
    }
    // Held out: no test trial shares a training grasp's variation, and the report says so.
    for r in &tests {
        assert!(
            training.iter().all(|t| t.variation != r.variation),
            "{scene}: test trial {} {} repeats a training variation",
            r.block,
            r.trial
        );
    }
    assert!(
        md.contains("every test trial is held out") && md.contains("0 of 6 test trials share"),
        "{scene}: report.md does not state the hold-out"
    );
    let cv = comps
        .iter()
        .find(|c| c.metric == "force_balance_cv")
        .expect("force_balance_cv compared");
    assert_eq!((cv.a.as_str(), cv.b.as_str()), ("adaptive", "default"));
    assert!(cv.paired);
    assert_eq!((cv.n_a, cv.n_b), (3, 3), "{scene}: {cv:?}");
    let effect = cv.effect.expect("an effect");
    assert!(
        effect <= -0.30,
        "{scene}: adaptive CV only {:+.0} % vs θ_d ({cv:?})",
        effect * 100.0
    );
    assert!(cv.p_value.is_some_and(|p| p < 0.05), "{scene}: {cv:?}");
}

#[test]
fn task4_hourglass_adaptive_balances_held_out_trials() {
    check("hourglass");
}

#[test]
fn task4_chess_pawn_adaptive_balances_held_out_trials() {
    check("chess-pawn");
}
