//! `cdmp bench-rollout`: imitation + rollout timing on a demonstration file, for the side-by-side
//! comparison with the Python DMP libraries (launch_scripts/bench_vs_python.sh).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use cdmp::{Demonstration, DmpConfig, NoCoupling, Primitive, RolloutOptions};

#[derive(clap::Args)]
pub struct BenchArgs {
    /// Demonstration JSON: {"times": [...], "positions": [[...], ...]}.
    #[arg(long)]
    demo: PathBuf,
    /// Basis functions per DoF.
    #[arg(long, default_value_t = 50)]
    n_basis: usize,
    /// Integration step [s].
    #[arg(long, default_value_t = 1e-3)]
    dt: f64,
    /// Number of steps per rollout.
    #[arg(long, default_value_t = 2000)]
    steps: usize,
    /// Timed repetitions (the median is reported).
    #[arg(long, default_value_t = 200)]
    reps: usize,
    /// Write the last rollout (positions) to this JSON file, for cross-checking.
    #[arg(long)]
    dump: Option<PathBuf>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

pub fn run(a: &BenchArgs) -> Result<()> {
    let text = std::fs::read_to_string(&a.demo)
        .with_context(|| format!("reading {}", a.demo.display()))?;
    let demo: Demonstration = serde_json::from_str(&text).context("parsing the demonstration")?;
    let cfg = DmpConfig::with_basis(a.n_basis);
    let opts = RolloutOptions {
        dt: a.dt,
        duration: Some(a.steps as f64 * a.dt),
        tau: Some(a.steps as f64 * a.dt),
    };
    let start = demo.positions[0].clone();
    let goal = demo.positions[demo.len() - 1].clone();
    let reps = a.reps.max(1);
    let (mut t_imitate, mut t_rollout) = (Vec::new(), Vec::new());
    let mut last = None;
    for _ in 0..reps {
        let t0 = Instant::now();
        let p = Primitive::imitate(&cfg, &demo, None)?;
        let t1 = Instant::now();
        let tr = p.rollout(&start, &goal, &opts, &mut NoCoupling)?;
        let t2 = Instant::now();
        t_imitate.push((t1 - t0).as_secs_f64());
        t_rollout.push((t2 - t1).as_secs_f64());
        last = Some(tr);
    }
    let out = serde_json::json!({
        "library": "cdmp",
        "n_dofs": demo.n_dofs(),
        "n_basis": a.n_basis,
        "steps": a.steps,
        "reps": reps,
        "imitate_s": median(t_imitate),
        "rollout_s": median(t_rollout),
    });
    if let (Some(path), Some(tr)) = (&a.dump, &last) {
        std::fs::write(path, serde_json::to_string(&tr.positions)?)?;
    }
    println!("{out}");
    Ok(())
}
