//! Linear time-invariant systems: realisation of SISO transfer functions, exact zero-order-hold
//! discretisation, and [`DiscreteObserver`], the allocation-free `G_c` that the YCOO runs every
//! internal step.
//!
//! **Realisation.** A SISO [`Rational`] is realised as a *cascade* of first- and second-order
//! sections (one per real pole or complex pole pair, each zero assigned to the nearest section
//! with room), not as one companion form: the companion form of the observer-1 lateral `G_c` has
//! coefficients from 1 to 1.4e8 and its states differ by many orders of magnitude, while each
//! section only involves its own roots. Second-order sections use the controllable form scaled by
//! the natural frequency (`A = [[0, w], [-w, -a1]]`), so their entries are O(w). Repeated poles
//! are no problem (no partial fractions). Finally every state is scaled (diagonal similarity) so
//! that its peak gain from the input over frequency is 1: states are then of the size of the
//! input error, and the overall gain sits only in the output row.
//!
//! **Discretisation.** Exact ZOH: `[[Ad, Bd], [0, I]] = exp([[A, B], [0, 0]] dt)`, with
//! nalgebra's Pade scaling-and-squaring matrix exponential (checked against closed forms in the
//! tests). The ZOH equivalent keeps the DC gain exactly, so `G_c`'s zero at `s = 0` becomes a zero
//! at `z = 1`.
//!
//! **[`DiscreteObserver`]**: every nonzero entry of the 2x2 `G_c` is its own SISO block
//! (block-diagonal realisation: exact and cheap), except that two entries of one row with the
//! same zeros and poles (the rows of a rotated design are `c(s) [cos psi0, sin psi0]`) share one
//! block fed with the weighted sum of both errors, which keeps the realisation minimal (9 states
//! for observers 2/3 instead of 18). Coefficients live in fixed-size arrays; a step allocates
//! nothing and costs `sum(n_i^2 + 2 n_i)` multiply-adds.

use nalgebra::DMatrix;

use crate::poly::{Poly, C64};
use crate::rational::{split_common_roots, RMat2, Rational};

/// Most states one SISO block of a [`DiscreteObserver`] may have.
pub const MAX_BLOCK_STATES: usize = 16;
/// Most blocks (nonzero `G_c` entries) of a [`DiscreteObserver`].
pub const MAX_BLOCKS: usize = 4;
const MAX_STATES: usize = MAX_BLOCKS * MAX_BLOCK_STATES;
const MAX_AD: usize = MAX_BLOCKS * MAX_BLOCK_STATES * MAX_BLOCK_STATES;

/// Errors of realisation and discretisation.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LtiError {
    /// A step that is not positive and finite.
    #[error("time step must be positive and finite, got {dt_s} s")]
    InvalidStep {
        /// The step, s.
        dt_s: f64,
    },
    /// A transfer function with more zeros than poles.
    #[error("transfer function is improper ({zeros} zeros, {poles} poles): it has no state-space realisation")]
    Improper {
        /// Its zeros.
        zeros: usize,
        /// Its poles.
        poles: usize,
    },
    /// A block too large for the observer's fixed storage.
    #[error("a block with {states} states exceeds the observer's fixed capacity of {max}")]
    TooManyStates {
        /// The block's states.
        states: usize,
        /// The capacity.
        max: usize,
    },
    /// More nonzero entries than the observer has blocks.
    #[error("{blocks} nonzero entries exceed the observer's capacity of {max} blocks")]
    TooManyBlocks {
        /// The entries.
        blocks: usize,
        /// The capacity.
        max: usize,
    },
    /// Every entry of `G_c` is zero.
    #[error("the observer G_c is identically zero")]
    ZeroObserver,
    /// A frequency response asked at a pole.
    #[error("frequency response evaluated at a pole (s = {re} {im:+}i)")]
    AtPole {
        /// Real part of the pole, rad/s.
        re: f64,
        /// Imaginary part of the pole, rad/s.
        im: f64,
    },
    /// Discretisation gave coefficients that are not finite.
    #[error("the discretised system has non-finite coefficients (dt = {dt_s} s)")]
    NonFinite {
        /// The step, s.
        dt_s: f64,
    },
}

/// A continuous system `x' = A x + B u`, `y = C x + D u`.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// State matrix `A`.
    pub a: DMatrix<f64>,
    /// Input matrix `B`.
    pub b: DMatrix<f64>,
    /// Output matrix `C`.
    pub c: DMatrix<f64>,
    /// Feedthrough `D`.
    pub d: DMatrix<f64>,
}

/// A discrete system `x[k+1] = Ad x[k] + Bd u[k]`, `y[k] = C x[k] + D u[k]`, step `dt_s`.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteStateSpace {
    /// State matrix `Ad`.
    pub ad: DMatrix<f64>,
    /// Input matrix `Bd`.
    pub bd: DMatrix<f64>,
    /// Output matrix `C`.
    pub c: DMatrix<f64>,
    /// Feedthrough `D`.
    pub d: DMatrix<f64>,
    /// The step, s.
    pub dt_s: f64,
}

fn to_complex(m: &DMatrix<f64>) -> DMatrix<C64> {
    m.map(|x| C64::new(x, 0.0))
}

/// `C (s I - A)^-1 B + D`.
fn response(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    s: C64,
) -> Result<DMatrix<C64>, LtiError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(to_complex(d));
    }
    let m = DMatrix::<C64>::identity(n, n) * s - to_complex(a);
    let x = m
        .lu()
        .solve(&to_complex(b))
        .ok_or(LtiError::AtPole { re: s.re, im: s.im })?;
    Ok(to_complex(c) * x + to_complex(d))
}

/// One section of the cascade: 1 real pole or a conjugate pair, and at most as many zeros.
struct Section {
    poles: Vec<C64>,
    zeros: Vec<C64>,
}

fn section_distance(s: &Section, z: C64) -> f64 {
    s.poles
        .iter()
        .map(|p| (p - z).norm())
        .fold(f64::INFINITY, f64::min)
}

fn realise_section(s: &Section) -> StateSpace {
    let num = Poly::from_roots(&s.zeros);
    let den = Poly::from_roots(&s.poles);
    let b: Vec<f64> = (0..=s.poles.len())
        .map(|i| num.coeffs().get(i).copied().unwrap_or(0.0))
        .collect();
    if s.poles.len() == 1 {
        let p = -den.coeffs()[0];
        // (b1 s + b0)/(s - p) = b1 + (b0 + b1 p)/(s - p)
        StateSpace {
            a: DMatrix::from_element(1, 1, p),
            b: DMatrix::from_element(1, 1, 1.0),
            c: DMatrix::from_element(1, 1, b[0] + b[1] * p),
            d: DMatrix::from_element(1, 1, b[1]),
        }
    } else {
        let (a0, a1) = (den.coeffs()[0], den.coeffs()[1]);
        let w = if a0 > 0.0 { a0.sqrt() } else { 1.0 };
        StateSpace {
            a: DMatrix::from_row_slice(2, 2, &[0.0, w, -a0 / w, -a1]),
            b: DMatrix::from_row_slice(2, 1, &[0.0, 1.0]),
            c: DMatrix::from_row_slice(1, 2, &[(b[0] - a0 * b[2]) / w, b[1] - a1 * b[2]]),
            d: DMatrix::from_element(1, 1, b[2]),
        }
    }
}

/// `second` after `first`.
fn series(first: &StateSpace, second: &StateSpace) -> StateSpace {
    let (n1, n2) = (first.a.nrows(), second.a.nrows());
    let n = n1 + n2;
    let mut a = DMatrix::zeros(n, n);
    a.view_mut((0, 0), (n1, n1)).copy_from(&first.a);
    a.view_mut((n1, n1), (n2, n2)).copy_from(&second.a);
    a.view_mut((n1, 0), (n2, n1))
        .copy_from(&(&second.b * &first.c));
    let mut b = DMatrix::zeros(n, 1);
    b.view_mut((0, 0), (n1, 1)).copy_from(&first.b);
    b.view_mut((n1, 0), (n2, 1))
        .copy_from(&(&second.b * &first.d));
    let mut c = DMatrix::zeros(1, n);
    c.view_mut((0, 0), (1, n1))
        .copy_from(&(&second.d * &first.c));
    c.view_mut((0, n1), (1, n2)).copy_from(&second.c);
    StateSpace {
        a,
        b,
        c,
        d: &second.d * &first.d,
    }
}

impl StateSpace {
    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.a.nrows()
    }

    /// Cascade realisation of a proper SISO transfer function (see the module doc).
    pub fn from_rational(g: &Rational) -> Result<StateSpace, LtiError> {
        if g.relative_degree() < 0 {
            return Err(LtiError::Improper {
                zeros: g.zeros().len(),
                poles: g.poles().len(),
            });
        }
        if g.poles().is_empty() {
            return Ok(StateSpace {
                a: DMatrix::zeros(0, 0),
                b: DMatrix::zeros(0, 1),
                c: DMatrix::zeros(1, 0),
                d: DMatrix::from_element(1, 1, g.gain()),
            });
        }
        let mut sections: Vec<Section> = Vec::new();
        for p in g.poles().iter().filter(|p| p.im >= 0.0) {
            let poles = if p.im > 0.0 {
                vec![*p, p.conj()]
            } else {
                vec![*p]
            };
            sections.push(Section {
                poles,
                zeros: Vec::new(),
            });
        }
        // complex zero pairs first: they need a second-order section with no zeros yet
        for z in g.zeros().iter().filter(|z| z.im > 0.0) {
            let best = sections
                .iter()
                .enumerate()
                .filter(|(_, s)| s.poles.len() == 2 && s.zeros.is_empty())
                .min_by(|a, b| section_distance(a.1, *z).total_cmp(&section_distance(b.1, *z)))
                .map(|(i, _)| i);
            let index = match best {
                Some(i) => i,
                None => {
                    // merge the two real first-order sections without zeros nearest to z
                    let mut free: Vec<usize> = (0..sections.len())
                        .filter(|&i| sections[i].poles.len() == 1 && sections[i].zeros.is_empty())
                        .collect();
                    free.sort_by(|&a, &b| {
                        section_distance(&sections[a], *z)
                            .total_cmp(&section_distance(&sections[b], *z))
                    });
                    if free.len() < 2 {
                        return Err(LtiError::Improper {
                            zeros: g.zeros().len(),
                            poles: g.poles().len(),
                        });
                    }
                    let (i, j) = (free[0].min(free[1]), free[0].max(free[1]));
                    let second = sections.remove(j);
                    sections[i].poles.extend(second.poles);
                    i
                }
            };
            sections[index].zeros = vec![*z, z.conj()];
        }
        for z in g.zeros().iter().filter(|z| z.im == 0.0) {
            let best = sections
                .iter()
                .enumerate()
                .filter(|(_, s)| s.zeros.len() < s.poles.len())
                .min_by(|a, b| section_distance(a.1, *z).total_cmp(&section_distance(b.1, *z)))
                .map(|(i, _)| i)
                .ok_or(LtiError::Improper {
                    zeros: g.zeros().len(),
                    poles: g.poles().len(),
                })?;
            sections[best].zeros.push(*z);
        }
        let slowest = |s: &Section| {
            s.poles
                .iter()
                .map(|p| p.norm())
                .fold(f64::INFINITY, f64::min)
        };
        sections.sort_by(|a, b| slowest(a).total_cmp(&slowest(b)));
        let mut ss = realise_section(&sections[0]);
        for s in &sections[1..] {
            ss = series(&ss, &realise_section(s));
        }
        ss.c *= g.gain();
        ss.d *= g.gain();
        ss.normalise_states(g);
        Ok(ss)
    }

    /// Scales every state so that its peak gain from the input is 1 (diagonal similarity).
    fn normalise_states(&mut self, g: &Rational) {
        let mags: Vec<f64> = g
            .poles()
            .iter()
            .chain(g.zeros())
            .map(|z| z.norm())
            .filter(|&m| m > 0.0)
            .collect();
        let lo = mags.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = mags.iter().copied().fold(0.0, f64::max);
        let (lo, hi) = if lo.is_finite() && hi > 0.0 {
            (lo * 1e-2, hi * 1e2)
        } else {
            (1e-2, 1e2)
        };
        let n = self.n_states();
        let mut peak = vec![0.0_f64; n];
        let points = 120;
        let id = DMatrix::<f64>::identity(n, n);
        for k in 0..=points {
            let w = lo * (hi / lo).powf(k as f64 / points as f64);
            let m = to_complex(&id) * C64::new(0.0, w) - to_complex(&self.a);
            if let Some(x) = m.lu().solve(&to_complex(&self.b)) {
                for (p, v) in peak.iter_mut().zip(x.iter()) {
                    if v.norm().is_finite() {
                        *p = p.max(v.norm());
                    }
                }
            }
        }
        for (i, &p) in peak.iter().enumerate() {
            if p > 0.0 && p.is_finite() {
                // x = T x~, T = diag(p): A~ = T^-1 A T, B~ = T^-1 B, C~ = C T
                self.a.row_mut(i).scale_mut(1.0 / p);
                self.a.column_mut(i).scale_mut(p);
                self.b.row_mut(i).scale_mut(1.0 / p);
                self.c.column_mut(i).scale_mut(p);
            }
        }
    }

    /// `C (sI - A)^-1 B + D`.
    pub fn freq_response(&self, s: C64) -> Result<DMatrix<C64>, LtiError> {
        response(&self.a, &self.b, &self.c, &self.d, s)
    }

    /// Exact zero-order-hold discretisation.
    pub fn zoh(&self, dt_s: f64) -> Result<DiscreteStateSpace, LtiError> {
        let (ad, bd) = zoh_matrices(&self.a, &self.b, dt_s)?;
        Ok(DiscreteStateSpace {
            ad,
            bd,
            c: self.c.clone(),
            d: self.d.clone(),
            dt_s,
        })
    }
}

/// `(Ad, Bd)` with `[[Ad, Bd], [0, I]] = exp([[A, B], [0, 0]] dt)`.
pub fn zoh_matrices(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt_s: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), LtiError> {
    if !(dt_s > 0.0 && dt_s.is_finite()) {
        return Err(LtiError::InvalidStep { dt_s });
    }
    let (n, m) = (a.nrows(), b.ncols());
    let mut aug = DMatrix::<f64>::zeros(n + m, n + m);
    aug.view_mut((0, 0), (n, n)).copy_from(&(a * dt_s));
    aug.view_mut((0, n), (n, m)).copy_from(&(b * dt_s));
    let e = aug.exp();
    if e.iter().any(|x| !x.is_finite()) {
        return Err(LtiError::NonFinite { dt_s });
    }
    Ok((
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, m)).into_owned(),
    ))
}

impl DiscreteStateSpace {
    /// `C (zI - Ad)^-1 Bd + D`.
    pub fn freq_response(&self, z: C64) -> Result<DMatrix<C64>, LtiError> {
        response(&self.ad, &self.bd, &self.c, &self.d, z)
    }
}

#[derive(Debug, Clone, Copy, Default)]
struct Block {
    n: usize,
    /// offset of the block's states in `x`, `bd`, `c`
    off: usize,
    /// offset of the block's `n x n` row-major `Ad` in `ad`
    ad_off: usize,
    /// the block's scalar input is `w[0] e_y + w[1] e_x`
    w: [f64; 2],
    output: usize,
    d: f64,
}

/// `G_c` of one Youla design, realised and discretised (ZOH) at `dt_s`; see the module doc.
#[derive(Debug, Clone)]
pub struct DiscreteObserver {
    blocks: [Block; MAX_BLOCKS],
    n_blocks: usize,
    n_states: usize,
    ad: [f64; MAX_AD],
    bd: [f64; MAX_STATES],
    c: [f64; MAX_STATES],
    x: [f64; MAX_STATES],
    dt_s: f64,
}

/// Whether two nonzero transfer functions differ only by their gain (same zeros and poles, up to
/// the root-matching tolerance of [`crate::rational`]): then one block fed with a weighted sum of
/// both inputs realises both (G_c rows of rotated designs are `c(s) [cos, sin]`).
fn same_dynamics(a: &Rational, b: &Rational) -> bool {
    let (_, za, zb) = split_common_roots(a.zeros(), b.zeros());
    let (_, pa, pb) = split_common_roots(a.poles(), b.poles());
    za.is_empty() && zb.is_empty() && pa.is_empty() && pb.is_empty()
}

/// One block step with the size known at compile time (no bounds checks in the loops):
/// returns `C x`, then sets `x <- Ad x + Bd e`. Slices must have lengths `N*N`, `N`, `N`, `N`.
#[inline(always)]
fn block_step<const N: usize>(ad: &[f64], bd: &[f64], c: &[f64], x: &mut [f64], e: f64) -> f64 {
    let (Some(ad), Some(bd), Some(c)) = (ad.get(..N * N), bd.get(..N), c.get(..N)) else {
        return block_step_dyn(ad, bd, c, x, e);
    };
    let Some(x) = x.get_mut(..N) else {
        return 0.0;
    };
    let mut xs = [0.0; N];
    xs.copy_from_slice(x);
    let mut y = 0.0;
    for j in 0..N {
        y += c[j] * xs[j];
    }
    for i in 0..N {
        let mut v = bd[i] * e;
        for j in 0..N {
            v += ad[i * N + j] * xs[j];
        }
        x[i] = v;
    }
    y
}

/// [`block_step`] for any size up to [`MAX_BLOCK_STATES`].
fn block_step_dyn(ad: &[f64], bd: &[f64], c: &[f64], x: &mut [f64], e: f64) -> f64 {
    let n = x.len();
    let mut xs = [0.0; MAX_BLOCK_STATES];
    xs[..n].copy_from_slice(x);
    let y = dot(c, &xs[..n]);
    for ((xi, row), bdi) in x.iter_mut().zip(ad.chunks_exact(n)).zip(bd) {
        *xi = dot(row, &xs[..n]) + bdi * e;
    }
    y
}

#[inline(always)]
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).fold(0.0, |acc, (x, y)| acc + x * y)
}

impl DiscreteObserver {
    /// Realises every non-negligible entry of `g_c` (a design's `G_c`: rows `[delta_f, a]`,
    /// columns `[e_y, e_x]`) and discretises it exactly at `dt_s`.
    pub fn new(g_c: &RMat2, dt_s: f64) -> Result<Self, LtiError> {
        Self::with_rows(g_c, &[0, 1], dt_s)
    }

    /// Like [`DiscreteObserver::new`], for row `output` of `g_c` alone (the other output is 0).
    pub fn for_row(g_c: &RMat2, output: usize, dt_s: f64) -> Result<Self, LtiError> {
        Self::with_rows(g_c, &[output.min(1)], dt_s)
    }

    fn with_rows(g_c: &RMat2, outputs: &[usize], dt_s: f64) -> Result<Self, LtiError> {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return Err(LtiError::InvalidStep { dt_s });
        }
        let mut obs = DiscreteObserver {
            blocks: [Block::default(); MAX_BLOCKS],
            n_blocks: 0,
            n_states: 0,
            ad: [0.0; MAX_AD],
            bd: [0.0; MAX_STATES],
            c: [0.0; MAX_STATES],
            x: [0.0; MAX_STATES],
            dt_s,
        };
        let mut ad_off = 0;
        for &output in outputs {
            let row = [g_c.get(output, 0), g_c.get(output, 1)];
            let live = [!g_c.is_negligible(output, 0), !g_c.is_negligible(output, 1)];
            // (transfer function to realise, input weights)
            let mut parts: Vec<(Rational, [f64; 2])> = Vec::new();
            if live[0] && live[1] && same_dynamics(row[0], row[1]) {
                let (g0, g1) = (row[0].gain(), row[1].gain());
                let gref = if g0.abs() >= g1.abs() { g0 } else { g1 };
                parts.push((row[0].scale(gref / g0), [g0 / gref, g1 / gref]));
            } else {
                for input in 0..2 {
                    if live[input] {
                        let mut w = [0.0; 2];
                        w[input] = 1.0;
                        parts.push((row[input].clone(), w));
                    }
                }
            }
            for (g, w) in parts {
                if obs.n_blocks == MAX_BLOCKS {
                    return Err(LtiError::TooManyBlocks {
                        blocks: obs.n_blocks + 1,
                        max: MAX_BLOCKS,
                    });
                }
                let ss = StateSpace::from_rational(&g)?;
                let n = ss.n_states();
                if n > MAX_BLOCK_STATES {
                    return Err(LtiError::TooManyStates {
                        states: n,
                        max: MAX_BLOCK_STATES,
                    });
                }
                let dss = ss.zoh(dt_s)?;
                let off = obs.n_states;
                for i in 0..n {
                    for j in 0..n {
                        obs.ad[ad_off + i * n + j] = dss.ad[(i, j)];
                    }
                    obs.bd[off + i] = dss.bd[(i, 0)];
                    obs.c[off + i] = dss.c[(0, i)];
                }
                obs.blocks[obs.n_blocks] = Block {
                    n,
                    off,
                    ad_off,
                    w,
                    output,
                    d: dss.d[(0, 0)],
                };
                obs.n_blocks += 1;
                obs.n_states += n;
                ad_off += n * n;
            }
        }
        if obs.n_blocks == 0 {
            return Err(LtiError::ZeroObserver);
        }
        Ok(obs)
    }

    /// `u_k = C x_k + D e_k`, then `x_{k+1} = Ad x_k + Bd e_k`. `e = [e_y, e_x]` (measured minus
    /// estimated, output order of eq 11); returns `[delta_f_rad, accel_mps2]`.
    #[inline]
    pub fn step(&mut self, e_yx: [f64; 2]) -> [f64; 2] {
        let mut u = [0.0; 2];
        for b in &self.blocks[..self.n_blocks] {
            let e = b.w[0] * e_yx[0] + b.w[1] * e_yx[1];
            let ad = &self.ad[b.ad_off..b.ad_off + b.n * b.n];
            let bd = &self.bd[b.off..b.off + b.n];
            let c = &self.c[b.off..b.off + b.n];
            let x = &mut self.x[b.off..b.off + b.n];
            let y = match b.n {
                1 => block_step::<1>(ad, bd, c, x, e),
                2 => block_step::<2>(ad, bd, c, x, e),
                3 => block_step::<3>(ad, bd, c, x, e),
                4 => block_step::<4>(ad, bd, c, x, e),
                5 => block_step::<5>(ad, bd, c, x, e),
                6 => block_step::<6>(ad, bd, c, x, e),
                7 => block_step::<7>(ad, bd, c, x, e),
                8 => block_step::<8>(ad, bd, c, x, e),
                _ => block_step_dyn(ad, bd, c, x, e),
            };
            u[b.output] += y + b.d * e;
        }
        u
    }

    /// Output that the next step would produce for zero error (`C x_k`).
    pub fn output_now(&self) -> [f64; 2] {
        let mut u = [0.0; 2];
        for b in &self.blocks[..self.n_blocks] {
            u[b.output] += dot(&self.c[b.off..b.off + b.n], &self.x[b.off..b.off + b.n]);
        }
        u
    }

    /// Sets every state to zero.
    pub fn reset(&mut self) {
        self.x = [0.0; MAX_STATES];
    }

    /// The states.
    pub fn state(&self) -> &[f64] {
        &self.x[..self.n_states]
    }

    /// The states, to change.
    pub fn state_mut(&mut self) -> &mut [f64] {
        &mut self.x[..self.n_states]
    }

    /// The step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Number of states.
    pub fn n_states(&self) -> usize {
        self.n_states
    }

    /// The whole observer as one dense discrete system (2 inputs `[e_y, e_x]`, 2 outputs
    /// `[delta_f, a]`), for analysis (closed-loop eigenvalues, frequency responses).
    pub fn to_dense(&self) -> DiscreteStateSpace {
        let n = self.n_states;
        let mut ad = DMatrix::zeros(n, n);
        let mut bd = DMatrix::zeros(n, 2);
        let mut c = DMatrix::zeros(2, n);
        let mut d = DMatrix::zeros(2, 2);
        for b in &self.blocks[..self.n_blocks] {
            for i in 0..b.n {
                for j in 0..b.n {
                    ad[(b.off + i, b.off + j)] = self.ad[b.ad_off + i * b.n + j];
                }
                bd[(b.off + i, 0)] = self.bd[b.off + i] * b.w[0];
                bd[(b.off + i, 1)] = self.bd[b.off + i] * b.w[1];
                c[(b.output, b.off + i)] = self.c[b.off + i];
            }
            d[(b.output, 0)] += b.d * b.w[0];
            d[(b.output, 1)] += b.d * b.w[1];
        }
        DiscreteStateSpace {
            ad,
            bd,
            c,
            d,
            dt_s: self.dt_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::youla::{design, YoulaSpec};

    fn re(x: f64) -> C64 {
        C64::new(x, 0.0)
    }

    #[test]
    fn zoh_matches_closed_forms() {
        let dt = 0.37;
        // first-order lag x' = -2 x + u
        let (ad, bd) = zoh_matrices(
            &DMatrix::from_element(1, 1, -2.0),
            &DMatrix::from_element(1, 1, 1.0),
            dt,
        )
        .unwrap();
        let e = (-2.0 * dt).exp();
        assert!((ad[(0, 0)] - e).abs() < 1e-15);
        assert!((bd[(0, 0)] - (1.0 - e) / 2.0).abs() < 1e-15);
        // double integrator
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (ad, bd) = zoh_matrices(&a, &b, dt).unwrap();
        let expected_ad = DMatrix::from_row_slice(2, 2, &[1.0, dt, 0.0, 1.0]);
        assert!((ad - expected_ad).norm() < 1e-15);
        assert!((bd[(0, 0)] - dt * dt / 2.0).abs() < 1e-15);
        assert!((bd[(1, 0)] - dt).abs() < 1e-15);
        // harmonic oscillator: rotation by w dt
        let w = 3.0;
        let a = DMatrix::from_row_slice(2, 2, &[0.0, w, -w, 0.0]);
        let (ad, _) = zoh_matrices(&a, &b, dt).unwrap();
        assert!((ad[(0, 0)] - (w * dt).cos()).abs() < 1e-14);
        assert!((ad[(0, 1)] - (w * dt).sin()).abs() < 1e-14);
        assert!(matches!(
            zoh_matrices(&a, &b, 0.0),
            Err(LtiError::InvalidStep { .. })
        ));
    }

    #[test]
    fn cascade_realisation_reproduces_the_transfer_function() {
        let cases = [
            Rational::from_zpk(
                1.4483e8,
                vec![re(0.0), re(-166.67)],
                vec![
                    re(-6.897),
                    re(-59.38),
                    C64::new(-1220.3, 784.8),
                    C64::new(-1220.3, -784.8),
                ],
            ),
            Rational::from_zpk(
                2.0,
                vec![C64::new(-1.0, 5.0), C64::new(-1.0, -5.0), re(-3.0)],
                vec![re(-2.0), re(-2.0), re(-4.0)],
            ),
            Rational::from_zpk(-5.0, vec![re(-1.0)], vec![re(-10.0)]),
            Rational::constant(3.5),
        ];
        for g in &cases {
            let ss = StateSpace::from_rational(g).unwrap();
            assert_eq!(ss.n_states(), g.poles().len());
            for s in [
                C64::new(0.0, 0.5),
                C64::new(0.0, 40.0),
                C64::new(3.0, 900.0),
            ] {
                let h = ss.freq_response(s).unwrap()[(0, 0)];
                let expected = g.eval(s);
                assert!(
                    (h - expected).norm() <= 1e-10 * expected.norm(),
                    "{g:?} at {s}: {h} vs {expected}"
                );
            }
        }
        let improper = Rational::from_zpk(1.0, vec![re(-1.0)], vec![]);
        assert!(matches!(
            StateSpace::from_rational(&improper),
            Err(LtiError::Improper { .. })
        ));
    }

    /// The ZOH equivalent's frequency response from sampling theory, independent of the matrix
    /// exponential: `G_d(e^{jwT}) = sum_k G(j w_k) (1 - e^{-j w_k T}) / (j w_k T)`,
    /// `w_k = w + 2 pi k / T` (valid for strictly proper `G`; the tail decays at least as `k^-2`).
    fn zoh_by_aliasing_sum(g: &Rational, w: f64, dt: f64) -> C64 {
        let ws = 2.0 * std::f64::consts::PI / dt;
        let hold = C64::new(1.0, 0.0) - C64::new(0.0, -w * dt).exp();
        let mut sum = C64::new(0.0, 0.0);
        for k in -20000..=20000_i64 {
            let wk = w + ws * k as f64;
            let s = C64::new(0.0, wk);
            sum += g.eval(s) * hold / (s * dt);
        }
        sum
    }

    #[test]
    fn discrete_observer_matches_continuous_gc_below_nyquist_and_blocks_dc() {
        let dt = 1e-4;
        for n in 1..=3 {
            let d = design(&YoulaSpec::paper_observer(n).unwrap()).unwrap();
            let obs = DiscreteObserver::new(&d.g_c, dt).unwrap();
            let dense = obs.to_dense();
            for w in [0.5, 5.0, 50.0, 300.0] {
                let z = C64::new(0.0, w * dt).exp();
                let hd = dense.freq_response(z).unwrap();
                for i in 0..2 {
                    for j in 0..2 {
                        let hc = zoh_by_aliasing_sum(d.g_c.get(i, j), w, dt);
                        let tol = 1e-6 * hc.norm();
                        assert!(
                            (hd[(i, j)] - hc).norm() <= tol,
                            "observer {n} entry ({i},{j}) at {w} rad/s: {} vs {hc}",
                            hd[(i, j)]
                        );
                        // and, to first order in w dt, it is G_c(jw) delayed by half a step
                        let half = d.g_c.get(i, j).eval(C64::new(0.0, w))
                            * C64::new(0.0, -w * dt / 2.0).exp();
                        assert!((hd[(i, j)] - half).norm() <= 1e-3 * half.norm());
                    }
                }
            }
            // DC: the zero at s = 0 is a zero at z = 1
            let h1 = dense.freq_response(re(1.0)).unwrap();
            let h_ref = dense.freq_response(C64::new(0.0, 50.0 * dt).exp()).unwrap();
            assert!(
                h1.norm() <= 1e-9 * h_ref.norm(),
                "observer {n}: G_d(1) = {h1}"
            );
        }
    }

    #[test]
    fn step_is_the_dense_recursion_and_reset_clears_it() {
        let d = design(&YoulaSpec::paper_observer(2).unwrap()).unwrap();
        let mut obs = DiscreteObserver::new(&d.g_c, 1e-4).unwrap();
        // each row of G_c is c(s) [cos, sin] (same dynamics): 4 + 5 states, not 18
        assert_eq!(obs.n_states(), 9);
        let dense = obs.to_dense();
        let mut x = nalgebra::DVector::<f64>::zeros(obs.n_states());
        for k in 0..200 {
            let e = [(k as f64 * 0.1).sin(), 0.3 * (k as f64 * 0.07).cos()];
            let ev = nalgebra::DVector::from_column_slice(&e);
            let u_dense = &dense.c * &x + &dense.d * &ev;
            let u0 = obs.output_now();
            let u = obs.step(e);
            assert!((u[0] - u_dense[0]).abs() <= 1e-12 * (1.0 + u_dense[0].abs()));
            assert!((u[1] - u_dense[1]).abs() <= 1e-12 * (1.0 + u_dense[1].abs()));
            assert_eq!(
                u0,
                [
                    u[0] - dense.d[(0, 0)] * e[0] - dense.d[(0, 1)] * e[1],
                    u[1] - dense.d[(1, 0)] * e[0] - dense.d[(1, 1)] * e[1]
                ]
            );
            x = &dense.ad * &x + &dense.bd * &ev;
        }
        assert!(obs.state().iter().any(|&v| v != 0.0));
        obs.reset();
        assert!(obs.state().iter().all(|&v| v == 0.0));
        assert_eq!(obs.output_now(), [0.0, 0.0]);
        assert!(matches!(
            DiscreteObserver::new(&d.g_c, -1.0),
            Err(LtiError::InvalidStep { .. })
        ));
    }
}
