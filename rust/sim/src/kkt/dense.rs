//! Small dense kernels of the stage blocks: LU with partial pivoting, its solve, a
//! positive-definiteness test and an axpy.

/// Dense row-major `n x n` LU with partial pivoting, in place; `false` if a pivot is below
/// `1e-14` of the largest original entry of its row (or not finite): the blocks mix barrier
/// terms near 1e13 with curvatures near 1e-2, so a test against the whole block would reject
/// regular ones.
pub(super) fn lu_factor(a: &mut [f64], n: usize, piv: &mut [usize]) -> bool {
    let mut row_max: Vec<f64> = (0..n).map(|r| a[r * n..(r + 1) * n].iter().fold(0.0f64, |m, v| m.max(v.abs()))).collect();
    for k in 0..n {
        let p = (k..n).max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs())).unwrap_or(k);
        piv[k] = p;
        if p != k {
            for c in 0..n {
                a.swap(k * n + c, p * n + c);
            }
            row_max.swap(k, p);
        }
        let d = a[k * n + k];
        if !(d.abs() > 1e-14 * row_max[k] && d.is_finite()) {
            return false;
        }
        for i in k + 1..n {
            let f = a[i * n + k] / d;
            a[i * n + k] = f;
            for c in k + 1..n {
                a[i * n + c] -= f * a[k * n + c];
            }
        }
    }
    true
}

/// Whether the symmetric row-major `n x n` matrix `a` is positive definite (Cholesky).
pub(super) fn positive_definite(a: &[f64], n: usize, l: &mut [f64]) -> bool {
    for j in 0..n {
        for i in j..n {
            let s = a[i * n + j] - (0..j).map(|k| l[i * n + k] * l[j * n + k]).sum::<f64>();
            if i == j {
                if !(s > 0.0 && s.is_finite()) {
                    return false;
                }
                l[j * n + j] = s.sqrt();
            } else {
                l[i * n + j] = s / l[j * n + j];
            }
        }
    }
    true
}

/// `y += a x`.
pub(super) fn add_scaled(y: &mut [f64], a: f64, x: &[f64]) {
    y.iter_mut().zip(x).for_each(|(o, v)| *o += a * v);
}

/// Solves `A X = B` in place with the factors of `lu_factor`, `B` of `w` columns stored row
/// after row (`B[r * w + c]`).
pub(super) fn lu_solve(a: &[f64], n: usize, piv: &[usize], b: &mut [f64], w: usize) {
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
            add_scaled(&mut rest[(i - k - 1) * w..(i - k) * w], -a[i * n + k], bk);
        }
    }
    for k in (0..n).rev() {
        let (head, solved) = b.split_at_mut((k + 1) * w);
        let bk = &mut head[k * w..];
        for c in k + 1..n {
            add_scaled(bk, -a[k * n + c], &solved[(c - k - 1) * w..(c - k) * w]);
        }
        let d = a[k * n + k];
        bk.iter_mut().for_each(|v| *v /= d);
    }
}
