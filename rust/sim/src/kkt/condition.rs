//! The paper's Remark 1 as numbers: the condition estimate and residual of a solve.

use super::StageKkt;

impl StageKkt {
    /// The paper's Remark 1 as numbers, for `K x = b` with the last factorised `K` (`cols`
    /// columns stored row after row, as in `solve`), both in the equilibrated system `K_s x_s =
    /// b_s` (`K_s = D K D`, `D` one over the square root of each column's largest entry,
    /// `x_s = x / D`, `b_s = D b`): the condition estimate `|K_s|_1 |x_s|_1 / |b_s|_1` of the
    /// last column and the relative residual `|K_s x_s - b_s|_F / (|K_s|_F |x_s|_F + |b_s|_F)`
    /// of all columns. Unequilibrated, the residual would be measured against barrier entries
    /// near 1e13 and say nothing (about 1e-25 for every solve of a label).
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
        let scale = &scale;
        let scaled = |c: usize| column(c).map(move |i| self.data[i] * scale[self.indices[i]] * scale[c]);
        let ks_norm = (0..dim).map(|c| scaled(c).map(f64::abs).sum::<f64>()).fold(0.0f64, f64::max);
        let ks_frob = (0..dim).flat_map(scaled).map(|v| v * v).sum::<f64>().sqrt();
        let last = cols - 1;
        let xs: f64 = (0..dim).map(|r| (x[r * cols + last] / scale[r]).abs()).sum();
        let bs: f64 = (0..dim).map(|r| (scale[r] * b[r * cols + last]).abs()).sum();
        let mut kx = vec![0.0; dim * cols];
        self.multiply(x, cols, &mut kx);
        let row = |k: usize| scale[k / cols];
        let sq = |f: &dyn Fn(usize) -> f64| (0..dim * cols).map(|k| f(k) * f(k)).sum::<f64>().sqrt();
        let (res, x_frob, b_frob) = (sq(&|k| row(k) * (kx[k] - b[k])), sq(&|k| x[k] / row(k)), sq(&|k| row(k) * b[k]));
        Ok((ks_norm * xs / bs, res / (ks_frob * x_frob + b_frob)))
    }
}
