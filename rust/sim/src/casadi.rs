//! Functions of a CasADi-generated C library (`admpcc.mpcc_nlp.compiled_library`), called in
//! place: the P_j Newton iteration (`interior`) evaluates the MPCC's compiled `nlp_f`,
//! `nlp_grad_f` and the rows' Jacobian and Lagrangian's Hessian without a round trip through
//! Python.
//!
//! CasADi's C interface, per function `name`: `int name(const double** arg, double** res,
//! casadi_int* iw, double* w, int mem)`, its work sizes from `name_work`, the compressed
//! sparsity of each input and output from `name_sparsity_in/out` (`nrow, ncol, colind[ncol+1],
//! row[nnz]`, or `nrow, ncol, 1` when dense), and thread memory from `name_checkout/release`.
//! `casadi_int` must be 64-bit and `casadi_real` a double: `NlpFunctions::load` checks both
//! with the library's `mpcc_nlp_casadi_int_size` and `mpcc_nlp_casadi_real_size`.
//!
//! The rows' Jacobian and the Lagrangian's Hessian come from the library's `lanes_jac_g` and
//! `lanes_hess_l` instead (`admpcc.lanes`: the same nonzeros, several stages per vector
//! instruction): `int lanes_jac_g(const double* x, const double* p, double* g, double* jac)`,
//! `int lanes_hess_l(const double* x, const double* p, double sigma, const double* lam,
//! double* hess)`, with their sizes from `int lanes_sizes(long long* out)` (`x`, `p`, `g`,
//! the Jacobian's and the Hessian's nonzeros).

use libloading::{Library, Symbol};
use std::sync::Arc;

// `arg` and `res` are arrays of `sz_arg` and `sz_res` pointers: past the inputs and outputs the
// function keeps pointers of its own there, so both arrays are written.
type Eval = unsafe extern "C" fn(*mut *const f64, *mut *mut f64, *mut i64, *mut f64, i32) -> i32;
type Work = unsafe extern "C" fn(*mut i64, *mut i64, *mut i64, *mut i64) -> i32;
type Count = unsafe extern "C" fn() -> i64;
type Sparsity = unsafe extern "C" fn(i64) -> *const i64;
type Checkout = unsafe extern "C" fn() -> i32;
type Release = unsafe extern "C" fn(i32);

/// One function of the library, with its work buffers and outputs.
pub struct Function {
    eval: Eval,
    release: Option<Release>,
    mem: i32,
    nnz_in: Vec<usize>,
    arg: Vec<*const f64>,
    res_ptr: Vec<*mut f64>,
    iw: Vec<i64>,
    w: Vec<f64>,
    res: Vec<Vec<f64>>,
    name: String,
    _lib: Arc<Library>,
}

// The raw pointers are scratch space filled before each call; the library's functions are
// plain C without hidden state beyond the checked-out memory this value owns.
unsafe impl Send for Function {}
// Shared references only read the sizes and outputs; calls need `&mut`.
unsafe impl Sync for Function {}

/// Opens the library at `path`.
pub fn open(path: &str) -> Result<Arc<Library>, String> {
    // SAFETY: loading runs the library's initialisers; CasADi-generated code has none.
    unsafe { Library::new(path) }.map(Arc::new).map_err(|e| format!("cannot load {path}: {e}"))
}

fn symbol<T: Copy>(lib: &Library, name: &str) -> Result<T, String> {
    // SAFETY: the symbol's type is the one of CasADi's generated interface (module docs).
    unsafe { lib.get::<T>(name.as_bytes()) }.map(|s: Symbol<T>| *s).map_err(|_| format!("the library has no function {name}"))
}

/// `nnz` of a compressed CasADi sparsity pattern.
fn nnz(sp: *const i64) -> Result<usize, String> {
    if sp.is_null() {
        return Err("null sparsity pattern".into());
    }
    // SAFETY: the pattern is `nrow, ncol, colind[ncol + 1], ...` (module docs), or for a dense
    // matrix `nrow, ncol, 1` (a sparse pattern's colind starts at 0).
    unsafe {
        let (nrow, ncol) = (*sp as usize, *sp.add(1) as usize);
        Ok(if *sp.add(2) == 1 { nrow * ncol } else { *sp.add(2 + ncol) as usize })
    }
}

impl Function {
    /// The function `name` of `lib`.
    pub fn load(lib: &Arc<Library>, name: &str) -> Result<Function, String> {
        let eval: Eval = symbol(lib, name)?;
        let work: Work = symbol(lib, &format!("{name}_work"))?;
        let (n_in, n_out): (Count, Count) = (symbol(lib, &format!("{name}_n_in"))?, symbol(lib, &format!("{name}_n_out"))?);
        let (sp_in, sp_out): (Sparsity, Sparsity) =
            (symbol(lib, &format!("{name}_sparsity_in"))?, symbol(lib, &format!("{name}_sparsity_out"))?);
        // SAFETY: CasADi's interface functions, called with the arguments they document.
        unsafe {
            let (ni, no) = (n_in() as usize, n_out() as usize);
            let nnz_in = (0..ni).map(|i| nnz(sp_in(i as i64))).collect::<Result<Vec<_>, _>>()?;
            let nnz_out = (0..no).map(|i| nnz(sp_out(i as i64))).collect::<Result<Vec<_>, _>>()?;
            let (mut sz_arg, mut sz_res, mut sz_iw, mut sz_w) = (0i64, 0i64, 0i64, 0i64);
            if work(&mut sz_arg, &mut sz_res, &mut sz_iw, &mut sz_w) != 0 {
                return Err(format!("{name}_work failed"));
            }
            let checkout: Option<Checkout> = symbol(lib, &format!("{name}_checkout")).ok();
            let release: Option<Release> = symbol(lib, &format!("{name}_release")).ok();
            let mem = checkout.map_or(0, |c| c());
            let mut res: Vec<Vec<f64>> = nnz_out.iter().map(|&n| vec![0.0; n]).collect();
            let mut res_ptr: Vec<*mut f64> = res.iter_mut().map(|r| r.as_mut_ptr()).collect();
            res_ptr.resize(sz_res.max(no as i64) as usize, std::ptr::null_mut());
            Ok(Function { eval, release, mem, nnz_in, arg: vec![std::ptr::null(); sz_arg.max(ni as i64) as usize],
                          res_ptr, iw: vec![0; sz_iw as usize], w: vec![0.0; sz_w as usize], res,
                          name: name.to_string(), _lib: lib.clone() })
        }
    }

    /// Evaluates at `args` (one slice per input, its nonzeros); the outputs are then in `out`.
    pub fn call(&mut self, args: &[&[f64]]) -> Result<(), String> {
        if args.len() != self.nnz_in.len() || args.iter().zip(&self.nnz_in).any(|(a, &n)| a.len() != n) {
            return Err(format!("{}: wrong number or size of arguments", self.name));
        }
        for (slot, a) in self.arg.iter_mut().zip(args) {
            *slot = a.as_ptr();
        }
        // SAFETY: every input points at nnz_in values, every output at a buffer of its nnz,
        // and the work arrays have the sizes `name_work` asked for.
        let flag = unsafe {
            (self.eval)(self.arg.as_mut_ptr(), self.res_ptr.as_mut_ptr(), self.iw.as_mut_ptr(), self.w.as_mut_ptr(), self.mem)
        };
        if flag != 0 {
            return Err(format!("{} failed (flag {flag})", self.name));
        }
        Ok(())
    }

    pub fn out(&self, i: usize) -> &[f64] {
        &self.res[i]
    }
}

impl Drop for Function {
    fn drop(&mut self) {
        if let Some(release) = self.release {
            // SAFETY: releases the memory checked out in `load`.
            unsafe { release(self.mem) }
        }
    }
}

type LanesJac = unsafe extern "C" fn(*const f64, *const f64, *mut f64, *mut f64) -> i32;
type LanesHess = unsafe extern "C" fn(*const f64, *const f64, f64, *const f64, *mut f64) -> i32;
type LanesSizes = unsafe extern "C" fn(*mut i64) -> i32;

/// The MPCC's NLP functions from its compiled library, as the Newton iteration's oracle.
pub struct NlpFunctions {
    f: Function,
    grad_f: Function,
    jac_g: LanesJac,
    hess_l: LanesHess,
    /// `x`, `p`, `g`, the Jacobian's and the Hessian's nonzeros.
    sizes: [usize; 5],
    _lib: Arc<Library>,
}

impl NlpFunctions {
    /// `nlp_f`, `nlp_grad_f`, `lanes_jac_g` and `lanes_hess_l` of the library at `path`.
    pub fn load(path: &str) -> Result<Self, String> {
        let lib = open(path)?;
        for (name, bytes) in [("mpcc_nlp_casadi_int_size", 8), ("mpcc_nlp_casadi_real_size", 8)] {
            let size: unsafe extern "C" fn() -> i32 = symbol(&lib, name)?;
            // SAFETY: no arguments, returns an int (CasADi's generated interface).
            if unsafe { size() } != bytes {
                return Err(format!("{path}: {name} is not {bytes}"));
            }
        }
        let lanes_sizes: LanesSizes = symbol(&lib, "lanes_sizes")?;
        let mut n = [0i64; 5];
        // SAFETY: writes the 5 sizes (module docs).
        if unsafe { lanes_sizes(n.as_mut_ptr()) } != 0 || n.iter().any(|&v| v < 0) {
            return Err(format!("{path}: lanes_sizes failed"));
        }
        let sizes = n.map(|v| v as usize);
        let (f, grad_f) = (Function::load(&lib, "nlp_f")?, Function::load(&lib, "nlp_grad_f")?);
        if f.out(0).len() != 1 || grad_f.out(0).len() != sizes[0] || f.nnz_in != [sizes[0], sizes[1]] {
            return Err(format!("{path}: nlp_f must be a scalar and nlp_grad_f and lanes_sizes agree on x and p"));
        }
        Ok(NlpFunctions { f, grad_f, jac_g: symbol(&lib, "lanes_jac_g")?, hess_l: symbol(&lib, "lanes_hess_l")?,
                          sizes, _lib: lib })
    }

    fn check(&self, z: &[f64], p: &[f64], outs: &[(usize, usize)], what: &str) -> Result<(), String> {
        if z.len() != self.sizes[0] || p.len() != self.sizes[1] || outs.iter().any(|&(have, want)| have != want) {
            return Err(format!("{what}: wrong size of an argument or output"));
        }
        Ok(())
    }
}

fn copy(dst: &mut [f64], src: &[f64], what: &str) -> Result<(), String> {
    if dst.len() != src.len() {
        return Err(format!("{what}: {} values, expected {}", src.len(), dst.len()));
    }
    dst.copy_from_slice(src);
    Ok(())
}

impl crate::interior::Oracle for NlpFunctions {
    fn f(&mut self, z: &[f64], p: &[f64]) -> Result<f64, String> {
        self.f.call(&[z, p])?;
        Ok(self.f.out(0)[0])
    }
    fn grad_f(&mut self, z: &[f64], p: &[f64], out: &mut [f64]) -> Result<(), String> {
        self.grad_f.call(&[z, p])?;
        copy(out, self.grad_f.out(0), "nlp_grad_f")
    }
    fn jac_g(&mut self, z: &[f64], p: &[f64], g: &mut [f64], jnz: &mut [f64]) -> Result<(), String> {
        self.check(z, p, &[(g.len(), self.sizes[2]), (jnz.len(), self.sizes[3])], "lanes_jac_g")?;
        // SAFETY: every pointer holds the values lanes_sizes gives (checked above).
        let flag = unsafe { (self.jac_g)(z.as_ptr(), p.as_ptr(), g.as_mut_ptr(), jnz.as_mut_ptr()) };
        if flag != 0 {
            return Err(format!("lanes_jac_g failed (flag {flag})"));
        }
        Ok(())
    }
    fn hess_l(&mut self, z: &[f64], p: &[f64], on_g: &[f64], out: &mut [f64]) -> Result<(), String> {
        self.check(z, p, &[(on_g.len(), self.sizes[2]), (out.len(), self.sizes[4])], "lanes_hess_l")?;
        // SAFETY: as in jac_g; the cost's weight is 1.
        let flag = unsafe { (self.hess_l)(z.as_ptr(), p.as_ptr(), 1.0, on_g.as_ptr(), out.as_mut_ptr()) };
        if flag != 0 {
            return Err(format!("lanes_hess_l failed (flag {flag})"));
        }
        Ok(())
    }
    fn sizes(&self) -> (usize, usize, usize) {
        (self.sizes[2], self.sizes[3], self.sizes[4])
    }
}
