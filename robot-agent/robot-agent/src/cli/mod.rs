//! The command line: the subcommands, one module each with its flags and its `run`; the
//! flags several of them take are in [`args`].

mod args;
mod run;
mod scan;
mod tb3_emulate;
mod tb3_sim;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(
    name = "robot-agent",
    version,
    about = "The agent on each robot: publishes scans and odometry, applies fresh velocity commands, stops by itself when they go stale. Quiet by default: -v for more."
)]
struct Cli {
    /// More log lines: -v this project's info, -vv its debug, -vvv everything (RUST_LOG, when
    /// set, decides instead).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Capture one LiDAR scan, from the simulator or a real robot's driver (--driver ros2 or
    /// tb3, with run's connection flags), and the pose it was taken at; write them as a scan
    /// file (JSON), the format `planner-server inspect --scan` reads.
    Scan(scan::ScanArgs),
    /// Run the agent: publish scans and odometry, apply fresh commands, stop the robot
    /// when they stop coming. Runs until Ctrl-C or SIGTERM.
    Run(Box<run::RunArgs>),
    /// A simulated TurtleBot3 speaking ROS 2 over Zenoh as a real one does: one robot of a
    /// world file behind turtlebot3_node's `scan`, `odom` and `cmd_vel`, for trying
    /// `run --driver ros2` without hardware. Runs until Ctrl-C or SIGTERM.
    Tb3Sim(tb3_sim::Tb3SimArgs),
    /// A TurtleBot3 on two pseudo-terminals, for trying `run --driver tb3` without hardware:
    /// one robot of a world file behind an emulated OpenCR board (its control table, clamps,
    /// heartbeat watchdog, wheel ticks from the simulator's physics) and an emulated LiDAR
    /// (packets from the simulator's ray cast). Prints the two device paths to give the
    /// agent; runs until Ctrl-C or SIGTERM.
    Tb3Emulate(tb3_emulate::Tb3EmulateArgs),
}

/// Parses the command line, sets up logging, runs the subcommand.
pub fn main() -> Result<()> {
    let cli = Cli::parse();
    fleet_glue::init_tracing(cli.verbose);
    match cli.command {
        Command::Scan(args) => scan::run(args),
        Command::Run(args) => run::run(*args),
        Command::Tb3Sim(args) => tb3_sim::run(args),
        Command::Tb3Emulate(args) => tb3_emulate::run(args),
    }
}

#[cfg(test)]
mod tests;
