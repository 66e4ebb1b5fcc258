//! The solves with a factorised `K` (`super`'s recursion, forwards and backwards, or the dense
//! fallback's LU), the product with `K`, and the iterative refinement that combines them.

use super::dense::{add_scaled, lu_solve};
use super::StageKkt;

impl StageKkt {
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
                    for r in 0..st.nc {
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
                    for j in 0..st.nc {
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
    pub(super) fn multiply(&self, x: &[f64], w: usize, out: &mut [f64]) {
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
