//! Stage-wise (Riccati) solve of the KKT system of an optimal control problem: the Newton steps
//! and the implicit-function-theorem sensitivities of the MPCC's smoothed problem `P_j`
//! (`admpcc.smoothed.kkt` assembles the matrix, this module factorises it).
//!
//! The variables are stages `y_i = (z_i, w_i)`, `i = 0..=N`, contiguous and in order, with a
//! state part `z_i` of `nx` values first. The matrix is
//!
//! ```text
//! K = [[Q, J'], [J, 0]],   Q = blockdiag(Q_0, ..., Q_N),
//! J: initial rows  G z_0 = c  and dynamics rows  E_i z_{i+1} + C_i y_i = b_i  (i < N),
//! ```
//!
//! with `G` and every `E_i` diagonal. `K [y; lam] = [a; b]` are the conditions of the quadratic
//! problem `min 1/2 y'Qy - a'y` subject to `J y = b`, whose cost-to-go from stage `i` is
//! `1/2 z_i' P_i z_i - p_i' z_i`. Backwards, with `M_i = Q_i + C_i' P_{i+1} C_i` (rows scaled
//! so that `E_i = I`), the inputs `w_i` are eliminated: `w_i = M_ww^-1 (m_w - M_wz z_i)` and
//! `P_i = M_zz - M_zw M_ww^-1 M_wz`; forwards, `z_0 = c / G`, each stage's `w_i` and `z_{i+1}`
//! follow, and the multipliers from the stationarity of `z_{i+1}` (`lam_i = -(P_{i+1} z_{i+1} -
//! p_{i+1})`) and of `z_0`. The work is `O(N (nx + nw)^3)` in dense blocks of 15 (the MPCC's
//! stages), against a general sparse factorisation of the whole `K`. The blocks' rows are
//! padded to a width known at compile time, and the kernels are compiled for each vector path
//! of `crate::simd`; every path and width computes the same values as loops over the blocks'
//! own columns, bit for bit (`riccati.rs`).
//!
//! Needs every `M_ww` (the reduced Hessians of the inputs) nonsingular, which holds where the
//! barrier and the input weights make them positive definite; where one is singular, `factor`
//! falls back to a dense LU (nalgebra's) of the equilibrated `K` instead of returning garbage, and
//! `positive` tells whether all of them are positive definite, i.e. whether `K` has the
//! inertia of a minimum (the Newton iteration's inertia correction). The elimination meets
//! barrier terms up to `1e13` times larger than the rest of `Q` and loses accuracy to them, so a
//! solve that needs it (the sensitivities; not a Newton step) is followed by one step of
//! iterative refinement against `K` itself (`solve` with `refine`), which makes it backward
//! stable in the equilibrated system (`check`; `tests/test_sensitivity.py` holds it to a dense
//! LU of the equilibrated `K`).
//!
//! `new` maps the pattern onto the stage blocks (this file), `factor` runs the recursion
//! (`riccati.rs`); `solve` substitutes (`solve.rs`), `check` gives Remark 1's numbers (`condition.rs`),
//! `Assembly` builds `K`'s nonzeros from the NLP's (`assembly.rs`).

mod assembly;
mod condition;
mod dense;
mod riccati;
mod solve;

pub use assembly::{Assembly, Outer};
use crate::simd::Simd;
use nalgebra::{DMatrix, DVector, Dyn, LU};

/// The widths the stage blocks' rows are padded to (`StageKkt::width`): the kernels are
/// compiled for each, so that their row loops have a length known at compile time.
const WIDTHS: [usize; 4] = [8, 16, 32, 64];

/// The columns that a solve with several right-hand sides substitutes at once, the lanes of
/// its vector operations.
const LANES: usize = 16;

/// Per stage: sizes, the blocks of `K` and their factorisation. Every matrix is stored row
/// after row, each row `width` values long (zeros past its own columns), and the transposes
/// that the substitutions walk along rows are kept beside their matrices.
#[derive(Clone, Debug, Default)]
struct Stage {
    n: usize,          // nx + nw
    nc: usize,         // 1 + the last column of C_i with a structural nonzero (C_i's width in use)
    q: usize,          // offset of Q_i (n rows) in `StageKkt::blocks`
    c: usize,          // offset of C_i (nx rows; scaled by 1 / E_i in `factor`)
    m: Vec<f64>,       // M_i, n rows, exactly symmetric
    lu: Vec<f64>,      // LU of M_ww, nw rows
    piv: Vec<usize>,
    gain: Vec<f64>,    // M_ww^-1 M_wz, nw rows
    gain_t: Vec<f64>,  // its transpose, nx rows
    p: Vec<f64>,       // P_i, nx rows
    p_t: Vec<f64>,     // its transpose, nx rows
    c_t: Vec<f64>,     // C_i' (scaled), nc rows
    // per solve, `LANES` columns of each row (one row per variable of the stage)
    mv: Vec<f64>,      // m_i
    lv: Vec<f64>,      // M_ww^-1 m_w
    pv: Vec<f64>,      // p_i
}

/// The dense fallback: the LU with partial pivoting of the equilibrated `K` (`D K D`, `D` one
/// over the square root of each column's largest entry) and `D`'s diagonal, `scale`.
#[derive(Clone, Debug)]
struct Dense {
    lu: LU<f64, Dyn, Dyn>,
    scale: Vec<f64>,
}

/// The factorisation of one fixed sparsity pattern of `K` (see the module documentation).
#[derive(Clone, Debug)]
pub struct StageKkt {
    dim: usize,
    nx: usize,
    /// The rows' padded length: the narrowest of `WIDTHS` that holds the widest stage.
    width: usize,
    offsets: Vec<usize>,
    dyn_rows: Vec<usize>,
    init_rows: Vec<usize>,
    indptr: Vec<usize>,
    indices: Vec<usize>,
    /// Position in `blocks` of each nonzero of K: Q_i and C_i of each stage, then E (N x nx),
    /// G (nx) and one slot that takes the entries of J' (the same values as J's).
    dest: Vec<usize>,
    blocks: Vec<f64>,
    e: usize,
    data: Vec<f64>,
    stages: Vec<Stage>,
    work: Vec<f64>,
    /// The vector path of the kernels (`crate::simd::selected`).
    simd: Simd,
    /// Where a stage block is singular: the dense fallback.
    dense: Option<Dense>,
    /// Whether every `M_ww` of the last factorisation is positive definite: the inertia of a
    /// minimum, `K` with `nvar` positive and as many negative eigenvalues as equality rows.
    positive: bool,
}

impl StageKkt {
    /// The pattern of `K` (`dim x dim`, CSC `indptr`, `indices`), the stage boundaries
    /// `offsets` (`N + 2` values from 0 to the number of variables), the state size `nx`, the
    /// row of `K` of each dynamics row (`N x nx`, component `k` of stage `i` at `i * nx + k`)
    /// and of each initial row (`nx`). Errors name the first entry that does not fit the
    /// structure.
    pub fn new(dim: usize, indptr: Vec<usize>, indices: Vec<usize>, offsets: Vec<usize>, nx: usize,
               dyn_rows: Vec<usize>, init_rows: Vec<usize>) -> Result<Self, String> {
        if indptr.len() != dim + 1 || indptr[0] != 0 || indptr.windows(2).any(|w| w[0] > w[1])
            || indptr[dim] != indices.len() || indices.iter().any(|&r| r >= dim) {
            return Err(format!("indptr and indices are not a CSC pattern of a {dim} x {dim} matrix"));
        }
        let n_st = offsets.len().saturating_sub(1);
        if n_st < 2 || offsets[0] != 0 || offsets.windows(2).any(|w| w[1] < w[0] + nx + 1) {
            return Err("offsets must start at 0 and give at least 2 stages, each wider than nx".into());
        }
        let nvar = offsets[n_st];
        if dyn_rows.len() != (n_st - 1) * nx || init_rows.len() != nx {
            return Err(format!("expected {} dynamics rows and {nx} initial rows, got {} and {}",
                               (n_st - 1) * nx, dyn_rows.len(), init_rows.len()));
        }
        let mut row_of = vec![None; dim]; // equality row -> (stage, component) or initial (N, k)
        for (j, &r) in dyn_rows.iter().chain(init_rows.iter()).enumerate() {
            if r < nvar || r >= dim || row_of[r].is_some() {
                return Err(format!("row {r} of K is not a distinct equality row"));
            }
            row_of[r] = Some((j / nx, j % nx));
        }
        if nvar + dyn_rows.len() + nx != dim {
            return Err(format!("K has {dim} rows, but {nvar} variables and {} equality rows",
                               dyn_rows.len() + nx));
        }
        let stage_of = |v: usize| offsets.partition_point(|&o| o <= v) - 1;
        let widest = offsets.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        let width = *WIDTHS.iter().find(|&&w| w >= widest)
            .ok_or_else(|| format!("a stage of {widest} variables is wider than the widest kernel ({})", WIDTHS[3]))?;
        let (mut stages, mut at) = (Vec::with_capacity(n_st), 0);
        for i in 0..n_st {
            let n = offsets[i + 1] - offsets[i];
            let nw = n - nx;
            let c_len = if i + 1 < n_st { nx * width } else { 0 };
            let rows = |r: usize| vec![0.0; r * width];
            stages.push(Stage { n, nc: 0, q: at, c: at + n * width, m: rows(n), lu: rows(nw), piv: vec![0; nw],
                                gain: rows(nw), gain_t: rows(nx), p: rows(nx), p_t: rows(nx), c_t: rows(n),
                                mv: rows(LANES), lv: rows(LANES), pv: rows(LANES) });
            at += n * width + c_len;
        }
        let (e, g, dump) = (at, at + (n_st - 1) * nx, at + n_st * nx);
        let mut dest = Vec::with_capacity(indices.len());
        for col in 0..dim {
            for &row in &indices[indptr[col]..indptr[col + 1]] {
                let slot = match (row < nvar, col < nvar) {
                    (true, true) if stage_of(row) == stage_of(col) => {
                        let st = &stages[stage_of(col)];
                        let o = offsets[stage_of(col)];
                        Some(st.q + (row - o) * width + col - o)
                    }
                    (true, false) => Some(dump),
                    (false, true) => {
                        let (i, k) = row_of[row].expect("every row past the variables is mapped");
                        let s = stage_of(col);
                        let local = col - offsets[s];
                        if i == n_st - 1 {
                            (s == 0 && local == k).then_some(g + k)
                        } else if s == i {
                            stages[i].nc = stages[i].nc.max(local + 1);
                            Some(stages[i].c + k * width + local)
                        } else {
                            (s == i + 1 && local == k).then_some(e + i * nx + k)
                        }
                    }
                    _ => None,
                };
                dest.push(slot.ok_or_else(|| format!("entry ({row}, {col}) of K does not fit the stage structure"))?);
            }
        }
        let work = vec![0.0; nx.max(widest) * width];
        Ok(StageKkt { dim, nx, width, offsets, dyn_rows, init_rows, indptr, indices, dest,
                      blocks: vec![0.0; dump + 1], e, data: Vec::new(), stages, work,
                      simd: crate::simd::selected()?, dense: None, positive: false })
    }

    /// Runs the kernels on `simd` from now on instead of the path `crate::simd::selected`
    /// chose (every path computes the same values, bit for bit); an error where this CPU
    /// cannot run it.
    pub fn set_simd(&mut self, simd: Simd) -> Result<(), String> {
        if !simd.available() {
            return Err(format!("this CPU cannot run the {} path", simd.name()));
        }
        self.simd = simd;
        Ok(())
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn nnz(&self) -> usize {
        self.indices.len()
    }

    /// Whether the last factorised `K` has the inertia of a minimum: the quadratic problem's
    /// reduced Hessian is positive definite exactly when every stage's `M_ww` is (the state
    /// `z_0` being fixed by the initial rows). `false` after the dense fallback, which does
    /// not tell.
    pub fn positive(&self) -> bool {
        self.positive && self.dense.is_none()
    }

    /// Factorises `K` with nonzeros `data` (`nnz` values in the pattern's order): by the Riccati
    /// recursion, or where a stage block is singular by a dense LU of the equilibrated `K` (a
    /// fallback: `O(dim^3)` against the recursion's `O(N (nx + nw)^3)`). An error says that `K`
    /// is singular.
    pub fn factor(&mut self, data: &[f64]) -> Result<(), String> {
        self.load(data)?;
        if let Err(stage) = self.riccati(false) {
            match self.dense_lu() {
                Ok(dense) => self.dense = Some(dense),
                Err(e) => {
                    self.data.clear(); // no solve with a failed factorisation
                    return Err(format!("{stage}; {e}"));
                }
            }
        }
        Ok(())
    }

    /// `factor` for a caller that uses only a `K` with the inertia of a minimum (the Newton
    /// step's inertia correction): `Ok(true)` where it has it, else `Ok(false)`, found at the
    /// first `M_ww` that is not positive definite and without the dense fallback; an error
    /// names a singular stage. Unless `Ok(true)`, `K` is then left unfactorised (`solve`
    /// refuses).
    pub fn factor_positive(&mut self, data: &[f64]) -> Result<bool, String> {
        self.load(data)?;
        let positive = self.riccati(true);
        if positive != Ok(true) {
            self.data.clear();
        }
        positive
    }

    /// `K`'s nonzeros `data` taken for a factorisation, the last one's dense fallback dropped.
    fn load(&mut self, data: &[f64]) -> Result<(), String> {
        if data.len() != self.indices.len() {
            return Err(format!("K has {} nonzeros, got {} values", self.indices.len(), data.len()));
        }
        self.data.clear();
        self.data.extend_from_slice(data);
        self.dense = None;
        Ok(())
    }

    /// The dense fallback for the loaded `K`; an error where a pivot fails the stage blocks'
    /// test (`dense::lu_factor`): below `1e-14` of the largest entry of its row of `D K D`, or
    /// not finite.
    fn dense_lu(&self) -> Result<Dense, String> {
        let n = self.dim;
        let column = |c: usize| self.indptr[c]..self.indptr[c + 1];
        let scale: Vec<f64> = (0..n).map(|c| {
            let m = column(c).fold(0.0f64, |m, i| m.max(self.data[i].abs()));
            if m > 0.0 { 1.0 / m.sqrt() } else { 1.0 }
        }).collect();
        let mut a = DMatrix::<f64>::zeros(n, n);
        for c in 0..n {
            for idx in column(c) {
                let r = self.indices[idx];
                a[(r, c)] += self.data[idx] * scale[r] * scale[c];
            }
        }
        let mut row_max = DVector::from_iterator(n, a.row_iter().map(|r| r.amax()));
        let lu = a.lu();
        // The rows' maxima follow their rows to the pivots' places.
        lu.p().permute_rows(&mut row_max);
        let regular = lu.u().diagonal().iter().zip(row_max.iter())
            .all(|(d, m)| d.abs() > 1e-14 * m && d.is_finite());
        if !regular {
            return Err("K is singular".into());
        }
        Ok(Dense { lu, scale })
    }
}
