//! Where the car drives: `Track`, `SurfaceMap` and the MPCC's `Reference`.

use super::convert::{err, values, vector, ArrayIn};
use crate::reference::Reference as CoreReference;
use crate::surface::{SurfaceMap as CoreSurface, Zone};
use crate::track::{parse_csv, Track as CoreTrack};
use numpy::{IntoPyArray, PyArray1, PyArrayMethods};
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use std::sync::Arc;

/// A closed race track: centre line (periodic C² cubic spline by arc length) and widths.
#[pyclass(frozen, module = "admpcc._sim")]
pub(super) struct Track {
    pub(super) inner: Arc<CoreTrack>,
}

/// An error unless `theta` (m) is finite.
fn finite_theta(theta: f64) -> PyResult<()> {
    if theta.is_finite() {
        Ok(())
    } else {
        Err(err(format!("theta is not finite ({theta})")))
    }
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

    /// Distinct centre-line points the spline passes through.
    #[getter]
    fn num_points(&self) -> usize {
        self.inner.num_points()
    }

    /// (x, y, dx, dy, ddx, ddy) at theta (derivatives with respect to theta).
    fn point(&self, theta: f64) -> PyResult<(f64, f64, f64, f64, f64, f64)> {
        finite_theta(theta)?;
        let p = self.inner.point(theta);
        Ok((p.pos.x, p.pos.y, p.d.x, p.d.y, p.dd.x, p.dd.y))
    }

    /// (w_left, w_right) at theta.
    fn widths(&self, theta: f64) -> PyResult<(f64, f64)> {
        finite_theta(theta)?;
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

    /// The state on the centre line at theta, heading along the tangent, moving straight at vx.
    #[pyo3(signature = (theta=0.0, vx=0.0))]
    fn start_state<'py>(&self, py: Python<'py>, theta: f64, vx: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
        Ok(self.inner.start_state(theta, vx).map_err(err)?.to_vec().into_pyarray(py))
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
pub(super) struct SurfaceMap {
    pub(super) inner: CoreSurface,
}

#[pymethods]
impl SurfaceMap {
    /// `zones`: (start_m, end_m, mu) triples; 0 < mu <= 2, no overlaps.
    #[new]
    // 1.2 is `surface::DEFAULT_MU`, written as a literal so that the signature shows it.
    #[pyo3(signature = (default_mu=1.2, zones=Vec::new()))]
    fn new(default_mu: f64, zones: Vec<(f64, f64, f64)>) -> PyResult<Self> {
        let z: Vec<Zone> = zones.into_iter().map(|(start, end, mu)| Zone { start, end, mu }).collect();
        Ok(SurfaceMap { inner: CoreSurface::new(default_mu, &z).map_err(err)? })
    }

    /// mu_max outside the zones.
    #[getter]
    fn default_mu(&self) -> f64 {
        self.inner.default_mu()
    }

    /// The zones as (start_m, end_m, mu), sorted by start.
    #[getter]
    fn zones(&self) -> Vec<(f64, f64, f64)> {
        self.inner.zones().iter().map(|z| (z.start, z.end, z.mu)).collect()
    }

    /// mu_max at progress theta (m, within the lap).
    fn mu_at(&self, theta: f64) -> f64 {
        self.inner.mu_at(theta)
    }

    fn __repr__(&self) -> String {
        format!("SurfaceMap(default_mu={}, zones={:?})", self.inner.default_mu(), self.zones())
    }
}

/// A `surface=` argument: the map, or without one `surface::DEFAULT_MU` everywhere.
pub(super) fn surface_or_default(s: Option<&SurfaceMap>) -> CoreSurface {
    s.map_or_else(CoreSurface::default, |s| s.inner.clone())
}

/// The MPCC's reference path on its grid (`reference::Reference`): arrays x, y, dx, dy, ddx,
/// ddy, w_left, w_right of one length and the lap length.
#[pyclass(frozen, module = "admpcc._sim")]
pub(super) struct Reference {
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
    fn evaluate<'py>(&self, py: Python<'py>, theta: ArrayIn<'py>) -> PyResult<Bound<'py, PyTuple>> {
        let th = values(&theta);
        let inner = &self.inner;
        let out = py.detach(|| inner.evaluate_all(&th));
        PyTuple::new(py, out.into_iter().map(|v| vector(py, v)))
    }

    /// The MPCC's per-stage reference rows at `theta` (`reference::Reference::stage_rows`): an
    /// array of `len(theta)` rows `xc, yc, cos Phi, sin Phi, theta, w_left, w_right`, then the
    /// value of each of `grids` (arrays on the grid), interpolated linearly.
    fn stage_rows<'py>(&self, py: Python<'py>, theta: ArrayIn<'py>, grids: Vec<ArrayIn<'py>>) -> PyResult<Bound<'py, PyAny>> {
        let th = values(&theta);
        let columns: Vec<_> = grids.iter().map(values).collect();
        let slices: Vec<&[f64]> = columns.iter().map(|c| c.as_ref()).collect();
        let out = self.inner.stage_rows(&th, &slices).map_err(err)?;
        Ok(out.into_pyarray(py).reshape([th.len(), 7 + slices.len()])?.into_any())
    }

    /// Each `theta` after `iterations` Newton steps towards the point `(x, y)` of the same index,
    /// steps clipped to `max_step` metres (>= 0).
    fn refine<'py>(&self, py: Python<'py>, x: ArrayIn<'py>, y: ArrayIn<'py>, theta: ArrayIn<'py>, max_step: f64,
                   iterations: usize) -> PyResult<Bound<'py, PyAny>> {
        let (xs, ys, th) = (values(&x), values(&y), values(&theta));
        let inner = &self.inner;
        let out = py.detach(|| inner.refine_all(&xs, &ys, &th, max_step, iterations)).map_err(err)?;
        Ok(vector(py, out))
    }
}
