//! `cdmp`: the command-line tool and ROS 2 node of cdmp.

mod node;

use clap::{Parser, Subcommand};

/// Constrained DMPs: the ROS 2 node and the offline tools.
#[derive(Debug, Parser)]
#[command(name = "cdmp", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run the ROS 2 node (`ROS_DOMAIN_ID` honoured; SIGINT/SIGTERM stop it).
    Node(node::NodeArgs),
}

fn main() -> anyhow::Result<()> {
    env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or(
            "info,rustdds=warn,ros2_client=warn,ros2_client::distributions=error",
        ),
    )
    .init();
    let cli = Cli::parse();
    match cli.command {
        Command::Node(args) => node::run(&args),
    }
}
