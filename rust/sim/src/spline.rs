//! Periodic C² cubic splines on non-uniform knots.

/// `y(s)` for `s` in `[0, period)`, extended periodically; `knots[0] = 0`, strictly increasing.
#[derive(Clone, Debug)]
pub struct PeriodicSpline {
    knots: Vec<f64>,
    period: f64,
    y: Vec<f64>,
    /// Second derivatives at the knots.
    m: Vec<f64>,
}

impl PeriodicSpline {
    /// Interpolates `y[i]` at `knots[i]`; the value at `period` repeats `y[0]`.
    pub fn new(knots: &[f64], period: f64, y: &[f64]) -> Self {
        let n = knots.len();
        assert!(n >= 3 && y.len() == n, "spline needs >= 3 knots");
        let h: Vec<f64> = (0..n)
            .map(|i| if i + 1 < n { knots[i + 1] - knots[i] } else { period - knots[i] })
            .collect();
        let slope = |i: usize| (y[(i + 1) % n] - y[i]) / h[i];
        // Cyclic tridiagonal system  h[i-1] M[i-1] + 2 (h[i-1] + h[i]) M[i] + h[i] M[i+1] = rhs[i].
        let sub: Vec<f64> = (0..n).map(|i| h[(i + n - 1) % n]).collect();
        let diag: Vec<f64> = (0..n).map(|i| 2.0 * (h[(i + n - 1) % n] + h[i])).collect();
        let sup: Vec<f64> = h.clone();
        let rhs: Vec<f64> = (0..n).map(|i| 6.0 * (slope(i) - slope((i + n - 1) % n))).collect();
        let m = solve_cyclic_tridiagonal(&sub, &diag, &sup, &rhs);
        PeriodicSpline { knots: knots.to_vec(), period, y: y.to_vec(), m }
    }

    pub fn period(&self) -> f64 {
        self.period
    }

    /// Index of the segment holding `s` (already wrapped into `[0, period)`).
    #[inline]
    pub fn segment(&self, s: f64) -> usize {
        match self.knots.binary_search_by(|k| k.partial_cmp(&s).unwrap_or(std::cmp::Ordering::Less)) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        }
        .min(self.knots.len() - 1)
    }

    /// Value and first two derivatives at `s` inside segment `i`.
    #[inline]
    pub fn eval_in(&self, i: usize, s: f64) -> (f64, f64, f64) {
        let n = self.knots.len();
        let j = (i + 1) % n;
        let h = if i + 1 < n { self.knots[i + 1] - self.knots[i] } else { self.period - self.knots[i] };
        let t = s - self.knots[i];
        let (mi, mj) = (self.m[i], self.m[j]);
        let b = (self.y[j] - self.y[i]) / h - h * (2.0 * mi + mj) / 6.0;
        let c3 = (mj - mi) / (6.0 * h);
        let v = self.y[i] + t * (b + t * (0.5 * mi + t * c3));
        let d1 = b + t * (mi + 3.0 * c3 * t);
        let d2 = mi + 6.0 * c3 * t;
        (v, d1, d2)
    }
}

/// Wraps `s` into `[0, period)`.
#[inline]
pub fn wrap(s: f64, period: f64) -> f64 {
    let w = s.rem_euclid(period);
    if w >= period {
        0.0
    } else {
        w
    }
}

/// Solves a cyclic tridiagonal system (row i: `sub[i] x[i-1] + diag[i] x[i] + sup[i] x[i+1]`)
/// by the Sherman–Morrison correction of the plain Thomas algorithm: `O(n)`, where nalgebra,
/// which has no banded solver, would take a dense LU's `O(n^3)`.
fn solve_cyclic_tridiagonal(sub: &[f64], diag: &[f64], sup: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let (alpha, beta) = (sup[n - 1], sub[0]); // the two corner entries
    let gamma = -diag[0];
    let mut d = diag.to_vec();
    d[0] -= gamma;
    d[n - 1] -= alpha * beta / gamma;
    let x = thomas(sub, &d, sup, rhs);
    let mut u = vec![0.0; n];
    u[0] = gamma;
    u[n - 1] = alpha;
    let z = thomas(sub, &d, sup, &u);
    let fact = (x[0] + beta * x[n - 1] / gamma) / (1.0 + z[0] + beta * z[n - 1] / gamma);
    x.iter().zip(&z).map(|(xi, zi)| xi - fact * zi).collect()
}

fn thomas(sub: &[f64], diag: &[f64], sup: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    c[0] = sup[0] / diag[0];
    d[0] = rhs[0] / diag[0];
    for i in 1..n {
        let den = diag[i] - sub[i] * c[i - 1];
        c[i] = sup[i] / den;
        d[i] = (rhs[i] - sub[i] * d[i - 1]) / den;
    }
    let mut x = vec![0.0; n];
    x[n - 1] = d[n - 1];
    for i in (0..n - 1).rev() {
        x[i] = d[i] - c[i] * x[i + 1];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reproduces_a_periodic_function_and_is_c2() {
        let period = 2.0 * std::f64::consts::PI;
        let knots: Vec<f64> = (0..40).map(|i| period * (i as f64 + 0.3 * ((i * 7 % 5) as f64) / 5.0) / 40.0).collect();
        let y: Vec<f64> = knots.iter().map(|s| s.sin()).collect();
        let sp = PeriodicSpline::new(&knots, period, &y);
        for k in 0..1000 {
            let s = period * k as f64 / 1000.0;
            let (v, d1, d2) = sp.eval_in(sp.segment(s), s);
            assert!((v - s.sin()).abs() < 1e-4);
            assert!((d1 - s.cos()).abs() < 2e-3);
            assert!((d2 + s.sin()).abs() < 5e-2);
        }
        // Continuity of value, slope and curvature across every knot, including the wrap.
        for i in 0..knots.len() {
            let prev = (i + knots.len() - 1) % knots.len();
            let end = if i == 0 { period } else { knots[i] };
            let left = sp.eval_in(prev, end);
            let right = sp.eval_in(i, knots[i]);
            assert!((left.0 - right.0).abs() < 1e-12);
            assert!((left.1 - right.1).abs() < 1e-12);
            assert!((left.2 - right.2).abs() < 1e-10);
        }
    }
}
