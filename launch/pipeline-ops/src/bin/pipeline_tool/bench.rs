//! The two reference measurements of `launch/bench-latency.sh`:
//! - `bench-hop`: a publisher (this process) sends radar-sized samples through the pipeline's own
//!   radar service settings (same payload, same builders, notify after each sample) at the radar
//!   rate with absolute-deadline pacing, to a subscriber in a child process that waits with the
//!   estimators' own loop (`pipeline_ipc::wait`, `estimator-run --wait ...`); the child records
//!   receive time minus publish time.
//! - `bench-timer`: absolute sleeps at the radar rate (cyclictest-style), recording the wake-up
//!   lateness; a deadline miss is a wake-up later than the deadline budget.

use std::io::Read;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use iceoryx2::prelude::PortFactory as _;
use monitor::stats::NsHistogram;
use pipeline_ipc::housekeeping::termination_requested;
use pipeline_ipc::ports::{Receiver, Sender};
use pipeline_ipc::wait::{self, Drained, PollPause, WaitMode};
use pipeline_ipc::{services, RunId};
use pipeline_rt as rt;
use pipeline_rt::clock::monotonic_ns;
use wire::payload::{RadarSample, RADAR_LAST, RADAR_VALID};

#[derive(clap::Args, Debug)]
pub struct HopArgs {
    /// Samples to send.
    #[arg(long, default_value_t = 10_000)]
    samples: u64,
    /// Send rate (the radar rate).
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// How the subscriber waits: like `estimator-run --wait waitset|spin|predictive`.
    #[arg(long, value_enum, default_value_t = WaitMode::Waitset)]
    wait: WaitMode,
    /// Also write the latency distribution as an HdrHistogram `.hgrm` file (microseconds).
    #[arg(long)]
    hgrm: Option<PathBuf>,
    /// CPU of the publisher (like the emulator).
    #[arg(long, default_value_t = 0)]
    cpu_pub: usize,
    /// CPU of the subscriber (like an estimator).
    #[arg(long, default_value_t = 1)]
    cpu_sub: usize,
    /// SCHED_FIFO priority of both sides (with mlockall), like `--rt-priority` of the pipeline.
    #[arg(long)]
    rt_priority: Option<i32>,
}

#[derive(clap::Args, Debug)]
pub struct HopSubArgs {
    /// The publisher's private run id.
    #[arg(long)]
    run_id: String,
    /// How to wait for samples.
    #[arg(long, value_enum)]
    wait: WaitMode,
    /// CPU to pin to.
    #[arg(long)]
    cpu: usize,
    /// SCHED_FIFO priority (with mlockall).
    #[arg(long)]
    rt_priority: Option<i32>,
    /// Write the latency distribution as an HdrHistogram `.hgrm` file.
    #[arg(long)]
    hgrm: Option<PathBuf>,
}

#[derive(clap::Args, Debug)]
pub struct TimerArgs {
    /// Wake-ups to measure.
    #[arg(long, default_value_t = 10_000)]
    samples: u64,
    /// Wake-up rate (the radar rate).
    #[arg(long, default_value_t = 1000.0)]
    rate_hz: f64,
    /// CPU to pin to (like the emulator).
    #[arg(long, default_value_t = 0)]
    cpu: usize,
    /// A wake-up later than this is a deadline miss; default: the period.
    #[arg(long)]
    deadline_us: Option<f64>,
    /// Also write the lateness distribution as an HdrHistogram `.hgrm` file (microseconds).
    #[arg(long)]
    hgrm: Option<PathBuf>,
    /// SCHED_FIFO priority (with mlockall).
    #[arg(long)]
    rt_priority: Option<i32>,
}

/// Timer slack, `cpu` and SCHED_FIFO like a pipeline process; a refusal is a warning.
fn prepare(tag: &str, cpu: usize, rt_priority: Option<i32>) {
    for w in rt::prepare_thread(Some(cpu), rt_priority) {
        tracing::warn!("{tag}: {w}");
    }
}

fn write_hgrm(path: Option<&std::path::Path>, h: &NsHistogram) -> anyhow::Result<()> {
    if let Some(p) = path {
        cli_support::atomic_file::write_atomic(p, monitor::export::hgrm(h).as_bytes())
            .with_context(|| format!("writing --hgrm {}", p.display()))?;
    }
    Ok(())
}

fn json_latency(h: &NsHistogram) -> serde_json::Value {
    let l = h.latency_us();
    serde_json::json!({"samples": l.samples, "p50": l.p50, "p90": l.p90, "p99": l.p99,
        "p999": l.p999, "max": l.max})
}

pub fn timer(a: TimerArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.rate_hz > 0.0 && a.rate_hz.is_finite(),
        "--rate-hz must be positive"
    );
    prepare("bench-timer", a.cpu, a.rt_priority);
    let period_ns = (1e9 / a.rate_hz).round() as u64;
    let deadline_ns = a.deadline_us.map_or(period_ns, |d| (d * 1e3) as u64);
    let mut h = NsHistogram::new();
    let mut misses = 0u64;
    let start = monotonic_ns() + 2_000_000;
    for k in 0..a.samples {
        let due = start + k * period_ns;
        rt::sleep_until_ns(due, termination_requested);
        let late = monotonic_ns().saturating_sub(due);
        h.record(late);
        if late > deadline_ns {
            misses += 1;
        }
    }
    write_hgrm(a.hgrm.as_deref(), &h)?;
    let mut v = json_latency(&h);
    v["deadline_misses"] = misses.into();
    v["deadline_us"] = (deadline_ns as f64 / 1e3).into();
    println!("{v}");
    Ok(())
}

pub fn hop(a: HopArgs) -> anyhow::Result<()> {
    anyhow::ensure!(
        a.rate_hz > 0.0 && a.rate_hz.is_finite(),
        "--rate-hz must be positive"
    );
    let run = RunId::new(&format!("bench-hop-{}", std::process::id()))?;
    prepare("bench-hop", a.cpu_pub, a.rt_priority);
    let node = services::create_node(&run, "bench-pub")?;
    let service = services::radar_service(&node, &run)?;
    let tx = Sender::new(
        &service,
        &services::event_service(&node, &run, services::RADAR)?,
    )?;
    let exe = std::env::current_exe().context("locating pipeline-tool")?;
    let wait = a.wait.name();
    let mut cmd = Command::new(exe);
    cmd.args(["bench-hop-sub", "--run-id", run.as_str(), "--wait", wait])
        .args(["--cpu", &a.cpu_sub.to_string()]);
    if let Some(p) = a.rt_priority {
        cmd.args(["--rt-priority", &p.to_string()]);
    }
    if let Some(h) = &a.hgrm {
        cmd.arg("--hgrm").arg(h);
    }
    let mut child = cmd
        .stdout(Stdio::piped())
        .spawn()
        .context("starting the bench subscriber")?;
    let since = Instant::now();
    while service.dynamic_config().number_of_subscribers() < 1 {
        if since.elapsed() > Duration::from_secs(20) || termination_requested() {
            let _ = child.kill();
            anyhow::bail!("the bench subscriber did not connect");
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let period_ns = (1e9 / a.rate_hz).round() as u64;
    let start = monotonic_ns() + 5_000_000;
    for seq in 0..a.samples {
        rt::sleep_until_ns(start + seq * period_ns, termination_requested);
        if termination_requested() {
            break;
        }
        let last = seq + 1 == a.samples;
        tx.send(RadarSample {
            seq,
            t_sim_s: seq as f64 / a.rate_hz,
            publish_ns: monotonic_ns(),
            // The bare hop measures CLOCK_MONOTONIC only; 0 = no realtime stamp, unknown host.
            publish_realtime_ns: 0,
            host_id: 0,
            x_m: 0.0,
            y_m: 0.0,
            flags: RADAR_VALID | if last { RADAR_LAST } else { 0 },
            _pad: 0,
        })?;
    }
    let mut out = String::new();
    if let Some(mut stdout) = child.stdout.take() {
        stdout.read_to_string(&mut out)?;
    }
    let status = child.wait()?;
    anyhow::ensure!(status.success(), "the bench subscriber failed ({status})");
    print!("{out}");
    Ok(())
}

pub fn hop_sub(a: HopSubArgs) -> anyhow::Result<()> {
    let run = RunId::new(&a.run_id)?;
    prepare("bench-hop-sub", a.cpu, a.rt_priority);
    let node = services::create_node(&run, "bench-sub")?;
    let rx = Receiver::<RadarSample>::new(
        &services::radar_service(&node, &run)?,
        &services::event_service(&node, &run, services::RADAR)?,
    )?;
    // The estimators' own wait loop, on a bare subscriber; every sample is one latency.
    let mut h = NsHistogram::new();
    wait::serve(
        &rx,
        a.wait,
        PollPause::Yield,
        || -> anyhow::Result<Drained> {
            let mut newest = None;
            while let Some(s) = rx.receive()? {
                h.record(monotonic_ns().saturating_sub(s.publish_ns));
                if s.is_last() {
                    return Ok(Drained::Finished);
                }
                newest = Some(s.publish_ns);
            }
            Ok(Drained::from(newest))
        },
    )?;
    write_hgrm(a.hgrm.as_deref(), &h)?;
    println!("{}", json_latency(&h));
    Ok(())
}
