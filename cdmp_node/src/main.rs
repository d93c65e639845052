//! `cdmp`: the command-line tool (experiments, benchmarks) and the ROS 2 node of cdmp.
//! A thin shell: parsing, files, plots and ROS here; all mathematics in the `cdmp` library.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

mod cli;
mod learn;
mod node;
mod paths;
mod ros;
mod skills;

#[derive(Parser)]
#[command(
    name = "cdmp",
    version,
    about = "Constrained Dynamic Movement Primitives"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The toy examples of Fig. 3 (one DoF): writes a PNG plot and summary.json.
    Toy {
        /// Which example.
        case: ToyArg,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// Times imitation + rollout on a demonstration file (used by launch_scripts/bench_vs_python.sh).
    BenchRollout(cli::bench::BenchArgs),
    /// Reaching with link avoidance on the kinematic model (Fig. 4a-b, no simulator).
    ReachModel(cli::reach_model::ReachArgs),
    /// Run the ROS 2 node (`ROS_DOMAIN_ID` honoured; SIGINT/SIGTERM stop it).
    Node(node::NodeArgs),
    /// PI² learning of a task's shape and goal over sim bridges (`ROS_DOMAIN_ID` honoured).
    Learn(cli::learn::LearnArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum ToyArg {
    /// Fig. 3a: goal adaptation with a 35 deg limit.
    GoalAdaptation,
    /// Fig. 3b: steep demonstration with a 55 deg limit.
    Steep,
}

/// Keeps freed memory in the process instead of returning it to the kernel at once.
///
/// glibc trims the top of its heap as soon as more than 128 KiB there is free, and maps blocks
/// from 128 KiB up (a threshold it raises as such blocks are freed) afresh. A rollout allocates
/// and frees its trajectory (336 KiB for 2000 steps of 7 DoFs) and the planner, the learner and
/// the benchmarks roll out thousands of times, so each rollout faulted its pages back in: 12
/// page faults per 2000-step rollout, and a rollout repeated on one grid took twice as long on
/// our 2-core VM (README, Speed). Freed memory up to 64 MiB is now kept, and blocks up to 16 MiB
/// come from the heap. A `GLIBC_TUNABLES` setting of malloc's own takes precedence.
fn tune_allocator() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        let user_set = std::env::var("GLIBC_TUNABLES").is_ok_and(|t| t.contains("glibc.malloc."));
        if !user_set {
            // SAFETY: mallopt only sets malloc's parameters; it runs before any other thread
            unsafe {
                libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
                libc::mallopt(libc::M_MMAP_THRESHOLD, 16 << 20);
            }
        }
    }
}

fn main() -> Result<()> {
    tune_allocator();
    // `--ros-args ... [--]` sections (the standard ROS 2 command line) are for the node
    let mut argv = std::env::args();
    let program = argv.next().unwrap_or_else(|| "cdmp".into());
    let (app, ros_args) = ros::args::split(argv);
    let cli = Cli::parse_from(std::iter::once(program).chain(app));
    if !ros_args.is_empty() && !matches!(cli.command, Command::Node(_)) {
        anyhow::bail!("--ros-args applies to `cdmp node` only");
    }
    match cli.command {
        Command::Toy { case, out } => {
            let case = match case {
                ToyArg::GoalAdaptation => cdmp::tasks::toy::ToyCase::GoalAdaptation,
                ToyArg::Steep => cdmp::tasks::toy::ToyCase::Steep,
            };
            cli::toy::run(case, &out)
        }
        Command::BenchRollout(args) => cli::bench::run(&args),
        Command::ReachModel(args) => cli::reach_model::run(&args),
        Command::Learn(args) => {
            ros::init_logging(None);
            cli::learn::run(&args)
        }
        Command::Node(args) => {
            let ros = ros::args::RosArgs::parse(&ros_args)?;
            ros::init_logging(ros.log_level.as_deref());
            node::run(&args, &ros)
        }
    }
}
