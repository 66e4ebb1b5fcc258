//! Stage-wise (Riccati) solve of the KKT system of an optimal control problem: the Newton steps
//! and the implicit-function-theorem sensitivities of the MPCC's smoothed problem `P_j`
//! (`admpcc.kkt` assembles the matrix, this module factorises it).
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
//! p_{i+1})`) and of `z_0`. The work is `O(N (nx + nw)^3)` in dense blocks of 13, against a
//! general sparse factorisation of the whole `K`.
//!
//! Needs every `M_ww` (the reduced Hessians of the inputs) nonsingular, which holds where the
//! barrier and the input weights make them positive definite; `factor` reports a singular
//! block instead of returning garbage (the caller then uses a general factorisation), and
//! `positive` tells whether all of them are positive definite, i.e. whether `K` has the
//! inertia of a minimum (the Newton iteration's inertia correction). The
//! elimination meets barrier terms `1e13` times larger than the rest of `Q`, so each solve is
//! followed by one step of iterative refinement against `K` itself: on 77 matrices of a label
//! the largest residual of the equilibrated system went from 6e-7 to 2e-10, that of a sparse
//! QR of the whole `K`.

mod assembly;
mod condition;
mod dense;

pub use assembly::Assembly;
use dense::{add_scaled, lu_factor, lu_solve, positive_definite};

/// Per stage: sizes, the blocks of `K` and their factorisation.
#[derive(Clone, Debug, Default)]
struct Stage {
    n: usize,          // nx + nw
    q: usize,          // offset of Q_i (n x n) in `StageKkt::blocks`
    c: usize,          // offset of C_i (nx x n; scaled by 1 / E_i in `factor`)
    m: Vec<f64>,       // M_i, n x n
    lu: Vec<f64>,      // LU of M_ww, nw x nw
    piv: Vec<usize>,
    gain: Vec<f64>,    // M_ww^-1 M_wz, nw x nx
    p: Vec<f64>,       // P_i, nx x nx
    // per solve, one row per column of the right-hand side
    mv: Vec<f64>,      // m_i
    lv: Vec<f64>,      // M_ww^-1 m_w
    pv: Vec<f64>,      // p_i
}

/// The factorisation of one fixed sparsity pattern of `K` (see the module documentation).
#[derive(Clone, Debug)]
pub struct StageKkt {
    dim: usize,
    nx: usize,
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
    /// Where a stage block is singular: the LU of the equilibrated dense `K` and its scaling.
    dense: Option<(Vec<f64>, Vec<usize>, Vec<f64>)>,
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
        let (mut stages, mut at) = (Vec::with_capacity(n_st), 0);
        for i in 0..n_st {
            let n = offsets[i + 1] - offsets[i];
            let nw = n - nx;
            let c_len = if i + 1 < n_st { nx * n } else { 0 };
            stages.push(Stage { n, q: at, c: at + n * n, m: vec![0.0; n * n], lu: vec![0.0; nw * nw],
                                piv: vec![0; nw], gain: vec![0.0; nw * nx], p: vec![0.0; nx * nx],
                                mv: vec![0.0; n], lv: vec![0.0; nw], pv: vec![0.0; nx] });
            at += n * n + c_len;
        }
        let (e, g, dump) = (at, at + (n_st - 1) * nx, at + n_st * nx);
        let mut dest = Vec::with_capacity(indices.len());
        for col in 0..dim {
            for &row in &indices[indptr[col]..indptr[col + 1]] {
                let slot = match (row < nvar, col < nvar) {
                    (true, true) if stage_of(row) == stage_of(col) => {
                        let st = &stages[stage_of(col)];
                        let o = offsets[stage_of(col)];
                        Some(st.q + (row - o) * st.n + col - o)
                    }
                    (true, false) => Some(dump),
                    (false, true) => {
                        let (i, k) = row_of[row].expect("every row past the variables is mapped");
                        let s = stage_of(col);
                        let local = col - offsets[s];
                        if i == n_st - 1 {
                            (s == 0 && local == k).then_some(g + k)
                        } else if s == i {
                            Some(stages[i].c + k * stages[i].n + local)
                        } else {
                            (s == i + 1 && local == k).then_some(e + i * nx + k)
                        }
                    }
                    _ => None,
                };
                dest.push(slot.ok_or_else(|| format!("entry ({row}, {col}) of K does not fit the stage structure"))?);
            }
        }
        let widest = offsets.windows(2).map(|w| w[1] - w[0]).max().unwrap_or(0);
        let work = vec![0.0; (nx * widest).max((widest - nx).pow(2))];
        Ok(StageKkt { dim, nx, offsets, dyn_rows, init_rows, indptr, indices, dest,
                      blocks: vec![0.0; dump + 1], e, data: Vec::new(), stages, work,
                      dense: None, positive: false })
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

    /// Factorises `K` with nonzeros `data`: by the Riccati recursion, or where a stage block is
    /// singular by a dense LU of the equilibrated `K` (about 56 Mflop at the MPCC's size,
    /// against about 0.1 Mflop for the recursion; it did not occur in 15000 Newton steps of
    /// two labels). An error says that `K` is singular.
    pub fn factor(&mut self, data: &[f64]) -> Result<(), String> {
        if data.len() != self.indices.len() {
            return Err(format!("K has {} nonzeros, got {} values", self.indices.len(), data.len()));
        }
        self.data.clear();
        self.data.extend_from_slice(data);
        self.dense = None;
        if let Err(stage) = self.riccati() {
            self.dense = Some(self.dense_lu().map_err(|e| format!("{stage}; {e}"))?);
        }
        Ok(())
    }

    fn dense_lu(&self) -> Result<(Vec<f64>, Vec<usize>, Vec<f64>), String> {
        let n = self.dim;
        let mut col_max = vec![0.0f64; n];
        for c in 0..n {
            for idx in self.indptr[c]..self.indptr[c + 1] {
                col_max[c] = col_max[c].max(self.data[idx].abs());
            }
        }
        let scale: Vec<f64> = col_max.iter().map(|&m| if m > 0.0 { 1.0 / m.sqrt() } else { 1.0 }).collect();
        let mut a = vec![0.0; n * n];
        for c in 0..n {
            for idx in self.indptr[c]..self.indptr[c + 1] {
                let r = self.indices[idx];
                a[r * n + c] += self.data[idx] * scale[r] * scale[c];
            }
        }
        let mut piv = vec![0; n];
        if !lu_factor(&mut a, n, &mut piv) {
            return Err("K is singular".into());
        }
        Ok((a, piv, scale))
    }

    /// The Riccati recursion on `self.data`; an error names a singular (or non-finite) stage.
    fn riccati(&mut self) -> Result<(), String> {
        let (nx, data) = (self.nx, &self.data);
        // Every nonzero of K has a slot of its own (but J' entries, which share the dump), so
        // stores suffice; the blocks' structural zeros stay as `new` left them.
        for (&d, &v) in self.dest.iter().zip(data) {
            self.blocks[d] = v;
        }
        let diagonals = &self.blocks[self.e..self.e + self.dyn_rows.len() + nx];
        if let Some(k) = diagonals.iter().position(|v| !(v.abs() > 0.0 && v.is_finite())) {
            return Err(format!("K's equality row {k} has no usable diagonal entry"));
        }
        let last = self.stages.len() - 1;
        self.positive = true;
        for i in (0..=last).rev() {
            let (head, tail) = self.stages.split_at_mut(i + 1);
            let st = &mut head[i];
            let n = st.n;
            let nw = n - nx;
            st.m.copy_from_slice(&self.blocks[st.q..st.q + n * n]);
            if i < last {
                let (cb, eb) = self.blocks.split_at_mut(self.e);
                let c = &mut cb[st.c..st.c + nx * n];
                for k in 0..nx {
                    let e = eb[i * nx + k];
                    c[k * n..(k + 1) * n].iter_mut().for_each(|v| *v /= e);
                }
                // M += C' (P C)
                let p = &tail[0].p;
                let pc = &mut self.work[..nx * n];
                pc.fill(0.0);
                for r in 0..nx {
                    let row = &mut pc[r * n..(r + 1) * n];
                    for k in 0..nx {
                        let prk = p[r * nx + k];
                        row.iter_mut().zip(&c[k * n..(k + 1) * n]).for_each(|(o, v)| *o += prk * v);
                    }
                }
                // M is symmetric: its upper triangle, then mirrored.
                for r in 0..n {
                    let row = &mut st.m[r * n + r..(r + 1) * n];
                    for k in 0..nx {
                        let ckr = c[k * n + r];
                        row.iter_mut().zip(&pc[k * n + r..(k + 1) * n]).for_each(|(o, v)| *o += ckr * v);
                    }
                }
                for r in 1..n {
                    for col in 0..r {
                        st.m[r * n + col] = st.m[col * n + r];
                    }
                }
            }
            for r in 0..nw {
                for c in 0..nw {
                    st.lu[r * nw + c] = st.m[(nx + r) * n + nx + c];
                }
            }
            let chol = &mut self.work[..nw * nw];
            self.positive = self.positive && positive_definite(&st.lu, nw, chol);
            if !lu_factor(&mut st.lu, nw, &mut st.piv) {
                return Err(format!("stage {i}'s reduced input Hessian is singular"));
            }
            for r in 0..nw {
                st.gain[r * nx..(r + 1) * nx].copy_from_slice(&st.m[(nx + r) * n..(nx + r) * n + nx]);
            }
            lu_solve(&st.lu, nw, &st.piv, &mut st.gain, nx);
            for r in 0..nx {
                let (mz, mw) = st.m[r * n..(r + 1) * n].split_at(nx);
                let prow = &mut st.p[r * nx..(r + 1) * nx];
                prow.copy_from_slice(mz);
                for (j, &v) in mw.iter().enumerate() {
                    prow.iter_mut().zip(&st.gain[j * nx..(j + 1) * nx]).for_each(|(o, gv)| *o -= v * gv);
                }
            }
            if st.p.iter().any(|v| !v.is_finite()) {
                return Err(format!("stage {i}'s cost-to-go is not finite"));
            }
        }
        Ok(())
    }

    /// `K^-1 B` for the last factorised `K` into `x`: `w` columns stored row after row
    /// (`B[r * w + c]`), so that every stage operation runs along the columns at once.
    /// `ONE`: a single column, known at compile time (the Newton step's solve, whose short
    /// column loops would otherwise cost more than their arithmetic).
    fn substitute<const ONE: bool>(&mut self, b: &[f64], x: &mut [f64], w: usize) {
        let w = if ONE { 1 } else { w };
        if let Some((lu, piv, scale)) = &self.dense {
            for (r, s) in scale.iter().enumerate() {
                x[r * w..(r + 1) * w].iter_mut().zip(&b[r * w..(r + 1) * w]).for_each(|(o, v)| *o = v * s);
            }
            lu_solve(lu, self.dim, piv, x, w);
            for (r, s) in scale.iter().enumerate() {
                x[r * w..(r + 1) * w].iter_mut().for_each(|o| *o *= s);
            }
            return;
        }
        let (nx, last) = (self.nx, self.stages.len() - 1);
        let (e, g) = (&self.blocks[self.e..self.e + last * nx], &self.blocks[self.e + last * nx..]);
        let (mut bt, mut t) = (vec![0.0; nx * w], vec![0.0; w]);
        for i in (0..=last).rev() {
            let (head, tail) = self.stages.split_at_mut(i + 1);
            let st = &mut head[i];
            let (n, off) = (st.n, self.offsets[i]);
            let nw = n - nx;
            st.mv.clear();
            st.mv.extend_from_slice(&b[off * w..(off + n) * w]);
            if i < last {
                let (nxt, c) = (&tail[0], &self.blocks[st.c..st.c + nx * n]);
                for k in 0..nx {
                    let ek = e[i * nx + k];
                    bt[k * w..(k + 1) * w].iter_mut().zip(&b[self.dyn_rows[i * nx + k] * w..]).for_each(|(o, v)| *o = v / ek);
                }
                for k in 0..nx {
                    t.iter_mut().zip(&nxt.pv[k * w..(k + 1) * w]).for_each(|(o, v)| *o = -v);
                    for j in 0..nx {
                        add_scaled(&mut t, nxt.p[k * nx + j], &bt[j * w..(j + 1) * w]);
                    }
                    for r in 0..n {
                        add_scaled(&mut st.mv[r * w..(r + 1) * w], c[k * n + r], &t);
                    }
                }
            }
            st.lv.clear();
            st.lv.extend_from_slice(&st.mv[nx * w..]);
            lu_solve(&st.lu, nw, &st.piv, &mut st.lv, w);
            st.pv.clear();
            st.pv.extend_from_slice(&st.mv[..nx * w]);
            for r in 0..nx {
                for j in 0..nw {
                    add_scaled(&mut st.pv[r * w..(r + 1) * w], -st.m[r * n + nx + j], &st.lv[j * w..(j + 1) * w]);
                }
            }
        }
        let mut z = vec![0.0; nx * w];
        for k in 0..nx {
            z[k * w..(k + 1) * w].iter_mut().zip(&b[self.init_rows[k] * w..(self.init_rows[k] + 1) * w]).for_each(|(o, v)| *o = v / g[k]);
        }
        let mut zn = vec![0.0; nx * w];
        for i in 0..=last {
            let st = &self.stages[i];
            let (n, off) = (st.n, self.offsets[i]);
            let (stage, after) = x[off * w..].split_at_mut(n * w);
            stage[..nx * w].copy_from_slice(&z);
            for r in 0..n - nx {
                let xr = &mut stage[(nx + r) * w..(nx + r + 1) * w];
                xr.copy_from_slice(&st.lv[r * w..(r + 1) * w]);
                for k in 0..nx {
                    add_scaled(xr, -st.gain[r * nx + k], &z[k * w..(k + 1) * w]);
                }
            }
            // The multipliers' rows come after every variable.
            let mut put = |r: usize, v: &[f64]| after[(r - off - n) * w..(r - off - n + 1) * w].copy_from_slice(v);
            if i == 0 {
                for k in 0..nx {
                    t.copy_from_slice(&st.mv[k * w..(k + 1) * w]);
                    for j in 0..n {
                        add_scaled(&mut t, -st.m[k * n + j], &stage[j * w..(j + 1) * w]);
                    }
                    t.iter_mut().for_each(|v| *v /= g[k]);
                    put(self.init_rows[k], &t);
                }
            }
            if i < last {
                let (nxt, c) = (&self.stages[i + 1], &self.blocks[st.c..st.c + nx * n]);
                for k in 0..nx {
                    let ek = e[i * nx + k];
                    let zk = &mut zn[k * w..(k + 1) * w];
                    zk.iter_mut().zip(&b[self.dyn_rows[i * nx + k] * w..]).for_each(|(o, v)| *o = v / ek);
                    for j in 0..n {
                        add_scaled(zk, -c[k * n + j], &stage[j * w..(j + 1) * w]);
                    }
                }
                for k in 0..nx {
                    let ek = e[i * nx + k];
                    t.copy_from_slice(&nxt.pv[k * w..(k + 1) * w]);
                    for j in 0..nx {
                        add_scaled(&mut t, -nxt.p[k * nx + j], &zn[j * w..(j + 1) * w]);
                    }
                    t.iter_mut().for_each(|v| *v /= ek);
                    put(self.dyn_rows[i * nx + k], &t);
                }
                std::mem::swap(&mut z, &mut zn);
            }
        }
    }

    /// `out = K X` for the last factorised `K`, `X` of `w` columns stored row after row.
    fn multiply(&self, x: &[f64], w: usize, out: &mut [f64]) {
        out.fill(0.0);
        for c in 0..self.dim {
            for idx in self.indptr[c]..self.indptr[c + 1] {
                let r = self.indices[idx];
                add_scaled(&mut out[r * w..(r + 1) * w], self.data[idx], &x[c * w..(c + 1) * w]);
            }
        }
    }

    /// `K^-1 B` for the last factorised `K`: `B` holds `cols` columns of `dim` values stored
    /// row after row (`B[r * cols + c]`, numpy's layout of a `(dim, cols)` array) and is
    /// overwritten by the solution; `refine`: one refinement step (module docs; a Newton step
    /// does without it).
    pub fn solve(&mut self, b: &mut [f64], cols: usize, refine: bool) -> Result<(), String> {
        if self.data.is_empty() {
            return Err("solve before factor".into());
        }
        if cols == 0 || b.len() != self.dim * cols {
            return Err(format!("right-hand side has {} values, expected {} x {cols}", b.len(), self.dim));
        }
        let mut x = vec![0.0; b.len()];
        let substitute = if cols == 1 { Self::substitute::<true> } else { Self::substitute::<false> };
        substitute(self, b, &mut x, cols);
        if refine {
            let mut r = vec![0.0; b.len()];
            self.multiply(&x, cols, &mut r);
            r.iter_mut().zip(b.iter()).for_each(|(o, v)| *o = v - *o);
            substitute(self, &r, b, cols);
            b.iter_mut().zip(&x).for_each(|(o, v)| *o += v);
        } else {
            b.copy_from_slice(&x);
        }
        Ok(())
    }
}
