//! The seam between the multi-target tracker and a single-target estimator: [`TrackFilter`].
//!
//! The tracker asks each track's filter where it expects the target at the scan time
//! ([`TrackFilter::predict`], which must not change the filter: it is called for gating before
//! the association is known, possibly from several threads), then commits exactly once per scan
//! with [`TrackFilter::update`]: with the detection assigned to the track, or `None` to coast.
//!
//! A filter that has an innovation covariance `S = H P H^T + R` returns it with the prediction
//! and is gated by chi-square on it; one that has none (an observer) is gated by distance
//! ([`crate::gate`]). New filters are made by a [`FilterFactory`] from a two-point start
//! ([`TrackInit`]).

/// A detection: a position, and for a polar radar what it measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// The position (for a polar detection, its range and azimuth converted to the world
    /// frame: what the spatial grid and filters without a polar update use).
    pub x_m: f64,
    /// Y of the position, m (as `x_m`).
    pub y_m: f64,
    /// Range, azimuth and range rate from a polar radar, `None` for a position detection.
    pub polar: Option<PolarObs>,
}

/// A polar radar's measurement of one detection, with the radar's position and noise: the
/// azimuth is in the world frame (counter-clockwise from +x), the range rate is the rate of
/// change of the range.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PolarObs {
    /// X of the radar, m.
    pub sensor_x_m: f64,
    /// Y of the radar, m.
    pub sensor_y_m: f64,
    /// Measured range, m.
    pub range_m: f64,
    /// Measured azimuth in the world frame, counter-clockwise from +x, rad.
    pub azimuth_rad: f64,
    /// Measured range rate, m/s.
    pub range_rate_mps: f64,
    /// Range noise sigma, m.
    pub sigma_range_m: f64,
    /// Azimuth noise sigma, rad.
    pub sigma_azimuth_rad: f64,
    /// Range-rate noise sigma, m/s.
    pub sigma_range_rate_mps: f64,
}

impl Detection {
    /// A position detection at `(x_m, y_m)`.
    pub const fn new(x_m: f64, y_m: f64) -> Self {
        Self {
            x_m,
            y_m,
            polar: None,
        }
    }

    /// A polar detection, placed at its converted position.
    pub fn polar(obs: PolarObs) -> Self {
        Self {
            x_m: obs.sensor_x_m + obs.range_m * obs.azimuth_rad.cos(),
            y_m: obs.sensor_y_m + obs.range_m * obs.azimuth_rad.sin(),
            polar: Some(obs),
        }
    }

    /// Every measured value is finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite()
            && self.y_m.is_finite()
            && self.polar.is_none_or(|p| {
                [p.range_m, p.azimuth_rad, p.range_rate_mps]
                    .iter()
                    .all(|v| v.is_finite())
            })
    }

    /// The largest variance of its position along any direction: the filter's `r_m2` for a
    /// position detection, the converted covariance's for a polar one (range and cross-range).
    pub fn position_var_max_m2(&self, r_m2: f64) -> f64 {
        match self.polar {
            None => r_m2,
            Some(p) => p
                .sigma_range_m
                .powi(2)
                .max((p.range_m * p.sigma_azimuth_rad).powi(2)),
        }
    }
}

/// A track's state estimate: position, speed and heading (psi in radians).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TrackState {
    /// X, m.
    pub x_m: f64,
    /// Y, m.
    pub y_m: f64,
    /// Speed, m/s.
    pub v_mps: f64,
    /// Heading, counter-clockwise from +x, rad.
    pub psi_rad: f64,
}

impl TrackState {
    /// Every field is finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite()
            && self.y_m.is_finite()
            && self.v_mps.is_finite()
            && self.psi_rad.is_finite()
    }
}

/// A detection with its association weight (the probability that it is the track's target's),
/// for [`TrackFilter::update_weighted`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WeightedDetection {
    /// The detection.
    pub detection: Detection,
    /// Its weight, in `[0, 1]`.
    pub weight: f64,
}

/// How uncertain a track's state is: the position covariance and the speed and heading
/// sigmas ([`TrackFilter::spread`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateSpread {
    /// Variance of X, m^2.
    pub var_x_m2: f64,
    /// Variance of Y, m^2.
    pub var_y_m2: f64,
    /// Covariance of X and Y, m^2.
    pub cov_xy_m2: f64,
    /// Speed sigma, m/s.
    pub v_sigma_mps: f64,
    /// Heading sigma, rad.
    pub psi_sigma_rad: f64,
}

/// Where a filter expects its target's detection at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    /// Predicted X of the detection, m.
    pub x_m: f64,
    /// Predicted Y of the detection, m.
    pub y_m: f64,
    /// The innovation covariance `S` (m^2) of a position detection at that time, symmetric
    /// positive definite, or `None` for a filter without one (gated by distance).
    pub innovation_cov_m2: Option<[[f64; 2]; 2]>,
    /// The predicted state `[x, y, vx, vy]` and its covariance, for filters with a
    /// linear-Gaussian state: polar detections are gated and weighed in their own measurement
    /// space with it (`linear::polar_innovation`); `None`: by their converted position.
    pub state: Option<PredictedState>,
}

/// A predicted state `[x, y, vx, vy]` (m, m/s) and its covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PredictedState {
    /// The state `[x, y, vx, vy]` (m, m/s).
    pub x: [f64; 4],
    /// Its covariance.
    pub p: [[f64; 4]; 4],
}

/// A per-track estimator (module docs).
pub trait TrackFilter: Send {
    /// The predicted detection position (and innovation covariance) at `t_s`, without changing
    /// the filter. `t_s` is never before the time of the last update.
    fn predict(&self, t_s: f64) -> Prediction;
    /// [`TrackFilter::predict`] for a scan whose update at `t_s` follows: the same prediction,
    /// but the filter may keep what it computed for that update (the traffic IMM keeps its
    /// modes' predictions), so that a scan predicts each track once. The default predicts.
    fn predict_for_update(&mut self, t_s: f64) -> Prediction {
        self.predict(t_s)
    }
    /// Advances to `t_s` and applies `detection` (or coasts with `None`); returns the new state.
    fn update(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState;
    /// The current state estimate.
    fn state(&self) -> TrackState;
    /// Advances to `t_s` with a probabilistic association: each of `hyps` is the target's with
    /// its weight, none of them with `weight_none` (the weights sum to 1). A filter with a
    /// probabilistic update (the PDA of `linear`) overrides it; the default takes the
    /// likeliest choice: the heaviest detection if it outweighs `weight_none`, else a coast.
    fn update_weighted(
        &mut self,
        t_s: f64,
        hyps: &[WeightedDetection],
        weight_none: f64,
    ) -> TrackState {
        self.update(t_s, most_likely(hyps, weight_none))
    }
    /// The state's uncertainty, for filters that have one.
    fn spread(&self) -> Option<StateSpread> {
        None
    }
    /// Takes a new per-axis detection noise sigma for the scans to come (the tracker's learnt
    /// one, `meas_noise`); filters that cannot change it ignore it.
    fn set_meas_sigma(&mut self, _sigma_m: f64) {}
    /// A copy to follow an alternative association hypothesis (the MHT's,
    /// [`crate::tracker::Association::Mht`]); `None` (the default) for a filter that cannot be
    /// copied, whose track's association is then decided at once.
    fn fork(&self) -> Option<Self>
    where
        Self: Sized,
    {
        None
    }
}

/// The likeliest choice of a weighted update: the heaviest detection if it outweighs
/// `weight_none`, else none (a coast).
pub(crate) fn most_likely(hyps: &[WeightedDetection], weight_none: f64) -> Option<Detection> {
    hyps.iter()
        .filter(|h| h.weight > weight_none)
        .max_by(|a, b| a.weight.total_cmp(&b.weight))
        .map(|h| h.detection)
}

/// The start of a new track: two detections one scan apart (the second at `t_s`), and the state
/// they imply (position of the second, speed and heading of the displacement).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackInit {
    /// Time of the second detection (the track's birth), s.
    pub t_s: f64,
    /// The first detection.
    pub first: Detection,
    /// Time of the first detection, s.
    pub first_t_s: f64,
    /// The second detection.
    pub second: Detection,
    /// The state they imply.
    pub state: TrackState,
}

impl TrackInit {
    /// The two-point start from `first` at `first_t_s` and `second` at `t_s > first_t_s`.
    pub fn two_point(first: Detection, first_t_s: f64, second: Detection, t_s: f64) -> Self {
        let dt = t_s - first_t_s;
        let (dx, dy) = (second.x_m - first.x_m, second.y_m - first.y_m);
        Self {
            t_s,
            first,
            first_t_s,
            second,
            state: TrackState {
                x_m: second.x_m,
                y_m: second.y_m,
                v_mps: dx.hypot(dy) / dt,
                psi_rad: dy.atan2(dx),
            },
        }
    }
}

/// A filter that could not be made (a factory's configuration that fails at run time).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot make a track filter: {0}")]
pub struct FilterError(pub String);

/// Makes the filter of a new track.
pub trait FilterFactory: Sync {
    /// The filter it makes.
    type Filter: TrackFilter;
    /// The filter of a track started by `init`.
    fn create(&self, init: &TrackInit) -> Result<Self::Filter, FilterError>;
    /// Whether its filters fork ([`TrackFilter::fork`]); the default says they do.
    fn filters_fork(&self) -> bool {
        true
    }
}

/// Any `Fn(&TrackInit) -> F` is an infallible factory.
impl<F: TrackFilter, C: Fn(&TrackInit) -> F + Sync> FilterFactory for C {
    type Filter = F;
    fn create(&self, init: &TrackInit) -> Result<F, FilterError> {
        Ok(self(init))
    }
}

// A boxed filter is a filter (for trackers over several algorithms).
impl TrackFilter for Box<dyn TrackFilter> {
    fn predict(&self, t_s: f64) -> Prediction {
        (**self).predict(t_s)
    }
    fn predict_for_update(&mut self, t_s: f64) -> Prediction {
        (**self).predict_for_update(t_s)
    }
    fn update(&mut self, t_s: f64, detection: Option<Detection>) -> TrackState {
        (**self).update(t_s, detection)
    }
    fn state(&self) -> TrackState {
        (**self).state()
    }
    fn update_weighted(
        &mut self,
        t_s: f64,
        hyps: &[WeightedDetection],
        weight_none: f64,
    ) -> TrackState {
        (**self).update_weighted(t_s, hyps, weight_none)
    }
    fn spread(&self) -> Option<StateSpread> {
        (**self).spread()
    }
    fn set_meas_sigma(&mut self, sigma_m: f64) {
        (**self).set_meas_sigma(sigma_m)
    }
}
