//! `N` independent cars stepped together: each car has its own state, surface map and optional
//! fixed `eta`. Cars are integrated `LANES` at a time in structure-of-arrays registers (the same
//! generic model code evaluated on `Lanes<LANES>`), groups of cars run in parallel with rayon, and
//! the result of every car is bit-for-bit what `Sim` gives for it alone.

use crate::integrator::plant_substep;
use crate::math::Lanes;
use crate::sim::{Car, SimConfig};
use crate::simd::{self, Simd};
use crate::surface::SurfaceMap;
use crate::track::Track;
use crate::vehicle::{validate_eta, Eta, Input, State, VehicleParams, NETA, NU, NX};
use rayon::prelude::*;
use std::sync::Arc;

/// Cars integrated together in one structure-of-arrays pack.
pub const LANES: usize = 8;

/// The cars of one batch: the same track, vehicle and discretisation for all.
#[derive(Clone, Debug)]
pub struct BatchSim {
    pub track: Arc<Track>,
    pub params: VehicleParams,
    pub cfg: SimConfig,
    pub cars: Vec<Car>,
}

/// Per-step outputs of a rollout of `n` cars over `k` steps, car-major.
#[derive(Clone, Debug, Default)]
pub struct Rollout {
    /// `n × (k+1) × 7`: the initial state, then the state after each step.
    pub states: Vec<f64>,
    /// `n × k` each.
    pub theta: Vec<f64>,
    pub lateral_offset: Vec<f64>,
    pub crashed: Vec<bool>,
}

/// What one step of every car did: `states` (`n × 7`, after the step), `theta`,
/// `lateral_offset` and `crashed` (`n` each).
#[derive(Clone, Debug, Default)]
pub struct Step {
    pub states: Vec<f64>,
    pub theta: Vec<f64>,
    pub lateral_offset: Vec<f64>,
    pub crashed: Vec<bool>,
}

/// The fixed plant `eta` of each car from rows of 7 values (`n × 7`, row-major): a row of NaN
/// only means none (the car drives on its surface map's `eta(mu)`); any other row must be a
/// valid `eta` (`validate_eta`), else the error names the row.
pub fn eta_overrides(rows: &[f64]) -> Result<Vec<Option<Eta<f64>>>, String> {
    if !rows.len().is_multiple_of(NETA) {
        return Err(format!("etas must hold rows of 7 values, got {} values", rows.len()));
    }
    rows.chunks_exact(NETA)
        .enumerate()
        .map(|(i, c)| {
            let row: Eta<f64> = std::array::from_fn(|j| c[j]);
            if row.iter().all(|v| v.is_nan()) {
                return Ok(None);
            }
            validate_eta(&row).map(|_| Some(row)).map_err(|m| format!("etas row {i}: {m}"))
        })
        .collect()
}

impl BatchSim {
    /// One car per entry of `x0`, with its surface map, fixed `eta` (`None`: the surface map's)
    /// and `theta0` (the seed of its first projection; `None`: a global search). Errors name
    /// the first bad car, or say why `ADMPCC_SIMD` cannot be used (`simd`).
    pub fn new(
        track: Arc<Track>,
        surfaces: Vec<SurfaceMap>,
        etas: Vec<Option<Eta<f64>>>,
        params: VehicleParams,
        cfg: SimConfig,
        x0: &[State<f64>],
        theta0: Option<&[f64]>,
    ) -> Result<BatchSim, String> {
        params.validate()?;
        cfg.validate()?;
        simd::selected()?;
        let n = x0.len();
        if n == 0 {
            return Err("a batch needs at least one car".into());
        }
        if surfaces.len() != n || etas.len() != n || theta0.is_some_and(|t| t.len() != n) {
            return Err(format!("batch of {n} cars: surfaces, etas and theta0 must have {n} entries each"));
        }
        let cars = x0
            .iter()
            .zip(surfaces)
            .zip(etas)
            .enumerate()
            .map(|(i, ((x, s), e))| {
                let mut car = Car::new(&track, s, *x, theta0.map(|t| t[i])).map_err(|m| format!("car {i}: {m}"))?;
                car.eta_override = e;
                Ok(car)
            })
            .collect::<Result<Vec<_>, String>>()?;
        Ok(BatchSim { track, params, cfg, cars })
    }

    pub fn len(&self) -> usize {
        self.cars.len()
    }

    pub fn is_empty(&self) -> bool {
        self.cars.is_empty()
    }

    /// Applies `u` (`n × k × 2`, car-major) for `k` steps to every car (`k = 0`: no step, the
    /// states are the current ones). Each input is clipped to the actuator limits as `Sim::step`
    /// does; a non-finite one is an error naming its car, step and component.
    pub fn rollout(&mut self, u: &[f64], k: usize) -> Result<Rollout, String> {
        let n = self.cars.len();
        if u.len() != n * k * NU {
            return Err(format!("inputs must have shape ({n}, {k}, 2), got {} values", u.len()));
        }
        if k == 0 {
            return Ok(Rollout { states: self.cars.iter().flat_map(|c| c.state).collect(), ..Rollout::default() });
        }
        if let Some(i) = u.iter().position(|v| !v.is_finite()) {
            return Err(format!(
                "input of car {}, step {}, component {} is not finite ({})",
                i / (k * NU),
                (i / NU) % k,
                ["ddelta", "Fa"][i % NU],
                u[i]
            ));
        }
        let mut out = Rollout {
            states: vec![0.0; n * (k + 1) * NX],
            theta: vec![0.0; n * k],
            lateral_offset: vec![0.0; n * k],
            crashed: vec![false; n * k],
        };
        let (track, params, cfg) = (&*self.track, &self.params, &self.cfg);
        self.cars
            .par_chunks_mut(LANES)
            .zip(u.par_chunks(LANES * k * NU))
            .zip(out.states.par_chunks_mut(LANES * (k + 1) * NX))
            .zip(out.theta.par_chunks_mut(LANES * k))
            .zip(out.lateral_offset.par_chunks_mut(LANES * k))
            .zip(out.crashed.par_chunks_mut(LANES * k))
            .for_each(|(((((cars, u), states), theta), offset), crashed)| {
                run_group(track, params, cfg, cars, u, k, states, theta, offset, crashed);
            });
        Ok(out)
    }

    /// Applies `u` (`n × 2`) for one step to every car (`rollout` with `k = 1`).
    pub fn step(&mut self, u: &[f64]) -> Result<Step, String> {
        let out = self.rollout(u, 1)?;
        let states = out.states.chunks_exact(2 * NX).flat_map(|c| c[NX..].iter().copied()).collect();
        Ok(Step { states, theta: out.theta, lateral_offset: out.lateral_offset, crashed: out.crashed })
    }
}

/// Rolls out up to `LANES` cars.
#[allow(clippy::too_many_arguments)]
fn run_group(
    track: &Track,
    p: &VehicleParams,
    cfg: &SimConfig,
    cars: &mut [Car],
    u: &[f64],
    k: usize,
    states: &mut [f64],
    theta: &mut [f64],
    offset: &mut [f64],
    crashed: &mut [bool],
) {
    let g = cars.len();
    for (c, car) in cars.iter().enumerate() {
        states[c * (k + 1) * NX..][..NX].copy_from_slice(&car.state);
    }
    let mut x = [[0.0; NX]; LANES];
    let mut us = [[0.0; NU]; LANES];
    let mut etas = [[0.0; NETA]; LANES];
    let mut meta = [([0.0; NU], [false; 2], 0.0); LANES];
    for step in 0..k {
        for lane in 0..LANES {
            // Lanes past the last car repeat car 0 so that every lane holds valid numbers.
            let c = if lane < g { lane } else { 0 };
            let car = &cars[c];
            let raw = [u[(c * k + step) * NU], u[(c * k + step) * NU + 1]];
            let (applied, sat) = car.saturate(p, cfg.dt, &raw).expect("inputs checked finite");
            x[lane] = car.state;
            us[lane] = applied;
            etas[lane] = car.eta();
            meta[lane] = (applied, sat, car.mu());
        }
        integrate(p, cfg.dt / cfg.substeps as f64, cfg.substeps, g, &mut x, &us, &etas);
        for (c, car) in cars.iter_mut().enumerate() {
            let (applied, sat, mu) = meta[c];
            let info = car.advance(track, cfg, x[c], applied, sat, mu);
            states[(c * (k + 1) + step + 1) * NX..][..NX].copy_from_slice(&info.state);
            theta[c * k + step] = info.theta;
            offset[c * k + step] = info.lateral_offset;
            crashed[c * k + step] = info.crashed;
        }
    }
}

/// `m` plant sub-steps of the first `g` cars of `x` at once, on the process's vector unit
/// (`simd::selected`: the widest the CPU has unless `ADMPCC_SIMD` says otherwise) and with the
/// narrowest lane pack that holds them (a lone car runs on plain `f64`).
fn integrate(p: &VehicleParams, h: f64, m: usize, g: usize, x: &mut [State<f64>; LANES], u: &[Input<f64>; LANES], eta: &[Eta<f64>; LANES]) {
    // `BatchSim::new` refused an unusable choice, so the fallback is never taken.
    integrate_on(simd::selected().unwrap_or(Simd::Scalar), p, h, m, g, x, u, eta)
}

/// `integrate` on the path `simd`, which the CPU must support.
#[allow(clippy::too_many_arguments)]
fn integrate_on(simd: Simd, p: &VehicleParams, h: f64, m: usize, g: usize, x: &mut [State<f64>; LANES], u: &[Input<f64>; LANES], eta: &[Eta<f64>; LANES]) {
    debug_assert!(simd.available());
    match simd {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: the CPU supports the feature the function was compiled for.
        Simd::Avx512 => unsafe { integrate_avx512(p, h, m, g, x, u, eta) },
        #[cfg(target_arch = "x86_64")]
        // SAFETY: as above.
        Simd::Avx2 => unsafe { integrate_avx2(p, h, m, g, x, u, eta) },
        _ => integrate_any(p, h, m, g, x, u, eta),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn integrate_avx512(p: &VehicleParams, h: f64, m: usize, g: usize, x: &mut [State<f64>; LANES], u: &[Input<f64>; LANES], eta: &[Eta<f64>; LANES]) {
    integrate_any(p, h, m, g, x, u, eta)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn integrate_avx2(p: &VehicleParams, h: f64, m: usize, g: usize, x: &mut [State<f64>; LANES], u: &[Input<f64>; LANES], eta: &[Eta<f64>; LANES]) {
    integrate_any(p, h, m, g, x, u, eta)
}

#[inline(always)]
fn integrate_any(p: &VehicleParams, h: f64, m: usize, g: usize, x: &mut [State<f64>; LANES], u: &[Input<f64>; LANES], eta: &[Eta<f64>; LANES]) {
    match g {
        1 => {
            for _ in 0..m {
                x[0] = plant_substep(p, &x[0], &u[0], &eta[0], h);
            }
        }
        2..=4 => integrate_lanes::<4>(p, h, m, x, u, eta),
        _ => integrate_lanes::<LANES>(p, h, m, x, u, eta),
    }
}

#[inline(always)]
fn integrate_lanes<const L: usize>(p: &VehicleParams, h: f64, m: usize, x: &mut [State<f64>; LANES], u: &[Input<f64>; LANES], eta: &[Eta<f64>; LANES]) {
    let mut xs: [Lanes<L>; NX] = std::array::from_fn(|i| Lanes(std::array::from_fn(|l| x[l][i])));
    let us: [Lanes<L>; NU] = std::array::from_fn(|i| Lanes(std::array::from_fn(|l| u[l][i])));
    let es: [Lanes<L>; NETA] = std::array::from_fn(|i| Lanes(std::array::from_fn(|l| eta[l][i])));
    for _ in 0..m {
        xs = plant_substep(p, &xs, &us, &es, h);
    }
    for (l, xl) in x.iter_mut().take(L).enumerate() {
        for i in 0..NX {
            xl[i] = xs[i].0[l];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Sim;

    fn oval() -> Arc<Track> {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..40 {
            x.push(i as f64 * 5.0);
            y.push(0.0);
        }
        for i in 0..30 {
            let a = std::f64::consts::PI * (i as f64 / 30.0 - 0.5);
            x.push(200.0 + 40.0 * a.cos());
            y.push(40.0 + 40.0 * a.sin());
        }
        for i in 0..40 {
            x.push(200.0 - i as f64 * 5.0);
            y.push(80.0);
        }
        for i in 0..30 {
            let a = std::f64::consts::PI * (i as f64 / 30.0 + 0.5);
            x.push(40.0 * a.cos());
            y.push(40.0 + 40.0 * a.sin());
        }
        let n = x.len();
        Arc::new(Track::new(&x, &y, &vec![5.0; n], &vec![5.0; n], 1.0).unwrap())
    }

    #[test]
    fn batch_equals_single_cars_bit_for_bit() {
        let track = oval();
        for n in [1, 3, 13] {
            // 1 car runs on f64, 3 on padded 4-lane packs, 13 on a full and a padded 8-lane pack.
            check_batch_against_single(&track, n);
        }
    }

    fn check_batch_against_single(track: &Arc<Track>, n: usize) {
        let k = 120;
        let x0: Vec<State<f64>> = (0..n).map(|i| [10.0 + i as f64, 0.3 * i as f64 - 1.0, 0.0, 8.0 + i as f64, 0.0, 0.0, 0.0]).collect();
        let surf = |i: usize| SurfaceMap::new(1.2, &[crate::surface::Zone { start: 50.0 + i as f64, end: 150.0, mu: 0.6 }]).unwrap();
        let etas: Vec<Option<Eta<f64>>> = (0..n).map(|i| if i % 3 == 0 { Some(crate::vehicle::eta_from_mu(0.9)) } else { None }).collect();
        let mut u = vec![0.0; n * k * NU];
        for c in 0..n {
            for s in 0..k {
                u[(c * k + s) * NU] = 0.3 * ((s as f64) * 0.1 + c as f64).sin();
                u[(c * k + s) * NU + 1] = 2000.0 * ((s as f64) * 0.05).cos() - 400.0 * c as f64;
            }
        }
        let mut batch = BatchSim::new(track.clone(), (0..n).map(surf).collect(), etas.clone(), VehicleParams::default(), SimConfig::default(), &x0, None).unwrap();
        let out = batch.rollout(&u, k).unwrap();
        for c in 0..n {
            let mut sim = Sim::new(track.clone(), surf(c), VehicleParams::default(), SimConfig::default(), x0[c], None).unwrap();
            sim.car.eta_override = etas[c];
            for s in 0..k {
                let info = sim.step(&[u[(c * k + s) * NU], u[(c * k + s) * NU + 1]]).unwrap();
                let row = &out.states[(c * (k + 1) + s + 1) * NX..][..NX];
                for i in 0..NX {
                    assert_eq!(row[i].to_bits(), info.state[i].to_bits(), "car {c} step {s} state {i}");
                }
                assert_eq!(out.lateral_offset[c * k + s].to_bits(), info.lateral_offset.to_bits());
                assert_eq!(out.crashed[c * k + s], info.crashed);
            }
            assert_eq!(batch.cars[c].laps, sim.car.laps);
        }
    }

    #[test]
    fn every_simd_path_gives_the_same_bits() {
        let p = VehicleParams::default();
        let x: [State<f64>; LANES] = std::array::from_fn(|l| [l as f64, 0.5, 0.1 * l as f64, 6.0 + l as f64, 0.3, -0.2, 0.05]);
        let u: [Input<f64>; LANES] = std::array::from_fn(|l| [0.2 - 0.05 * l as f64, 1500.0 - 300.0 * l as f64]);
        let eta: [Eta<f64>; LANES] = std::array::from_fn(|l| crate::vehicle::eta_from_mu(0.6 + 0.08 * l as f64));
        for g in [1, 3, 8] {
            let mut want = x;
            integrate_on(Simd::Scalar, &p, 0.005, 10, g, &mut want, &u, &eta);
            for simd in Simd::ALL.into_iter().filter(|s| s.available()) {
                let mut got = x;
                integrate_on(simd, &p, 0.005, 10, g, &mut got, &u, &eta);
                assert_eq!(got.map(|s| s.map(f64::to_bits)), want.map(|s| s.map(f64::to_bits)), "{simd:?}, {g} cars");
            }
        }
    }

    #[test]
    fn rejects_bad_inputs_with_their_position() {
        let track = oval();
        let x0 = vec![[10.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0]; 2];
        let mut b = BatchSim::new(track, vec![SurfaceMap::uniform(1.0).unwrap(); 2], vec![None; 2], VehicleParams::default(), SimConfig::default(), &x0, None).unwrap();
        let mut u = vec![0.0; 2 * 3 * 2];
        u[2 * 3 + 2 * 2 + 1] = f64::NAN;
        let e = b.rollout(&u, 3).unwrap_err();
        assert!(e.contains("car 1, step 2, component Fa"), "{e}");
        assert!(b.rollout(&u[..5], 3).is_err());
    }

    #[test]
    fn step_is_a_rollout_of_one_step_and_zero_steps_change_nothing() {
        let track = oval();
        let x0 = vec![[10.0, 0.0, 0.0, 10.0, 0.0, 0.0, 0.0], [30.0, 1.0, 0.0, 12.0, 0.0, 0.0, 0.0]];
        let new = || BatchSim::new(track.clone(), vec![SurfaceMap::default(); 2], vec![None; 2], VehicleParams::default(), SimConfig::default(), &x0, None).unwrap();
        let (mut a, mut b) = (new(), new());
        let none = a.rollout(&[], 0).unwrap();
        assert_eq!(none.states, x0.concat());
        assert!(none.theta.is_empty() && none.lateral_offset.is_empty() && none.crashed.is_empty());
        let u = [0.1, 500.0, -0.1, 1000.0];
        let one = a.rollout(&u, 1).unwrap();
        let step = b.step(&u).unwrap();
        assert_eq!(step.states, [&one.states[NX..2 * NX], &one.states[3 * NX..]].concat());
        assert_eq!((step.theta, step.lateral_offset, step.crashed), (one.theta, one.lateral_offset, one.crashed));
        assert_eq!(a.cars[1].state, b.cars[1].state);
    }

    #[test]
    fn eta_rows_of_nan_mean_the_surface_map() {
        let e = crate::vehicle::eta_from_mu(0.9);
        let rows: Vec<f64> = [f64::NAN; NETA].iter().chain(&e).copied().collect();
        assert_eq!(eta_overrides(&rows).unwrap(), vec![None, Some(e)]);
        let mut partly = rows.clone();
        partly[3] = 1.0; // a row only partly NaN is an invalid eta, not "none"
        assert!(eta_overrides(&partly).unwrap_err().starts_with("etas row 0: eta."));
        let mut bad = rows;
        bad[NETA] = 0.0;
        assert!(eta_overrides(&bad).unwrap_err().starts_with("etas row 1: eta.Dr"));
        assert!(eta_overrides(&[1.0; 8]).is_err());
        assert!(eta_overrides(&[]).unwrap().is_empty());
    }
}
