//! Small dense kernels of the stage blocks: LU with partial pivoting, its solve, a
//! positive-definiteness test, and axpys on whole rows and on rows of a fixed width.

/// Dense row-major `n x n` LU with partial pivoting, in place, rows `stride` apart; `false` if
/// a pivot is below `1e-14` of the largest original entry of its row (or not finite): the
/// blocks mix barrier terms near 1e13 with curvatures near 1e-2, so a test against the whole
/// block would reject regular ones.
pub(super) fn lu_factor(a: &mut [f64], n: usize, stride: usize, piv: &mut [usize]) -> bool {
    let mut row_max: Vec<f64> = (0..n).map(|r| a[r * stride..r * stride + n].iter().fold(0.0f64, |m, v| m.max(v.abs()))).collect();
    for k in 0..n {
        let p = (k..n).max_by(|&i, &j| a[i * stride + k].abs().total_cmp(&a[j * stride + k].abs())).unwrap_or(k);
        piv[k] = p;
        if p != k {
            for c in 0..n {
                a.swap(k * stride + c, p * stride + c);
            }
            row_max.swap(k, p);
        }
        let d = a[k * stride + k];
        if !(d.abs() > 1e-14 * row_max[k] && d.is_finite()) {
            return false;
        }
        for i in k + 1..n {
            let f = a[i * stride + k] / d;
            a[i * stride + k] = f;
            for c in k + 1..n {
                a[i * stride + c] -= f * a[k * stride + c];
            }
        }
    }
    true
}

/// Whether the symmetric row-major `n x n` matrix `a` (rows `stride` apart) is positive
/// definite (Cholesky into `l`, laid out alike).
pub(super) fn positive_definite(a: &[f64], n: usize, stride: usize, l: &mut [f64]) -> bool {
    for j in 0..n {
        for i in j..n {
            let s = a[i * stride + j] - (0..j).map(|k| l[i * stride + k] * l[j * stride + k]).sum::<f64>();
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return false;
                }
                l[j * stride + j] = s.sqrt();
            } else {
                l[i * stride + j] = s / l[j * stride + j];
            }
        }
    }
    true
}

/// `y += a x`.
pub(super) fn add_scaled(y: &mut [f64], a: f64, x: &[f64]) {
    y.iter_mut().zip(x).for_each(|(o, v)| *o += a * v);
}

/// Solves `A X = B` in place with the factors of `lu_factor` (rows of `A` `stride` apart), `B`
/// of `w` columns stored row after row (`B[r * w + c]`). Inlined, so that a `w` known at the
/// call gives loops of known length.
#[inline(always)]
pub(super) fn lu_solve(a: &[f64], n: usize, stride: usize, piv: &[usize], b: &mut [f64], w: usize) {
    // The factors' rows were swapped whole, so the permutation comes first.
    for k in 0..n {
        if piv[k] != k {
            for c in 0..w {
                b.swap(k * w + c, piv[k] * w + c);
            }
        }
    }
    for k in 0..n {
        let (done, rest) = b.split_at_mut((k + 1) * w);
        let bk = &done[k * w..];
        for i in k + 1..n {
            add_scaled(&mut rest[(i - k - 1) * w..(i - k) * w], -a[i * stride + k], bk);
        }
    }
    for k in (0..n).rev() {
        let (head, solved) = b.split_at_mut((k + 1) * w);
        let bk = &mut head[k * w..];
        for c in k + 1..n {
            add_scaled(bk, -a[k * stride + c], &solved[(c - k - 1) * w..(c - k) * w]);
        }
        let d = a[k * stride + k];
        bk.iter_mut().for_each(|v| *v /= d);
    }
}

/// Row `r` of a matrix whose rows are `W` values each.
#[inline(always)]
pub(super) fn row<const W: usize>(a: &[f64], r: usize) -> &[f64; W] {
    a[r * W..(r + 1) * W].try_into().expect("a row of W values")
}

/// Row `r`, mutable.
#[inline(always)]
pub(super) fn row_mut<const W: usize>(a: &mut [f64], r: usize) -> &mut [f64; W] {
    (&mut a[r * W..(r + 1) * W]).try_into().expect("a row of W values")
}

/// The first `W` rows of `L` lanes each of `a`.
#[inline(always)]
pub(super) fn lanes<const W: usize, const L: usize>(a: &[f64]) -> &[[f64; L]; W] {
    a.as_chunks::<L>().0[..W].try_into().expect("W rows of L lanes")
}

/// The first `W` rows of `L` lanes each, mutable.
#[inline(always)]
pub(super) fn lanes_mut<const W: usize, const L: usize>(a: &mut [f64]) -> &mut [[f64; L]; W] {
    (&mut a.as_chunks_mut::<L>().0[..W]).try_into().expect("W rows of L lanes")
}

/// `y_i += s row_i` for the first `n` rows of `L` lanes of `y`, along the lanes; with one lane,
/// along all `W` rows (those past `n` add zeros to values that are not read).
#[inline(always)]
pub(super) fn axpy_lanes<const W: usize, const L: usize>(y: &mut [[f64; L]; W], s: &[f64; L], row: &[f64; W], n: usize) {
    for i in 0..if L == 1 { W } else { n.min(W) } {
        for l in 0..L {
            y[i][l] += s[l] * row[i];
        }
    }
}

/// `y += a x` on rows of `W` values: `axpy_lanes` with one lane.
#[inline(always)]
pub(super) fn axpy<const W: usize>(y: &mut [f64; W], a: f64, x: &[f64; W]) {
    axpy_lanes(lanes_mut::<W, 1>(y), &[a], x, W);
}
