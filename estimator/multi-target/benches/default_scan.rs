//! The production tracker's cost per scan at N = 1 000 and 10 000 scale-scene vehicles, and
//! what surrounds it in the pipeline:
//!
//! * `default_scan/N`: one `Tracker::step` of the default tracker as `adapter::build_tracker`
//!   configures it for `TrackerChoice::default()` (the traffic IMM with JPDA, the radar's rules
//!   of `TrackerConfig::for_radar`, the learnt detection noise, one thread), as `estimator track`
//!   and `tracker-run` build it, but with `TrafficImmFactory` itself as the factory (the
//!   adapter's `AlgoFactory` makes filters that cannot be copied, and the benchmark times one
//!   scan on copies of one tracker). The tracker first runs 300 scans (30 s at 10 Hz: the
//!   scene's vehicles have entered and the tracks are confirmed, about 70 % of N in view at
//!   10 000); then each iteration steps a copy of it with the next scan (the copy is made
//!   outside the timing).
//! * `default_stage/*/N`: the stages one scan of that tracker runs, on the confirmed state of
//!   the same scene (a traffic IMM per vehicle in view, started from two true detections and
//!   updated for 30 scans): `predict` (every filter's pure prediction), `gate` (the gated pairs
//!   of those predictions and the scan's detections), `jpda` (the marginals of those pairs) and
//!   `update` (every filter's PDA update with its marginals).
//! * `scan_stream/N`: the emulator's synthesis of one scan (`traffic::ScanStream::next_scan`).
//! * `gospa/N`: the monitor's GOSPA of one scan (`multi_target::gospa`, c = 5 m, p = 1) of the
//!   truth against itself shifted by 0.5 m.
//!
//! `cargo bench -p multi-target --bench default_scan`

use std::time::Duration;

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion};
use multi_target::adapter::{tracker_config, TrackerChoice};
use multi_target::gate::gated_pairs;
use multi_target::jpda::{self, WeightedEdge};
use multi_target::{
    Detection, FilterFactory, GospaParams, Prediction, RadarModel, TrackFilter, TrackInit, Tracker,
    TrackerConfig, TrafficImm, TrafficImmFactory, WeightedDetection,
};

const SIZES: [usize; 2] = [1_000, 10_000];
const RATE_HZ: f64 = 10.0;
const WARM_UP_SCANS: usize = 30;
const STEADY_SCANS: usize = 300;

fn scene(n: usize) -> traffic::Scene {
    traffic::builtin::scale_scene(n, RATE_HZ, 1).expect("scale scene")
}

fn radar_of(scene: &traffic::Scene) -> RadarModel {
    RadarModel {
        period_s: 1.0 / RATE_HZ,
        meas_sigma_m: scene.radar.sigma_x_m,
        p_detect: scene.radar.p_detect,
        clutter_per_scan: scene.radar.clutter_per_scan,
    }
}

fn to_dets(s: &traffic::Scan) -> Vec<Detection> {
    s.detections
        .iter()
        .map(|d| Detection::new(d.x_m, d.y_m))
        .collect()
}

fn next(stream: &mut traffic::ScanStream) -> traffic::Scan {
    stream.next_scan().expect("scan").expect("finite")
}

/// The default tracker (module docs) after `STEADY_SCANS` scans, and the next scan's time and
/// detections.
fn steady_tracker(n: usize) -> (Tracker<TrafficImmFactory>, f64, Vec<Detection>) {
    let scene = scene(n);
    let radar = radar_of(&scene);
    let cfg = tracker_config(&TrackerChoice::default(), &radar, 1);
    let factory = TrafficImmFactory::new(radar.meas_sigma_m).expect("factory");
    let mut tr = Tracker::new(cfg, factory).expect("tracker");
    let mut stream = traffic::ScanStream::new(scene, 2).expect("stream");
    for _ in 0..STEADY_SCANS {
        let scan = next(&mut stream);
        tr.step(scan.t_s, &to_dets(&scan)).expect("step");
    }
    let scan = next(&mut stream);
    (tr, scan.t_s, to_dets(&scan))
}

fn bench_default_scan(c: &mut Criterion) {
    let mut g = c.benchmark_group("default_scan");
    g.sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6));
    for n in SIZES {
        let (tr, t_s, dets) = steady_tracker(n);
        eprintln!(
            "N = {n}: {} tracks ({} confirmed) after {STEADY_SCANS} scans, {} detections in the \
             timed scan",
            tr.tracks().len(),
            tr.confirmed().count(),
            dets.len()
        );
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter_batched(
                || tr.clone(),
                |mut t| {
                    t.step(t_s, &dets).expect("step");
                    t
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

/// One traffic IMM per vehicle in view, updated with its own true detection for the warm-up
/// scans, and the next scan's time and detections.
struct Stages {
    filters: Vec<TrafficImm>,
    t_s: f64,
    dets: Vec<Detection>,
    cfg: TrackerConfig,
}

fn stages(n: usize) -> Stages {
    let scene = scene(n);
    let radar = radar_of(&scene);
    let cfg = TrackerConfig::for_radar(&radar);
    let factory = TrafficImmFactory::new(radar.meas_sigma_m).expect("factory");
    let mut stream = traffic::ScanStream::new(scene, 2).expect("stream");
    let position = |s: &traffic::Scan, id: u64| {
        s.truth
            .iter()
            .find(|r| r.id == id)
            .map(|r| Detection::new(r.state.x_m, r.state.y_m))
    };
    let first = next(&mut stream);
    let second = next(&mut stream);
    let mut filters: Vec<(u64, TrafficImm)> = first
        .truth
        .iter()
        .filter_map(|r| {
            let z1 = Detection::new(r.state.x_m, r.state.y_m);
            let z2 = position(&second, r.id)?;
            let init = TrackInit::two_point(z1, first.t_s, z2, second.t_s);
            Some((r.id, factory.create(&init).expect("filter")))
        })
        .collect();
    for _ in 2..WARM_UP_SCANS {
        let scan = next(&mut stream);
        for (id, f) in &mut filters {
            f.update(scan.t_s, position(&scan, *id));
        }
    }
    let scan = next(&mut stream);
    Stages {
        filters: filters.into_iter().map(|(_, f)| f).collect(),
        t_s: scan.t_s,
        dets: to_dets(&scan),
        cfg,
    }
}

/// The JPDA weights of the gated pairs, as the tracker makes them (p_D times the likelihood
/// ratio against the clutter density; a fixed density here).
fn weighted(edges: &[multi_target::assign::Edge], p_detect: f64) -> Vec<WeightedEdge> {
    edges
        .iter()
        .map(|e| WeightedEdge {
            row: e.row,
            col: e.col,
            weight: p_detect * (-0.5 * e.cost).exp() * 1e4,
        })
        .collect()
}

fn bench_stages(c: &mut Criterion) {
    let mut g = c.benchmark_group("default_stage");
    g.sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for n in SIZES {
        let s = stages(n);
        let preds: Vec<Prediction> = s.filters.iter().map(|f| f.predict(s.t_s)).collect();
        let edges = gated_pairs(&preds, &s.dets, &s.cfg.gate, 1);
        let w = weighted(&edges, 0.95);
        let none = vec![0.05; preds.len()];
        let m = jpda::marginals(preds.len(), s.dets.len(), &w, &none, s.cfg.jpda_max_nodes);
        let mut hyps: Vec<Vec<WeightedDetection>> = vec![Vec::new(); preds.len()];
        for (e, &beta) in w.iter().zip(&m.edge) {
            hyps[e.row as usize].push(WeightedDetection {
                detection: s.dets[e.col as usize],
                weight: beta,
            });
        }
        eprintln!(
            "N = {n}: {} filters, {} detections, {} gated pairs",
            s.filters.len(),
            s.dets.len(),
            edges.len()
        );
        g.bench_with_input(BenchmarkId::new("predict", n), &n, |b, _| {
            b.iter(|| {
                s.filters
                    .iter()
                    .map(|f| f.predict(s.t_s))
                    .collect::<Vec<_>>()
            })
        });
        g.bench_with_input(BenchmarkId::new("gate", n), &n, |b, _| {
            b.iter(|| gated_pairs(&preds, &s.dets, &s.cfg.gate, 1))
        });
        g.bench_with_input(BenchmarkId::new("jpda", n), &n, |b, _| {
            b.iter(|| jpda::marginals(preds.len(), s.dets.len(), &w, &none, s.cfg.jpda_max_nodes))
        });
        g.bench_with_input(BenchmarkId::new("update", n), &n, |b, _| {
            b.iter_batched(
                || s.filters.clone(),
                |mut fs| {
                    for (i, f) in fs.iter_mut().enumerate() {
                        f.update_weighted(s.t_s, &hyps[i], m.none[i]);
                    }
                    fs
                },
                BatchSize::LargeInput,
            )
        });
    }
    g.finish();
}

fn bench_scan_stream(c: &mut Criterion) {
    let mut g = c.benchmark_group("scan_stream");
    g.sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for n in SIZES {
        let mut stream = traffic::ScanStream::new(scene(n), 2).expect("stream");
        for _ in 0..WARM_UP_SCANS {
            next(&mut stream);
        }
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter(|| {
                if stream.remaining() == 0 {
                    stream = traffic::ScanStream::new(scene(n), 2).expect("stream");
                }
                next(&mut stream)
            })
        });
    }
    g.finish();
}

fn bench_gospa(c: &mut Criterion) {
    let mut g = c.benchmark_group("gospa");
    g.sample_size(20)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(4));
    for n in SIZES {
        let mut stream = traffic::ScanStream::new(scene(n), 2).expect("stream");
        let scan = (0..WARM_UP_SCANS).map(|_| next(&mut stream)).last();
        let truth: Vec<[f64; 2]> = scan
            .expect("scans")
            .truth
            .iter()
            .map(|r| [r.state.x_m, r.state.y_m])
            .collect();
        let estimates: Vec<[f64; 2]> = truth.iter().map(|p| [p[0] + 0.3, p[1] - 0.4]).collect();
        let params = GospaParams::default();
        g.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, _| {
            b.iter(|| multi_target::gospa(&truth, &estimates, &params))
        });
    }
    g.finish();
}

criterion_group!(
    benches,
    bench_default_scan,
    bench_stages,
    bench_scan_stream,
    bench_gospa
);
criterion_main!(benches);
