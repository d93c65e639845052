//! Unit tests of PI².

use super::*;

#[test]
fn weights_equal_costs_uniform_and_order() {
    assert_eq!(costs_to_weights(&[2.0; 4], 10.0), vec![0.25; 4]);
    let w = costs_to_weights(&[3.0, 1.0, 2.0], 10.0);
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
    assert!(w[1] > w[2] && w[2] > w[0]);
    // the best gets exp(0), the worst exp(-h), before normalisation
    assert!((w[0] / w[1] - (-10f64).exp()).abs() < 1e-15);
    let w = costs_to_weights(&[f64::NAN, 1.0], 10.0);
    assert!(w[1] > 0.99 && w.iter().all(|x| x.is_finite()));
}

#[test]
fn projection_is_idempotent_and_along_g() {
    let g = [0.1, 0.7, 0.2, 0.0];
    let e = [1.0, -2.0, 0.5, 3.0];
    let mut m = [0.0; 4];
    project(&g, &e, &mut m);
    let mut mm = [0.0; 4];
    project(&g, &m, &mut mm);
    for j in 0..4 {
        assert!((m[j] - mm[j]).abs() < 1e-14);
        // parallel to g
        assert!((m[j] * g[1] - m[1] * g[j]).abs() < 1e-14);
    }
    // g^T (M e) = g^T e
    let a: f64 = g.iter().zip(&m).map(|(x, y)| x * y).sum();
    let b: f64 = g.iter().zip(&e).map(|(x, y)| x * y).sum();
    assert!((a - b).abs() < 1e-14);
    // a zero basis vector projects to zero
    project(&[0.0; 4], &e, &mut m);
    assert_eq!(m, [0.0; 4]);
}

#[test]
fn time_average_weights_early_steps_more() {
    // two steps with the same activation: (N - 0) and (N - 1) weights
    let per_step = vec![vec![1.0], vec![0.0]];
    let psi = vec![vec![1.0], vec![1.0]];
    let avg = time_average(&per_step, &psi, &[0, 1], 2);
    assert!((avg[0] - 2.0 / 3.0).abs() < 1e-15);
    // activation zero: that step does not count
    let psi = vec![vec![0.0], vec![1.0]];
    assert_eq!(time_average(&per_step, &psi, &[0, 1], 2), vec![0.0]);
    // the last step (N - i = 0) never counts
    let avg = time_average(&[vec![5.0]], &[vec![1.0]], &[3], 3);
    assert_eq!(avg, vec![0.0]);
}
