//! `recorder-export`: writes what a recording holds as CSV at full precision (every float in its
//! shortest form that parses back to the same bits; NaN as `NaN`), so tools without an MCAP reader
//! (and the determinism test) can compare values bit for bit:
//!
//! * `--radar`: `seq,t,x_meas,y_meas,flags`, one row per `/radar` message in publish order (a
//!   measurement CSV that `estimator replay --input` reads: a dropout's position is NaN);
//! * `--estimates NAME`: `seq,t,x,y,v,psi,delta_f,accel,w1,w2,w3,status`, one row per
//!   `/estimate/NAME` message in publish order (after `seq`, the columns of `estimator replay`'s
//!   output).
//!
//! `recorder-export rosbag2 --input FILE.mcap --output DIR` writes the run as a ROS 2 bag
//! (`recorder::rosbag`).
//!
//! `recorder-export plot --input FILE.mcap --output run.png` draws the run instead
//! (`recorder::plot`): estimates and tracks over the truth in the plane, each estimator's position
//! error and every answer's latency over time. A recording that ends early (truncated, or damaged
//! after its first message) is plotted from what was read, the title says so, and the reason is
//! printed (exit 0).
//!
//! The output appears whole (temporary file renamed at the end). Exit codes: 0 written, 1 failure,
//! 2 bad input (an unreadable or malformed recording, a bad output path, an estimator the
//! recording does not hold).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use cli_support::atomic_file::AtomicFile;
use cli_support::exit::BadInput;

/// Writes a recording's radar samples or one estimator's estimates as CSV at full precision, or
/// draws the run (`plot`).
#[derive(clap::Parser, Debug)]
#[command(
    name = "recorder-export",
    version,
    subcommand_negates_reqs = true,
    args_conflicts_with_subcommands = true
)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// The recording (MCAP, as the recorder writes it).
    #[arg(long, value_name = "FILE.mcap", required = true)]
    input: Option<PathBuf>,
    /// Where to write the CSV (appears whole at the end).
    #[arg(long, required = true)]
    output: Option<PathBuf>,
    /// Export the radar samples (`/radar`).
    #[arg(
        long,
        conflicts_with = "estimates",
        required_unless_present = "estimates"
    )]
    radar: bool,
    /// Export the estimates of this estimator (`/estimate/NAME`).
    #[arg(long, value_name = "NAME")]
    estimates: Option<String>,
}

#[derive(clap::Subcommand, Debug)]
enum Command {
    /// Draws the run as a PNG: estimates and tracks over the truth in the plane, each
    /// estimator's position error and every answer's latency over time.
    Plot(PlotArgs),
    /// Writes the run as a ROS 2 bag: a new directory with metadata.yaml and an MCAP file of
    /// CDR messages (geometry_msgs, radar_msgs, visualization_msgs).
    Rosbag2(BagArgs),
}

#[derive(clap::Args, Debug)]
struct BagArgs {
    /// The recording (MCAP, as the recorder writes it).
    #[arg(long, value_name = "FILE.mcap")]
    input: PathBuf,
    /// The bag directory to create (must not exist; appears whole at the end).
    #[arg(long, value_name = "DIR")]
    output: PathBuf,
}

#[derive(clap::Args, Debug)]
struct PlotArgs {
    /// The recording (MCAP, as the recorder writes it).
    #[arg(long, value_name = "FILE.mcap")]
    input: PathBuf,
    /// Where to write the figure (PNG; appears whole at the end).
    #[arg(long, value_name = "FILE.png")]
    output: PathBuf,
}

fn main() -> ExitCode {
    cli_support::process::default_sigpipe();
    cli_support::process::main("recorder-export", &is_input_error, run)
}

/// A recording that cannot be read, or holds nothing to plot, is the user's input at fault.
fn is_input_error(cause: &(dyn std::error::Error + 'static)) -> bool {
    cause.is::<recorder::ReadError>()
        || cause
            .downcast_ref::<recorder::rosbag::RosbagError>()
            .is_some_and(recorder::rosbag::RosbagError::is_bad_input)
        || cause
            .downcast_ref::<recorder::plot::PlotError>()
            .is_some_and(recorder::plot::PlotError::is_bad_input)
}

fn run(args: Args) -> anyhow::Result<()> {
    match &args.command {
        Some(Command::Plot(p)) => return plot(p),
        Some(Command::Rosbag2(b)) => return rosbag2(b),
        None => {}
    }
    let (Some(input), Some(output)) = (&args.input, &args.output) else {
        return Err(BadInput("give --input FILE.mcap and --output F.csv".into()).into());
    };
    export(input, output, &args)
}

/// `recorder-export plot`.
fn plot(args: &PlotArgs) -> anyhow::Result<()> {
    let recorder::plot::Plotted { run, figure: fig } =
        recorder::plot::plot_file(&args.input, &args.output).with_context(|| {
            format!(
                "plotting {} to --output {}",
                args.input.display(),
                args.output.display()
            )
        })?;
    if let Some(why) = &run.stopped_early {
        eprintln!(
            "recorder-export: warning: {} ends early; plotted what was read before: {why}",
            args.input.display()
        );
    }
    eprintln!(
        "recorder-export: {} truth, {} estimates, {} track lists from {}{} -> {} ({} curves in the plane)",
        run.truth.len(),
        run.estimates.len(),
        run.track_lists.len(),
        args.input.display(),
        if run.stopped_early.is_some() {
            " (truncated)"
        } else {
            ""
        },
        args.output.display(),
        fig.plane.len()
    );
    Ok(())
}

/// `recorder-export rosbag2`.
fn rosbag2(args: &BagArgs) -> anyhow::Result<()> {
    let bag = recorder::rosbag::write_bag(&args.input, &args.output).with_context(|| {
        format!(
            "writing {} as the bag --output {}",
            args.input.display(),
            args.output.display()
        )
    })?;
    let total: u64 = bag.topics.values().map(|(_, n)| n).sum();
    eprintln!(
        "recorder-export: {total} messages on {} topics from {} -> {}",
        bag.topics.len(),
        args.input.display(),
        args.output.display()
    );
    Ok(())
}

fn export(input: &std::path::Path, output: &std::path::Path, args: &Args) -> anyhow::Result<()> {
    let mut out = AtomicFile::create_checked(output, &[input])
        .with_context(|| format!("creating --output {}", output.display()))?;
    let rows = match &args.estimates {
        Some(name) => {
            let all = recorder::read_estimates_mcap(input)?;
            let mine: Vec<_> = all.iter().filter(|e| &e.name == name).collect();
            if mine.is_empty() {
                let mut names: Vec<&str> = all.iter().map(|e| e.name.as_str()).collect();
                names.sort_unstable();
                names.dedup();
                return Err(BadInput(format!(
                    "{}: no estimates of '{name}' (the recording has: {})",
                    input.display(),
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ))
                .into());
            }
            writeln!(out, "seq,t,x,y,v,psi,delta_f,accel,w1,w2,w3,status")?;
            for e in &mine {
                writeln!(
                    out,
                    "{},{},{},{},{},{},{},{},{},{},{},{}",
                    e.seq,
                    e.t_sim_s,
                    e.state.pose.position.x_m,
                    e.state.pose.position.y_m,
                    e.state.pose.v_mps,
                    e.state.pose.psi_rad,
                    e.state.delta_f_rad,
                    e.state.accel_mps2,
                    e.weights[0],
                    e.weights[1],
                    e.weights[2],
                    e.status
                )?;
            }
            mine.len()
        }
        None => {
            let radar = recorder::read_radar_mcap(input)?;
            writeln!(out, "seq,t,x_meas,y_meas,flags")?;
            for r in &radar {
                writeln!(
                    out,
                    "{},{},{},{},{}",
                    r.seq, r.t_sim_s, r.position.x_m, r.position.y_m, r.flags
                )?;
            }
            radar.len()
        }
    };
    out.commit()
        .with_context(|| format!("writing {}", output.display()))?;
    eprintln!(
        "recorder-export: {rows} rows from {} -> {}",
        input.display(),
        output.display()
    );
    Ok(())
}

cli_support::flag_test!(Args);
