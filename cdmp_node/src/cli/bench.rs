//! `cdmp bench-rollout`: imitation + rollout timing on a demonstration file, for the side-by-side
//! comparison with the Python DMP libraries (launch_scripts/bench_vs_python.sh).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use cdmp::{Demonstration, DmpConfig, Limits, NoCoupling, Primitive, RolloutOptions};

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
    // the bounded rollout (a CDMP with limits 0.5 rad around the demonstration's range) and the
    // same work one `Integrator::step` at a time (the online path)
    let n = demo.n_dofs();
    let (lo, hi): (Vec<f64>, Vec<f64>) = (0..n)
        .map(|i| {
            let (mn, mx) = demo
                .positions
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                    (a.min(p[i]), b.max(p[i]))
                });
            (mn - 0.5, mx + 0.5)
        })
        .unzip();
    let limits = Limits::new(lo, hi)?;
    let cdmp = Primitive::imitate(&cfg, &demo, Some(limits.clone()))?;
    // repeated rollouts on one grid (PI², the cached planner): the basis activations come from
    // the primitive's phase table from the third rollout on; the first rollout of a fresh
    // primitive computes them
    let dmp_warm = Primitive::imitate(&cfg, &demo, None)?;
    for _ in 0..2 {
        dmp_warm.rollout(&start, &goal, &opts, &mut NoCoupling)?;
        cdmp.rollout(&start, &goal, &opts, &mut NoCoupling)?;
    }
    let (mut t_dmp_rep, mut t_cdmp_first) = (Vec::new(), Vec::new());
    for _ in 0..reps {
        let t0 = Instant::now();
        let tr = dmp_warm.rollout(&start, &goal, &opts, &mut NoCoupling)?;
        t_dmp_rep.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(&tr);
        let fresh = Primitive::imitate(&cfg, &demo, Some(limits.clone()))?;
        let t0 = Instant::now();
        let tr = fresh.rollout(&start, &goal, &opts, &mut NoCoupling)?;
        t_cdmp_first.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(&tr);
    }
    let (mut t_cdmp, mut t_step) = (Vec::new(), Vec::new());
    for _ in 0..reps {
        let t0 = Instant::now();
        let tr = cdmp.rollout(&start, &goal, &opts, &mut NoCoupling)?;
        t_cdmp.push(t0.elapsed().as_secs_f64());
        std::hint::black_box(&tr);
        let mut it = cdmp.integrator(&start, &goal, opts.tau)?;
        let t1 = Instant::now();
        let mut acc = 0.0;
        for _ in 0..a.steps {
            acc += it.step(a.dt, &mut NoCoupling).y[0];
        }
        t_step.push(t1.elapsed().as_secs_f64());
        std::hint::black_box(acc);
    }
    let out = serde_json::json!({
        "library": "cdmp",
        "n_dofs": demo.n_dofs(),
        "n_basis": a.n_basis,
        "steps": a.steps,
        "reps": reps,
        "imitate_s": median(t_imitate),
        "rollout_s": median(t_rollout),
        "rollout_repeated_s": median(t_dmp_rep),
        "rollout_cdmp_s": median(t_cdmp),
        "rollout_cdmp_first_s": median(t_cdmp_first),
        "steps_cdmp_s": median(t_step),
    });
    if let (Some(path), Some(tr)) = (&a.dump, &last) {
        std::fs::write(path, serde_json::to_string(&tr.positions)?)?;
    }
    println!("{out}");
    Ok(())
}
