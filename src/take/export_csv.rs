//! CSV export for analysis tools (pandas, R, spreadsheets): one row per sample at a fixed
//! rate, one column per scalar; column list in `docs/formats/take.md`, "CSV export".
//!
//! Takes run at the haptic rate (~1 kHz); the paper's study analysis uses 100 Hz, so rows are
//! resampled by *nearest previous* frame (sample-and-hold) rather than interpolated: every
//! value in the CSV is one that the loop actually produced, which matters for contact flags
//! and for forces that jump at contact onset.

use super::TakeError;
use super::format::Take;
use crate::grasp::MAX_FINGERS;
use crate::grasp::shape::Morphology;
use crate::record::{MAX_OBJECTS, TickRecord};
use std::fmt::Write as _;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::Path;

/// The paper's study rate (§7).
pub const DEFAULT_CSV_RATE_HZ: f64 = 100.0;

/// A frame at `time_s` counts as "previous" for a sample time up to this much earlier, so
/// that sample k/100 s picks the frame stamped k·15/1500 s despite rounding.
const TIME_TOLERANCE_S: f64 = 1e-9;

/// Column names of [`export_csv`] for this take's header, in order.
pub fn csv_columns(take: &Take) -> Vec<String> {
    let mut c: Vec<String> = ["time_s", "tick"].map(String::from).to_vec();
    for p in ["thumb", "index"] {
        c.extend(["x", "y", "z"].map(|a| format!("{p}_{a}")));
    }
    c.extend(["x", "y", "z", "qx", "qy", "qz", "qw"].map(|a| format!("grasper_{a}")));
    c.push("aperture".into());
    for f in finger_labels(take) {
        for q in ["ref", "compliant", "force"] {
            c.extend(["x", "y", "z"].map(|a| format!("{f}_{q}_{a}")));
        }
        c.push(format!("{f}_force_mag"));
        c.push(format!("{f}_in_contact"));
        c.push(format!("{f}_contact_object"));
    }
    for d in ["thumb", "index"] {
        c.extend(["x", "y", "z"].map(|a| format!("device_{d}_f{a}")));
    }
    for o in object_labels(take) {
        c.extend(["x", "y", "z", "qx", "qy", "qz", "qw"].map(|a| format!("{o}_{a}")));
    }
    c
}

/// Writes `take` to `path` sampled at `rate_hz` (use [`DEFAULT_CSV_RATE_HZ`]) from the first
/// frame's time to the last; returns the number of data rows (header row not counted).
pub fn export_csv(take: &Take, path: impl AsRef<Path>, rate_hz: f64) -> Result<usize, TakeError> {
    let path = path.as_ref();
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(TakeError::InvalidInput {
            path: path.to_path_buf(),
            reason: format!("CSV rate {rate_hz} Hz must be finite and > 0 (the study uses 100)"),
        });
    }
    let write_err = |source| TakeError::Write {
        path: path.to_path_buf(),
        source,
    };
    let mut out = BufWriter::new(File::create(path).map_err(write_err)?);
    writeln!(out, "{}", csv_columns(take).join(",")).map_err(write_err)?;
    let fingers = take.header.fingers.min(MAX_FINGERS);
    let objects = take.header.objects.len().min(MAX_OBJECTS);
    let frames = &take.frames;
    let mut rows = 0;
    if let (Some(first), Some(last)) = (frames.first(), frames.last()) {
        let t0 = first.time_s;
        let span = (last.time_s - t0) * rate_hz;
        let count = if span.is_finite() && span >= 0.0 {
            (span + 1e-6).floor() as usize + 1
        } else {
            1
        };
        let mut line = String::new();
        let mut j = 0;
        for k in 0..count {
            let t = t0 + k as f64 / rate_hz;
            while j + 1 < frames.len() && frames[j + 1].time_s <= t + TIME_TOLERANCE_S {
                j += 1;
            }
            line.clear();
            write_row(&mut line, t, &frames[j], fingers, objects);
            out.write_all(line.as_bytes()).map_err(write_err)?;
            rows += 1;
        }
    }
    out.flush().map_err(write_err)?;
    Ok(rows)
}

fn write_row(line: &mut String, t: f64, r: &TickRecord, fingers: usize, objects: usize) {
    let mut v = |x: f64| {
        let _ = write!(line, "{x},");
    };
    v(t);
    v(r.tick as f64);
    for p in [r.input.thumb, r.input.index] {
        p.to_array().into_iter().for_each(&mut v);
    }
    let g = &r.output.grasper;
    g.pose.translation.to_array().into_iter().for_each(&mut v);
    g.pose.rotation.to_array().into_iter().for_each(&mut v);
    v(g.aperture);
    let o = &r.output;
    for i in 0..fingers {
        o.reference[i]
            .translation
            .to_array()
            .into_iter()
            .for_each(&mut v);
        o.compliant[i]
            .translation
            .to_array()
            .into_iter()
            .for_each(&mut v);
        let f = o.wrenches[i].force;
        f.to_array().into_iter().for_each(&mut v);
        v(f.length());
        let contact = if i < o.n { o.contacts[i] } else { None };
        v(if contact.is_some() { 1.0 } else { 0.0 });
        v(contact.map_or(-1.0, |c| c.object as f64));
    }
    for f in r.applied_forces {
        f.to_array().into_iter().for_each(&mut v);
    }
    for p in &r.objects[..objects] {
        p.translation.to_array().into_iter().for_each(&mut v);
        p.rotation.to_array().into_iter().for_each(&mut v);
    }
    line.pop();
    line.push('\n');
}

/// `f{i}_{name}` when the header's hand is a built-in morphology with that many fingers,
/// else `f{i}`.
fn finger_labels(take: &Take) -> Vec<String> {
    let n = take.header.fingers.min(MAX_FINGERS);
    let names = Morphology::ALL
        .into_iter()
        .find(|m| m.name() == take.header.hand && m.fingers() == n)
        .map(|m| m.finger_names());
    (0..n)
        .map(|i| match names {
            Some(names) => format!("f{i}_{}", sanitize(names[i])),
            None => format!("f{i}"),
        })
        .collect()
}

fn object_labels(take: &Take) -> Vec<String> {
    take.header
        .objects
        .iter()
        .take(MAX_OBJECTS)
        .enumerate()
        .map(|(j, o)| format!("o{j}_{}", sanitize(&o.name)))
        .collect()
}

/// Keeps names safe as CSV header cells and as identifiers in analysis scripts.
fn sanitize(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect()
}
