//! The smooth part of `P_j` at one point (`super`'s notation): the evaluation of the NLP's
//! functions, the start moved inside, and the residuals of the barrier problem and of the
//! interior-point iteration.

use super::{Columns, Failure, Newton, Oracle};
use std::time::Instant;

const STALL: f64 = 1e-5; // smallest rounding level of |r|_inf at which Newton may stop
const NOISE_MAX: f64 = 1e-2; // largest rounding level looked for

/// The smooth part of `P_j` at one `z`.
#[derive(Clone)]
pub(super) struct Point {
    pub(super) z: Vec<f64>,
    pub(super) jnz: Vec<f64>,
    pub(super) d: Vec<f64>,
    pub(super) h_eq: Vec<f64>,
    pub(super) grad0: Vec<f64>,
    pub(super) f0: f64,
}

/// The exact residual of `P_j` (barrier multipliers `eps1 / d`); its rounding level `noise`
/// is computed where a decision needs it (`Newton::noise`).
pub(super) struct Exact {
    pub(super) inf: f64,
    pub(super) norm: f64,
    pub(super) noise: Option<f64>,
    pub(super) on_g: Vec<f64>,
}

fn norm2(v: impl Iterator<Item = f64>) -> f64 {
    v.map(|x| x * x).sum::<f64>().sqrt()
}

pub(super) fn inf_norm(v: &[f64]) -> f64 {
    v.iter().fold(0.0f64, |m, x| m.max(x.abs()))
}

impl<O: Oracle> Newton<O> {
    /// `J' w`, a column at a time (each sum in the nonzeros' order), over the nonzeros of
    /// `cols` (`Newton::all` or, where `w` is zero on the equality rows, `Newton::ineq`).
    pub(super) fn jt(&self, jnz: &[f64], w: &[f64], cols: &Columns) -> Vec<f64> {
        let rows = &self.st.jrow;
        cols.ptr.windows(2).map(|c| cols.order[c[0]..c[1]].iter().fold(0.0, |acc, &k| acc + jnz[k] * w[rows[k]])).collect()
    }

    /// A point to evaluate, on the buffers of the last one discarded (`Newton::spare`) if any.
    pub(super) fn blank(&mut self) -> Point {
        let (nz, nj, m, neq) = (self.st.nz, self.st.jrow.len(), self.st.sign.len(), self.st.eq.len());
        self.spare.take().unwrap_or_else(|| Point { z: vec![0.0; nz], jnz: vec![0.0; nj], d: vec![0.0; m],
                                                    h_eq: vec![0.0; neq], grad0: vec![0.0; nz], f0: 0.0 })
    }

    /// `pt` evaluated at its `z`, or `None` (`pt` then the spare) where a value is not finite.
    pub(super) fn evaluate(&mut self, mut pt: Point, p: &[f64], zc: &[f64]) -> Result<Option<Point>, Failure> {
        self.work.jacobians += 1;
        let t0 = Instant::now();
        self.oracle.jac_g(&pt.z, p, &mut self.g, &mut pt.jnz).map_err(Failure::Error)?;
        self.oracle.grad_f(&pt.z, p, &mut pt.grad0).map_err(Failure::Error)?;
        let f = self.oracle.f(&pt.z, p).map_err(Failure::Error)?;
        self.work.jacobian_s += t0.elapsed().as_secs_f64();
        let (st, g) = (&self.st, &self.g);
        let values = st.rows.iter().map(|&r| g[r]).chain(st.xb.iter().map(|&v| pt.z[v]));
        for ((o, v), (s, b)) in pt.d.iter_mut().zip(values).zip(st.sign.iter().zip(&st.bound)) {
            *o = s * (v - b);
        }
        let mut sq = 0.0;
        for ((o, &zi), &ci) in pt.grad0.iter_mut().zip(&pt.z).zip(zc) {
            *o += st.eps2 * (zi - ci);
            sq += (zi - ci) * (zi - ci);
        }
        for (h, (&r, b)) in pt.h_eq.iter_mut().zip(st.eq.iter().zip(&st.eq_rhs)) {
            *h = g[r] - b;
        }
        pt.f0 = f + st.eps2 / 2.0 * sq;
        // Folds, not `all` over a chain: no branch per value, so they vectorise.
        let all_finite = |v: &[f64]| v.iter().fold(true, |ok, v| ok & v.is_finite());
        let finite = all_finite(&pt.jnz) && all_finite(&pt.d) && all_finite(&pt.grad0) && all_finite(&pt.h_eq)
            && pt.f0.is_finite();
        if finite {
            return Ok(Some(pt));
        }
        self.spare = Some(pt);
        Ok(None)
    }

    /// `z` moved strictly inside, evaluated (the start rule of `super`'s docs). Without
    /// `beta`: each inequality closer than `floor` goes to that distance; with the barrier
    /// multipliers `beta` of the `P_j` solution `z` came from, each one closer than half its
    /// distance there (`eps1 / beta`, at most `restore`) goes back to it. Variables by
    /// clipping, rows of `g` by raising their slack (parameter changes move the rows, not the
    /// slacks).
    pub(super) fn inside(&mut self, z: &[f64], p: &[f64], zc: &[f64], beta: Option<&[f64]>) -> Result<Point, Failure> {
        let mut start = self.blank();
        let (st, n_in) = (&self.st, self.n_in());
        let target: Vec<f64> = match beta {
            None => st.floor.clone(),
            Some(b) => b.iter().zip(st.floor.iter().zip(&st.restore)).map(|(b, (f, r))| (st.eps1 / b).max(*f).min(*r)).collect(),
        };
        let near = |k: usize| if beta.is_some() { 0.5 * target[k] } else { target[k] };
        start.z.copy_from_slice(z);
        for (j, &v) in st.xb.iter().enumerate() {
            let k = n_in + j;
            if st.sign[k] * (start.z[v] - st.bound[k]) < near(k) {
                start.z[v] = st.bound[k] + st.sign[k] * target[k];
            }
        }
        let not_finite = || Failure::Newton("the functions are not finite at the start".into());
        let pt = self.evaluate(start, p, zc)?.ok_or_else(not_finite)?;
        let st = &self.st;
        let mut raise = vec![0.0f64; st.nz];
        let mut raised = false;
        for k in (0..n_in).filter(|&k| pt.d[k] < near(k)) {
            let a = st.slack[k];
            let coef = if a >= 0 { st.sign[k] * pt.jnz[a as usize] } else { 0.0 }; // d's change per unit of slack
            if !(coef > 0.0) {
                return Err(Failure::Newton(format!("no interior start: row {} of g has no slack", st.rows[k])));
            }
            let v = st.jcol[a as usize];
            raise[v] = raise[v].max((target[k] - pt.d[k]) / coef);
            raised = true;
        }
        if !raised {
            return Ok(pt);
        }
        let mut moved = self.blank();
        moved.z.iter_mut().zip(pt.z.iter().zip(&raise)).for_each(|(o, (z, r))| *o = z + r);
        self.spare = Some(pt);
        self.evaluate(moved, p, zc)?.ok_or_else(not_finite)
    }

    /// The multipliers on the rows of `g`: `lam` on the equality rows, `-sign beta` on the others.
    pub(super) fn on_g(&self, lam: &[f64], beta: &[f64]) -> Vec<f64> {
        let mut on_g = vec![0.0; self.ng];
        for (k, &r) in self.st.rows.iter().enumerate() {
            on_g[r] -= self.st.sign[k] * beta[k];
        }
        for (&r, &l) in self.st.eq.iter().zip(lam) {
            on_g[r] = l;
        }
        on_g
    }

    /// `grad_z (f + eps2/2 |z - zc|^2 + lam' h_eq - beta' d)` and the multipliers on `g`.
    pub(super) fn stationarity(&self, pt: &Point, lam: &[f64], beta: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let on_g = self.on_g(lam, beta);
        let mut out = self.jt(&pt.jnz, &on_g, &self.all);
        let n_in = self.n_in();
        for (o, g) in out.iter_mut().zip(&pt.grad0) {
            *o += g;
        }
        for (k, &v) in self.st.xb.iter().enumerate() {
            out[v] -= self.st.sign[n_in + k] * beta[n_in + k];
        }
        (out, on_g)
    }

    /// `sum_i v_i grad d_i` for Jacobian nonzeros `jnz` (their absolute values for `noise`).
    pub(super) fn grad_d(&self, jnz: &[f64], v: &[f64], signed: bool) -> Vec<f64> {
        let n_in = self.n_in();
        let sv: Vec<f64> = v.iter().zip(&self.st.sign).map(|(x, s)| if signed { s * x } else { *x }).collect();
        let mut w = vec![0.0; self.ng];
        for (k, &r) in self.st.rows.iter().enumerate() {
            w[r] += sv[k];
        }
        // Adding the equality rows' products with zero would change no bit of the sums.
        let mut out = self.jt(jnz, &w, &self.ineq);
        for (k, &var) in self.st.xb.iter().enumerate() {
            out[var] += sv[n_in + k];
        }
        out
    }

    /// The change of the distances along `dz`, linearised.
    pub(super) fn distance_change(&self, pt: &Point, dz: &[f64]) -> Vec<f64> {
        let (mut jdz, st) = (vec![0.0; self.ng], &self.st);
        for &k in &self.jin {
            jdz[st.jrow[k]] += pt.jnz[k] * dz[st.jcol[k]];
        }
        let values = self.st.rows.iter().map(|&r| jdz[r]).chain(self.st.xb.iter().map(|&v| dz[v]));
        values.zip(&self.st.sign).map(|(v, s)| s * v).collect()
    }

    pub(super) fn exact(&self, pt: &Point, lam: &[f64]) -> Option<Exact> {
        if !pt.d.iter().all(|&d| d > 0.0) {
            return None;
        }
        let eps1 = self.st.eps1;
        let beta: Vec<f64> = pt.d.iter().map(|d| eps1 / d).collect();
        let (grad, on_g) = self.stationarity(pt, lam, &beta);
        let inf = inf_norm(&grad).max(inf_norm(&pt.h_eq));
        let norm = norm2(grad.iter().chain(&pt.h_eq).copied());
        Some(Exact { inf, norm, noise: None, on_g })
    }

    /// The rounding level of `ex`'s residual at `pt` (at least `STALL`), computed once.
    pub(super) fn noise(&self, pt: &Point, ex: &mut Exact) -> f64 {
        *ex.noise.get_or_insert_with(|| {
            let (inf, eps1) = (ex.inf, self.st.eps1);
            if !(STALL < inf && inf <= NOISE_MAX) {
                return STALL;
            }
            // Rounding of the barrier terms: d is known to eps_mach (|g| + |b|) (`super`'s docs),
            // 100 roundings allowed.
            let spread: Vec<f64> = pt.d.iter().zip(self.st.sign.iter().zip(&self.st.bound))
                .map(|(&d, (&s, &b))| 100.0 * 2.2e-16 * eps1 * ((s * d + b).abs() + b.abs()) / (d * d)).collect();
            let abs_j: Vec<f64> = pt.jnz.iter().map(|v| v.abs()).collect();
            STALL.max(inf_norm(&self.grad_d(&abs_j, &spread, false)))
        })
    }

    /// Norm of the interior-point residual: stationarity `r_z` (`stationarity` at `pt` with
    /// these `beta`), `h_eq`, `d - s`, `beta - mu / s`.
    pub(super) fn ip_norm(&self, r_z: &[f64], pt: &Point, s: &[f64], beta: &[f64], mu: f64) -> f64 {
        let gap = pt.d.iter().zip(s).map(|(d, s)| d - s);
        let comp = beta.iter().zip(s).map(|(b, s)| b - mu / s);
        norm2(r_z.iter().copied().chain(pt.h_eq.iter().copied()).chain(gap).chain(comp))
    }
}
