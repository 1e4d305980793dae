//! `gateway`: carries a pipeline run's iceoryx2 services to another host over zenoh.
//!
//! ```text
//! radar host:  sensor-emulator --run-id R-radar ..   gateway --direction export --run-id R-radar --key-run R ..
//!                                                        | zenoh, TCP (keys ycoo/R/<service>)
//! track host:  gateway --direction import --run-id R-track --key-run R ..   estimator-run, monitor --run-id R-track
//! ```
//!
//! The export subscribes to the local services and puts each sample on zenoh key
//! `ycoo/<key-run>/<service>`; the import subscribes to those keys and republishes each sample
//! into its own host's services of `--run-id`. Payload bytes cross unchanged behind a 56-byte
//! envelope (export epoch, per-service message number, export CLOCK_REALTIME and host id,
//! samples the export could not forward), so the import can account for every missing sample
//! and time the link. On SIGINT/SIGTERM the gateway stops, prints its counts and writes them as
//! JSON (`--summary-out`, atomically), with CPU % and RSS of the run's processes on its host.
//!
//! | module | owns |
//! |---|---|
//! | [`bytes`] | the payloads as bytes and back (bytemuck, checked against the wire's field table) |
//! | [`envelope`] | the gateway's header in front of each zenoh message |
//! | [`service`] | the services, their keys, their seqs |
//! | [`account`] | counts per service, the import's attribution of missing seqs, latency histograms |
//! | [`link`] | the zenoh session (peer, one TCP endpoint) |
//! | [`export`] / [`import`] | the two directions |
//! | [`procs`] | /proc sampling of the run's processes and the cores |

mod account;
mod bytes;
mod envelope;
mod export;
mod import;
mod link;
mod procs;
mod service;

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::{ArgGroup, Parser, ValueEnum};
use cli_support::exit::BadInput;
use pipeline_ipc::housekeeping::{quiet_iceoryx_logs, remove_stale};
use pipeline_ipc::RunId;
use pipeline_rt::host::HostId;
use serde::Serialize;
use zenoh::Wait as _;

/// The `format` field of a summary file.
pub const SUMMARY_FORMAT: &str = "ycoo-gateway-summary-v1";

/// Which way samples go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum Direction {
    /// Local iceoryx2 services -> zenoh.
    Export,
    /// zenoh -> local iceoryx2 services.
    Import,
}

#[derive(Debug, Parser)]
#[command(
    name = "gateway",
    version,
    about = "Carries a run's iceoryx2 services to another host over zenoh (TCP), payload bytes unchanged",
    group(ArgGroup::new("role").args(["listen", "connect"]))
)]
struct Args {
    /// Run id of this host's iceoryx2 services (1-32 of [A-Za-z0-9_-])
    #[arg(long)]
    run_id: String,
    /// Run id in the zenoh keys `ycoo/<KEY_RUN>/<service>` (default: --run-id); both gateways of
    /// a link must use the same one, which maps two local run ids onto one link
    #[arg(long)]
    key_run: Option<String>,
    /// export: local services -> zenoh; import: zenoh -> local services
    #[arg(long, value_enum)]
    direction: Option<Direction>,
    /// Comma-separated services: radar, truth, estimate, emulator-status, scan, truth-scan, tracks
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "radar,truth,emulator-status"
    )]
    services: Vec<String>,
    /// zenoh endpoint, tcp/HOST:PORT (e.g. tcp/10.77.0.2:7447)
    #[arg(long)]
    endpoint: Option<String>,
    /// Listen on --endpoint (the other gateway connects)
    #[arg(long)]
    listen: bool,
    /// Connect to --endpoint (the other gateway listens); retried until it answers
    #[arg(long)]
    connect: bool,
    /// Write the summary (JSON) to this file, atomically, at the end
    #[arg(long)]
    summary_out: Option<PathBuf>,
    /// Export: wait at most this long for a remote subscriber on every key before subscribing
    /// locally (samples without one are counted as dropped)
    #[arg(long, default_value_t = 30.0)]
    wait_match_s: f64,
    /// Import: declare the zenoh subscribers only once this many local radar subscribers are
    /// connected (estimators + monitor)
    #[arg(long, default_value_t = 0)]
    wait_for_subscribers: usize,
    /// Import: give up waiting for --wait-for-subscribers after this many seconds (exit 1)
    #[arg(long, default_value_t = 30.0)]
    wait_timeout_s: f64,
    /// Import: do not republish a sample that arrives more than this many ms after the export
    /// stamped it (counted as stale; needs synchronised clocks); 0 = no limit
    #[arg(long, default_value_t = 0.0)]
    max_age_ms: f64,
    /// Import: capacity of the queue from zenoh's threads to the republishing thread
    #[arg(long, default_value_t = 65536)]
    queue_len: usize,
    /// Import: also measure local radar republish -> estimate publish latency per estimator
    #[arg(long)]
    local_latency: bool,
    /// A label mixed into the host id (tells apart two "hosts" that share /etc/machine-id);
    /// empty: $YCOO_HOST_LABEL, as every process of the pipeline takes it
    #[arg(long, default_value = "")]
    host_label: String,
    /// Interval of the /proc CPU and RSS sampling, in ms
    #[arg(long, default_value_t = 1000)]
    proc_interval_ms: u64,
    /// Pin the gateway to this CPU (zenoh's threads, started afterwards, too)
    #[arg(long)]
    cpu: Option<usize>,
    /// Remove the stale iceoryx2 resources of --run-id (nodes of killed processes) and exit
    #[arg(long)]
    clean_stale: bool,
}

/// A host in a summary.
#[derive(Debug, Clone, Serialize)]
pub struct HostJson {
    pub id: String,
    pub label: String,
    pub hostname: String,
}

impl HostJson {
    pub fn of(h: &HostId) -> Self {
        Self {
            id: HostId::hex(h.id),
            label: h.label.clone(),
            hostname: h.hostname.clone(),
        }
    }
}

fn bad(msg: impl Into<String>) -> anyhow::Error {
    BadInput::new(msg).into()
}

fn main() -> ExitCode {
    cli_support::process::main("gateway", &pipeline_ipc::IpcError::is_input_error, run)
}

fn seconds(flag: &str, v: f64) -> anyhow::Result<Duration> {
    if !(v.is_finite() && (0.0..=86_400.0).contains(&v)) {
        return Err(bad(format!("{flag} {v} must be 0 to 86400 s")));
    }
    Ok(Duration::from_secs_f64(v))
}

/// Runs the gateway: `--clean-stale` alone, else checks the flags, opens the node and the zenoh
/// session, carries the services one way until SIGINT/SIGTERM, then prints the counts and writes
/// the summary.
fn run(args: Args) -> anyhow::Result<()> {
    quiet_iceoryx_logs();
    let run = RunId::new(&args.run_id).map_err(|e| bad(e.to_string()))?;
    if args.clean_stale {
        let r = remove_stale(&run)?;
        println!(
            "gateway: run {run}: removed {} stale nodes, {} failed",
            r.removed, r.failed
        );
        return Ok(());
    }
    let Checked {
        key_run,
        direction,
        endpoint,
        services,
        wait_match,
        wait_timeout,
    } = checked_flags(&args)?;
    if let Some(cpu) = args.cpu {
        if let Err(w) = pipeline_rt::pin_to_cpu(cpu) {
            tracing::warn!("{w}");
        }
    }
    let host = if args.host_label.is_empty() {
        HostId::of_this_process()
    } else {
        HostId::detect(&args.host_label)
    };
    let proc_interval = Duration::from_millis(args.proc_interval_ms);
    let role = match (args.listen, args.connect) {
        (true, _) => link::Role::Listen,
        (_, true) => link::Role::Connect,
        _ => return Err(bad("--listen or --connect is required")),
    };
    // The node first: it installs iceoryx2's SIGINT/SIGTERM handling that the loops poll.
    let node_role = match direction {
        Direction::Export => "gateway/export",
        Direction::Import => "gateway/import",
    };
    let node = pipeline_ipc::services::create_node(&run, node_role)?;
    let session = link::open(&endpoint, role)?;
    tracing::info!(
        ?direction,
        %endpoint,
        ?role,
        host = %HostId::hex(host.id),
        zid = %session.zid(),
        "zenoh session open"
    );
    let (json, line) = match direction {
        Direction::Export => run_export(
            &export::ExportOptions {
                run,
                key_run,
                services,
                wait_match,
                host,
                proc_interval,
            },
            &session,
            &node,
        )?,
        Direction::Import => run_import(
            &import::ImportOptions {
                run,
                key_run,
                services,
                host,
                proc_interval,
                wait_for_subscribers: args.wait_for_subscribers,
                wait_timeout,
                max_age_ns: (args.max_age_ms * 1e6).round() as u64,
                queue_len: args.queue_len,
                local_latency: args.local_latency,
            },
            &session,
            &node,
        )?,
    };
    println!("{line}");
    if let Some(out) = &args.summary_out {
        cli_support::atomic_file::write_atomic(out, format!("{json}\n").as_bytes())
            .with_context(|| format!("writing --summary-out {}", out.display()))?;
    }
    if let Err(e) = session.close().wait() {
        tracing::debug!("closing the zenoh session: {e}");
    }
    Ok(())
}

/// The flags of a link, checked.
struct Checked {
    key_run: String,
    direction: Direction,
    endpoint: String,
    services: Vec<service::Service>,
    wait_match: Duration,
    wait_timeout: Duration,
}

/// Checks the flags of a link in flag order (bad input naming the flag), and that
/// `--summary-out` can be written.
fn checked_flags(args: &Args) -> anyhow::Result<Checked> {
    let key_run = args.key_run.clone().unwrap_or_else(|| args.run_id.clone());
    RunId::new(&key_run).map_err(|e| bad(format!("--key-run: {e}")))?;
    let direction = args
        .direction
        .ok_or_else(|| bad("--direction export|import is required"))?;
    let endpoint = args
        .endpoint
        .clone()
        .ok_or_else(|| bad("--endpoint tcp/HOST:PORT is required"))?;
    link::check_endpoint(&endpoint).map_err(bad)?;
    let services =
        service::parse_list(&args.services).map_err(|e| bad(format!("--services: {e}")))?;
    let wait_match = seconds("--wait-match-s", args.wait_match_s)?;
    let wait_timeout = seconds("--wait-timeout-s", args.wait_timeout_s)?;
    if !(args.max_age_ms.is_finite() && (0.0..=60_000.0).contains(&args.max_age_ms)) {
        return Err(bad(format!(
            "--max-age-ms {} must be 0 to 60000",
            args.max_age_ms
        )));
    }
    if !(1..=1 << 24).contains(&args.queue_len) {
        return Err(bad(format!(
            "--queue-len {} must be 1 to 16777216",
            args.queue_len
        )));
    }
    if !(10..=60_000).contains(&args.proc_interval_ms) {
        return Err(bad(format!(
            "--proc-interval-ms {} must be 10 to 60000",
            args.proc_interval_ms
        )));
    }
    if let Some(out) = &args.summary_out {
        cli_support::atomic_file::check_output(out, &[])?;
    }
    Ok(Checked {
        key_run,
        direction,
        endpoint,
        services,
        wait_match,
        wait_timeout,
    })
}

/// Runs the export until SIGINT/SIGTERM: its summary (JSON) and its line of counts.
fn run_export(
    opts: &export::ExportOptions,
    session: &zenoh::Session,
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
) -> anyhow::Result<(String, String)> {
    let s = export::run(opts, session, node)?;
    let line = format!(
        "gateway export: forwarded {}, dropped_by_gateway {} ({})",
        s.forwarded,
        s.dropped_by_gateway,
        s.services
            .iter()
            .map(|(k, c)| format!("{k} {}/{}", c.forwarded, c.dropped_by_gateway))
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok((serde_json::to_string_pretty(&s)?, line))
}

/// Runs the import until SIGINT/SIGTERM: its summary (JSON) and its line of counts and link
/// latency.
fn run_import(
    opts: &import::ImportOptions,
    session: &zenoh::Session,
    node: &iceoryx2::prelude::Node<iceoryx2::prelude::ipc::Service>,
) -> anyhow::Result<(String, String)> {
    let s = import::run(opts, session, node)?;
    let fmt = |v: Option<f64>| v.map_or_else(|| "-".to_string(), |v| format!("{v:.0}"));
    let line = format!(
        "gateway import: forwarded {}, dropped_by_gateway {} ({}); link latency us p50 {} p99 {} max {}",
        s.forwarded,
        s.dropped_by_gateway,
        s.services
            .iter()
            .map(|(k, c)| format!("{k} {}/{}", c.counts.forwarded, c.counts.dropped_by_gateway))
            .collect::<Vec<_>>()
            .join(", "),
        fmt(s.link_latency_us.p50),
        fmt(s.link_latency_us.p99),
        fmt(s.link_latency_us.max),
    );
    Ok((serde_json::to_string_pretty(&s)?, line))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_flag_has_a_help_line() {
        cli_support::docs::assert_flags_documented::<Args>();
    }
}
