//! The floor under a planner on zenoh (issue 17): a stand-in that answers every scan of a
//! `fleet-swarm` with a stop command straight from zenoh's subscriber callback, on a
//! publisher declared before the robots arrive, and drops odometry and goals unread. It
//! plans nothing, hands nothing to another thread and keeps no state, so its CPU per scan is
//! what the planner's traffic costs (a scan and an odometry frame in, a command out) in
//! zenoh and in the two codecs: what a planner on the same transport and settings spends
//! before it plans. `--no-answer` receives only, and decodes nothing.
//!
//! ```text
//! cargo build --release -p fleet-swarm --example zenoh_floor
//! PLANNER=target/release/examples/zenoh_floor tests/benches/fleet.sh 200 10
//! ```

use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Result;
use clap::Parser;
use fleet_glue::flags::{declared_key, ZenohArgs};
use proto::keys::Keys;
use proto::msg::{self, Command, Message};
use proto::{PlannerId, RobotId};

/// Answers every scan with a stop command from zenoh's callback, planning nothing.
#[derive(Parser, Debug)]
struct FloorArgs {
    /// Ignored: lets `tests/benches/fleet.sh` start this in place of `planner-server serve`.
    #[arg(hide = true)]
    serve: Option<String>,
    /// Publishers are declared for robots `<id-prefix>_0` to `_<robots - 1>` at start.
    #[arg(long, default_value_t = 2000)]
    robots: usize,
    /// The swarm's robot id prefix.
    #[arg(long, default_value = "swarm")]
    id_prefix: String,
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// Receive scans, odometry and goals; decode and answer nothing.
    #[arg(long)]
    no_answer: bool,
    /// More log output (-v info, -vv debug, -vvv trace).
    #[arg(short, long, action = clap::ArgAction::Count)]
    verbose: u8,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

/// The deadline the planner gives by default, ms after the scan's stamp.
const DEADLINE_MS: u64 = 150;

fn main() -> Result<()> {
    let args = FloorArgs::parse();
    fleet_glue::init_tracing(args.verbose);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()?;
    runtime.block_on(serve(args))
}

async fn serve(args: FloorArgs) -> Result<()> {
    let session = args
        .zenoh
        .open_with(fleet_glue::flags::BUSY_LINK_DEFAULTS)
        .await?;
    let keys = Keys::new(&args.prefix)?;
    let planner = PlannerId::new("zenoh_floor")?;
    let mut publishers = HashMap::new();
    for n in 0..args.robots {
        let robot = RobotId::new(format!("{}_{n}", args.id_prefix))?;
        let declared = declared_key(&session, &keys.cmd(&robot))?;
        let publisher = session
            .declare_publisher(declared)
            .priority(zenoh::qos::Priority::RealTime)
            .await
            .map_err(|e| anyhow::anyhow!("declaring the command publisher of {robot}: {e}"))?;
        publishers.insert(robot, publisher);
    }
    let answer = !args.no_answer;
    let robots = args.robots;
    let warned = AtomicBool::new(false);
    let _scans = session
        .declare_subscriber(keys.all("scan"))
        .callback(move |sample| {
            if !answer {
                return;
            }
            let Ok(Message::Scan(scan)) = msg::decode(&sample.payload().to_bytes()) else {
                return;
            };
            let Some(publisher) = publishers.get(&scan.robot) else {
                if !warned.swap(true, Ordering::Relaxed) {
                    tracing::warn!(robot = %scan.robot, "not one of the {robots} robots declared at start (--robots, --id-prefix): its scans go unanswered");
                }
                return;
            };
            let command = Message::Command(Command {
                robot: scan.robot,
                planner: planner.clone(),
                epoch: scan.epoch,
                scan_seq: scan.seq,
                scan_stamp_ns: scan.stamp_ns,
                deadline_ns: scan.stamp_ns.saturating_add(DEADLINE_MS * 1_000_000),
                v_mps: 0.0,
                omega_radps: 0.0,
                release: false,
            });
            if let Ok(bytes) = msg::encode(&command) {
                let _ = zenoh::Wait::wait(publisher.put(bytes));
            }
        })
        .await
        .map_err(|e| anyhow::anyhow!("declaring the scan subscriber: {e}"))?;
    // The planner's other subscriptions that carry traffic while the fleet drives.
    let mut ignored = Vec::new();
    for leaf in ["odom", "goal"] {
        let subscriber = session
            .declare_subscriber(keys.all(leaf))
            .callback(|_| {})
            .await
            .map_err(|e| anyhow::anyhow!("declaring the {leaf} subscriber: {e}"))?;
        ignored.push(subscriber);
    }
    tokio::signal::ctrl_c().await?;
    session
        .close()
        .await
        .map_err(|e| anyhow::anyhow!("closing: {e}"))?;
    Ok(())
}
