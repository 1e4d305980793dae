//! Criterion benches of the estimators' hot paths, through the same `Estimator` trait the lab and
//! the live process use:
//! * `one_step/ALGO`: one internal observer step (a radar sample every 1e-4 s, as in the paper);
//! * `one_radar_sample_1khz/ALGO`: one 1 kHz radar sample (10 internal steps of 1e-4 s).
//!
//! The target drives straight at 10 m/s with 1 mm of deterministic jitter, so every estimator
//! stays converged however many iterations criterion runs.

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use estimator_core::estimate::{Algo, Estimator, Position};
use estimator_core::registry::{build, EstimatorConfig};
use vehicle::State;

struct Feed {
    estimator: Box<dyn Estimator>,
    t_s: f64,
    k: u64,
}

impl Feed {
    fn new(algo: Algo) -> Option<Feed> {
        let mut estimator = build(algo, &EstimatorConfig::default()).ok()?;
        estimator.reset(&State::new(0.0, 0.0, 10.0, 0.0), 0.0);
        Some(Feed {
            estimator,
            t_s: 0.0,
            k: 0,
        })
    }

    #[inline]
    fn advance(&mut self, period_s: f64) -> f64 {
        self.k += 1;
        self.t_s = self.k as f64 * period_s;
        let jitter = 1e-3 * (((self.k * 2_654_435_761) % 1000) as f64 / 1000.0 - 0.5);
        let m = Position::new(10.0 * self.t_s + jitter, jitter);
        self.estimator.step_to(self.t_s, Some(m)).state.x_m
    }
}

fn benches(c: &mut Criterion) {
    let mut group = c.benchmark_group("one_step");
    for algo in Algo::ALL {
        if let Some(mut feed) = Feed::new(algo) {
            group.bench_function(BenchmarkId::from_parameter(algo.name()), |b| {
                b.iter(|| black_box(feed.advance(1e-4)))
            });
        }
    }
    group.finish();
    let mut group = c.benchmark_group("one_radar_sample_1khz");
    for algo in Algo::ALL {
        if let Some(mut feed) = Feed::new(algo) {
            group.bench_function(BenchmarkId::from_parameter(algo.name()), |b| {
                b.iter(|| black_box(feed.advance(1e-3)))
            });
        }
    }
    group.finish();
}

criterion_group!(observer_step, benches);
criterion_main!(observer_step);
