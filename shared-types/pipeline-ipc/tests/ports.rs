//! Samples cross between the port pairs of a run and the run leaves no service behind: a
//! fixed-size sample (sender, receiver, poller), and a header + slice sample that grows past the
//! initial room and is cut (and counted) past the maximum.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use iceoryx2::prelude::*;
use pipeline_ipc::housekeeping::list_services;
use pipeline_ipc::ports::{Poller, Receiver, Sender};
use pipeline_ipc::services::{self, RunId};
use pipeline_ipc::slices::{SliceReceiver, SliceSender, INITIAL_SLICE_LEN, MAX_SLICE_LEN};
use wire::payload::{Detection, RadarSample, ScanHeader, RADAR_VALID};

/// Runs `body` with a node of a fresh run, and returns the services that were left once the node
/// and every port are dropped.
fn in_a_run(tag: &str, body: impl FnOnce(&Node<ipc::Service>, &RunId)) -> Vec<String> {
    pipeline_ipc::housekeeping::quiet_iceoryx_logs();
    let run = RunId::new(&format!("{tag}-{}", std::process::id())).unwrap();
    {
        let node = services::create_node(&run, "test").unwrap();
        body(&node, &run);
    }
    list_services(&run).unwrap()
}

#[test]
fn a_sample_crosses_and_the_run_leaves_no_service_behind() {
    let left = in_a_run("unit", |node, run| {
        let radar = services::radar_service(node, run).unwrap();
        let events = services::event_service(node, run, services::RADAR).unwrap();
        let rx = Receiver::new(&radar, &events).unwrap();
        let tx = Sender::new(&radar, &events).unwrap();
        let sample = RadarSample {
            seq: 7,
            t_sim_s: 0.007,
            publish_ns: 1,
            publish_realtime_ns: 2,
            host_id: 3,
            x_m: 1.5,
            y_m: -2.0,
            flags: RADAR_VALID,
            _pad: 0,
        };
        tx.send(sample).unwrap();
        rx.clear_events().unwrap();
        assert_eq!(rx.receive().unwrap(), Some(sample));
        assert_eq!(rx.receive().unwrap(), None);
        let poller = Poller::new(&radar).unwrap();
        tx.send(sample).unwrap();
        assert_eq!(poller.receive().unwrap(), Some(sample));
        assert_eq!(rx.receive().unwrap(), Some(sample));
        assert_eq!(
            list_services(run).unwrap(),
            vec!["ycoo/".to_string() + run.as_str() + "/radar"]
        );
    });
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_scan_larger_than_the_initial_room_crosses_whole_and_an_oversized_one_is_cut() {
    let left = in_a_run("slice", |node, run| {
        let scans = services::scan_service(node, run).unwrap();
        let events = services::event_service(node, run, services::SCAN).unwrap();
        let rx = SliceReceiver::new(&scans, &events).unwrap();
        let tx = SliceSender::new(&scans, &events).unwrap();
        for n in [0usize, 3, INITIAL_SLICE_LEN * 5 + 7] {
            let items: Vec<Detection> = (0..n)
                .map(|i| Detection {
                    x_m: i as f64,
                    y_m: -(i as f64),
                })
                .collect();
            let header = ScanHeader {
                seq: n as u64,
                ..ScanHeader::default()
            };
            assert_eq!(tx.send(header, &items).unwrap(), 0);
            let got = rx
                .receive_with(|h, d| (h.seq, d.to_vec()))
                .unwrap()
                .expect("a sample");
            assert_eq!(got, (n as u64, items));
        }
        let too_many = vec![Detection { x_m: 1.0, y_m: 2.0 }; MAX_SLICE_LEN + 10];
        assert_eq!(tx.send(ScanHeader::default(), &too_many).unwrap(), 10);
        let len = rx.receive_with(|_, d| d.len()).unwrap();
        assert_eq!(len, Some(MAX_SLICE_LEN));
    });
    assert!(left.is_empty(), "{left:?}");
}
