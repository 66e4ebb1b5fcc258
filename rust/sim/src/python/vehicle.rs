//! The car: `VehicleParams` and the model functions of `vehicle` and `integrator`.

use super::convert::{eta_arg, err, finite, fixed, model_args, values, ArrayIn, ETA_DOC, INPUT_DOC, STATE_DOC};
use crate::integrator::{check_step, rk4, step_jacobians as core_step_jacobians};
use crate::vehicle::{self, with_vehicle_params, VehicleParams as CoreParams, NETA, NPARAMS, NU, NX, PARAMS};
use numpy::{IntoPyArray, PyArray1, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyString, PyTuple};

/// Vehicle parameters (SPEC §1); the defaults are the paper's car.
///
/// Keyword arguments only, each optional, checked as the simulator checks them: a ValueError
/// names the bad field, a TypeError says a value is not a number. ``delta_max``,
/// ``ddelta_max`` and ``accel_max`` are the actuator limits (|Fa| <= accel_max * m). Below
/// ``v_kin_hi`` the plant blends into a kinematic bicycle (fully kinematic below ``v_kin_lo``;
/// ``vy`` and ``r`` relax to their kinematic values with time constant ``tau_kin``) and below
/// ``v_stop`` the resisting forces fade out so a stopped car stays stopped; at
/// ``vx >= v_kin_hi`` the model is exactly the paper's.
#[pyclass(frozen, module = "admpcc._sim")]
pub(super) struct VehicleParams {
    inner: CoreParams,
}

/// A parameter's value: any real number but a bool (the rule of the former Python dataclass).
fn number(obj: &Bound<'_, PyAny>) -> PyResult<f64> {
    let not_a_number = || PyTypeError::new_err(format!("a vehicle parameter must be a number, got {}", type_name(obj)));
    if obj.is_instance_of::<PyBool>() {
        return Err(not_a_number());
    }
    obj.extract::<f64>().map_err(|_| not_a_number())
}

fn type_name(obj: &Bound<'_, PyAny>) -> String {
    obj.get_type().name().map_or_else(|_| "?".into(), |n| n.to_string())
}

impl VehicleParams {
    fn checked(inner: CoreParams) -> PyResult<Self> {
        inner.validate().map_err(err)?;
        Ok(VehicleParams { inner })
    }
}

/// The `params=` argument of the model functions and the simulators: a `VehicleParams`, any
/// object with its attributes, or None for
/// the defaults; validated (`vehicle::VehicleParams::validate`).
pub(super) fn read_params(obj: Option<&Bound<'_, PyAny>>) -> PyResult<CoreParams> {
    let Some(o) = obj.filter(|o| !o.is_none()) else {
        return Ok(CoreParams::default());
    };
    if let Ok(p) = o.cast::<VehicleParams>() {
        return Ok(p.get().inner.clone());
    }
    let mut v = [0.0; NPARAMS];
    for (slot, p) in v.iter_mut().zip(&PARAMS) {
        *slot = o.getattr(p.name)?.extract()?;
    }
    let p = CoreParams::from_values(v);
    p.validate().map_err(err)?;
    Ok(p)
}

/// The class's methods, with a constructor argument and a getter per field of the core's one
/// list (`vehicle::with_vehicle_params`).
macro_rules! vehicle_params_class {
    ($($field:ident, $name:ident, $default:tt, $rule:ident, $doc:tt;)*) => {
        #[pymethods]
        impl VehicleParams {
            #[new]
            #[pyo3(signature = (*, $($name = $default),*))]
            #[allow(non_snake_case, clippy::too_many_arguments, clippy::redundant_field_names)]
            fn new($(#[pyo3(from_py_with = number)] $name: f64),*) -> PyResult<Self> {
                Self::checked(CoreParams { $($field: $name),* })
            }

            $(
                #[doc = $doc]
                #[getter($name)]
                fn $field(&self) -> f64 {
                    self.inner.$field
                }
            )*

            /// Wheelbase lf + lr, m.
            #[getter(L)]
            fn wheelbase(&self) -> f64 {
                self.inner.wheelbase()
            }

            /// Drive/brake force limit accel_max * m, N.
            #[getter]
            fn fa_max(&self) -> f64 {
                self.inner.fa_max()
            }

            /// Static loads (Fz_f, Fz_r), N.
            fn axle_loads(&self) -> (f64, f64) {
                self.inner.axle_loads()
            }

            /// The field names, in the order of the constructor's arguments.
            #[staticmethod]
            fn field_names<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyTuple>> {
                PyTuple::new(py, PARAMS.iter().map(|p| p.name))
            }

            /// A copy with the fields named in `changes` replaced (checked as the constructor
            /// checks them).
            #[pyo3(signature = (**changes))]
            fn replace(&self, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                let mut v = self.inner.values();
                for (key, value) in changes.into_iter().flatten() {
                    let key = key.cast::<PyString>()?.to_cow()?;
                    let i = PARAMS.iter().position(|p| p.name == key).ok_or_else(|| {
                        PyTypeError::new_err(format!("VehicleParams.replace() got an unexpected keyword argument '{key}'"))
                    })?;
                    v[i] = number(&value).map_err(|_| {
                        PyTypeError::new_err(format!("VehicleParams.{key} must be a number, got {}", type_name(&value)))
                    })?;
                }
                Self::checked(CoreParams::from_values(v))
            }

            /// `replace`, for `copy.replace`.
            #[pyo3(signature = (**changes))]
            fn __replace__(&self, changes: Option<&Bound<'_, PyDict>>) -> PyResult<Self> {
                self.replace(changes)
            }

            /// The constructor's keyword arguments, for `pickle` and `copy`.
            fn __getnewargs_ex__<'py>(&self, py: Python<'py>) -> PyResult<(Bound<'py, PyTuple>, Bound<'py, PyDict>)> {
                let kwargs = PyDict::new(py);
                for (p, v) in PARAMS.iter().zip(self.inner.values()) {
                    kwargs.set_item(p.name, v)?;
                }
                Ok((PyTuple::empty(py), kwargs))
            }

            fn __eq__(&self, other: &Bound<'_, Self>) -> bool {
                self.inner == other.get().inner
            }

            /// The hash of the tuple of the values (as a frozen dataclass's).
            fn __hash__(&self, py: Python<'_>) -> PyResult<isize> {
                PyTuple::new(py, self.inner.values())?.hash()
            }

            fn __repr__(&self, py: Python<'_>) -> PyResult<String> {
                let mut fields = Vec::with_capacity(NPARAMS);
                for (p, v) in PARAMS.iter().zip(self.inner.values()) {
                    fields.push(format!("{}={}", p.name, PyFloat::new(py, v).repr()?));
                }
                Ok(format!("VehicleParams({})", fields.join(", ")))
            }
        }
    };
}
with_vehicle_params!(vehicle_params_class);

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
