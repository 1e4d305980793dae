//! Rational functions of `s` in zero-pole-gain form, and 2x2 rational matrices.
//!
//! A [`Rational`] is `gain * prod(s - z_i) / prod(s - p_j)`; `gain` is therefore the ratio of the
//! leading coefficients of numerator and denominator (the "gain" printed in eqs 72-76). Keeping
//! roots rather than coefficients means products and inverses are exact (roots are concatenated),
//! and poles that came from exact data (the `(s + w)^3` of `M_T`, the double integrators of the
//! plant) stay exact through the whole design.
//!
//! **Cancellation of common roots** is numerical, in two stages:
//! 1. In a sum `a + b` the common denominator is the least common multiple of the pole lists.
//!    Before its numerator is factored, every root `r` of that common denominator at which the
//!    numerator vanishes (relative residual `|N(r)| / sum |c_i| |r|^i <= DEFLATE_REL_TOL`) is
//!    divided out of both, exactly (by deflation with the known root `r`). This removes repeated
//!    common factors such as `(s + 350)^3` without ever computing a repeated root numerically.
//! 2. After every operation, a zero and a pole closer than `ROOT_MATCH_REL_TOL` (relative to the
//!    larger of the two, with a floor relative to the function's largest root) cancel.
//!
//! Both tolerances are far above the ~1e-13 accuracy of the computed simple roots and far below
//! the separation of any two distinct roots of the paper's designs (the closest distinct pair,
//! 0.2923 and 0, is 2.9e-4 of the largest root).

use crate::poly::{Poly, PolyError, C64};

/// A numerator that vanishes at a denominator root to this relative residual is divisible by it.
pub const DEFLATE_REL_TOL: f64 = 1e-9;
/// Zeros and poles closer than this (relative) cancel.
pub const ROOT_MATCH_REL_TOL: f64 = 1e-7;

/// Errors of rational-function arithmetic.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RationalError {
    /// Division by the zero function.
    #[error("division by the zero rational function")]
    DivisionByZero,
    /// Inverse of a matrix whose determinant is zero.
    #[error("the 2x2 rational matrix is singular (its determinant is identically zero)")]
    SingularMatrix,
    /// A polynomial operation failed.
    #[error(transparent)]
    Poly(#[from] PolyError),
}

/// `gain * prod(s - zeros) / prod(s - poles)`; complex roots in exact conjugate pairs.
/// The zero function has `gain == 0` and no roots.
#[derive(Debug, Clone, PartialEq)]
pub struct Rational {
    gain: f64,
    zeros: Vec<C64>,
    poles: Vec<C64>,
}

/// Floor of the root-matching scale: 1e-3 of the largest root involved.
fn largest_root(a: &[C64], b: &[C64]) -> f64 {
    1e-3 * a.iter().chain(b).map(|z| z.norm()).fold(0.0, f64::max)
}

fn close(a: C64, b: C64, floor: f64) -> bool {
    let d = (a - b).norm();
    d == 0.0 || d <= ROOT_MATCH_REL_TOL * a.norm().max(b.norm()).max(floor)
}

/// Splits two root lists into (common, only-in-a, only-in-b) with the matching rule of the module
/// doc, the floor being 1e-3 of the largest root of either list.
pub fn split_common_roots(a: &[C64], b: &[C64]) -> (Vec<C64>, Vec<C64>, Vec<C64>) {
    match_roots(a, b, largest_root(a, b))
}

/// Splits two root lists into (common, only-in-a, only-in-b), matching real roots with real roots
/// and upper-half roots with upper-half roots (their conjugates follow). Exact equality first,
/// then nearest within tolerance.
fn match_roots(a: &[C64], b: &[C64], floor: f64) -> (Vec<C64>, Vec<C64>, Vec<C64>) {
    let mut b_left: Vec<Option<C64>> = b.iter().copied().map(Some).collect();
    let mut common = Vec::new();
    let mut a_only = Vec::new();
    for pass_exact in [true, false] {
        let pending: Vec<C64> = if pass_exact {
            a.iter().copied().filter(|z| z.im >= 0.0).collect()
        } else {
            std::mem::take(&mut a_only)
        };
        for z in pending {
            let mut best: Option<(usize, f64)> = None;
            for (i, w) in b_left.iter().enumerate() {
                let Some(w) = w else { continue };
                if (w.im == 0.0) != (z.im == 0.0) || w.im < 0.0 {
                    continue;
                }
                let ok = if pass_exact {
                    *w == z
                } else {
                    close(z, *w, floor)
                };
                if ok {
                    let d = (z - w).norm();
                    if best.is_none_or(|(_, bd)| d < bd) {
                        best = Some((i, d));
                    }
                }
            }
            match best {
                Some((i, _)) => {
                    b_left[i] = None;
                    common.push(z);
                }
                None => a_only.push(z),
            }
        }
    }
    let b_only: Vec<C64> = b_left
        .into_iter()
        .flatten()
        .filter(|z| z.im >= 0.0)
        .collect();
    (with_conj(common), with_conj(a_only), with_conj(b_only))
}

/// Real and upper-half roots plus the conjugates of the upper-half ones.
fn with_conj(v: Vec<C64>) -> Vec<C64> {
    let mut out = v.clone();
    out.extend(v.iter().filter(|z| z.im > 0.0).map(|z| z.conj()));
    out
}

fn sort_roots(v: &mut [C64]) {
    v.sort_by(|a, b| {
        a.norm()
            .total_cmp(&b.norm())
            .then(a.re.total_cmp(&b.re))
            .then(b.im.total_cmp(&a.im))
    });
}

impl Rational {
    /// The zero function.
    pub fn zero() -> Rational {
        Rational {
            gain: 0.0,
            zeros: Vec::new(),
            poles: Vec::new(),
        }
    }

    /// The constant `k`.
    pub fn constant(k: f64) -> Rational {
        Rational::from_zpk(k, Vec::new(), Vec::new())
    }

    /// The constant 1.
    pub fn one() -> Rational {
        Rational::constant(1.0)
    }

    /// From gain, zeros and poles (conjugate pairs exact); common roots are cancelled.
    pub fn from_zpk(gain: f64, zeros: Vec<C64>, poles: Vec<C64>) -> Rational {
        if gain == 0.0 {
            return Rational::zero();
        }
        let floor = largest_root(&zeros, &poles);
        let (_, mut zeros, mut poles) = match_roots(&zeros, &poles, floor);
        sort_roots(&mut zeros);
        sort_roots(&mut poles);
        Rational { gain, zeros, poles }
    }

    /// `num / den`, factored and cancelled.
    pub fn from_polys(num: &Poly, den: &Poly) -> Result<Rational, RationalError> {
        if den.is_zero() {
            return Err(RationalError::DivisionByZero);
        }
        if num.is_zero() {
            return Ok(Rational::zero());
        }
        let gain = num.leading() / den.leading();
        Ok(Rational::from_zpk(gain, num.roots()?, den.roots()?))
    }

    /// The gain `k` of `k prod(s - z) / prod(s - p)`.
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// The zeros.
    pub fn zeros(&self) -> &[C64] {
        &self.zeros
    }

    /// The poles.
    pub fn poles(&self) -> &[C64] {
        &self.poles
    }

    /// Whether it is the zero function.
    pub fn is_zero(&self) -> bool {
        self.gain == 0.0
    }

    /// `gain * prod(s - z)`.
    pub fn numerator(&self) -> Poly {
        Poly::from_roots(&self.zeros).scale(self.gain)
    }

    /// `prod(s - p)` (monic).
    pub fn denominator(&self) -> Poly {
        Poly::from_roots(&self.poles)
    }

    /// Number of poles minus number of zeros (negative when improper).
    pub fn relative_degree(&self) -> isize {
        self.poles.len() as isize - self.zeros.len() as isize
    }

    /// Value at complex `s`.
    pub fn eval(&self, s: C64) -> C64 {
        if self.is_zero() {
            return C64::new(0.0, 0.0);
        }
        let mut v = C64::new(self.gain, 0.0);
        for z in &self.zeros {
            v *= s - z;
        }
        for p in &self.poles {
            v /= s - p;
        }
        v
    }

    /// The function times `k`.
    pub fn scale(&self, k: f64) -> Rational {
        if k == 0.0 || self.is_zero() {
            return Rational::zero();
        }
        Rational {
            gain: self.gain * k,
            ..self.clone()
        }
    }

    /// The function times -1.
    pub fn neg(&self) -> Rational {
        self.scale(-1.0)
    }

    /// Product.
    pub fn mul(&self, o: &Rational) -> Rational {
        if self.is_zero() || o.is_zero() {
            return Rational::zero();
        }
        let mut zeros = self.zeros.clone();
        zeros.extend_from_slice(&o.zeros);
        let mut poles = self.poles.clone();
        poles.extend_from_slice(&o.poles);
        Rational::from_zpk(self.gain * o.gain, zeros, poles)
    }

    /// `1 / self`; an error for the zero function.
    pub fn inv(&self) -> Result<Rational, RationalError> {
        if self.is_zero() {
            return Err(RationalError::DivisionByZero);
        }
        Ok(Rational::from_zpk(
            1.0 / self.gain,
            self.poles.clone(),
            self.zeros.clone(),
        ))
    }

    /// `self / o`; an error when `o` is zero.
    pub fn div(&self, o: &Rational) -> Result<Rational, RationalError> {
        Ok(self.mul(&o.inv()?))
    }

    /// Sum over the least common denominator, with exact deflation of common factors.
    pub fn add(&self, o: &Rational) -> Result<Rational, RationalError> {
        if self.is_zero() {
            return Ok(o.clone());
        }
        if o.is_zero() {
            return Ok(self.clone());
        }
        let floor = largest_root(&self.poles, &o.poles);
        let (common, a_only, b_only) = match_roots(&self.poles, &o.poles, floor);
        let mut za = self.zeros.clone();
        za.extend_from_slice(&b_only);
        let mut zb = o.zeros.clone();
        zb.extend_from_slice(&a_only);
        let na = Poly::from_roots(&za).scale(self.gain);
        let nb = Poly::from_roots(&zb).scale(o.gain);
        let mut num = na.add(&nb);
        if num.is_zero() {
            return Ok(Rational::zero());
        }
        let mut lcd: Vec<C64> = common;
        lcd.extend(a_only);
        lcd.extend(b_only);
        // divide out the common-denominator roots at which the numerator vanishes
        let mut kept = Vec::with_capacity(lcd.len());
        for r in lcd.iter().copied().filter(|z| z.im >= 0.0) {
            let order = if r.im > 0.0 { 2 } else { 1 };
            if num.degree().unwrap_or(0) >= order && num.relative_residual(r) <= DEFLATE_REL_TOL {
                num = if r == C64::new(0.0, 0.0) {
                    Poly::new(num.coeffs()[1..].to_vec())
                } else {
                    num.deflate(r)
                };
            } else {
                kept.push(r);
            }
        }
        let poles = with_conj(kept);
        let gain = num.leading();
        Ok(Rational::from_zpk(gain, num.roots()?, poles))
    }

    /// Difference.
    pub fn sub(&self, o: &Rational) -> Result<Rational, RationalError> {
        self.add(&o.neg())
    }

    /// Largest `|f(j w)|` over the frequencies given (non-finite values are skipped).
    pub fn peak_magnitude(&self, freqs_rad_s: &[f64]) -> f64 {
        freqs_rad_s
            .iter()
            .map(|&w| self.eval(C64::new(0.0, w)).norm())
            .filter(|m| m.is_finite())
            .fold(0.0, f64::max)
    }
}

/// Log-spaced frequencies used to judge the relative size of matrix entries (1e-2 .. 1e5 rad/s,
/// the band of every design of the paper).
pub fn scale_grid_rad_s() -> Vec<f64> {
    (0..=56)
        .map(|i| 10f64.powf(-2.0 + i as f64 / 8.0))
        .collect()
}

/// An entry whose peak magnitude over [`scale_grid_rad_s`] is below this fraction of the largest
/// entry's peak is rounding noise (for example `cos(pi/2) = 6e-17` in a rotated plant).
pub const ENTRY_ZERO_REL_TOL: f64 = 1e-12;

/// A 2x2 matrix of rational functions, `e[row][col]`.
#[derive(Debug, Clone, PartialEq)]
pub struct RMat2 {
    /// The entries, `e[row][col]`.
    pub e: [[Rational; 2]; 2],
}

impl RMat2 {
    /// The matrix of entries `e[row][col]`.
    pub fn new(e: [[Rational; 2]; 2]) -> RMat2 {
        RMat2 { e }
    }

    /// The identity.
    pub fn identity() -> RMat2 {
        RMat2::diag(Rational::one(), Rational::one())
    }

    /// `diag(a, b)`.
    pub fn diag(a: Rational, b: Rational) -> RMat2 {
        RMat2 {
            e: [[a, Rational::zero()], [Rational::zero(), b]],
        }
    }

    /// The entry at `row`, `col`.
    pub fn get(&self, row: usize, col: usize) -> &Rational {
        &self.e[row][col]
    }

    /// Matrix product.
    pub fn mul(&self, o: &RMat2) -> Result<RMat2, RationalError> {
        let mut e: [[Rational; 2]; 2] = Default::default();
        for (i, row) in e.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = self.e[i][0]
                    .mul(&o.e[0][j])
                    .add(&self.e[i][1].mul(&o.e[1][j]))?;
            }
        }
        Ok(RMat2 { e }.pruned())
    }

    /// Sum.
    pub fn add(&self, o: &RMat2) -> Result<RMat2, RationalError> {
        let mut e: [[Rational; 2]; 2] = Default::default();
        for (i, row) in e.iter_mut().enumerate() {
            for (j, x) in row.iter_mut().enumerate() {
                *x = self.e[i][j].add(&o.e[i][j])?;
            }
        }
        Ok(RMat2 { e }.pruned())
    }

    /// Difference.
    pub fn sub(&self, o: &RMat2) -> Result<RMat2, RationalError> {
        self.add(&o.scale(-1.0))
    }

    /// Every entry times `k`.
    pub fn scale(&self, k: f64) -> RMat2 {
        let mut out = self.clone();
        for row in out.e.iter_mut() {
            for x in row.iter_mut() {
                *x = x.scale(k);
            }
        }
        out
    }

    /// Determinant.
    pub fn det(&self) -> Result<Rational, RationalError> {
        self.e[0][0]
            .mul(&self.e[1][1])
            .sub(&self.e[0][1].mul(&self.e[1][0]))
    }

    /// Inverse by adjugate over determinant.
    pub fn inv(&self) -> Result<RMat2, RationalError> {
        let det = self.det()?;
        if det.is_zero() {
            return Err(RationalError::SingularMatrix);
        }
        let inv_det = det.inv()?;
        let e = [
            [self.e[1][1].mul(&inv_det), self.e[0][1].neg().mul(&inv_det)],
            [self.e[1][0].neg().mul(&inv_det), self.e[0][0].mul(&inv_det)],
        ];
        Ok(RMat2 { e }.pruned())
    }

    /// Every entry's value at complex `s`.
    pub fn eval(&self, s: C64) -> [[C64; 2]; 2] {
        let f = |i: usize, j: usize| self.e[i][j].eval(s);
        [[f(0, 0), f(0, 1)], [f(1, 0), f(1, 1)]]
    }

    /// Peak magnitude of every entry over [`scale_grid_rad_s`].
    pub fn entry_peaks(&self) -> [[f64; 2]; 2] {
        let grid = scale_grid_rad_s();
        let f = |i: usize, j: usize| self.e[i][j].peak_magnitude(&grid);
        [[f(0, 0), f(0, 1)], [f(1, 0), f(1, 1)]]
    }

    /// Whether entry (row, col) is zero or negligible (see [`ENTRY_ZERO_REL_TOL`]).
    pub fn is_negligible(&self, row: usize, col: usize) -> bool {
        if self.e[row][col].is_zero() {
            return true;
        }
        let peaks = self.entry_peaks();
        let max = peaks.iter().flatten().copied().fold(0.0, f64::max);
        peaks[row][col] <= ENTRY_ZERO_REL_TOL * max
    }

    /// Replaces negligible entries by exact zeros.
    pub fn pruned(mut self) -> RMat2 {
        let peaks = self.entry_peaks();
        let max = peaks.iter().flatten().copied().fold(0.0, f64::max);
        for (row, prow) in self.e.iter_mut().zip(peaks) {
            for (x, p) in row.iter_mut().zip(prow) {
                if p <= ENTRY_ZERO_REL_TOL * max {
                    *x = Rational::zero();
                }
            }
        }
        self
    }
}

/// `x` with 5 significant digits, in exponent form outside 1e-3 .. 1e5.
pub fn fmt_sig(x: f64) -> String {
    let x = if x == 0.0 { 0.0 } else { x }; // no "-0"
    let a = x.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{x:.4e}")
    } else {
        let digits = if a == 0.0 {
            0
        } else {
            (4 - a.log10().floor() as i32).max(0) as usize
        };
        let t = format!("{x:.digits$}");
        if t.contains('.') {
            t.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            t
        }
    }
}

/// `s`, `(s + 6.8966)`, `(s^2 + 2440.6 s + 2.1051e6)`, with `^k` for repeated factors.
fn fmt_factors(roots: &[C64]) -> Vec<String> {
    let mut factors: Vec<String> = Vec::new();
    for z in roots.iter().filter(|z| z.im >= 0.0) {
        let f = if *z == C64::new(0.0, 0.0) {
            "s".to_string()
        } else if z.im == 0.0 {
            if z.re < 0.0 {
                format!("(s + {})", fmt_sig(-z.re))
            } else {
                format!("(s - {})", fmt_sig(z.re))
            }
        } else {
            let b = -2.0 * z.re;
            let sign = if b < 0.0 { "-" } else { "+" };
            format!(
                "(s^2 {sign} {} s + {})",
                fmt_sig(b.abs()),
                fmt_sig(z.norm_sqr())
            )
        };
        factors.push(f);
    }
    let mut out = Vec::new();
    let mut i = 0;
    while i < factors.len() {
        let mut k = 1;
        while i + k < factors.len() && factors[i + k] == factors[i] {
            k += 1;
        }
        if k > 1 {
            out.push(format!("{}^{k}", factors[i]));
        } else {
            out.push(factors[i].clone());
        }
        i += k;
    }
    out
}

impl std::fmt::Display for Rational {
    /// Factored form, e.g. `1.4483e8 s (s + 166.67) / ((s + 6.8966) (s^2 + 2440.6 s + 2.1051e6))`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.is_zero() {
            return write!(f, "0");
        }
        let num = fmt_factors(&self.zeros);
        let den = fmt_factors(&self.poles);
        write!(f, "{}", fmt_sig(self.gain))?;
        if !num.is_empty() {
            write!(f, " {}", num.concat())?;
        }
        match den.len() {
            0 => Ok(()),
            1 => write!(f, " / {}", den[0]),
            _ => write!(f, " / ({})", den.concat()),
        }
    }
}

impl Default for Rational {
    fn default() -> Self {
        Rational::zero()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn re(x: f64) -> C64 {
        C64::new(x, 0.0)
    }

    #[test]
    fn products_cancel_and_sums_deflate_repeated_common_factors() {
        // a = 1/(s+350)^3, b = s/(s+350)^3 (s+25)  ->  a + b = (2 s + 25)/((s+350)^3 (s+25))
        let a = Rational::from_zpk(1.0, vec![], vec![re(-350.0); 3]);
        let mut pb = vec![re(-350.0); 3];
        pb.push(re(-25.0));
        let b = Rational::from_zpk(1.0, vec![re(0.0)], pb);
        let s = a.add(&b).unwrap();
        assert_eq!(s.poles().len(), 4);
        assert_eq!(s.zeros().len(), 1);
        assert!((s.zeros()[0].re + 12.5).abs() < 1e-12);
        assert!((s.gain() - 2.0).abs() < 1e-14);
        // (s+350)^3 a - 1 == 0 exactly
        let c = a
            .mul(&Rational::from_zpk(1.0, vec![re(-350.0); 3], vec![]))
            .sub(&Rational::one())
            .unwrap();
        assert!(c.is_zero(), "{c:?}");
        // (1 - 1/(s+1)) = s/(s+1): exact zero root at 0
        let d = Rational::one()
            .sub(&Rational::from_zpk(1.0, vec![], vec![re(-1.0)]))
            .unwrap();
        assert_eq!(d.zeros(), &[re(0.0)]);
    }

    #[test]
    fn common_factor_between_sum_and_lcd_is_removed() {
        // 1/((s+1)(s+2)) + 1/((s+1)(s+3)) = (2s+5)/((s+1)(s+2)(s+3))
        // and (s+2)/((s+1)(s+3)) - 1/(s+3) = 1/((s+1)(s+3)) ... (s+2 - s - 1) = 1
        let f = Rational::from_zpk(1.0, vec![re(-2.0)], vec![re(-1.0), re(-3.0)]);
        let g = Rational::from_zpk(1.0, vec![], vec![re(-3.0)]);
        let h = f.sub(&g).unwrap();
        assert_eq!(h.zeros().len(), 0);
        assert_eq!(h.poles().len(), 2);
        let s = C64::new(0.3, 1.7);
        let expected = C64::new(1.0, 0.0) / ((s + 1.0) * (s + 3.0));
        assert!((h.eval(s) - expected).norm() < 1e-14);
    }

    #[test]
    fn matrix_inverse_times_matrix_is_identity() {
        let c = (120f64).to_radians().cos();
        let sn = (120f64).to_radians().sin();
        let g1 = Rational::from_zpk(5.179, vec![re(-6.897)], vec![re(0.0), re(0.0)]);
        let g2 = Rational::from_zpk(1.0, vec![], vec![re(0.0), re(0.0)]);
        let m = RMat2::new([[g1.scale(c), g2.scale(sn)], [g1.scale(-sn), g2.scale(c)]]);
        let id = m.mul(&m.inv().unwrap()).unwrap();
        for i in 0..2 {
            for j in 0..2 {
                let x = id.get(i, j);
                if i == j {
                    assert!(x.zeros().is_empty() && x.poles().is_empty(), "{x:?}");
                    assert!((x.gain() - 1.0).abs() < 1e-14);
                } else {
                    assert!(x.is_zero(), "{x:?}");
                }
            }
        }
        let sing = RMat2::new([[g1.clone(), g1.clone()], [g1.clone(), g1]]);
        assert_eq!(sing.inv(), Err(RationalError::SingularMatrix));
    }

    #[test]
    fn display_is_factored() {
        let g = Rational::from_zpk(
            1.4483e8,
            vec![re(0.0), re(-166.67)],
            vec![
                re(-6.897),
                C64::new(-1220.3, 784.8),
                C64::new(-1220.3, -784.8),
            ],
        );
        assert_eq!(
            g.to_string(),
            "1.4483e8 s(s + 166.67) / ((s + 6.897)(s^2 + 2440.6 s + 2.1050e6))"
        );
        let h = Rational::from_zpk(1.0, vec![], vec![re(0.0), re(0.0)]);
        assert_eq!(h.to_string(), "1 / s^2");
        assert_eq!(fmt_sig(-0.0), "0");
        assert_eq!(fmt_sig(0.19310), "0.1931");
    }

    #[test]
    fn complex_pairs_survive_arithmetic_symmetrically() {
        let p = vec![C64::new(-1.0, 2.0), C64::new(-1.0, -2.0)];
        let f = Rational::from_zpk(3.0, vec![], p.clone());
        let g = Rational::from_zpk(1.0, vec![re(-4.0)], vec![re(-5.0)]);
        let h = f.add(&g).unwrap().mul(&f.inv().unwrap());
        let s = C64::new(0.2, 3.0);
        let expected = (f.eval(s) + g.eval(s)) / f.eval(s);
        assert!((h.eval(s) - expected).norm() < 1e-12 * expected.norm());
        for z in h.zeros().iter().chain(h.poles()) {
            assert!(h.zeros().contains(&z.conj()) || h.poles().contains(&z.conj()));
        }
    }
}
