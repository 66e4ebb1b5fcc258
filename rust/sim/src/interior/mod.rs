//! Newton's method on the smoothed MPCC `P_j`: a primal-dual interior-point iteration whose
//! barrier ends at the fixed `eps1` of `P_j`, run here so that a Newton step costs the compiled
//! functions (`Oracle`) and the stage-wise KKT solve (`kkt`) and nothing else.
//!
//! Notation: `z` the NLP's variables, `lam` the multipliers of its equality rows, one distance
//! `d_i(z) = sign_i (value_i - bound_i) > 0` per inequality (rows `rows` of `g`, then bounded
//! variables `xb`), slacks `s` and multipliers `beta` per inequality, `mu` the barrier.
//!
//! - Start (`Newton::inside`): `z` moved strictly inside. Without `beta`, each inequality closer
//!   than its `floor` goes to that distance; with the barrier multipliers `beta` of the `P_j`
//!   solution `z` came from, each one closer than half its distance there (`eps1 / beta`, at
//!   most `restore`) goes back to it. Variables are clipped; rows of `g` move by raising their
//!   slack (a variable bounded below only that enters no equality row), since parameter
//!   changes move the rows, not the slacks. The cap `restore`: a row far from its bound at that
//!   solution is inactive, and restoring it would move an exact-penalty slack a long way that
//!   the iteration then has to undo. Then `s = max(d(z), floor)` and `beta` from the given
//!   `beta`, else the solver's `dual`, at least `mu / s`.
//! - Continuation (`mu0`): the barrier starts at `mu0` and is divided by 10 whenever the
//!   residual of its problem is below `DECREASE mu`, down to `eps1`. Its start first moves each
//!   slack `s < mu / beta` out to `mu / beta` where that move is less than `widen`, so that the
//!   rows held by large multipliers begin on its central path. Above `eps1` the Hessian is
//!   evaluated every `CONTINUATION_HESSIAN_EVERY` steps.
//! - Step: `K` with the barrier weights `beta / s` and the Hessian at the primal multipliers
//!   `mu / s`, with IPOPT's inertia correction (`step.rs`); fraction to the boundary `TAU` on `s`
//!   (primal) and `beta` (dual, not backtracked); backtracking until the residual norm or the
//!   merit `f - mu sum log s + nu (|h_eq|_1 + |d - s|_1)` decreases enough (Armijo). Then `s` is
//!   reset to `d(z)` where positive and `beta` kept within a factor `KAPPA` of `mu / s`.
//! - Stop, at `mu = eps1`: the exact residual `r` of `P_j` (`beta = eps1 / d`) has `|r|_inf <=
//!   tol`, or the iteration no longer converges and `r` is at its rounding level
//!   (`Newton::noise`: the distance of a row is known to `eps_mach (|g| + |b|)`, so its barrier
//!   term to `eps1 eps_mach (|g| + |b|) / d^2`). Otherwise `Failure::Newton`; a `K` that no
//!   shift makes usable is `Failure::Singular`.

mod point;
mod step;

use crate::kkt::{Assembly, StageKkt};
use point::{inf_norm, Exact, Point};
use std::time::Instant;

const TAU: f64 = 0.999; // fraction to the boundary a step may use
const KAPPA: f64 = 1e10; // how far beta may stray from mu / s
// A continuation only has to follow its central path down to eps1, where every step takes the
// exact Hessian; above it, one Hessian serves this many steps (a cheaper step that still
// follows the path).
const CONTINUATION_HESSIAN_EVERY: usize = 3;
// The barrier falls once its problem's residual is below this many mu: far looser than IPOPT's
// 10, since the problems above eps1 only keep the iterates off the boundary on the way down and
// their solutions are never used; the last one, at eps1, is solved to `tol`.
const DECREASE: f64 = 1e3;

/// The functions of the NLP: `f`, its gradient, `g` with its Jacobian's nonzeros, the
/// Lagrangian's Hessian nonzeros for multipliers `on_g` on `g` (cost weight 1).
pub trait Oracle {
    fn f(&mut self, z: &[f64], p: &[f64]) -> Result<f64, String>;
    fn grad_f(&mut self, z: &[f64], p: &[f64], out: &mut [f64]) -> Result<(), String>;
    fn jac_g(&mut self, z: &[f64], p: &[f64], g: &mut [f64], jnz: &mut [f64]) -> Result<(), String>;
    fn hess_l(&mut self, z: &[f64], p: &[f64], on_g: &[f64], out: &mut [f64]) -> Result<(), String>;
    /// Lengths of `g`, of the Jacobian's and of the Hessian's nonzeros.
    fn sizes(&self) -> (usize, usize, usize);
}

/// The structure of `P_j` (`admpcc.smoothed.SmoothedProblem` builds it).
pub struct Structure {
    pub nz: usize,
    pub eq: Vec<usize>,
    pub eq_rhs: Vec<f64>,
    pub rows: Vec<usize>,
    pub xb: Vec<usize>,
    pub sign: Vec<f64>,
    pub bound: Vec<f64>,
    /// The start's distance floor without `beta` (`PUSH` times each bound's scale).
    pub floor: Vec<f64>,
    /// The largest distance a start restores from `beta` (`RESTORE` times each bound's scale).
    pub restore: Vec<f64>,
    /// Per row of `rows`, the Jacobian nonzero of its slack (a variable bounded below only
    /// that enters no equality row, so raising it moves nothing else), or -1.
    pub slack: Vec<i64>,
    /// How far a continuation's start may move each slack to put it on the central path.
    pub widen: Vec<f64>,
    pub jrow: Vec<usize>,
    pub jcol: Vec<usize>,
    pub eps1: f64,
    pub eps2: f64,
}

/// How a solve ended without a solution.
#[derive(Debug, Clone, PartialEq)]
pub enum Failure {
    /// Not converged, or no interior start: `admpcc.smoothed.NewtonFailure`.
    Newton(String),
    /// `K` singular: `admpcc.smoothed.SingularKKT`.
    Singular(String),
    /// An evaluation failed or a size is wrong.
    Error(String),
}

/// A solution: `z`, `lam`, the iterations, the residual's `inf` and `norm`, its rounding level
/// `noise`, the multipliers on `g` and, at `z`, the Jacobian's nonzeros and the distances.
pub struct Solution {
    pub z: Vec<f64>,
    pub lam: Vec<f64>,
    pub iterations: usize,
    pub inf: f64,
    pub norm: f64,
    pub noise: f64,
    pub on_g: Vec<f64>,
    pub jnz: Vec<f64>,
    pub d: Vec<f64>,
}

/// Largest step in (0, 1] along `change` keeping each positive `value` above `1 - TAU` of itself.
fn step_to_boundary(value: &[f64], change: &[f64]) -> f64 {
    let m = value.iter().zip(change).filter(|(_, &c)| c < 0.0).map(|(v, c)| v / -c).fold(f64::INFINITY, f64::min);
    (TAU * m).min(1.0)
}

/// Some of the Jacobian's nonzeros by column, for `J' w` a column at a time: `order` each
/// column's in their own order, `ptr` where each column starts in it.
struct Columns {
    order: Vec<usize>,
    ptr: Vec<usize>,
}

impl Columns {
    fn new(nonzeros: &[usize], jcol: &[usize], nz: usize) -> Self {
        let mut order = nonzeros.to_vec();
        order.sort_by_key(|&k| jcol[k]); // stable: each column's nonzeros keep their order
        let mut ptr = vec![0; nz + 1];
        for &k in nonzeros {
            ptr[jcol[k] + 1] += 1;
        }
        for c in 0..nz {
            ptr[c + 1] += ptr[c];
        }
        Columns { order, ptr }
    }
}

/// Newton's method on `P_j` for one structure, its oracle and KKT factorisation.
pub struct Newton<O: Oracle> {
    st: Structure,
    oracle: O,
    assembly: Assembly,
    kkt: StageKkt,
    ng: usize,
    /// The Jacobian's nonzeros by column, all of them and those on the inequality rows, and
    /// the latter in their own order (`jin`).
    all: Columns,
    ineq: Columns,
    jin: Vec<usize>,
    hnz: Vec<f64>,
    data: Vec<f64>,
    /// The values of `g` at the last point evaluated, and a discarded point whose buffers the
    /// next evaluation reuses.
    g: Vec<f64>,
    spare: Option<Point>,
    /// The last inertia correction of this solve (0: none was needed).
    delta: f64,
    work: Work,
}

/// What the solves since the structure was made cost: Newton steps (those of failed solves
/// included), evaluations of the Hessian and of the Jacobian (one per line-search trial, with
/// `f` and its gradient), inertia corrections (factorisations with a shifted Hessian), and the
/// seconds spent in those evaluations, in the KKT factorisations and solves, and in all.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Work {
    pub steps: usize,
    pub hessians: usize,
    pub jacobians: usize,
    pub corrections: usize,
    pub hessian_s: f64,
    pub jacobian_s: f64,
    pub kkt_s: f64,
    pub seconds: f64,
}

impl<O: Oracle> Newton<O> {
    pub fn new(st: Structure, oracle: O, assembly: Assembly, kkt: StageKkt) -> Result<Self, String> {
        let (ng, n_j, n_h) = oracle.sizes();
        let m = st.rows.len() + st.xb.len();
        let ok = st.sign.len() == m && st.bound.len() == m && st.floor.len() == m && st.widen.len() == m
            && st.restore.len() == m && st.slack.len() == st.rows.len()
            && st.slack.iter().all(|&a| a < n_j as i64)
            && st.eq.len() == st.eq_rhs.len()
            && st.jrow.len() == n_j && st.jcol.len() == n_j && st.jrow.iter().all(|&r| r < ng)
            && st.jcol.iter().all(|&c| c < st.nz) && st.rows.iter().chain(&st.eq).all(|&r| r < ng)
            && st.xb.iter().all(|&v| v < st.nz) && kkt.dim() == st.nz + st.eq.len();
        if !ok {
            return Err("the structure of P_j does not fit its functions or K".into());
        }
        assembly.check(n_h, n_j, m)?;
        let nnz = kkt.nnz();
        let mut inequality = vec![false; ng];
        st.rows.iter().for_each(|&r| inequality[r] = true);
        let jin: Vec<usize> = (0..n_j).filter(|&k| inequality[st.jrow[k]]).collect();
        let all = Columns::new(&(0..n_j).collect::<Vec<_>>(), &st.jcol, st.nz);
        let ineq = Columns::new(&jin, &st.jcol, st.nz);
        Ok(Newton { st, oracle, assembly, kkt, ng, all, ineq, jin, hnz: vec![0.0; n_h], data: vec![0.0; nnz],
                    g: vec![0.0; ng], spare: None, delta: 0.0, work: Work::default() })
    }

    /// The dimension of `K`: variables and equality rows.
    pub fn dim(&self) -> usize {
        self.st.nz + self.st.eq.len()
    }

    fn n_in(&self) -> usize {
        self.st.rows.len()
    }

    fn check_sizes(&self, z: &[f64], lam: &[f64], zc: &[f64]) -> Result<(), Failure> {
        if z.len() != self.st.nz || zc.len() != self.st.nz || lam.len() != self.st.eq.len() {
            return Err(Failure::Error(format!("z and z_prev need {} values and lam {}", self.st.nz, self.st.eq.len())));
        }
        Ok(())
    }

    /// Newton's method from `(z, lam)` (the module docs give the start, step, line search and
    /// stopping rules) at parameters `p` with proximal centre `zc`, to `|r|_inf <= tol` within
    /// `max_iter` steps: `beta` the barrier multipliers of the `P_j` solution the start comes
    /// from, else the solver's `dual`, if any; `mu0` the start of a barrier continuation.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(&mut self, z: &[f64], lam: &[f64], p: &[f64], zc: &[f64], tol: f64, max_iter: usize,
                 beta: Option<&[f64]>, dual: Option<&[f64]>, mu0: Option<f64>) -> Result<Solution, Failure> {
        let t0 = Instant::now();
        let out = self.iterate(z, lam, p, zc, tol, max_iter, beta, dual, mu0);
        self.work.seconds += t0.elapsed().as_secs_f64();
        out
    }

    #[allow(clippy::too_many_arguments)]
    fn iterate(&mut self, z: &[f64], lam: &[f64], p: &[f64], zc: &[f64], tol: f64, max_iter: usize,
               beta: Option<&[f64]>, dual: Option<&[f64]>, mu0: Option<f64>) -> Result<Solution, Failure> {
        self.check_sizes(z, lam, zc)?;
        let m = self.st.sign.len();
        if beta.is_some_and(|b| b.len() != m) || dual.is_some_and(|b| b.len() != m) {
            return Err(Failure::Error(format!("beta and dual need {m} values")));
        }
        let eps1 = self.st.eps1;
        self.delta = 0.0;
        let mut pt = self.inside(z, p, zc, beta)?;
        let mut mu = mu0.map_or(eps1, |m| m.max(eps1));
        let mut s: Vec<f64> = pt.d.iter().zip(&self.st.floor).map(|(d, f)| d.max(*f)).collect();
        let known = beta.or(dual);
        if let (true, Some(k)) = (mu > eps1, known) {
            // A continuation starts on its own central path: rows held by a large multiplier
            // keep it and take the distance mu / k (they were eps1 / k from their bounds);
            // without this, beta = mu / s put them 100 times above their multipliers.
            for ((s, &k), w) in s.iter_mut().zip(k).zip(&self.st.widen) {
                let t = mu / k;
                if t > *s && t - *s < *w {
                    *s = t;
                }
            }
        }
        let mut beta: Vec<f64> = match known {
            None => s.iter().map(|s| mu / s).collect(),
            Some(k) => k.iter().zip(&s).map(|(k, s)| k.max(mu / s)).collect(),
        };
        let mut lam = lam.to_vec();
        let (mut nu, mut last) = (0.0f64, f64::INFINITY);
        // The stationarity residual at `pt` with `lam` and `beta`, kept from the line search
        // where the step left `beta` as it tried it.
        let mut r_z = self.stationarity(&pt, &lam, &beta).0;
        let mut norm = self.ip_norm(&r_z, &pt, &s, &beta, mu);
        let mut ex = None;
        let mut it = 0;
        while it <= max_iter {
            ex = if mu == eps1 { self.exact(&pt, &lam) } else { None };
            if let Some(e) = &mut ex {
                if e.inf <= tol || (e.norm > 0.5 * last && e.inf <= self.noise(&pt, e)) {
                    return Ok(self.finish(pt, lam, ex.unwrap(), it));
                }
            }
            last = ex.as_ref().map_or(f64::INFINITY, |e| e.norm);
            if it == max_iter {
                break;
            }
            let r_c: Vec<f64> = pt.d.iter().zip(&s).map(|(d, s)| d - s).collect();
            if mu > eps1 {
                let comp = beta.iter().zip(&s).fold(0.0f64, |m, (b, s)| m.max((b * s - mu).abs()));
                if inf_norm(&r_z).max(inf_norm(&pt.h_eq)).max(inf_norm(&r_c)).max(comp) <= DECREASE * mu {
                    mu = (mu / 10.0).max(eps1);
                    norm = self.ip_norm(&r_z, &pt, &s, &beta, mu);
                }
            }
            let sigma: Vec<f64> = beta.iter().zip(&s).map(|(b, s)| b / s).collect();
            let primal: Vec<f64> = s.iter().map(|s| mu / s).collect();
            let on_g = self.on_g(&lam, &primal);
            if mu == eps1 || it % CONTINUATION_HESSIAN_EVERY == 0 {
                self.work.hessians += 1;
                let t0 = Instant::now();
                self.oracle.hess_l(&pt.z, p, &on_g, &mut self.hnz).map_err(Failure::Error)?;
                self.work.hessian_s += t0.elapsed().as_secs_f64();
            }
            self.assembly.assemble(&self.hnz, &pt.jnz, &sigma, &mut self.data);
            let v: Vec<f64> = (0..m).map(|i| beta[i] - primal[i] + sigma[i] * r_c[i]).collect();
            let gd = self.grad_d(&pt.jnz, &v, true);
            let mut dw: Vec<f64> = r_z.iter().zip(&gd).map(|(a, b)| -(a + b)).chain(pt.h_eq.iter().map(|h| -h)).collect();
            let t0 = Instant::now();
            self.factor_with_inertia()?;
            self.kkt.solve(&mut dw, 1, false).map_err(Failure::Error)?;
            self.work.kkt_s += t0.elapsed().as_secs_f64();
            if !dw.iter().all(|v| v.is_finite()) {
                return Err(Failure::Singular("KKT matrix is singular: non-finite Newton step".into()));
            }
            let (dz, dlam) = dw.split_at(self.st.nz);
            let ds: Vec<f64> = self.distance_change(&pt, dz).iter().zip(&r_c).map(|(a, b)| a + b).collect();
            let dbeta: Vec<f64> = (0..m).map(|i| primal[i] - beta[i] - sigma[i] * ds[i]).collect();
            let t = step_to_boundary(&beta, &dbeta);
            let beta_t: Vec<f64> = beta.iter().zip(&dbeta).map(|(b, d)| b + t * d).collect();
            let lam_max = lam.iter().zip(dlam).fold(0.0f64, |m, (l, d)| m.max((l + d).abs()));
            let beta_max = beta_t.iter().fold(f64::NEG_INFINITY, |m, &b| m.max(b));
            nu = nu.max(1.1 * lam_max.max(beta_max) + 1.0);
            match self.line_search(&pt, &lam, &s, &beta_t, norm, (dz, dlam, &ds), nu, mu, p, zc)? {
                None => {
                    if let Some(e) = ex.take_if(|e| e.inf <= self.noise(&pt, e)) {
                        return Ok(self.finish(pt, lam, e, it));
                    }
                    break;
                }
                Some(step::Accepted { alpha, point: trial, norm: t_norm, r_z: t_r_z }) => {
                    for (l, d) in lam.iter_mut().zip(dlam) {
                        *l += alpha * d;
                    }
                    let mut kept = true;
                    for i in 0..m {
                        s[i] = if trial.d[i] > 0.0 { trial.d[i] } else { s[i] + alpha * ds[i] };
                        beta[i] = beta_t[i].max(mu / (KAPPA * s[i])).min(KAPPA * mu / s[i]);
                        kept &= beta[i] == beta_t[i];
                    }
                    self.spare = Some(std::mem::replace(&mut pt, trial));
                    norm = t_norm;
                    r_z = if kept { t_r_z } else { self.stationarity(&pt, &lam, &beta).0 };
                }
            }
            it += 1;
            self.work.steps += 1;
        }
        let inf = ex.map_or(f64::NAN, |e| e.inf);
        Err(Failure::Newton(format!("no convergence in {it} iterations, |r|_inf {inf:.2e}")))
    }

    /// The implicit function theorem's solve at a solution (`z` with the multipliers `on_g` on
    /// `g`, the Jacobian's nonzeros `jnz` and the distances `d` there): `K^-1 b` into `b` (`cols`
    /// columns, row after row) with `K`'s exact barrier weights `eps1 / d^2`, and Remark 1's
    /// numbers for it (`StageKkt::check`: the last column's condition estimate, the relative
    /// residual). No inertia correction: `K` is the one the sensitivities are of.
    #[allow(clippy::too_many_arguments)]
    pub fn sensitivities(&mut self, z: &[f64], p: &[f64], on_g: &[f64], jnz: &[f64], d: &[f64], b: &mut [f64],
                         cols: usize) -> Result<(f64, f64), Failure> {
        if z.len() != self.st.nz || on_g.len() != self.ng || jnz.len() != self.st.jrow.len() || d.len() != self.st.sign.len() {
            return Err(Failure::Error(format!("z, on_g, jnz and d need {}, {}, {} and {} values", self.st.nz, self.ng,
                                              self.st.jrow.len(), self.st.sign.len())));
        }
        self.oracle.hess_l(z, p, on_g, &mut self.hnz).map_err(Failure::Error)?;
        let sigma: Vec<f64> = d.iter().map(|d| self.st.eps1 / (d * d)).collect();
        self.assembly.assemble(&self.hnz, jnz, &sigma, &mut self.data);
        let rhs = b.to_vec();
        self.kkt.factor(&self.data).map_err(|e| Failure::Singular(format!("KKT matrix is singular: {e}")))?;
        self.kkt.solve(b, cols, true).map_err(Failure::Error)?;
        self.kkt.check(&rhs, b, cols).map_err(Failure::Error)
    }

    /// What the solves since the structure was made cost.
    pub fn work(&self) -> Work {
        self.work
    }

    fn finish(&self, pt: Point, lam: Vec<f64>, mut ex: Exact, iterations: usize) -> Solution {
        let noise = self.noise(&pt, &mut ex);
        Solution { z: pt.z, lam, iterations, inf: ex.inf, norm: ex.norm, noise, on_g: ex.on_g,
                   jnz: pt.jnz, d: pt.d }
    }
}
