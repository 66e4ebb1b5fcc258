//! The MPCC's reference path (`admpcc.model.ReferencePath`): the centre line sampled on a
//! uniform arc-length grid, cubic Hermite between grid points. Evaluated here because the MPCC
//! and the smoothed problem `P_j` linearise it at every stage of every solve.

use nalgebra::Vector2;
use std::ops::{Add, Mul};

/// The grid: positions `pos`, their first and second derivatives by arc length `d` and `dd`,
/// and the half widths at `theta_k = k * length / n`.
#[derive(Clone, Debug)]
pub struct Reference {
    pos: Vec<Vector2<f64>>,
    d: Vec<Vector2<f64>>,
    dd: Vec<Vector2<f64>>,
    w_left: Vec<f64>,
    w_right: Vec<f64>,
    length: f64,
    ds: f64,
}

/// A grid cell: its end points and the position in it, in [0, 1).
struct Cell(usize, usize, f64);

impl Reference {
    /// Arrays in the order `x, y, dx, dy, ddx, ddy, w_left, w_right`, of one length `n >= 2`.
    pub fn new(arrays: [Vec<f64>; 8], length: f64) -> Result<Self, String> {
        let n = arrays[0].len();
        if n < 2 || arrays.iter().any(|a| a.len() != n) {
            return Err("the reference's arrays must have one length of at least 2".into());
        }
        if !(length > 0.0 && length.is_finite()) || arrays.iter().flatten().any(|v| !v.is_finite()) {
            return Err("the reference's length and arrays must be finite (length > 0)".into());
        }
        let [x, y, dx, dy, ddx, ddy, w_left, w_right] = arrays;
        let points = |x: Vec<f64>, y: Vec<f64>| x.into_iter().zip(y).map(|(x, y)| Vector2::new(x, y)).collect();
        Ok(Reference { pos: points(x, y), d: points(dx, dy), dd: points(ddx, ddy), w_left, w_right, length,
                       ds: length / n as f64 })
    }

    fn cell(&self, theta: f64) -> Cell {
        let n = self.pos.len();
        let s = theta.rem_euclid(self.length) / self.ds;
        let i0 = (s.floor() as usize).min(n - 1);
        Cell(i0, (i0 + 1) % n, s - i0 as f64)
    }

    fn lerp<T: Copy + Mul<f64, Output = T> + Add<Output = T>>(v: &[T], c: &Cell) -> T {
        v[c.0] * (1.0 - c.2) + v[c.1] * c.2
    }

    /// Position and tangent in the cell: cubic Hermite of the values and their slopes.
    fn curve(&self, c: &Cell) -> (Vector2<f64>, Vector2<f64>) {
        let (i0, i1, t) = (c.0, c.1, c.2);
        let (t2, t3) = (t * t, t * t * t);
        let (h00, h10, h01, h11) = (2.0 * t3 - 3.0 * t2 + 1.0, t3 - 2.0 * t2 + t, 3.0 * t2 - 2.0 * t3, t3 - t2);
        let ds = self.ds;
        let hermite = |v: &[Vector2<f64>], d: &[Vector2<f64>]| {
            v[i0] * h00 + d[i0] * (h10 * ds) + v[i1] * h01 + d[i1] * (h11 * ds)
        };
        (hermite(&self.pos, &self.d), hermite(&self.d, &self.dd))
    }

    /// Centre-line point `xc, yc`, unit tangent `cos Phi, sin Phi` and half widths `w_left,
    /// w_right` at `theta`.
    pub fn evaluate(&self, theta: f64) -> [f64; 6] {
        self.at(&self.cell(theta))
    }

    fn at(&self, c: &Cell) -> [f64; 6] {
        let (pos, t) = self.curve(c);
        let tangent = t / t.x.hypot(t.y);
        [pos.x, pos.y, tangent.x, tangent.y, Self::lerp(&self.w_left, c), Self::lerp(&self.w_right, c)]
    }

    /// The MPCC's reference rows at each of `theta` (`admpcc.mpcc.solver`'s parameter map):
    /// `xc, yc, cos Phi, sin Phi, theta, w_left, w_right`, then each of `grids` (arrays on the
    /// grid) interpolated linearly; row after row, `7 + grids.len()` values each. An error
    /// unless every grid has the grid's length.
    pub fn stage_rows(&self, theta: &[f64], grids: &[&[f64]]) -> Result<Vec<f64>, String> {
        let n = self.pos.len();
        if let Some(k) = grids.iter().position(|g| g.len() != n) {
            return Err(format!("grid {k} has {} values, the reference {n}", grids[k].len()));
        }
        let mut out = Vec::with_capacity(theta.len() * (7 + grids.len()));
        for &t in theta {
            let c = self.cell(t);
            let [xc, yc, cphi, sphi, wl, wr] = self.at(&c);
            out.extend_from_slice(&[xc, yc, cphi, sphi, t, wl, wr]);
            out.extend(grids.iter().map(|g| Self::lerp(g, &c)));
        }
        Ok(out)
    }

    /// `evaluate` at each of `theta`: the six quantities as six arrays of its length.
    pub fn evaluate_all(&self, theta: &[f64]) -> [Vec<f64>; 6] {
        let mut out: [Vec<f64>; 6] = std::array::from_fn(|_| Vec::with_capacity(theta.len()));
        for &t in theta {
            for (o, v) in out.iter_mut().zip(self.evaluate(t)) {
                o.push(v);
            }
        }
        out
    }

    /// `theta` after `iterations` Newton steps on the squared distance to `(x, y)`, each clipped
    /// to `max_step` metres (the result is not wrapped to one lap). Precondition: `max_step >= 0`
    /// (`refine_all` checks it).
    pub fn refine(&self, x: f64, y: f64, mut theta: f64, max_step: f64, iterations: usize) -> f64 {
        for _ in 0..iterations {
            let c = self.cell(theta);
            let (pos, t) = self.curve(&c);
            let (e, dd) = (pos - Vector2::new(x, y), Self::lerp(&self.dd, &c));
            // The terms summed one by one, as `e.dot(dd)` in one would round differently.
            let hess = t.norm_squared() + e.x * dd.x + e.y * dd.y;
            theta -= (e.dot(&t) / hess.max(1e-3)).clamp(-max_step, max_step);
        }
        theta
    }

    /// `refine` of each `theta[i]` towards `(x[i], y[i])`. An error unless the three have one
    /// length and `max_step` (m) is >= 0.
    pub fn refine_all(&self, x: &[f64], y: &[f64], theta: &[f64], max_step: f64, iterations: usize) -> Result<Vec<f64>, String> {
        if x.len() != theta.len() || y.len() != theta.len() {
            return Err(format!("x, y and theta differ in length ({}, {}, {})", x.len(), y.len(), theta.len()));
        }
        if max_step.is_nan() || max_step < 0.0 {
            return Err(format!("max_step must be >= 0, got {max_step}"));
        }
        Ok((0..theta.len()).map(|i| self.refine(x[i], y[i], theta[i], max_step, iterations)).collect())
    }
}
