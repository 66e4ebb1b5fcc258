//! The smoothed MPCC `P_j`: its KKT matrix (`KKT`) and Newton's method on it (`PjNewton`).
//!
//! Both take their structure as dicts of arrays built by the Python side (`KKTPattern`,
//! `KKTAssembly` and `PjStructure` in the stubs); a missing or mistyped entry is a ValueError
//! naming it.

use super::convert::{err, failure, item, values, vector, ArrayIn, SingularKKT};
use crate::casadi::NlpFunctions;
use crate::interior::{Failure, Newton, Solution, Structure};
use crate::kkt::{Assembly, Outer, StageKkt};
use numpy::{IntoPyArray, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyOSError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `K` of `P_j` for one fixed pattern: its assembly from the NLP's nonzeros and its stage-wise
/// (Riccati) solve (`kkt`). `pattern`: dim, indptr, indices, offsets, nx, dynamics, initial;
/// `assembly`: hused, hoff, outer_a, outer_b, outer_k, bounded, nz, eps2, jeq, slot.
#[pyclass(module = "admpcc._sim", name = "KKT")]
pub(super) struct Kkt {
    assembly: Assembly,
    stages: StageKkt,
}

#[pymethods]
impl Kkt {
    #[new]
    fn new(pattern: &Bound<'_, PyDict>, assembly: &Bound<'_, PyDict>) -> PyResult<Self> {
        let stages = StageKkt::new(item(pattern, "dim")?, item(pattern, "indptr")?, item(pattern, "indices")?,
                                   item(pattern, "offsets")?, item(pattern, "nx")?, item(pattern, "dynamics")?,
                                   item(pattern, "initial")?).map_err(err)?;
        let (a, b, k): (Vec<usize>, Vec<usize>, Vec<usize>) =
            (item(assembly, "outer_a")?, item(assembly, "outer_b")?, item(assembly, "outer_k")?);
        let outer = Outer::from_columns(&a, &b, &k).map_err(err)?;
        let assembly = Assembly { hused: item(assembly, "hused")?, hoff: item(assembly, "hoff")?, outer,
                                  bounded: item(assembly, "bounded")?, nz: item(assembly, "nz")?,
                                  eps2: item(assembly, "eps2")?, jeq: item(assembly, "jeq")?,
                                  slot: item(assembly, "slot")?, nnz: stages.nnz() };
        Ok(Kkt { assembly, stages })
    }

    /// The nonzeros of `K` (CSC order) from the Hessian's and Jacobian's nonzeros and the
    /// barrier weights `sigma`.
    fn assemble<'py>(&self, py: Python<'py>, hnz: ArrayIn<'py>, jnz: ArrayIn<'py>, sigma: ArrayIn<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (h, j, s) = (values(&hnz), values(&jnz), values(&sigma));
        let assembly = &self.assembly;
        let data = py.detach(|| assembly.checked_assemble(&h, &j, &s)).map_err(err)?;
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
    fn check(&self, py: Python<'_>, rhs: ArrayIn<'_>, x: ArrayIn<'_>) -> PyResult<(f64, f64)> {
        let dim = self.stages.dim();
        let cols = match (rhs.shape(), x.shape()) {
            ([n, k], [m, l]) if *n == dim && *m == dim && k == l => *k,
            (s, t) => return Err(err(format!("rhs and x must both have shape ({dim}, k), got {s:?} and {t:?}"))),
        };
        let (rv, xv) = (values(&rhs), values(&x));
        let stages = &self.stages;
        py.detach(|| stages.check(&rv, &xv, cols)).map_err(err)
    }
}

/// Newton's method on `P_j` (`interior`) over the MPCC's compiled `library`. `structure`: nz,
/// eq, eq_rhs, rows, xb, sign, bound, floor, restore, slack, widen, jrow, jcol, eps1, eps2
/// (`interior::Structure`).
#[pyclass(module = "admpcc._sim")]
pub(super) struct PjNewton {
    inner: Newton<NlpFunctions>,
}

/// `PjNewton.solve`'s dict (`PjSolution` in the stubs).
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
    fn new(library: &str, structure: &Bound<'_, PyDict>, kkt: &Kkt) -> PyResult<Self> {
        let s = structure;
        let st = Structure { nz: item(s, "nz")?, eq: item(s, "eq")?, eq_rhs: item(s, "eq_rhs")?, rows: item(s, "rows")?,
                             xb: item(s, "xb")?, sign: item(s, "sign")?, bound: item(s, "bound")?,
                             floor: item(s, "floor")?, restore: item(s, "restore")?, slack: item(s, "slack")?,
                             widen: item(s, "widen")?, jrow: item(s, "jrow")?, jcol: item(s, "jcol")?,
                             eps1: item(s, "eps1")?, eps2: item(s, "eps2")? };
        let oracle = NlpFunctions::load(library).map_err(PyOSError::new_err)?;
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
