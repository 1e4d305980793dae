//! `hostile_peer`: a foreign process that joins a live run through the documented ABI and sends
//! bad samples, for `tests/pipeline-tests/tests/hostile_peer.rs`.
//!
//! It opens the run's radar and estimate services with `pipeline_ipc`'s builders (as any peer
//! would), subscribes to the radar (so it counts as one of the emulator's radar subscribers) and
//! publishes on both. When the stream's simulated time reaches each `--at-s` instant it sends one
//! burst; `L` is the newest legitimate sample it received and `O` the one [`BACK`] seqs before:
//!
//! | radar class | sample |
//! |---|---|
//! | `seq_plus_1e12` | `L` with seq + 10^12 |
//! | `seq_max` | `L` with seq 2^64-1 |
//! | `t_plus_1e6` | `O` with t + 10^6 s |
//! | `t_1e308` | `O` with t = 1e308 |
//! | `nan_position` | `O` with x NaN, flagged VALID |
//! | `inf_position` | `O` with y +inf, flagged VALID |
//! | `unknown_flags` | `O` with flag bit 7 |
//! | `duplicate` | `O` exactly |
//! | `older_seq` | `O` moved 5 m (an older seq with new content) |
//!
//! | estimate class (name `--as-name`, seq of `O` unless said) | estimate |
//! |---|---|
//! | `seq_max` | seq 2^64-1 |
//! | `unknown_algo` | algorithm code 77 |
//! | `bad_name` | name bytes `ff fe` (not UTF-8) |
//! | `nan_state` | x, y NaN without the DIVERGED bit |
//!
//! Every radar sample is one the estimators refuse (seq jump, out-of-order seq, unknown flags),
//! so every legitimate radar seq keeps exactly one estimate from each of them. `O` is [`BACK`]
//! samples old so that the monitor has long taken the emulator's own copy of that seq.
//!
//! It runs until SIGINT/SIGTERM, then prints one JSON line: its pid, the bursts sent and the
//! samples sent per class. Usage: `hostile_peer --run-id R [--at-s 1.0,2.0] [--as-name ekf]`.

use std::collections::{BTreeMap, VecDeque};
use std::process::ExitCode;
use std::time::Duration;

use pipeline_ipc::housekeeping::{quiet_iceoryx_logs, termination_requested};
use pipeline_ipc::ports::{Receiver, Sender};
use pipeline_ipc::{services, RunId};
use wire::payload::{
    encode_name, AnswerTimes, Estimate, RadarSample, VehicleState, ALGO_EKF, RADAR_VALID,
};

/// How many samples before the newest one the "old" sample `O` is.
const BACK: u64 = 100;

struct Args {
    run_id: String,
    at_s: Vec<f64>,
    as_name: String,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        run_id: String::new(),
        at_s: vec![1.0],
        as_name: "ekf".into(),
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or(format!("{flag} needs a value"));
        match flag.as_str() {
            "--run-id" => args.run_id = value()?,
            "--as-name" => args.as_name = value()?,
            "--at-s" => {
                args.at_s = value()?
                    .split(',')
                    .map(|v| {
                        v.trim()
                            .parse::<f64>()
                            .map_err(|e| format!("--at-s {v}: {e}"))
                    })
                    .collect::<Result<_, _>>()?;
                if args.at_s.iter().any(|t| !t.is_finite()) {
                    return Err("--at-s must be finite".into());
                }
                args.at_s.sort_by(f64::total_cmp);
            }
            other => return Err(format!("unknown argument {other}")),
        }
    }
    if args.run_id.is_empty() {
        return Err("--run-id is required".into());
    }
    Ok(args)
}

/// Counts of what was sent, by class.
type Sent = BTreeMap<String, u64>;

fn radar_burst(newest: &RadarSample, old: &RadarSample) -> Vec<(&'static str, RadarSample)> {
    let l = *newest;
    let o = *old;
    vec![
        (
            "seq_plus_1e12",
            RadarSample {
                seq: l.seq + 1_000_000_000_000,
                ..l
            },
        ),
        ("seq_max", RadarSample { seq: u64::MAX, ..l }),
        (
            "t_plus_1e6",
            RadarSample {
                t_sim_s: o.t_sim_s + 1e6,
                ..o
            },
        ),
        (
            "t_1e308",
            RadarSample {
                t_sim_s: 1e308,
                ..o
            },
        ),
        (
            "nan_position",
            RadarSample {
                x_m: f64::NAN,
                flags: RADAR_VALID,
                ..o
            },
        ),
        (
            "inf_position",
            RadarSample {
                y_m: f64::INFINITY,
                flags: RADAR_VALID,
                ..o
            },
        ),
        (
            "unknown_flags",
            RadarSample {
                flags: o.flags | 1 << 7,
                ..o
            },
        ),
        ("duplicate", o),
        (
            "older_seq",
            RadarSample {
                x_m: o.x_m + 5.0,
                ..o
            },
        ),
    ]
}

fn estimate_burst(old: &RadarSample, name: [u8; 32], pid: u32) -> Vec<(&'static str, Estimate)> {
    let base = Estimate {
        seq: old.seq,
        name,
        algo: ALGO_EKF,
        status: 1,
        t_sim_s: old.t_sim_s,
        times: AnswerTimes {
            radar_publish_ns: old.publish_ns,
            radar_publish_realtime_ns: old.publish_realtime_ns,
            radar_host_id: old.host_id,
            receive_ns: old.publish_ns,
            publish_ns: old.publish_ns,
            publish_realtime_ns: old.publish_realtime_ns,
            host_id: old.host_id,
        },
        compute_ns: 0,
        state: VehicleState {
            x_m: if old.x_m.is_finite() { old.x_m } else { 0.0 },
            y_m: if old.y_m.is_finite() { old.y_m } else { 0.0 },
            v_mps: 10.0,
            ..VehicleState::default()
        },
        weights: [0.0; 3],
        variance: [f64::NAN; 4],
        pid,
        _pad: 0,
    };
    let mut bad_name = [0u8; 32];
    bad_name[..5].copy_from_slice(b"\xff\xfeekf");
    vec![
        (
            "seq_max",
            Estimate {
                seq: u64::MAX,
                ..base
            },
        ),
        ("unknown_algo", Estimate { algo: 77, ..base }),
        (
            "bad_name",
            Estimate {
                name: bad_name,
                ..base
            },
        ),
        (
            "nan_state",
            Estimate {
                state: VehicleState {
                    x_m: f64::NAN,
                    y_m: f64::NAN,
                    ..base.state
                },
                ..base
            },
        ),
    ]
}

fn run(args: &Args) -> Result<(u64, Sent, Sent), String> {
    quiet_iceoryx_logs();
    let err = |e: pipeline_ipc::IpcError| e.to_string();
    let run = RunId::new(&args.run_id).map_err(err)?;
    let name = encode_name(&args.as_name).map_err(|e| e.to_string())?;
    let pid = std::process::id();
    let node = services::create_node(&run, "hostile-peer").map_err(err)?;
    let radar_service = services::radar_service(&node, &run).map_err(err)?;
    let radar_events = services::event_service(&node, &run, services::RADAR).map_err(err)?;
    let estimate_service = services::estimate_service(&node, &run).map_err(err)?;
    let estimate_events = services::event_service(&node, &run, services::ESTIMATE).map_err(err)?;
    let radar_tx = Sender::new(&radar_service, &radar_events).map_err(err)?;
    let estimate_tx = Sender::new(&estimate_service, &estimate_events).map_err(err)?;
    let radar_rx = Receiver::<RadarSample>::new(&radar_service, &radar_events).map_err(err)?;
    let mut history: VecDeque<RadarSample> = VecDeque::with_capacity(BACK as usize + 1);
    let mut pending: VecDeque<f64> = args.at_s.iter().copied().collect();
    let (mut radar_sent, mut estimates_sent) = (Sent::new(), Sent::new());
    let mut bursts = 0;
    while !termination_requested() {
        radar_rx.clear_events().map_err(err)?;
        while let Some(s) = radar_rx.receive().map_err(err)? {
            // Only the emulator's stream is history: the peer also receives its own samples.
            let follows = history
                .back()
                .is_none_or(|h| s.seq > h.seq && s.seq - h.seq < 1000);
            if follows {
                if history.back().is_some_and(|h| s.seq != h.seq + 1) {
                    history.clear(); // a sample it missed: start the window again
                }
                if history.len() > BACK as usize {
                    history.pop_front();
                }
                history.push_back(s);
            }
        }
        let (Some(newest), Some(old)) = (history.back().copied(), history.front().copied()) else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        let due = pending.front().is_some_and(|&t| newest.t_sim_s >= t);
        if due && newest.seq - old.seq == BACK {
            pending.pop_front();
            bursts += 1;
            for (class, sample) in radar_burst(&newest, &old) {
                radar_tx.send(sample).map_err(err)?;
                *radar_sent.entry(class.to_string()).or_default() += 1;
            }
            for (class, e) in estimate_burst(&old, name, pid) {
                estimate_tx.send(e).map_err(err)?;
                *estimates_sent.entry(class.to_string()).or_default() += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok((bursts, radar_sent, estimates_sent))
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("hostile_peer: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok((bursts, radar, estimate)) => {
            let summary = serde_json::json!({
                "pid": std::process::id(),
                "bursts": bursts,
                "radar": radar,
                "estimate": estimate,
            });
            println!("{summary}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("hostile_peer: {e}");
            ExitCode::FAILURE
        }
    }
}
