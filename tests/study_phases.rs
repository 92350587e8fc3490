//! A person's attempts carry no script steps, so the study measures them from the data
//! (`study::phases`: contact, loading, lift-off, hold, release; the scratch's end). Here the
//! simulated participant's trials are recorded as `study run` records them and measured
//! twice: by their script's phase labels (the scripted path) and with no labels, as a
//! person's live attempt is measured. Both must agree; an attempt that never lifts the block
//! fails with its reason either way.

use graspxr::app::study::{attempt_tick, context_for, log_stride};
use graspxr::grasp::shape::Morphology;
use graspxr::record::TickRecord;
use graspxr::sim::{Scene, SceneAssets};
use graspxr::study::metrics::{TrialContext, evaluate};
use graspxr::study::participant::{Participant, ParticipantParams};
use graspxr::study::protocol::{Outcome, Protocol, StudyTask};
use std::path::PathBuf;

const RATE_HZ: f64 = 1000.0;

/// Every trial of a `trials`-trial protocol on `scene`, as the simulated participant
/// performs it: its full-rate ticks and its measures' context (with the script's labels).
fn performed(scene: &str, task: StudyTask, trials: usize) -> Vec<(Vec<TickRecord>, TrialContext)> {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenes")
        .join(scene);
    let scene = Scene::load(&path).expect("the scene loads");
    let assets = SceneAssets::build(&scene).expect("assets");
    let hand = Morphology::Tripod;
    let objects: Vec<String> = match task {
        StudyTask::Scratch => vec![scene.task.surface.clone().unwrap()],
        _ => scene.task.targets.clone(),
    };
    let protocol = Protocol::generate(task, &objects, trials, 3, 7).unwrap();
    let person = Participant::new(ParticipantParams::default(), 3);
    protocol
        .tests()
        .map(|spec| {
            let base = context_for(&scene, &assets, task, hand, &spec.object, &person).unwrap();
            let (mut tick, ctx, max_s) =
                attempt_tick(&scene, &assets, hand, task, &person, None, &base, spec, 1).unwrap();
            let mut records = Vec::new();
            for _ in 0..(max_s * RATE_HZ) as u64 {
                if tick.device().finished() {
                    break;
                }
                records.push(*tick.step(1.0 / RATE_HZ));
            }
            (records, ctx)
        })
        .collect()
}

fn unlabelled(ctx: &TrialContext) -> TrialContext {
    TrialContext {
        phase_labels: Vec::new(),
        ..ctx.clone()
    }
}

/// The ticks a 100 Hz take keeps.
fn logged(records: &[TickRecord]) -> Vec<TickRecord> {
    let every = log_stride(RATE_HZ);
    records
        .iter()
        .filter(|r| r.tick % every == 0)
        .copied()
        .collect()
}

#[test]
fn a_lift_measured_from_the_data_agrees_with_its_phase_labels() {
    let trials = performed("lift-block.toml", StudyTask::Lift, 4);
    let mut compared = 0;
    for (i, (records, ctx)) in trials.iter().enumerate() {
        let (labelled, by_label) = evaluate(records, ctx);
        let (found, from_data) = evaluate(records, &unlabelled(ctx));
        let (found_100, from_log) = evaluate(&logged(records), &unlabelled(ctx));
        eprintln!(
            "trial {i}: labels {labelled:?} GF/LF {:?}; data {found:?} {:?}; 100 Hz log {:?}",
            by_label.grip_load_ratio, from_data.grip_load_ratio, from_log.grip_load_ratio
        );
        if !labelled.is_ok() {
            continue;
        }
        assert!(found.is_ok(), "trial {i}: {found:?}");
        assert!(found_100.is_ok(), "trial {i} (100 Hz): {found_100:?}");
        let want = by_label.grip_load_ratio.expect("GF/LF of a lift");
        for (what, got) in [
            ("full rate", from_data.grip_load_ratio),
            ("100 Hz", from_log.grip_load_ratio),
        ] {
            let got = got.unwrap_or_else(|| panic!("trial {i} ({what}): no GF/LF"));
            assert!(
                (got - want).abs() <= 0.15 * want,
                "trial {i} ({what}): GF/LF {got:.3} from the data vs {want:.3} by the labels"
            );
        }
        // The force balance of the hold, measured over the same grasp.
        let (a, b) = (
            by_label.force_balance_cv.unwrap(),
            from_data.force_balance_cv.unwrap(),
        );
        assert!(
            (a - b).abs() <= 0.15 * a.max(0.05),
            "trial {i}: CV {b} vs {a}"
        );
        compared += 1;
    }
    assert!(compared >= 3, "only {compared} of 4 lifts succeeded");

    // The same grasp, ended before the lift: loaded, never lifted, failed with its reason.
    let (records, ctx) = &trials[0];
    let lift_step = ctx
        .phase_labels
        .iter()
        .position(|l| l.starts_with("lift"))
        .expect("a lift step") as u16;
    let cut = records.iter().position(|r| r.phase == lift_step).unwrap();
    let (outcome, m) = evaluate(&records[..cut], &unlabelled(ctx));
    match &outcome {
        Outcome::Failed(why) => assert!(why.starts_with("not lifted (rose 0."), "{why}"),
        Outcome::Ok => panic!("a block that never left the table was a success"),
    }
    assert_eq!(
        m.grip_load_ratio, None,
        "GF/LF of a hold that did not happen"
    );
    // And before the fingers reached it: no grasp.
    let first_touch = records
        .iter()
        .position(|r| r.output.contacts.iter().any(Option::is_some))
        .unwrap();
    let (outcome, _) = evaluate(&records[..first_touch], &unlabelled(ctx));
    assert!(
        matches!(&outcome, Outcome::Failed(w) if w.starts_with("no grasp")),
        "{outcome:?}"
    );
}

#[test]
fn a_scratch_measured_from_the_data_agrees_with_its_phase_labels() {
    let trials = performed("scratch.toml", StudyTask::Scratch, 2);
    for (i, (records, ctx)) in trials.iter().enumerate() {
        let (_, by_label) = evaluate(records, ctx);
        let (found, from_data) = evaluate(records, &unlabelled(ctx));
        assert!(found.is_ok(), "trial {i}: {found:?}");
        let (want, got) = (
            by_label.scratch_force_mean_n.expect("a scratch force"),
            from_data.scratch_force_mean_n.expect("a scratch force"),
        );
        let (cw, cg) = (
            by_label.scratch_contact_s.unwrap(),
            from_data.scratch_contact_s.unwrap(),
        );
        eprintln!("scratch {i}: mean {want:.4} / {got:.4} N, contact {cw:.3} / {cg:.3} s");
        assert!(
            (got - want).abs() <= 0.05 * want,
            "trial {i}: {got} vs {want} N"
        );
        assert!((cg - cw).abs() <= 0.1, "trial {i}: contact {cg} vs {cw} s");
    }
}
