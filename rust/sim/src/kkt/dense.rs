//! Small dense kernels of the stage blocks: LU (with partial pivoting, or without it as a
//! positive-definiteness test), its solve, and axpys on whole rows and on rows of a fixed width.
//! Hand-written rather than nalgebra's `Cholesky`/`LU` (which the dense fallback uses): on rows
//! padded to a compile-time width and compiled for each vector path, without an allocation per
//! block, they are the faster ones on these blocks of a few rows.

/// Dense row-major `n x n` LU in place, rows `stride` apart: with partial pivoting, or with
/// `positive` without row exchanges and `false` unless every pivot is positive, which for a
/// symmetric `a` says that it is positive definite (its pivots are those of `L D L'`; the
/// elimination is then as stable as Cholesky's). `false` also where a pivot is below `1e-14`
/// of the largest original entry of its row (or not finite): the blocks mix barrier terms near
/// 1e13 with curvatures near 1e-2, so a test against the whole block would reject regular
/// ones. `row_max`: scratch of `n` values.
pub(super) fn lu_factor(a: &mut [f64], n: usize, stride: usize, piv: &mut [usize], positive: bool,
                        row_max: &mut [f64]) -> bool {
    for (r, m) in row_max[..n].iter_mut().enumerate() {
        *m = a[r * stride..r * stride + n].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    }
    for k in 0..n {
        let p = if positive { k } else {
            (k..n).max_by(|&i, &j| a[i * stride + k].abs().total_cmp(&a[j * stride + k].abs())).unwrap_or(k)
        };
        piv[k] = p;
        if p != k {
            for c in 0..n {
                a.swap(k * stride + c, p * stride + c);
            }
            row_max.swap(k, p);
        }
        let d = a[k * stride + k];
        if !((if positive { d } else { d.abs() }) > 1e-14 * row_max[k] && d.is_finite()) {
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

/// `y += a x`.
#[inline(always)]
pub(super) fn add_scaled(y: &mut [f64], a: f64, x: &[f64]) {
    y.iter_mut().zip(x).for_each(|(o, v)| *o += a * v);
}

/// Solves `A X = B` in place with the factors of `lu_factor` (rows of `A` `stride` apart), `B`
/// of `L` columns stored row after row. Each row is accumulated in a local, which stays in
/// registers, in the order of the column-wise elimination (the same values, bit for bit).
#[inline(always)]
pub(super) fn lu_solve<const L: usize>(a: &[f64], n: usize, stride: usize, piv: &[usize], b: &mut [[f64; L]]) {
    // The factors' rows were swapped whole, so the permutation comes first.
    for (k, &p) in piv[..n].iter().enumerate() {
        b.swap(k, p);
    }
    for i in 1..n {
        let mut acc = b[i];
        for (k, bk) in b[..i].iter().enumerate() {
            let f = a[i * stride + k];
            acc.iter_mut().zip(bk).for_each(|(o, v)| *o -= f * v);
        }
        b[i] = acc;
    }
    for k in (0..n).rev() {
        let mut acc = b[k];
        for (c, bc) in b[..n].iter().enumerate().skip(k + 1) {
            let f = a[k * stride + c];
            acc.iter_mut().zip(bc).for_each(|(o, v)| *o -= f * v);
        }
        let d = a[k * stride + k];
        b[k] = acc.map(|v| v / d);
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

/// `y_i += sum_j (sign s_j) a_j[i]` for the first `n` rows of `y`, `j` ascending, with `a_j`
/// the rows of `a` (`W` values each): `s.len()` calls of `axpy_lanes`, and their values bit for
/// bit (`sign` is 1 or -1). With several lanes each row's sum is accumulated in a local instead,
/// which stays in registers; with one, the rows stay the vectors.
#[inline(always)]
pub(super) fn gemv_lanes<const W: usize, const L: usize>(y: &mut [[f64; L]; W], s: &[[f64; L]], a: &[f64], n: usize,
                                                         sign: f64) {
    if L == 1 {
        for (j, v) in s.iter().enumerate() {
            axpy_lanes(y, &v.map(|x| sign * x), row::<W>(a, j), n);
        }
        return;
    }
    for (i, out) in y.iter_mut().enumerate().take(n.min(W)) {
        let mut acc = *out;
        for (j, v) in s.iter().enumerate() {
            let f = a[j * W + i];
            acc.iter_mut().zip(v).for_each(|(o, x)| *o += (sign * x) * f);
        }
        *out = acc;
    }
}

/// `y += a x` on rows of `W` values: `axpy_lanes` with one lane.
#[inline(always)]
pub(super) fn axpy<const W: usize>(y: &mut [f64; W], a: f64, x: &[f64; W]) {
    axpy_lanes(lanes_mut::<W, 1>(y), &[a], x, W);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `gemv_lanes` gives the values of its `axpy_lanes`, bit for bit, with one lane and several.
    fn gemv_is_axpys<const L: usize>() {
        const W: usize = 8;
        let value = |k: usize| ((k * 7919 % 1013) as f64 / 101.0 - 5.0) * 10f64.powi((k % 7) as i32 - 3);
        let a: Vec<f64> = (0..5 * W).map(|k| value(k + 11)).collect();
        let s: Vec<[f64; L]> = (0..5).map(|j| std::array::from_fn(|l| value(j * L + l + 500))).collect();
        let y0: [[f64; L]; W] = std::array::from_fn(|i| std::array::from_fn(|l| value(i * L + l + 900)));
        for sign in [1.0, -1.0] {
            let (mut y, mut want) = (y0, y0);
            gemv_lanes(&mut y, &s, &a, 6, sign);
            for (j, v) in s.iter().enumerate() {
                axpy_lanes(&mut want, &v.map(|x| sign * x), row::<W>(&a, j), 6);
            }
            let bits = |m: &[[f64; L]; W]| m.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&y), bits(&want), "{L} lanes, sign {sign}");
        }
    }

    #[test]
    fn gemv_lanes_matches_its_axpys() {
        gemv_is_axpys::<1>();
        gemv_is_axpys::<4>();
        gemv_is_axpys::<16>();
    }
}
