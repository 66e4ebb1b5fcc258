//! The map from the Hessian's and Jacobian's nonzeros and the barrier weights to `K`'s.

/// The nonzeros of `K` from those of the Lagrangian's Hessian (`hnz`), of the rows' Jacobian
/// (`jnz`) and the barrier weights `sigma` (rows of `g`, then bounds of `z`): the map that
/// `admpcc.smoothed.KKTMatrix` builds from the patterns. The values, in this order, each add into
/// `K`'s nonzero `slot[j]`: `hnz[hused]`, their off-diagonal part again (`hoff`, the other
/// triangle), `sigma_k jnz_a jnz_b` for each `(a, b, k)` of `outer` (the barrier's outer
/// products on the rows of `g`: `Outer`), the diagonal `eps2 + sum of sigma over the bounds of
/// each variable`, and the equality rows' Jacobian `jnz[jeq]` twice (`J` and `J'`).
#[derive(Clone, Debug)]
pub struct Assembly {
    pub hused: Vec<usize>,
    pub hoff: Vec<usize>,
    pub outer: Outer,
    pub bounded: Vec<usize>,
    pub nz: usize,
    pub eps2: f64,
    pub jeq: Vec<usize>,
    pub slot: Vec<usize>,
    pub nnz: usize,
}

/// The barrier's outer products, row after row: for each `[k, lo, hi]` of `rows`, the pairs
/// `(a, b)` of the row's Jacobian nonzeros `nonzeros[lo..hi]`, `a` the outer loop, each
/// product `(sigma_k jnz_a) jnz_b`.
#[derive(Clone, Debug)]
pub struct Outer {
    rows: Vec<[usize; 3]>,
    nonzeros: Vec<usize>,
}

impl Outer {
    /// The products from their triples `(a, b, k)`, given as three columns of one length: each
    /// row `k`'s in one run, all pairs of its nonzeros with `a` the outer loop (the order of
    /// `admpcc.smoothed.KKTMatrix`).
    pub fn from_columns(a: &[usize], b: &[usize], k: &[usize]) -> Result<Outer, String> {
        if a.len() != b.len() || a.len() != k.len() {
            return Err("outer_a, outer_b and outer_k differ in length".into());
        }
        let mut out = Outer { rows: Vec::new(), nonzeros: Vec::new() };
        let mut at = 0;
        while at < a.len() {
            let n = a[at..].iter().zip(&k[at..]).take_while(|&(&ai, &ki)| ai == a[at] && ki == k[at]).count();
            let (lo, nonzeros) = (out.nonzeros.len(), &b[at..at + n]);
            let square = at + n * n <= a.len() && (0..n * n).all(|i| {
                (a[at + i], b[at + i], k[at + i]) == (nonzeros[i / n], nonzeros[i % n], k[at])
            });
            if !square {
                return Err(format!("outer products from triple {at} on are not all pairs of one row's nonzeros"));
            }
            out.nonzeros.extend_from_slice(nonzeros);
            out.rows.push([k[at], lo, lo + n]);
            at += n * n;
        }
        Ok(out)
    }

    /// The number of products.
    fn len(&self) -> usize {
        self.rows.iter().map(|&[_, lo, hi]| (hi - lo) * (hi - lo)).sum()
    }
}

impl Assembly {
    /// `K`'s nonzeros (`nnz` values) from `hnz`, `jnz` and `sigma`, after `check`ing their sizes.
    pub fn checked_assemble(&self, hnz: &[f64], jnz: &[f64], sigma: &[f64]) -> Result<Vec<f64>, String> {
        self.check(hnz.len(), jnz.len(), sigma.len())?;
        let mut data = vec![0.0; self.nnz];
        self.assemble(hnz, jnz, sigma, &mut data);
        Ok(data)
    }

    /// Checks the map's sizes against `hnz`, `jnz` and `sigma` of lengths `n_h`, `n_j`, `n_s`.
    pub fn check(&self, n_h: usize, n_j: usize, n_s: usize) -> Result<(), String> {
        let values = self.hused.len() + self.hoff.len() + self.outer.len() + self.nz + 2 * self.jeq.len();
        let n_in = n_s.checked_sub(self.bounded.len()).ok_or("fewer barrier weights than bounds")?;
        let ok = self.slot.len() == values && self.slot.iter().all(|&s| s < self.nnz)
            && self.hused.iter().all(|&h| h < n_h) && self.hoff.iter().all(|&h| h < self.hused.len())
            && self.outer.rows.iter().all(|&[k, _, _]| k < n_in) && self.outer.nonzeros.iter().all(|&a| a < n_j)
            && self.bounded.iter().all(|&v| v < self.nz) && self.jeq.iter().all(|&e| e < n_j);
        if ok { Ok(()) } else { Err("the assembly map does not fit the sizes of hnz, jnz and sigma".into()) }
    }

    /// The positions in `data` of the diagonal of `K`'s variable block, variable by variable.
    pub fn diagonal(&self) -> &[usize] {
        let at = self.hused.len() + self.hoff.len() + self.outer.len();
        &self.slot[at..at + self.nz]
    }

    /// `K`'s nonzeros into `data` (`nnz` values). Precondition: `check` passed for these sizes.
    pub fn assemble(&self, hnz: &[f64], jnz: &[f64], sigma: &[f64], data: &mut [f64]) {
        data.fill(0.0);
        let n_in = sigma.len() - self.bounded.len();
        let mut diag = vec![self.eps2; self.nz];
        for (&v, &s) in self.bounded.iter().zip(&sigma[n_in..]) {
            diag[v] += s;
        }
        // One loop per kind of value (a chain of the iterators costs a branch per value).
        let mut slots = self.slot.iter();
        let mut put = |v: f64| data[*slots.next().unwrap()] += v;
        self.hused.iter().for_each(|&h| put(hnz[h]));
        self.hoff.iter().for_each(|&o| put(hnz[self.hused[o]]));
        for &[k, lo, hi] in &self.outer.rows {
            let nonzeros = &self.outer.nonzeros[lo..hi];
            for &a in nonzeros {
                let t = sigma[k] * jnz[a];
                nonzeros.iter().for_each(|&b| put(t * jnz[b]));
            }
        }
        diag.iter().for_each(|&v| put(v));
        for _ in 0..2 {
            self.jeq.iter().for_each(|&e| put(jnz[e]));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One variable with a bound and one equality row: `K = [[h + eps2 + sigma_b, j], [j, 0]]`,
    /// plus the barrier's outer product `sigma_0 j j` on the variable.
    fn small() -> Assembly {
        Assembly { hused: vec![0], hoff: vec![], outer: Outer::from_columns(&[0], &[0], &[0]).unwrap(),
                   bounded: vec![0], nz: 1, eps2: 0.5, jeq: vec![0], slot: vec![0, 0, 0, 1, 2], nnz: 3 }
    }

    #[test]
    fn assembles_k_from_the_nonzeros() {
        let a = small();
        let data = a.checked_assemble(&[2.0], &[3.0], &[0.25, 4.0]).unwrap();
        assert_eq!(data, vec![2.0 + 0.25 * 9.0 + 0.5 + 4.0, 3.0, 3.0]);
        assert_eq!(a.diagonal(), &[0]);
        assert!(a.checked_assemble(&[2.0], &[3.0], &[4.0]).is_err(), "one sigma too few for the row");
        assert!(a.checked_assemble(&[], &[3.0], &[0.25, 4.0]).is_err());
        assert!(Outer::from_columns(&[0, 1], &[0], &[0]).unwrap_err().contains("differ in length"));
        let two = Outer::from_columns(&[3, 3, 5, 5, 1], &[3, 5, 3, 5, 1], &[0, 0, 0, 0, 1]).unwrap();
        assert_eq!((two.len(), two.rows.len()), (5, 2));
        assert!(Outer::from_columns(&[3, 3, 5, 5], &[3, 5, 5, 3], &[0; 4]).is_err(), "not the pairs in order");
        assert!(Outer::from_columns(&[3, 3, 5], &[3, 5, 3], &[0; 3]).is_err(), "a pair missing");
    }
}
