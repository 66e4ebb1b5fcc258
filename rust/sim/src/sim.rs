//! One car on a track with a surface map: the plant of every closed loop.
//!
//! A control step holds the input for `dt` (zero-order hold), saturates it to the actuator limits,
//! integrates the plant with `substeps` RK4 sub-steps on the `eta` of the surface under the car at
//! the start of the step, then updates the progress, lap count, lap times and crash flag.

use crate::integrator::{check_step, plant_substep};
use crate::surface::SurfaceMap;
use crate::track::Track;
use crate::vehicle::{eta_from_mu, Eta, Input, State, VehicleParams, NX};
use std::sync::Arc;

#[derive(Clone, Debug, PartialEq)]
pub struct SimConfig {
    /// Control period, s.
    pub dt: f64,
    /// Plant RK4 sub-steps per control period.
    pub substeps: usize,
    /// Crash threshold on |lateral offset|, m; `None` uses the track's own width on each side.
    pub half_width: Option<f64>,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig { dt: 0.05, substeps: 10, half_width: None }
    }
}

impl SimConfig {
    /// Checks `dt` and `substeps` (`integrator::check_step`) and that `half_width` is finite and
    /// > 0 where given.
    pub fn validate(&self) -> Result<(), String> {
        check_step(self.dt, self.substeps)?;
        if let Some(w) = self.half_width {
            if !(w.is_finite() && w > 0.0) {
                return Err(format!("half_width must be finite and > 0, got {w}"));
            }
        }
        Ok(())
    }
}

/// What one control step did.
#[derive(Clone, Debug, PartialEq)]
pub struct StepInfo {
    pub state: State<f64>,
    /// Progress within the lap, `[0, L)`.
    pub theta: f64,
    /// Total progress since the start, m (laps × L + theta, minus the start).
    pub progress: f64,
    pub lateral_offset: f64,
    pub laps: usize,
    pub lap_completed: bool,
    pub crashed: bool,
    /// The input actually applied, and whether each component was clipped.
    pub applied: Input<f64>,
    pub saturated: [bool; 2],
    pub mu: f64,
}

/// Validates a state: finite, and not reversing (vx >= 0).
pub fn validate_state(x: &State<f64>) -> Result<(), String> {
    const NAMES: [&str; NX] = ["X", "Y", "phi", "vx", "vy", "r", "delta"];
    for (name, v) in NAMES.iter().zip(x) {
        if !v.is_finite() {
            return Err(format!("state.{name} is not finite ({v})"));
        }
    }
    if x[3] < 0.0 {
        return Err(format!("state.vx must be >= 0 (the car does not reverse), got {}", x[3]));
    }
    Ok(())
}

/// Where a car starts: `(x0, theta0)` as given, or without `x0` at rest on the start line
/// (`theta = 0`), heading along the tangent (`theta0` is then ignored).
pub fn start(track: &Track, x0: Option<State<f64>>, theta0: Option<f64>) -> (State<f64>, Option<f64>) {
    match x0 {
        Some(x) => (x, theta0),
        None => (track.start_state(0.0, 0.0).expect("theta 0 and vx 0 are valid"), Some(0.0)),
    }
}

/// The bookkeeping of one car, shared by `Sim` and `BatchSim` so that both step identically.
#[derive(Clone, Debug)]
pub struct Car {
    pub state: State<f64>,
    pub theta: f64,
    pub progress: f64,
    pub time: f64,
    pub laps: usize,
    pub lap_times: Vec<f64>,
    last_crossing: f64,
    pub crashed: bool,
    pub crash_progress: Option<f64>,
    pub surface: SurfaceMap,
    /// Fixed plant `eta` instead of the surface map's.
    pub eta_override: Option<Eta<f64>>,
}

impl Car {
    pub fn new(track: &Track, surface: SurfaceMap, state: State<f64>, theta0: Option<f64>) -> Result<Car, String> {
        validate_state(&state)?;
        surface.validate_for_length(track.length())?;
        let theta = match theta0 {
            Some(t) if t.is_finite() => track.project(state[0], state[1], t),
            Some(t) => return Err(format!("theta0 is not finite ({t})")),
            None => track.project_global(state[0], state[1]),
        };
        Ok(Car {
            state,
            theta,
            progress: 0.0,
            time: 0.0,
            laps: 0,
            lap_times: Vec::new(),
            last_crossing: 0.0,
            crashed: false,
            crash_progress: None,
            surface,
            eta_override: None,
        })
    }

    pub fn mu(&self) -> f64 {
        self.surface.mu_at(self.theta)
    }

    /// The plant's `eta` for the coming step.
    pub fn eta(&self) -> Eta<f64> {
        self.eta_override.unwrap_or_else(|| eta_from_mu(self.mu()))
    }

    /// Clips `u` to the actuator limits, including the steering stop over the coming step.
    pub fn saturate(&self, p: &VehicleParams, dt: f64, u: &Input<f64>) -> Result<(Input<f64>, [bool; 2]), String> {
        if !u[0].is_finite() || !u[1].is_finite() {
            return Err(format!("input must be finite, got [ddelta={}, Fa={}]", u[0], u[1]));
        }
        let delta = self.state[6];
        let lo = (-p.ddelta_max).max((-p.delta_max - delta) / dt);
        let hi = p.ddelta_max.min((p.delta_max - delta) / dt);
        let ddelta = u[0].clamp(lo.min(hi), hi.max(lo));
        let fa = u[1].clamp(-p.fa_max(), p.fa_max());
        Ok(([ddelta, fa], [ddelta != u[0], fa != u[1]]))
    }

    /// Records a new plant state: progress, laps (with the crossing time interpolated inside
    /// the step), lateral offset and crash.
    pub fn advance(&mut self, track: &Track, cfg: &SimConfig, next: State<f64>, applied: Input<f64>, saturated: [bool; 2], mu: f64) -> StepInfo {
        let length = track.length();
        let theta = track.project(next[0], next[1], self.theta);
        let mut dtheta = theta - self.theta;
        if dtheta > 0.5 * length {
            dtheta -= length;
        } else if dtheta < -0.5 * length {
            dtheta += length;
        }
        let (p0, p1) = (self.progress, self.progress + dtheta);
        let t0 = self.time;
        self.state = next;
        self.theta = theta;
        self.progress = p1;
        self.time = t0 + cfg.dt;
        let mut lap_completed = false;
        while p1 >= (self.laps + 1) as f64 * length {
            let target = (self.laps + 1) as f64 * length;
            let crossing = t0 + cfg.dt * ((target - p0) / (p1 - p0)).clamp(0.0, 1.0);
            self.lap_times.push(crossing - self.last_crossing);
            self.last_crossing = crossing;
            self.laps += 1;
            lap_completed = true;
        }
        let offset = track.lateral_offset(next[0], next[1], theta);
        let limit = cfg.half_width.unwrap_or_else(|| {
            let (wl, wr) = track.widths(theta);
            if offset > 0.0 {
                wl
            } else {
                wr
            }
        });
        if offset.abs() > limit && !self.crashed {
            self.crashed = true;
            self.crash_progress = Some(p1);
        }
        StepInfo {
            state: next,
            theta,
            progress: p1,
            lateral_offset: offset,
            laps: self.laps,
            lap_completed,
            crashed: self.crashed,
            applied,
            saturated,
            mu,
        }
    }
}

/// One simulated car.
#[derive(Clone, Debug)]
pub struct Sim {
    pub track: Arc<Track>,
    pub params: VehicleParams,
    pub cfg: SimConfig,
    pub car: Car,
}

impl Sim {
    pub fn new(track: Arc<Track>, surface: SurfaceMap, params: VehicleParams, cfg: SimConfig, x0: State<f64>, theta0: Option<f64>) -> Result<Sim, String> {
        params.validate()?;
        cfg.validate()?;
        let car = Car::new(&track, surface, x0, theta0)?;
        Ok(Sim { track, params, cfg, car })
    }

    /// Restarts from `x0` (progress, laps, time and crash cleared).
    pub fn reset(&mut self, x0: State<f64>, theta0: Option<f64>) -> Result<(), String> {
        let mut car = Car::new(&self.track, self.car.surface.clone(), x0, theta0)?;
        car.eta_override = self.car.eta_override;
        self.car = car;
        Ok(())
    }

    /// Replaces the surface under the car from the next step on (grip that changes during a
    /// race: a zone that appears, dries or moves); checked against the lap as in `new`.
    pub fn set_surface(&mut self, surface: SurfaceMap) -> Result<(), String> {
        surface.validate_for_length(self.track.length())?;
        self.car.surface = surface;
        Ok(())
    }

    pub fn step(&mut self, u: &Input<f64>) -> Result<StepInfo, String> {
        let (applied, saturated) = self.car.saturate(&self.params, self.cfg.dt, u)?;
        let (mu, eta) = (self.car.mu(), self.car.eta());
        let h = self.cfg.dt / self.cfg.substeps as f64;
        let mut x = self.car.state;
        for _ in 0..self.cfg.substeps {
            x = plant_substep(&self.params, &x, &applied, &eta, h);
        }
        Ok(self.car.advance(&self.track, &self.cfg, x, applied, saturated, mu))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square() -> Track {
        let (x, y, w) = ([0.0, 10.0, 10.0, 0.0], [0.0, 0.0, 10.0, 10.0], [2.0; 4]);
        Track::new(&x, &y, &w, &w, 1.0).unwrap()
    }

    #[test]
    fn start_defaults_to_the_start_line_at_rest() {
        let track = square();
        let (x0, theta0) = start(&track, None, Some(3.0));
        assert_eq!((x0, theta0), (track.start_state(0.0, 0.0).unwrap(), Some(0.0)));
        let given = [1.0, 0.5, 0.1, 4.0, 0.0, 0.0, 0.0];
        assert_eq!(start(&track, Some(given), None), (given, None));
        assert_eq!(start(&track, Some(given), Some(2.0)), (given, Some(2.0)));
    }

    #[test]
    fn a_new_surface_holds_from_the_next_step_and_is_checked_against_the_lap() {
        let track = Arc::new(square());
        let dry = SurfaceMap::uniform(1.2).unwrap();
        let x0 = track.start_state(0.0, 2.0).unwrap();
        let mut sim = Sim::new(track.clone(), dry, VehicleParams::default(), SimConfig::default(), x0, Some(0.0)).unwrap();
        assert_eq!(sim.step(&[0.0, 0.0]).unwrap().mu, 1.2);
        sim.set_surface(SurfaceMap::uniform(0.6).unwrap()).unwrap();
        assert_eq!(sim.step(&[0.0, 0.0]).unwrap().mu, 0.6);
        let beyond = SurfaceMap::new(1.2, &[crate::surface::Zone { start: 1.0, end: 1e3, mu: 0.5 }]).unwrap();
        assert!(sim.set_surface(beyond).is_err());
        assert_eq!(sim.car.mu(), 0.6);
    }

    #[test]
    fn config_checks_the_step_and_the_crash_width() {
        assert!(SimConfig::default().validate().is_ok());
        let bad = |dt, substeps, half_width| SimConfig { dt, substeps, half_width }.validate().unwrap_err();
        assert!(bad(-0.05, 10, None).starts_with("dt must be finite and > 0"));
        assert_eq!(bad(0.05, 0, None), "substeps must be >= 1");
        assert!(bad(0.05, 10, Some(0.0)).starts_with("half_width must be finite and > 0"));
    }
}
