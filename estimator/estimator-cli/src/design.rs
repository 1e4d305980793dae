//! `estimator design`: computes one Youla observer design (section 3.2) from the vehicle model and
//! prints `G_c` (eqs 72/74/76), as JSON (`--json`) or as readable text with every intermediate;
//! `--bode FILE` writes the frequency responses of Figures 3-4 (CSV, or PNG for `*.png`).

use std::path::PathBuf;

use anyhow::Context;
use cli_support::atomic_file::AtomicFile;
use estimator_core::rational::RMat2;
use estimator_core::youla::{self, DesignError, YoulaDesign, YoulaSpec};
use estimator_lab::bode;

use cli_support::exit::BadInput;

#[derive(clap::Args)]
pub struct Args {
    /// Which of the paper's observers: 1 (psi0 = 0), 2 (120 deg), 3 (240 deg).
    #[arg(long, default_value_t = 1)]
    observer: usize,
    /// Print `{"observer":N,"psi0_deg":..,"entries":[..]}` instead of text.
    #[arg(long)]
    json: bool,
    /// Override the linearisation heading (deg).
    #[arg(long, allow_hyphen_values = true)]
    psi0_deg: Option<f64>,
    /// Override the linearisation speed V0 (m/s).
    #[arg(long, allow_hyphen_values = true)]
    v0: Option<f64>,
    /// Override the linearisation steering angle delta0 (deg).
    #[arg(long, allow_hyphen_values = true)]
    delta0_deg: Option<f64>,
    /// Override the lateral bandwidth w1 (rad/s).
    #[arg(long, allow_hyphen_values = true)]
    w_lat: Option<f64>,
    /// Override the longitudinal bandwidth w2 (rad/s).
    #[arg(long, allow_hyphen_values = true)]
    w_lon: Option<f64>,
    /// Override the roll-off time constant tau (s); 0 removes the roll-off poles.
    #[arg(long, allow_hyphen_values = true)]
    rolloff_tau: Option<f64>,
    /// Override how many (tau s + 1) poles the lateral channel has.
    #[arg(long)]
    rolloff_mult_lat: Option<u32>,
    /// Override how many (tau s + 1) poles the longitudinal channel has.
    #[arg(long)]
    rolloff_mult_lon: Option<u32>,
    /// Override the wheelbase l_f + l_r (m).
    #[arg(long, allow_hyphen_values = true)]
    wheelbase: Option<f64>,
    /// Override l_r, rear axle to centre of mass (m).
    #[arg(long, allow_hyphen_values = true)]
    lr: Option<f64>,
    /// Write frequency responses of T_y, S_y, Y, G_c: CSV, or a PNG when FILE ends in `.png`.
    #[arg(long, value_name = "FILE")]
    bode: Option<PathBuf>,
    /// Lowest frequency of the Bode grid (rad/s).
    #[arg(long, default_value_t = 0.1)]
    bode_min: f64,
    /// Highest frequency of the Bode grid (rad/s).
    #[arg(long, default_value_t = 1e5)]
    bode_max: f64,
    /// Number of log-spaced Bode frequencies.
    #[arg(long, default_value_t = 601)]
    bode_points: usize,
}

fn spec_from(args: &Args) -> Result<YoulaSpec, BadInput> {
    let mut spec = YoulaSpec::paper_observer(args.observer).ok_or_else(|| {
        BadInput(format!(
            "--observer {}: the paper has observers 1, 2 and 3",
            args.observer
        ))
    })?;
    if let Some(v) = args.psi0_deg {
        spec.psi0_rad = v.to_radians();
    }
    if let Some(v) = args.v0 {
        spec.v0_mps = v;
    }
    if let Some(v) = args.delta0_deg {
        spec.delta0_rad = v.to_radians();
    }
    if let Some(v) = args.w_lat {
        spec.w_lat_rad_s = v;
    }
    if let Some(v) = args.w_lon {
        spec.w_lon_rad_s = v;
    }
    if let Some(v) = args.rolloff_tau {
        spec.rolloff_tau_s = v;
    }
    if let Some(v) = args.rolloff_mult_lat {
        spec.rolloff_mult_lat = v;
    }
    if let Some(v) = args.rolloff_mult_lon {
        spec.rolloff_mult_lon = v;
    }
    if let Some(v) = args.wheelbase {
        spec.model.wheelbase_m = v;
    }
    if let Some(v) = args.lr {
        spec.model.lr_m = v;
    }
    Ok(spec)
}

/// Errors caused by the parameters are bad input (exit 2); the others are failures.
fn classify(e: DesignError) -> anyhow::Error {
    match e {
        DesignError::InvalidSpec { field, .. } => {
            let flag = match field {
                "psi0_rad" => "--psi0-deg",
                "v0_mps" => "--v0",
                "delta0_rad" => "--delta0-deg",
                "model.wheelbase_m" => "--wheelbase",
                "model.lr_m" => "--lr",
                "w_lat_rad_s" => "--w-lat",
                "w_lon_rad_s" => "--w-lon",
                "rolloff_tau_s" => "--rolloff-tau",
                _ => "--rolloff-mult-lat/--rolloff-mult-lon",
            };
            anyhow::Error::new(BadInput(format!("{flag}: {e}")))
        }
        DesignError::SingularPlant
        | DesignError::NonMinimumPhase { .. }
        | DesignError::UnstablePlantPole { .. } => anyhow::Error::new(BadInput(e.to_string())),
        other => anyhow::Error::new(other),
    }
}

const OUTPUTS: [&str; 2] = ["delta", "a"];
const INPUTS: [&str; 2] = ["e_y", "e_x"];

/// One `G_c` entry of the JSON output.
#[derive(serde::Serialize)]
struct EntryJson {
    output: &'static str,
    input: &'static str,
    gain: f64,
    zeros: Vec<[f64; 2]>,
    poles: Vec<[f64; 2]>,
}

/// `{"observer":N,"psi0_deg":..,"entries":[..]}` (field order as declared).
#[derive(serde::Serialize)]
struct DesignJson {
    observer: usize,
    psi0_deg: f64,
    entries: Vec<EntryJson>,
}

fn roots_json(roots: &[estimator_core::poly::C64]) -> Vec<[f64; 2]> {
    // "+ 0.0" turns -0 into 0
    roots.iter().map(|z| [z.re + 0.0, z.im + 0.0]).collect()
}

/// Degrees rounded to 1e-9 deg, so that 240 deg does not print as 239.99999999999997.
fn deg(rad: f64) -> f64 {
    (rad.to_degrees() * 1e9).round() / 1e9 + 0.0
}

/// Entries of `G_c` that are identically zero (or negligible: below
/// `estimator_core::rational::ENTRY_ZERO_REL_TOL` of the largest entry's peak gain) are omitted.
fn design_json(observer: usize, d: &YoulaDesign) -> DesignJson {
    let mut entries = Vec::new();
    for (row, output) in OUTPUTS.iter().enumerate() {
        for (col, input) in INPUTS.iter().enumerate() {
            if d.g_c.is_negligible(row, col) {
                continue;
            }
            let g = d.g_c.get(row, col);
            entries.push(EntryJson {
                output,
                input,
                gain: g.gain(),
                zeros: roots_json(g.zeros()),
                poles: roots_json(g.poles()),
            });
        }
    }
    DesignJson {
        observer,
        psi0_deg: deg(d.spec.psi0_rad),
        entries,
    }
}

fn matrix_text(out: &mut String, name: &str, m: &RMat2, rows: [&str; 2], cols: [&str; 2]) {
    out.push_str(&format!("{name}:\n"));
    for (i, r) in rows.iter().enumerate() {
        for (j, c) in cols.iter().enumerate() {
            let text = if m.is_negligible(i, j) {
                "0".to_string()
            } else {
                m.get(i, j).to_string()
            };
            out.push_str(&format!("  {r}/{c} = {text}\n"));
        }
    }
}

fn design_text(observer: usize, d: &YoulaDesign) -> String {
    let s = &d.spec;
    let mut out = format!(
        "Observer {observer}: psi0 = {} deg, V0 = {} m/s, delta0 = {} deg, L = {} m, l_r = {} m\n\
         M_T: w_lat = {} rad/s with {} roll-off pole(s), w_lon = {} rad/s with {} roll-off pole(s), tau = {} s\n\
         Rows are outputs, columns inputs; every G_c entry has a zero at s = 0 when tau > 0\n\
         (eq 59 is only approximately met), so the linear loop has two eigenvalues at 0.\n\n",
        deg(s.psi0_rad),
        s.v0_mps,
        deg(s.delta0_rad),
        s.model.wheelbase_m,
        s.model.lr_m,
        s.w_lat_rad_s,
        s.rolloff_mult_lat,
        s.w_lon_rad_s,
        s.rolloff_mult_lon,
        s.rolloff_tau_s,
    );
    let yx = ["Y", "X"];
    let ua = ["delta", "a"];
    let ee = ["e_y", "e_x"];
    matrix_text(&mut out, "G_p (plant)", &d.g_p, yx, ua);
    matrix_text(
        &mut out,
        "M_p (Smith-McMillan form)",
        &d.m_p,
        ["1", "2"],
        ["1", "2"],
    );
    matrix_text(
        &mut out,
        "U_L = M_p G_p^-1 (U_R = I)",
        &d.u_l,
        ["1", "2"],
        yx,
    );
    matrix_text(
        &mut out,
        "M_T (desired closed loop)",
        &d.m_t,
        ["1", "2"],
        ["1", "2"],
    );
    matrix_text(&mut out, "Y (Youla parameter)", &d.y, ua, ee);
    matrix_text(&mut out, "T_y", &d.t_y, yx, yx);
    matrix_text(&mut out, "S_y", &d.s_y, yx, yx);
    matrix_text(&mut out, "G_c (observer)", &d.g_c, ua, ee);
    out
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let spec = spec_from(&args)?;
    let d = youla::design(&spec).map_err(classify).with_context(|| {
        format!(
            "designing observer {} at psi0 = {} deg",
            args.observer,
            spec.psi0_rad.to_degrees()
        )
    })?;
    if args.json {
        let json = serde_json::to_string(&design_json(args.observer, &d))
            .context("serialising the design")?;
        println!("{json}");
    } else {
        print!("{}", design_text(args.observer, &d));
    }
    if let Some(path) = &args.bode {
        let grid = bode::log_grid(args.bode_min, args.bode_max, args.bode_points)
            .map_err(|e| BadInput(format!("--bode-min/--bode-max/--bode-points: {e}")))?;
        let b = bode::bode(&d, &grid);
        let is_png = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"));
        if is_png {
            let title = format!(
                "Observer {} (psi0 = {} deg): T_y, S_y, Y, G_c",
                args.observer,
                deg(spec.psi0_rad)
            );
            bode::write_png(&b, path, &title)
                .with_context(|| format!("writing Bode plot {}", path.display()))?;
        } else {
            let mut f =
                AtomicFile::create(path).with_context(|| format!("creating {}", path.display()))?;
            bode::write_csv(&b, &mut f).with_context(|| format!("writing {}", path.display()))?;
            f.commit()
                .with_context(|| format!("committing {}", path.display()))?;
        }
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
