//! Real polynomials for the Youla design: arithmetic, evaluation, deflation and roots.
//!
//! Coefficients are stored in ascending order (`c[0] + c[1] s + ...`), with no trailing zeros, so
//! the zero polynomial is the empty vector. The design's coefficients span about 1e-3 .. 1e12,
//! so two numerical choices matter and are documented here:
//!
//! * **Cancellation in sums.** When a sum produces a coefficient whose size is below
//!   [`CANCEL_REL_TOL`] times the sum of the magnitudes of its terms, that coefficient is taken as
//!   exactly zero: at that level it is indistinguishable from rounding (the inputs themselves,
//!   such as `cos 120 deg`, are only known to 1e-16). This is what makes `1 - M_T(s)` have an
//!   *exact* root at `s = 0` and lets the double root of `det S_y` at the origin be exact,
//!   instead of a cluster of ill-conditioned tiny roots.
//! * **Roots.** Exact zero roots are factored out first (trailing zero coefficients). The rest are
//!   eigenvalues of the companion matrix of the polynomial in a normalised variable
//!   `s = sigma t` (`sigma = |c0/cn|^(1/n)`, so the normalised coefficients are O(1) at both
//!   ends), balanced by diagonal similarity, computed with nalgebra's real Schur decomposition;
//!   each root is then polished by Newton steps on the unscaled polynomial (kept only if they
//!   reduce the residual), and conjugate pairs are made exactly symmetric.
//! * **Deflation** by a known root uses composite (forward/backward) synthetic division, which is
//!   stable whatever the root's size relative to the others (Peters and Wilkinson).

use nalgebra::{Complex, DMatrix};

/// Complex number type used for roots and frequency responses.
pub type C64 = Complex<f64>;

/// A coefficient that cancels to below this fraction of the summed magnitudes is an exact zero.
pub const CANCEL_REL_TOL: f64 = 1e-12;

/// Errors of polynomial operations.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PolyError {
    /// Roots of the zero polynomial were asked for.
    #[error("the zero polynomial has no roots")]
    ZeroPolynomial,
    /// A coefficient that is not finite.
    #[error("polynomial coefficient {index} is not finite ({value})")]
    NonFinite {
        /// Its index (ascending powers).
        index: usize,
        /// Its value.
        value: f64,
    },
    #[error(
        "the eigenvalue iteration for the roots of a degree-{degree} polynomial did not converge"
    )]
    /// The root finder did not converge.
    RootsDidNotConverge {
        /// The polynomial's degree.
        degree: usize,
    },
}

/// A real polynomial, coefficients ascending.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Poly {
    c: Vec<f64>,
}

fn trim(mut c: Vec<f64>) -> Vec<f64> {
    while c.last() == Some(&0.0) {
        c.pop();
    }
    c
}

/// Sum with cancellation snapping (see the module doc).
#[inline]
fn snapped_sum(a: f64, b: f64) -> f64 {
    let s = a + b;
    if s.abs() <= CANCEL_REL_TOL * (a.abs() + b.abs()) {
        0.0
    } else {
        s
    }
}

/// `sum_k terms[k]` with cancellation snapping relative to `sum_k |terms[k]|`.
pub fn snapped_dot(a: &[f64], b: &[f64]) -> f64 {
    let mut s = 0.0;
    let mut m = 0.0;
    for (x, y) in a.iter().zip(b) {
        let t = x * y;
        s += t;
        m += t.abs();
    }
    if s.abs() <= CANCEL_REL_TOL * m {
        0.0
    } else {
        s
    }
}

impl Poly {
    /// From ascending coefficients (trailing zeros are dropped).
    pub fn new(coeffs_ascending: Vec<f64>) -> Poly {
        Poly {
            c: trim(coeffs_ascending),
        }
    }

    /// The zero polynomial.
    pub fn zero() -> Poly {
        Poly { c: Vec::new() }
    }

    /// The constant `k`.
    pub fn constant(k: f64) -> Poly {
        Poly::new(vec![k])
    }

    /// The constant 1.
    pub fn one() -> Poly {
        Poly::constant(1.0)
    }

    /// The monic polynomial with the given roots. Complex roots must come in exact conjugate
    /// pairs (as [`Poly::roots`] returns them); each pair contributes `s^2 - 2 Re(z) s + |z|^2`.
    pub fn from_roots(roots: &[C64]) -> Poly {
        let mut p = Poly::one();
        let upper = roots.iter().filter(|z| z.im > 0.0).count();
        let lower = roots.iter().filter(|z| z.im < 0.0).count();
        debug_assert_eq!(upper, lower, "roots are not conjugate-symmetric: {roots:?}");
        for z in roots {
            if z.im == 0.0 {
                p = p.mul(&Poly::new(vec![-z.re, 1.0]));
            } else if z.im > 0.0 {
                p = p.mul(&Poly::new(vec![z.norm_sqr(), -2.0 * z.re, 1.0]));
            }
        }
        p
    }

    /// Ascending coefficients.
    pub fn coeffs(&self) -> &[f64] {
        &self.c
    }

    /// Whether it is the zero polynomial.
    pub fn is_zero(&self) -> bool {
        self.c.is_empty()
    }

    /// Degree, `None` for the zero polynomial.
    pub fn degree(&self) -> Option<usize> {
        self.c.len().checked_sub(1)
    }

    /// Leading coefficient (0 for the zero polynomial).
    pub fn leading(&self) -> f64 {
        self.c.last().copied().unwrap_or(0.0)
    }

    /// Number of exact zero roots (trailing zero coefficients at the low end).
    pub fn zero_root_count(&self) -> usize {
        self.c.iter().take_while(|&&x| x == 0.0).count()
    }

    /// An error naming the first coefficient that is not finite.
    pub fn check_finite(&self) -> Result<(), PolyError> {
        match self.c.iter().position(|x| !x.is_finite()) {
            Some(index) => Err(PolyError::NonFinite {
                index,
                value: self.c[index],
            }),
            None => Ok(()),
        }
    }

    /// Sum, with cancellation snapping (see the module doc).
    pub fn add(&self, o: &Poly) -> Poly {
        let n = self.c.len().max(o.c.len());
        let get = |v: &[f64], i: usize| v.get(i).copied().unwrap_or(0.0);
        Poly::new(
            (0..n)
                .map(|i| snapped_sum(get(&self.c, i), get(&o.c, i)))
                .collect(),
        )
    }

    /// Difference.
    pub fn sub(&self, o: &Poly) -> Poly {
        self.add(&o.scale(-1.0))
    }

    /// Every coefficient times `k`.
    pub fn scale(&self, k: f64) -> Poly {
        Poly::new(self.c.iter().map(|x| x * k).collect())
    }

    /// Product.
    pub fn mul(&self, o: &Poly) -> Poly {
        if self.is_zero() || o.is_zero() {
            return Poly::zero();
        }
        let mut r = vec![0.0; self.c.len() + o.c.len() - 1];
        for (i, a) in self.c.iter().enumerate() {
            for (j, b) in o.c.iter().enumerate() {
                r[i + j] += a * b;
            }
        }
        Poly::new(r)
    }

    /// Monic version (leading coefficient 1); the zero polynomial stays zero.
    pub fn monic(&self) -> Poly {
        match self.c.last() {
            Some(&l) => self.scale(1.0 / l),
            None => Poly::zero(),
        }
    }

    /// Derivative.
    pub fn derivative(&self) -> Poly {
        Poly::new(
            self.c
                .iter()
                .enumerate()
                .skip(1)
                .map(|(i, x)| x * i as f64)
                .collect(),
        )
    }

    /// Value at complex `s` (Horner).
    pub fn eval(&self, s: C64) -> C64 {
        self.c
            .iter()
            .rev()
            .fold(C64::new(0.0, 0.0), |acc, &x| acc * s + x)
    }

    /// Value at real `s` (Horner).
    pub fn eval_real(&self, s: f64) -> f64 {
        self.c.iter().rev().fold(0.0, |acc, &x| acc * s + x)
    }

    /// `|p(z)| / sum_i |c_i| |z|^i`: 0 at an exact root, about machine epsilon at a computed one,
    /// O(1) far from every root.
    pub fn relative_residual(&self, z: C64) -> f64 {
        let r = z.norm();
        let scale = self
            .c
            .iter()
            .rev()
            .fold(0.0, |acc: f64, &x| acc * r + x.abs());
        if scale == 0.0 {
            return 0.0;
        }
        self.eval(z).norm() / scale
    }

    /// Divides by `(s - z)` (and by `(s - conj z)` too when `z` is complex, so the quotient stays
    /// real), discarding the remainder. Composite deflation: coefficients above the index of the
    /// largest term `|c_k| |z|^k` come from forward division, those below from backward division.
    pub fn deflate(&self, z: C64) -> Poly {
        if self.c.len() <= 1 {
            return Poly::zero();
        }
        let c: Vec<C64> = self.c.iter().map(|&x| C64::new(x, 0.0)).collect();
        let q = deflate_complex(&c, z);
        let q = if z.im != 0.0 {
            deflate_complex(&q, z.conj())
        } else {
            q
        };
        Poly::new(q.iter().map(|x| x.re).collect())
    }

    /// All roots, conjugate pairs exactly symmetric, exact zeros first.
    pub fn roots(&self) -> Result<Vec<C64>, PolyError> {
        if self.is_zero() {
            return Err(PolyError::ZeroPolynomial);
        }
        self.check_finite()?;
        let k = self.zero_root_count();
        let mut roots = vec![C64::new(0.0, 0.0); k];
        let p = Poly::new(self.c[k..].to_vec());
        let n = p.c.len() - 1;
        match n {
            0 => {}
            1 => roots.push(C64::new(-p.c[0] / p.c[1], 0.0)),
            2 => roots.extend(quadratic_roots(p.c[2], p.c[1], p.c[0])),
            _ => roots.extend(companion_roots(&p)?),
        }
        Ok(roots)
    }
}

fn deflate_complex(c: &[C64], z: C64) -> Vec<C64> {
    let n = c.len() - 1; // degree; the quotient has n coefficients q[0..n]
    if z == C64::new(0.0, 0.0) {
        return c[1..].to_vec();
    }
    let r = z.norm();
    // split index j: the largest term |c_k| r^k; c[j] is the coefficient left unused (it absorbs
    // the remainder), forward division fills q[j..n], backward division fills q[0..j].
    let mut j = 0;
    let mut best = -1.0;
    let mut rk = 1.0;
    for (k, x) in c.iter().enumerate() {
        let t = x.norm() * rk;
        if t > best {
            best = t;
            j = k;
        }
        rk *= r;
    }
    let j = j.min(n);
    let mut q = vec![C64::new(0.0, 0.0); n];
    if j < n {
        q[n - 1] = c[n];
        for k in (j + 1..n).rev() {
            q[k - 1] = c[k] + z * q[k];
        }
    }
    if j > 0 {
        q[0] = -c[0] / z;
        for k in 1..j {
            q[k] = (q[k - 1] - c[k]) / z;
        }
    }
    q
}

fn quadratic_roots(a: f64, b: f64, c: f64) -> [C64; 2] {
    let disc = b * b - 4.0 * a * c;
    if disc >= 0.0 {
        let sq = disc.sqrt();
        let q = -0.5 * (b + b.signum() * sq);
        if q == 0.0 {
            return [C64::new(0.0, 0.0), C64::new(0.0, 0.0)];
        }
        let r1 = q / a;
        let r2 = c / q;
        [C64::new(r1, 0.0), C64::new(r2, 0.0)]
    } else {
        let re = -b / (2.0 * a);
        let im = (-disc).sqrt() / (2.0 * a.abs());
        [C64::new(re, im), C64::new(re, -im)]
    }
}

/// Diagonal-similarity balancing (Parlett-Reinsch, powers of two) of a square matrix.
fn balance(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    let radix = 2.0_f64;
    let mut done = false;
    let mut iterations = 0;
    while !done && iterations < 100 {
        done = true;
        iterations += 1;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut cc = c;
            let mut rr = r;
            while cc < rr / radix {
                f *= radix;
                cc *= radix;
                rr /= radix;
            }
            while cc > rr * radix {
                f /= radix;
                cc /= radix;
                rr *= radix;
            }
            if (cc + rr) < 0.95 * s {
                done = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
    }
}

fn companion_roots(p: &Poly) -> Result<Vec<C64>, PolyError> {
    let n = p.c.len() - 1;
    let cn = p.c[n];
    let sigma = (p.c[0] / cn).abs().powf(1.0 / n as f64);
    let sigma = if sigma.is_finite() && sigma > 0.0 {
        sigma
    } else {
        1.0
    };
    // normalised monic coefficients d_i = c_i sigma^i / (c_n sigma^n)
    let mut sp = 1.0;
    let mut d: Vec<f64> =
        p.c.iter()
            .map(|&x| {
                let v = x * sp;
                sp *= sigma;
                v
            })
            .collect();
    let lead = d[n];
    for x in d.iter_mut() {
        *x /= lead;
    }
    let mut m = DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        m[(0, i)] = -d[n - 1 - i];
    }
    for i in 1..n {
        m[(i, i - 1)] = 1.0;
    }
    balance(&mut m);
    let schur = nalgebra::linalg::Schur::try_new(m, f64::EPSILON, 100 * n.max(10))
        .ok_or(PolyError::RootsDidNotConverge { degree: n })?;
    let ev = schur.complex_eigenvalues();
    let dp = p.derivative();
    let polish = |z0: C64| -> C64 {
        let mut z = z0;
        let mut res = p.eval(z).norm();
        for _ in 0..4 {
            let dv = dp.eval(z);
            if dv.norm() == 0.0 || res == 0.0 {
                break;
            }
            let zn = z - p.eval(z) / dv;
            let rn = p.eval(zn).norm();
            if rn.is_finite() && rn < res {
                z = zn;
                res = rn;
            } else {
                break;
            }
        }
        z
    };
    let mut out = Vec::with_capacity(n);
    let mut uppers = Vec::new();
    for e in ev.iter() {
        let z = e * sigma;
        if z.im == 0.0 {
            out.push(C64::new(polish(C64::new(z.re, 0.0)).re, 0.0));
        } else if z.im > 0.0 {
            uppers.push(polish(z));
        }
    }
    for z in uppers {
        if z.im == 0.0 {
            // polishing landed on the axis: keep it a pair of (equal) real roots
            out.push(z);
            out.push(z);
        } else {
            let z = C64::new(z.re, z.im.abs());
            out.push(z);
            out.push(z.conj());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sorted_re(mut v: Vec<C64>) -> Vec<C64> {
        v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        v
    }

    #[test]
    fn arithmetic_and_evaluation() {
        let p = Poly::new(vec![1.0, 2.0, 3.0]); // 1 + 2s + 3s^2
        let q = Poly::new(vec![-1.0, 1.0]); // s - 1
        assert_eq!(p.mul(&q).coeffs(), &[-1.0, -1.0, -1.0, 3.0]);
        assert_eq!(p.add(&q).coeffs(), &[0.0, 3.0, 3.0]);
        assert_eq!(p.derivative().coeffs(), &[2.0, 6.0]);
        assert_eq!(p.eval_real(2.0), 17.0);
        assert_eq!(p.sub(&p), Poly::zero());
        assert_eq!(p.monic().leading(), 1.0);
        let z = p.eval(C64::new(0.0, 1.0));
        assert_eq!(z, C64::new(-2.0, 2.0));
    }

    #[test]
    fn cancellation_in_a_sum_gives_an_exact_root_at_zero() {
        // (s + 500)^3 (0.001 s + 1) - (3 500^2 s + 500^3): constant term cancels exactly
        let mut d = Poly::from_roots(&[C64::new(-500.0, 0.0); 3]);
        d = d.mul(&Poly::new(vec![1.0, 0.001]));
        let n = Poly::new(vec![500.0_f64.powi(3), 3.0 * 500.0_f64.powi(2)]);
        let s = d.sub(&n);
        assert_eq!(s.zero_root_count(), 1);
        let r = s.roots().unwrap();
        assert_eq!(r[0], C64::new(0.0, 0.0));
    }

    #[test]
    fn roots_of_widely_scaled_polynomials_are_accurate() {
        // the observer-1 lateral denominator: (s + 6.897)(s + 59.38)(s^2 + 2440.6 s + 2.105e6)
        // and a longitudinal one with a triple pole at -1000.
        let expected = vec![
            C64::new(-6.897, 0.0),
            C64::new(-59.38, 0.0),
            C64::new(-1220.3, 784.8),
            C64::new(-1220.3, -784.8),
            C64::new(-0.2923, 0.0),
            C64::new(-997.1, 0.0),
        ];
        let p = Poly::from_roots(&expected).scale(1e-3);
        let r = p.roots().unwrap();
        assert_eq!(r.len(), expected.len());
        for e in &expected {
            let best = r
                .iter()
                .map(|z| (z - e).norm())
                .fold(f64::INFINITY, f64::min);
            assert!(best <= 1e-9 * e.norm(), "root {e} missed by {best}");
        }
        let conj_ok = r.iter().all(|z| r.iter().any(|w| *w == z.conj()));
        assert!(conj_ok, "roots not conjugate-symmetric: {r:?}");
    }

    #[test]
    fn quadratic_and_linear_roots() {
        let r = sorted_re(Poly::new(vec![2.0, -3.0, 1.0]).roots().unwrap());
        assert_eq!(r, vec![C64::new(1.0, 0.0), C64::new(2.0, 0.0)]);
        let r = Poly::new(vec![1.0, 0.0, 1.0]).roots().unwrap();
        assert!(r.contains(&C64::new(0.0, 1.0)) && r.contains(&C64::new(0.0, -1.0)));
        assert_eq!(Poly::zero().roots(), Err(PolyError::ZeroPolynomial));
        assert!(Poly::new(vec![1.0, f64::NAN]).roots().is_err());
    }

    #[test]
    fn deflation_by_large_and_small_roots_is_exact_for_exact_factors() {
        let roots = [
            C64::new(-0.3, 0.0),
            C64::new(-25.0, 0.0),
            C64::new(-1000.0, 0.0),
            C64::new(-1000.0, 0.0),
            C64::new(-60.0, 40.0),
            C64::new(-60.0, -40.0),
        ];
        let p = Poly::from_roots(&roots).scale(3.0e7);
        let q = p
            .deflate(C64::new(-1000.0, 0.0))
            .deflate(C64::new(-60.0, 40.0));
        let expected = Poly::from_roots(&[roots[0], roots[1], roots[2]]).scale(3.0e7);
        for (a, b) in q.coeffs().iter().zip(expected.coeffs()) {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{a} vs {b}");
        }
        assert!(p.relative_residual(C64::new(-1000.0, 0.0)) < 1e-14);
        assert!(p.relative_residual(C64::new(-24.9, 0.0)) > 1e-6);
    }
}
