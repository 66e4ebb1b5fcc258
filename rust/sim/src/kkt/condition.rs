//! The paper's Remark 1 as numbers: the condition estimate and residual of a solve.

use super::StageKkt;

impl StageKkt {
    /// The paper's Remark 1 as numbers, for `K x = b` with the last factorised `K` (`cols`
    /// columns stored row after row, as in `solve`): the condition estimate `|K_s|_1 |x_s|_1 / |b_s|_1` of the
    /// last column in the equilibrated system (`K_s = D K D`, `D` one over the square root of
    /// each column's largest entry, `x_s = x / D`, `b_s = D b`) and the relative residual
    /// `|K x - b|_F / (|K|_F |x|_F + |b|_F)` of all columns.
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
        let ks_norm = (0..dim).map(|c| column(c).map(|i| (self.data[i] * scale[self.indices[i]]).abs()).sum::<f64>() * scale[c])
            .fold(0.0f64, f64::max);
        let last = cols - 1;
        let xs: f64 = (0..dim).map(|r| (x[r * cols + last] / scale[r]).abs()).sum();
        let bs: f64 = (0..dim).map(|r| (scale[r] * b[r * cols + last]).abs()).sum();
        let mut kx = vec![0.0; dim * cols];
        self.multiply(x, cols, &mut kx);
        let res: f64 = kx.iter().zip(b).map(|(a, b)| (a - b) * (a - b)).sum();
        let norm = |v: &[f64]| v.iter().map(|a| a * a).sum::<f64>().sqrt();
        Ok((ks_norm * xs / bs, res.sqrt() / (norm(&self.data) * norm(x) + norm(b))))
    }
}
