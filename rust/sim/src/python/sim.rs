//! The plant: one car (`Sim`) and many in parallel (`BatchSim`).

use super::convert::{err, eta_arg, fixed, values, ArrayIn, ETA_DOC, INPUT_DOC, STATE_DOC};
use super::track::{surface_or_default, SurfaceMap, Track};
use super::vehicle::read_params;
use crate::batch::{eta_overrides, BatchSim as CoreBatch};
use crate::sim::{start, Sim as CoreSim, SimConfig, StepInfo};
use crate::surface::SurfaceMap as CoreSurface;
use crate::vehicle::{Eta, NETA, NU, NX};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

fn config(dt: f64, substeps: usize, half_width: Option<f64>) -> PyResult<SimConfig> {
    let c = SimConfig { dt, substeps, half_width };
    c.validate().map_err(err)?;
    Ok(c)
}

/// `Sim.step`'s dict (`StepInfo` in the stubs).
fn info_dict<'py>(py: Python<'py>, i: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("state", i.state.to_vec().into_pyarray(py))?;
    d.set_item("theta", i.theta)?;
    d.set_item("progress", i.progress)?;
    d.set_item("lateral_offset", i.lateral_offset)?;
    d.set_item("laps", i.laps)?;
    d.set_item("lap_completed", i.lap_completed)?;
    d.set_item("crashed", i.crashed)?;
    d.set_item("applied", i.applied.to_vec().into_pyarray(py))?;
    d.set_item("saturated", (i.saturated[0], i.saturated[1]))?;
    d.set_item("mu", i.mu)?;
    Ok(d)
}

/// One car on a track with a surface map (the plant).
#[pyclass(module = "admpcc._sim")]
pub(super) struct Sim {
    inner: CoreSim,
}

#[pymethods]
impl Sim {
    /// `x0` defaults to the start line (theta = 0) at rest; `half_width` overrides the track widths
    /// for the crash test; `substeps` plant RK4 sub-steps per control period `dt`.
    #[new]
    #[pyo3(signature = (track, surface=None, x0=None, theta0=None, params=None, dt=0.05, substeps=10, half_width=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(track: &Track, surface: Option<&SurfaceMap>, x0: Option<ArrayIn<'_>>, theta0: Option<f64>, params: Option<&Bound<'_, PyAny>>, dt: f64, substeps: usize, half_width: Option<f64>) -> PyResult<Self> {
        let x0 = x0.map(|a| fixed::<NX>(&a, "x0", STATE_DOC)).transpose()?;
        let (x0, theta0) = start(&track.inner, x0, theta0);
        let sim = CoreSim::new(track.inner.clone(), surface_or_default(surface), read_params(params)?, config(dt, substeps, half_width)?, x0, theta0).map_err(err)?;
        Ok(Sim { inner: sim })
    }

    /// Restarts from x0 (progress, laps, time and crash cleared).
    #[pyo3(signature = (x0, theta0=None))]
    fn reset(&mut self, x0: ArrayIn<'_>, theta0: Option<f64>) -> PyResult<()> {
        let x0 = fixed::<NX>(&x0, "x0", STATE_DOC)?;
        self.inner.reset(x0, theta0).map_err(err)
    }

    /// Applies u = [ddelta, Fa] for one control period (clipped to the actuator limits; the dict
    /// says which components were clipped).
    fn step<'py>(&mut self, py: Python<'py>, u: ArrayIn<'py>) -> PyResult<Bound<'py, PyDict>> {
        let u = fixed::<NU>(&u, "u", INPUT_DOC)?;
        let info = self.inner.step(&u).map_err(err)?;
        info_dict(py, &info)
    }

    /// Replaces the surface map from the next step on (grip that changes during a race).
    fn set_surface(&mut self, surface: &SurfaceMap) -> PyResult<()> {
        self.inner.set_surface(surface.inner.clone()).map_err(err)
    }

    /// Fixes the plant's eta (None: back to the surface map's eta(mu)).
    #[pyo3(signature = (eta=None))]
    fn set_eta(&mut self, eta: Option<ArrayIn<'_>>) -> PyResult<()> {
        self.inner.car.eta_override = eta.map(|e| eta_arg(&e)).transpose()?;
        Ok(())
    }

    /// The state now [X, Y, phi, vx, vy, r, delta].
    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.car.state.to_vec().into_pyarray(py)
    }
    /// Progress within the lap, m in [0, L).
    #[getter]
    fn theta(&self) -> f64 {
        self.inner.car.theta
    }
    /// Progress since the start, m.
    #[getter]
    fn progress(&self) -> f64 {
        self.inner.car.progress
    }
    /// Simulated time, s.
    #[getter]
    fn time(&self) -> f64 {
        self.inner.car.time
    }
    /// Laps completed.
    #[getter]
    fn laps(&self) -> usize {
        self.inner.car.laps
    }
    /// The time of each completed lap, s.
    #[getter]
    fn lap_times(&self) -> Vec<f64> {
        self.inner.car.lap_times.clone()
    }
    /// Whether the car has left the track (it keeps driving).
    #[getter]
    fn crashed(&self) -> bool {
        self.inner.car.crashed
    }
    /// Progress at the crash, m (None before one).
    #[getter]
    fn crash_progress(&self) -> Option<f64> {
        self.inner.car.crash_progress
    }
    /// mu_max under the car now.
    #[getter]
    fn mu(&self) -> f64 {
        self.inner.car.mu()
    }
    /// The plant's eta for the coming step.
    #[getter]
    fn eta<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        self.inner.car.eta().to_vec().into_pyarray(py)
    }
    /// Control period, s.
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.cfg.dt
    }
    /// The track the car drives on.
    #[getter]
    fn track(&self) -> Track {
        Track { inner: self.inner.track.clone() }
    }
}

/// N independent cars stepped in parallel (SIMD lanes, rayon threads, GIL released).
#[pyclass(module = "admpcc._sim")]
pub(super) struct BatchSim {
    inner: CoreBatch,
}

fn batch_states(a: &ArrayIn<'_>, name: &str) -> PyResult<Vec<[f64; NX]>> {
    let v = values(a);
    match a.shape() {
        [_, 7] => Ok(v.chunks_exact(NX).map(|c| std::array::from_fn(|i| c[i])).collect()),
        s => Err(err(format!("{name} must have shape (N, 7) [{STATE_DOC}], got {s:?}"))),
    }
}

/// A `surfaces=` argument for `n` cars: None (the default map for all), one `SurfaceMap` for all,
/// or a sequence of them, one per car.
fn batch_surfaces(surfaces: Option<&Bound<'_, PyAny>>, n: usize) -> PyResult<Vec<CoreSurface>> {
    let Some(s) = surfaces else {
        return Ok(vec![surface_or_default(None); n]);
    };
    if let Ok(one) = s.cast::<SurfaceMap>() {
        return Ok(vec![one.get().inner.clone(); n]);
    }
    s.try_iter()?
        .map(|item| {
            let item = item?;
            let one = item.cast::<SurfaceMap>().map_err(|_| PyTypeError::new_err("surfaces must be a SurfaceMap or a list of SurfaceMap"))?;
            Ok(one.get().inner.clone())
        })
        .collect()
}

#[pymethods]
impl BatchSim {
    /// `x0` (N, 7); `surfaces` one SurfaceMap for all or a list of N; `etas` (N, 7) fixed plant
    /// eta per car (rows of NaN: use the surface map), or None.
    #[new]
    #[pyo3(signature = (track, x0, surfaces=None, etas=None, theta0=None, params=None, dt=0.05, substeps=10, half_width=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(track: &Track, x0: ArrayIn<'_>, surfaces: Option<&Bound<'_, PyAny>>, etas: Option<ArrayIn<'_>>, theta0: Option<Vec<f64>>, params: Option<&Bound<'_, PyAny>>, dt: f64, substeps: usize, half_width: Option<f64>) -> PyResult<Self> {
        let x0 = batch_states(&x0, "x0")?;
        let n = x0.len();
        let surfaces = batch_surfaces(surfaces, n)?;
        let etas: Vec<Option<Eta<f64>>> = match etas {
            None => vec![None; n],
            Some(e) if e.shape() != [n, NETA] => {
                return Err(err(format!("etas must have shape ({n}, 7) [{ETA_DOC}], got {:?}", e.shape())));
            }
            Some(e) => eta_overrides(&values(&e)).map_err(err)?,
        };
        let inner = CoreBatch::new(track.inner.clone(), surfaces, etas, read_params(params)?, config(dt, substeps, half_width)?, &x0, theta0.as_deref()).map_err(err)?;
        Ok(BatchSim { inner })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Applies `u` (N, K, 2) for K steps. Returns a dict: states (N, K+1, 7), theta (N, K),
    /// lateral_offset (N, K), crashed (N, K).
    fn rollout<'py>(&mut self, py: Python<'py>, u: ArrayIn<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.len();
        let k = match u.shape() {
            [m, k, 2] if *m == n => *k,
            s => return Err(err(format!("u must have shape ({n}, K, 2) [{INPUT_DOC}], got {s:?}"))),
        };
        let uv = values(&u);
        let inner = &mut self.inner;
        let out = py.detach(|| inner.rollout(&uv, k)).map_err(err)?;
        let d = PyDict::new(py);
        d.set_item("states", out.states.into_pyarray(py).reshape([n, k + 1, NX])?)?;
        d.set_item("theta", out.theta.into_pyarray(py).reshape([n, k])?)?;
        d.set_item("lateral_offset", out.lateral_offset.into_pyarray(py).reshape([n, k])?)?;
        d.set_item("crashed", out.crashed.into_pyarray(py).reshape([n, k])?)?;
        Ok(d)
    }

    /// Applies `u` (N, 2) for one step. Returns a dict: states (N, 7), theta, lateral_offset,
    /// crashed, laps (N,).
    fn step<'py>(&mut self, py: Python<'py>, u: ArrayIn<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.len();
        if u.shape() != [n, NU] {
            return Err(err(format!("u must have shape ({n}, 2) [{INPUT_DOC}], got {:?}", u.shape())));
        }
        let uv = values(&u);
        let inner = &mut self.inner;
        let out = py.detach(|| inner.step(&uv)).map_err(err)?;
        let d = PyDict::new(py);
        d.set_item("states", out.states.into_pyarray(py).reshape([n, NX])?)?;
        d.set_item("theta", out.theta.into_pyarray(py))?;
        d.set_item("lateral_offset", out.lateral_offset.into_pyarray(py))?;
        d.set_item("crashed", out.crashed.into_pyarray(py))?;
        d.set_item("laps", self.laps())?;
        Ok(d)
    }

    /// The cars' states now, (N, 7).
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let v: Vec<f64> = self.inner.cars.iter().flat_map(|c| c.state).collect();
        v.into_pyarray(py).reshape([self.inner.len(), NX])
    }
    /// Each car's progress within the lap, m.
    #[getter]
    fn theta(&self) -> Vec<f64> {
        self.inner.cars.iter().map(|c| c.theta).collect()
    }
    /// Each car's completed laps.
    #[getter]
    fn laps(&self) -> Vec<usize> {
        self.inner.cars.iter().map(|c| c.laps).collect()
    }
    /// Whether each car has left the track.
    #[getter]
    fn crashed(&self) -> Vec<bool> {
        self.inner.cars.iter().map(|c| c.crashed).collect()
    }
}
