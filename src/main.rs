//! graspxr command line: argument parsing and dispatch. `anyhow` lives only here; the
//! commands' wiring is in `graspxr::app` (`commands`, `run`) and returns typed errors.

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use graspxr::app::commands::shipped_scene;
use graspxr::app::device_choice::{DeviceArg, DisplayArg};
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "graspxr",
    version,
    about = "Precision hand manipulation with force feedback"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once per process: the size of the largest variant (`run` with the arm options)
// does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Render a take's contact audio (a click per contact onset, friction while sliding) to WAV.
    Audio(AudioArgs),
    /// Measure the grasp core: proxy, whole tick, GPR and BVH build (CPU time per update).
    Bench(BenchArgs),
    /// A scripted animator performs the scene's task; writes a take, take.glb, forces.csv
    /// and summary.json.
    Demo(DemoArgs),
    /// Export a take as a glTF animation (hand skin + objects) and/or CSV.
    Export(ExportArgs),
    /// Swap objects of a take for other meshes and recompute the compliant hand and forces (§6.1).
    Retarget(RetargetArgs),
    /// Re-run a take's inputs through the current pipeline and physics; report the difference.
    Replay(ReplayArgs),
    /// Render a take to numbered PNG frames (Vulkan; lavapipe works).
    Render(RenderArgs),
    /// Colocate a haptic device with the tracked space: record ≥ 4 point pairs (device tip and
    /// tracked controller at the same spots), fit the rigid transform, save it for `run`.
    Calibrate(CalibrateArgs),
    /// Live manipulation: the scene on the real-time loop, in the headset when an OpenXR
    /// runtime answers, else in a desktop window, with the shaping panel.
    Run(RunArgs),
    /// List the input devices: haptic arms (Phantom, Force Dimension), HID gimbals, the
    /// OpenXR runtime and its hand tracking, the mouse; each usable or why not.
    Devices(DevicesArgs),
    /// The paper's user study (§6.2): run Tasks 1–4 as protocols with the simulated
    /// participant (takes, trials.csv, report), or report on a study directory.
    #[command(subcommand)]
    Study(StudyCommand),
}

#[derive(Subcommand)]
enum StudyCommand {
    /// Run a task's protocol offline; writes DIR/takes, trials.csv, study.json, then the report.
    Run(StudyRunArgs),
    /// Statistics, figures, report.json and report.md of a study directory.
    Report {
        /// The directory `study run` wrote.
        dir: PathBuf,
    },
}

#[derive(Args)]
struct StudyRunArgs {
    /// Task number (1 lift, 2 scratch, 3 tap, 4 adaptive shaping).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=4))]
    task: u32,
    /// Scene file (default: the task's shipped scene).
    #[arg(long, value_name = "FILE")]
    scene: Option<PathBuf>,
    /// Hand morphology (default: the scene's first).
    #[arg(long, value_name = "NAME")]
    hand: Option<String>,
    /// Test trials (blocks of 10; rounded up to an even number so every trial has its pair).
    #[arg(long, default_value_t = 20)]
    trials: usize,
    /// Protocol and participant seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Output directory (default: out/study/task-N).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// Task 4: shape adaptive trials from this sample file instead of training grasps.
    #[arg(long, value_name = "FILE")]
    samples: Option<PathBuf>,
    /// Loop rate, Hz.
    #[arg(long, default_value_t = 1500.0)]
    rate: f64,
}

#[derive(Args)]
struct CalibrateArgs {
    /// Solve offline from point pairs in CSV (header
    /// `device_x,device_y,device_z,tracked_x,tracked_y,tracked_z`, metres).
    #[arg(long, value_name = "FILE")]
    pairs: Option<PathBuf>,
    /// Where to save the calibration (default: $XDG_CONFIG_HOME/graspxr/calibration.json).
    #[arg(long, value_name = "FILE")]
    out: Option<PathBuf>,
    /// Point pairs to record live (at least 4).
    #[arg(long, default_value_t = 5)]
    points: usize,
    /// Haptic device to calibrate: `scripted` (plays --device-script), `phantom` or `dhd`
    /// (opened as `run --device …` opens them; two arms: both thimbles pinch the controller tip).
    #[arg(long, default_value = "scripted")]
    device: String,
    /// `[[point]] position = [x, y, z]` TOML the scripted device visits (device frame, m).
    #[arg(long, value_name = "FILE")]
    device_script: Option<PathBuf>,
    #[command(flatten)]
    arms: graspxr::app::arms::ArmArgs,
}

#[derive(Args)]
struct RunArgs {
    /// Open the desktop window even when a headset is there.
    #[arg(long, conflicts_with = "headset")]
    desktop: bool,
    /// Insist on the headset: fail (with the reason) instead of opening the desktop window.
    #[arg(long)]
    headset: bool,
    /// Headset: per-eye image size, WxH (default: the runtime's recommendation).
    #[arg(long, value_name = "WxH")]
    eye_size: Option<String>,
    /// Scene file (default: assets/scenes/lift-block.toml).
    #[arg(long, value_name = "PATH")]
    scene: Option<PathBuf>,
    /// Hand morphology (default: the scene's first).
    #[arg(long, value_name = "NAME")]
    hand: Option<String>,
    /// Where the fingertips come from: `mouse` (mouse + keyboard, desktop), `scripted` (the
    /// scene's task played by the simulated operator, a stand-in for a haptic arm),
    /// `xr-hands` (tracked thumb and index tips) or `xr-controllers` (right controller, the
    /// trigger closes the pinch), `phantom` (two Phantom/Touch arms through OpenHaptics,
    /// thumb and index; the default device alone when those are not there) or `dhd` (a Force
    /// Dimension arm). Default: xr-hands in the headset (xr-controllers without hand
    /// tracking), mouse on the desktop.
    #[arg(long, value_parser = OneOf::<DeviceArg>::new())]
    device: Option<DeviceArg>,
    /// Real-time loop rate, Hz.
    #[arg(long, default_value_t = 1500.0)]
    rate: f64,
    /// `mono`, `sbs` (side-by-side stereo) or `anaglyph`.
    #[arg(long, default_value = "mono", value_parser = OneOf::<DisplayArg>::new())]
    display: DisplayArg,
    #[arg(long)]
    fullscreen: bool,
    /// Window size, WxH.
    #[arg(long, value_name = "WxH", default_value = "1280x720")]
    size: String,
    /// Folder for takes and shaping-sample files.
    #[arg(long, value_name = "DIR", default_value = "out/takes")]
    takes: PathBuf,
    /// Write window frame number --capture-frame to this PNG.
    #[arg(long, value_name = "PNG")]
    capture: Option<PathBuf>,
    #[arg(long, default_value_t = 30)]
    capture_frame: u64,
    /// Close after this many frames.
    #[arg(long, value_name = "N")]
    exit_after_frames: Option<u64>,
    /// Write a JSON report at exit (frames, validation counts, final hand state); the
    /// desktop window also rewrites it while it runs.
    #[arg(long, value_name = "JSON")]
    report: Option<PathBuf>,
    /// `graspxr calibrate` output to apply to the haptic device (default: the default file,
    /// when it exists; the mouse needs none).
    #[arg(long, value_name = "FILE", conflicts_with = "no_calibration")]
    calibration: Option<PathBuf>,
    /// Use the device frame as the world frame, even when a calibration file exists.
    #[arg(long)]
    no_calibration: bool,
    /// Shaping-sample library (or sample file) of one of the scene's objects, loaded at start
    /// (its model shapes the hand from the first frame).
    #[arg(long, value_name = "FILE")]
    samples: Option<PathBuf>,
    /// Record a take from the first tick (into --takes; the record button stops it).
    #[arg(long)]
    record: bool,
    /// Do not learn from this session's grasps (continuous self-sampling, §8, is on by
    /// default: each grasp's stable hold teaches the object's library, saved at exit to
    /// <takes>/samples-<scene>-<hand>-<object>.learned.json).
    #[arg(long)]
    no_self_sampling: bool,
    /// Haptic arms (`--device phantom` / `dhd`).
    #[command(flatten)]
    arms: graspxr::app::arms::ArmArgs,
    /// Step through study Task 1–4's protocol (the panel shows instructions and the trial
    /// counter, never the condition); `--device scripted`: the simulated participant.
    #[arg(long, value_name = "TASK", conflicts_with = "study_results")]
    study: Option<u32>,
    /// Where the live study writes takes/, trials.csv, study.json and the report
    /// (default out/study/live-task-N).
    #[arg(long, value_name = "DIR", requires = "study")]
    study_out: Option<PathBuf>,
    /// The participant's id (the `participant` column; counterbalances the block order).
    #[arg(long, value_name = "ID", default_value_t = 1, requires = "study")]
    participant: u32,
    /// Trials in the live study (blocks of 10; the study's default 20).
    #[arg(long, value_name = "N", default_value_t = 20, requires = "study")]
    study_trials: usize,
    /// Seed of the protocol's order (and the simulated participant's variation).
    #[arg(long, value_name = "S", default_value_t = 1, requires = "study")]
    study_seed: u64,
    /// Show a study directory's report in the panel and list its takes for review.
    #[arg(long, value_name = "DIR")]
    study_results: Option<PathBuf>,
}

#[derive(Args)]
struct DevicesArgs {
    /// `{"devices": [...]}` on stdout instead of one line per device.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    arms: graspxr::app::arms::ArmArgs,
}

#[derive(Args)]
struct RenderArgs {
    /// The take file.
    take: PathBuf,
    /// Output folder for frame-NNNNN.png.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Two views in one multiview pass, written side by side (left eye left).
    #[arg(long)]
    stereo: bool,
    /// Size of one view, WxH.
    #[arg(long, value_name = "WxH", default_value = "1280x720")]
    size: String,
    /// Frames per second of take time.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// A preset (front, side, top, close) or `eye=x,y,z;target=x,y,z;fov=deg[;ipd=m]`.
    #[arg(long, default_value = "front", allow_hyphen_values = true)]
    camera: String,
    /// Layers to switch on/off over the defaults, e.g. `+frame,+cones,-ghosts`
    /// (scene, hand, shadows, ghosts, proxies, arrows, frame, cones, tint, all).
    #[arg(long, default_value = "", allow_hyphen_values = true)]
    layers: String,
    /// Scene the take was recorded in; default: assets/scenes/<scene>.toml.
    #[arg(long, value_name = "PATH")]
    scene: Option<PathBuf>,
}

#[derive(Args)]
struct AudioArgs {
    /// The take file.
    take: PathBuf,
    /// The WAV file to write (16-bit stereo).
    #[arg(long, value_name = "FILE.wav", required_unless_present = "play")]
    out: Option<PathBuf>,
    /// Play the take's contact audio through the sound card at its recorded pace.
    #[arg(long)]
    play: bool,
    /// Sample rate, Hz.
    #[arg(long, default_value_t = 48_000)]
    rate: u32,
}

#[derive(Args)]
struct RetargetArgs {
    /// The take file.
    take: PathBuf,
    /// NAME=MESH: replace object NAME by the mesh file (OBJ/glTF/GLB, same frame). Repeatable.
    #[arg(long = "object", value_name = "NAME=MESH", required = true)]
    objects: Vec<String>,
    /// The new take.
    #[arg(long, value_name = "TAKE2")]
    out: PathBuf,
    /// Re-simulate the objects under the new contact forces instead of keeping their
    /// recorded trajectories.
    #[arg(long)]
    dynamic: bool,
    /// Scene the take was recorded in; default: assets/scenes/<scene>.toml.
    #[arg(long, value_name = "PATH")]
    scene: Option<PathBuf>,
    /// Re-shape the reference hand for the new object through adaptive shaping (§8) with
    /// the samples of --samples instead of replaying the recorded θ.
    #[arg(long, requires = "samples")]
    adapt: bool,
    /// The new object's shaping-sample library (or sample file); needs --adapt.
    #[arg(long, value_name = "FILE", requires = "adapt")]
    samples: Option<PathBuf>,
}

#[derive(Args)]
struct ReplayArgs {
    /// The take file.
    take: PathBuf,
    /// Scene the take was recorded in; default: assets/scenes/<scene>.toml.
    #[arg(long, value_name = "PATH")]
    scene: Option<PathBuf>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
struct DemoArgs {
    /// Scene file (TOML); default: assets/scenes/lift-block.toml.
    #[arg(long, value_name = "PATH")]
    scene: Option<PathBuf>,
    /// Hand morphology: human, tripod, claw, pinch, finger (default: the scene's first).
    #[arg(long, value_name = "NAME")]
    hand: Option<String>,
    /// Adaptive shaping (§5, §8): learn from a few unrecorded grasps (gated, force-balanced
    /// samples), then shape the recorded one by GPR.
    #[arg(long)]
    adapt: bool,
    /// Shaping-sample library (or sample file) of the task's object to shape by; with
    /// --adapt, self-sampling starts from it.
    #[arg(long, value_name = "FILE")]
    samples: Option<PathBuf>,
    /// Run on the real-time thread (wall-clock rate) instead of offline simulated time.
    #[arg(long)]
    realtime: bool,
    /// Output folder.
    #[arg(long, value_name = "DIR", default_value = "out/demo")]
    out: PathBuf,
    /// Loop rate, Hz.
    #[arg(long, default_value_t = 1500.0)]
    rate: f64,
    /// Turn force feedback off (the paper's no-haptics condition).
    #[arg(long)]
    no_haptics: bool,
    /// Do not render PNG frames of the take (OUT/frames).
    #[arg(long)]
    no_render: bool,
    /// Frame rate of the rendered frames.
    #[arg(long, default_value_t = 15.0)]
    render_fps: f64,
    /// Size of the rendered frames, WxH.
    #[arg(long, value_name = "WxH", default_value = "640x360")]
    render_size: String,
}

#[derive(Args)]
struct ExportArgs {
    /// The take file.
    take: PathBuf,
    /// Write a glTF binary with the hand skeleton (skin + mesh) and object animation.
    #[arg(long, value_name = "OUT.glb")]
    glb: Option<PathBuf>,
    /// Write the take's signals as CSV.
    #[arg(long, value_name = "OUT.csv")]
    csv: Option<PathBuf>,
    /// CSV rate, Hz (the paper's study recorded at 100 Hz).
    #[arg(long, default_value_t = 100.0)]
    rate: f64,
    /// Scene the take was recorded in (for object meshes); default: assets/scenes/<scene>.toml.
    #[arg(long, value_name = "PATH")]
    scene: Option<PathBuf>,
    /// Animate this glTF hand skin (WebXR/OpenXR joint names) instead of the procedural hand;
    /// its fingers must match the take's hand (5 for human). IK frees the wrist for it.
    #[arg(long, value_name = "HAND.glb")]
    rig: Option<PathBuf>,
}

#[derive(Args)]
struct BenchArgs {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Run only the proxy case on this mesh (.obj, .gltf, .glb), scaled to fit 8 cm.
    #[arg(long, value_name = "FILE")]
    mesh: Option<PathBuf>,
    /// Accepted for old scripts: degenerate (zero-area) triangles are now dropped with a
    /// warning wherever meshes load.
    #[arg(long, hide = true)]
    #[allow(dead_code, reason = "kept so scripts that pass it still parse")]
    drop_degenerate: bool,
    /// Seconds of simulated haptic updates per proxy case (1 kHz).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Short run (CI smoke): 2 s per case, skips the 1M-triangle mesh.
    #[arg(long)]
    quick: bool,
    /// Benchmark the real-time loop instead (lift scene, scripted operator).
    #[arg(long = "loop")]
    loop_: bool,
    /// With --loop: rate, Hz.
    #[arg(long, default_value_t = 1500.0)]
    rate: f64,
    /// Benchmark the renderer instead: CPU time to record a stereo frame, and the frame
    /// time at 2×1024² (submit → readback).
    #[arg(long)]
    render: bool,
    /// Run only the standard proxy cases whose name contains CASE (`hourglass`, `pawn`,
    /// `icosphere-1M`, …; no CASE: all of them).
    #[arg(long, value_name = "CASE", num_args = 0..=1, default_missing_value = "")]
    proxy: Option<String>,
    /// Run only the GPR cases (predict at m = 10…5000, incremental add at m = 1000).
    #[arg(long)]
    gpr: bool,
}

/// Counts heap operations on the real-time thread (`rt_allocations` of `bench --loop`,
/// `rt.allocations` of the demo's summary.json).
#[global_allocator]
static ALLOC: graspxr::rt::alloc_count::RtAllocCounter = graspxr::rt::alloc_count::RtAllocCounter;

fn main() {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("graspxr: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Audio(args) => audio(args),
        Command::Bench(args) => bench(args),
        Command::Demo(args) => demo(args),
        Command::Study(cmd) => study(cmd),
        Command::Export(args) => export(args),
        Command::Retarget(args) => retarget(args),
        Command::Replay(args) => replay(args),
        Command::Render(args) => render(args),
        Command::Calibrate(args) => calibrate(args),
        Command::Run(args) => run_live(args),
        Command::Devices(args) => devices(args),
    }
}

fn devices(args: DevicesArgs) -> Result<()> {
    let settings = graspxr::app::arms::ArmSettings::resolve(&args.arms)?;
    let list = graspxr::app::arms::list_devices(&settings);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&list)?);
    } else {
        print!("{}", graspxr::app::arms::describe(&list));
    }
    Ok(())
}

fn run_live(args: RunArgs) -> Result<()> {
    use graspxr::app::device_choice::Request;
    let hand = args
        .hand
        .as_deref()
        .map(|h| h.parse().map_err(|e| anyhow::anyhow!("--hand {h}: {e}")))
        .transpose()?;
    let opts = graspxr::app::run::RunOptions {
        request: Request {
            desktop: args.desktop,
            headset: args.headset,
            device: args.device,
            display: args.display,
            calibration: args.calibration,
            no_calibration: args.no_calibration,
            arms: args.arms,
        },
        scene: args
            .scene
            .unwrap_or_else(|| shipped_scene("lift-block.toml")),
        hand,
        rate_hz: args.rate,
        takes_dir: args.takes,
        eye_size: args.eye_size.as_deref().map(parse_size).transpose()?,
        fullscreen: args.fullscreen,
        size: parse_size(&args.size)?,
        capture: args.capture,
        capture_frame: args.capture_frame,
        exit_after_frames: args.exit_after_frames,
        report: args.report,
        samples: args.samples,
        record: args.record,
        self_sampling: !args.no_self_sampling,
        study: live_study(
            args.study,
            args.study_out,
            args.participant,
            args.study_trials,
            args.study_seed,
            args.study_results,
        )?,
    };
    let summary = graspxr::app::run::run(opts)?;
    eprintln!("{summary}");
    Ok(())
}

/// `run --study` / `--study-results` as the live session's study mode.
fn live_study(
    task: Option<u32>,
    out: Option<PathBuf>,
    participant: u32,
    trials: usize,
    seed: u64,
    results: Option<PathBuf>,
) -> Result<Option<graspxr::app::live::study::StudyMode>> {
    use graspxr::app::live::study::{StudyMode, StudySetup};
    use graspxr::study::protocol::StudyTask;
    if let Some(dir) = results {
        return Ok(Some(StudyMode::Results(dir)));
    }
    let Some(n) = task else {
        return Ok(None);
    };
    let task = StudyTask::from_number(n)
        .ok_or_else(|| anyhow::anyhow!("--study {n}: no such task; use 1, 2, 3 or 4"))?;
    Ok(Some(StudyMode::Run(StudySetup {
        task,
        out: out.unwrap_or_else(|| StudySetup::default_out(task)),
        participant,
        trials,
        seed,
    })))
}

/// A [`clap::ValueEnum`] argument whose bad value is one line naming the good ones (clap's
/// own message spans three).
#[derive(Clone)]
struct OneOf<E>(std::marker::PhantomData<E>);

impl<E> OneOf<E> {
    fn new() -> Self {
        Self(std::marker::PhantomData)
    }
}

impl<E: clap::ValueEnum + Clone + Send + Sync + 'static> clap::builder::TypedValueParser
    for OneOf<E>
{
    type Value = E;

    fn parse_ref(
        &self,
        _cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> std::result::Result<E, clap::Error> {
        let s = value.to_string_lossy();
        E::from_str(&s, false).map_err(|_| {
            let names: Vec<String> = E::value_variants()
                .iter()
                .filter_map(|v| v.to_possible_value())
                .map(|p| p.get_name().to_string())
                .collect();
            let list = match names.split_last() {
                Some((last, [])) => last.clone(),
                Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
                None => String::new(),
            };
            let flag = arg
                .and_then(|a| a.get_long())
                .map(|l| format!("--{l} "))
                .unwrap_or_default();
            clap::Error::raw(
                clap::error::ErrorKind::InvalidValue,
                format!("{flag}{s}: use {list}\n"),
            )
        })
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        Some(Box::new(
            E::value_variants()
                .iter()
                .filter_map(|v| v.to_possible_value()),
        ))
    }
}

fn calibrate(args: CalibrateArgs) -> Result<()> {
    graspxr::app::commands::calibrate(graspxr::app::commands::CalibrateRequest {
        pairs: args.pairs,
        out: args.out,
        points: args.points,
        device: args.device,
        device_script: args.device_script,
        arms: args.arms,
    })?;
    Ok(())
}

fn retarget(args: RetargetArgs) -> Result<()> {
    let swaps = args
        .objects
        .iter()
        .map(|s| {
            s.split_once('=')
                .map(|(n, m)| (n.to_string(), PathBuf::from(m)))
                .ok_or_else(|| {
                    anyhow::anyhow!(
                        "--object {s}: expected NAME=MESH, e.g. --object block-100g=mug.obj"
                    )
                })
        })
        .collect::<Result<Vec<_>>>()?;
    graspxr::app::commands::retarget(
        &args.take,
        args.scene,
        &swaps,
        &args.out,
        args.dynamic,
        args.samples.as_deref().filter(|_| args.adapt),
    )?;
    Ok(())
}

fn audio(args: AudioArgs) -> Result<()> {
    graspxr::app::commands::audio(&args.take, args.out.as_deref(), args.play, args.rate)?;
    Ok(())
}

/// `WxH` → (W, H), both positive.
fn parse_size(s: &str) -> Result<(u32, u32)> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .and_then(|(w, h)| Some((w.trim().parse::<u32>().ok()?, h.trim().parse::<u32>().ok()?)))
        .filter(|&(w, h)| w > 0 && h > 0 && w <= 8192 && h <= 8192)
        .ok_or_else(|| anyhow::anyhow!("--size {s}: expected WxH in pixels, e.g. 1280x720"))?;
    Ok((w, h))
}

fn render(args: RenderArgs) -> Result<()> {
    let size = parse_size(&args.size)?;
    let camera: graspxr::render::Camera = args.camera.parse()?;
    let layers = graspxr::render::Layers::parse(&args.layers)
        .map_err(|e| anyhow::anyhow!("--layers: {e}"))?;
    graspxr::app::commands::render(graspxr::app::commands::RenderRequest {
        take: args.take,
        scene: args.scene,
        out: args.out,
        size,
        stereo: args.stereo,
        fps: args.fps,
        camera,
        layers,
    })?;
    Ok(())
}

fn replay(args: ReplayArgs) -> Result<()> {
    graspxr::app::commands::replay(&args.take, args.scene, args.json)?;
    Ok(())
}

fn demo(args: DemoArgs) -> Result<()> {
    use graspxr::app::demo;
    let hand = args
        .hand
        .as_deref()
        .map(|h| h.parse::<graspxr::grasp::shape::Morphology>())
        .transpose()
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    let opts = demo::DemoOptions {
        scene: args
            .scene
            .unwrap_or_else(|| shipped_scene("lift-block.toml")),
        hand,
        adapt: args.adapt,
        samples: args.samples,
        realtime: args.realtime,
        out: args.out,
        rate_hz: args.rate,
        haptics: !args.no_haptics,
        progress: true,
    };
    let size = parse_size(&args.render_size)?;
    let frames = (!args.no_render).then_some((args.render_fps, size));
    graspxr::app::commands::demo(&opts, frames)?;
    Ok(())
}

fn export(args: ExportArgs) -> Result<()> {
    graspxr::app::commands::export(graspxr::app::commands::ExportRequest {
        take: args.take,
        glb: args.glb,
        csv: args.csv,
        rate_hz: args.rate,
        scene: args.scene,
        rig: args.rig,
    })?;
    Ok(())
}

fn bench(args: BenchArgs) -> Result<()> {
    let text = graspxr::app::commands::bench(&graspxr::app::commands::BenchRequest {
        json: args.json,
        mesh: args.mesh,
        seconds: args.seconds,
        quick: args.quick,
        loop_: args.loop_,
        rate_hz: args.rate,
        render: args.render,
        proxy: args.proxy,
        gpr: args.gpr,
    })?;
    print!("{text}");
    Ok(())
}

fn study(cmd: StudyCommand) -> Result<()> {
    use graspxr::app::study;
    use graspxr::study::protocol::StudyTask;
    match cmd {
        StudyCommand::Report { dir } => {
            let r = graspxr::study::report::report(&dir)?;
            print!("{}", study::human(&r));
            println!("report: {}", dir.join("report.md").display());
        }
        StudyCommand::Run(args) => {
            let task = StudyTask::from_number(args.task)
                .ok_or_else(|| anyhow::anyhow!("--task {}: pick 1, 2, 3 or 4", args.task))?;
            let hand = args
                .hand
                .as_deref()
                .map(|h| h.parse::<graspxr::grasp::shape::Morphology>())
                .transpose()
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            let scene = args.scene.unwrap_or_else(|| {
                shipped_scene(task.default_scene().trim_start_matches("assets/scenes/"))
            });
            let out = args
                .out
                .unwrap_or_else(|| PathBuf::from(format!("out/study/task-{}", task.number())));
            let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
            let opts = study::StudyOptions {
                task,
                scene,
                hand,
                trials: args.trials,
                seed: args.seed,
                out: out.clone(),
                samples: args.samples,
                rate_hz: args.rate,
                threads,
                progress: true,
            };
            let r = study::run(&opts)?;
            print!("{}", study::human(&r));
            println!("report: {}", out.join("report.md").display());
        }
    }
    Ok(())
}
