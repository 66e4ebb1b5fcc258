//! The stage-wise KKT solve (`kkt`) on small random matrices of its structure.

use admpcc_sim::kkt::StageKkt;
use admpcc_sim::simd::Simd;

/// A random K of the structure: 4 stages of nx = 2 and nw = 2 (last nw = 1), positive
/// definite Q blocks plus an indefinite part, E and G diagonal but not 1.
fn example(seed: u64) -> (usize, Vec<Vec<f64>>, Vec<usize>, Vec<usize>, Vec<usize>) {
    let mut state = seed;
    let mut rnd = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let (nx, offsets) = (2, vec![0, 4, 8, 12, 15]);
    let nvar = 15;
    let dyn_rows: Vec<usize> = (0..6).map(|j| nvar + 2 + j).collect();
    let init_rows = vec![nvar, nvar + 1];
    let dim = nvar + 8;
    let mut k = vec![vec![0.0; dim]; dim];
    for s in 0..4 {
        let (o, n) = (offsets[s], offsets[s + 1] - offsets[s]);
        for r in 0..n {
            for c in 0..=r {
                let v = rnd() + if r == c { 4.0 } else { 0.0 };
                k[o + r][o + c] = v;
                k[o + c][o + r] = v;
            }
        }
        if s < 3 {
            for kk in 0..nx {
                let row = dyn_rows[s * nx + kk];
                for c in 0..n {
                    k[row][o + c] = rnd();
                }
                k[row][offsets[s + 1] + kk] = 1.5 + rnd() * 0.5;
            }
        }
    }
    for kk in 0..nx {
        k[init_rows[kk]][kk] = 2.0 + rnd() * 0.5;
    }
    for r in nvar..dim {
        for c in 0..nvar {
            k[c][r] = k[r][c];
        }
    }
    (dim, k, offsets, dyn_rows, init_rows)
}

fn csc(k: &[Vec<f64>]) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
    let dim = k.len();
    let (mut indptr, mut indices, mut data) = (vec![0], vec![], vec![]);
    for c in 0..dim {
        for r in 0..dim {
            if k[r][c] != 0.0 {
                indices.push(r);
                data.push(k[r][c]);
            }
        }
        indptr.push(indices.len());
    }
    (indptr, indices, data)
}

#[test]
fn solves_structured_kkt_systems() {
    for seed in 1..20 {
        let (dim, k, offsets, dyn_rows, init_rows) = example(seed);
        let (indptr, indices, data) = csc(&k);
        let mut kkt = StageKkt::new(dim, indptr, indices, offsets, 2, dyn_rows, init_rows).unwrap();
        kkt.factor(&data).unwrap();
        let b: Vec<f64> = (0..2 * dim).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        let mut x = b.clone();
        kkt.solve(&mut x, 2, true).unwrap();
        for col in 0..2 {
            for r in 0..dim {
                let kx: f64 = (0..dim).map(|c| k[r][c] * x[c * 2 + col]).sum();
                assert!((kx - b[r * 2 + col]).abs() < 1e-10, "seed {seed} row {r}: {kx} vs {}", b[r * 2 + col]);
            }
        }
    }
}

#[test]
fn solves_columns_alike_alone_or_together_on_every_vector_path() {
    // 21 columns: one block of lanes full, the next partly; each column's solution must be
    // the one of its own single-column solve, bit for bit, on every path this CPU runs.
    let (dim, k, offsets, dyn_rows, init_rows) = example(7);
    let (indptr, indices, data) = csc(&k);
    let cols = 21;
    let b: Vec<f64> = (0..cols * dim).map(|i| ((i * 7919) % 17) as f64 - 8.0).collect();
    let mut reference: Option<Vec<f64>> = None;
    for simd in Simd::ALL.into_iter().filter(|s| s.available()) {
        let mut kkt = StageKkt::new(dim, indptr.clone(), indices.clone(), offsets.clone(), 2, dyn_rows.clone(),
                                    init_rows.clone()).unwrap();
        kkt.set_simd(simd).unwrap();
        kkt.factor(&data).unwrap();
        let mut x = b.clone();
        kkt.solve(&mut x, cols, false).unwrap();
        for col in [0, 5, 15, 16, 20] {
            let mut one: Vec<f64> = (0..dim).map(|r| b[r * cols + col]).collect();
            kkt.solve(&mut one, 1, false).unwrap();
            let together: Vec<f64> = (0..dim).map(|r| x[r * cols + col]).collect();
            assert_eq!(one, together, "{simd:?}, column {col}");
        }
        match &reference {
            None => reference = Some(x),
            Some(r) => assert_eq!(r, &x, "{simd:?} against the widest path"),
        }
    }
}

#[test]
fn falls_back_to_dense_lu_where_a_stage_block_is_singular() {
    // Stage 1's inputs (variables 6, 7): no cost of their own, absent from the dynamics,
    // coupled to its state only, so M_ww = 0 while K stays regular.
    let (dim, mut k, offsets, dyn_rows, init_rows) = example(5);
    for r in 0..dim {
        for c in [6, 7] {
            let keep = r < 6 && r >= 4;
            if !keep {
                k[r][c] = 0.0;
                k[c][r] = 0.0;
            }
        }
    }
    let (indptr, indices, data) = csc(&k);
    let mut kkt = StageKkt::new(dim, indptr, indices, offsets, 2, dyn_rows, init_rows).unwrap();
    kkt.factor(&data).unwrap();
    let b: Vec<f64> = (0..3 * dim).map(|i| (i % 5) as f64 - 2.0).collect();
    let mut x = b.clone();
    kkt.solve(&mut x, 3, true).unwrap();
    for col in 0..3 {
        for r in 0..dim {
            let kx: f64 = (0..dim).map(|c| k[r][c] * x[c * 3 + col]).sum();
            assert!((kx - b[r * 3 + col]).abs() < 1e-9, "row {r}: {kx} vs {}", b[r * 3 + col]);
        }
    }
}

#[test]
fn rejects_other_structures_and_singular_stages() {
    let (dim, mut k, offsets, dyn_rows, init_rows) = example(3);
    let (indptr, indices, _) = csc(&k);
    assert!(StageKkt::new(dim, indptr.clone(), indices.clone(), offsets.clone(), 3, dyn_rows.clone(),
                          init_rows.clone()).is_err());
    k[0][5] = 1.0; // couples stages 0 and 1
    k[5][0] = 1.0;
    let (p2, i2, _) = csc(&k);
    let e = StageKkt::new(dim, p2, i2, offsets.clone(), 2, dyn_rows.clone(), init_rows.clone()).unwrap_err();
    assert!(e.contains("does not fit"), "{e}");
    let wide = StageKkt::new(74, vec![0; 75], vec![], vec![0, 67, 70], 2, vec![70, 71], vec![72, 73]).unwrap_err();
    assert!(wide.contains("a stage of 67 variables is wider than the widest kernel (64)"), "{wide}");
    let (_, _, data) = csc(&example(3).1);
    let mut kkt = StageKkt::new(dim, indptr.clone(), indices.clone(), offsets, 2, dyn_rows, init_rows).unwrap();
    // The last stage's single input (variable 14): zero its row and column of Q.
    let mut zeroed = data.clone();
    for col in 0..dim {
        for idx in indptr[col]..indptr[col + 1] {
            let row = indices[idx];
            if (row == 14 && col >= 12 && col < 15) || (col == 14 && row >= 12 && row < 15) {
                zeroed[idx] = 0.0;
            }
        }
    }
    assert!(kkt.factor(&zeroed).unwrap_err().contains("stage 3"));
    let mut nan = data.clone();
    nan[0] = f64::NAN;
    assert!(kkt.factor(&nan).is_err());
    assert!(kkt.factor(&data[1..]).is_err());
}

/// Whether `Z' Q Z` is positive definite for `Z` a basis of the null space of the equality
/// rows: each input in turn set to 1, the states following from the dynamics rows.
fn reduced_hessian_positive(k: &[Vec<f64>], offsets: &[usize], dyn_rows: &[usize]) -> bool {
    let (nx, nvar, n_st) = (2, offsets[offsets.len() - 1], offsets.len() - 1);
    let inputs: Vec<usize> = (0..n_st).flat_map(|s| offsets[s] + nx..offsets[s + 1]).collect();
    let basis: Vec<Vec<f64>> = inputs.iter().map(|&u| {
        let mut y = vec![0.0; nvar];
        y[u] = 1.0;
        for s in 0..n_st - 1 {
            for kk in 0..nx {
                let row = dyn_rows[s * nx + kk];
                let next = offsets[s + 1] + kk;
                let sum: f64 = (offsets[s]..offsets[s + 1]).map(|c| k[row][c] * y[c]).sum();
                y[next] = -sum / k[row][next];
            }
        }
        y
    }).collect();
    let n = basis.len();
    let mut a = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            a[i * n + j] = (0..nvar).map(|r| basis[i][r] * (0..nvar).map(|c| k[r][c] * basis[j][c]).sum::<f64>()).sum();
        }
    }
    // Cholesky
    for j in 0..n {
        for i in j..n {
            let s = a[i * n + j] - (0..j).map(|m| a[i * n + m] * a[j * n + m]).sum::<f64>();
            if i == j {
                if s <= 0.0 {
                    return false;
                }
                a[j * n + j] = s.sqrt();
            } else {
                a[i * n + j] = s / a[j * n + j];
            }
        }
    }
    true
}

#[test]
fn tells_the_inertia_of_a_minimum() {
    let (mut convex, mut not) = (0, 0);
    for seed in 1..12 {
        for shift in [0.0, 2.0, 3.0, 3.5, 4.0, 4.5, 6.0] {
            let (dim, mut k, offsets, dyn_rows, init_rows) = example(seed);
            for v in 0..15 {
                k[v][v] -= shift;
            }
            let expected = reduced_hessian_positive(&k, &offsets, &dyn_rows);
            let (indptr, indices, data) = csc(&k);
            let mut kkt = StageKkt::new(dim, indptr, indices, offsets, 2, dyn_rows, init_rows).unwrap();
            kkt.factor(&data).unwrap();
            assert_eq!(kkt.positive(), expected, "seed {seed}, shift {shift}");
            let mut b = vec![1.0; dim];
            let mut x = b.clone();
            kkt.solve(&mut x, 1, false).unwrap();
            // The early-stopping factorisation tells the same, and where it accepts, solves alike.
            match kkt.factor_positive(&data) {
                Ok(true) => {
                    assert!(expected, "seed {seed}, shift {shift}");
                    kkt.solve(&mut b, 1, false).unwrap();
                    assert_eq!(b, x, "seed {seed}, shift {shift}");
                }
                Ok(false) | Err(_) => {
                    assert!(!expected, "seed {seed}, shift {shift}");
                    assert!(kkt.solve(&mut b, 1, false).is_err(), "no solve with a stopped factorisation");
                }
            }
            if expected { convex += 1 } else { not += 1 }
        }
    }
    assert!(convex > 5 && not > 5, "{convex} convex and {not} not");
}
