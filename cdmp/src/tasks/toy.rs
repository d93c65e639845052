//! The toy examples of Fig. 3: one DoF, the DMP parameters of Ijspeert et al. 2013.
//!
//! The paper gives no demonstration data; these are analogous designs (documented in the
//! README and in each summary):
//!
//! * **Goal adaptation** (Fig. 3a): a 1 s demonstration from 0 to 15 deg that rises to ~25 deg on
//!   the way (minimum-jerk rise plus a smooth hump), limits [-35, 35] deg. The goal is then moved
//!   to 30 deg, still inside the limits: the DMP rescales the whole movement by `(g - y0)` and its
//!   peak leaves the limits; the CDMP, with the same imitation in exogenous space, stays inside.
//! * **Steep demonstration** (Fig. 3b): a 1 s demonstration that jumps from 0 to 50 deg within
//!   ~0.1 s (a logistic step) and holds, limits [-55, 55] deg, 8 basis functions: the DMP
//!   overshoots the 55 deg limit, the CDMP does not.

use serde::{Deserialize, Serialize};

use crate::bounded::Limits;
use crate::coupling::NoCoupling;
use crate::dmp::{Demonstration, DmpConfig, Primitive, RolloutOptions, Space, Trajectory};
use crate::error::Result;

/// Which toy example.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ToyCase {
    /// Fig. 3a.
    GoalAdaptation,
    /// Fig. 3b.
    Steep,
}

/// Everything a toy run produces (angles in degrees).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ToyResult {
    /// Which example.
    pub case: ToyCase,
    /// Words on the designed demonstration.
    pub demonstration_design: String,
    /// Upper limit [deg].
    pub limit_deg: f64,
    /// Lower limit [deg].
    pub lower_limit_deg: f64,
    /// Demonstrated goal [deg].
    pub demo_goal_deg: f64,
    /// Goal of the adapted rollouts [deg].
    pub adapted_goal_deg: f64,
    /// Number of basis functions.
    pub n_basis: usize,
    /// Peak of the DMP rollout [deg].
    pub dmp_peak_deg: f64,
    /// Peak of the CDMP rollout [deg].
    pub cdmp_peak_deg: f64,
    /// Paper's DMP peak [deg].
    pub paper_dmp_peak_deg: f64,
    /// Paper's CDMP peak [deg].
    pub paper_cdmp_peak_deg: f64,
    /// RMSE of the DMP against the demonstration, unadapted goal [deg].
    pub dmp_imitation_rmse_deg: f64,
    /// RMSE of the CDMP against the demonstration, unadapted goal [deg].
    pub cdmp_imitation_rmse_deg: f64,
    /// Samples of the DMP rollout above the upper limit.
    pub dmp_samples_above_limit: usize,
    /// Samples of the CDMP rollout outside the limits.
    pub cdmp_samples_outside_limits: usize,
    /// Demonstration times [s].
    #[serde(skip_serializing)]
    pub demo_t: Vec<f64>,
    /// Demonstration positions [deg].
    #[serde(skip_serializing)]
    pub demo_y: Vec<f64>,
    /// Rollout times [s].
    #[serde(skip_serializing)]
    pub t: Vec<f64>,
    /// DMP rollout, unadapted [deg].
    #[serde(skip_serializing)]
    pub dmp_imitation: Vec<f64>,
    /// CDMP rollout, unadapted [deg].
    #[serde(skip_serializing)]
    pub cdmp_imitation: Vec<f64>,
    /// DMP rollout, adapted [deg].
    #[serde(skip_serializing)]
    pub dmp: Vec<f64>,
    /// CDMP rollout, adapted [deg].
    #[serde(skip_serializing)]
    pub cdmp: Vec<f64>,
}

fn deg(v: f64) -> f64 {
    v.to_degrees()
}

fn rmse(demo: &Demonstration, tr: &Trajectory) -> f64 {
    let ss: f64 = demo
        .times
        .iter()
        .zip(&demo.positions)
        .map(|(&t, p)| (tr.interpolate(0, t - demo.times[0]) - p[0]).powi(2))
        .sum();
    (ss / demo.len() as f64).sqrt()
}

/// The designed demonstration of a case: (demo, limits, adapted goal, n_basis, words).
pub fn design(case: ToyCase) -> (Demonstration, Limits, f64, usize, String) {
    let n = 1001;
    let times: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    match case {
        ToyCase::GoalAdaptation => {
            let g = 15f64.to_radians();
            let hump = 17f64.to_radians();
            let pos = times
                .iter()
                .map(|&u| {
                    let mj = 10.0 * u.powi(3) - 15.0 * u.powi(4) + 6.0 * u.powi(5);
                    let b = (std::f64::consts::PI * u).sin().powi(4);
                    vec![g * mj + hump * b]
                })
                .collect();
            let lim = Limits::new(vec![-35f64.to_radians()], vec![35f64.to_radians()])
                .expect("valid limits");
            (
                Demonstration::new(times, pos),
                lim,
                30f64.to_radians(),
                50,
                "1 s, 0 -> 15 deg, minimum-jerk rise plus a 17 deg sin^4(pi t) hump (peak ~25 deg); \
                 limits [-35, 35] deg; goal adapted to 30 deg"
                    .into(),
            )
        }
        ToyCase::Steep => {
            let g = 50f64.to_radians();
            let pos = times
                .iter()
                .map(|&u| {
                    let l = |u: f64| 1.0 / (1.0 + (-(u - 0.25) / 0.012).exp());
                    // normalised so that it starts at 0 and ends at g
                    let v = (l(u) - l(0.0)) / (l(1.0) - l(0.0));
                    vec![g * v]
                })
                .collect();
            let lim = Limits::new(vec![-55f64.to_radians()], vec![55f64.to_radians()])
                .expect("valid limits");
            (
                Demonstration::new(times, pos),
                lim,
                g,
                8,
                "1 s, logistic step 0 -> 50 deg centred at 0.25 s (scale 0.012 s), then hold; \
                 limits [-55, 55] deg; 8 basis functions; goal unchanged"
                    .into(),
            )
        }
    }
}

/// Runs one toy example at 1 kHz.
pub fn run(case: ToyCase) -> Result<ToyResult> {
    let (demo, lim, adapted_goal, n_basis, words) = design(case);
    let cfg = DmpConfig::with_basis(n_basis);
    let cdmp = Primitive::imitate(&cfg, &demo, Some(lim.clone()))?;
    let dmp = Primitive::imitate(&cfg, &demo, None)?;
    let opts = RolloutOptions {
        dt: 1e-3,
        duration: Some(1.5 * demo.duration()),
        tau: None,
    };
    let y0 = demo.positions[0].clone();
    let g_demo = demo.positions[demo.len() - 1].clone();
    let dmp_im = dmp.rollout(&y0, &g_demo, &opts, &mut NoCoupling)?;
    let cdmp_im = cdmp.rollout(&y0, &g_demo, &opts, &mut NoCoupling)?;
    let dmp_ad = dmp.rollout(&y0, &[adapted_goal], &opts, &mut NoCoupling)?;
    let cdmp_ad = cdmp.rollout(&y0, &[adapted_goal], &opts, &mut NoCoupling)?;
    let _ = Space::Joint;
    let (paper_dmp, paper_cdmp) = match case {
        ToyCase::GoalAdaptation => (48.5, 34.4),
        ToyCase::Steep => (58.9, 52.8),
    };
    let to_deg = |v: Vec<f64>| v.into_iter().map(deg).collect::<Vec<_>>();
    Ok(ToyResult {
        case,
        demonstration_design: words,
        limit_deg: deg(lim.upper()[0]),
        lower_limit_deg: deg(lim.lower()[0]),
        demo_goal_deg: deg(g_demo[0]),
        adapted_goal_deg: deg(adapted_goal),
        n_basis,
        dmp_peak_deg: deg(dmp_ad.dof_range(0).1),
        cdmp_peak_deg: deg(cdmp_ad.dof_range(0).1),
        paper_dmp_peak_deg: paper_dmp,
        paper_cdmp_peak_deg: paper_cdmp,
        dmp_imitation_rmse_deg: deg(rmse(&demo, &dmp_im)),
        cdmp_imitation_rmse_deg: deg(rmse(&demo, &cdmp_im)),
        dmp_samples_above_limit: dmp_ad
            .dof_positions(0)
            .iter()
            .filter(|&&y| y > lim.upper()[0])
            .count(),
        cdmp_samples_outside_limits: cdmp_ad.limit_violations(&lim),
        demo_t: demo.times.clone(),
        demo_y: demo.positions.iter().map(|p| deg(p[0])).collect(),
        t: dmp_ad.times.clone(),
        dmp_imitation: to_deg(dmp_im.dof_positions(0)),
        cdmp_imitation: to_deg(cdmp_im.dof_positions(0)),
        dmp: to_deg(dmp_ad.dof_positions(0)),
        cdmp: to_deg(cdmp_ad.dof_positions(0)),
    })
}
