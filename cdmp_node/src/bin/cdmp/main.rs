//! `cdmp`: the command-line tool (experiments, benchmarks) and the ROS 2 node of cdmp.
//! A thin shell: parsing, files, plots and ROS here; all mathematics in the `cdmp` library.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

mod bench;
mod node;
mod plot;
mod reach_model;
mod toy;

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
    BenchRollout(bench::BenchArgs),
    /// Reaching with link avoidance on the kinematic model (Fig. 4a-b, no simulator).
    ReachModel(reach_model::ReachArgs),
    /// Run the ROS 2 node (`ROS_DOMAIN_ID` honoured; SIGINT/SIGTERM stop it).
    Node(node::NodeArgs),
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
                ToyArg::GoalAdaptation => cdmp::experiments::toy::ToyCase::GoalAdaptation,
                ToyArg::Steep => cdmp::experiments::toy::ToyCase::Steep,
            };
            toy::run(case, &out)
        }
        Command::BenchRollout(args) => bench::run(&args),
        Command::ReachModel(args) => reach_model::run(&args),
        Command::Node(args) => {
            node::init_logging();
            node::run(&args)
        }
    }
}
