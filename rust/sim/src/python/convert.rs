//! What every part of the binding shares: numpy arrays in, argument checks that need the
//! arrays' shapes, dicts read by key, and the core's errors as Python exceptions.
//!
//! Error mapping: a core `Err(String)` is a `ValueError` with the core's message (`err`); a
//! `PjNewton` solve that fails is `NewtonFailure` or `SingularKKT` (`failure`); a file that
//! cannot be read or a library that cannot be loaded is an `OSError`.

use crate::interior::Failure;
use crate::vehicle::{validate_eta, Eta, NETA, NU, NX};
use numpy::{AllowTypeChange, IntoPyArray, PyArrayLikeDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::borrow::Cow;

pyo3::create_exception!(admpcc._sim, NewtonFailure, PyRuntimeError,
                        "Newton's method on P_j did not converge (or found no interior start).");
pyo3::create_exception!(admpcc._sim, SingularKKT, PyRuntimeError,
                        "K is singular or too ill-conditioned for its solve to be trusted (paper Remark 1).");

/// A `ValueError` with the core's message.
pub(super) fn err(msg: String) -> PyErr {
    PyValueError::new_err(msg)
}

/// A solve's failure as its exception: `NewtonFailure`, `SingularKKT`, or `ValueError` for a bad
/// size or a failed evaluation.
pub(super) fn failure(f: Failure) -> PyErr {
    match f {
        Failure::Newton(m) => NewtonFailure::new_err(m),
        Failure::Singular(m) => SingularKKT::new_err(m),
        Failure::Error(m) => err(m),
    }
}

/// Any array-like of numbers, converted to `float64` where it is not already.
pub(super) type ArrayIn<'py> = PyArrayLikeDyn<'py, f64, AllowTypeChange>;

/// The array's values in C order, borrowed when it is contiguous.
pub(super) fn values<'a>(a: &'a ArrayIn<'_>) -> Cow<'a, [f64]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

/// The values of a 1-D array of exactly `N` entries; the error names the argument and what its
/// entries are.
pub(super) fn fixed<const N: usize>(a: &ArrayIn<'_>, name: &str, what: &str) -> PyResult<[f64; N]> {
    let v = values(a);
    if a.ndim() != 1 || v.len() != N {
        return Err(err(format!("{name} must have shape ({N},) [{what}], got {:?}", a.shape())));
    }
    Ok(std::array::from_fn(|i| v[i]))
}

/// The entries of a state, an input and an `eta`, for error messages.
pub(super) const STATE_DOC: &str = "X, Y, phi, vx, vy, r, delta";
pub(super) const INPUT_DOC: &str = "ddelta, Fa";
pub(super) const ETA_DOC: &str = "Dr, Cr, Br, Df, Cf, Bf, Ca";

/// An error naming the first non-finite entry of `v`.
pub(super) fn finite<const N: usize>(v: &[f64; N], name: &str) -> PyResult<()> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(err(format!("{name}[{i}] is not finite ({})", v[i]))),
        None => Ok(()),
    }
}

/// An `eta` argument: shape (7,), valid (`vehicle::validate_eta`).
pub(super) fn eta_arg(a: &ArrayIn<'_>) -> PyResult<Eta<f64>> {
    let e = fixed::<NETA>(a, "eta", ETA_DOC)?;
    validate_eta(&e).map_err(err)?;
    Ok(e)
}

/// A state and an input argument: shapes (7,) and (2,), finite.
pub(super) fn model_args(x: &ArrayIn<'_>, u: &ArrayIn<'_>) -> PyResult<([f64; NX], [f64; NU])> {
    let x = fixed::<NX>(x, "x", STATE_DOC)?;
    let u = fixed::<NU>(u, "u", INPUT_DOC)?;
    finite(&x, "x")?;
    finite(&u, "u")?;
    Ok((x, u))
}

/// Entry `key` of a dict argument; a missing or mistyped entry is a `ValueError` naming it.
pub(super) fn item<'py, T>(d: &Bound<'py, PyDict>, key: &str) -> PyResult<T>
where
    T: for<'a> FromPyObject<'a, 'py>,
    for<'a> <T as FromPyObject<'a, 'py>>::Error: Into<PyErr>,
{
    let value = d.get_item(key)?.ok_or_else(|| err(format!("missing entry {key:?}")))?;
    value.extract::<T>().map_err(|e| err(format!("entry {key:?}: {}", e.into())))
}

/// A 1-D `float64` array owning `v`.
pub(super) fn vector<'py>(py: Python<'py>, v: Vec<f64>) -> Bound<'py, PyAny> {
    v.into_pyarray(py).into_any()
}
