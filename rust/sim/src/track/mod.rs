//! Closed race tracks: a centre line with left/right widths, its arc-length spline, and the
//! projection of a position onto it (SPEC §2).
//!
//! `theta` is the progress along the centre line in metres, in `[0, L)` and wrapping per lap.
//! The centre line is a periodic C² cubic spline through the file's points whose knots are
//! re-parametrised by arc length (three fixed-point passes of Gauss–Legendre arc-length
//! quadrature), so `|dp/dtheta| = 1` to about 1e-4. Widths are interpolated linearly.
//! The lateral offset is the signed normal distance, positive to the left of the driving direction;
//! the paper's contour error at the projection is its negative.

mod csv;

pub use csv::parse_csv;

use crate::spline::{wrap, PeriodicSpline};
use crate::vehicle::State;
use nalgebra::Vector2;

#[derive(Clone, Debug)]
pub struct Track {
    knots: Vec<f64>,
    length: f64,
    x: PeriodicSpline,
    y: PeriodicSpline,
    w_right: Vec<f64>,
    w_left: Vec<f64>,
}

/// Position `pos` and its first two derivatives with respect to `theta`, `d` and `dd`.
#[derive(Clone, Copy, Debug)]
pub struct PathPoint {
    pub pos: Vector2<f64>,
    pub d: Vector2<f64>,
    pub dd: Vector2<f64>,
}

impl PathPoint {
    /// The tangent's angle `Phi = atan2(dy, dx)`, rad in `(-pi, pi]`: the heading of a car
    /// driving along the centre line.
    pub fn heading(&self) -> f64 {
        self.d.y.atan2(self.d.x)
    }
}

/// The centre line sampled on a uniform `theta` grid, for the CasADi layer.
#[derive(Clone, Debug, Default)]
pub struct TrackExport {
    pub theta: Vec<f64>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub dx: Vec<f64>,
    pub dy: Vec<f64>,
    pub ddx: Vec<f64>,
    pub ddy: Vec<f64>,
    /// Tangent angle, unwrapped (continuous over the lap).
    pub phi: Vec<f64>,
    pub kappa: Vec<f64>,
    pub w_left: Vec<f64>,
    pub w_right: Vec<f64>,
}

const GL_NODES: [f64; 5] = [-0.906_179_845_938_664, -0.538_469_310_105_683, 0.0, 0.538_469_310_105_683, 0.906_179_845_938_664];
const GL_WEIGHTS: [f64; 5] = [0.236_926_885_056_189, 0.478_628_670_499_366, 0.568_888_888_888_889, 0.478_628_670_499_366, 0.236_926_885_056_189];

/// Search half-window of the sampled local projection, metres.
const LOCAL_WINDOW: f64 = 15.0;

impl Track {
    /// Builds a track from centre-line points and widths (the loop closes from the last point
    /// back to the first). Positions and widths are multiplied by `scale`.
    pub fn new(x: &[f64], y: &[f64], w_right: &[f64], w_left: &[f64], scale: f64) -> Result<Track, String> {
        let n = x.len();
        if y.len() != n || w_right.len() != n || w_left.len() != n {
            return Err(format!(
                "track columns differ in length: x {n}, y {}, w_tr_right {}, w_tr_left {}",
                y.len(),
                w_right.len(),
                w_left.len()
            ));
        }
        if !(scale.is_finite() && scale > 0.0) {
            return Err(format!("track scale must be finite and > 0, got {scale}"));
        }
        for (name, col) in [("x_m", x), ("y_m", y), ("w_tr_right_m", w_right), ("w_tr_left_m", w_left)] {
            if let Some(i) = col.iter().position(|v| !v.is_finite()) {
                return Err(format!("track point {i}: {name} is not finite ({})", col[i]));
            }
        }
        for (name, col) in [("w_tr_right_m", w_right), ("w_tr_left_m", w_left)] {
            if let Some(i) = col.iter().position(|v| *v <= 0.0) {
                return Err(format!("track point {i}: {name} must be > 0, got {}", col[i]));
            }
        }
        // An explicitly closed file (last point = first) is accepted by dropping the repeat.
        let n = if n > 1 && x[n - 1] == x[0] && y[n - 1] == y[0] { n - 1 } else { n };
        if n < 4 {
            return Err(format!("a track needs at least 4 distinct points, got {n}"));
        }
        for i in 0..n {
            let j = (i + 1) % n;
            if x[i] == x[j] && y[i] == y[j] {
                return Err(format!("track points {i} and {j} are the same point ({}, {})", x[i], y[i]));
            }
        }
        let xs: Vec<f64> = x[..n].iter().map(|v| v * scale).collect();
        let ys: Vec<f64> = y[..n].iter().map(|v| v * scale).collect();
        let mut knots = vec![0.0; n];
        for i in 1..n {
            knots[i] = knots[i - 1] + (xs[i] - xs[i - 1]).hypot(ys[i] - ys[i - 1]);
        }
        let mut length = knots[n - 1] + (xs[0] - xs[n - 1]).hypot(ys[0] - ys[n - 1]);
        let mut sx = PeriodicSpline::new(&knots, length, &xs);
        let mut sy = PeriodicSpline::new(&knots, length, &ys);
        for _ in 0..3 {
            let seg_len: Vec<f64> = (0..n)
                .map(|i| {
                    let (a, b) = (knots[i], if i + 1 < n { knots[i + 1] } else { length });
                    let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
                    GL_NODES.iter().zip(GL_WEIGHTS).map(|(t, w)| {
                        let s = mid + half * t;
                        let (_, dx, _) = sx.eval_in(i, s);
                        let (_, dy, _) = sy.eval_in(i, s);
                        w * half * dx.hypot(dy)
                    }).sum()
                })
                .collect();
            for i in 1..n {
                knots[i] = knots[i - 1] + seg_len[i - 1];
            }
            length = knots[n - 1] + seg_len[n - 1];
            sx = PeriodicSpline::new(&knots, length, &xs);
            sy = PeriodicSpline::new(&knots, length, &ys);
        }
        Ok(Track {
            knots,
            length,
            x: sx,
            y: sy,
            w_right: w_right[..n].iter().map(|v| v * scale).collect(),
            w_left: w_left[..n].iter().map(|v| v * scale).collect(),
        })
    }

    /// Centre-line length `L`, m.
    pub fn length(&self) -> f64 {
        self.length
    }

    /// Distinct centre-line points the spline passes through.
    pub fn num_points(&self) -> usize {
        self.knots.len()
    }

    /// Position and its first two derivatives at progress `theta` (m, wrapped into the lap).
    pub fn point(&self, theta: f64) -> PathPoint {
        let s = wrap(theta, self.length);
        let i = self.x.segment(s);
        let (x, dx, ddx) = self.x.eval_in(i, s);
        let (y, dy, ddy) = self.y.eval_in(i, s);
        PathPoint { pos: Vector2::new(x, y), d: Vector2::new(dx, dy), dd: Vector2::new(ddx, ddy) }
    }

    /// The state of a car on the centre line at `theta` (m), heading along the tangent, moving
    /// straight ahead at `vx` (m/s): `[X, Y, Phi, vx, 0, 0, 0]`. An error unless `theta` is finite
    /// and `vx` finite and >= 0.
    pub fn start_state(&self, theta: f64, vx: f64) -> Result<State<f64>, String> {
        if !(theta.is_finite() && vx.is_finite() && vx >= 0.0) {
            return Err(format!("start_state needs finite theta and vx >= 0, got theta {theta}, vx {vx}"));
        }
        let p = self.point(theta);
        Ok([p.pos.x, p.pos.y, p.heading(), vx, 0.0, 0.0, 0.0])
    }

    /// `(w_left, w_right)` at `theta`, linearly interpolated between points.
    pub fn widths(&self, theta: f64) -> (f64, f64) {
        let s = wrap(theta, self.length);
        let i = self.x.segment(s);
        let n = self.knots.len();
        let j = (i + 1) % n;
        let end = if i + 1 < n { self.knots[i + 1] } else { self.length };
        let t = (s - self.knots[i]) / (end - self.knots[i]);
        (
            self.w_left[i] + t * (self.w_left[j] - self.w_left[i]),
            self.w_right[i] + t * (self.w_right[j] - self.w_right[i]),
        )
    }

    /// Signed normal distance of `(px, py)` from the centre line at `theta` (positive left).
    pub fn lateral_offset(&self, px: f64, py: f64, theta: f64) -> f64 {
        let p = self.point(theta);
        p.d.perp(&(Vector2::new(px, py) - p.pos)) / p.d.x.hypot(p.d.y)
    }

    /// The `theta` of the nearest centre-line point (paper eq. 3), searched locally around `guess`.
    /// Newton's method on the distance first; if it does not settle on a minimum near the guess,
    /// a sampled search over `guess ± 15 m`; if the best point there is on the window's edge or
    /// farther away than the widest part of the track, a global search over all knots.
    pub fn project(&self, px: f64, py: f64, guess: f64) -> f64 {
        if let Some(t) = self.newton(px, py, guess) {
            return wrap(t, self.length);
        }
        let (t, d2, at_edge) = self.sampled_search(px, py, guess - LOCAL_WINDOW, guess + LOCAL_WINDOW, 120);
        let wmax = self.w_left.iter().chain(&self.w_right).fold(0.0f64, |a, b| a.max(*b));
        if !at_edge && d2 <= (2.0 * wmax) * (2.0 * wmax) {
            return wrap(self.refine(px, py, t), self.length);
        }
        self.project_global(px, py)
    }

    /// Global projection: the best knot, then the best point of its neighbourhood.
    pub fn project_global(&self, px: f64, py: f64) -> f64 {
        let n = self.knots.len();
        let best = (0..n)
            .map(|i| {
                ((self.point(self.knots[i]).pos - Vector2::new(px, py)).norm_squared(), i)
            })
            .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
            .1;
        let lo = self.knots[(best + n - 1) % n] - if best == 0 { self.length } else { 0.0 };
        let hi = if best + 1 < n { self.knots[best + 1] } else { self.length };
        let (t, _, _) = self.sampled_search(px, py, lo, hi, 32);
        wrap(self.refine(px, py, t), self.length)
    }

    fn dist2_and_derivs(&self, px: f64, py: f64, t: f64) -> (f64, f64, f64) {
        let p = self.point(t);
        let e = p.pos - Vector2::new(px, py);
        // d/dt and d²/dt² of half the squared distance; the second's terms summed one by one,
        // as `e.dot(dd)` in one would round differently.
        (e.norm_squared(), e.dot(&p.d), p.d.norm_squared() + e.x * p.dd.x + e.y * p.dd.y)
    }

    fn newton(&self, px: f64, py: f64, guess: f64) -> Option<f64> {
        let mut t = guess;
        for _ in 0..12 {
            let (_, g, h) = self.dist2_and_derivs(px, py, t);
            if h < 0.2 {
                return None; // not a well-curved minimum: leave it to the sampled search
            }
            let step = (g / h).clamp(-2.0, 2.0);
            t -= step;
            if (t - guess).abs() > LOCAL_WINDOW {
                return None;
            }
            if step.abs() < 1e-10 {
                return Some(t);
            }
        }
        None
    }

    fn sampled_search(&self, px: f64, py: f64, lo: f64, hi: f64, n: usize) -> (f64, f64, bool) {
        let mut best = (lo, f64::INFINITY, 0usize);
        for k in 0..=n {
            let t = lo + (hi - lo) * k as f64 / n as f64;
            let (d2, _, _) = self.dist2_and_derivs(px, py, t);
            if d2 < best.1 {
                best = (t, d2, k);
            }
        }
        (best.0, best.1, best.2 == 0 || best.2 == n)
    }

    /// Safeguarded Newton polish of a sampled minimum (stays within one sample spacing).
    fn refine(&self, px: f64, py: f64, t0: f64) -> f64 {
        let mut t = t0;
        for _ in 0..8 {
            let (_, g, h) = self.dist2_and_derivs(px, py, t);
            if h <= 0.0 {
                break;
            }
            let step = (g / h).clamp(-0.5, 0.5);
            t -= step;
            if step.abs() < 1e-10 {
                break;
            }
        }
        t
    }

    /// Samples the centre line on `n` uniform `theta` points.
    pub fn export(&self, n: usize) -> TrackExport {
        let mut e = TrackExport::default();
        let mut prev_phi: Option<f64> = None;
        for k in 0..n {
            let t = self.length * k as f64 / n as f64;
            let p = self.point(t);
            let raw = p.heading();
            let phi = match prev_phi {
                None => raw,
                Some(q) => q + wrap(raw - q + std::f64::consts::PI, 2.0 * std::f64::consts::PI) - std::f64::consts::PI,
            };
            prev_phi = Some(phi);
            let (wl, wr) = self.widths(t);
            e.theta.push(t);
            e.x.push(p.pos.x);
            e.y.push(p.pos.y);
            e.dx.push(p.d.x);
            e.dy.push(p.d.y);
            e.ddx.push(p.dd.x);
            e.ddy.push(p.dd.y);
            e.phi.push(phi);
            e.kappa.push(p.d.perp(&p.dd) / p.d.norm_squared().powf(1.5));
            e.w_left.push(wl);
            e.w_right.push(wr);
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(r: f64, n: usize) -> Track {
        let a: Vec<f64> = (0..n).map(|i| 2.0 * std::f64::consts::PI * i as f64 / n as f64).collect();
        let x: Vec<f64> = a.iter().map(|t| r * t.cos()).collect();
        let y: Vec<f64> = a.iter().map(|t| r * t.sin()).collect();
        Track::new(&x, &y, &vec![3.0; n], &vec![2.0; n], 1.0).unwrap()
    }

    #[test]
    fn circle_length_arc_length_and_projection() {
        let t = circle(50.0, 64);
        assert!((t.length() - 2.0 * std::f64::consts::PI * 50.0).abs() < 1e-3);
        let e = t.export(500);
        for k in 0..500 {
            assert!(((e.dx[k].hypot(e.dy[k])) - 1.0).abs() < 1e-4);
            assert!((e.kappa[k] - 0.02).abs() < 1e-4);
        }
        // Counter-clockwise circle: the centre is on the left, so a point inside has a positive offset.
        let ang = 1.0f64;
        let (px, py) = (48.0 * ang.cos(), 48.0 * ang.sin());
        let th = t.project(px, py, 40.0);
        assert!((th - 50.0 * ang).abs() < 1e-3, "theta {th}");
        assert!((t.lateral_offset(px, py, th) - 2.0).abs() < 1e-3);
        // A guess far away is recovered globally.
        let th2 = t.project(px, py, 200.0);
        assert!((th2 - th).abs() < 1e-6);
    }

    #[test]
    fn start_state_heads_along_the_tangent() {
        let t = circle(50.0, 64);
        let quarter = 0.25 * t.length();
        let x = t.start_state(quarter, 7.0).unwrap();
        let p = t.point(quarter);
        assert_eq!(x, [p.pos.x, p.pos.y, p.d.y.atan2(p.d.x), 7.0, 0.0, 0.0, 0.0]);
        // A quarter of the way round a counter-clockwise circle from (50, 0), the car points -x.
        assert!((x[0].abs() < 1e-3) && (x[1] - 50.0).abs() < 1e-3);
        assert!((x[2] - std::f64::consts::PI).abs() < 1e-3 || (x[2] + std::f64::consts::PI).abs() < 1e-3);
        for (theta, vx) in [(f64::NAN, 1.0), (0.0, -1.0), (0.0, f64::INFINITY)] {
            assert!(t.start_state(theta, vx).unwrap_err().starts_with("start_state needs finite theta and vx >= 0"));
        }
    }

    #[test]
    fn rejects_bad_input() {
        let x = [0.0, 1.0, 1.0, 0.0];
        let y = [0.0, 0.0, 1.0, 1.0];
        let w = [1.0; 4];
        assert!(Track::new(&x, &y, &w, &w, 1.0).is_ok());
        assert!(Track::new(&x, &[0.0, f64::NAN, 1.0, 1.0], &w, &w, 1.0).unwrap_err().contains("y_m"));
        assert!(Track::new(&x[..3], &y[..3], &w[..3], &w[..3], 1.0).is_err());
        assert!(Track::new(&x, &y, &[1.0, 0.0, 1.0, 1.0], &w, 1.0).unwrap_err().contains("w_tr_right_m"));
        assert!(Track::new(&[0.0, 0.0, 1.0, 0.0], &[0.0, 0.0, 1.0, 1.0], &w, &w, 1.0).unwrap_err().contains("same point"));
        assert!(Track::new(&x, &y, &w, &w, -1.0).is_err());
    }
}
