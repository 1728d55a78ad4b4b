//! `planner-server goal`: send a robot to a point through a running planner, and wait for a
//! planner to confirm it.

use super::shared::positive_s;
use anyhow::{Context, Result};
use clap::Args;
use fleet_glue::ZenohArgs;
use planner_server::operator_goal;
use planner_server::runs;
use planner_server::server;
use proto::keys::Keys;
use std::time::SystemTime;

#[derive(Args, Debug)]
pub struct GoalArgs {
    /// The robot's id.
    robot: String,
    /// Goal x, world frame, m.
    #[arg(allow_hyphen_values = true)]
    x: f64,
    /// Goal y, world frame, m.
    #[arg(allow_hyphen_values = true)]
    y: f64,
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// How long to wait for a planner to confirm the goal, s.
    #[arg(long, default_value_t = 10.0)]
    timeout: f64,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

pub fn run(args: GoalArgs) -> Result<()> {
    let robot = proto::RobotId::new(args.robot.clone())
        .with_context(|| format!("robot id `{}`", args.robot))?;
    anyhow::ensure!(
        args.x.is_finite() && args.y.is_finite(),
        "X and Y must be finite, got {} {}",
        args.x,
        args.y
    );
    let timeout = positive_s("--timeout", args.timeout)?;
    let keys = Keys::new(&args.prefix)?;
    // -e, then FLEET_ROUTER, then --config.
    let zenoh = args.zenoh.clone().with_environment()?;
    let goal = operator_goal::at(robot.clone(), [args.x, args.y], SystemTime::now());
    runs::runtime()?.block_on(async {
        let session = zenoh.open().await?;
        let confirmed = server::send_goal(&session, &keys, &goal, timeout).await;
        let _ = session.close().await;
        if confirmed? {
            println!("{robot}: goal ({}, {}) set", args.x, args.y);
            Ok(())
        } else {
            anyhow::bail!(
                "no planner confirmed the goal for `{robot}` within {:?} (is the robot's agent up and a planner serving prefix `{}`?)",
                timeout,
                args.prefix
            )
        }
    })
}
