//! The pyo3 binding `admpcc._sim`: a thin typed layer over the pure Rust core. Every bad input
//! becomes a Python `ValueError`/`TypeError` naming the field; heavy batch work releases the GIL.

use crate::batch::BatchSim as CoreBatch;
use crate::integrator::{rk4, step_jacobian};
use crate::casadi::NlpFunctions;
use crate::interior::{Failure, Newton, Solution, Structure};
use crate::kkt::{Assembly, StageKkt as CoreKkt};
use crate::reference::Reference as CoreReference;
use crate::sim::{Sim as CoreSim, SimConfig, StepInfo};
use crate::surface::{SurfaceMap as CoreSurface, Zone};
use crate::track::{parse_csv, Track as CoreTrack};
use crate::vehicle::{self, Eta, VehicleParams, NETA, NU, NX};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::borrow::Cow;
use std::sync::Arc;

fn err(msg: String) -> PyErr {
    PyValueError::new_err(msg)
}

type ArrayIn<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// The array's values in C order, borrowed when it is contiguous.
fn values<'a>(a: &'a ArrayIn<'_>) -> Cow<'a, [f64]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

fn fixed<const N: usize>(a: &ArrayIn<'_>, name: &str, what: &str) -> PyResult<[f64; N]> {
    let v = values(a);
    if a.ndim() != 1 || v.len() != N {
        return Err(err(format!("{name} must have shape ({N},) [{what}], got {:?}", a.shape())));
    }
    Ok(std::array::from_fn(|i| v[i]))
}

const STATE_DOC: &str = "X, Y, phi, vx, vy, r, delta";
const INPUT_DOC: &str = "ddelta, Fa";
const ETA_DOC: &str = "Dr, Cr, Br, Df, Cf, Bf, Ca";

fn finite<const N: usize>(v: &[f64; N], name: &str) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(err(format!("{name}[{i}] is not finite ({})", v[i]))),
        None => Ok(()),
    }
}

/// Reads a `VehicleParams`-like object (attributes named as in `admpcc.vehicle.VehicleParams`).
fn read_params(obj: Option<&Bound<'_, PyAny>>) -> PyResult<VehicleParams> {
    let mut p = VehicleParams::default();
    if let Some(o) = obj.filter(|o| !o.is_none()) {
        let fields: [(&str, &mut f64); 14] = [
            ("m", &mut p.m),
            ("Iz", &mut p.iz),
            ("lf", &mut p.lf),
            ("lr", &mut p.lr),
            ("Cr0", &mut p.cr0),
            ("Cr2", &mut p.cr2),
            ("g", &mut p.g),
            ("delta_max", &mut p.delta_max),
            ("ddelta_max", &mut p.ddelta_max),
            ("accel_max", &mut p.accel_max),
            ("v_kin_lo", &mut p.v_kin_lo),
            ("v_kin_hi", &mut p.v_kin_hi),
            ("v_stop", &mut p.v_stop),
            ("tau_kin", &mut p.tau_kin),
        ];
        for (name, slot) in fields {
            *slot = o.getattr(name)?.extract()?;
        }
    }
    p.validate().map_err(err)?;
    Ok(p)
}

fn eta_arg(a: &ArrayIn<'_>) -> PyResult<Eta<f64>> {
    let e = fixed::<NETA>(a, "eta", ETA_DOC)?;
    vehicle::validate_eta(&e).map_err(err)?;
    Ok(e)
}

fn model_args(x: &ArrayIn<'_>, u: &ArrayIn<'_>) -> PyResult<([f64; NX], [f64; NU])> {
    let x = fixed::<NX>(x, "x", STATE_DOC)?;
    let u = fixed::<NU>(u, "u", INPUT_DOC)?;
    finite(&x, "x")?;
    finite(&u, "u")?;
    Ok((x, u))
}

fn check_step(dt: f64, substeps: usize) -> PyResult<()> {
    if !(dt.is_finite() && dt > 0.0) {
        return Err(err(format!("dt must be finite and > 0, got {dt}")));
    }
    if substeps == 0 {
        return Err(err("substeps must be >= 1".into()));
    }
    Ok(())
}

/// eta(mu_max) of SPEC §1: D = mu_max, C = 1.6411, B = 22.303 / (C mu_max), Ca = 0.9459.
#[pyfunction]
fn eta_from_mu<'py>(py: Python<'py>, mu: f64) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    if !(mu.is_finite() && mu > 0.0) {
        return Err(err(format!("mu must be finite and > 0, got {mu}")));
    }
    Ok(vehicle::eta_from_mu(mu).to_vec().into_pyarray(py))
}

/// (D_f, D_r, load-weighted mean): the peak friction an eta implies.
#[pyfunction]
#[pyo3(signature = (eta, params=None))]
fn effective_peak_friction(eta: ArrayIn<'_>, params: Option<&Bound<'_, PyAny>>) -> PyResult<(f64, f64, f64)> {
    Ok(vehicle::effective_peak_friction(&read_params(params)?, &eta_arg(&eta)?))
}

/// Continuous-time dynamics f(x, u; eta).
#[pyfunction]
#[pyo3(signature = (x, u, eta, params=None))]
fn dynamics<'py>(py: Python<'py>, x: ArrayIn<'py>, u: ArrayIn<'py>, eta: ArrayIn<'py>, params: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let (x, u) = model_args(&x, &u)?;
    let f = vehicle::dynamics(&read_params(params)?, &x, &u, &eta_arg(&eta)?);
    Ok(f.to_vec().into_pyarray(py))
}

/// Tyre friction utilisation (mu_f, mu_r) at a state.
#[pyfunction]
#[pyo3(signature = (x, eta, params=None))]
fn tyre_friction(x: ArrayIn<'_>, eta: ArrayIn<'_>, params: Option<&Bound<'_, PyAny>>) -> PyResult<(f64, f64)> {
    let x = fixed::<NX>(&x, "x", STATE_DOC)?;
    finite(&x, "x")?;
    Ok(vehicle::tyre_friction(&read_params(params)?, &x, &eta_arg(&eta)?))
}

/// x advanced by dt with `substeps` RK4 sub-steps (the MPCC/MHE model, no plant limits).
#[pyfunction]
#[pyo3(signature = (x, u, eta, dt=0.05, substeps=1, params=None))]
fn rk4_step<'py>(py: Python<'py>, x: ArrayIn<'py>, u: ArrayIn<'py>, eta: ArrayIn<'py>, dt: f64, substeps: usize, params: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    check_step(dt, substeps)?;
    let (x, u) = model_args(&x, &u)?;
    let next = rk4(&read_params(params)?, &x, &u, &eta_arg(&eta)?, dt, substeps);
    Ok(next.to_vec().into_pyarray(py))
}

/// g = rk4(x, u; eta) - x and its exact Jacobians, for a batch of samples.
///
/// `x` (N, 7), `u` (N, 2), `eta` (N, 7) or (7,). Returns `(g (N,7), dg_dx (N,7,7),
/// dg_du (N,7,2), dg_deta (N,7,7))`.
#[pyfunction]
#[pyo3(signature = (x, u, eta, dt=0.05, substeps=1, params=None))]
#[allow(clippy::type_complexity)]
fn step_jacobians<'py>(
    py: Python<'py>,
    x: ArrayIn<'py>,
    u: ArrayIn<'py>,
    eta: ArrayIn<'py>,
    dt: f64,
    substeps: usize,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
    check_step(dt, substeps)?;
    let p = read_params(params)?;
    let n = match x.shape() {
        [n, 7] => *n,
        s => return Err(err(format!("x must have shape (N, 7) [{STATE_DOC}], got {s:?}"))),
    };
    if u.shape() != [n, NU] {
        return Err(err(format!("u must have shape ({n}, 2) [{INPUT_DOC}], got {:?}", u.shape())));
    }
    let shared_eta = eta.shape() == [NETA];
    if !shared_eta && eta.shape() != [n, NETA] {
        return Err(err(format!("eta must have shape (7,) or ({n}, 7) [{ETA_DOC}], got {:?}", eta.shape())));
    }
    let (xv, uv, ev) = (values(&x), values(&u), values(&eta));
    if let Some(i) = xv.iter().chain(uv.iter()).position(|v| !v.is_finite()) {
        return Err(err(format!("x/u value {i} is not finite")));
    }
    for k in 0..if shared_eta { 1 } else { n } {
        vehicle::validate_eta(&std::array::from_fn(|i| ev[k * NETA + i])).map_err(|m| err(format!("sample {k}: {m}")))?;
    }
    let (xv, uv, ev) = (xv.into_owned(), uv.into_owned(), ev.into_owned());
    let (g, jx, ju, je) = py.detach(move || {
        let (mut g, mut jx, mut ju, mut je): (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>) = (Vec::with_capacity(n * NX), Vec::with_capacity(n * NX * NX), Vec::with_capacity(n * NX * NU), Vec::with_capacity(n * NX * NETA));
        for k in 0..n {
            let xs: [f64; NX] = std::array::from_fn(|i| xv[k * NX + i]);
            let us: [f64; NU] = std::array::from_fn(|i| uv[k * NU + i]);
            let off = if shared_eta { 0 } else { k * NETA };
            let es: [f64; NETA] = std::array::from_fn(|i| ev[off + i]);
            let j = step_jacobian(&p, &xs, &us, &es, dt, substeps);
            g.extend_from_slice(&j.g);
            jx.extend(j.dg_dx.iter().flatten());
            ju.extend(j.dg_du.iter().flatten());
            je.extend(j.dg_deta.iter().flatten());
        }
        (g, jx, ju, je)
    });
    let out = (
        g.into_pyarray(py).reshape([n, NX])?,
        jx.into_pyarray(py).reshape([n, NX, NX])?,
        ju.into_pyarray(py).reshape([n, NX, NU])?,
        je.into_pyarray(py).reshape([n, NX, NETA])?,
    );
    pyo3::types::PyTuple::new(py, [out.0.into_any(), out.1.into_any(), out.2.into_any(), out.3.into_any()])
}

/// A closed race track: centre line (periodic C² cubic spline by arc length) and widths.
#[pyclass(frozen, module = "admpcc._sim")]
struct Track {
    inner: Arc<CoreTrack>,
}

#[pymethods]
impl Track {
    /// Loads a TUM FTM / F1TENTH centre-line CSV (x_m, y_m, w_tr_right_m, w_tr_left_m).
    #[staticmethod]
    #[pyo3(signature = (path, scale=1.0))]
    fn from_csv(path: std::path::PathBuf, scale: f64) -> PyResult<Track> {
        let text = std::fs::read_to_string(&path).map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?;
        let [x, y, wr, wl] = parse_csv(&text).map_err(|m| err(format!("{}: {m}", path.display())))?;
        let inner = CoreTrack::new(&x, &y, &wr, &wl, scale).map_err(|m| err(format!("{}: {m}", path.display())))?;
        Ok(Track { inner: Arc::new(inner) })
    }

    /// Builds a track from arrays of centre-line points and widths.
    #[staticmethod]
    #[pyo3(signature = (x, y, w_right, w_left, scale=1.0))]
    fn from_arrays(x: ArrayIn<'_>, y: ArrayIn<'_>, w_right: ArrayIn<'_>, w_left: ArrayIn<'_>, scale: f64) -> PyResult<Track> {
        let inner = CoreTrack::new(&values(&x), &values(&y), &values(&w_right), &values(&w_left), scale).map_err(err)?;
        Ok(Track { inner: Arc::new(inner) })
    }

    /// Centre-line length L, m.
    #[getter]
    fn length(&self) -> f64 {
        self.inner.length()
    }

    #[getter]
    fn num_points(&self) -> usize {
        self.inner.num_points()
    }

    /// (x, y, dx, dy, ddx, ddy) at theta (derivatives with respect to theta).
    fn point(&self, theta: f64) -> PyResult<(f64, f64, f64, f64, f64, f64)> {
        if !theta.is_finite() {
            return Err(err(format!("theta is not finite ({theta})")));
        }
        let p = self.inner.point(theta);
        Ok((p.x, p.y, p.dx, p.dy, p.ddx, p.ddy))
    }

    /// (w_left, w_right) at theta.
    fn widths(&self, theta: f64) -> PyResult<(f64, f64)> {
        if !theta.is_finite() {
            return Err(err(format!("theta is not finite ({theta})")));
        }
        Ok(self.inner.widths(theta))
    }

    /// theta of the nearest centre-line point: local search around `guess`, global without one.
    #[pyo3(signature = (x, y, guess=None))]
    fn project(&self, x: f64, y: f64, guess: Option<f64>) -> PyResult<f64> {
        if !(x.is_finite() && y.is_finite()) {
            return Err(err(format!("position ({x}, {y}) is not finite")));
        }
        Ok(match guess {
            Some(g) if g.is_finite() => self.inner.project(x, y, g),
            Some(g) => return Err(err(format!("guess is not finite ({g})"))),
            None => self.inner.project_global(x, y),
        })
    }

    /// Signed normal distance from the centre line at theta, positive to the left.
    fn lateral_offset(&self, x: f64, y: f64, theta: f64) -> PyResult<f64> {
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return Err(err("position and theta must be finite".into()));
        }
        Ok(self.inner.lateral_offset(x, y, theta))
    }

    /// The state at rest on the centre line at theta, heading along the tangent, moving at vx.
    #[pyo3(signature = (theta=0.0, vx=0.0))]
    fn start_state<'py>(&self, py: Python<'py>, theta: f64, vx: f64) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
        if !(theta.is_finite() && vx.is_finite() && vx >= 0.0) {
            return Err(err(format!("start_state needs finite theta and vx >= 0, got theta {theta}, vx {vx}")));
        }
        let p = self.inner.point(theta);
        Ok(vec![p.x, p.y, p.dy.atan2(p.dx), vx, 0.0, 0.0, 0.0].into_pyarray(py))
    }

    /// The centre line on a uniform theta grid of `n` points (default: about every 0.5 m): a dict of
    /// arrays theta, x, y, dx, dy, ddx, ddy, phi (unwrapped), kappa, w_left, w_right, and length.
    #[pyo3(signature = (n=None))]
    fn export<'py>(&self, py: Python<'py>, n: Option<usize>) -> PyResult<Bound<'py, PyDict>> {
        let n = n.unwrap_or_else(|| (self.inner.length() / 0.5).ceil() as usize);
        if n < 4 {
            return Err(err(format!("export needs n >= 4 points, got {n}")));
        }
        let e = self.inner.export(n);
        let d = PyDict::new(py);
        for (k, v) in [("theta", e.theta), ("x", e.x), ("y", e.y), ("dx", e.dx), ("dy", e.dy), ("ddx", e.ddx), ("ddy", e.ddy), ("phi", e.phi), ("kappa", e.kappa), ("w_left", e.w_left), ("w_right", e.w_right)] {
            d.set_item(k, v.into_pyarray(py))?;
        }
        d.set_item("length", self.inner.length())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!("Track(length={:.3} m, points={})", self.inner.length(), self.inner.num_points())
    }
}

/// Piecewise-constant peak friction over progress intervals of each lap, and a default.
#[pyclass(frozen, module = "admpcc._sim")]
#[derive(Clone)]
struct SurfaceMap {
    inner: CoreSurface,
}

#[pymethods]
impl SurfaceMap {
    /// `zones`: (start_m, end_m, mu) triples; 0 < mu <= 2, no overlaps.
    #[new]
    #[pyo3(signature = (default_mu=1.2, zones=Vec::new()))]
    fn new(default_mu: f64, zones: Vec<(f64, f64, f64)>) -> PyResult<Self> {
        let z: Vec<Zone> = zones.into_iter().map(|(start, end, mu)| Zone { start, end, mu }).collect();
        Ok(SurfaceMap { inner: CoreSurface::new(default_mu, &z).map_err(err)? })
    }

    #[getter]
    fn default_mu(&self) -> f64 {
        self.inner.default_mu()
    }

    #[getter]
    fn zones(&self) -> Vec<(f64, f64, f64)> {
        self.inner.zones().iter().map(|z| (z.start, z.end, z.mu)).collect()
    }

    fn mu_at(&self, theta: f64) -> f64 {
        self.inner.mu_at(theta)
    }

    fn __repr__(&self) -> String {
        format!("SurfaceMap(default_mu={}, zones={:?})", self.inner.default_mu(), self.zones())
    }
}

fn surface_or_default(s: Option<&SurfaceMap>) -> CoreSurface {
    s.map_or_else(|| CoreSurface::uniform(1.2).expect("1.2 is a valid mu"), |s| s.inner.clone())
}

fn config(dt: f64, substeps: usize, half_width: Option<f64>) -> PyResult<SimConfig> {
    let c = SimConfig { dt, substeps, half_width };
    c.validate().map_err(err)?;
    Ok(c)
}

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
struct Sim {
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
        let (x0, theta0) = match x0 {
            Some(a) => (fixed::<NX>(&a, "x0", STATE_DOC)?, theta0),
            None => {
                let p = track.inner.point(0.0);
                ([p.x, p.y, p.dy.atan2(p.dx), 0.0, 0.0, 0.0, 0.0], Some(0.0))
            }
        };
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

    /// Fixes the plant's eta (None: back to the surface map's eta(mu)).
    #[pyo3(signature = (eta=None))]
    fn set_eta(&mut self, eta: Option<ArrayIn<'_>>) -> PyResult<()> {
        self.inner.car.eta_override = eta.map(|e| eta_arg(&e)).transpose()?;
        Ok(())
    }

    #[getter]
    fn state<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.inner.car.state.to_vec().into_pyarray(py)
    }
    #[getter]
    fn theta(&self) -> f64 {
        self.inner.car.theta
    }
    #[getter]
    fn progress(&self) -> f64 {
        self.inner.car.progress
    }
    #[getter]
    fn time(&self) -> f64 {
        self.inner.car.time
    }
    #[getter]
    fn laps(&self) -> usize {
        self.inner.car.laps
    }
    #[getter]
    fn lap_times(&self) -> Vec<f64> {
        self.inner.car.lap_times.clone()
    }
    #[getter]
    fn crashed(&self) -> bool {
        self.inner.car.crashed
    }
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
    fn eta<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        self.inner.car.eta().to_vec().into_pyarray(py)
    }
    #[getter]
    fn dt(&self) -> f64 {
        self.inner.cfg.dt
    }
    #[getter]
    fn track(&self) -> Track {
        Track { inner: self.inner.track.clone() }
    }
}

/// N independent cars stepped in parallel (SIMD lanes, rayon threads, GIL released).
#[pyclass(module = "admpcc._sim")]
struct BatchSim {
    inner: CoreBatch,
}

fn batch_states(a: &ArrayIn<'_>, name: &str) -> PyResult<Vec<[f64; NX]>> {
    let v = values(a);
    match a.shape() {
        [_, 7] => Ok(v.chunks_exact(NX).map(|c| std::array::from_fn(|i| c[i])).collect()),
        s => Err(err(format!("{name} must have shape (N, 7) [{STATE_DOC}], got {s:?}"))),
    }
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
        let surfaces: Vec<CoreSurface> = match surfaces {
            None => vec![surface_or_default(None); n],
            Some(s) => match s.cast::<SurfaceMap>() {
                Ok(one) => vec![one.get().inner.clone(); n],
                Err(_) => s
                    .try_iter()?
                    .map(|item| {
                        let item = item?;
                        let one = item.cast::<SurfaceMap>().map_err(|_| pyo3::exceptions::PyTypeError::new_err("surfaces must be a SurfaceMap or a list of SurfaceMap"))?;
                        Ok(one.get().inner.clone())
                    })
                    .collect::<PyResult<_>>()?,
            },
        };
        let etas: Vec<Option<Eta<f64>>> = match etas {
            None => vec![None; n],
            Some(e) => {
                if e.shape() != [n, NETA] {
                    return Err(err(format!("etas must have shape ({n}, 7) [{ETA_DOC}], got {:?}", e.shape())));
                }
                values(&e)
                    .chunks_exact(NETA)
                    .enumerate()
                    .map(|(i, c)| {
                        let row: Eta<f64> = std::array::from_fn(|j| c[j]);
                        if row.iter().all(|v| v.is_nan()) {
                            return Ok(None);
                        }
                        vehicle::validate_eta(&row).map(|_| Some(row)).map_err(|m| err(format!("etas row {i}: {m}")))
                    })
                    .collect::<PyResult<_>>()?
            }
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
        let out = py.detach(|| inner.rollout(&uv, 1)).map_err(err)?;
        let d = PyDict::new(py);
        let last: Vec<f64> = out.states.chunks_exact(2 * NX).flat_map(|c| c[NX..].to_vec()).collect();
        d.set_item("states", last.into_pyarray(py).reshape([n, NX])?)?;
        d.set_item("theta", out.theta.into_pyarray(py))?;
        d.set_item("lateral_offset", out.lateral_offset.into_pyarray(py))?;
        d.set_item("crashed", out.crashed.into_pyarray(py))?;
        d.set_item("laps", self.laps())?;
        Ok(d)
    }

    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let v: Vec<f64> = self.inner.cars.iter().flat_map(|c| c.state).collect();
        v.into_pyarray(py).reshape([self.inner.len(), NX])
    }
    #[getter]
    fn theta(&self) -> Vec<f64> {
        self.inner.cars.iter().map(|c| c.theta).collect()
    }
    #[getter]
    fn laps(&self) -> Vec<usize> {
        self.inner.cars.iter().map(|c| c.laps).collect()
    }
    #[getter]
    fn crashed(&self) -> Vec<bool> {
        self.inner.cars.iter().map(|c| c.crashed).collect()
    }
}

/// The MPCC's reference path on its grid (`reference::Reference`): arrays x, y, dx, dy, ddx,
/// ddy, w_left, w_right of one length and the lap length.
#[pyclass(frozen, module = "admpcc._sim")]
struct Reference {
    inner: CoreReference,
}

#[pymethods]
impl Reference {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(x: Vec<f64>, y: Vec<f64>, dx: Vec<f64>, dy: Vec<f64>, ddx: Vec<f64>, ddy: Vec<f64>,
           w_left: Vec<f64>, w_right: Vec<f64>, length: f64) -> PyResult<Self> {
        let inner = CoreReference::new([x, y, dx, dy, ddx, ddy, w_left, w_right], length).map_err(err)?;
        Ok(Reference { inner })
    }

    /// xc, yc, cos Phi, sin Phi, w_left, w_right at each of `theta` (six arrays of its length).
    fn evaluate<'py>(&self, py: Python<'py>, theta: ArrayIn<'py>) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let th = values(&theta);
        let mut out = vec![Vec::with_capacity(th.len()); 6];
        for &t in th.iter() {
            for (o, v) in out.iter_mut().zip(self.inner.evaluate(t)) {
                o.push(v);
            }
        }
        pyo3::types::PyTuple::new(py, out.into_iter().map(|v| vector(py, v)))
    }

    /// Each `theta` after `iterations` Newton steps towards the point `(x, y)` of the same index,
    /// steps clipped to `max_step` metres.
    fn refine<'py>(&self, py: Python<'py>, x: ArrayIn<'py>, y: ArrayIn<'py>, theta: ArrayIn<'py>, max_step: f64,
                   iterations: usize) -> PyResult<Bound<'py, PyAny>> {
        let (xs, ys, th) = (values(&x), values(&y), values(&theta));
        if xs.len() != th.len() || ys.len() != th.len() {
            return Err(err(format!("x, y and theta differ in length ({}, {}, {})", xs.len(), ys.len(), th.len())));
        }
        let out = (0..th.len()).map(|i| self.inner.refine(xs[i], ys[i], th[i], max_step, iterations)).collect();
        Ok(vector(py, out))
    }
}

pyo3::create_exception!(admpcc._sim, NewtonFailure, pyo3::exceptions::PyRuntimeError,
                        "Newton's method on P_j did not converge (or found no interior start).");
pyo3::create_exception!(admpcc._sim, SingularKKT, pyo3::exceptions::PyRuntimeError,
                        "K is singular or too ill-conditioned for its solve to be trusted (paper Remark 1).");

fn item<'py, T>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T>
where
    T: for<'a> FromPyObject<'a, 'py>,
    for<'a> <T as FromPyObject<'a, 'py>>::Error: Into<PyErr>,
{
    let value = d.get_item(key)?.ok_or_else(|| err(format!("missing entry {key:?}")))?;
    value.extract::<T>().map_err(|e| err(format!("entry {key:?}: {}", e.into())))
}

fn vector<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    v.into_pyarray(py).into_any()
}

fn failure(f: Failure) -> PyErr {
    match f {
        Failure::Newton(m) => NewtonFailure::new_err(m),
        Failure::Singular(m) => SingularKKT::new_err(m),
        Failure::Error(m) => err(m),
    }
}

/// `K` of `P_j` for one fixed pattern: its assembly from the NLP's nonzeros and its stage-wise
/// (Riccati) solve (`kkt`). `pattern`: dim, indptr, indices, offsets, nx, dynamics, initial;
/// `assembly`: hused, hoff, outer_a, outer_b, outer_k, bounded, nz, eps2, jeq, slot.
#[pyclass(module = "admpcc._sim")]
struct KKT {
    assembly: Assembly,
    stages: CoreKkt,
}

#[pymethods]
impl KKT {
    #[new]
    fn new(pattern: &Bound<'_, PyDict>, assembly: &Bound<'_, PyDict>) -> PyResult<Self> {
        let stages = CoreKkt::new(item(pattern, "dim")?, item(pattern, "indptr")?, item(pattern, "indices")?,
                                  item(pattern, "offsets")?, item(pattern, "nx")?, item(pattern, "dynamics")?,
                                  item(pattern, "initial")?).map_err(err)?;
        let (a, b, k): (Vec<usize>, Vec<usize>, Vec<usize>) =
            (item(assembly, "outer_a")?, item(assembly, "outer_b")?, item(assembly, "outer_k")?);
        if a.len() != b.len() || a.len() != k.len() {
            return Err(err("outer_a, outer_b and outer_k differ in length".into()));
        }
        let assembly = Assembly { hused: item(assembly, "hused")?, hoff: item(assembly, "hoff")?,
                                  outer: (0..a.len()).map(|i| [a[i], b[i], k[i]]).collect(),
                                  bounded: item(assembly, "bounded")?, nz: item(assembly, "nz")?,
                                  eps2: item(assembly, "eps2")?, jeq: item(assembly, "jeq")?,
                                  slot: item(assembly, "slot")?, nnz: stages.nnz() };
        Ok(KKT { assembly, stages })
    }

    /// The nonzeros of `K` (CSC order) from the Hessian's and Jacobian's nonzeros and the
    /// barrier weights `sigma`.
    fn assemble<'py>(&self, py: Python<'py>, hnz: ArrayIn<'py>, jnz: ArrayIn<'py>, sigma: ArrayIn<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (h, j, s) = (values(&hnz), values(&jnz), values(&sigma));
        self.assembly.check(h.len(), j.len(), s.len()).map_err(err)?;
        let mut data = vec![0.0; self.stages.nnz()];
        self.assembly.assemble(&h, &j, &s, &mut data);
        Ok(vector(py, data))
    }

    /// Factorises `K` (nonzeros `data`) and returns `K^-1 rhs`, `rhs` of shape (dim,) or
    /// (dim, k). Raises SingularKKT where `K` is singular.
    fn solve<'py>(&mut self, py: Python<'py>, data: ArrayIn<'py>, rhs: ArrayIn<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (dim, nnz) = (self.stages.dim(), self.stages.nnz());
        if data.ndim() != 1 || data.len() != nnz {
            return Err(err(format!("data must have shape ({nnz},), got {:?}", data.shape())));
        }
        let cols = match rhs.shape() {
            [n] if *n == dim => 1,
            [n, k] if *n == dim => *k,
            s => return Err(err(format!("rhs must have shape ({dim},) or ({dim}, k), got {s:?}"))),
        };
        let (dv, rv) = (values(&data), values(&rhs));
        let mut b = rv.into_owned();
        let stages = &mut self.stages;
        py.detach(|| {
            stages.factor(&dv)?;
            stages.solve(&mut b, cols, true)
        }).map_err(SingularKKT::new_err)?;
        let arr = b.into_pyarray(py);
        Ok(if rhs.ndim() == 1 { arr.into_any() } else { arr.reshape([dim, cols])?.into_any() })
    }

    /// Remark 1's condition estimate (last column) and relative residual of `K x = rhs`, both of the
    /// equilibrated system (`StageKkt::check`), for the last factorised `K`; `rhs` and `x` of shape (dim, k).
    fn check(&self, rhs: ArrayIn<'_>, x: ArrayIn<'_>) -> PyResult<(f64, f64)> {
        let dim = self.stages.dim();
        let cols = match (rhs.shape(), x.shape()) {
            ([n, k], [m, l]) if *n == dim && *m == dim && k == l => *k,
            (s, t) => return Err(err(format!("rhs and x must both have shape ({dim}, k), got {s:?} and {t:?}"))),
        };
        let (rv, xv) = (values(&rhs), values(&x));
        self.stages.check(&rv, &xv, cols).map_err(err)
    }
}

/// Newton's method on `P_j` (`interior`) over the MPCC's compiled `library`. `structure`: nz,
/// eq, eq_rhs, rows, xb, sign, bound, floor, restore, slack, widen, jrow, jcol, eps1, eps2
/// (`interior::Structure`).
#[pyclass(module = "admpcc._sim")]
struct PjNewton {
    inner: Newton<NlpFunctions>,
}

fn solution_dict<'py>(py: Python<'py>, s: Solution) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("z", vector(py, s.z))?;
    d.set_item("lam", vector(py, s.lam))?;
    d.set_item("iterations", s.iterations)?;
    d.set_item("inf", s.inf)?;
    d.set_item("norm", s.norm)?;
    d.set_item("noise", s.noise)?;
    d.set_item("on_g", vector(py, s.on_g))?;
    d.set_item("jnz", vector(py, s.jnz))?;
    d.set_item("d", vector(py, s.d))?;
    Ok(d)
}

#[pymethods]
impl PjNewton {
    #[new]
    fn new(library: &str, structure: &Bound<'_, PyDict>, kkt: &KKT) -> PyResult<Self> {
        let s = structure;
        let st = Structure { nz: item(s, "nz")?, eq: item(s, "eq")?, eq_rhs: item(s, "eq_rhs")?, rows: item(s, "rows")?,
                             xb: item(s, "xb")?, sign: item(s, "sign")?, bound: item(s, "bound")?,
                             floor: item(s, "floor")?, restore: item(s, "restore")?, slack: item(s, "slack")?,
                             widen: item(s, "widen")?, jrow: item(s, "jrow")?, jcol: item(s, "jcol")?,
                             eps1: item(s, "eps1")?, eps2: item(s, "eps2")? };
        let oracle = NlpFunctions::load(library).map_err(|e| PyOSError::new_err(e))?;
        let inner = Newton::new(st, oracle, kkt.assembly.clone(), kkt.stages.clone()).map_err(err)?;
        Ok(PjNewton { inner })
    }

    /// Newton's method from `(z, lam)` at parameters `p` with proximal centre `zc`: a dict of
    /// z, lam, iterations, inf, norm, noise, on_g, jnz, d. Raises NewtonFailure or SingularKKT.
    #[pyo3(signature = (z, lam, p, zc, tol, max_iter, beta=None, dual=None, mu0=None))]
    #[allow(clippy::too_many_arguments)]
    fn solve<'py>(&mut self, py: Python<'py>, z: ArrayIn<'py>, lam: ArrayIn<'py>, p: ArrayIn<'py>, zc: ArrayIn<'py>,
                  tol: f64, max_iter: usize, beta: Option<ArrayIn<'py>>, dual: Option<ArrayIn<'py>>,
                  mu0: Option<f64>) -> PyResult<Bound<'py, PyDict>> {
        let (z, lam, p, zc) = (values(&z).into_owned(), values(&lam).into_owned(), values(&p).into_owned(), values(&zc).into_owned());
        let (beta, dual) = (beta.map(|b| values(&b).into_owned()), dual.map(|b| values(&b).into_owned()));
        let inner = &mut self.inner;
        let out = py.detach(|| inner.solve(&z, &lam, &p, &zc, tol, max_iter, beta.as_deref(), dual.as_deref(), mu0));
        solution_dict(py, out.map_err(failure)?)
    }

    /// `K^-1 rhs` at a solution of `solve` (its z, on_g, jnz and d, at parameters `p`), `rhs`
    /// of shape (dim, k), and Remark 1's condition estimate (last column) and relative residual
    /// (`interior::Newton::sensitivities`). Raises SingularKKT where `K` cannot be factorised.
    #[allow(clippy::too_many_arguments)]
    fn sensitivities<'py>(&mut self, py: Python<'py>, z: ArrayIn<'py>, p: ArrayIn<'py>, on_g: ArrayIn<'py>,
                          jnz: ArrayIn<'py>, d: ArrayIn<'py>, rhs: ArrayIn<'py>) -> PyResult<(Bound<'py, PyAny>, f64, f64)> {
        let [dim, cols] = match rhs.shape() {
            [n, k] => [*n, *k],
            s => return Err(err(format!("rhs must have shape (dim, k), got {s:?}"))),
        };
        let (z, p, on_g, jnz, d) = (values(&z), values(&p), values(&on_g), values(&jnz), values(&d));
        let mut b = values(&rhs).into_owned();
        let inner = &mut self.inner;
        let (condition, residual) = py.detach(|| {
            if dim != inner.dim() {
                return Err(Failure::Error(format!("rhs must have {} rows, got {dim}", inner.dim())));
            }
            inner.sensitivities(&z, &p, &on_g, &jnz, &d, &mut b, cols)
        }).map_err(failure)?;
        Ok((b.into_pyarray(py).reshape([dim, cols])?.into_any(), condition, residual))
    }

    /// What the solves so far cost (`interior::Work`): a dict of steps (Newton steps, failed
    /// solves included), hessians, jacobians (evaluations), corrections (inertia corrections),
    /// and the seconds hessian_s, jacobian_s, kkt_s (factorisations and solves) and seconds.
    #[getter]
    fn work<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let w = self.inner.work();
        let d = PyDict::new(py);
        d.set_item("steps", w.steps)?;
        d.set_item("hessians", w.hessians)?;
        d.set_item("jacobians", w.jacobians)?;
        d.set_item("corrections", w.corrections)?;
        d.set_item("hessian_s", w.hessian_s)?;
        d.set_item("jacobian_s", w.jacobian_s)?;
        d.set_item("kkt_s", w.kkt_s)?;
        d.set_item("seconds", w.seconds)?;
        Ok(d)
    }
}

#[pymodule]
fn _sim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(eta_from_mu, m)?)?;
    m.add_function(wrap_pyfunction!(effective_peak_friction, m)?)?;
    m.add_function(wrap_pyfunction!(dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(tyre_friction, m)?)?;
    m.add_function(wrap_pyfunction!(rk4_step, m)?)?;
    m.add_function(wrap_pyfunction!(step_jacobians, m)?)?;
    m.add_class::<Track>()?;
    m.add_class::<SurfaceMap>()?;
    m.add_class::<Sim>()?;
    m.add_class::<BatchSim>()?;
    m.add_class::<Reference>()?;
    m.add_class::<KKT>()?;
    m.add_class::<PjNewton>()?;
    m.add("NewtonFailure", m.py().get_type::<NewtonFailure>())?;
    m.add("SingularKKT", m.py().get_type::<SingularKKT>())?;
    m.add("NX", NX)?;
    m.add("NU", NU)?;
    m.add("NETA", NETA)?;
    Ok(())
}
