//! `events.jsonl` in `GRASPXR_XR_OUT`: one JSON object per line, written with one
//! `write` per line on an unbuffered file, so a test can read it while the app runs and
//! whatever was logged survives a crash of the app.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

/// The first instance of a process truncates the log; later ones (same process) append.
static TRUNCATED: AtomicBool = AtomicBool::new(false);

pub(crate) struct EventsLog {
    file: File,
}

impl EventsLog {
    pub(crate) fn open(dir: &Path) -> std::io::Result<EventsLog> {
        std::fs::create_dir_all(dir)?;
        let first = !TRUNCATED.swap(true, Ordering::SeqCst);
        let mut o = OpenOptions::new();
        o.create(true);
        if first {
            o.write(true).truncate(true)
        } else {
            o.append(true)
        };
        Ok(EventsLog {
            file: o.open(dir.join("events.jsonl"))?,
        })
    }

    /// Writes `{"t_s":…,"frame":…, <fields>}` as one line.
    pub(crate) fn write(&mut self, t_s: f64, frame: u64, fields: serde_json::Value) {
        let mut obj = serde_json::Map::new();
        obj.insert("t_s".into(), serde_json::json!(t_s));
        obj.insert("frame".into(), serde_json::json!(frame));
        if let serde_json::Value::Object(m) = fields {
            obj.extend(m);
        }
        let mut line = serde_json::Value::Object(obj).to_string();
        line.push('\n');
        if let Err(e) = self.file.write_all(line.as_bytes()) {
            eprintln!("graspxr-xr-runtime: cannot write events.jsonl: {e}");
        }
    }
}
