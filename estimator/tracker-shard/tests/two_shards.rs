//! K = 2 shards in one process, each with the project's multi-target tracker with JPDA (as
//! `tracker-run --shard I/2 --association jpda` builds it; the default PMBM filter, told there
//! is no clutter, reports a detection beyond its gate as a new vehicle for a few scans, which
//! this test's count of tracks per vehicle would take for the hand-over's), exchanging their hand-over lists one scan late (as over
//! the IPC, where a shard reads its neighbour's list of the scan before), their reports merged as
//! the monitor merges them. Vehicles cross the border both ways, at angles and side by side.
#![allow(clippy::unwrap_used, reason = "a test fails by panicking")]

use multi_target::adapter::{build_tracker, AlgoFactory, TrackerChoice};
use multi_target::tracker::RadarModel;
use multi_target::{Detection, Tracker};
use tracker_shard::{union_by_id, HandoverParams, Labeller, Layout, ShardSpec, Track};

const PERIOD_S: f64 = 0.1;
const SIGMA_M: f64 = 0.5;
const SCANS: usize = 130;
/// Scans after which every vehicle must be reported (confirmation takes a few).
const WARM_UP: usize = 12;

/// A vehicle at constant velocity.
struct Vehicle {
    x0_m: f64,
    y0_m: f64,
    vx_mps: f64,
    vy_mps: f64,
}

impl Vehicle {
    fn at(&self, t_s: f64) -> (f64, f64) {
        (self.x0_m + self.vx_mps * t_s, self.y0_m + self.vy_mps * t_s)
    }
}

fn vehicles() -> Vec<Vehicle> {
    let v = |x0_m, y0_m, vx_mps, vy_mps| Vehicle {
        x0_m,
        y0_m,
        vx_mps,
        vy_mps,
    };
    vec![
        v(-120.0, 0.0, 20.0, 0.0),
        v(-100.0, 3.5, 15.0, 0.0),
        v(120.0, 7.0, -22.0, 0.0),
        v(110.0, 10.5, -12.0, 0.0),
        v(-90.0, -60.0, 14.0, 10.0),
        v(80.0, 50.0, -13.0, -8.0),
        // Slow, close to the border for seconds: its estimates straddle it.
        v(-8.0, 30.0, 1.5, 0.0),
        // Stays in one shard's core.
        v(-150.0, -30.0, 5.0, 0.0),
    ]
}

/// Deterministic noise: a 64-bit LCG, Box-Muller.
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }

    fn gauss(&mut self) -> f64 {
        let (u, v) = (self.uniform(), self.uniform());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

fn radar() -> RadarModel {
    RadarModel {
        period_s: PERIOD_S,
        meas_sigma_m: SIGMA_M,
        p_detect: 0.95,
        clutter_per_scan: 0.0,
    }
}

/// One shard: its tracker and labeller, as `tracker-run --shard` runs them.
struct Shard {
    tracker: Tracker<AlgoFactory>,
    labeller: Labeller,
}

impl Shard {
    fn new(index: usize) -> Self {
        let spec = ShardSpec::new(index, 2).unwrap();
        let params = HandoverParams::for_radar(SIGMA_M, PERIOD_S);
        let margin = tracker_shard::default_margin_m(50.0, PERIOD_S, params.gate_m);
        let layout = Layout::new(spec, (-200.0, 200.0), margin, params.gate_m).unwrap();
        Self {
            tracker: build_tracker(
                &TrackerChoice {
                    association: multi_target::Association::Jpda,
                    ..TrackerChoice::default()
                },
                &radar(),
                1,
            )
            .unwrap(),
            labeller: Labeller::new(layout, params),
        }
    }

    /// Split, step, label: the shard's report and its hand-over list.
    fn step(&mut self, t_s: f64, scan: &[Detection]) -> (Vec<Track>, Vec<Track>) {
        let layout = *self.labeller.layout();
        let mine: Vec<Detection> = scan
            .iter()
            .filter(|d| layout.takes_detection(d.x_m))
            .copied()
            .collect();
        self.tracker.step(t_s, &mine).unwrap();
        self.labeller
            .forget_except(self.tracker.tracks().iter().map(|r| r.id));
        let confirmed: Vec<Track> = self
            .tracker
            .confirmed()
            .map(|r| Track {
                id: r.id,
                x_m: r.state.x_m,
                y_m: r.state.y_m,
                v_mps: r.state.v_mps,
                psi_rad: r.state.psi_rad,
            })
            .collect();
        let reported = self.labeller.label(t_s, &confirmed);
        let handover = self.labeller.handover(&reported).copied().collect();
        (reported, handover)
    }
}

/// For each vehicle at `at`, the ids of the union's tracks nearest to it (each track goes to its
/// nearest vehicle, which must be within 3 m: no false track).
fn tracks_per_vehicle(union: &[Track], at: &[(f64, f64)]) -> Vec<Vec<u64>> {
    let mut per = vec![Vec::new(); at.len()];
    for t in union {
        let d = |&(x, y): &(f64, f64)| (t.x_m - x).hypot(t.y_m - y);
        let (i, p) = at
            .iter()
            .enumerate()
            .min_by(|a, b| d(a.1).total_cmp(&d(b.1)))
            .expect("vehicles");
        assert!(d(p) < 3.0, "track {t:?} is 3 m or more from every vehicle");
        per[i].push(t.id);
    }
    per
}

#[test]
fn vehicles_crossing_the_border_keep_their_ids_and_are_reported_once() {
    let cars = vehicles();
    let mut shards = [Shard::new(0), Shard::new(1)];
    let mut noise = Noise(7);
    let mut ids: Vec<Option<u64>> = vec![None; cars.len()];
    let mut late: [Vec<Track>; 2] = [Vec::new(), Vec::new()];
    let mut late_t = 0.0;
    let mut crossings = 0;
    let mut last_side: Vec<bool> = cars.iter().map(|c| c.at(0.0).0 >= 0.0).collect();
    for k in 0..SCANS {
        let t = k as f64 * PERIOD_S;
        let mut scan = Vec::new();
        for c in &cars {
            let (x, y) = c.at(t);
            if noise.uniform() < 0.95 {
                scan.push(Detection::new(
                    x + SIGMA_M * noise.gauss(),
                    y + SIGMA_M * noise.gauss(),
                ));
            }
        }
        // Each shard hears its neighbour's hand-over list of the scan before.
        shards[0].labeller.hear(1, late_t, late[1].iter().copied());
        shards[1].labeller.hear(0, late_t, late[0].iter().copied());
        let (r0, h0) = shards[0].step(t, &scan);
        let (r1, h1) = shards[1].step(t, &scan);
        late = [h0, h1];
        late_t = t;
        let union = union_by_id([r0, r1], |t| t.id);
        assert!(
            union.len() <= cars.len(),
            "scan {k}: {} tracks for {} vehicles: {union:?}",
            union.len(),
            cars.len()
        );
        if k < WARM_UP {
            continue;
        }
        let at: Vec<(f64, f64)> = cars.iter().map(|c| c.at(t)).collect();
        for (i, got) in tracks_per_vehicle(&union, &at).into_iter().enumerate() {
            let (x, y) = at[i];
            assert_eq!(
                got.len(),
                1,
                "scan {k}: vehicle {i} at ({x:.1}, {y:.1}): {got:?}"
            );
            assert_eq!(
                *ids[i].get_or_insert(got[0]),
                got[0],
                "scan {k}: vehicle {i} at x = {x:.1} changed id"
            );
            if (x >= 0.0) != last_side[i] {
                crossings += 1;
                last_side[i] = x >= 0.0;
            }
        }
    }
    assert!(crossings >= 6, "{crossings} crossings");
    // Ids from both shards' spaces (local * 2 + I) are in use.
    let spaces: std::collections::HashSet<u64> = ids.iter().flatten().map(|id| id % 2).collect();
    assert_eq!(spaces.len(), 2, "{ids:?}");
}
