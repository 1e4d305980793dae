//! A header + slice sample crosses whole, grows past the initial room, and is cut (and counted) past the maximum.

use pipeline_ipc::housekeeping::list_services;
use pipeline_ipc::services::{self, RunId};
use pipeline_ipc::slices::{SliceReceiver, SliceSender, INITIAL_SLICE_LEN, MAX_SLICE_LEN};
use shared_types::payload::{Detection, ScanHeader};

#[test]
fn a_scan_larger_than_the_initial_room_crosses_whole_and_an_oversized_one_is_cut() {
    let run = RunId::new(&format!("slice-{}", std::process::id())).unwrap();
    {
        let node = services::create_node(&run, "test").unwrap();
        let scans = services::scan_service(&node, &run).unwrap();
        let events = services::event_service(&node, &run, services::SCAN).unwrap();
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
    }
    assert!(list_services(&run).unwrap().is_empty());
}
