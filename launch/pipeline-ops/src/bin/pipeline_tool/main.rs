//! `pipeline-tool`: housekeeping and measurements around the pipeline.
//!
//! | subcommand | what it does |
//! |---|---|
//! | `clean --run-id R` | removes the iceoryx2 resources of the run's dead nodes (killed processes) and of orphan nodes (dead, no details: no run can claim them) |
//! | `services --run-id R` | lists the run's services that still exist (one per line) |
//! | `nodes --run-id R` | lists the run's nodes with pid and state, and the orphan nodes |
//! | `abi-table` | prints the wire ABI field tables (Markdown) |
//! | `python-abi` | prints `launch/ycoo_wire.json`, the ABI for Python peers (read by `launch/ycoo_wire.py`), generated from the same tables |
//! | `bench-hop` | one bare iceoryx2 hop between two processes, same payload and wait strategy |
//! | `bench-timer` | timer wake-up lateness floor: absolute sleeps at the radar rate |
//! | `plot-latency` | a log-scale percentile plot (PNG) of `.hgrm` latency distributions |
//! | `wait-modes` | prints the `--wait` values of the estimators, one per line (`launch/bench-latency.sh --wait all`) |
//!
//! Listings and measurements go to stdout; diagnostics are `tracing` events on stderr
//! (`RUST_LOG`). Exit codes: 0 success, 1 failure, 2 bad input.

mod bench;
mod plot;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use pipeline_ipc::housekeeping::{
    list_nodes, list_services, orphan_nodes, quiet_iceoryx_logs, remove_orphans, remove_stale,
};
use pipeline_ipc::{IpcError, RunId};

#[derive(Parser)]
#[command(
    name = "pipeline-tool",
    version,
    about = "Housekeeping and benchmarks of the pipeline"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Remove the resources of the run's dead nodes.
    Clean {
        /// The run whose dead nodes are cleaned (1-32 of [A-Za-z0-9_-]).
        #[arg(long)]
        run_id: String,
    },
    /// List the run's services that still exist.
    Services {
        /// The run whose services are listed.
        #[arg(long)]
        run_id: String,
    },
    /// List the run's nodes.
    Nodes {
        /// The run whose nodes are listed.
        #[arg(long)]
        run_id: String,
    },
    /// Print the ABI field tables.
    AbiTable,
    /// Print launch/ycoo_wire.json, the ABI the Python peers read (launch/ycoo_wire.py).
    PythonAbi,
    /// Bare one-hop latency between two processes.
    BenchHop(bench::HopArgs),
    /// Internal: the subscriber side of bench-hop.
    #[command(hide = true)]
    BenchHopSub(bench::HopSubArgs),
    /// Timer wake-up lateness floor.
    BenchTimer(bench::TimerArgs),
    /// Log-scale percentile plot (PNG) of .hgrm latency distributions.
    PlotLatency(plot::PlotArgs),
    /// Print the --wait values of the estimators, one per line.
    WaitModes,
}

fn run(cli: Cli) -> anyhow::Result<()> {
    quiet_iceoryx_logs();
    match cli.command {
        Command::Clean { run_id } => {
            let run = RunId::new(&run_id)?;
            let r = remove_stale(&run)?;
            let o = remove_orphans()?;
            tracing::info!(run = %run, removed = r.removed, failed = r.failed, "cleaned");
            println!(
                "removed {} dead node(s) of the run and {} orphan node(s) without details; {} failed",
                r.removed,
                o.removed,
                r.failed + o.failed
            );
            if r.failed + o.failed > 0 {
                anyhow::bail!("{} dead node(s) could not be cleaned", r.failed + o.failed);
            }
        }
        Command::Services { run_id } => {
            for s in list_services(&RunId::new(&run_id)?)? {
                println!("{s}");
            }
        }
        Command::Nodes { run_id } => {
            for id in orphan_nodes()? {
                println!("orphan {id} dead, no details (any run's; `clean` removes it)");
            }
            for n in list_nodes(&RunId::new(&run_id)?)? {
                println!(
                    "{} pid {} {}",
                    n.name,
                    n.pid,
                    if n.alive { "alive" } else { "dead" }
                );
            }
        }
        Command::AbiTable => print!("{}", wire::payload::field_table_markdown()),
        Command::PythonAbi => print!("{}", pipeline_ops::python_abi::generate()),
        Command::BenchHop(a) => bench::hop(a)?,
        Command::BenchHopSub(a) => bench::hop_sub(a)?,
        Command::BenchTimer(a) => bench::timer(a)?,
        Command::PlotLatency(a) => plot::plot(a)?,
        Command::WaitModes => {
            for m in <pipeline_ipc::wait::WaitMode as clap::ValueEnum>::value_variants() {
                println!("{}", m.name());
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    cli_support::process::default_sigpipe();
    cli_support::process::main("pipeline-tool", &IpcError::is_input_error, run)
}
