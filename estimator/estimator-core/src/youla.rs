//! The Youla design of section 3.2, computed from the vehicle model (nothing is typed in).
//!
//! Steps (eqs 51-70), all on 2x2 rational matrices ([`crate::rational::RMat2`]):
//! 1. `G_p(s) = C (sI - A)^-1 B` from the Jacobians of [`vehicle::KinematicBicycle`] at
//!    `(X, Y, V, psi) = (0, 0, V0, psi0)`, `(delta_f, a) = (delta0, 0)`; `adj(sI - A)` and
//!    `det(sI - A)` by Faddeev-LeVerrier, so any operating point works. Inputs `[delta_f, a]`,
//!    outputs `[Y, X]` (eq 12). Eqs 53/71/73/75 print `G_p` transposed (docs/errata.md).
//! 2. Smith-McMillan form: with `d` the least common denominator of `G_p` and `N = d G_p`,
//!    `eps1 = gcd(N_ij)` (monic), `eps2 = det N / eps1` (monic), `M_p = diag(eps1/d, eps2/d)`.
//!    At psi0 = 0: `M_p = diag(1/s^2, (s + 6.897)/s^2)` (eq 57).
//! 3. `U_R = I` and `U_L = M_p G_p^-1`, as the paper does (eq 55). These are **not unimodular in
//!    the strict sense**: `U_L = diag(0.1931/(s + 6.897), s + 6.897)` at psi0 = 0 has a pole and a
//!    zero; it moves the plant zero from the lateral channel to the longitudinal one. Because
//!    `U_L` is built from `G_p^-1`, `Y = U_R M_y U_L = M_T G_p^-1` whatever `M_p` is.
//! 4. `M_T = diag(M_T1, M_T2)`, `M_Ti = (3 w_i^2 s + w_i^3) / ((s + w_i)^3 (tau s + 1)^m_i)`
//!    (eqs 62-64), channel 1 lateral (`w_lat`, steering), channel 2 longitudinal (`w_lon`).
//! 5. `M_y = M_T M_p^-1`, `Y = U_R M_y U_L`, `T_y = G_p Y`, `S_y = I - T_y`, `G_c = Y S_y^-1`
//!    (eqs 65, 67-70).
//!
//! With the roll-off pole, `dM_T/ds(0) != 0` (eq 59 is met only approximately), so every entry of
//! `G_c` has a zero at `s = 0` and the linear closed loop has two eigenvalues at 0 (docs/errata.md).
//! The design keeps that zero; it is not hidden.

use std::f64::consts::PI;

use vehicle::{Inputs, KinematicBicycle, State};

use crate::poly::{snapped_dot, Poly, C64};
use crate::rational::{split_common_roots, RMat2, Rational, RationalError};

/// Parameters of one Youla observer design.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct YoulaSpec {
    /// Heading of the linearisation point.
    pub psi0_rad: f64,
    /// Speed of the linearisation point (eq 35: 10 m/s).
    pub v0_mps: f64,
    /// Steering angle of the linearisation point (eq 49: 0).
    pub delta0_rad: f64,
    /// The kinematic bicycle the design linearises.
    pub model: KinematicBicycle,
    /// `w_1` of eq 62: closed-loop bandwidth of the lateral (steering) channel.
    pub w_lat_rad_s: f64,
    /// `w_2` of eq 63: closed-loop bandwidth of the longitudinal (acceleration) channel.
    pub w_lon_rad_s: f64,
    /// Time constant of the roll-off pole `(tau s + 1)` (0.001 s in the paper; 0 for none).
    pub rolloff_tau_s: f64,
    /// How many roll-off poles `M_T1` has.
    pub rolloff_mult_lat: u32,
    /// How many roll-off poles `M_T2` has.
    pub rolloff_mult_lon: u32,
}

impl YoulaSpec {
    /// The paper's observers (docs/errata.md): 1 at psi0 = 0 (w_lat 500, w_lon 30, one roll-off pole per
    /// channel, eq 72); 2 and 3 at psi0 = 120 and 240 deg (w_lat 350 with one roll-off pole,
    /// w_lon 25 with three, eqs 74 and 76). `None` for any other `n`.
    pub fn paper_observer(n: usize) -> Option<YoulaSpec> {
        let base = YoulaSpec {
            psi0_rad: 0.0,
            v0_mps: 10.0,
            delta0_rad: 0.0,
            model: KinematicBicycle::paper(),
            w_lat_rad_s: 500.0,
            w_lon_rad_s: 30.0,
            rolloff_tau_s: 0.001,
            rolloff_mult_lat: 1,
            rolloff_mult_lon: 1,
        };
        let rotated = |psi0_deg: f64| YoulaSpec {
            psi0_rad: psi0_deg * PI / 180.0,
            w_lat_rad_s: 350.0,
            w_lon_rad_s: 25.0,
            rolloff_mult_lon: 3,
            ..base
        };
        match n {
            1 => Some(base),
            2 => Some(rotated(120.0)),
            3 => Some(rotated(240.0)),
            _ => None,
        }
    }

    /// Checks every field; the first bad one is reported.
    pub fn validate(&self) -> Result<(), DesignError> {
        let bad = |field: &'static str, value: f64, reason: &'static str| {
            Err(DesignError::InvalidSpec {
                field,
                value,
                reason,
            })
        };
        let finite = [
            ("psi0_rad", self.psi0_rad),
            ("v0_mps", self.v0_mps),
            ("delta0_rad", self.delta0_rad),
            ("model.wheelbase_m", self.model.wheelbase_m),
            ("model.lr_m", self.model.lr_m),
            ("w_lat_rad_s", self.w_lat_rad_s),
            ("w_lon_rad_s", self.w_lon_rad_s),
            ("rolloff_tau_s", self.rolloff_tau_s),
        ];
        for (field, value) in finite {
            if !value.is_finite() {
                return bad(field, value, "must be finite");
            }
        }
        if self.w_lat_rad_s <= 0.0 {
            return bad(
                "w_lat_rad_s",
                self.w_lat_rad_s,
                "bandwidth must be positive",
            );
        }
        if self.w_lon_rad_s <= 0.0 {
            return bad(
                "w_lon_rad_s",
                self.w_lon_rad_s,
                "bandwidth must be positive",
            );
        }
        if self.rolloff_tau_s < 0.0 {
            return bad("rolloff_tau_s", self.rolloff_tau_s, "must not be negative");
        }
        if self.model.wheelbase_m <= 0.0 {
            return bad(
                "model.wheelbase_m",
                self.model.wheelbase_m,
                "must be positive",
            );
        }
        if self.delta0_rad.abs() >= PI / 2.0 {
            return bad(
                "delta0_rad",
                self.delta0_rad,
                "steering must be within (-90, 90) deg",
            );
        }
        if self.rolloff_mult_lat > 8 || self.rolloff_mult_lon > 8 {
            return bad(
                "rolloff_mult",
                f64::from(self.rolloff_mult_lat.max(self.rolloff_mult_lon)),
                "at most 8 roll-off poles per channel",
            );
        }
        Ok(())
    }
}

/// Why a design could not be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    /// A design parameter out of range.
    #[error("invalid design parameter {field} = {value}: {reason}")]
    InvalidSpec {
        /// The parameter.
        field: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The plant's determinant is zero.
    #[error("the linearised plant is singular at this operating point (det G_p = 0; is V0 = 0?)")]
    SingularPlant,
    /// The plant has a zero in the closed right half plane.
    #[error("the plant has a zero at s = {re} {im:+}i with Re >= 0 (non-minimum phase, e.g. V0 < 0); this Youla recipe needs M_p minimum phase")]
    NonMinimumPhase {
        /// Real part of the zero, rad/s.
        re: f64,
        /// Imaginary part of the zero, rad/s.
        im: f64,
    },
    /// The plant has a pole in the open right half plane.
    #[error("the plant has a pole at s = {re} {im:+}i with Re > 0; M_T here only interpolates poles at s = 0")]
    UnstablePlantPole {
        /// Real part of the pole, rad/s.
        re: f64,
        /// Imaginary part of the pole, rad/s.
        im: f64,
    },
    /// An internal step expected a polynomial matrix.
    #[error("{what} is not a polynomial matrix (internal error of the Smith-McMillan step)")]
    NotPolynomial {
        /// What was not one.
        what: &'static str,
    },
    /// Rational arithmetic failed.
    #[error("rational arithmetic failed at {step}: {source}")]
    Arithmetic {
        /// At which step of the design.
        step: &'static str,
        /// The arithmetic's error.
        #[source]
        source: RationalError,
    },
}

/// Every intermediate of the design (2x2 rational matrices; rows are outputs, columns inputs).
#[derive(Debug, Clone, PartialEq)]
pub struct YoulaDesign {
    /// What the design was made from.
    pub spec: YoulaSpec,
    /// Plant, inputs `[delta_f, a]` to outputs `[Y, X]`.
    pub g_p: RMat2,
    /// Smith-McMillan form, `diag(eps1/d, eps2/d)`.
    pub m_p: RMat2,
    /// `M_p G_p^-1` (not strictly unimodular, see the module doc).
    pub u_l: RMat2,
    /// Identity.
    pub u_r: RMat2,
    /// Desired decoupled closed loop, `diag(M_T1, M_T2)`.
    pub m_t: RMat2,
    /// `M_T M_p^-1`.
    pub m_y: RMat2,
    /// Youla parameter `U_R M_y U_L`, errors `[Y, X]` to inputs `[delta_f, a]`.
    pub y: RMat2,
    /// `G_p Y`.
    pub t_y: RMat2,
    /// `I - T_y`.
    pub s_y: RMat2,
    /// The observer `Y S_y^-1`: errors `[e_y, e_x]` to estimated inputs `[delta_f, a]`.
    pub g_c: RMat2,
}

fn arith<T>(step: &'static str, r: Result<T, RationalError>) -> Result<T, DesignError> {
    r.map_err(|source| DesignError::Arithmetic { step, source })
}

/// The linearised plant `(A, B, C)`: states `[X, Y, V, psi]`, inputs `[delta_f, a]`, outputs `[Y, X]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantStateSpace {
    /// State matrix `A` (4 x 4).
    pub a: [[f64; 4]; 4],
    /// Input matrix `B` (4 x 2).
    pub b: [[f64; 2]; 4],
    /// Output matrix `C` (2 x 4).
    pub c: [[f64; 4]; 2],
}

/// The state-space plant at the spec's operating point.
pub fn plant_state_space(spec: &YoulaSpec) -> PlantStateSpace {
    let s0 = State::new(0.0, 0.0, spec.v0_mps, spec.psi0_rad);
    let u0 = Inputs::new(spec.delta0_rad, 0.0);
    let a = spec.model.jacobian_a(&s0, &u0);
    let b = spec.model.jacobian_b(&s0, &u0);
    let c = [[0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]];
    PlantStateSpace { a, b, c }
}

type M4 = [[f64; 4]; 4];

fn mat4_mul(a: &M4, b: &M4) -> M4 {
    let mut r = [[0.0; 4]; 4];
    for i in 0..4 {
        for j in 0..4 {
            let col = [b[0][j], b[1][j], b[2][j], b[3][j]];
            r[i][j] = snapped_dot(&a[i], &col);
        }
    }
    r
}

/// `G(s) = C (sI - A)^-1 B` for a 4-state, 2-input, 2-output system, by Faddeev-LeVerrier:
/// `adj(sI - A) = sum_{k=1..4} M_k s^{4-k}`, `M_1 = I`, `M_k = A M_{k-1} + c_{4-k+1} I`,
/// `c_{4-k} = -tr(A M_k)/k`.
pub fn transfer_matrix(a: &M4, b: &[[f64; 2]; 4], c: &[[f64; 4]; 2]) -> Result<RMat2, DesignError> {
    let n = 4;
    let mut charp = vec![0.0; n + 1]; // ascending; charp[n] = 1
    charp[n] = 1.0;
    let mut m: M4 = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    let mut adj_terms: Vec<M4> = Vec::with_capacity(n); // M_1 .. M_n, coefficient of s^{n-k}
    for k in 1..=n {
        if k > 1 {
            let mut am = mat4_mul(a, &m);
            for (i, row) in am.iter_mut().enumerate() {
                row[i] += charp[n - k + 1];
            }
            m = am;
        }
        adj_terms.push(m);
        let am = mat4_mul(a, &m);
        let diag = [am[0][0], am[1][1], am[2][2], am[3][3]];
        let tr = snapped_dot(&diag, &[1.0; 4]);
        charp[n - k] = -tr / k as f64;
    }
    let den = Poly::new(charp);
    let mut e: [[Rational; 2]; 2] = Default::default();
    for (i, row) in e.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            // numerator coefficient of s^{n-k} is C_i M_k B_j
            let mut num = vec![0.0; n];
            for (k, mk) in adj_terms.iter().enumerate() {
                let mb: Vec<f64> = (0..4)
                    .map(|r| snapped_dot(&mk[r], &[b[0][j], b[1][j], b[2][j], b[3][j]]))
                    .collect();
                num[n - 1 - k] = snapped_dot(&c[i], &mb);
            }
            *x = arith("G_p entry", Rational::from_polys(&Poly::new(num), &den))?;
        }
    }
    Ok(RMat2::new(e).pruned())
}

/// Least common multiple (multiplicity max) of the pole lists of the nonzero entries.
fn lcm_poles(entries: &[&Rational]) -> Vec<C64> {
    let mut acc: Vec<C64> = Vec::new();
    for e in entries.iter().filter(|e| !e.is_zero()) {
        let (mut common, a_only, b_only) = split_common_roots(&acc, e.poles());
        common.extend(a_only);
        common.extend(b_only);
        acc = common;
    }
    acc
}

/// Common roots (multiplicity min) of two root lists.
fn gcd_roots(a: &[C64], b: &[C64]) -> Vec<C64> {
    split_common_roots(a, b).0
}

/// Smith-McMillan form `diag(eps1/d, eps2/d)` of a 2x2 rational matrix of full normal rank.
pub fn smith_mcmillan(g: &RMat2) -> Result<RMat2, DesignError> {
    let all: Vec<&Rational> = g.e.iter().flatten().collect();
    let d_roots = lcm_poles(&all);
    let d = Rational::from_zpk(1.0, d_roots.clone(), vec![]);
    let mut n: [[Rational; 2]; 2] = Default::default();
    for (i, row) in n.iter_mut().enumerate() {
        for (j, x) in row.iter_mut().enumerate() {
            *x = g.e[i][j].mul(&d);
            if !x.poles().is_empty() {
                return Err(DesignError::NotPolynomial { what: "d G_p" });
            }
        }
    }
    let nonzero: Vec<&Rational> = n.iter().flatten().filter(|x| !x.is_zero()).collect();
    let mut eps1: Vec<C64> = match nonzero.first() {
        Some(first) => first.zeros().to_vec(),
        None => return Err(DesignError::SingularPlant),
    };
    for x in &nonzero[1..] {
        eps1 = gcd_roots(&eps1, x.zeros());
    }
    let n = RMat2::new(n);
    let det = arith("det(d G_p)", n.det())?;
    if det.is_zero() {
        return Err(DesignError::SingularPlant);
    }
    let eps2 = Rational::from_zpk(1.0, det.zeros().to_vec(), eps1.clone());
    if !eps2.poles().is_empty() {
        return Err(DesignError::NotPolynomial {
            what: "det N / eps1",
        });
    }
    let m1 = Rational::from_zpk(1.0, eps1, d_roots.clone());
    let m2 = Rational::from_zpk(1.0, eps2.zeros().to_vec(), d_roots);
    Ok(RMat2::diag(m1, m2))
}

/// `(3 w^2 s + w^3) / ((s + w)^3 (tau s + 1)^m)` (eqs 62-63).
pub fn desired_closed_loop(w_rad_s: f64, tau_s: f64, mult: u32) -> Rational {
    let mut poles = vec![C64::new(-w_rad_s, 0.0); 3];
    let mut gain = 3.0 * w_rad_s * w_rad_s;
    if tau_s > 0.0 {
        for _ in 0..mult {
            poles.push(C64::new(-1.0 / tau_s, 0.0));
            gain /= tau_s;
        }
    }
    Rational::from_zpk(gain, vec![C64::new(-w_rad_s / 3.0, 0.0)], poles)
}

/// The whole recipe of section 3.2 for one operating point.
pub fn design(spec: &YoulaSpec) -> Result<YoulaDesign, DesignError> {
    spec.validate()?;
    let plant = plant_state_space(spec);
    let g_p = transfer_matrix(&plant.a, &plant.b, &plant.c)?;
    for p in g_p.e.iter().flatten().flat_map(|x| x.poles()) {
        if p.re > 0.0 {
            return Err(DesignError::UnstablePlantPole { re: p.re, im: p.im });
        }
    }
    let m_p = smith_mcmillan(&g_p)?;
    for z in m_p.e.iter().flatten().flat_map(|x| x.zeros()) {
        if z.re >= 0.0 {
            return Err(DesignError::NonMinimumPhase { re: z.re, im: z.im });
        }
    }
    let g_p_inv = g_p.inv().map_err(|e| match e {
        RationalError::SingularMatrix => DesignError::SingularPlant,
        source => DesignError::Arithmetic {
            step: "G_p^-1",
            source,
        },
    })?;
    let u_l = arith("U_L = M_p G_p^-1", m_p.mul(&g_p_inv))?;
    let u_r = RMat2::identity();
    let m_t = RMat2::diag(
        desired_closed_loop(spec.w_lat_rad_s, spec.rolloff_tau_s, spec.rolloff_mult_lat),
        desired_closed_loop(spec.w_lon_rad_s, spec.rolloff_tau_s, spec.rolloff_mult_lon),
    );
    let m_y = RMat2::diag(
        arith("M_y1", m_t.e[0][0].div(&m_p.e[0][0]))?,
        arith("M_y2", m_t.e[1][1].div(&m_p.e[1][1]))?,
    );
    let y = arith("Y = U_R M_y U_L", u_r.mul(&m_y).and_then(|x| x.mul(&u_l)))?;
    let t_y = arith("T_y = G_p Y", g_p.mul(&y))?;
    let s_y = arith("S_y = I - T_y", RMat2::identity().sub(&t_y))?;
    let s_y_inv = arith("S_y^-1", s_y.inv())?;
    let g_c = arith("G_c = Y S_y^-1", y.mul(&s_y_inv))?;
    Ok(YoulaDesign {
        spec: *spec,
        g_p,
        m_p,
        u_l,
        u_r,
        m_t,
        m_y,
        y,
        t_y,
        s_y,
        g_c,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn re(x: f64) -> C64 {
        C64::new(x, 0.0)
    }

    #[test]
    fn plant_at_psi0_zero_is_eq_53() {
        let spec = YoulaSpec::paper_observer(1).unwrap();
        let p = plant_state_space(&spec);
        let g = transfer_matrix(&p.a, &p.b, &p.c).unwrap();
        let g11 = g.get(0, 0);
        assert!((g11.gain() - 5.1786).abs() < 1e-4);
        assert_eq!(g11.poles(), &[re(0.0), re(0.0)]);
        assert!((g11.zeros()[0].re + 35.714 / 5.1786).abs() < 1e-3);
        assert!(g.get(0, 1).is_zero() && g.get(1, 0).is_zero());
        assert_eq!(
            g.get(1, 1),
            &Rational::from_zpk(1.0, vec![], vec![re(0.0); 2])
        );
    }

    #[test]
    fn smith_mcmillan_matches_eq_57_at_every_heading() {
        for psi0_deg in [0.0, 37.0, 90.0, 120.0, 240.0] {
            let spec = YoulaSpec {
                psi0_rad: f64::to_radians(psi0_deg),
                ..YoulaSpec::paper_observer(1).unwrap()
            };
            let p = plant_state_space(&spec);
            let g = transfer_matrix(&p.a, &p.b, &p.c).unwrap();
            let m = smith_mcmillan(&g).unwrap();
            assert_eq!(m.get(0, 0).poles(), &[re(0.0); 2], "psi0 {psi0_deg}");
            assert!(m.get(0, 0).zeros().is_empty());
            assert_eq!(m.get(0, 0).gain(), 1.0);
            let z = m.get(1, 1).zeros();
            assert_eq!(z.len(), 1);
            assert!((z[0].re + 6.8966).abs() < 1e-3, "psi0 {psi0_deg}: {z:?}");
            assert!(m.get(0, 1).is_zero() && m.get(1, 0).is_zero());
        }
    }

    #[test]
    fn u_l_is_eq_55_at_psi0_zero() {
        let d = design(&YoulaSpec::paper_observer(1).unwrap()).unwrap();
        let u11 = d.u_l.get(0, 0);
        assert!((u11.gain() - 0.1931).abs() < 1e-4);
        assert_eq!(u11.zeros().len(), 0);
        assert!((u11.poles()[0].re + 6.897).abs() < 1e-3);
        let u22 = d.u_l.get(1, 1);
        assert_eq!(u22.poles().len(), 0);
        assert!((u22.zeros()[0].re + 6.897).abs() < 1e-3);
    }

    #[test]
    fn bad_specs_are_typed_errors() {
        let mut spec = YoulaSpec::paper_observer(1).unwrap();
        spec.w_lat_rad_s = -1.0;
        assert!(matches!(
            design(&spec),
            Err(DesignError::InvalidSpec {
                field: "w_lat_rad_s",
                ..
            })
        ));
        let spec = YoulaSpec {
            v0_mps: 0.0,
            ..YoulaSpec::paper_observer(1).unwrap()
        };
        assert_eq!(design(&spec), Err(DesignError::SingularPlant));
        let spec = YoulaSpec {
            v0_mps: -10.0,
            ..YoulaSpec::paper_observer(1).unwrap()
        };
        assert!(matches!(
            design(&spec),
            Err(DesignError::NonMinimumPhase { .. })
        ));
        assert!(YoulaSpec::paper_observer(4).is_none());
        assert!(YoulaSpec::paper_observer(0).is_none());
    }
}
