//! One tracker scan at N = 100, 1 000 and 10 000 vehicles (the scale scenes: constant vehicle
//! and clutter density, so detections grow with N), to show how a scan's cost scales with N.
//! Each case first runs 30 scans (3 s) so that the tracks are confirmed, then times one `step`
//! on a copy of that tracker (the copy is made outside the timing). Filters: the test-only
//! constant-velocity Kalman filter (`tests/support/cv.rs`). `threads` 1, and 2 at 10 000.
//!
//! `cargo bench -p multi-target --bench scan`

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use multi_target::{Detection, TrackInit, Tracker, TrackerConfig};

#[path = "../tests/support/cv.rs"]
mod cv;

fn prepared(
    n: usize,
    threads: usize,
) -> (
    Tracker<impl Fn(&TrackInit) -> cv::CvKalman + Sync + Clone>,
    f64,
    Vec<Detection>,
) {
    let scene = traffic::builtin::scale_scene(n, 10.0, 1).expect("scale scene");
    let r = scene.radar.sigma_x_m * scene.radar.sigma_x_m;
    let factory = move |init: &TrackInit| cv::CvKalman::from_init(init, 4.0, r);
    let cfg = TrackerConfig {
        threads,
        ..TrackerConfig::default()
    };
    let mut tr = Tracker::new(cfg, factory).expect("config");
    let mut stream = traffic::ScanStream::new(scene, 2).expect("stream");
    let to_dets = |s: &traffic::Scan| {
        s.detections
            .iter()
            .map(|d| Detection::new(d.x_m, d.y_m))
            .collect::<Vec<_>>()
    };
    for _ in 0..30 {
        let scan = stream.next_scan().expect("scan").expect("finite");
        tr.step(scan.t_s, &to_dets(&scan)).expect("step");
    }
    let scan = stream.next_scan().expect("scan").expect("finite");
    eprintln!(
        "N = {n}: {} tracks ({} confirmed), {} detections in the timed scan",
        tr.tracks().len(),
        tr.confirmed().count(),
        scan.detections.len()
    );
    (tr, scan.t_s, to_dets(&scan))
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("tracker_scan");
    g.sample_size(20);
    for (n, threads) in [(100, 1), (1_000, 1), (10_000, 1), (10_000, 2)] {
        let (tr, t_s, dets) = prepared(n, threads);
        g.bench_with_input(
            BenchmarkId::new(format!("threads{threads}"), n),
            &n,
            |b, _| {
                b.iter_batched(
                    || tr.clone(),
                    |mut t| {
                        t.step(t_s, &dets).expect("step");
                        t
                    },
                    BatchSize::LargeInput,
                )
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
