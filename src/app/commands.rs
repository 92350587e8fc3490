//! The offline commands, wired from their parsed arguments: what each opens (take, scene,
//! world, devices), which app function it runs, and the lines it prints. `main.rs` parses
//! and dispatches; `graspxr run` lives in [`super::run`]. `bench` picks its case here: the
//! kernels in [`crate::bench`], the loop and the renderer in [`super::loop_bench`] and
//! [`super::render_bench`].

use std::path::{Path, PathBuf};
use std::time::Instant;

use crate::app::{calibrate, demo, render_take, retarget};
use crate::grasp::shape::Morphology;
use crate::render::{Camera, Layers};
use crate::take::format::Take;

type BoxError = Box<dyn std::error::Error + Send + Sync>;

/// Why a command failed: the module's own one-line error, or a usage error naming the fix.
#[derive(Debug, thiserror::Error)]
pub enum CommandError {
    /// A step failed; `what` says which file or step, the source why (shown after it by
    /// the error chain, as `graspxr: what: why`).
    #[error("{what}")]
    In {
        what: String,
        #[source]
        source: BoxError,
    },
    #[error(transparent)]
    Failed(BoxError),
    /// Arguments that do not fit together; the message names the fix.
    #[error("{0}")]
    Usage(String),
}

macro_rules! failed_from {
    ($($t:ty),* $(,)?) => {
        $(impl From<$t> for CommandError {
            fn from(e: $t) -> Self {
                CommandError::Failed(Box::new(e))
            }
        })*
    };
}

failed_from!(
    crate::take::TakeError,
    crate::app::demo::DemoError,
    crate::app::render_take::RenderTakeError,
    crate::app::calibrate::CalibrateError,
    crate::audio::AudioError,
    crate::hand::HandError,
    crate::sim::SimError,
    crate::sim::scene::SceneError,
    crate::xr::XrError,
    crate::bench::BenchError,
);

/// Adds what was being done to an error.
trait Context<T> {
    fn in_(self, what: impl FnOnce() -> String) -> Result<T, CommandError>;
}

impl<T, E: std::error::Error + Send + Sync + 'static> Context<T> for Result<T, E> {
    fn in_(self, what: impl FnOnce() -> String) -> Result<T, CommandError> {
        self.map_err(|e| CommandError::In {
            what: what(),
            source: Box::new(e),
        })
    }
}

/// A shipped scene by file name: relative to the working directory, else to the source tree
/// this binary was built from (so `graspxr demo` works from any folder of a clone).
pub fn shipped_scene(file: &str) -> PathBuf {
    let local = PathBuf::from("assets/scenes").join(file);
    if local.exists() {
        return local;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenes")
        .join(file)
}

/// The scene a take was recorded in: the one given, else the shipped scene of its name.
pub fn take_scene(take: &Path, scene: Option<PathBuf>) -> Result<PathBuf, CommandError> {
    if let Some(s) = scene {
        return Ok(s);
    }
    let t = Take::open(take)?;
    Ok(shipped_scene(&format!("{}.toml", t.header.scene)))
}

/// `graspxr calibrate`.
pub struct CalibrateRequest {
    pub pairs: Option<PathBuf>,
    pub out: Option<PathBuf>,
    pub points: usize,
    pub device: String,
    pub device_script: Option<PathBuf>,
    /// Which arms for `--device phantom` / `dhd` (as `run` takes them).
    pub arms: crate::app::arms::ArmArgs,
}

/// Solves from a pairs file, or records the pairs live with the tracked right controller
/// as the reference; saves the calibration and prints its report line.
pub fn calibrate(req: CalibrateRequest) -> Result<(), CommandError> {
    let out = match req.out {
        Some(o) => o,
        None => calibrate::default_path().ok_or_else(|| {
            CommandError::Usage(
                "no $XDG_CONFIG_HOME or $HOME to put the calibration in; pass --out FILE".into(),
            )
        })?,
    };
    if req.points < calibrate::MIN_PAIRS {
        return Err(CommandError::Usage(format!(
            "--points {}: a calibration needs at least {} points",
            req.points,
            calibrate::MIN_PAIRS
        )));
    }
    let cal = match req.pairs {
        Some(pairs) => calibrate::solve(&calibrate::read_pairs_csv(&pairs)?, &req.device)?,
        None => {
            crate::app::device_choice::calibration_device(&req.device)?;
            // Live: the right controller through OpenXR is the reference, the haptic device
            // is read at every frame; the trigger records a pair.
            let system = crate::app::headset::probe(&[]).map_err(|e| {
                CommandError::Usage(format!(
                    "live calibration needs the tracked controller: {e}; or record the pairs and pass --pairs FILE.csv"
                ))
            })?;
            eprintln!(
                "graspxr calibrate: {} points with the right controller ({} on {})",
                req.points, system.system_name, system.runtime_name
            );
            let mut tracked = crate::xr::tracked::XrTrackedController::open(system)?;
            let opts = calibrate::CalibrateOptions {
                device: req.device.clone(),
                device_script: req.device_script.clone(),
                arms: req.arms.clone(),
                points: req.points,
                out: out.clone(),
                progress: true,
            };
            let cal = calibrate::run_live(&opts, &mut tracked);
            tracked.close();
            cal?
        }
    };
    cal.save(&out)?;
    println!("{}", cal.report_line(&out));
    if let Some(w) = cal.warning() {
        eprintln!("{w}");
    }
    Ok(())
}

/// `graspxr retarget`: swap objects of a take for other meshes.
pub fn retarget(
    take: &Path,
    scene: Option<PathBuf>,
    swaps: &[(String, PathBuf)],
    out: &Path,
    dynamic: bool,
    adapt_samples: Option<&Path>,
) -> Result<(), CommandError> {
    let scene = take_scene(take, scene)?;
    let r = retarget::retarget_adapted(take, &scene, swaps, out, dynamic, adapt_samples)?;
    println!(
        "wrote {} ({} frames): compliant tips moved up to {:.2} mm, fingertip forces changed up to {:.3} N, objects moved up to {:.2} mm",
        out.display(),
        r.frames,
        r.max_tip_change_mm,
        r.max_force_change_n,
        r.max_object_change_mm
    );
    Ok(())
}

/// `graspxr replay`: the take's inputs through today's pipeline and physics.
pub fn replay(take: &Path, scene: Option<PathBuf>, json: bool) -> Result<(), CommandError> {
    let scene = take_scene(take, scene)?;
    let r = retarget::replay(take, &scene)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&r).in_(|| "the replay report".into())?
        );
    } else {
        println!(
            "replayed {} frames of {}: max difference from the recording: compliant tips {:.4} mm, fingertip forces {:.4} N, objects {:.4} mm",
            r.frames,
            take.display(),
            r.max_tip_change_mm,
            r.max_force_change_n,
            r.max_object_change_mm
        );
    }
    Ok(())
}

/// `graspxr audio`: plays the take's contact audio and/or writes it to a WAV.
pub fn audio(
    take_path: &Path,
    out: Option<&Path>,
    play: bool,
    rate: u32,
) -> Result<(), CommandError> {
    let take = Take::open(take_path)?;
    if take.truncated {
        eprintln!(
            "{}: the take ends in a damaged chunk; rendering the {} frames before it",
            take_path.display(),
            take.frames.len()
        );
    }
    if play {
        use crate::audio::{AudioParams, ContactAudio, playback};
        let mut live = ContactAudio::live(AudioParams::default());
        live.set_object_masses(&demo::take_masses(&take));
        eprintln!(
            "playing {} ({:.1} s)",
            take_path.display(),
            take.duration_s()
        );
        if !playback::play_records(
            &mut live,
            &take.frames,
            std::time::Duration::from_millis(300),
        ) {
            eprintln!("no sound output: nothing played");
        }
    }
    let Some(out) = out else {
        return Ok(());
    };
    let start = Instant::now();
    let r = demo::render_contact_audio(&take, rate)
        .in_(|| format!("rendering the audio of {}", take_path.display()))?;
    let render_s = start.elapsed().as_secs_f64();
    crate::audio::write_wav(out, &r.samples, r.sample_rate)?;
    let write_s = start.elapsed().as_secs_f64() - render_s;
    println!(
        "wrote {} ({:.2} s at {} Hz, {} clicks; rendered in {:.3} s, written in {:.3} s)",
        out.display(),
        r.duration_s(),
        r.sample_rate,
        r.clicks,
        render_s,
        write_s
    );
    for (i, f) in r.fingers.iter().enumerate() {
        println!(
            "  finger {i}: {} onsets (max impulse {:.2e} N·s), audible sliding {:.2} s (peak F_n·v_t {:.3} W)",
            f.onsets, f.max_impulse_ns, f.sliding_s, f.peak_drive_w
        );
    }
    Ok(())
}

/// `graspxr render`, its view and layers parsed.
pub struct RenderRequest {
    pub take: PathBuf,
    pub scene: Option<PathBuf>,
    pub out: PathBuf,
    pub size: (u32, u32),
    pub stereo: bool,
    pub fps: f64,
    pub camera: Camera,
    pub layers: Layers,
}

/// Renders a take to numbered PNG frames in its scene.
pub fn render(req: RenderRequest) -> Result<(), CommandError> {
    let take = Take::open(&req.take)?;
    let scene_path = req
        .scene
        .unwrap_or_else(|| shipped_scene(&format!("{}.toml", take.header.scene)));
    let scene = crate::sim::Scene::load(&scene_path).in_(|| {
        format!(
            "the take's scene `{}` (give it with --scene)",
            take.header.scene
        )
    })?;
    let world = crate::sim::World::new(&scene)?;
    let opts = render_take::RenderOptions {
        out: req.out,
        width: req.size.0,
        height: req.size.1,
        stereo: req.stereo,
        fps: req.fps,
        camera: req.camera,
        layers: req.layers,
        progress: true,
        max_frames: None,
    };
    let r = render_take::render_take(&take, &world, Some(&scene), &opts)?;
    let validation = if r.validation.layer_enabled {
        format!(
            "validation: {} errors, {} warnings",
            r.validation.errors, r.validation.warnings
        )
    } else {
        "validation layer off".to_string()
    };
    println!(
        "wrote {} frames to {} in {:.1} s on {} ({validation})",
        r.frames,
        r.dir.display(),
        r.seconds,
        r.device,
    );
    Ok(())
}

/// `graspxr demo`: the scripted task, then (unless `frames` is `None`) its PNG frames.
pub fn demo(
    opts: &demo::DemoOptions,
    frames: Option<(f64, (u32, u32))>,
) -> Result<(), CommandError> {
    eprintln!(
        "demo: {} ({}), {} Hz",
        opts.scene.display(),
        if opts.realtime {
            "real-time thread"
        } else {
            "offline"
        },
        opts.rate_hz
    );
    let mut report = demo::run(opts)?;
    if let Some((fps, (width, height))) = frames {
        let scene = crate::sim::Scene::load(&opts.scene)?;
        let ropts = render_take::RenderOptions {
            out: opts.out.join("frames"),
            width,
            height,
            fps,
            progress: true,
            ..Default::default()
        };
        render_take::render_demo_frames(&mut report, &scene, &ropts)?;
    }
    print!("{}", crate::app::summary::human(&report.summary));
    Ok(())
}

/// `graspxr export`.
pub struct ExportRequest {
    pub take: PathBuf,
    pub glb: Option<PathBuf>,
    pub csv: Option<PathBuf>,
    pub rate_hz: f64,
    pub scene: Option<PathBuf>,
    pub rig: Option<PathBuf>,
}

/// Exports a take as CSV and/or a glTF animation (procedural hand or a glTF rig).
pub fn export(req: ExportRequest) -> Result<(), CommandError> {
    if req.glb.is_none() && req.csv.is_none() {
        return Err(CommandError::Usage(
            "nothing to export: give --glb OUT.glb and/or --csv OUT.csv".into(),
        ));
    }
    let take = Take::open(&req.take)?;
    if take.truncated {
        eprintln!(
            "{}: the take ends in a damaged chunk; exporting the {} frames before it",
            req.take.display(),
            take.frames.len()
        );
    }
    if let Some(csv) = &req.csv {
        let rows = crate::take::export_csv::export_csv(&take, csv, req.rate_hz)?;
        eprintln!(
            "wrote {} ({rows} rows at {} Hz)",
            csv.display(),
            req.rate_hz
        );
    }
    if let Some(glb) = &req.glb {
        let scene_path = req
            .scene
            .unwrap_or_else(|| shipped_scene(&format!("{}.toml", take.header.scene)));
        let scene = retarget::scene_for_take(&take, &scene_path).in_(|| {
            format!(
                "the take's scene `{}` (give it with --scene)",
                take.header.scene
            )
        })?;
        let world = crate::sim::World::new(&scene)?;
        let hand: Morphology = take
            .header
            .hand
            .parse()
            .map_err(|e| CommandError::Usage(format!("{}: {e}", req.take.display())))?;
        match &req.rig {
            None => demo::export_animation(&take, hand, &world, glb)?,
            Some(rig_path) => {
                let rig = crate::hand::HandRig::from_gltf(rig_path)?;
                if rig.fingers.len() != hand.fingers() {
                    return Err(CommandError::Usage(format!(
                        "{}: the rig has {} fingers but the take's {hand} hand has {}; record the take with a matching --hand",
                        rig_path.display(),
                        rig.fingers.len(),
                        hand.fingers()
                    )));
                }
                demo::export_animation_with_rig(
                    &take,
                    &rig,
                    crate::hand::WristMode::Free,
                    &world,
                    glb,
                )?
            }
        }
        eprintln!("wrote {}", glb.display());
    }
    Ok(())
}

/// `graspxr bench`: which case, how long, and how to print it.
pub struct BenchRequest {
    pub json: bool,
    /// Only the proxy case, on this mesh (scaled to fit 8 cm).
    pub mesh: Option<PathBuf>,
    pub seconds: f64,
    pub quick: bool,
    /// The real real-time thread with the scripted operator (`--loop`).
    pub loop_: bool,
    pub rate_hz: f64,
    /// Render command recording and GPU frame times (`--render`).
    pub render: bool,
    /// Only the standard proxy cases whose name contains this (`--proxy [CASE]`).
    pub proxy: Option<String>,
    /// Only the GPR cases (`--gpr`).
    pub gpr: bool,
}

/// Runs the requested benchmark and returns what to print (JSON or a human summary).
pub fn bench(req: &BenchRequest) -> Result<String, CommandError> {
    if req.render {
        let (rec, gpu) = if req.quick { (100, 10) } else { (1000, 60) };
        let r = super::render_bench::run(&shipped_scene("lift-block.toml"), rec, gpu)
            .map_err(|e| CommandError::Usage(format!("bench --render: {e}")))?;
        return Ok(if req.json {
            pretty(&r)?
        } else {
            format!(
                "render on {} ({}x{} x{} views, {}x MSAA, {} draws, validation {}): record CPU p50 {:.1} / p99 {:.1} µs; frame (submit → readback) p50 {:.2} / p99 {:.2} ms\n",
                r.device,
                r.width,
                r.height,
                r.views,
                r.msaa,
                r.draws,
                if r.validation_layer { "on" } else { "off" },
                r.record_cpu.p50_us,
                r.record_cpu.p99_us,
                r.frame_wall.p50_us / 1e3,
                r.frame_wall.p99_us / 1e3
            )
        });
    }
    if req.loop_ {
        let opts = demo::DemoOptions {
            scene: shipped_scene("hourglass.toml"),
            hand: Some(Morphology::Human),
            adapt: true,
            samples: None,
            realtime: true,
            out: PathBuf::from("out/bench-loop"),
            rate_hz: req.rate_hz,
            haptics: true,
            progress: false,
        };
        let seconds = if req.quick {
            req.seconds.min(2.0)
        } else {
            req.seconds.min(60.0)
        };
        let report = super::loop_bench::run(&opts, seconds)?;
        return Ok(if req.json {
            pretty(&report)?
        } else {
            format!(
                "loop at {} Hz for {} s ({}, {} triangles, {} fingers, GPR m={}): achieved {:.1} Hz, jitter p50 {:.1} / p99 {:.1} / p99.9 {:.1} µs, tick CPU p50 {:.1} / p99 {:.1} µs, overruns {}, priority {}, CPU clock read {:.2} µs\n",
                report.rate_hz,
                report.seconds,
                report.object,
                report.triangles,
                report.fingers,
                report.gpr_samples,
                report.achieved_rate_hz,
                report.jitter_wall.p50_us,
                report.jitter_wall.p99_us,
                report.jitter_wall.p999_us,
                report.tick_cpu.p50_us,
                report.tick_cpu.p99_us,
                report.overruns,
                report.priority,
                report.cpu_clock_read_us
            )
        });
    }
    let seconds = if req.quick {
        req.seconds.min(2.0)
    } else {
        req.seconds
    };
    if !(seconds > 0.0 && seconds.is_finite()) {
        return Err(CommandError::Usage(format!(
            "--seconds must be a positive number of seconds, got {seconds}"
        )));
    }
    let report = if let Some(path) = &req.mesh {
        let (mut mesh, _) = crate::geom::load::load_mesh_with(path, true)
            .in_(|| format!("cannot benchmark {}", path.display()))?;
        mesh.fit_to_size(0.08);
        let name = path.display().to_string();
        let case = crate::bench::bench_proxy(&name, mesh, seconds)?;
        crate::bench::Report::mesh_only(case)
    } else if let Some(filter) = &req.proxy {
        crate::bench::run_proxy(seconds, filter, req.quick, !req.json)?
    } else if req.gpr {
        crate::bench::run_gpr(req.quick)?
    } else {
        crate::bench::run_all(seconds, req.quick, !req.json)?
    };
    Ok(if req.json {
        pretty(&report)?
    } else {
        report.table()
    })
}

/// Pretty JSON with a trailing newline, as the commands print it.
fn pretty(value: &impl serde::Serialize) -> Result<String, CommandError> {
    let mut s =
        serde_json::to_string_pretty(value).map_err(|e| CommandError::Failed(Box::new(e)))?;
    s.push('\n');
    Ok(s)
}
