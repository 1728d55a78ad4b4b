//! `planner-server goal`: send a robot to a point (and a heading) through a running planner,
//! or cancel its goal; wait for a planner to confirm it, and with `--wait` for the robot to
//! get there.

use super::shared::positive_s;
use anyhow::{Context, Result};
use clap::Args;
use fleet_glue::ZenohArgs;
use planner_server::operator_goal;
use planner_server::runs;
use planner_server::server::{self, GoalOutcome, GoalWatch};
use proto::keys::Keys;
use proto::msg::GoalTarget;
use std::time::{Duration, Instant, SystemTime};

/// How long a planner has to confirm a goal without `--timeout`, s.
const CONFIRM_S: f64 = 10.0;

#[derive(Args, Debug)]
#[command(after_help = "\
Exit status: 0 when the goal is set (with --wait: reached, heading included), 1 on an error \
or when no planner confirmed it, and with --wait 3 when the robot gave up (stuck), 4 when a \
cancel or another goal took its place, 5 when --timeout passed first.

Examples:
  planner-server goal tb3_1 2.0 0.5
  planner-server goal tb3_1 2.0 0.5 --theta 1.57 --wait --timeout 120
  planner-server goal tb3_1 --cancel")]
pub struct GoalArgs {
    /// The robot's id.
    robot: String,
    /// Goal x, world frame (the map's when the robots localise), m.
    #[arg(allow_hyphen_values = true, required_unless_present = "cancel")]
    x: Option<f64>,
    /// Goal y, world frame, m.
    #[arg(allow_hyphen_values = true, required_unless_present = "cancel")]
    y: Option<f64>,
    /// The heading to turn to on arrival, world frame, rad (counter-clockwise from +x).
    /// Without it any heading will do.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "cancel")]
    theta: Option<f64>,
    /// Cancel the robot's goal: it stops and stays until it is given another.
    #[arg(long, conflicts_with_all = ["x", "y", "wait"])]
    cancel: bool,
    /// After the planner confirms the goal, wait until the robot reaches it (or gives up,
    /// or another goal or a cancel takes its place); the exit status says which.
    #[arg(long)]
    wait: bool,
    /// How long to wait, s: for a planner to confirm the goal (default 10), and with --wait
    /// for the robot to get there as well (default: no limit).
    #[arg(long)]
    timeout: Option<f64>,
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

/// The goal of the arguments: a target, or `None` for a cancel.
fn target(args: &GoalArgs) -> Result<Option<GoalTarget>> {
    if args.cancel {
        return Ok(None);
    }
    let (Some(x_m), Some(y_m)) = (args.x, args.y) else {
        anyhow::bail!("X and Y are needed unless --cancel is given");
    };
    anyhow::ensure!(
        x_m.is_finite() && y_m.is_finite(),
        "X and Y must be finite, got {x_m} {y_m}"
    );
    if let Some(theta) = args.theta {
        anyhow::ensure!(theta.is_finite(), "--theta must be finite, got {theta}");
    }
    Ok(Some(GoalTarget {
        x_m,
        y_m,
        theta_rad: args.theta.map(proto::wrap_angle),
    }))
}

pub fn run(args: GoalArgs) -> Result<()> {
    let robot = proto::RobotId::new(args.robot.clone())
        .with_context(|| format!("robot id `{}`", args.robot))?;
    let target = target(&args)?;
    let timeout = args
        .timeout
        .map(|s| positive_s("--timeout", s))
        .transpose()?;
    let confirm = timeout.map_or(Duration::from_secs_f64(CONFIRM_S), |t| {
        t.min(Duration::from_secs_f64(CONFIRM_S))
    });
    let keys = Keys::new(&args.prefix)?;
    // -e, then FLEET_ROUTER, then --config.
    let zenoh = args.zenoh.clone().with_environment()?;
    let goal = operator_goal::at(robot.clone(), target, SystemTime::now());
    let what = match target {
        Some(t) => match t.theta_rad {
            Some(theta) => format!("goal ({}, {}, {theta:.3} rad)", t.x_m, t.y_m),
            None => format!("goal ({}, {})", t.x_m, t.y_m),
        },
        None => "cancel".to_string(),
    };
    let start = Instant::now();
    let outcome = runs::runtime()?.block_on(async {
        let session = zenoh.open().await?;
        // Before the goal goes out, so that no event of it is missed.
        let watch = if args.wait {
            Some(GoalWatch::declare(&session, &keys, &robot).await?)
        } else {
            None
        };
        let confirmed = server::send_goal(&session, &keys, &goal, confirm).await?;
        if !confirmed {
            let _ = session.close().await;
            anyhow::bail!(
                "no planner confirmed the {what} for `{robot}` within {confirm:?} (is the robot's agent up and a planner serving prefix `{}`?)",
                args.prefix
            );
        }
        println!("{robot}: {what} set");
        let outcome = match &watch {
            Some(w) => {
                let left = timeout.map(|t| t.saturating_sub(start.elapsed()));
                Some(w.wait(&session, &keys, &goal, left).await?)
            }
            None => None,
        };
        let _ = session.close().await;
        anyhow::Ok(outcome)
    })?;
    let Some(outcome) = outcome else {
        return Ok(());
    };
    match &outcome {
        GoalOutcome::Reached(Some(p)) => println!(
            "{robot}: reached, at ({:.3}, {:.3}, {:.3} rad)",
            p.x_m, p.y_m, p.theta_rad
        ),
        GoalOutcome::Reached(None) => println!("{robot}: reached"),
        GoalOutcome::Stuck => eprintln!("{robot}: stuck: the robot gave up on the {what}"),
        GoalOutcome::Cancelled => eprintln!("{robot}: the {what} was cancelled"),
        GoalOutcome::Superseded => eprintln!("{robot}: another goal took the {what}'s place"),
        GoalOutcome::TimedOut => eprintln!("{robot}: --timeout passed before the robot got there"),
    }
    match outcome.exit_code() {
        0 => Ok(()),
        code => std::process::exit(code),
    }
}
