//! The solves with a factorised `K` (`super`'s recursion, forwards and backwards, or the dense
//! fallback's LU), the product with `K`, and the iterative refinement that combines them.

use super::dense::{add_scaled, gemv_lanes, lanes, lanes_mut, lu_solve};
use super::{StageKkt, LANES};
use crate::simd::Simd;
use nalgebra::DMatrix;

impl StageKkt {
    /// `K^-1 B` for the last factorised `K` into `x`: `w` columns stored row after row
    /// (`B[r * w + c]`), by the dense fallback's LU, or by the recursion one column at a time
    /// where there is one (the Newton step), else `LANES` at a time.
    fn substitute(&mut self, b: &[f64], x: &mut [f64], w: usize) {
        if let Some(super::Dense { lu, scale }) = &self.dense {
            let mut xs = DMatrix::from_fn(self.dim, w, |r, c| b[r * w + c] * scale[r]);
            // `dense_lu` kept no zero pivot, so the solve cannot fail.
            lu.solve_mut(&mut xs);
            for (r, s) in scale.iter().enumerate() {
                for c in 0..w {
                    x[r * w + c] = xs[(r, c)] * s;
                }
            }
            return;
        }
        if w == 1 {
            return self.substitute_on::<1>(b, x, 1, 0);
        }
        for c0 in (0..w).step_by(LANES) {
            self.substitute_on::<LANES>(b, x, w, c0);
        }
    }

    /// `substitute_block` for the columns `c0..c0 + L` of `w` (those past `w` are zeros), on
    /// the rows' width and the vector path of this `K`.
    fn substitute_on<const L: usize>(&mut self, b: &[f64], x: &mut [f64], w: usize, c0: usize) {
        match self.width {
            8 => self.substitute_simd::<8, L>(b, x, w, c0),
            16 => self.substitute_simd::<16, L>(b, x, w, c0),
            32 => self.substitute_simd::<32, L>(b, x, w, c0),
            _ => self.substitute_simd::<64, L>(b, x, w, c0),
        }
    }

    fn substitute_simd<const W: usize, const L: usize>(&mut self, b: &[f64], x: &mut [f64], w: usize, c0: usize) {
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd::selected` picks only a path that this CPU runs.
            Simd::Avx512 => unsafe { substitute_avx512::<W, L>(self, b, x, w, c0) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Simd::Avx2 => unsafe { substitute_avx2::<W, L>(self, b, x, w, c0) },
            _ => self.substitute_block::<W, L>(b, x, w, c0),
        }
    }

    /// The recursion's substitution for the columns `c0..c0 + L` of `b` (`w` columns stored
    /// row after row) into those of `x`, `L` at once: stage rows of `W` values, each of `L`
    /// lanes (`gemv_lanes`), every operation along a row of a block, of its transpose where
    /// the formula walks a column, or of `M`, which is exactly symmetric.
    #[inline(always)]
    fn substitute_block<const W: usize, const L: usize>(&mut self, b: &[f64], x: &mut [f64], w: usize, c0: usize) {
        let get = |r: usize| -> [f64; L] { std::array::from_fn(|l| if c0 + l < w { b[r * w + c0 + l] } else { 0.0 }) };
        let neg = |v: &[f64; L]| -> [f64; L] { v.map(|a| -a) };
        let over = |v: [f64; L], d: f64| -> [f64; L] { v.map(|a| a / d) };
        let (nx, last) = (self.nx, self.stages.len() - 1);
        let (e, g) = (&self.blocks[self.e..self.e + last * nx], &self.blocks[self.e + last * nx..]);
        let (mut bt, mut t) = ([[0.0; L]; W], [[0.0; L]; W]);
        for i in (0..=last).rev() {
            let (head, tail) = self.stages.split_at_mut(i + 1);
            let st = &mut head[i];
            let (n, off) = (st.n, self.offsets[i]);
            let nw = n - nx;
            let mv = lanes_mut::<W, L>(&mut st.mv);
            for (r, o) in mv.iter_mut().enumerate() {
                *o = if r < n { get(off + r) } else { [0.0; L] };
            }
            if i < last {
                let (nxt, c) = (&tail[0], &self.blocks[st.c..st.c + nx * W]);
                for k in 0..nx {
                    bt[k] = over(get(self.dyn_rows[i * nx + k]), e[i * nx + k]);
                }
                // t = P bt - pv of the next stage (P' by rows), then m += C' t
                for (o, v) in t.iter_mut().zip(lanes::<W, L>(&nxt.pv)) {
                    *o = neg(v);
                }
                gemv_lanes(&mut t, &bt[..nx], &nxt.p_t, nx, 1.0);
                gemv_lanes(mv, &t[..nx], c, st.nc, 1.0);
            }
            let mv = *mv;
            let lv = lanes_mut::<W, L>(&mut st.lv);
            lv[..nw].copy_from_slice(&mv[nx..n]);
            lu_solve(&st.lu, nw, W, &st.piv, &mut lv[..nw]);
            let lv = *lv;
            let pv = lanes_mut::<W, L>(&mut st.pv);
            *pv = mv;
            gemv_lanes(pv, &lv[..nw], &st.m[nx * W..], nx, -1.0);
        }
        let mut z = [[0.0; L]; W];
        for k in 0..nx {
            z[k] = over(get(self.init_rows[k]), g[k]);
        }
        let mut zn = [[0.0; L]; W];
        let mut put = |r: usize, v: [f64; L]| {
            for l in 0..L.min(w - c0) {
                x[r * w + c0 + l] = v[l];
            }
        };
        for i in 0..=last {
            let st = &self.stages[i];
            let (n, off) = (st.n, self.offsets[i]);
            let mut stage = *lanes::<W, L>(&st.lv);
            gemv_lanes(&mut stage, &z[..nx], &st.gain_t, n - nx, -1.0);
            stage.copy_within(0..n - nx, nx);
            stage[..nx].copy_from_slice(&z[..nx]);
            for (r, v) in stage[..n].iter().enumerate() {
                put(off + r, *v);
            }
            if i == 0 {
                t = *lanes::<W, L>(&st.mv);
                gemv_lanes(&mut t, &stage[..n], &st.m, nx, -1.0);
                for k in 0..nx {
                    put(self.init_rows[k], over(t[k], g[k]));
                }
            }
            if i < last {
                let nxt = &self.stages[i + 1];
                for k in 0..nx {
                    zn[k] = over(get(self.dyn_rows[i * nx + k]), e[i * nx + k]);
                }
                gemv_lanes(&mut zn, &stage[..st.nc], &st.c_t, nx, -1.0);
                t = *lanes::<W, L>(&nxt.pv);
                gemv_lanes(&mut t, &zn[..nx], &nxt.p_t, nx, -1.0);
                for k in 0..nx {
                    put(self.dyn_rows[i * nx + k], over(t[k], e[i * nx + k]));
                }
                std::mem::swap(&mut z, &mut zn);
            }
        }
    }

    /// `out = K X` for the last factorised `K`, `X` of `w` columns stored row after row, on
    /// this `K`'s vector path.
    pub(super) fn multiply(&self, x: &[f64], w: usize, out: &mut [f64]) {
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd::selected` picks only a path that this CPU runs.
            Simd::Avx512 => unsafe { multiply_avx512(self, x, w, out) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Simd::Avx2 => unsafe { multiply_avx2(self, x, w, out) },
            _ => self.multiply_rows(x, w, out),
        }
    }

    #[inline(always)]
    fn multiply_rows(&self, x: &[f64], w: usize, out: &mut [f64]) {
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
            return Err("solve without a factorised K (none yet, or the last factor failed)".into());
        }
        if cols == 0 || b.len() != self.dim * cols {
            return Err(format!("right-hand side has {} values, expected {} x {cols}", b.len(), self.dim));
        }
        let mut x = vec![0.0; b.len()];
        self.substitute(b, &mut x, cols);
        if refine {
            let mut r = vec![0.0; b.len()];
            self.multiply(&x, cols, &mut r);
            r.iter_mut().zip(b.iter()).for_each(|(o, v)| *o = v - *o);
            self.substitute(&r, b, cols);
            b.iter_mut().zip(&x).for_each(|(o, v)| *o += v);
        } else {
            b.copy_from_slice(&x);
        }
        Ok(())
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn substitute_avx512<const W: usize, const L: usize>(k: &mut StageKkt, b: &[f64], x: &mut [f64], w: usize, c0: usize) {
    k.substitute_block::<W, L>(b, x, w, c0)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn substitute_avx2<const W: usize, const L: usize>(k: &mut StageKkt, b: &[f64], x: &mut [f64], w: usize, c0: usize) {
    k.substitute_block::<W, L>(b, x, w, c0)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn multiply_avx512(k: &StageKkt, x: &[f64], w: usize, out: &mut [f64]) {
    k.multiply_rows(x, w, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn multiply_avx2(k: &StageKkt, x: &[f64], w: usize, out: &mut [f64]) {
    k.multiply_rows(x, w, out)
}
