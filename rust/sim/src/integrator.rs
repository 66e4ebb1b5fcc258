//! Discretisation `x_{k+1} = x_k + g(x_k, u_k; eta)`: RK4 over `dt` with `M` equal sub-steps and
//! a zero-order hold on `u`, plus its exact Jacobians by forward-mode dual numbers.

use crate::dual::{Dual, Scalar};
use crate::vehicle::{dynamics, validate_eta, Eta, Input, State, VehicleParams, NETA, NU, NX};

/// `x` advanced by `dt` with `m` RK4 sub-steps (the model the MPCC and the MHE use).
#[inline(always)]
pub fn rk4<T: Scalar>(
    p: &VehicleParams,
    x: &State<T>,
    u: &Input<T>,
    eta: &Eta<T>,
    dt: f64,
    m: usize,
) -> State<T> {
    let mut x = *x;
    for _ in 0..m {
        x = rk4_substep(p, &x, u, eta, dt / m as f64);
    }
    x
}

#[inline(always)]
fn axpy<T: Scalar>(x: &State<T>, a: f64, k: &State<T>) -> State<T> {
    let a = T::splat(a);
    let mut r = *x;
    for i in 0..NX {
        r[i] = x[i] + a * k[i];
    }
    r
}

/// One classical Runge–Kutta step of length `h`.
#[inline(always)]
pub fn rk4_substep<T: Scalar>(p: &VehicleParams, x: &State<T>, u: &Input<T>, eta: &Eta<T>, h: f64) -> State<T> {
    let k1 = dynamics(p, x, u, eta);
    let k2 = dynamics(p, &axpy(x, 0.5 * h, &k1), u, eta);
    let k3 = dynamics(p, &axpy(x, 0.5 * h, &k2), u, eta);
    let k4 = dynamics(p, &axpy(x, h, &k3), u, eta);
    let (h6, two) = (T::splat(h / 6.0), T::splat(2.0));
    let mut r = *x;
    for i in 0..NX {
        r[i] = x[i] + h6 * (k1[i] + two * k2[i] + two * k3[i] + k4[i]);
    }
    r
}

/// One plant sub-step: RK4, then the physical limits a real car cannot cross (no reversing,
/// steering angle at its stop). Used identically by `Sim` and `BatchSim`.
#[inline(always)]
pub fn plant_substep<T: Scalar>(p: &VehicleParams, x: &State<T>, u: &Input<T>, eta: &Eta<T>, h: f64) -> State<T> {
    let mut r = rk4_substep(p, x, u, eta, h);
    r[3] = r[3].max(T::splat(0.0));
    r[6] = r[6].max(T::splat(-p.delta_max)).min(T::splat(p.delta_max));
    r
}

/// `g` and its Jacobians `dg/dx` (7×7), `dg/du` (7×2), `dg/deta` (7×7), row-major `[row][col]`.
#[derive(Clone, Debug)]
pub struct StepJacobian {
    pub g: [f64; NX],
    pub dg_dx: [[f64; NX]; NX],
    pub dg_du: [[f64; NU]; NX],
    pub dg_deta: [[f64; NETA]; NX],
}

const ND: usize = NX + NU + NETA;

/// Checks a discretisation from outside: `dt` (s) finite and > 0, at least one sub-step.
pub fn check_step(dt: f64, substeps: usize) -> Result<(), String> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(format!("dt must be finite and > 0, got {dt}"));
    }
    if substeps == 0 {
        return Err("substeps must be >= 1".into());
    }
    Ok(())
}

/// `g(x, u; eta) = rk4(x, u; eta) - x` with exact Jacobians (one dual-number evaluation).
pub fn step_jacobian(
    p: &VehicleParams,
    x: &State<f64>,
    u: &Input<f64>,
    eta: &Eta<f64>,
    dt: f64,
    m: usize,
) -> StepJacobian {
    let xd: State<Dual<ND>> = std::array::from_fn(|i| Dual::variable(x[i], i));
    let ud: Input<Dual<ND>> = std::array::from_fn(|i| Dual::variable(u[i], NX + i));
    let ed: Eta<Dual<ND>> = std::array::from_fn(|i| Dual::variable(eta[i], NX + NU + i));
    let next = rk4(p, &xd, &ud, &ed, dt, m);
    let mut j = StepJacobian {
        g: [0.0; NX],
        dg_dx: [[0.0; NX]; NX],
        dg_du: [[0.0; NU]; NX],
        dg_deta: [[0.0; NETA]; NX],
    };
    for r in 0..NX {
        j.g[r] = next[r].v - x[r];
        for c in 0..NX {
            j.dg_dx[r][c] = next[r].d[c] - if r == c { 1.0 } else { 0.0 };
        }
        for c in 0..NU {
            j.dg_du[r][c] = next[r].d[NX + c];
        }
        for c in 0..NETA {
            j.dg_deta[r][c] = next[r].d[NX + NU + c];
        }
    }
    j
}

/// `step_jacobian` of `n` samples, each output row-major and sample after sample: `g` (`n × 7`),
/// `dg_dx` (`n × 7 × 7`), `dg_du` (`n × 7 × 2`), `dg_deta` (`n × 7 × 7`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Jacobians {
    pub g: Vec<f64>,
    pub dg_dx: Vec<f64>,
    pub dg_du: Vec<f64>,
    pub dg_deta: Vec<f64>,
}

/// `step_jacobian` for each sample of `x` (`n × 7`) and `u` (`n × 2`), row-major, with `eta`
/// one row of 7 shared by every sample or `n × 7`, one per sample. Errors name the first
/// non-finite `x`/`u` value or the first sample with an invalid `eta` (`validate_eta`).
/// Precondition: `p` valid and `check_step(dt, m)` passed.
pub fn step_jacobians(p: &VehicleParams, x: &[f64], u: &[f64], eta: &[f64], dt: f64, m: usize) -> Result<Jacobians, String> {
    let n = x.len() / NX;
    if x.len() != n * NX || u.len() != n * NU || (eta.len() != NETA && eta.len() != n * NETA) {
        return Err(format!("x, u and eta must hold {n} samples of 7, 2 and 7 values (eta: or one of 7), got {}, {} and {}",
                           x.len(), u.len(), eta.len()));
    }
    let shared_eta = eta.len() == NETA;
    if let Some(i) = x.iter().chain(u).position(|v| !v.is_finite()) {
        return Err(format!("x/u value {i} is not finite"));
    }
    for (k, row) in eta.chunks_exact(NETA).enumerate() {
        validate_eta(&std::array::from_fn(|i| row[i])).map_err(|m| format!("sample {k}: {m}"))?;
    }
    let mut out = Jacobians {
        g: Vec::with_capacity(n * NX),
        dg_dx: Vec::with_capacity(n * NX * NX),
        dg_du: Vec::with_capacity(n * NX * NU),
        dg_deta: Vec::with_capacity(n * NX * NETA),
    };
    for k in 0..n {
        let xs: State<f64> = std::array::from_fn(|i| x[k * NX + i]);
        let us: Input<f64> = std::array::from_fn(|i| u[k * NU + i]);
        let off = if shared_eta { 0 } else { k * NETA };
        let es: Eta<f64> = std::array::from_fn(|i| eta[off + i]);
        let j = step_jacobian(p, &xs, &us, &es, dt, m);
        out.g.extend_from_slice(&j.g);
        out.dg_dx.extend(j.dg_dx.iter().flatten());
        out.dg_du.extend(j.dg_du.iter().flatten());
        out.dg_deta.extend(j.dg_deta.iter().flatten());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::eta_from_mu;

    fn g(p: &VehicleParams, x: &[f64; 7], u: &[f64; 2], e: &[f64; 7]) -> [f64; 7] {
        let n = rk4(p, x, u, e, 0.05, 4);
        std::array::from_fn(|i| n[i] - x[i])
    }

    #[test]
    fn jacobians_match_central_differences() {
        let p = VehicleParams::default();
        let states = [
            [1.0, 2.0, 0.4, 12.0, 0.3, 0.25, 0.08],
            [0.0, 0.0, -2.0, 30.0, -0.8, -0.4, -0.15],
            [5.0, -1.0, 1.0, 1.0, 0.05, 0.1, 0.3], // inside the kinematic blend
        ];
        for (k, x) in states.iter().enumerate() {
            let u = [0.2, 2500.0 - 1000.0 * k as f64];
            let e = eta_from_mu(0.7 + 0.2 * k as f64);
            let j = step_jacobian(&p, x, &u, &e, 0.05, 4);
            let g0 = g(&p, x, &u, &e);
            for r in 0..NX {
                assert!((j.g[r] - g0[r]).abs() < 1e-14 * (1.0 + g0[r].abs()));
            }
            let check = |analytic: f64, plus: [f64; 7], minus: [f64; 7], r: usize, h: f64, what: &str| {
                let fd = (plus[r] - minus[r]) / (2.0 * h);
                let tol = 1e-6 * (1.0 + fd.abs());
                assert!((analytic - fd).abs() < tol, "{what} row {r}: {analytic} vs {fd} (state {k})");
            };
            for c in 0..NX {
                let h = 1e-6 * (1.0 + x[c].abs());
                let (mut xp, mut xm) = (*x, *x);
                xp[c] += h;
                xm[c] -= h;
                let (gp, gm) = (g(&p, &xp, &u, &e), g(&p, &xm, &u, &e));
                // g = x_next - x, so the finite difference of g already subtracts the identity.
                for r in 0..NX {
                    check(j.dg_dx[r][c], gp, gm, r, h, "dg/dx");
                }
            }
            for c in 0..NU {
                let h = 1e-6 * (1.0 + u[c].abs());
                let (mut up, mut um) = (u, u);
                up[c] += h;
                um[c] -= h;
                let (gp, gm) = (g(&p, x, &up, &e), g(&p, x, &um, &e));
                for r in 0..NX {
                    check(j.dg_du[r][c], gp, gm, r, h, "dg/du");
                }
            }
            for c in 0..NETA {
                let h = 1e-6 * (1.0 + e[c].abs());
                let (mut ep, mut em) = (e, e);
                ep[c] += h;
                em[c] -= h;
                let (gp, gm) = (g(&p, x, &u, &ep), g(&p, x, &u, &em));
                for r in 0..NX {
                    check(j.dg_deta[r][c], gp, gm, r, h, "dg/deta");
                }
            }
        }
    }

    #[test]
    fn batch_jacobians_are_the_samples_jacobians() {
        let p = VehicleParams::default();
        let x = [1.0, 2.0, 0.4, 12.0, 0.3, 0.25, 0.08, 0.0, 0.0, -2.0, 30.0, -0.8, -0.4, -0.15];
        let u = [0.2, 2500.0, -0.1, -800.0];
        let (e0, e1) = (eta_from_mu(0.7), eta_from_mu(1.1));
        let per_sample: Vec<f64> = e0.iter().chain(&e1).copied().collect();
        for (eta, rows) in [(&per_sample[..], [e0, e1]), (&e0[..], [e0, e0])] {
            let b = step_jacobians(&p, &x, &u, eta, 0.05, 3).unwrap();
            assert_eq!((b.g.len(), b.dg_dx.len(), b.dg_du.len(), b.dg_deta.len()), (14, 98, 28, 98));
            for k in 0..2 {
                let xs: [f64; NX] = std::array::from_fn(|i| x[k * NX + i]);
                let j = step_jacobian(&p, &xs, &[u[2 * k], u[2 * k + 1]], &rows[k], 0.05, 3);
                assert_eq!(&b.g[k * NX..][..NX], &j.g[..]);
                assert_eq!(b.dg_dx[k * 49..][..49], j.dg_dx.concat()[..]);
                assert_eq!(b.dg_du[k * 14..][..14], j.dg_du.concat()[..]);
                assert_eq!(b.dg_deta[k * 49..][..49], j.dg_deta.concat()[..]);
            }
        }
        assert_eq!(step_jacobians(&p, &[], &[], &e0, 0.05, 1).unwrap(), Jacobians::default());
    }

    #[test]
    fn batch_jacobians_refuse_bad_samples() {
        let p = VehicleParams::default();
        let x = [0.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0];
        let e = eta_from_mu(1.0);
        assert!(step_jacobians(&p, &x, &[0.0], &e, 0.05, 1).unwrap_err().contains("must hold 1 samples"));
        assert_eq!(step_jacobians(&p, &x, &[0.0, f64::NAN], &e, 0.05, 1).unwrap_err(), "x/u value 8 is not finite");
        let mut bad = e;
        bad[0] = -1.0;
        assert!(step_jacobians(&p, &x, &[0.0, 0.0], &bad, 0.05, 1).unwrap_err().starts_with("sample 0: eta.Dr"));
        assert!(check_step(0.0, 1).unwrap_err().starts_with("dt must be finite"));
        assert_eq!(check_step(0.05, 0).unwrap_err(), "substeps must be >= 1");
        assert!(check_step(0.05, 1).is_ok());
    }

    #[test]
    fn straight_coast_decelerates_by_rolling_and_drag() {
        let p = VehicleParams::default();
        let e = eta_from_mu(1.2);
        let vx = 20.0;
        let x = [0.0, 0.0, 0.0, vx, 0.0, 0.0, 0.0];
        let f = dynamics(&p, &x, &[0.0, 0.0], &e);
        let expect = -(p.cr0 + p.cr2 * vx * vx) / p.m;
        assert!((f[3] - expect).abs() < 1e-15, "{} vs {}", f[3], expect);
        // Over one second of coasting (closed form of dv/dt = -(a + b v²)).
        let mut s = x;
        for _ in 0..20 {
            s = rk4(&p, &s, &[0.0, 0.0], &e, 0.05, 10);
        }
        let (a, b) = (p.cr0 / p.m, p.cr2 / p.m);
        let k = (a * b).sqrt();
        let v1 = (a / b).sqrt() * ((vx * (b / a).sqrt()).atan() - k * 1.0).tan();
        assert!((s[3] - v1).abs() < 1e-9, "{} vs {}", s[3], v1);
        assert!(s[4].abs() < 1e-15 && s[5].abs() < 1e-15);
    }

    /// Steady cornering at small lateral acceleration: with linear tyres (cornering stiffness
    /// C_alpha = B C D Fz) the yaw rate for a given steering angle follows the classic
    /// understeer-gradient formula r = vx delta / (L + K vx²).
    #[test]
    fn steady_circle_matches_linear_tyre_prediction() {
        let p = VehicleParams::default();
        let e = eta_from_mu(1.2);
        let (vx0, delta) = (10.0, 0.01);
        let mut x = [0.0, 0.0, 0.0, vx0, 0.0, 0.0, delta];
        // Hold the speed with the drive force that balances the resistance.
        for _ in 0..400 {
            let fa = (p.cr0 + p.cr2 * x[3] * x[3] + p.m * (vx0 - x[3]) * 2.0) / e[6];
            x = rk4(&p, &x, &[0.0, fa], &e, 0.05, 10);
        }
        let (fzf, fzr) = p.axle_loads();
        let (cf, cr) = (e[3] * e[4] * e[5] * fzf, e[0] * e[1] * e[2] * fzr);
        let l = p.wheelbase();
        let k_us = p.m * (p.lr * cr - p.lf * cf) / (l * cf * cr);
        let r_pred = x[3] * delta / (l + k_us * x[3] * x[3]);
        assert!((x[5] - r_pred).abs() < 2e-3 * r_pred.abs(), "r {} vs {}", x[5], r_pred);
        let ay = x[3] * x[5];
        assert!(ay < 0.5, "lateral acceleration {ay} should be small");
    }
}
