//! graspxr command line. `anyhow` lives only here; library modules return typed errors.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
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

#[derive(Subcommand)]
enum Command {
    /// Measure the grasp core: proxy, whole tick, GPR and BVH build (CPU time per update).
    Bench(BenchArgs),
}

#[derive(Args)]
struct BenchArgs {
    /// Print one JSON object instead of a table.
    #[arg(long)]
    json: bool,
    /// Run only the proxy case on this mesh (.obj, .gltf, .glb), scaled to fit 8 cm.
    #[arg(long, value_name = "FILE")]
    mesh: Option<PathBuf>,
    /// With --mesh: drop degenerate (zero-area) triangles instead of refusing the file.
    #[arg(long)]
    drop_degenerate: bool,
    /// Seconds of simulated haptic updates per proxy case (1 kHz).
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Short run (CI smoke): 2 s per case, skips the 1M-triangle mesh.
    #[arg(long)]
    quick: bool,
}

fn main() {
    env_logger::Builder::from_env(env_logger::Env::default().default_filter_or("warn")).init();
    if let Err(e) = run(Cli::parse()) {
        eprintln!("graspxr: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Bench(args) => bench(args),
    }
}

fn bench(args: BenchArgs) -> Result<()> {
    use graspxr::bench;
    let seconds = if args.quick {
        args.seconds.min(2.0)
    } else {
        args.seconds
    };
    if !(seconds > 0.0 && seconds.is_finite()) {
        anyhow::bail!("--seconds must be a positive number of seconds, got {seconds}");
    }
    let report = if let Some(path) = &args.mesh {
        let (mut mesh, _) = graspxr::geom::load::load_mesh_with(path, args.drop_degenerate)
            .with_context(|| format!("cannot benchmark {}", path.display()))?;
        mesh.fit_to_size(0.08);
        let name = path.display().to_string();
        let case = bench::bench_proxy(&name, mesh, seconds)?;
        bench::Report::mesh_only(case)
    } else {
        bench::run_all(seconds, args.quick, !args.json)?
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{}", report.table());
    }
    Ok(())
}
