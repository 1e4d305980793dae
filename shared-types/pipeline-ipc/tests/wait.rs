//! The one wait loop hands every sample to `drain` in each wait mode and ends when `drain` says
//! it is finished; an error of `drain` ends it too and is returned.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use pipeline_ipc::ports::{Receiver, Sender};
use pipeline_ipc::services::{self, RunId};
use pipeline_ipc::wait::{serve, Drained, PollPause, WaitMode};
use wire::payload::{RadarSample, RADAR_LAST, RADAR_VALID};

fn sample(seq: u64, last: bool) -> RadarSample {
    RadarSample {
        seq,
        t_sim_s: seq as f64 * 1e-3,
        publish_ns: pipeline_rt::clock::monotonic_ns(),
        flags: RADAR_VALID | if last { RADAR_LAST } else { 0 },
        ..RadarSample::default()
    }
}

#[test]
fn every_mode_drains_every_sample_and_ends_when_the_reader_is_finished() {
    pipeline_ipc::housekeeping::quiet_iceoryx_logs();
    let run = RunId::new(&format!("wait-{}", std::process::id())).unwrap();
    let node = services::create_node(&run, "test").unwrap();
    let radar = services::radar_service(&node, &run).unwrap();
    let events = services::event_service(&node, &run, services::RADAR).unwrap();
    let rx = Receiver::new(&radar, &events).unwrap();
    let tx = Sender::new(&radar, &events).unwrap();
    for mode in [WaitMode::Waitset, WaitMode::Spin, WaitMode::Predictive] {
        for seq in 0..5 {
            tx.send(sample(seq, seq == 4)).unwrap();
        }
        let mut seen = Vec::new();
        let result: Result<(), pipeline_ipc::IpcError> = serve(&rx, mode, PollPause::Yield, || {
            let mut newest = None;
            while let Some(s) = rx.receive()? {
                seen.push(s.seq);
                if s.is_last() {
                    return Ok(Drained::Finished);
                }
                newest = Some(s.publish_ns);
            }
            Ok(Drained::from(newest))
        });
        result.unwrap();
        assert_eq!(seen, vec![0, 1, 2, 3, 4], "{}", mode.name());
    }
}

#[test]
fn an_error_of_the_reader_ends_the_loop_and_is_returned() {
    pipeline_ipc::housekeeping::quiet_iceoryx_logs();
    let run = RunId::new(&format!("waite-{}", std::process::id())).unwrap();
    let node = services::create_node(&run, "test").unwrap();
    let radar = services::radar_service(&node, &run).unwrap();
    let events = services::event_service(&node, &run, services::RADAR).unwrap();
    let rx = Receiver::new(&radar, &events).unwrap();
    for mode in [WaitMode::Waitset, WaitMode::Spin, WaitMode::Predictive] {
        let result = serve(
            &rx,
            mode,
            PollPause::Spin,
            || -> Result<Drained, TestError> { Err(TestError::Refused(mode.name())) },
        );
        assert_eq!(result, Err(TestError::Refused(mode.name())));
    }
}

#[derive(Debug, PartialEq)]
enum TestError {
    Refused(&'static str),
    Ipc(String),
}

impl From<pipeline_ipc::IpcError> for TestError {
    fn from(e: pipeline_ipc::IpcError) -> Self {
        TestError::Ipc(e.to_string())
    }
}
