//! `pipeline-tool`: housekeeping and measurements around the pipeline.
//!
//! | subcommand | what it does |
//! |---|---|
//! | `clean --run-id R` | removes the iceoryx2 resources of the run's dead nodes (killed processes) |
//! | `services --run-id R` | lists the run's services that still exist (one per line) |
//! | `nodes --run-id R` | lists the run's nodes with pid and state |
//! | `abi-table` | prints the wire ABI field tables (Markdown) |
//! | `bench-hop` | one bare iceoryx2 hop between two processes, same payload and wait strategy |
//! | `bench-timer` | timer wake-up lateness floor: absolute sleeps at the radar rate |

mod bench;

use std::process::ExitCode;

use clap::{Parser, Subcommand};
use pipeline_ipc::housekeeping::{list_nodes, list_services, quiet_iceoryx_logs, remove_stale};
use pipeline_ipc::RunId;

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
        #[arg(long)]
        run_id: String,
    },
    /// List the run's services that still exist.
    Services {
        #[arg(long)]
        run_id: String,
    },
    /// List the run's nodes.
    Nodes {
        #[arg(long)]
        run_id: String,
    },
    /// Print the ABI field tables.
    AbiTable,
    /// Bare one-hop latency between two processes.
    BenchHop(bench::HopArgs),
    /// Internal: the subscriber side of bench-hop.
    #[command(hide = true)]
    BenchHopSub(bench::HopSubArgs),
    /// Timer wake-up lateness floor.
    BenchTimer(bench::TimerArgs),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    quiet_iceoryx_logs();
    match cli.command {
        Command::Clean { run_id } => {
            let run = RunId::new(&run_id)?;
            let r = remove_stale(&run)?;
            println!("removed {} dead node(s), {} failed", r.removed, r.failed);
            if r.failed > 0 {
                anyhow::bail!("{} dead node(s) could not be cleaned", r.failed);
            }
        }
        Command::Services { run_id } => {
            for s in list_services(&RunId::new(&run_id)?)? {
                println!("{s}");
            }
        }
        Command::Nodes { run_id } => {
            for n in list_nodes(&RunId::new(&run_id)?)? {
                println!(
                    "{} pid {} {}",
                    n.name,
                    n.pid,
                    if n.alive { "alive" } else { "dead" }
                );
            }
        }
        Command::AbiTable => print!("{}", shared_types::payload::field_table_markdown()),
        Command::BenchHop(a) => bench::hop(a)?,
        Command::BenchHopSub(a) => bench::hop_sub(a)?,
        Command::BenchTimer(a) => bench::timer(a)?,
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("pipeline-tool: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
