//! Newton's method on `P_j` (`interior`) on a three-stage toy problem.

use admpcc_sim::interior::{Failure, Newton, Oracle, Structure};
use admpcc_sim::kkt::{Assembly, Outer, StageKkt};
use std::collections::BTreeMap;

/// Three stages `(z_i, w_i)` of one state and one input: `z_0 = 1`, `z_{i+1} = z_i + w_i +
/// 0.1 sin z_i`, cost `sum (z_i - 2)^2 + c_i w_i^2` (`c = 10, 0.1, 0.1`), the row `w_1 <= 0.3` (row 3 of g) and
/// the bound `w_2 >= 0`. Jacobian nonzeros in the order of `JAC`. `bent`: `w_2` costs
/// `w_2^4 - w_2^2` instead (concave below `1 / sqrt 6`, its minimum at `1 / sqrt 2`).
struct Toy {
    bent: bool,
}
const C: [f64; 3] = [10.0, 0.1, 0.1];
const JAC: [(usize, usize); 9] = [(0, 0), (0, 1), (0, 2), (1, 0), (2, 2), (2, 3), (2, 4), (3, 3), (4, 4)];

impl Oracle for Toy {
    fn f(&mut self, z: &[f64], _: &[f64]) -> Result<f64, String> {
        let f: f64 = (0..3).map(|i| (z[2 * i] - 2.0).powi(2) + C[i] * z[2 * i + 1].powi(2)).sum();
        Ok(if self.bent { f - C[2] * z[5].powi(2) + z[5].powi(4) - z[5].powi(2) } else { f })
    }
    fn grad_f(&mut self, z: &[f64], _: &[f64], out: &mut [f64]) -> Result<(), String> {
        for i in 0..3 {
            out[2 * i] = 2.0 * (z[2 * i] - 2.0);
            out[2 * i + 1] = 2.0 * C[i] * z[2 * i + 1];
        }
        if self.bent {
            out[5] = 4.0 * z[5].powi(3) - 2.0 * z[5];
        }
        Ok(())
    }
    fn jac_g(&mut self, z: &[f64], _: &[f64], g: &mut [f64], jnz: &mut [f64]) -> Result<(), String> {
        g.copy_from_slice(&[z[2] - z[0] - z[1] - 0.1 * z[0].sin(), z[0], z[4] - z[2] - z[3] - 0.1 * z[2].sin(), z[3], z[4]]);
        jnz.copy_from_slice(&[-1.0 - 0.1 * z[0].cos(), -1.0, 1.0, 1.0, -1.0 - 0.1 * z[2].cos(), -1.0, 1.0, 1.0, 1.0]);
        Ok(())
    }
    fn hess_l(&mut self, z: &[f64], _: &[f64], on_g: &[f64], out: &mut [f64]) -> Result<(), String> {
        // Diagonal only: (z_0, w_0, z_1, w_1, z_2, w_2).
        let w2 = if self.bent { 12.0 * z[5].powi(2) - 2.0 } else { 2.0 * C[2] };
        out.copy_from_slice(&[2.0 + 0.1 * z[0].sin() * on_g[0], 2.0 * C[0], 2.0 + 0.1 * z[2].sin() * on_g[2], 2.0 * C[1],
                              2.0, w2]);
        Ok(())
    }
    fn sizes(&self) -> (usize, usize, usize) {
        (5, JAC.len(), 6)
    }
}

fn newton(eps2: f64, bent: bool) -> Newton<Toy> {
    // g row 4 (z_2) is not used: the structure takes rows 0-2 as equalities and row 3 as an
    // inequality; its Jacobian entry still sits in the pattern.
    let st = Structure { nz: 6, eq: vec![0, 1, 2], eq_rhs: vec![0.0, 1.0, 0.0], rows: vec![3], xb: vec![5],
                         sign: vec![-1.0, 1.0], bound: vec![0.3, 0.0], floor: vec![1e-9; 2],
                         restore: vec![1e-3; 2], slack: vec![-1], widen: vec![1e-2; 2],
                         jrow: JAC.iter().map(|e| e.0).collect(), jcol: JAC.iter().map(|e| e.1).collect(),
                         eps1: 1e-5, eps2 };
    // K's entries, in the order of the assembly's values (kkt::Assembly); equality rows of
    // K: 6 + (0, 1, 2) for g rows (0, 1, 2).
    let jeq: Vec<usize> = (0..7).collect();
    let mut entries: Vec<(usize, usize)> = (0..6).map(|v| (v, v)).collect(); // Hessian
    entries.push((3, 3)); // barrier outer product of row 3
    entries.extend((0..6).map(|v| (v, v))); // diagonal
    let eq_row = |r: usize| 6 + r;
    entries.extend(jeq.iter().map(|&e| (eq_row(JAC[e].0), JAC[e].1)));
    entries.extend(jeq.iter().map(|&e| (JAC[e].1, eq_row(JAC[e].0))));
    let mut pos = BTreeMap::new();
    for &(r, c) in &entries {
        pos.insert((c, r), 0);
    }
    let (mut indptr, mut indices) = (vec![0; 10], Vec::new());
    for (k, (&(c, r), slot)) in pos.iter_mut().enumerate() {
        *slot = k;
        indices.push(r);
        indptr[c + 1] = k + 1;
    }
    for c in 1..10 {
        indptr[c] = indptr[c].max(indptr[c - 1]);
    }
    let slot = entries.iter().map(|&(r, c)| pos[&(c, r)]).collect();
    let outer = Outer::from_columns(&[7], &[7], &[0]).unwrap();
    let assembly = Assembly { hused: (0..6).collect(), hoff: vec![], outer, bounded: vec![5], nz: 6, eps2, jeq, slot,
                              nnz: indices.len() };
    let kkt = StageKkt::new(9, indptr, indices, vec![0, 2, 4, 6], 1, vec![6, 8], vec![7]).unwrap();
    Newton::new(st, Toy { bent }, assembly, kkt).unwrap()
}

#[test]
fn converges_to_the_barrier_solution() {
    let mut nt = newton(1e-6, false);
    let start = [1.0, 0.0, 1.0, 0.0, 1.0, 0.5];
    let sol = nt.solve(&start, &[0.0; 3], &[], &start, 1e-10, 40, None, None, None).unwrap();
    assert!(sol.inf <= 1e-10 && sol.iterations < 20, "{} after {}", sol.inf, sol.iterations);
    let z = &sol.z;
    assert!((z[0] - 1.0).abs() < 1e-12);
    for (a, b) in [(0, 2), (2, 4)] {
        assert!((z[b] - z[a] - z[a + 1] - 0.1 * z[a].sin()).abs() < 1e-10);
    }
    // w_0 is expensive, so w_1 would bring z_2 to 2 (about 0.8) but is held at its bound.
    assert!(z[3] < 0.3 && z[3] > 0.3 - 1e-3, "{}", z[3]);
    assert!(sol.d.iter().all(|&d| d > 0.0));
    // From far up the central path the continuation reaches the same point.
    let cont = nt.solve(&start, &[0.0; 3], &[], &start, 1e-10, 100, None, None, Some(1e-1)).unwrap();
    assert!(cont.z.iter().zip(z).all(|(a, b)| (a - b).abs() < 1e-7));
}

#[test]
fn reports_bad_sizes_and_failures() {
    let mut nt = newton(1e-6, false);
    let start = [1.0, 0.0, 1.0, 0.0, 1.0, 0.5];
    assert!(matches!(nt.solve(&start[..5], &[0.0; 3], &[], &start, 1e-10, 40, None, None, None), Err(Failure::Error(_))));
    assert!(matches!(nt.solve(&start, &[0.0; 3], &[], &start, 1e-10, 40, Some(&[1.0]), None, None), Err(Failure::Error(_))));
    match nt.solve(&start, &[0.0; 3], &[], &start, 1e-14, 1, None, None, None) {
        Err(Failure::Newton(m)) => assert!(m.contains("no convergence in 1 iterations"), "{m}"),
        _ => panic!("one iteration cannot reach 1e-14"),
    }
    let nan = [f64::NAN, 0.0, 1.0, 0.0, 1.0, 0.5];
    assert!(matches!(nt.solve(&nan, &[0.0; 3], &[], &start, 1e-10, 40, None, None, None), Err(Failure::Newton(_))));
}

#[test]
fn corrects_the_inertia_where_the_hessian_is_not_convex() {
    // From w_2 = 0.05 the plain Newton step heads for the maximum at 0; shifted, it descends.
    let mut nt = newton(1e-6, true);
    let start = [1.0, 0.0, 1.0, 0.0, 1.0, 0.05];
    let sol = nt.solve(&start, &[0.0; 3], &[], &start, 1e-10, 40, None, None, None).unwrap();
    assert!((sol.z[5] - 0.5f64.sqrt()).abs() < 1e-4, "w_2 = {}", sol.z[5]);
    assert!(nt.work().corrections > 0);
    // The convex problem needs none.
    let mut plain = newton(1e-6, false);
    plain.solve(&start, &[0.0; 3], &[], &start, 1e-10, 40, None, None, None).unwrap();
    assert_eq!(plain.work().corrections, 0);
}

#[test]
fn moves_the_start_inside() {
    let mut nt = newton(1e-6, false);
    let inner = [1.0, 0.0, 1.0, 0.0, 1.0, 0.5];
    let reference = nt.solve(&inner, &[0.0; 3], &[], &inner, 1e-10, 40, None, None, None).unwrap();
    // w_2 below its bound: clipped inside first.
    let below = [1.0, 0.0, 1.0, 0.0, 1.0, -0.1];
    let sol = nt.solve(&below, &[0.0; 3], &[], &inner, 1e-10, 40, None, None, None).unwrap();
    assert!(sol.z.iter().zip(&reference.z).all(|(a, b)| (a - b).abs() < 1e-7));
    // w_1 past its row, which has no slack to raise.
    let past = [1.0, 0.0, 1.0, 0.4, 1.0, 0.5];
    match nt.solve(&past, &[0.0; 3], &[], &inner, 1e-10, 40, None, None, None) {
        Err(Failure::Newton(m)) => assert!(m.contains("no interior start: row 3 of g"), "{m}"),
        _ => panic!("a row without a slack cannot be moved inside"),
    }
}

#[test]
fn sensitivities_match_a_changed_centre() {
    // With eps2 = 1 the proximal centre moves the solution: dr/dzc = -eps2 e_j in the rows of
    // z, so dz/dzc_j = K^-1 (eps2 e_j) by the implicit function theorem.
    let mut nt = newton(1.0, false);
    let start = [1.0, 0.0, 1.0, 0.0, 1.0, 0.5];
    let (tol, h, j) = (1e-12, 1e-6, 4);
    let sol = nt.solve(&start, &[0.0; 3], &[], &start, tol, 40, None, None, None).unwrap();
    let (dim, cols) = (nt.dim(), 2);
    let mut b = vec![0.0; dim * cols];
    b[j * cols] = 1.0;
    b.iter_mut().skip(1).step_by(cols).enumerate().for_each(|(r, v)| *v = 1.0 + r as f64);
    let (condition, residual) = nt.sensitivities(&sol.z, &[], &sol.on_g, &sol.jnz, &sol.d, &mut b, cols).unwrap();
    assert!(condition > 1.0 && condition < 1e10 && residual < 1e-12, "{condition} {residual}");
    let mut moved = start;
    moved[j] += h;
    let other = nt.solve(&sol.z, &sol.lam, &[], &moved, tol, 40, None, None, None).unwrap();
    for v in 0..6 {
        let fd = (other.z[v] - sol.z[v]) / h;
        assert!((fd - b[v * cols]).abs() < 1e-5, "z_{v}: {fd} against {}", b[v * cols]);
    }
    assert!(b[j * cols].abs() > 0.1);
    assert!(matches!(nt.sensitivities(&sol.z, &[], &sol.on_g, &sol.jnz, &sol.d[..1], &mut b, cols), Err(Failure::Error(_))));
}
