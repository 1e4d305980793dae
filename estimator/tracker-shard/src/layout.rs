//! `--shard I/K` and the stripes of the x range: each shard's core, the margin of detections it
//! tracks beyond its core, the band it reports beyond its core and the zone it hands over from
//! (crate docs, "The scheme").

use std::str::FromStr;

/// Most shards of one tracker (each is a process; the track-list service takes 16 publishers).
pub const MAX_SHARDS: usize = 16;

/// Scan periods the fastest vehicle may travel inside a margin before it reaches the core: the
/// track score confirms within at most 8 scans (twice the M-of-N window), plus two to spare.
pub const HANDOVER_SCANS: f64 = 10.0;

/// A bad shard flag or layout (exit code 2 in the processes).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShardError {
    /// `--shard` is not `I/K` with `K` in `1..=MAX_SHARDS` and `I < K`.
    #[error("--shard '{given}': {reason}")]
    BadSpec {
        /// The text given.
        given: String,
        /// What is wrong with it.
        reason: String,
    },
    /// The x range is not two finite numbers, the first below the second.
    #[error("--shard-x-range {x_min_m},{x_max_m}: needs two finite numbers XMIN < XMAX (m)")]
    BadRange {
        /// Its low end, m.
        x_min_m: f64,
        /// Its high end, m.
        x_max_m: f64,
    },
    /// The margin is negative, not finite or not below the stripe width.
    #[error(
        "--shard-margin-m {margin_m}: must be finite, >= 0 and below the stripe width {width_m} m"
    )]
    BadMargin {
        /// The margin, m.
        margin_m: f64,
        /// The stripe width, m.
        width_m: f64,
    },
    /// The band is negative, not finite or wider than the margin.
    #[error("the report band {band_m} m must be finite, >= 0 and at most the margin {margin_m} m")]
    BadBand {
        /// The band, m.
        band_m: f64,
        /// The margin, m.
        margin_m: f64,
    },
}

/// Which shard of how many: `I/K`, `I` in `0..K`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ShardSpec {
    /// This shard, `0..count`.
    pub index: usize,
    /// Shards in all, `1..=MAX_SHARDS`.
    pub count: usize,
}

impl ShardSpec {
    /// Shard `index` of `count`, checked.
    pub fn new(index: usize, count: usize) -> Result<Self, ShardError> {
        let bad = |reason: String| ShardError::BadSpec {
            given: format!("{index}/{count}"),
            reason,
        };
        if !(1..=MAX_SHARDS).contains(&count) {
            return Err(bad(format!("K must be 1..={MAX_SHARDS}")));
        }
        if index >= count {
            return Err(bad("I must be in 0..K".into()));
        }
        Ok(Self { index, count })
    }
}

impl FromStr for ShardSpec {
    type Err = ShardError;

    fn from_str(s: &str) -> Result<Self, ShardError> {
        let bad = |reason: &str| ShardError::BadSpec {
            given: s.to_string(),
            reason: reason.to_string(),
        };
        let (i, k) = s
            .split_once('/')
            .ok_or_else(|| bad("expected I/K, e.g. 0/2"))?;
        let i: usize = i
            .trim()
            .parse()
            .map_err(|_| bad("I is not a whole number"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| bad("K is not a whole number"))?;
        Self::new(i, k).map_err(|_| {
            bad(&format!(
                "needs K in 1..={MAX_SHARDS} and I in 0..K (got I = {i}, K = {k})"
            ))
        })
    }
}

impl std::fmt::Display for ShardSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

/// The default margin: what the fastest vehicle covers in [`HANDOVER_SCANS`] periods, plus the
/// gate, m.
pub fn default_margin_m(max_speed_mps: f64, period_s: f64, gate_m: f64) -> f64 {
    max_speed_mps * HANDOVER_SCANS * period_s + gate_m
}

/// One shard's stripe of the x range and its zones.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Layout {
    /// Which shard.
    pub spec: ShardSpec,
    /// The x range's low end, m.
    pub x_min_m: f64,
    /// The x range's high end, m.
    pub x_max_m: f64,
    /// Detections tracked beyond the core on each side, m.
    pub margin_m: f64,
    /// Tracks reported beyond the core on each side, m.
    pub band_m: f64,
}

impl Layout {
    /// The layout of `spec` over `[x_min_m, x_max_m)`, checked: the margin below the stripe
    /// width (a stripe then only meets its neighbours' cores), the band at most the margin.
    pub fn new(
        spec: ShardSpec,
        (x_min_m, x_max_m): (f64, f64),
        margin_m: f64,
        band_m: f64,
    ) -> Result<Self, ShardError> {
        if !(x_min_m.is_finite() && x_max_m.is_finite() && x_min_m < x_max_m) {
            return Err(ShardError::BadRange { x_min_m, x_max_m });
        }
        let width_m = (x_max_m - x_min_m) / spec.count as f64;
        let single = spec.count == 1;
        if !(margin_m.is_finite() && margin_m >= 0.0 && (single || margin_m < width_m)) {
            return Err(ShardError::BadMargin { margin_m, width_m });
        }
        if !(band_m.is_finite() && band_m >= 0.0 && band_m <= margin_m) {
            return Err(ShardError::BadBand { band_m, margin_m });
        }
        Ok(Self {
            spec,
            x_min_m,
            x_max_m,
            margin_m,
            band_m,
        })
    }

    /// A stripe's width, m.
    pub fn width_m(&self) -> f64 {
        (self.x_max_m - self.x_min_m) / self.spec.count as f64
    }

    /// The core `[lo, hi)` of shard `index` (infinite at the outer ends).
    pub fn core_of(&self, index: usize) -> (f64, f64) {
        let border = |j: usize| self.x_min_m + j as f64 * self.width_m();
        let lo = if index == 0 {
            f64::NEG_INFINITY
        } else {
            border(index)
        };
        let hi = if index + 1 >= self.spec.count {
            f64::INFINITY
        } else {
            border(index + 1)
        };
        (lo, hi)
    }

    /// This shard's core.
    pub fn core(&self) -> (f64, f64) {
        self.core_of(self.spec.index)
    }

    /// Is `x_m` in this shard's core?
    pub fn in_core(&self, x_m: f64) -> bool {
        let (lo, hi) = self.core();
        x_m >= lo && x_m < hi
    }

    /// Does this shard track a detection at `x_m` (core plus margin)?
    pub fn takes_detection(&self, x_m: f64) -> bool {
        let (lo, hi) = self.core();
        x_m >= lo - self.margin_m && x_m < hi + self.margin_m
    }

    /// Does this shard report a track at `x_m` (core plus band)?
    pub fn in_report_zone(&self, x_m: f64) -> bool {
        let (lo, hi) = self.core();
        x_m >= lo - self.band_m && x_m < hi + self.band_m
    }

    /// Is a track at `x_m` within the margin of a border to a neighbour (it goes into the
    /// hand-over list)?
    pub fn in_handover_zone(&self, x_m: f64) -> bool {
        let (lo, hi) = self.core();
        (lo.is_finite() && x_m < lo + self.margin_m)
            || (hi.is_finite() && x_m >= hi - self.margin_m)
    }

    /// Is shard `index` a neighbour of this one?
    pub fn is_neighbour(&self, index: usize) -> bool {
        index < self.spec.count && index.abs_diff(self.spec.index) == 1
    }

    /// The share of the x range this shard's detections cover (core plus margin, within the
    /// range): its share of the scan's clutter.
    pub fn detection_share(&self) -> f64 {
        let (lo, hi) = self.core();
        let lo = (lo - self.margin_m).max(self.x_min_m);
        let hi = (hi + self.margin_m).min(self.x_max_m);
        ((hi - lo) / (self.x_max_m - self.x_min_m)).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_flags_parse_and_bad_ones_name_the_flag() {
        let s: ShardSpec = "1/3".parse().unwrap();
        assert_eq!((s.index, s.count), (1, 3));
        assert_eq!(s.to_string(), "1/3");
        for bad in ["", "1", "3/3", "0/0", "a/2", "0/17", "-1/2", "1/2/3"] {
            let err = bad.parse::<ShardSpec>().unwrap_err();
            assert!(err.to_string().starts_with("--shard"), "{bad}: {err}");
        }
    }

    #[test]
    fn every_position_has_one_core_and_zones_nest() {
        let spec = ShardSpec::new(0, 3).unwrap();
        let layouts: Vec<Layout> = (0..3)
            .map(|i| {
                let spec = ShardSpec { index: i, ..spec };
                Layout::new(spec, (0.0, 300.0), 20.0, 3.0).unwrap()
            })
            .collect();
        for k in -100..400 {
            let x = f64::from(k) + 0.5;
            let owners = layouts.iter().filter(|l| l.in_core(x)).count();
            assert_eq!(owners, 1, "x = {x}");
            for l in &layouts {
                assert!(!l.in_core(x) || l.in_report_zone(x));
                assert!(!l.in_report_zone(x) || l.takes_detection(x));
            }
        }
        assert!(layouts[1].takes_detection(80.0) && !layouts[1].takes_detection(79.9));
        assert!(layouts[1].in_handover_zone(119.0) && !layouts[1].in_handover_zone(121.0));
        assert!(!layouts[0].in_handover_zone(-50.0));
        assert!(layouts[1].is_neighbour(0) && layouts[1].is_neighbour(2));
        assert!(!layouts[0].is_neighbour(2) && !layouts[0].is_neighbour(0));
        assert!((layouts[1].detection_share() - 140.0 / 300.0).abs() < 1e-12);
        assert!((layouts[0].detection_share() - 120.0 / 300.0).abs() < 1e-12);
    }

    #[test]
    fn bad_layouts_are_refused() {
        let spec = ShardSpec::new(0, 2).unwrap();
        assert!(matches!(
            Layout::new(spec, (1.0, 1.0), 1.0, 0.0),
            Err(ShardError::BadRange { .. })
        ));
        assert!(matches!(
            Layout::new(spec, (0.0, 100.0), 50.0, 0.0),
            Err(ShardError::BadMargin { .. })
        ));
        assert!(matches!(
            Layout::new(spec, (0.0, 100.0), f64::NAN, 0.0),
            Err(ShardError::BadMargin { .. })
        ));
        assert!(matches!(
            Layout::new(spec, (0.0, 100.0), 10.0, 11.0),
            Err(ShardError::BadBand { .. })
        ));
        assert!((default_margin_m(50.0, 0.1, 3.0) - 53.0).abs() < 1e-12);
    }
}
