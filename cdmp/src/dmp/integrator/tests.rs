//! The integrator's own invariants: weight writes between steps, the padding DoFs.

use super::*;
use crate::dmp::Trajectory;

#[test]
fn weights_written_between_steps_are_used_by_the_next_step() {
    let cfg = DmpConfig::with_basis(8);
    let basis = Basis::new(8, cfg.alpha_s, cfg.width_factor);
    let scaling = vec![DofScaling::Fixed; 3];
    let mk = |w: Vec<f64>| {
        let (b, sc) = (basis.clone(), scaling.clone());
        Integrator::new(&cfg, b, w, sc, None, vec![0.0; 3], vec![1.0; 3], 1.0)
    };
    let mut a = mk(vec![0.0; 24]);
    let mut b = mk(vec![0.0; 24]);
    let mut c = mk(vec![0.0; 24]);
    let w2: Vec<f64> = (0..24).map(|k| (k as f64 - 11.0) * 37.0).collect();
    for k in 0..300 {
        if k == 100 || (150..170).contains(&k) || k % 7 == 0 {
            // one through weights_mut (the row-major path on the next step, then the
            // transposition again), one with the new weights' transposition at once
            let w: Vec<f64> = w2
                .iter()
                .map(|v| v * (1.0 + 0.01 * (k % 5) as f64))
                .collect();
            a.weights_mut().copy_from_slice(&w);
            b.weights = w.clone();
            forcing::transpose_weights(&w, 3, 8, &mut b.weights_t);
        }
        let ya = a.step(1e-3, &mut crate::coupling::NoCoupling).y.to_vec();
        let yb = b.step(1e-3, &mut crate::coupling::NoCoupling).y.to_vec();
        assert_eq!(ya, yb, "step {k}");
        c.step(1e-3, &mut crate::coupling::NoCoupling);
    }
    // and the new weights did act
    let d = a.dmp_state().0.iter().zip(c.dmp_state().0);
    assert!(d.map(|(x, y)| (x - y).abs()).fold(0.0, f64::max) > 1e-3);
}

/// The padding DoFs (`n..np`) of every per-DoF array are +0 and stay +0 through steps of
/// every kind (fused, kinematic limits, weight writes, couplings that are huge, infinite or
/// NaN, a non-finite dt) and rollouts, and no output shows them.
#[test]
fn padding_dofs_stay_zero_and_never_show() {
    use crate::coupling::{ConstantCoupling, NoCoupling};
    let cfg = DmpConfig::with_basis(9);
    for n in 1..=9usize {
        for (bounded, kin) in [(false, false), (true, false), (true, true)] {
            let basis = Basis::new(9, cfg.alpha_s, cfg.width_factor);
            let w: Vec<f64> = (0..9 * n)
                .map(|k| ((k * 37) % 23) as f64 * 400.0 - 4e3)
                .collect();
            let limits =
                bounded.then(|| Limits::new(vec![-1.0 - 0.1 * n as f64; n], vec![1.3; n]).unwrap());
            let scaling = (0..n)
                .map(|i| match i % 2 {
                    0 => DofScaling::Fixed,
                    _ => DofScaling::Amplitude { amplitude: 0.7 },
                })
                .collect();
            let x0: Vec<f64> = (0..n).map(|i| 0.3 - 0.1 * i as f64).collect();
            let g: Vec<f64> = (0..n).map(|i| -0.2 + 0.15 * i as f64).collect();
            let mut it = Integrator::new(&cfg, basis, w, scaling, limits, x0, g, 0.8);
            if kin {
                let k = KinematicLimits::new(vec![0.5; n], vec![4.0; n]).unwrap();
                it.set_kinematic_limits(Some(k)).unwrap();
            }
            let np = it.np;
            assert_eq!(np % 4, 0);
            let pads = |it: &Integrator| {
                let mut all = vec![&it.x, &it.z, &it.g, &it.g0, &it.x0, &it.acc, &it.cpl];
                all.extend([&it.th, &it.y, &it.dy, &it.ddy, &it.k_fixed, &it.k_inv_amp]);
                if bounded {
                    all.extend([&it.centre, &it.half, &it.lower, &it.upper, &it.jac]);
                }
                for (a, v) in all.iter().enumerate() {
                    assert_eq!(v.len(), np, "array {a}, n = {n}");
                    for (q, p) in v[n..].iter().enumerate() {
                        assert_eq!(p.to_bits(), 0, "array {a}, padding DoF {q} of n = {n}");
                    }
                }
            };
            let hostile = [1e300, f64::INFINITY, f64::NAN, -1e4, 0.0];
            for k in 0..400 {
                if k % 53 == 5 {
                    for v in it.weights_mut() {
                        *v *= -1.5;
                    }
                }
                let dt = if k % 97 == 41 { f64::NAN } else { 1e-3 };
                let out = if k % 3 == 0 {
                    it.step(dt, &mut NoCoupling)
                } else {
                    let c = (0..n).map(|i| hostile[(i + k) % hostile.len()]).collect();
                    it.step(dt, &mut ConstantCoupling::new(c))
                };
                assert!(out.y.len() == n && out.dy.len() == n && out.ddy.len() == n);
                if k % 50 == 0 {
                    pads(&it);
                }
            }
            pads(&it);
            let (x, z, gs) = it.dmp_state();
            assert!(x.len() == n && z.len() == n && gs.len() == n);
            it.set_goal(&vec![0.1; n]).unwrap();
            pads(&it);
            let mut tr = Trajectory::default();
            it.run_grid(
                1e-3,
                300,
                1,
                1e-3,
                &mut ConstantCoupling::new(vec![1e5; n]),
                &mut tr,
            );
            assert_eq!(tr.positions.len(), 301 * n);
        }
    }
}
