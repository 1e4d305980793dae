//! `estimator traffic`: multi-target scenes (the `traffic` crate).
//!
//! * `generate --vehicles N --area-m W,H --duration-s S --seed K --output scene.json`: a seeded
//!   scene ([`traffic::generate`]) written as `scenes-v1` JSON ([`traffic::scene_json`]).
//! * `list`: the built-in scenes with their radar.
//! * `export --scene S --detections F --truth G [--seed K]`: runs the scan simulator
//!   ([`traffic::simulate`]) over a built-in scene or a scene file and writes the detections and
//!   truth CSVs ([`traffic::csv_io`]). Both files appear only when the whole run succeeded.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use cli_support::atomic_file::{check_output, AtomicFile};
use cli_support::exit::BadInput;
use cli_support::shutdown;
use traffic::builtin::{self, BUILTIN_NAMES};
use traffic::csv_io::ScanWriter;
use traffic::generate::{generate_scene, GenerateParams};
use traffic::{ScanStream, Scene};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    command: TrafficCommand,
}

#[derive(clap::Subcommand)]
enum TrafficCommand {
    /// Generate a seeded scene and write it as scenes-v1 JSON.
    Generate(GenerateArgs),
    /// List the built-in scenes.
    List,
    /// Simulate the radar over a scene and write its detections and truth CSVs.
    Export(ExportArgs),
}

/// Width and height of an area, "W,H" in metres.
#[derive(Debug, Clone, Copy)]
pub struct AreaM(pub [f64; 2]);

fn parse_area(text: &str) -> Result<AreaM, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [w, h] = parts.as_slice() else {
        return Err(format!("expected W,H in metres, got '{text}'"));
    };
    let num = |s: &str| -> Result<f64, String> {
        let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(format!("'{s}' must be finite and > 0"))
        }
    };
    Ok(AreaM([num(w)?, num(h)?]))
}

#[derive(clap::Args)]
pub struct GenerateArgs {
    /// Number of vehicles (ids 1..=N).
    #[arg(long)]
    vehicles: usize,
    /// Width and height of the area and of the radar's rectangle, "W,H" in metres.
    #[arg(long, value_parser = parse_area)]
    area_m: AreaM,
    /// Length of the scene in seconds.
    #[arg(long)]
    duration_s: f64,
    /// Seed of the generator (the same seed gives the same scene on every platform).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Radar scans per second.
    #[arg(long, default_value_t = 10.0)]
    rate_hz: f64,
    /// Where to write the scene (JSON).
    #[arg(long)]
    output: PathBuf,
}

#[derive(clap::Args)]
pub struct ExportArgs {
    /// A built-in scene name (see `estimator traffic list`) or a scenes-v1 JSON file.
    #[arg(long)]
    scene: String,
    /// Where to write the detections CSV (t,x_meas,y_meas).
    #[arg(long)]
    detections: PathBuf,
    /// Where to write the truth CSV (t,id,x,y,v,psi).
    #[arg(long)]
    truth: PathBuf,
    /// Seed of the radar noise, misses and clutter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        TrafficCommand::Generate(a) => generate(a),
        TrafficCommand::List => list(),
        TrafficCommand::Export(a) => export(a),
    }
}

fn generate(a: GenerateArgs) -> anyhow::Result<()> {
    check_output(&a.output, &[])?;
    let mut p = GenerateParams::new(a.vehicles, a.area_m.0, a.duration_s, a.seed);
    p.rate_hz = a.rate_hz;
    let scene = generate_scene(&p)?;
    let mut out = AtomicFile::create(&a.output)
        .with_context(|| format!("creating {}", a.output.display()))?;
    out.write_all(traffic::scene_json::to_json_string(&scene).as_bytes())
        .with_context(|| format!("writing {}", a.output.display()))?;
    out.commit()
        .with_context(|| format!("writing {}", a.output.display()))?;
    eprintln!(
        "{}: {} vehicles, {} scans at {} Hz -> {}",
        scene.name,
        scene.vehicles.len(),
        scene.n_scans(),
        scene.radar.rate_hz,
        a.output.display()
    );
    Ok(())
}

/// One line describing a scene's radar, for `list` and for the commands' messages.
pub fn describe(scene: &Scene) -> String {
    let r = &scene.radar;
    format!(
        "{} vehicles, {} s, radar {} Hz, sigma {},{} m, P_D {}, {} clutter/scan",
        scene.vehicles.len(),
        scene.duration_s,
        r.rate_hz,
        r.sigma_x_m,
        r.sigma_y_m,
        r.p_detect,
        r.clutter_per_scan
    )
}

fn list() -> anyhow::Result<()> {
    for name in BUILTIN_NAMES {
        if name == "scale-N" {
            println!(
                "scale-N       N = 100..10000 vehicles on a square of N x 2500 m^2, 60 s, radar 10 Hz, sigma 0.5 m, P_D 0.95, 1e-5 clutter/m^2/scan"
            );
            continue;
        }
        let scene = builtin::builtin(name)?;
        let what = scene.description.clone().unwrap_or_default();
        println!("{name:<13} {what}: {}", describe(&scene));
    }
    Ok(())
}

/// A built-in scene by name, or a scene file.
pub fn load_scene(spec: &str) -> anyhow::Result<Scene> {
    Ok(builtin::builtin_or_file(spec, None)?)
}

fn export(a: ExportArgs) -> anyhow::Result<()> {
    if a.detections == a.truth {
        return Err(BadInput(format!(
            "--detections and --truth are the same file '{}'",
            a.detections.display()
        ))
        .into());
    }
    let scene = load_scene(&a.scene)?;
    let scene_path = PathBuf::from(&a.scene);
    let inputs: Vec<&Path> = if scene_path.exists() {
        vec![scene_path.as_path()]
    } else {
        Vec::new()
    };
    check_output(&a.detections, &inputs)?;
    check_output(&a.truth, &inputs)?;
    let name = scene.name.clone();
    let desc = describe(&scene);
    let dets_file = AtomicFile::create_checked(&a.detections, &inputs)
        .with_context(|| format!("creating {}", a.detections.display()))?;
    let truth_file = AtomicFile::create_checked(&a.truth, &inputs)
        .with_context(|| format!("creating {}", a.truth.display()))?;
    let mut dets = ScanWriter::detections(dets_file, &a.detections.display().to_string())?;
    let mut truth = ScanWriter::truth(truth_file, &a.truth.display().to_string())?;
    let (mut n_scans, mut n_dets, mut n_truth) = (0u64, 0u64, 0u64);
    for scan in ScanStream::new(scene, a.seed)? {
        if n_scans % 64 == 0 {
            shutdown::check()?;
        }
        let scan = scan?;
        dets.write_detections(scan.t_s, &scan.detections)?;
        truth.write_truth(scan.t_s, &scan.truth)?;
        n_scans += 1;
        n_dets += scan.detections.len() as u64;
        n_truth += scan.truth.len() as u64;
    }
    dets.into_inner()?
        .commit()
        .with_context(|| format!("writing {}", a.detections.display()))?;
    truth
        .into_inner()?
        .commit()
        .with_context(|| format!("writing {}", a.truth.display()))?;
    eprintln!(
        "{name} ({desc}), seed {}: {n_scans} scans, {n_dets} detections -> {}, {n_truth} truth rows -> {}",
        a.seed,
        a.detections.display(),
        a.truth.display()
    );
    Ok(())
}
