//! The pyo3 binding `admpcc._sim`: a thin typed layer over the pure Rust core. Every bad input
//! becomes a Python `ValueError`/`TypeError` naming the field; heavy batch work releases the GIL.
//!
//! One file per concern: `convert` (arrays, argument checks, errors), `vehicle` (parameters and
//! model functions), `track` (track, surface map, reference path), `sim` (one car and a batch),
//! `smoothed` (the smoothed MPCC's KKT matrix and Newton solve). The dicts the functions return
//! and take are described key by key in `python/admpcc/_sim.pyi`.

mod convert;
mod sim;
mod smoothed;
mod track;
mod vehicle;

use crate::casadi::{LANES_HESS_L, LANES_JAC_G, LANES_SIZES, LANES_WIDTH, LIBRARY_PREFIX, NLP_F, NLP_GRAD_F};
use crate::simd::Simd;
use crate::vehicle::{NETA, NU, NX};
use pyo3::prelude::*;

/// The vector instruction set of this process's batch code and generated stage code:
/// `"avx512"`, `"avx2"` or `"scalar"` (`ADMPCC_SIMD`, else the widest this CPU has); a bad
/// `ADMPCC_SIMD` is a `ValueError` that says why.
#[pyfunction]
fn simd() -> PyResult<&'static str> {
    crate::simd::selected().map(Simd::name).map_err(convert::err)
}

/// The paths this CPU runs, widest first (what `ADMPCC_SIMD` may name here).
#[pyfunction]
fn simd_paths() -> Vec<&'static str> {
    Simd::ALL.into_iter().filter(|s| s.available()).map(Simd::name).collect()
}

#[pymodule]
fn _sim(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(vehicle::eta_from_mu, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle::effective_peak_friction, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle::dynamics, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle::tyre_friction, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle::rk4_step, m)?)?;
    m.add_function(wrap_pyfunction!(vehicle::step_jacobians, m)?)?;
    m.add_function(wrap_pyfunction!(simd, m)?)?;
    m.add_function(wrap_pyfunction!(simd_paths, m)?)?;
    m.add_class::<vehicle::VehicleParams>()?;
    m.add_class::<track::Track>()?;
    m.add_class::<track::SurfaceMap>()?;
    m.add_class::<sim::Sim>()?;
    m.add_class::<sim::BatchSim>()?;
    m.add_class::<track::Reference>()?;
    m.add_class::<smoothed::Kkt>()?;
    m.add_class::<smoothed::PjNewton>()?;
    m.add("NewtonFailure", m.py().get_type::<convert::NewtonFailure>())?;
    m.add("SingularKKT", m.py().get_type::<convert::SingularKKT>())?;
    m.add("NX", NX)?;
    m.add("NU", NU)?;
    m.add("NETA", NETA)?;
    // The C interface of the MPCC's compiled library (`casadi`), for the Python generators.
    for (name, value) in [("LIBRARY_PREFIX", LIBRARY_PREFIX), ("NLP_F", NLP_F), ("NLP_GRAD_F", NLP_GRAD_F),
                          ("LANES_JAC_G", LANES_JAC_G), ("LANES_HESS_L", LANES_HESS_L),
                          ("LANES_SIZES", LANES_SIZES), ("LANES_WIDTH", LANES_WIDTH)] {
        m.add(name, value)?;
    }
    Ok(())
}
