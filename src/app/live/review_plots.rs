//! A study report's figures for the review panel (`run --study-results DIR`): every
//! `DIR/plots/*.png` and every figure `report.json` lists, decoded once when the study is
//! opened (never on the frame thread's per-frame path), so the panel only uploads pixels.
//!
//! A figure that is missing, unreadable or not a PNG becomes a one-line message naming the
//! file, shown in the panel where the figure would be: reviewing the numbers must not depend
//! on every figure having been written.

use crate::ui::{PlotPixels, StudyPlot};
use std::path::Path;

/// Larger files are not figures `graspxr study report` writes (those are ~50 kB).
const MAX_PNG_BYTES: u64 = 64 << 20;

/// The figures of the study in `dir`, by file name. Nothing when the study has neither a
/// `plots` folder nor a `report.json` listing figures; one message when it has no figures.
pub fn load_study_plots(dir: &Path) -> Vec<StudyPlot> {
    let plots_dir = dir.join("plots");
    let mut names: Vec<String> = Vec::new();
    match std::fs::read_dir(&plots_dir) {
        Ok(entries) => {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if name.to_ascii_lowercase().ends_with(".png") {
                    names.push(name);
                }
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => {
            return vec![StudyPlot {
                name: "plots".into(),
                image: Err(format!(
                    "{}: {e}; make it readable or re-run `graspxr study report {}`",
                    plots_dir.display(),
                    dir.display()
                )),
            }];
        }
    }
    // What the report says it wrote: a listed figure that is gone is reported, not skipped.
    for listed in listed_plots(dir) {
        if !names.contains(&listed) {
            names.push(listed);
        }
    }
    names.sort();
    if names.is_empty() && (plots_dir.is_dir() || dir.join("report.json").is_file()) {
        return vec![StudyPlot {
            name: "plots".into(),
            image: Err(format!(
                "{}: no figures; run `graspxr study report {}`",
                plots_dir.display(),
                dir.display()
            )),
        }];
    }
    names
        .into_iter()
        .map(|name| {
            let image = decode(&plots_dir.join(&name), dir);
            StudyPlot { name, image }
        })
        .collect()
}

/// File names under `plots/` that `report.json`'s `plots` lists (none without a readable
/// report: the folder's contents are what is shown then).
fn listed_plots(dir: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(dir.join("report.json")) else {
        return Vec::new();
    };
    let Ok(json) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Vec::new();
    };
    json.get("plots")
        .and_then(|p| p.as_array())
        .into_iter()
        .flatten()
        .filter_map(|p| p.as_str())
        .filter_map(|p| p.strip_prefix("plots/"))
        .filter(|n| !n.contains('/') && !n.contains('\\'))
        .map(str::to_string)
        .collect()
}

fn decode(path: &Path, dir: &Path) -> Result<PlotPixels, String> {
    let fix = format!("re-run `graspxr study report {}`", dir.display());
    let meta = std::fs::metadata(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::NotFound {
            format!("{}: missing (report.json lists it); {fix}", path.display())
        } else {
            format!("{}: {e}; {fix}", path.display())
        }
    })?;
    if meta.len() > MAX_PNG_BYTES {
        return Err(format!(
            "{}: {} MB, too large for a figure; {fix}",
            path.display(),
            meta.len() >> 20
        ));
    }
    let bytes = std::fs::read(path).map_err(|e| format!("{}: {e}; {fix}", path.display()))?;
    let (w, h, rgba) = crate::render::material::decode_png_rgba8(&bytes)
        .map_err(|e| format!("{}: {}; {fix}", path.display(), one_line(&e)))?;
    if w == 0 || h == 0 {
        return Err(format!("{}: an empty image; {fix}", path.display()));
    }
    let image = egui::ColorImage::from_rgba_unmultiplied([w as usize, h as usize], &rgba);
    Ok(PlotPixels::new(image))
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!(
            "graspxr-review-plots-{name}-{}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(d.join("plots")).unwrap();
        d
    }

    #[test]
    fn figures_decode_and_bad_ones_become_one_line_messages() {
        let d = dir("mixed");
        // 400 × 100: left half red, right half blue.
        let px: Vec<u8> = (0..100 * 400)
            .flat_map(|k| {
                if k % 400 < 200 {
                    [200, 20, 30, 255]
                } else {
                    [20, 40, 210, 255]
                }
            })
            .collect();
        crate::render::output::write_png(&d.join("plots/good.png"), 400, 100, &px).unwrap();
        std::fs::write(d.join("plots/broken.png"), b"\x89PNG\r\n\x1a\nnot really").unwrap();
        std::fs::write(d.join("plots/notes.txt"), b"ignored").unwrap();
        std::fs::write(
            d.join("report.json"),
            r#"{"plots": ["plots/good.png", "plots/gone.png"]}"#,
        )
        .unwrap();
        let plots = load_study_plots(&d);
        let names: Vec<&str> = plots.iter().map(|p| p.name.as_str()).collect();
        assert_eq!(names, ["broken.png", "gone.png", "good.png"]);
        for (k, file) in [(0, "broken.png"), (1, "gone.png")] {
            let e = plots[k].image.as_ref().unwrap_err();
            assert!(e.contains(file) && !e.contains('\n'), "{e}");
            assert!(e.contains("graspxr study report"), "{e}");
        }
        assert!(plots[1].image.as_ref().unwrap_err().contains("missing"));
        let good = plots[2].image.as_ref().unwrap();
        assert_eq!(good.size(), [400, 100]);
        // Levels 400, 200 wide (160 is the floor), each an area average of the one above.
        let widths: Vec<usize> = good.levels.iter().map(|l| l.width()).collect();
        assert_eq!(widths, [400, 200]);
        let half = &good.levels[1];
        assert_eq!(half.pixels[0].to_array(), [200, 20, 30, 255]);
        assert_eq!(half.pixels[150].to_array(), [20, 40, 210, 255]);
        assert_eq!(good.level_for(340.0), 0);
        assert_eq!(good.level_for(180.0), 1);
        assert_eq!(good.level_for(900.0), 0);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_study_without_figures_says_so_and_one_without_a_report_shows_nothing() {
        let d = dir("empty");
        let plots = load_study_plots(&d);
        assert_eq!(plots.len(), 1);
        let e = plots[0].image.as_ref().unwrap_err();
        assert!(
            e.contains("no figures") && e.contains("graspxr study report"),
            "{e}"
        );
        std::fs::remove_dir_all(d.join("plots")).unwrap();
        assert!(load_study_plots(&d).is_empty());
        let _ = std::fs::remove_dir_all(&d);
    }
}
