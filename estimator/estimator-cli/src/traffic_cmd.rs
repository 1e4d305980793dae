//! `estimator traffic`: multi-target scenes (the `traffic` crate).
//!
//! * `generate --vehicles N --area-m W,H --duration-s S --seed K --output scene.json`: a seeded
//!   scene ([`traffic::generate`]) written as `scenes-v1` JSON ([`traffic::scene_json`]).
//! * `list`: the built-in scenes with their radar.
//! * `export --scene S --detections F --truth G [--seed K]`: runs the scan simulator
//!   ([`traffic::simulate`]) over a built-in scene or a scene file and writes the detections and
//!   truth CSVs ([`traffic::csv_io`]). Both files appear only when the whole run succeeded.
//! * `import-fcd --fcd FILE.xml --detections F --truth G [--rate-hz R] [--meas-sigma-m S]
//!   [--p-detect P] [--clutter-per-scan L] [--fov X0,X1,Y0,Y1] [--seed K]`: traffic from the
//!   SUMO simulator's FCD output ([`traffic::fcd`]) seen by the same radar sampling as `export`,
//!   written as the same two CSVs, with the same all-or-nothing rule.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;
use cli_support::atomic_file::{check_output, AtomicFile};
use cli_support::exit::BadInput;
use cli_support::shutdown;
use traffic::builtin::{self, BUILTIN_NAMES};
use traffic::csv_io::ScanWriter;
use traffic::fcd::{read_fcd, FcdOptions, FcdRadar, FcdScans};
use traffic::fov::{FieldOfView, Rectangle};
use traffic::generate::{generate_scene, GenerateParams};
use traffic::polar::{PolarFcdScans, PolarScan, PolarScans};
use traffic::sensors::Sensors;
use traffic::{Scan, ScanStream, Scene};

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
    /// Read SUMO FCD output, simulate the radar over it and write detections and truth CSVs.
    ImportFcd(ImportFcdArgs),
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
    /// Where to write the detections CSV (t,x_meas,y_meas; with --sensors the polar
    /// t,sensor,range_m,azimuth_rad,range_rate_mps).
    #[arg(long)]
    detections: PathBuf,
    /// Where to write the truth CSV (t,id,x,y,v,psi; with --sensors the vehicles in any
    /// radar's view at each scan time).
    #[arg(long)]
    truth: PathBuf,
    /// Seed of the radar noise, misses and clutter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// A sensors file (SENSORS.toml, one [[radar]] per polar radar): the scene is seen by those
    /// radars, each at its own rate and phase, instead of its own Cartesian radar.
    #[arg(long)]
    sensors: Option<PathBuf>,
}

#[derive(clap::Args)]
pub struct ImportFcdArgs {
    /// SUMO floating-car-data XML (`sumo --fcd-output`): front bumper x, y, angle, speed.
    #[arg(long)]
    fcd: PathBuf,
    /// Where to write the detections CSV (t,x_meas,y_meas).
    #[arg(long)]
    detections: PathBuf,
    /// Where to write the truth CSV (t,id,x,y,v,psi; ids 1, 2, ... by first appearance).
    #[arg(long)]
    truth: PathBuf,
    /// Radar scans per second (scan k at t = k / rate in the FCD's time).
    #[arg(long, default_value_t = 10.0)]
    rate_hz: f64,
    /// Per-axis position noise sigma of a detection, metres.
    #[arg(long, default_value_t = 0.5)]
    meas_sigma_m: f64,
    /// Probability that a vehicle in view is detected in a scan.
    #[arg(long, default_value_t = 0.9)]
    p_detect: f64,
    /// Mean number of false detections per scan, uniform over the field of view.
    #[arg(long, default_value_t = 10.0)]
    clutter_per_scan: f64,
    /// The radar's field of view XMIN,XMAX,YMIN,YMAX in metres (default: the bounding box of
    /// the vehicles' centres, widened to whole metres).
    #[arg(long, allow_hyphen_values = true)]
    fov: Option<multi_target::tracker::Fov>,
    /// Seed of the radar noise, misses and clutter.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// First scan time, seconds of FCD time (default: the first timestep).
    #[arg(long)]
    begin_s: Option<f64>,
    /// Last scan time, seconds of FCD time (default: the last timestep).
    #[arg(long)]
    end_s: Option<f64>,
    /// Length of a vehicle whose FCD row has no `length` and whose type has no --type-length,
    /// metres (SUMO's default car is 5 m).
    #[arg(long, default_value_t = traffic::fcd::DEFAULT_LENGTH_M)]
    default_length_m: f64,
    /// The length of a SUMO vehicle type, TYPE=METRES (repeatable).
    #[arg(long, value_parser = parse_type_length)]
    type_length: Vec<(String, f64)>,
    /// A sensors file (one [[radar]] per polar radar): the traffic is seen by those radars, each
    /// at its own rate and phase from the first scan time, writing polar detections
    /// (t,sensor,range_m,azimuth_rad,range_rate_mps) instead of the Cartesian radar's.
    #[arg(long, conflicts_with_all = ["rate_hz", "meas_sigma_m", "p_detect", "clutter_per_scan", "fov"])]
    sensors: Option<PathBuf>,
}

/// `TYPE=METRES`.
fn parse_type_length(text: &str) -> Result<(String, f64), String> {
    let (name, len) = text
        .split_once('=')
        .ok_or_else(|| format!("expected TYPE=METRES, got '{text}'"))?;
    let len: f64 = len
        .trim()
        .parse()
        .map_err(|_| format!("'{len}' is not a number (in '{text}')"))?;
    Ok((name.trim().to_string(), len))
}

pub fn run(args: Args) -> anyhow::Result<()> {
    match args.command {
        TrafficCommand::Generate(a) => generate(a),
        TrafficCommand::List => list(),
        TrafficCommand::Export(a) => export(a),
        TrafficCommand::ImportFcd(a) => import_fcd(a),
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
    if let Some(path) = &a.sensors {
        let sensors = traffic::sensors::load(path).map_err(|e| BadInput(e.to_string()))?;
        let scans = PolarScans::new(&scene, &sensors, a.seed)?;
        let counts = write_polar_scans(scans, &sensors, &a.detections, &a.truth, &inputs)?;
        eprintln!(
            "{name} seen by {} radars of {}, seed {}: {} radar scans, {} detections -> {}, {} \
             truth rows -> {}",
            sensors.radars.len(),
            path.display(),
            a.seed,
            counts.scans,
            counts.detections,
            a.detections.display(),
            counts.truth_rows,
            a.truth.display()
        );
        return Ok(());
    }
    let counts = write_scans(
        ScanStream::new(scene, a.seed)?,
        &a.detections,
        &a.truth,
        &inputs,
    )?;
    eprintln!(
        "{name} ({desc}), seed {}: {} scans, {} detections -> {}, {} truth rows -> {}",
        a.seed,
        counts.scans,
        counts.detections,
        a.detections.display(),
        counts.truth_rows,
        a.truth.display()
    );
    Ok(())
}

/// What [`write_scans`] wrote.
#[derive(Default)]
struct Counts {
    scans: u64,
    detections: u64,
    truth_rows: u64,
}

/// The detections and truth files of an export, created beside their final paths (checked not
/// to be one of `inputs`).
fn create_both(
    det_path: &Path,
    truth_path: &Path,
    inputs: &[&Path],
) -> anyhow::Result<(AtomicFile, AtomicFile)> {
    let create = |path: &Path| {
        AtomicFile::create_checked(path, inputs)
            .with_context(|| format!("creating {}", path.display()))
    };
    Ok((create(det_path)?, create(truth_path)?))
}

/// Both files of an export renamed to their paths, once every scan is written.
fn commit_both(
    dets: (ScanWriter<AtomicFile>, &Path),
    truth: (ScanWriter<AtomicFile>, &Path),
) -> anyhow::Result<()> {
    for (writer, path) in [dets, truth] {
        writer
            .into_inner()?
            .commit()
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

/// Writes every scan to the detections and truth CSVs; both files appear (renamed from
/// temporary files) only when every scan is written.
fn write_scans<E>(
    scans: impl Iterator<Item = Result<Scan, E>>,
    det_path: &Path,
    truth_path: &Path,
    inputs: &[&Path],
) -> anyhow::Result<Counts>
where
    anyhow::Error: From<E>,
{
    let (dets_file, truth_file) = create_both(det_path, truth_path, inputs)?;
    let mut dets = ScanWriter::detections(dets_file, &det_path.display().to_string())?;
    let mut truth = ScanWriter::truth(truth_file, &truth_path.display().to_string())?;
    let mut n = Counts::default();
    for scan in scans {
        if n.scans.is_multiple_of(64) {
            shutdown::check()?;
        }
        let scan = scan?;
        dets.write_detections(scan.t_s, &scan.detections)?;
        truth.write_truth(scan.t_s, &scan.truth)?;
        n.scans += 1;
        n.detections += scan.detections.len() as u64;
        n.truth_rows += scan.truth.len() as u64;
    }
    commit_both((dets, det_path), (truth, truth_path))?;
    Ok(n)
}

/// Writes every radar's scan to the polar detections CSV, and at each scan time the vehicles in
/// any radar's view to the truth CSV; both files appear only when every scan is written.
fn write_polar_scans<E>(
    scans: impl Iterator<Item = Result<PolarScan, E>>,
    sensors: &Sensors,
    det_path: &Path,
    truth_path: &Path,
    inputs: &[&Path],
) -> anyhow::Result<Counts>
where
    anyhow::Error: From<E>,
{
    let (dets_file, truth_file) = create_both(det_path, truth_path, inputs)?;
    let mut dets = ScanWriter::polar_detections(dets_file, &det_path.display().to_string())?;
    let mut truth = ScanWriter::truth(truth_file, &truth_path.display().to_string())?;
    let mut n = Counts::default();
    let mut truth_t_s = f64::NAN;
    for scan in scans {
        if n.scans.is_multiple_of(64) {
            shutdown::check()?;
        }
        let scan = scan?;
        // The radars of one instant share its watched vehicles: written once.
        if scan.t_s != truth_t_s {
            truth.write_truth(scan.t_s, &scan.watched)?;
            n.truth_rows += scan.watched.len() as u64;
            truth_t_s = scan.t_s;
        }
        dets.write_polar_detections(scan.t_s, &sensors.radars[scan.sensor].id, &scan.detections)?;
        n.scans += 1;
        n.detections += scan.detections.len() as u64;
    }
    commit_both((dets, det_path), (truth, truth_path))?;
    Ok(n)
}

/// The radar flags of `import-fcd`, checked with the flags' names.
fn fcd_radar(a: &ImportFcdArgs) -> anyhow::Result<FcdRadar> {
    let bad = |m: String| Err(BadInput(m).into());
    if !(a.rate_hz.is_finite() && a.rate_hz > 0.0 && a.rate_hz <= 1000.0) {
        return bad(format!("--rate-hz must be in (0, 1000], got {}", a.rate_hz));
    }
    if !(a.meas_sigma_m.is_finite() && a.meas_sigma_m >= 0.0) {
        return bad(format!(
            "--meas-sigma-m must be finite and >= 0, got {}",
            a.meas_sigma_m
        ));
    }
    if !(0.0..=1.0).contains(&a.p_detect) {
        return bad(format!("--p-detect must be in [0, 1], got {}", a.p_detect));
    }
    if !(a.clutter_per_scan.is_finite() && a.clutter_per_scan >= 0.0) {
        return bad(format!(
            "--clutter-per-scan must be finite and >= 0, got {}",
            a.clutter_per_scan
        ));
    }
    Ok(FcdRadar {
        rate_hz: a.rate_hz,
        sigma_m: a.meas_sigma_m,
        p_detect: a.p_detect,
        clutter_per_scan: a.clutter_per_scan,
        fov: a.fov.map(|f| {
            FieldOfView::Rectangle(Rectangle {
                x_min_m: f.x_min_m,
                x_max_m: f.x_max_m,
                y_min_m: f.y_min_m,
                y_max_m: f.y_max_m,
            })
        }),
        seed: a.seed,
        begin_s: a.begin_s,
        end_s: a.end_s,
    })
}

fn import_fcd(a: ImportFcdArgs) -> anyhow::Result<()> {
    if a.detections == a.truth {
        return Err(BadInput(format!(
            "--detections and --truth are the same file '{}'",
            a.detections.display()
        ))
        .into());
    }
    let radar = fcd_radar(&a)?;
    let sensors = match &a.sensors {
        Some(p) => Some(traffic::sensors::load(p).map_err(|e| BadInput(e.to_string()))?),
        None => None,
    };
    let inputs = [a.fcd.as_path()];
    check_output(&a.detections, &inputs)?;
    check_output(&a.truth, &inputs)?;
    let opts = FcdOptions {
        default_length_m: a.default_length_m,
        type_lengths: a.type_length.clone(),
    };
    let traffic = read_fcd(&a.fcd, &opts)?;
    if let Some(sensors) = sensors {
        let n_vehicles = traffic.trajectories.len();
        let window = (a.begin_s, a.end_s);
        let scans =
            PolarFcdScans::new(traffic, &sensors, a.seed, window).map(Ok::<_, anyhow::Error>);
        let counts = write_polar_scans(scans, &sensors, &a.detections, &a.truth, &inputs)?;
        eprintln!(
            "{}: {n_vehicles} vehicles seen by {} radars, seed {}: {} radar scans, {} detections \
             -> {}, {} truth rows -> {}",
            a.fcd.display(),
            sensors.radars.len(),
            a.seed,
            counts.scans,
            counts.detections,
            a.detections.display(),
            counts.truth_rows,
            a.truth.display()
        );
        return Ok(());
    }
    let (n_vehicles, n_steps) = (traffic.trajectories.len(), traffic.n_timesteps);
    let (t0, t1) = (traffic.t_first_s, traffic.t_last_s);
    let scans = FcdScans::new(traffic, &radar)?;
    let fov = scans.radar().fov;
    let counts = write_scans(
        scans.map(Ok::<_, anyhow::Error>),
        &a.detections,
        &a.truth,
        &inputs,
    )?;
    eprintln!(
        "{}: {n_vehicles} vehicles, {n_steps} timesteps from {t0} to {t1} s; radar {} Hz, sigma \
         {} m, P_D {}, {} clutter/scan, fov {}, seed {}: {} scans, {} detections -> {}, {} truth \
         rows -> {}",
        a.fcd.display(),
        a.rate_hz,
        a.meas_sigma_m,
        a.p_detect,
        a.clutter_per_scan,
        describe_fov(&fov),
        a.seed,
        counts.scans,
        counts.detections,
        a.detections.display(),
        counts.truth_rows,
        a.truth.display()
    );
    Ok(())
}

/// `X0,X1,Y0,Y1` of a rectangle (the `--fov` syntax), or the field of view's kind.
fn describe_fov(fov: &FieldOfView) -> String {
    match fov {
        FieldOfView::Rectangle(r) => {
            format!("{},{},{},{}", r.x_min_m, r.x_max_m, r.y_min_m, r.y_max_m)
        }
        other => other.kind().to_string(),
    }
}
