//! Longitudinal plans in closed form, shared by the `intersection` and `stop-and-go` built-in
//! scenes: a vehicle's distance along its path `s(t)` and speed `v(t)` from a reference state and
//! a list of constant-acceleration pulses.
//!
//! # Why the pulses sit a quarter step off the truth grid
//!
//! The scenario engine integrates the speed with classical RK4, which samples a zero-order-hold
//! acceleration at the start, middle and end of each step (weights 1/6, 4/6, 1/6). A pulse whose
//! two ends both lie at the same fraction of a step is then integrated exactly (the error at its
//! start cancels the one at its end), whatever the fraction; a fraction of 0 or 1/2 would put a
//! knot on a stage time, where round-off decides which side the stage falls. So every pulse end
//! is at `(n + 1/4) dt` in scene time, every entry at `n dt`, and the speed after a pulse is
//! exactly its planned value up to round-off. A braking pulse that ends at a standstill is made
//! `1e-9` (relative) gentler than `v / duration`, so that the round-off can never leave a negative
//! speed: the vehicle stands at about `1e-8` m/s and never rolls backwards.

/// Fraction of a truth step at which every pulse starts and ends (module docs).
pub(crate) const PULSE_GRID_FRACTION: f64 = 0.25;
/// Relative shortfall of a braking pulse that ends at a standstill (module docs).
pub(crate) const STOP_SHORTFALL: f64 = 1e-9;

/// Constant acceleration `a_mps2` on `[t0_s, t1_s)` (scene time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pulse {
    pub t0_s: f64,
    pub t1_s: f64,
    pub a_mps2: f64,
}

impl Pulse {
    /// Distance this pulse adds to the path by `t_s` (relative to no pulse).
    fn s_m(&self, t_s: f64) -> f64 {
        if t_s <= self.t0_s {
            return 0.0;
        }
        let on_s = t_s.min(self.t1_s) - self.t0_s;
        let after_s = t_s - t_s.min(self.t1_s);
        self.a_mps2 * (0.5 * on_s * on_s + on_s * after_s)
    }

    fn dv_mps(&self, t_s: f64) -> f64 {
        self.a_mps2 * (t_s.clamp(self.t0_s, self.t1_s) - self.t0_s)
    }
}

/// A path coordinate `s` (m) and speed (m/s) as functions of scene time: the reference state at
/// `t_ref_s` extended at constant speed, plus the pulses (sorted, disjoint, none before
/// `t_ref_s`). Valid for any `t`, also before `t_ref_s`.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Plan {
    pub t_ref_s: f64,
    pub s_ref_m: f64,
    pub v_ref_mps: f64,
    pub pulses: Vec<Pulse>,
}

impl Plan {
    pub(crate) fn cruise(t_ref_s: f64, s_ref_m: f64, v_ref_mps: f64) -> Self {
        Self {
            t_ref_s,
            s_ref_m,
            v_ref_mps,
            pulses: Vec::new(),
        }
    }

    pub(crate) fn s_m(&self, t_s: f64) -> f64 {
        self.s_ref_m
            + self.v_ref_mps * (t_s - self.t_ref_s)
            + self.pulses.iter().map(|p| p.s_m(t_s)).sum::<f64>()
    }

    pub(crate) fn v_mps(&self, t_s: f64) -> f64 {
        self.v_ref_mps + self.pulses.iter().map(|p| p.dv_mps(t_s)).sum::<f64>()
    }

    /// Acceleration at `t_s` (the pulse holding there, else 0).
    pub(crate) fn a_mps2(&self, t_s: f64) -> f64 {
        self.pulses
            .iter()
            .find(|p| p.t0_s <= t_s && t_s < p.t1_s)
            .map_or(0.0, |p| p.a_mps2)
    }

    /// End of the last pulse (the reference time without pulses).
    pub(crate) fn last_pulse_end_s(&self) -> f64 {
        self.pulses.last().map_or(self.t_ref_s, |p| p.t1_s)
    }

    /// Appends a pulse after the others.
    pub(crate) fn push(&mut self, p: Pulse) {
        debug_assert!(p.t0_s >= self.last_pulse_end_s() && p.t1_s > p.t0_s);
        self.pulses.push(p);
    }

    /// The same motion `dt_s` later and `ds_m` further along (a follower's plan).
    pub(crate) fn shifted(&self, dt_s: f64, ds_m: f64) -> Self {
        Self {
            t_ref_s: self.t_ref_s + dt_s,
            s_ref_m: self.s_ref_m + ds_m,
            v_ref_mps: self.v_ref_mps,
            pulses: self
                .pulses
                .iter()
                .map(|p| Pulse {
                    t0_s: p.t0_s + dt_s,
                    t1_s: p.t1_s + dt_s,
                    a_mps2: p.a_mps2,
                })
                .collect(),
        }
    }

    /// The first time in `[t_lo_s, t_hi_s]` at which the path reaches `s_m` (the speed is never
    /// negative, so `s` never decreases), to 1e-9 s; `None` if it does not by `t_hi_s`.
    pub(crate) fn time_at_s(&self, s_m: f64, t_lo_s: f64, t_hi_s: f64) -> Option<f64> {
        if self.s_m(t_hi_s) < s_m {
            return None;
        }
        let (mut lo, mut hi) = (t_lo_s, t_hi_s);
        if self.s_m(lo) >= s_m {
            return Some(lo);
        }
        while hi - lo > 1e-9 {
            let mid = 0.5 * (lo + hi);
            if self.s_m(mid) >= s_m {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        Some(hi)
    }

    /// The zero-order-hold acceleration knots `[t_s, m/s^2]` in the time of a vehicle that enters
    /// at `t_enter_s` (pulses before the entry are in its initial speed).
    pub(crate) fn accel_knots(&self, t_enter_s: f64) -> Vec<[f64; 2]> {
        let mut knots = vec![[0.0, self.a_mps2(t_enter_s)]];
        let mut push = |t_s: f64, a_mps2: f64| match knots.last_mut() {
            // Back-to-back pulses: the second one's start replaces the first one's end.
            Some(last) if (t_s - last[0]).abs() < 1e-9 => last[1] = a_mps2,
            _ => knots.push([t_s, a_mps2]),
        };
        for p in self.pulses.iter().filter(|p| p.t1_s > t_enter_s) {
            if p.t0_s > t_enter_s {
                push(p.t0_s - t_enter_s, p.a_mps2);
            }
            push(p.t1_s - t_enter_s, 0.0);
        }
        knots
    }
}

/// `t_s` rounded down to the pulse grid `(n + 1/4) dt` (module docs).
pub(crate) fn pulse_grid_floor(t_s: f64, dt_s: f64) -> f64 {
    ((t_s / dt_s - PULSE_GRID_FRACTION).floor() + PULSE_GRID_FRACTION) * dt_s
}

/// `t_s` rounded up to the pulse grid.
pub(crate) fn pulse_grid_ceil(t_s: f64, dt_s: f64) -> f64 {
    ((t_s / dt_s - PULSE_GRID_FRACTION).ceil() + PULSE_GRID_FRACTION) * dt_s
}

/// `t_s` rounded up to the truth grid `n dt` (an entry time).
pub(crate) fn truth_grid_ceil(t_s: f64, dt_s: f64) -> f64 {
    (t_s / dt_s - 1e-9).ceil().max(0.0) * dt_s
}

/// A duration of at least `min_s` made a whole number of steps (pulse ends stay on the grid).
pub(crate) fn whole_steps(min_s: f64, dt_s: f64) -> f64 {
    (min_s / dt_s - 1e-9).ceil().max(1.0) * dt_s
}

/// Braking from `v_mps` to a standstill starting at `t0_s` (on the pulse grid) at no more than
/// `b_mps2`: the pulse and the distance it takes.
pub(crate) fn stop_pulse(t0_s: f64, v_mps: f64, b_mps2: f64, dt_s: f64) -> (Pulse, f64) {
    let dur_s = whole_steps(v_mps / b_mps2, dt_s);
    let a_mps2 = -(v_mps / dur_s) * (1.0 - STOP_SHORTFALL);
    let pulse = Pulse {
        t0_s,
        t1_s: t0_s + dur_s,
        a_mps2,
    };
    (pulse, 0.5 * v_mps * dur_s)
}

/// A speed change from `v0_mps` to `v1_mps` starting at `t0_s` at no more than `a_max_mps2`.
pub(crate) fn speed_pulse(
    t0_s: f64,
    v0_mps: f64,
    v1_mps: f64,
    a_max_mps2: f64,
    dt_s: f64,
) -> Pulse {
    let dv = v1_mps - v0_mps;
    let dur_s = whole_steps(dv.abs() / a_max_mps2, dt_s);
    Pulse {
        t0_s,
        t1_s: t0_s + dur_s,
        a_mps2: dv / dur_s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stop_and_go_plan_is_continuous_and_ends_at_cruise() {
        let dt = 0.01;
        let mut p = Plan::cruise(0.0, 0.0, 12.0);
        let (stop, dist) = stop_pulse(pulse_grid_floor(3.0, dt), 12.0, 3.0, dt);
        p.push(stop);
        let go = speed_pulse(stop.t1_s + 5.0, 0.0, 12.0, 2.0, dt);
        p.push(go);
        assert!(p.v_mps(stop.t1_s).abs() < 1e-6);
        assert!(p.v_mps(stop.t1_s) > 0.0);
        // The braking is STOP_SHORTFALL gentler than its nominal distance says.
        assert!((p.s_m(stop.t1_s) - (12.0 * stop.t0_s + dist)).abs() < 1e-6);
        assert!((p.v_mps(go.t1_s + 1.0) - 12.0).abs() < 1e-6);
        let t = p.time_at_s(100.0, 0.0, 60.0).unwrap_or(f64::NAN);
        assert!((p.s_m(t) - 100.0).abs() < 1e-6);
        let f = p.shifted(2.0, -7.0);
        assert!((f.s_m(12.0) - (p.s_m(10.0) - 7.0)).abs() < 1e-9);
        let k = p.accel_knots(stop.t0_s + 1.0);
        assert_eq!(k[0][1], stop.a_mps2);
        assert_eq!(k.len(), 4);
        let frac = (pulse_grid_floor(3.0, dt) / dt).fract();
        assert!((frac - 0.25).abs() < 1e-6, "{frac}");
    }
}
