//! One Newton step's linear algebra and line search (`super`'s notation): the factorisation of
//! `K` with IPOPT's inertia correction, and the backtracking along the step.

use super::point::Point;
use super::{step_to_boundary, Failure, Newton, Oracle};

// Inertia correction (IPOPT's rule and constants): the first shift of the Hessian's diagonal,
// the factors that raise it (the first time, then later) and lower it from one step to the
// next, its floor and its ceiling.
const DELTA0: f64 = 1e-4;
const DELTA_UP_FIRST: f64 = 100.0;
const DELTA_UP: f64 = 8.0;
const DELTA_DOWN: f64 = 1.0 / 3.0;
const DELTA_MIN: f64 = 1e-20;
const DELTA_MAX: f64 = 1e40;

/// A step the line search accepts: its length, the point it reaches, the interior-point
/// residual's norm there and the stationarity residual in it (`Newton::ip_norm`'s).
pub(super) struct Accepted {
    pub(super) alpha: f64,
    pub(super) point: Point,
    pub(super) norm: f64,
    pub(super) r_z: Vec<f64>,
}

impl<O: Oracle> Newton<O> {
    /// Factorises `K` (in `self.data`), its Hessian block shifted by `delta I` where that is
    /// needed for the inertia of a minimum (IPOPT's inertia correction: the step is then a
    /// descent direction of the barrier problem where the Hessian is not convex along the
    /// rows, which the tyre and look-ahead rows make it, instead of heading for a saddle).
    pub(super) fn factor_with_inertia(&mut self) -> Result<(), Failure> {
        let mut last = self.kkt.factor_positive(&self.data);
        if last == Ok(true) {
            return Ok(());
        }
        let mut delta = if self.delta == 0.0 { DELTA0 } else { (DELTA_DOWN * self.delta).max(DELTA_MIN) };
        let mut applied = 0.0;
        loop {
            for &k in self.assembly.diagonal() {
                self.data[k] += delta - applied;
            }
            applied = delta;
            self.work.corrections += 1;
            last = self.kkt.factor_positive(&self.data);
            if last == Ok(true) {
                self.delta = delta;
                return Ok(());
            }
            delta *= if self.delta == 0.0 { DELTA_UP_FIRST } else { DELTA_UP };
            if delta > DELTA_MAX {
                let why = last.err().unwrap_or_else(|| "no shift of the Hessian gives it the inertia of a minimum".into());
                return Err(Failure::Singular(format!("KKT matrix is singular: {why}")));
            }
        }
    }

    /// Backtracking from the fraction-to-boundary step: the step it accepts, or `None`.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn line_search(&mut self, pt: &Point, lam: &[f64], s: &[f64], beta_t: &[f64], norm: f64,
                   step: (&[f64], &[f64], &[f64]), nu: f64, mu: f64, p: &[f64], zc: &[f64])
                   -> Result<Option<Accepted>, Failure> {
        let (dz, dlam, ds) = step;
        let l1 = |pt: &Point, s: &[f64]| -> f64 {
            pt.h_eq.iter().map(|h| h.abs()).sum::<f64>() + pt.d.iter().zip(s).map(|(d, s)| (d - s).abs()).sum::<f64>()
        };
        let log_s = |s: &[f64]| s.iter().map(|v| v.ln()).sum::<f64>();
        // The merit and its slope at `pt`, computed at the first trial that the residual's
        // decrease does not accept (their logarithms are most of a trial's own work).
        let mut at_pt = None;
        let merit_slope = || {
            let infeas = l1(pt, s);
            let slope = pt.grad0.iter().zip(dz).map(|(g, d)| g * d).sum::<f64>()
                - mu * ds.iter().zip(s).map(|(d, s)| d / s).sum::<f64>() - nu * infeas;
            (pt.f0 - mu * log_s(s) + nu * infeas, slope)
        };
        let longest = step_to_boundary(s, ds);
        let mut alpha = longest;
        let mut trial = self.blank();
        while alpha >= 1e-8 * longest {
            trial.z.iter_mut().zip(pt.z.iter().zip(dz)).for_each(|(o, (z, d))| *o = z + alpha * d);
            match self.evaluate(trial, p, zc)? {
                Some(t) => {
                    let s_t: Vec<f64> = s.iter().zip(ds).map(|(s, d)| s + alpha * d).collect();
                    let lam_t: Vec<f64> = lam.iter().zip(dlam).map(|(l, d)| l + alpha * d).collect();
                    let r_z = self.stationarity(&t, &lam_t, beta_t).0;
                    let t_norm = self.ip_norm(&r_z, &t, &s_t, beta_t, mu);
                    let accept = t_norm <= (1.0 - 1e-4 * alpha) * norm || {
                        let (merit, slope) = *at_pt.get_or_insert_with(merit_slope);
                        slope < 0.0 && t.f0 - mu * log_s(&s_t) + nu * l1(&t, &s_t) <= merit + 1e-4 * alpha * slope
                    };
                    if accept {
                        return Ok(Some(Accepted { alpha, point: t, norm: t_norm, r_z }));
                    }
                    trial = t;
                }
                None => trial = self.blank(),
            }
            alpha /= 2.0;
        }
        self.spare = Some(trial);
        Ok(None)
    }
}
