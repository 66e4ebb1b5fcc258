//! Small dense kernels of the stage blocks: LU with partial pivoting, its solve, a
//! positive-definiteness test and a dot product.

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

pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Solves `A x = b` in place with the factors of `lu_factor`.
pub(super) fn lu_solve(a: &[f64], n: usize, piv: &[usize], b: &mut [f64]) {
    // The factors' rows were swapped whole, so the permutation comes first.
    for k in 0..n {
        b.swap(k, piv[k]);
    }
    for k in 0..n {
        for i in k + 1..n {
            b[i] -= a[i * n + k] * b[k];
        }
    }
    for k in (0..n).rev() {
        let s: f64 = (k + 1..n).map(|c| a[k * n + c] * b[c]).sum();
        b[k] = (b[k] - s) / a[k * n + k];
    }
}
