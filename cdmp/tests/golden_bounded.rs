//! The bounded rollout against a fixture of the implementation before the polynomial `tanh`
//! (`bounded::tanh_capped` was `expm1(2 xi) / (expm1(2 xi) + 2)` with the library's `expm1`):
//! positions, velocities and accelerations of seven CDMPs (plain, near the limits, with
//! velocity and acceleration limits loose and tight, pushed by a coupling into a limit, one DoF
//! and 7 DoFs) agree within 1e-12 (absolute for positions, relative to the trajectory's largest
//! value for velocities; accelerations relative to the largest of the accelerations and of the
//! velocities over dt, since a step the kinematic limits project has `ddy = (v_new - v) / dt`). `CDMP_WRITE_GOLDEN=1 cargo test --release -p cdmp
//! --test golden_bounded` rewrites the fixture.

mod common;

use cdmp::{
    Coupling, CouplingInput, DmpConfig, KinematicLimits, Limits, NoCoupling, Primitive,
    RolloutOptions,
};
use serde::{Deserialize, Serialize};

const PATH: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/tests/fixtures/golden_bounded_rollouts.json"
);
const STRIDE: usize = 50;

#[derive(Serialize, Deserialize)]
struct Case {
    name: String,
    n_dofs: usize,
    positions: Vec<f64>,
    velocities: Vec<f64>,
    accelerations: Vec<f64>,
}

/// A constant joint acceleration (a coupling that pushes every DoF towards its upper limit).
struct Push(f64);

impl Coupling for Push {
    fn joint_acceleration(&mut self, _: &CouplingInput<'_>, ddq: &mut [f64]) {
        ddq.fill(self.0);
    }
}

fn cases() -> Vec<Case> {
    let cfg = DmpConfig::with_basis(30);
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(2.5),
        tau: Some(2.0),
    };
    let kin = |v: f64, a: f64, n: usize| KinematicLimits::new(vec![v; n], vec![a; n]).unwrap();
    let mut out = Vec::new();
    let mut add =
        |name: &str, n: usize, amp: f64, lim: (f64, f64), k: Option<KinematicLimits>, push: f64| {
            let d = common::demo::waves(n, amp);
            let limits = Limits::new(vec![lim.0; n], vec![lim.1; n]).unwrap();
            let p = Primitive::imitate(&cfg, &d, Some(limits))
                .unwrap()
                .with_kinematic_limits(k)
                .unwrap();
            let start = d.positions[0].clone();
            let goal = d.positions[d.len() - 1].clone();
            let tr = if push == 0.0 {
                p.rollout(&start, &goal, &opts, &mut NoCoupling).unwrap()
            } else {
                p.rollout(&start, &goal, &opts, &mut Push(push)).unwrap()
            };
            let pick = |v: &[f64]| -> Vec<f64> {
                v.chunks_exact(n)
                    .step_by(STRIDE)
                    .flat_map(|r| r.iter().copied())
                    .collect()
            };
            out.push(Case {
                name: name.to_string(),
                n_dofs: n,
                positions: pick(&tr.positions),
                velocities: pick(&tr.velocities),
                accelerations: pick(&tr.accelerations),
            });
        };
    add("plain_7dof", 7, 1.0, (-1.0, 1.5), None, 0.0);
    add("near_the_limits_7dof", 7, 1.6, (-0.25, 1.8), None, 0.0);
    add(
        "kinematic_loose_7dof",
        7,
        1.0,
        (-1.0, 1.5),
        Some(kin(100.0, 1e4, 7)),
        0.0,
    );
    add(
        "kinematic_tight_7dof",
        7,
        1.0,
        (-1.0, 1.5),
        Some(kin(0.3, 2.0, 7)),
        0.0,
    );
    add(
        "pushed_into_the_limit_7dof",
        7,
        1.0,
        (-1.0, 1.5),
        None,
        40.0,
    );
    add(
        "pushed_tight_7dof",
        7,
        1.0,
        (-1.0, 1.5),
        Some(kin(0.5, 3.0, 7)),
        40.0,
    );
    add("one_dof", 1, 2.0, (-0.2, 0.9), None, 0.0);
    out
}

#[test]
fn bounded_rollouts_match_the_fixture_within_1e_12() {
    let now = cases();
    if std::env::var_os("CDMP_WRITE_GOLDEN").is_some() {
        std::fs::write(PATH, serde_json::to_string(&now).unwrap()).unwrap();
        eprintln!("wrote {PATH}");
        return;
    }
    let then: Vec<Case> =
        serde_json::from_str(&std::fs::read_to_string(PATH).expect("fixture")).expect("parses");
    assert_eq!(then.len(), now.len());
    for (a, b) in then.iter().zip(&now) {
        assert_eq!(a.name, b.name);
        let scale = |v: &[f64]| v.iter().fold(1.0f64, |m, x| m.max(x.abs()));
        for (what, x, y, tol) in [
            ("positions", &a.positions, &b.positions, 1e-12),
            (
                "velocities",
                &a.velocities,
                &b.velocities,
                1e-12 * scale(&a.velocities),
            ),
            // a step the kinematic limits project has acceleration (v_new - v) / dt: its velocities'
            // 1e-12 become 1e-12 / dt there
            (
                "accelerations",
                &a.accelerations,
                &b.accelerations,
                1e-12 * scale(&a.accelerations).max(scale(&a.velocities) / 1e-3),
            ),
        ] {
            assert_eq!(x.len(), y.len(), "{} {what}", a.name);
            let worst = x
                .iter()
                .zip(y)
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "{} {what}: worst difference {worst:e} (allowed {tol:e})",
                a.name
            );
            assert!(worst <= tol, "{} {what}: {worst:e} > {tol:e}", a.name);
        }
    }
}
