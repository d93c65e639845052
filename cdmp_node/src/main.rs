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
    Learn(learn::LearnArgs),
}

#[derive(Clone, Copy, ValueEnum)]
enum ToyArg {
    /// Fig. 3a: goal adaptation with a 35 deg limit.
    GoalAdaptation,
    /// Fig. 3b: steep demonstration with a 55 deg limit.
    Steep,
}

fn main() -> Result<()> {
    let cli = Cli::parse();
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
            ros::init_logging();
            learn::run(&args)
        }
        Command::Node(args) => {
            ros::init_logging();
            node::run(&args)
        }
    }
}
