//! The car: its parameters and the model functions of `vehicle` and `integrator`.

use super::convert::{eta_arg, err, finite, fixed, model_args, values, ArrayIn, ETA_DOC, INPUT_DOC, STATE_DOC};
use crate::integrator::{check_step, rk4, step_jacobians as core_step_jacobians};
use crate::vehicle::{self, VehicleParams as CoreParams, NETA, NPARAMS, NU, NX, PARAMS};
use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::prelude::*;
use pyo3::types::PyTuple;

/// The `params=` argument of the model functions and the simulators: any object with the
/// attributes of `vehicle::PARAMS` (the Python dataclass `admpcc.vehicle.VehicleParams`), or None
/// for the defaults; validated (`vehicle::VehicleParams::validate`).
pub(super) fn read_params(obj: Option<&Bound<'_, PyAny>>) -> PyResult<CoreParams> {
    let Some(o) = obj.filter(|o| !o.is_none()) else {
        return Ok(CoreParams::default());
    };
    let mut v = [0.0; NPARAMS];
    for (slot, p) in v.iter_mut().zip(&PARAMS) {
        *slot = o.getattr(p.name)?.extract()?;
    }
    let p = CoreParams::from_values(v);
    p.validate().map_err(err)?;
    Ok(p)
}

/// eta(mu_max) of SPEC §1: D = mu_max, C = 1.6411, B = 22.303 / (C mu_max), Ca = 0.9459.
#[pyfunction]
pub(super) fn eta_from_mu<'py>(py: Python<'py>, mu: f64) -> PyResult<Bound<'py, PyArray1<f64>>> {
    Ok(vehicle::checked_eta_from_mu(mu).map_err(err)?.to_vec().into_pyarray(py))
}

/// (D_f, D_r, load-weighted mean): the peak friction an eta implies.
#[pyfunction]
#[pyo3(signature = (eta, params=None))]
pub(super) fn effective_peak_friction(eta: ArrayIn<'_>, params: Option<&Bound<'_, PyAny>>) -> PyResult<(f64, f64, f64)> {
    Ok(vehicle::effective_peak_friction(&read_params(params)?, &eta_arg(&eta)?))
}

/// Continuous-time dynamics f(x, u; eta).
#[pyfunction]
#[pyo3(signature = (x, u, eta, params=None))]
pub(super) fn dynamics<'py>(py: Python<'py>, x: ArrayIn<'py>, u: ArrayIn<'py>, eta: ArrayIn<'py>, params: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (x, u) = model_args(&x, &u)?;
    let f = vehicle::dynamics(&read_params(params)?, &x, &u, &eta_arg(&eta)?);
    Ok(f.to_vec().into_pyarray(py))
}

/// Tyre friction utilisation (mu_f, mu_r) at a state.
#[pyfunction]
#[pyo3(signature = (x, eta, params=None))]
pub(super) fn tyre_friction(x: ArrayIn<'_>, eta: ArrayIn<'_>, params: Option<&Bound<'_, PyAny>>) -> PyResult<(f64, f64)> {
    let x = fixed::<NX>(&x, "x", STATE_DOC)?;
    finite(&x, "x")?;
    Ok(vehicle::tyre_friction(&read_params(params)?, &x, &eta_arg(&eta)?))
}

/// x advanced by dt with `substeps` RK4 sub-steps (the MPCC/MHE model, no plant limits).
#[pyfunction]
#[pyo3(signature = (x, u, eta, dt=0.05, substeps=1, params=None))]
pub(super) fn rk4_step<'py>(py: Python<'py>, x: ArrayIn<'py>, u: ArrayIn<'py>, eta: ArrayIn<'py>, dt: f64, substeps: usize, params: Option<&Bound<'py, PyAny>>) -> PyResult<Bound<'py, PyArray1<f64>>> {
    check_step(dt, substeps).map_err(err)?;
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
pub(super) fn step_jacobians<'py>(
    py: Python<'py>,
    x: ArrayIn<'py>,
    u: ArrayIn<'py>,
    eta: ArrayIn<'py>,
    dt: f64,
    substeps: usize,
    params: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyTuple>> {
    check_step(dt, substeps).map_err(err)?;
    let p = read_params(params)?;
    let n = match x.shape() {
        [n, 7] => *n,
        s => return Err(err(format!("x must have shape (N, 7) [{STATE_DOC}], got {s:?}"))),
    };
    if u.shape() != [n, NU] {
        return Err(err(format!("u must have shape ({n}, 2) [{INPUT_DOC}], got {:?}", u.shape())));
    }
    if eta.shape() != [NETA] && eta.shape() != [n, NETA] {
        return Err(err(format!("eta must have shape (7,) or ({n}, 7) [{ETA_DOC}], got {:?}", eta.shape())));
    }
    // Copies: other Python threads may write to the arrays while the GIL is released.
    let (xv, uv, ev) = (values(&x).into_owned(), values(&u).into_owned(), values(&eta).into_owned());
    let j = py.detach(move || core_step_jacobians(&p, &xv, &uv, &ev, dt, substeps)).map_err(err)?;
    PyTuple::new(py, [
        j.g.into_pyarray(py).reshape([n, NX])?.into_any(),
        j.dg_dx.into_pyarray(py).reshape([n, NX, NX])?.into_any(),
        j.dg_du.into_pyarray(py).reshape([n, NX, NU])?.into_any(),
        j.dg_deta.into_pyarray(py).reshape([n, NX, NETA])?.into_any(),
    ])
}
