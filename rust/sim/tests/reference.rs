//! The reference path's grid interpolation (`reference`) on a circle.

use admpcc_sim::reference::Reference;

fn circle(r: f64, n: usize) -> Reference {
    let length = 2.0 * std::f64::consts::PI * r;
    let a: Vec<f64> = (0..n).map(|k| k as f64 * length / n as f64 / r).collect();
    let map = |f: &dyn Fn(f64) -> f64| a.iter().map(|&t| f(t)).collect::<Vec<f64>>();
    let arrays = [map(&|t| r * t.cos()), map(&|t| r * t.sin()), map(&|t| -t.sin()), map(&|t| t.cos()),
                  map(&|t| -t.cos() / r), map(&|t| -t.sin() / r), vec![3.0; n], vec![2.0; n]];
    Reference::new(arrays, length).unwrap()
}

#[test]
fn interpolates_and_projects_on_a_circle() {
    let (r, c) = (50.0, circle(50.0, 400));
    for &theta in &[0.0, 1.3, 77.7, 314.0, -5.0, 400.0] {
        let [xc, yc, cphi, sphi, wl, wr] = c.evaluate(theta);
        let t = theta / r;
        assert!((xc - r * t.cos()).abs() < 1e-6 && (yc - r * t.sin()).abs() < 1e-6, "theta {theta}");
        assert!((cphi + t.sin()).abs() < 1e-6 && (sphi - t.cos()).abs() < 1e-6);
        assert_eq!((wl, wr), (3.0, 2.0));
        // A point 1 m outside the circle is found from 1.5 m away.
        let (px, py) = ((r + 1.0) * t.cos(), (r + 1.0) * t.sin());
        assert!((c.refine(px, py, theta + 1.5, 2.0, 4) - theta).abs() < 1e-6, "theta {theta}");
    }
}

#[test]
fn rejects_bad_grids() {
    let ok = || vec![1.0; 4];
    assert!(Reference::new([ok(), ok(), ok(), ok(), ok(), ok(), ok(), vec![1.0; 3]], 10.0).is_err());
    assert!(Reference::new([ok(), ok(), ok(), ok(), ok(), ok(), ok(), ok()], 0.0).is_err());
    assert!(Reference::new([ok(), ok(), ok(), vec![1.0, f64::NAN, 1.0, 1.0], ok(), ok(), ok(), ok()], 10.0).is_err());
}

#[test]
fn whole_arrays_are_evaluated_and_refined_point_by_point() {
    let c = circle(50.0, 400);
    let theta = [0.0, 1.3, 77.7, -5.0];
    let all = c.evaluate_all(&theta);
    for (i, &t) in theta.iter().enumerate() {
        let one = c.evaluate(t);
        assert_eq!(all.iter().map(|a| a[i]).collect::<Vec<_>>(), one.to_vec());
    }
    let (x, y) = ([51.0, 0.0, -50.0, 3.0], [0.0, 49.0, 1.0, -50.0]);
    let refined = c.refine_all(&x, &y, &theta, 2.0, 4).unwrap();
    for i in 0..4 {
        assert_eq!(refined[i], c.refine(x[i], y[i], theta[i], 2.0, 4));
    }
    assert!(c.refine_all(&x[..3], &y, &theta, 2.0, 4).unwrap_err().contains("differ in length"));
    for bad in [-1.0, f64::NAN] {
        assert!(c.refine_all(&x, &y, &theta, bad, 4).unwrap_err().starts_with("max_step must be >= 0"));
    }
}

#[test]
fn stage_rows_are_the_evaluation_with_theta_and_the_grids_interpolated() {
    let c = circle(50.0, 400);
    let theta = [0.0, 1.3, 77.7, -5.0, 400.0];
    let ramp: Vec<f64> = (0..400).map(|k| k as f64).collect();
    let flat = vec![7.0; 400];
    let rows = c.stage_rows(&theta, &[&ramp, &flat]).unwrap();
    assert_eq!(rows.len(), theta.len() * 9);
    let step = 2.0 * std::f64::consts::PI * 50.0 / 400.0;
    for (i, &t) in theta.iter().enumerate() {
        let row = &rows[i * 9..(i + 1) * 9];
        let [xc, yc, cphi, sphi, wl, wr] = c.evaluate(t);
        assert_eq!(row[..7], [xc, yc, cphi, sphi, t, wl, wr]);
        // The ramp is the grid index, between its last point and the first across the lap's end.
        let s = t.rem_euclid(400.0 * step) / step;
        let expect = if s > 399.0 { 399.0 * (400.0 - s) } else { s };
        assert!((row[7] - expect).abs() < 1e-9, "theta {t}: {} against {expect}", row[7]);
        assert_eq!(row[8], 7.0);
    }
    assert!(c.stage_rows(&theta, &[&ramp[..399]]).unwrap_err().contains("grid 0 has 399 values"));
}
