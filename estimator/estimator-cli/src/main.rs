//! `estimator`: the command-line front of the estimation library.
//!
//! | subcommand | what it does | module |
//! |---|---|---|
//! | `design` | prints a Youla observer design (eqs 72/74/76) and its frequency responses | [`design`] |
//! | `tables` | the paper's Monte Carlo experiments, Tables V-IX and figures | [`tables`] |
//! | `replay` | runs an estimator over a measurement CSV or a recording (MCAP, [`mcap_input`]) | [`replay`] |
//! | `matrix` | the evaluation matrix: rate x noise x scenario x estimator | [`matrix`] |
//! | `tradeoff` | ycoo-robust's RMS against its bandwidth multiplier, both designs, with a figure | [`tradeoff_cmd`] |
//! | `traffic` | multi-target scenes: generate, list the built-in ones, export detections and truth | [`traffic_cmd`] |
//! | `track` | the multi-target tracker over a detections CSV | [`track_cmd`] |
//! | `track-eval` | GOSPA and identity metrics of a tracks CSV against the truth | [`track_eval_cmd`] |
//! | `plot` | a figure of a tracks CSV over the truth, and its GOSPA per scan | [`plot_cmd`] |
//!
//! `replay` and `track` share their file flags and output handling ([`csv_run`]).
//!
//! The live pipeline process is the separate, lean binary `estimator-run`.
//!
//! Exit codes: 0 success, 1 failure (for example a diverged estimator), 2 bad input.

// The flags' doc comments are their help text, where `[[radar]]` is TOML, not a link.
#![allow(rustdoc::broken_intra_doc_links)]

mod csv_run;
mod design;
mod matrix;
mod mcap_input;
mod plot_cmd;
mod replay;
mod report_out;
mod tables;
mod track_cmd;
mod track_eval_cmd;
mod tradeoff_cmd;
mod traffic_cmd;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use cli_support::exit::exit_code_for;

#[derive(Parser)]
#[command(
    name = "estimator",
    version,
    about = "YCOO vehicle tracking: design, lab, replay, matrix"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a Youla observer design (transfer functions of G_c) or its frequency responses.
    Design(design::Args),
    /// Run the paper's Monte Carlo experiments and print Tables V-IX beside the printed values.
    Tables(tables::Args),
    /// Run one estimator over a measurement CSV (t,x_meas,y_meas) or a recording (MCAP) and write
    /// its estimates.
    Replay(replay::Args),
    /// Run the evaluation matrix (radar rate x noise x scenario x estimator).
    Matrix(matrix::Args),
    /// Sweep ycoo-robust's bandwidth multiplier for both Youla designs on two matrix cells: RMS
    /// against bandwidth beside the best filter, as a table, JSON and a figure.
    Tradeoff(tradeoff_cmd::Args),
    /// Multi-target scenes: generate one, list the built-in ones, export detections and truth.
    Traffic(traffic_cmd::Args),
    /// Track many vehicles from a detections CSV (t,x_meas,y_meas) and write the tracks.
    Track(track_cmd::Args),
    /// Score a tracks CSV against a truth CSV: GOSPA, id switches, fragmentations.
    TrackEval(track_eval_cmd::Args),
    /// Draw a tracks CSV over its truth in the plane, and the GOSPA of every scan with its parts
    /// over time, as a PNG.
    Plot(plot_cmd::Args),
}

/// The error types of the libraries that mean "the user's input is wrong" (exit code 2).
fn is_input_error(cause: &(dyn std::error::Error + 'static)) -> bool {
    cause.is::<vehicle::scenario::ScenarioError>()
        || cause.is::<vehicle::radar_csv::RadarCsvError>()
        || cause.is::<estimator_core::estimate::UnknownAlgo>()
        || cause.is::<traffic::SceneError>()
        || cause.is::<traffic::csv_io::CsvError>()
        || cause.is::<traffic::fcd::FcdError>()
        || cause.is::<multi_target::adapter::AdapterError>()
        || cause.is::<multi_target::TrackerError>()
}

fn main() -> ExitCode {
    cli_support::process::default_sigpipe();
    if let Some(code) =
        cli_support::docs::generate_if_asked(<Cli as clap::CommandFactory>::command())
    {
        return code;
    }
    let cli = Cli::parse();
    if let Err(e) = cli_support::shutdown::install() {
        eprintln!("estimator: warning: {e}");
    }
    let result = match cli.command {
        Command::Design(args) => design::run(args),
        Command::Tables(args) => tables::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Matrix(args) => matrix::run(args),
        Command::Tradeoff(args) => tradeoff_cmd::run(args),
        Command::Traffic(args) => traffic_cmd::run(args),
        Command::Track(args) => track_cmd::run(args),
        Command::TrackEval(args) => track_eval_cmd::run(args),
        Command::Plot(args) => plot_cmd::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => exit_code_for("estimator", &err, &is_input_error),
    }
}

#[cfg(test)]
mod flag_tests {
    #[test]
    fn every_flag_has_a_help_line() {
        let cmd = <super::Cli as clap::CommandFactory>::command();
        assert_eq!(
            cli_support::docs::undocumented_flags(&cmd),
            Vec::<String>::new()
        );
    }
}
