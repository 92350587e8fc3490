//! The paper's user study (§6.2) as protocols: which trials a participant does, in which
//! order, under which condition, and what happens when a trial fails.
//!
//! One [`Protocol`] drives both the offline simulated participant (`graspxr study run`) and a
//! person in a live session ([`Session`]): the trial list is made up front from a seed, so a
//! live participant and the simulation see the same design.
//!
//! Design, as the paper describes it:
//! * blocks of 10 trials;
//! * Tasks 1–3: haptic feedback alternates per block, and whether the first block has it is
//!   counterbalanced across participants (even participant numbers start with haptics);
//! * Task 4: haptics always on; in a random half of each block the hand is adaptively
//!   shaped, the other half uses θ_d. Training grasps (block 0) come first: their samples
//!   make the object's model, and no test metric is measured on them;
//! * a failed trial is reset and repeated once, and both attempts are kept.
//!
//! Pairing: trials are made in pairs that share a *variation* (the seed of the simulated
//! participant's trial-to-trial variation: approach, speed, timing), one per condition. For
//! Task 4 both halves of a pair are in the same block; for Tasks 1–3 the haptics block and
//! the no-haptics block next to it hold the same variations in different orders. A
//! simulated participant then performs the same approach under both conditions, which makes
//! paired tests possible; a person's trials pair by position the same way.

use rand::seq::SliceRandom;
use rand::{Rng as _, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Trials per block (§6.2).
pub const BLOCK_TRIALS: usize = 10;
/// Training grasps before Task 4's blocks (their samples shape the adaptive trials).
pub const TRAINING_TRIALS: usize = 6;

/// One of the paper's four tasks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum StudyTask {
    /// Task 1: lift a 100 g or 300 g block and put it back (GF/LF).
    Lift,
    /// Task 2: scratch a surface as lightly as possible with one fingertip.
    Scratch,
    /// Task 3: tap a block once on a raised platform.
    Tap,
    /// Task 4: lift a concave object with and without adaptive shaping.
    Adapt,
}

impl StudyTask {
    pub const ALL: [StudyTask; 4] = [Self::Lift, Self::Scratch, Self::Tap, Self::Adapt];

    /// The task by its number in the paper (1–4).
    pub fn from_number(n: u32) -> Option<Self> {
        Self::ALL.get((n as usize).checked_sub(1)?).copied()
    }

    pub fn number(self) -> u32 {
        match self {
            Self::Lift => 1,
            Self::Scratch => 2,
            Self::Tap => 3,
            Self::Adapt => 4,
        }
    }

    /// The shipped scene the paper's task uses, relative to the repository root.
    pub fn default_scene(self) -> &'static str {
        match self {
            Self::Lift => "assets/scenes/lift-block.toml",
            Self::Scratch => "assets/scenes/scratch.toml",
            Self::Tap => "assets/scenes/tap.toml",
            Self::Adapt => "assets/scenes/hourglass.toml",
        }
    }

    /// The two conditions compared, (a, b): effects are (a − b) / b.
    pub fn conditions(self) -> (Condition, Condition) {
        match self {
            Self::Adapt => (Condition::Adaptive, Condition::Default),
            _ => (Condition::Haptics, Condition::NoHaptics),
        }
    }

    /// What the participant is told before the first trial (the condition is not named).
    pub fn instructions(self) -> &'static str {
        match self {
            Self::Lift => {
                "Grasp the block shown, lift it about 10 cm, hold it still, then put it back where it was and let go."
            }
            Self::Scratch => {
                "With one fingertip, scratch across the surface as lightly as you can for at least one second."
            }
            Self::Tap => {
                "Grasp the block shown, tap it once on the raised platform, then put it back where it was."
            }
            Self::Adapt => {
                "Grasp the object, lift it about 10 cm, hold it still, then put it back and let go."
            }
        }
    }
}

/// The condition a trial runs under. Names are contracts (`trials.csv`, `report.json`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    Haptics,
    NoHaptics,
    /// Task 4: θ from the object's shaping model 𝒜 (eq 18).
    Adaptive,
    /// Task 4: the default shape θ_d.
    Default,
    /// Task 4's training grasps (haptics on): they supply the samples; each is shaped by the
    /// model of the training grasps before it (the first by θ_d), and no test metric uses them.
    Training,
}

impl Condition {
    pub fn name(self) -> &'static str {
        match self {
            Self::Haptics => "haptics",
            Self::NoHaptics => "no_haptics",
            Self::Adaptive => "adaptive",
            Self::Default => "default",
            Self::Training => "training",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        [
            Self::Haptics,
            Self::NoHaptics,
            Self::Adaptive,
            Self::Default,
            Self::Training,
        ]
        .into_iter()
        .find(|c| c.name() == s)
    }

    /// Whether the devices render force in this condition.
    pub fn haptics(self) -> bool {
        self != Self::NoHaptics
    }

    /// Whether the hand is shaped by the object's model.
    pub fn adaptive(self) -> bool {
        self == Self::Adaptive
    }
}

/// One planned trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialSpec {
    /// 0 for Task 4's training grasps, then 1, 2, ….
    pub block: usize,
    /// 1-based position in its block.
    pub trial: usize,
    pub condition: Condition,
    /// Name of the scene object the trial acts on.
    pub object: String,
    /// Seed of the participant's trial-to-trial variation.
    pub variation: u64,
    /// Trials with the same pair id share a variation, one per compared condition.
    pub pair: Option<usize>,
}

impl TrialSpec {
    /// Stable id used for file names: `b01-t03`.
    pub fn id(&self) -> String {
        format!("b{:02}-t{:02}", self.block, self.trial)
    }

    /// The variation of a repeat attempt: the trial is reset, and a person does not repeat
    /// a movement exactly, so the repeat gets its own (deterministic) variation.
    pub fn variation_for_attempt(&self, attempt: u32) -> u64 {
        if attempt <= 1 {
            self.variation
        } else {
            ChaCha8Rng::seed_from_u64(self.variation ^ (u64::from(attempt) << 56)).random()
        }
    }
}

/// A participant's whole session of one task.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Protocol {
    pub task: StudyTask,
    pub participant: u32,
    pub seed: u64,
    /// Training trials first (block 0), then the blocks in order.
    pub trials: Vec<TrialSpec>,
}

/// Why a protocol could not be made.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ProtocolError {
    #[error("--trials {0}: a protocol needs at least 2 trials (one per condition)")]
    TooFew(usize),
    #[error("the scene has no object for the task to act on; list one in [task] targets")]
    NoObject,
}

impl Protocol {
    /// The protocol for `task` with `n_trials` test trials (rounded up to an even number so
    /// every trial has its pair) over `objects` (balanced within each block), seeded.
    pub fn generate(
        task: StudyTask,
        objects: &[String],
        n_trials: usize,
        seed: u64,
        participant: u32,
    ) -> Result<Self, ProtocolError> {
        if n_trials < 2 {
            return Err(ProtocolError::TooFew(n_trials));
        }
        if objects.is_empty() {
            return Err(ProtocolError::NoObject);
        }
        let mut rng = Rng(ChaCha8Rng::seed_from_u64(seed));
        let n = n_trials.div_ceil(2) * 2;
        let mut trials = Vec::with_capacity(n + TRAINING_TRIALS);
        // Balanced within a block: a cycle through the objects (the order is shuffled).
        let pick_object =
            |i: usize, k: usize| -> String { objects[(i + k) % objects.len()].clone() };
        if task == StudyTask::Adapt {
            for t in 0..TRAINING_TRIALS {
                trials.push(TrialSpec {
                    block: 0,
                    trial: t + 1,
                    condition: Condition::Training,
                    object: objects[t % objects.len()].clone(),
                    variation: rng.next(),
                    pair: None,
                });
            }
        }
        let (a, b) = task.conditions();
        let mut pair_id = 0usize;
        let mut done = 0usize;
        let mut block = 1usize;
        let object_offset = (rng.next() % objects.len() as u64) as usize;
        while done < n {
            let left = n - done;
            if task == StudyTask::Adapt {
                // One block: random half adaptive, pairs inside the block.
                let size = left.min(BLOCK_TRIALS);
                let pairs = size / 2;
                let mut slots: Vec<TrialSpec> = Vec::with_capacity(size);
                for p in 0..pairs {
                    let variation = rng.next();
                    let object = pick_object(p, object_offset);
                    for c in [a, b] {
                        slots.push(TrialSpec {
                            block,
                            trial: 0,
                            condition: c,
                            object: object.clone(),
                            variation,
                            pair: Some(pair_id),
                        });
                    }
                    pair_id += 1;
                }
                rng.shuffle(&mut slots);
                for (i, s) in slots.iter_mut().enumerate() {
                    s.trial = i + 1;
                }
                done += slots.len();
                trials.extend(slots);
                block += 1;
            } else {
                // Two blocks, one per condition, sharing variations in different orders.
                let size = (left / 2).clamp(1, BLOCK_TRIALS);
                let first_haptics = participant.is_multiple_of(2);
                let ((c1, c2), first_pair) = (if first_haptics { (a, b) } else { (b, a) }, pair_id);
                let base: Vec<(u64, String)> = (0..size)
                    .map(|i| (rng.next(), pick_object(i, object_offset)))
                    .collect();
                // Conditions alternate per block through the session: c1 c2 c1 c2 …
                for c in [c1, c2] {
                    let mut order: Vec<usize> = (0..size).collect();
                    rng.shuffle(&mut order);
                    for (t, &i) in order.iter().enumerate() {
                        trials.push(TrialSpec {
                            block,
                            trial: t + 1,
                            condition: c,
                            object: base[i].1.clone(),
                            variation: base[i].0,
                            pair: Some(first_pair + i),
                        });
                    }
                    block += 1;
                }
                pair_id += size;
                done += 2 * size;
            }
        }
        Ok(Self {
            task,
            participant,
            seed,
            trials,
        })
    }

    /// The test trials (not Task 4's training grasps).
    pub fn tests(&self) -> impl Iterator<Item = &TrialSpec> {
        self.trials.iter().filter(|t| t.block > 0)
    }
}

/// How one attempt at a trial ended.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Outcome {
    Ok,
    Failed(String),
}

impl Outcome {
    pub fn is_ok(&self) -> bool {
        matches!(self, Self::Ok)
    }

    /// `ok` or `failed: reason` (the `trials.csv` column).
    pub fn label(&self) -> String {
        match self {
            Self::Ok => "ok".to_string(),
            Self::Failed(why) => format!("failed: {why}"),
        }
    }

    pub fn parse(s: &str) -> Self {
        match s.strip_prefix("failed:") {
            Some(why) => Self::Failed(why.trim().to_string()),
            None if s.trim() == "ok" => Self::Ok,
            None => Self::Failed(s.trim().to_string()),
        }
    }
}

/// Runs every trial of `protocol` through `attempt(spec, attempt_number)` with the
/// reset-and-repeat-once rule, and returns each attempt's result in protocol order. The
/// trials are independent of each other (each builds its own world and participant), so
/// they run on `threads` worker threads; the order of the results does not depend on it.
pub fn run_all<R: Send>(
    protocol: &Protocol,
    specs: &[TrialSpec],
    threads: usize,
    attempt: impl Fn(&TrialSpec, u32) -> (Outcome, R) + Sync,
) -> Vec<(TrialSpec, u32, Outcome, R)> {
    let _ = protocol;
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::with_capacity(specs.len() * 2));
    std::thread::scope(|s| {
        for _ in 0..threads.max(1) {
            s.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(spec) = specs.get(i) else { break };
                    let mut out = Vec::with_capacity(2);
                    for n in 1..=2u32 {
                        let (o, r) = attempt(spec, n);
                        let ok = o.is_ok();
                        out.push((i, spec.clone(), n, o, r));
                        if ok {
                            break;
                        }
                    }
                    results
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .extend(out);
                }
            });
        }
    });
    let mut all = results
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    all.sort_by_key(|(i, _, n, _, _)| (*i, *n));
    all.into_iter()
        .map(|(_, s, n, o, r)| (s, n, o, r))
        .collect()
}

/// A live participant's progress through a protocol: the trial to do now, its attempt,
/// and what comes next after an outcome. The study panel shows [`Session::display`], which
/// never names the condition.
#[derive(Clone, Debug)]
pub struct Session {
    pub protocol: Protocol,
    index: usize,
    attempt: u32,
    /// (trial index, attempt, outcome) in the order they happened.
    pub log: Vec<(usize, u32, Outcome)>,
}

/// What the participant sees.
#[derive(Clone, Debug, PartialEq)]
pub struct SessionDisplay {
    pub instructions: &'static str,
    /// "Trial 3 of 10, block 2 of 4" (no condition).
    pub counter: String,
    pub repeat: bool,
    pub finished: bool,
}

impl Session {
    pub fn new(protocol: Protocol) -> Self {
        Self {
            protocol,
            index: 0,
            attempt: 1,
            log: Vec::new(),
        }
    }

    /// The trial to perform now and its attempt number; `None` when the session is over.
    pub fn current(&self) -> Option<(&TrialSpec, u32)> {
        self.protocol
            .trials
            .get(self.index)
            .map(|t| (t, self.attempt))
    }

    /// Records the current attempt's outcome: a first failure repeats the trial once, then
    /// the session moves on.
    pub fn finish(&mut self, outcome: Outcome) {
        if self.index >= self.protocol.trials.len() {
            return;
        }
        let ok = outcome.is_ok();
        self.log.push((self.index, self.attempt, outcome));
        if !ok && self.attempt == 1 {
            self.attempt = 2;
        } else {
            self.index += 1;
            self.attempt = 1;
        }
    }

    pub fn display(&self) -> SessionDisplay {
        let blocks = self.protocol.trials.last().map_or(0, |t| t.block);
        match self.current() {
            None => SessionDisplay {
                instructions: self.protocol.task.instructions(),
                counter: "All trials done, thank you.".to_string(),
                repeat: false,
                finished: true,
            },
            Some((t, attempt)) => {
                let in_block = self
                    .protocol
                    .trials
                    .iter()
                    .filter(|u| u.block == t.block)
                    .count();
                let counter = if t.block == 0 {
                    format!("Practice grasp {} of {in_block}", t.trial)
                } else {
                    format!(
                        "Trial {} of {in_block}, block {} of {blocks}",
                        t.trial, t.block
                    )
                };
                SessionDisplay {
                    instructions: self.protocol.task.instructions(),
                    counter,
                    repeat: attempt > 1,
                    finished: false,
                }
            }
        }
    }
}

/// The protocol's generator: ChaCha8 gives the same numbers on every platform and build,
/// so a seed reproduces its protocol anywhere.
struct Rng(ChaCha8Rng);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0.random()
    }

    fn shuffle<T>(&mut self, v: &mut [T]) {
        v.shuffle(&mut self.0);
    }
}
