//! Argument helpers several subcommands share: how a simulated run reaches its planner
//! (`sim`, `demo`), the planner settings file the simulated runs and `bench` read, the text
//! after their help, positive durations, and writing and naming output files.

use anyhow::{Context, Result};
use clap::Args;
use planner_server::runs::{self, RunTransport};
use planner_server::server::ServerSettings;
use std::path::Path;
use std::time::Duration;

pub fn write(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// How a simulated run reaches its planner.
#[derive(Args, Debug, Clone)]
pub struct TransportArgs {
    /// Plan in this process without Zenoh (the pure loop; same files as lockstep).
    #[arg(long, conflicts_with_all = ["realtime", "router"])]
    in_process: bool,
    /// Wall clock with live deadlines, holds and watchdogs, instead of lockstep.
    #[arg(long)]
    pub realtime: bool,
    /// Connect the planner and every robot as clients of this Zenoh router, e.g.
    /// tcp/127.0.0.1:7447. Without it the planner listens on a free loopback port and the
    /// robots connect to it as peers.
    #[arg(long, value_name = "ENDPOINT")]
    router: Option<String>,
}

impl TransportArgs {
    pub fn transport(&self) -> RunTransport {
        if self.in_process {
            RunTransport::InProcess
        } else {
            RunTransport::OverZenoh {
                realtime: self.realtime,
                router: self.router.clone(),
            }
        }
    }
}

/// `--record`: what the planner saw and decided, as MCAP ([`planner_server::record`]).
#[derive(Args, Debug, Clone)]
pub struct RecordArgs {
    /// Record every plan step of each run to `run.mcap` in its output folder: scans,
    /// odometry, commands, obstacle markers, the way, /tf and each step's decision (JSON), in
    /// ROS 2 types that Foxglove and `ros2 bag` open.
    #[arg(long)]
    record: bool,
    /// Start a new file (`run-0001.mcap`, ...) once one reaches this many MiB.
    #[arg(long, value_name = "MIB", requires = "record")]
    record_max_mib: Option<f64>,
}

impl RecordArgs {
    pub fn options(&self) -> Result<Option<fleet_record::RecordOptions>> {
        if !self.record {
            return Ok(None);
        }
        let max_file_bytes = match self.record_max_mib {
            None => None,
            Some(mib) if mib.is_finite() && mib > 0.0 => Some((mib * 1024.0 * 1024.0) as u64),
            Some(mib) => {
                anyhow::bail!("--record-max-mib must be a positive number of MiB, got {mib}")
            }
        };
        Ok(Some(fleet_record::RecordOptions { max_file_bytes }))
    }
}

/// `--foxglove`: the live view ([`planner_server::live`]).
#[derive(Args, Debug, Clone)]
pub struct LiveArgs {
    /// Serve the recording's channels live over the Foxglove WebSocket protocol for the
    /// Foxglove app or Lichtblick ("Open connection", ws://ADDR): every robot's scan,
    /// odometry, command, obstacle markers, way and decision, and /tf. Without ADDR,
    /// 127.0.0.1:8765 (loopback: only this machine can watch). Another address, such as
    /// 0.0.0.0:8765, is your choice to make: the view has no authentication and anyone who
    /// reaches the port sees the fleet. Port 0 picks a free one; the address is printed. `sim`
    /// serves only with --realtime.
    #[arg(
        long,
        value_name = "ADDR",
        num_args = 0..=1,
        default_missing_value = planner_server::live::DEFAULT_ADDRESS
    )]
    pub foxglove: Option<std::net::SocketAddr>,
}

impl LiveArgs {
    /// Starts the live view when asked for, and says where it listens (stdout).
    pub fn start(&self, name: &str) -> Result<Option<planner_server::live::LiveServer>> {
        let Some(address) = self.foxglove else {
            return Ok(None);
        };
        if !address.ip().is_loopback() {
            tracing::warn!(%address, "the live view listens beyond this machine, without authentication: anyone who reaches it sees the fleet");
        }
        let server = planner_server::live::LiveServer::start(address, name)
            .with_context(|| format!("--foxglove {address}"))?;
        println!("foxglove: ws://{}", server.local_addr());
        Ok(Some(server))
    }
}

/// What the live view sent, when there was one (stdout).
pub fn print_live(server: Option<&planner_server::live::LiveServer>) {
    if let Some(s) = server {
        let stats = s.stats();
        println!(
            "foxglove: {} channels, {} messages sent, {} dropped (a client too slow)",
            stats.channels, stats.sent, stats.dropped
        );
    }
}

/// One line per file a run wrote.
pub fn print_written(written: &runs::Written) {
    for path in &written.0 {
        println!("wrote {}", path.display());
    }
}

/// What `--settings` says about a simulated run, and which flags win over it: the text after
/// `sim --help`, `eval --help` and `demo --help`.
pub const SIM_SETTINGS_HELP: &str = "\
Settings: --settings FILE.toml reads the planner settings file `serve --settings` reads \
(deploy/planner.toml documents every key): its [perception] and [safety] tables and its \
`footprint`, so that the run plans as the deployed planner would. Its other keys (prefix, \
deadlines, threads) are serve's: they are checked, not used. Without the file, the defaults. \
Flags win over the file: --model and --controller, when given, replace its model and \
controller, and `--controller paper` also plans on the paper's perception (one model per \
cluster); eval compares its --models under its --controllers, demo the paper's models under \
the paper's controller and then the file's own model and controller.

Footprint: the planner keeps clear the disc of the world's robot (the world file's \
footprint: \"burger\", \"waffle\" and \"waffle-pi\" their outlines' smallest disc, \
\"disc\" a disc of robot_radius about the wheel axis), unless the settings file names a \
footprint (`footprint = ...`, or [safety] footprint_offset_m / footprint_radius_m), which \
then wins: a planner set up for one robot, simulated driving another. summary.json's \
`footprint` gives the disc that planned and where it came from.";

/// The planner settings file at `path` (the one `serve` reads), checked as `serve` checks
/// it; the defaults without one.
pub fn load_settings(path: Option<&Path>) -> Result<ServerSettings> {
    let settings: ServerSettings = fleet_glue::settings_file(path)?;
    settings.validate().with_context(|| {
        format!(
            "settings file {}",
            path.map_or("(none)".into(), |p| p.display().to_string())
        )
    })?;
    Ok(settings)
}

/// `s` seconds as a duration, or an error naming the flag `what` when it is not positive.
pub fn positive_s(what: &str, s: f64) -> Result<Duration> {
    match proto::positive("seconds", s) {
        Ok(s) => Ok(Duration::from_secs_f64(s)),
        Err(_) => anyhow::bail!("{what} must be a positive number of seconds, got {s}"),
    }
}
