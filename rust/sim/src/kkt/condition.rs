//! The paper's Remark 1 as numbers: the condition estimate and residual of a solve.

use super::StageKkt;

impl StageKkt {
    /// The paper's Remark 1 as numbers, for `K x = b` with the last factorised `K` (`cols`
    /// columns stored row after row, as in `solve`), both in the equilibrated system `K_s x_s =
    /// b_s` (`K_s = D K D`, `D` one over the square root of each column's largest entry,
    /// `x_s = x / D`, `b_s = D b`): the condition estimate `|K_s|_1 |x_s|_1 / |b_s|_1` of the
    /// last column and the relative residual `|K_s x_s - b_s|_F / (|K_s|_F |x_s|_F + |b_s|_F)`
    /// of all columns. Unequilibrated, the residual would be measured against barrier entries
    /// near 1e13 and be negligible whatever the error in the rows of small entries.
    pub fn check(&self, b: &[f64], x: &[f64], cols: usize) -> Result<(f64, f64), String> {
        let dim = self.dim;
        if self.data.is_empty() || cols == 0 || b.len() != dim * cols || x.len() != dim * cols {
            return Err(format!("check needs a factorised K and {cols} columns of {dim} values"));
        }
        let column = |c: usize| self.indptr[c]..self.indptr[c + 1];
        let scale: Vec<f64> = (0..dim).map(|c| {
            let m = column(c).fold(0.0f64, |m, i| m.max(self.data[i].abs()));
            if m > 0.0 { 1.0 / m.sqrt() } else { 1.0 }
        }).collect();
        let (mut ks_norm, mut ks_frob) = (0.0f64, 0.0);
        for c in 0..dim {
            let mut sum = 0.0;
            for i in column(c) {
                let v = self.data[i] * scale[self.indices[i]] * scale[c];
                sum += v.abs();
                ks_frob += v * v;
            }
            ks_norm = ks_norm.max(sum);
        }
        let last = cols - 1;
        let xs: f64 = (0..dim).map(|r| (x[r * cols + last] / scale[r]).abs()).sum();
        let bs: f64 = (0..dim).map(|r| (scale[r] * b[r * cols + last]).abs()).sum();
        let mut kx = vec![0.0; dim * cols];
        self.multiply(x, cols, &mut kx);
        let (mut res, mut x_frob, mut b_frob) = (0.0, 0.0, 0.0);
        for (r, &s) in scale.iter().enumerate() {
            for k in r * cols..(r + 1) * cols {
                let (e, v, w) = (s * (kx[k] - b[k]), x[k] / s, s * b[k]);
                res += e * e;
                x_frob += v * v;
                b_frob += w * w;
            }
        }
        Ok((ks_norm * xs / bs, res.sqrt() / (ks_frob.sqrt() * x_frob.sqrt() + b_frob.sqrt())))
    }
}
