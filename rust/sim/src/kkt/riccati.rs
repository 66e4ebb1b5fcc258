//! The Riccati recursion of `super` (its notation) on stage blocks whose rows are padded to a
//! width `W` known at compile time, compiled for each vector path of `crate::simd` (the one
//! `ADMPCC_SIMD` selects runs). Each value is computed by the same operations in the same
//! order as by a loop over its own columns only: the padding adds zeros to zeros, and the
//! products run along rows (columns of a symmetric or transposed block where the formula reads
//! a column).

use super::dense::{axpy, lu_factor, lu_solve, row, row_mut};
use super::StageKkt;
use crate::simd::Simd;

impl StageKkt {
    /// The Riccati recursion on `self.data`: `Ok(false)` where `positive_only` stopped it at
    /// the first `M_ww` that is not positive definite (no usable factorisation), else
    /// `Ok(true)`; an error names a singular (or non-finite) stage.
    pub(super) fn riccati(&mut self, positive_only: bool) -> Result<bool, String> {
        match self.width {
            8 => self.riccati_simd::<8>(positive_only),
            16 => self.riccati_simd::<16>(positive_only),
            32 => self.riccati_simd::<32>(positive_only),
            _ => self.riccati_simd::<64>(positive_only),
        }
    }

    fn riccati_simd<const W: usize>(&mut self, positive_only: bool) -> Result<bool, String> {
        match self.simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: `simd::selected` picks only a path that this CPU runs.
            Simd::Avx512 => unsafe { riccati_avx512::<W>(self, positive_only) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Simd::Avx2 => unsafe { riccati_avx2::<W>(self, positive_only) },
            _ => self.riccati_rows::<W>(positive_only),
        }
    }

    #[inline(always)]
    fn riccati_rows<const W: usize>(&mut self, positive_only: bool) -> Result<bool, String> {
        let (nx, data) = (self.nx, &self.data);
        // Every nonzero of K has a slot of its own (but J' entries, which share the dump), so
        // stores suffice; the blocks' structural zeros and padding stay as `new` left them.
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
            let (n, nc) = (st.n, st.nc);
            let nw = n - nx;
            st.m.copy_from_slice(&self.blocks[st.q..st.q + n * W]);
            if i < last {
                // C's columns from nc on are structural zeros (the slacks, which enter no
                // dynamics): the rows of C' that M takes skip them, which changes no value.
                let (cb, eb) = self.blocks.split_at_mut(self.e);
                let c = &mut cb[st.c..st.c + nx * W];
                for k in 0..nx {
                    let e = eb[i * nx + k];
                    row_mut::<W>(c, k).iter_mut().for_each(|v| *v /= e);
                }
                // M += C' (P C)
                let p = &tail[0].p;
                let pc = &mut self.work[..nx * W];
                // The rows accumulate in locals, which stay in registers.
                for r in 0..nx {
                    let mut acc = [0.0; W];
                    for k in 0..nx {
                        axpy(&mut acc, p[r * W + k], row::<W>(c, k));
                    }
                    *row_mut::<W>(pc, r) = acc;
                }
                for r in 0..nc {
                    let mut acc = *row::<W>(&st.m, r);
                    for k in 0..nx {
                        axpy(&mut acc, c[k * W + r], row::<W>(pc, k));
                    }
                    *row_mut::<W>(&mut st.m, r) = acc;
                }
                // M is symmetric: its upper triangle mirrored, bit for bit.
                for r in 1..n {
                    for col in 0..r {
                        st.m[r * W + col] = st.m[col * W + r];
                    }
                }
                for j in 0..nc {
                    let ct = row_mut::<W>(&mut st.c_t, j);
                    for k in 0..nx {
                        ct[k] = c[k * W + j];
                    }
                }
            }
            // M_ww without row exchanges first: that is its test of positive definiteness, and
            // where it passes, its factorisation. Else with partial pivoting, unless the
            // caller wants a positive definite one only.
            let scratch = &mut self.work[..nw];
            let mut factored = false;
            for positive in [true, false] {
                for r in 0..nw {
                    st.lu[r * W..r * W + nw].copy_from_slice(&st.m[(nx + r) * W + nx..(nx + r) * W + n]);
                }
                factored = lu_factor(&mut st.lu, nw, W, &mut st.piv, positive, scratch);
                if factored || !positive {
                    break;
                }
                self.positive = false;
                if positive_only {
                    return Ok(false);
                }
            }
            if !factored {
                return Err(format!("stage {i}'s reduced input Hessian is singular"));
            }
            for r in 0..nw {
                st.gain[r * W..r * W + nx].copy_from_slice(&st.m[(nx + r) * W..(nx + r) * W + nx]);
            }
            lu_solve(&st.lu, nw, W, &st.piv, &mut st.gain.as_chunks_mut::<W>().0[..nw]);
            for r in 0..nx {
                let mut acc = *row::<W>(&st.m, r);
                for j in 0..nw {
                    axpy(&mut acc, -st.m[r * W + nx + j], row::<W>(&st.gain, j));
                }
                acc[nx..].fill(0.0);
                *row_mut::<W>(&mut st.p, r) = acc;
            }
            // A fold, not `any`: no branch per value, so it vectorises.
            if !st.p.iter().fold(true, |ok, v| ok & v.is_finite()) {
                return Err(format!("stage {i}'s cost-to-go is not finite"));
            }
            for r in 0..nx {
                for k in 0..nx {
                    st.p_t[k * W + r] = st.p[r * W + k];
                }
                for j in 0..nw {
                    st.gain_t[r * W + j] = st.gain[j * W + r];
                }
            }
        }
        Ok(true)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn riccati_avx512<const W: usize>(k: &mut StageKkt, positive_only: bool) -> Result<bool, String> {
    k.riccati_rows::<W>(positive_only)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn riccati_avx2<const W: usize>(k: &mut StageKkt, positive_only: bool) -> Result<bool, String> {
    k.riccati_rows::<W>(positive_only)
}
