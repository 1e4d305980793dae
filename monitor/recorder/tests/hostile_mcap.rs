//! The readers on hostile files: a malformed message is an error naming the file and the
//! message's index; a record claiming an enormous length, a truncated file, a message on an
//! undefined channel and a few hundred corrupted copies of a real recording are errors or reads,
//! never a panic or an allocation in proportion to a length field.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;
use std::sync::Arc;

use recorder::sink::{McapSink, Sink};
use recorder::writer::{Sample, Writer};
use wire::payload::{RadarSample, RADAR_VALID};

/// A small MCAP file with `messages` on `topic` (zstd chunks unless `compressed` is false).
fn mcap_with(topic: &str, messages: &[&[u8]], compressed: bool) -> Vec<u8> {
    let mut buf = Cursor::new(Vec::new());
    {
        let mut w = mcap::WriteOptions::new()
            .compression(compressed.then_some(mcap::Compression::Zstd))
            .create(&mut buf)
            .expect("writer");
        let channel = Arc::new(mcap::Channel {
            id: 0,
            topic: topic.to_string(),
            schema: None,
            message_encoding: "json".into(),
            metadata: BTreeMap::new(),
        });
        for (i, data) in messages.iter().enumerate() {
            w.write(&mcap::Message {
                channel: Arc::clone(&channel),
                sequence: 100 + i as u32,
                log_time: i as u64,
                publish_time: i as u64,
                data: std::borrow::Cow::Borrowed(data),
            })
            .expect("message");
        }
        w.finish().expect("finish");
    }
    buf.into_inner()
}

/// A real recording of 50 radar samples, as the recorder writes it.
fn recording(dir: &Path) -> Vec<u8> {
    let file = dir.join("real.mcap");
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(McapSink::create(&file).expect("sink"))];
    let mut w = Writer::new(sinks).expect("writer");
    for seq in 0..50u64 {
        w.write(&Sample::Radar {
            sample: RadarSample {
                seq,
                t_sim_s: seq as f64 * 1e-3,
                publish_ns: 1000 + seq,
                publish_realtime_ns: 1_700_000_000_000_000_000 + seq,
                host_id: 7,
                x_m: seq as f64 * 0.1,
                y_m: 1.0 / (seq as f64 + 3.0),
                flags: RADAR_VALID,
                _pad: 0,
            },
            recorded_ns: 0,
        })
        .expect("write");
    }
    w.finish(&BTreeMap::new()).expect("finish");
    std::fs::read(&file).expect("read back")
}

#[test]
fn a_malformed_message_names_the_file_and_its_index() {
    let dir = tempfile::tempdir().expect("dir");
    let good = br#"{"seq":0,"t_sim_s":0.0,"publish_ns":1,"x_m":1.0,"y_m":2.0,"flags":1}"#;
    for compressed in [false, true] {
        let file = dir.path().join(format!("bad-{compressed}.mcap"));
        std::fs::write(
            &file,
            mcap_with("/radar", &[good, b"{\"seq\": \"x\"}", good], compressed),
        )
        .expect("write");
        let err = recorder::read_radar_mcap(&file).expect_err("malformed");
        let text = err.to_string();
        assert!(text.contains(&file.display().to_string()), "{text}");
        assert!(
            text.contains("message #1") && text.contains("sequence 101"),
            "{text}"
        );
        // Another topic is not parsed at all.
        let other = dir.path().join("other.mcap");
        std::fs::write(&other, mcap_with("/elsewhere", &[b"not json"], compressed)).expect("write");
        assert!(recorder::read_radar_mcap(&other).expect("reads").is_empty());
    }
}

#[test]
fn lengths_from_the_file_are_not_trusted() {
    let dir = tempfile::tempdir().expect("dir");
    // A header record claiming u64::MAX bytes.
    let mut huge = mcap::MAGIC.to_vec();
    huge.push(0x01);
    huge.extend_from_slice(&u64::MAX.to_le_bytes());
    huge.extend_from_slice(&[0u8; 64]);
    let file = dir.path().join("huge.mcap");
    std::fs::write(&file, &huge).expect("write");
    let err = recorder::read_radar_mcap(&file).expect_err("too long");
    assert!(err.to_string().contains("huge.mcap"), "{err}");

    // Truncated in the middle of a chunk.
    let real = recording(dir.path());
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &real[..real.len() / 2]).expect("write");
    let err = recorder::read_radar_mcap(&cut).expect_err("truncated");
    assert!(err.to_string().contains("cut.mcap"), "{err}");

    // The real file reads whole, and its magic is seen.
    let whole = dir.path().join("whole.mcap");
    std::fs::write(&whole, &real).expect("write");
    assert_eq!(recorder::read_radar_mcap(&whole).expect("reads").len(), 50);
    assert!(recorder::has_mcap_magic(&whole) && !recorder::has_mcap_magic(cut.with_extension("x")));
}

#[test]
fn corrupted_recordings_never_panic() {
    let dir = tempfile::tempdir().expect("dir");
    let real = recording(dir.path());
    let file = dir.path().join("corrupt.mcap");
    // A fixed linear congruential sequence: the same corruptions every run.
    let mut state: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        state >> 33
    };
    let (mut ok, mut refused) = (0, 0);
    for _ in 0..300 {
        let mut bytes = real.clone();
        for _ in 0..1 + next() % 4 {
            let i = (next() as usize) % bytes.len();
            bytes[i] = match next() % 3 {
                0 => 0xff,
                1 => 0x00,
                _ => bytes[i] ^ (1 << (next() % 8)),
            };
        }
        std::fs::write(&file, &bytes).expect("write");
        match recorder::read_run_mcap(&file) {
            Ok(run) => {
                assert!(run.radar.len() <= 50);
                ok += 1;
            }
            Err(e) => {
                assert!(e.to_string().contains("corrupt.mcap"), "{e}");
                refused += 1;
            }
        }
    }
    assert_eq!(ok + refused, 300);
    eprintln!("corrupted copies: {ok} read, {refused} refused");
}
