//! The command line: the top-level parser, its subcommands, and the dispatch to each one's
//! `run`. Every subcommand has a file of its own holding its flags and what it does with them;
//! `shared` holds the flags and helpers several of them use.

mod bench;
mod demo;
mod eval;
mod fleet_credentials;
mod goal;
mod inspect;
mod replay;
mod serve;
mod shared;
mod sim;
mod status;
mod study;

use anyhow::Result;
use clap::{Parser, Subcommand};
use shared::SIM_SETTINGS_HELP;

#[derive(Parser, Debug)]
#[command(
    name = "planner-server",
    version,
    about = "Off-board safety planner for TurtleBot fleets: DBSCAN clustering, enclosing ellipses, CBF-CLF QP. Quiet by default: -v for more."
)]
pub struct Cli {
    /// More log lines: -v this project's info, -vv its debug, -vvv everything (RUST_LOG, when
    /// set, decides instead).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Cluster one scan or point set and print the clusters and obstacle models as JSON.
    ///
    /// The tool for tuning --eps and --min-points: run it on a recorded scan, look at the
    /// labels and models, adjust.
    Inspect(inspect::InspectArgs),
    /// Run a world in closed loop (scan -> perception -> QP -> command -> physics) and write
    /// DIR/<robot>.csv and DIR/summary.json. The planner and every robot have their own
    /// Zenoh session on loopback; lockstep (deterministic per seed) unless --realtime.
    #[command(after_help = SIM_SETTINGS_HELP)]
    Sim(sim::SimArgs),
    /// The paper's experiment: the paper world with the circle baseline, the paper's ellipse
    /// and ours, over Zenoh in lockstep; prints Tables 2-4 and writes the figures.
    #[command(after_help = SIM_SETTINGS_HELP)]
    Demo(demo::DemoArgs),
    /// Serve a fleet: plan for every robot whose liveliness token is up, until Ctrl-C or
    /// SIGTERM.
    Serve(serve::ServeArgs),
    /// Send robot ROBOT to X,Y (world frame, m), with --theta a heading, through a running
    /// planner, or --cancel its goal; --wait until it is there.
    Goal(goal::GoalArgs),
    /// Print the per-robot figures of every running planner.
    Status(status::StatusArgs),
    /// Time the plan step (perception and safety filter) on a scan, a points file or a
    /// built-in scene, repeated; prints median and p99.
    Bench(bench::BenchArgs),
    /// Run every model over the same seeded random worlds (in process, lockstep) and print
    /// success, contacts, path length, time, clearance, infeasible and fallback rates.
    #[command(after_help = SIM_SETTINGS_HELP)]
    Eval(eval::EvalArgs),
    /// Generate a fleet's credentials: a router config with access control (deny by
    /// default), a user and password per robot, planner and operator, and with --tls
    /// certificates for mutual TLS (on quic/ links unless told tls/). Every file is written
    /// mode 0600.
    FleetCredentials(fleet_credentials::CredentialsArgs),
    /// Re-plan every step of a recording (--record) from what it recorded, with its own
    /// planner settings or others, and print per robot how many commands differ from the
    /// recorded ones and by how much.
    Replay(replay::ReplayArgs),
    /// Studies of the paper's results on its scene: `study table2`, when the paper's ellipse
    /// path is shorter than its circle's (a sweep of what the paper leaves open).
    Study(study::StudyArgs),
}

/// Runs `command`.
pub fn run(command: Command) -> Result<()> {
    match command {
        Command::Inspect(args) => inspect::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Serve(args) => serve::run(args),
        Command::Goal(args) => goal::run(args),
        Command::Status(args) => status::run(args),
        Command::Bench(args) => bench::run(args),
        Command::Eval(args) => eval::run(args),
        Command::FleetCredentials(args) => fleet_credentials::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Study(args) => study::run(args),
    }
}
