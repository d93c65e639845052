//! `cdmp`: the command-line tool and ROS 2 node of cdmp.
fn main() {}
