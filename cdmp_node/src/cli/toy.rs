//! `cdmp toy`: runs a toy example of the library and writes its plot and summary.

use std::path::Path;

use anyhow::{Context, Result};
use cdmp::tasks::toy::{self, ToyCase};

use crate::cli::plot::{self, Series};

pub fn run(case: ToyCase, out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let r = toy::run(case)?;
    let name = match case {
        ToyCase::GoalAdaptation => "goal_adaptation",
        ToyCase::Steep => "steep",
    };
    let title = match case {
        ToyCase::GoalAdaptation => format!(
            "Fig. 3a goal adaptation: goal {:.0} -> {:.0} deg, limit {:.0} deg",
            r.demo_goal_deg, r.adapted_goal_deg, r.limit_deg
        ),
        ToyCase::Steep => format!("Fig. 3b steep demonstration, limit {:.0} deg", r.limit_deg),
    };
    let png = out.join(format!("toy_{name}.png"));
    let limit_t = vec![r.t[0], *r.t.last().unwrap_or(&1.0)];
    let mut series = vec![
        Series::line("demonstration", &r.demo_t, &r.demo_y, plot::BLACK, 3),
        Series::line(
            "DMP (imitation)",
            &r.t,
            &r.dmp_imitation,
            plot::LIGHT_BLUE,
            1,
        ),
        Series::line(
            "CDMP (imitation)",
            &r.t,
            &r.cdmp_imitation,
            plot::LIGHT_RED,
            1,
        ),
    ];
    if case == ToyCase::GoalAdaptation {
        series.push(Series::line(
            "DMP (adapted goal)",
            &r.t,
            &r.dmp,
            plot::BLUE,
            2,
        ));
        series.push(Series::line(
            "CDMP (adapted goal)",
            &r.t,
            &r.cdmp,
            plot::RED,
            2,
        ));
    }
    series.push(Series::dashed(
        "limit",
        &limit_t,
        &[r.limit_deg, r.limit_deg],
        plot::GREY,
    ));
    plot::lines(&png, &title, "time [s]", "joint angle [deg]", &series)?;
    let summary = serde_json::to_value(&r)?;
    let mut summary = summary
        .as_object()
        .cloned()
        .context("summary is an object")?;
    summary.insert("plot".into(), png.display().to_string().into());
    summary.insert(
        "dmp_exceeds_limit".into(),
        (r.dmp_peak_deg > r.limit_deg).into(),
    );
    summary.insert(
        "cdmp_within_limits".into(),
        (r.cdmp_samples_outside_limits == 0 && r.cdmp_peak_deg <= r.limit_deg).into(),
    );
    let path = out.join("summary.json");
    plot::write_atomic(&path, &serde_json::to_string_pretty(&summary)?)?;
    println!(
        "{name}: limit {:.1} deg | DMP peak {:.1} deg (paper {:.1}) | CDMP peak {:.1} deg (paper {:.1}) | imitation RMSE DMP {:.3} deg, CDMP {:.3} deg",
        r.limit_deg,
        r.dmp_peak_deg,
        r.paper_dmp_peak_deg,
        r.cdmp_peak_deg,
        r.paper_cdmp_peak_deg,
        r.dmp_imitation_rmse_deg,
        r.cdmp_imitation_rmse_deg
    );
    println!("wrote {} and {}", png.display(), path.display());
    Ok(())
}
