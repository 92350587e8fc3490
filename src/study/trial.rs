//! `trials.csv`: one row per attempt at a trial (docs/formats/trials-csv.md). Empty metric
//! cells are absent values (the event did not happen), never zeros.

use super::metrics::{METRIC_NAMES, TrialMetrics};
use super::protocol::{Condition, Outcome, TrialSpec};
use std::path::{Path, PathBuf};

/// One attempt at one trial, as `trials.csv` stores it.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialRow {
    pub participant: u32,
    pub block: usize,
    pub trial: usize,
    /// 1, or 2 for the repeat of a failed first attempt.
    pub attempt: u32,
    pub condition: Condition,
    pub object: String,
    pub variation: u64,
    /// Trials sharing a pair id are compared paired.
    pub pair: Option<usize>,
    pub outcome: Outcome,
    /// This failed attempt was reset and repeated (the next row is the repeat).
    pub repeated: bool,
    /// The take, relative to the study directory.
    pub take: String,
    pub metrics: TrialMetrics,
}

impl TrialRow {
    /// The row of one attempt at `spec`, measured (the offline study and the live one write
    /// the same rows); a failed first attempt is marked as repeated.
    pub fn of_attempt(
        participant: u32,
        spec: &TrialSpec,
        attempt: u32,
        outcome: Outcome,
        take: String,
        metrics: TrialMetrics,
    ) -> Self {
        Self {
            participant,
            block: spec.block,
            trial: spec.trial,
            attempt,
            condition: spec.condition,
            object: spec.object.clone(),
            variation: spec.variation_for_attempt(attempt),
            pair: spec.pair,
            repeated: attempt == 1 && !outcome.is_ok(),
            outcome,
            take,
            metrics,
        }
    }
}

/// Column names before the metrics.
pub const LEAD_COLUMNS: [&str; 10] = [
    "participant",
    "block",
    "trial",
    "attempt",
    "condition",
    "object",
    "variation",
    "pair",
    "outcome",
    "repeated",
];

#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    #[error("{path}: {why}")]
    Io { path: PathBuf, why: String },
    #[error("{path}: line {line}: {why}; fix the file or re-run `graspxr study run`")]
    Bad {
        path: PathBuf,
        line: u64,
        why: String,
    },
}

fn header() -> Vec<&'static str> {
    let mut h: Vec<&str> = LEAD_COLUMNS.to_vec();
    h.push("take");
    h.extend(METRIC_NAMES);
    h
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(String::new, |x| format!("{x}"))
}

pub fn write_csv(path: &Path, rows: &[TrialRow]) -> Result<(), CsvError> {
    let io = |e: &dyn std::fmt::Display| CsvError::Io {
        path: path.to_path_buf(),
        why: format!("cannot write: {e} (check the directory exists and is writable)"),
    };
    let mut w = csv::Writer::from_path(path).map_err(|e| io(&e))?;
    w.write_record(header()).map_err(|e| io(&e))?;
    for r in rows {
        let mut rec = vec![
            r.participant.to_string(),
            r.block.to_string(),
            r.trial.to_string(),
            r.attempt.to_string(),
            r.condition.name().to_string(),
            r.object.clone(),
            r.variation.to_string(),
            r.pair.map_or_else(String::new, |p| p.to_string()),
            r.outcome.label(),
            if r.repeated { "yes" } else { "no" }.to_string(),
            r.take.clone(),
        ];
        rec.extend(METRIC_NAMES.iter().map(|m| fmt_opt(r.metrics.get(m))));
        w.write_record(&rec).map_err(|e| io(&e))?;
    }
    w.flush().map_err(|e| io(&e))
}

pub fn read_csv(path: &Path) -> Result<Vec<TrialRow>, CsvError> {
    let mut rd = csv::Reader::from_path(path).map_err(|e| CsvError::Io {
        path: path.to_path_buf(),
        why: format!("{e} (run `graspxr study run` first, or pass the directory it wrote)"),
    })?;
    let cols: Vec<String> = rd
        .headers()
        .map_err(|e| CsvError::Bad {
            path: path.to_path_buf(),
            line: 1,
            why: e.to_string(),
        })?
        .iter()
        .map(str::to_string)
        .collect();
    for need in LEAD_COLUMNS {
        if !cols.iter().any(|c| c == need) {
            return Err(CsvError::Bad {
                path: path.to_path_buf(),
                line: 1,
                why: format!("no `{need}` column"),
            });
        }
    }
    let mut rows = Vec::new();
    for (i, rec) in rd.records().enumerate() {
        let line = i as u64 + 2;
        let bad = |why: String| CsvError::Bad {
            path: path.to_path_buf(),
            line,
            why,
        };
        let rec = rec.map_err(|e| bad(e.to_string()))?;
        let get = |name: &str| -> &str {
            cols.iter()
                .position(|c| c == name)
                .and_then(|j| rec.get(j))
                .unwrap_or("")
        };
        let num = |name: &str| -> Result<u64, CsvError> {
            get(name)
                .parse::<u64>()
                .map_err(|_| bad(format!("`{name}` is `{}`, not a whole number", get(name))))
        };
        let condition = Condition::parse(get("condition"))
            .ok_or_else(|| bad(format!("unknown condition `{}`", get("condition"))))?;
        let mut metrics = TrialMetrics::default();
        for m in METRIC_NAMES {
            let cell = get(m).trim();
            if cell.is_empty() {
                continue;
            }
            let v: f64 = cell
                .parse()
                .map_err(|_| bad(format!("`{m}` is `{cell}`, not a number")))?;
            metrics.set(m, Some(v));
        }
        rows.push(TrialRow {
            participant: num("participant")? as u32,
            block: num("block")? as usize,
            trial: num("trial")? as usize,
            attempt: num("attempt")? as u32,
            condition,
            object: get("object").to_string(),
            variation: num("variation")?,
            pair: match get("pair") {
                "" => None,
                _ => Some(num("pair")? as usize),
            },
            outcome: Outcome::parse(get("outcome")),
            repeated: get("repeated") == "yes",
            take: get("take").to_string(),
            metrics,
        });
    }
    Ok(rows)
}
