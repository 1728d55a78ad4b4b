//! The planner as a Zenoh service for a fleet: robots are found through their liveliness
//! tokens and forgotten when the token goes; each keeps a ring of one scan (the newest), and
//! a robot with a scan waits in one queue for the planning threads (one per core by default),
//! so that no robot ever works through a backlog and the threads stay awake while there is
//! work. Past capacity, scans are shed at the door: one that would wait in the queue longer
//! than `queue_wait_ms`, or that was held up on its way for its whole budget, is dropped
//! (and counted) when it arrives, so that answered scans stay fresh and the queue never
//! holds more than the fleet. A robot whose scans have gone `rescue_after_ms` unplanned may
//! get through a full door in place of the queued robot served most recently, so that past
//! capacity the answers go round the fleet instead of to the same robots every period.
//!
//! The plan step itself is [`RobotPlanner`](planner_core::planner::RobotPlanner), shared
//! with the in-process simulator.
//!
//! [`serve`] puts the parts together: the settings (`settings`), the planner's one shared
//! state (`state`), the robots and frames it admits (`admission`), the planning threads
//! (`planning`), the other planners of the fleet (`handover`) and its status (`status`).

mod admission;
mod handover;
mod planning;
mod settings;
mod state;
mod status;
#[cfg(test)]
mod tests;

pub use fleet_glue::status::query_status;
pub use planning::{PlanInputs, PlanObserver};
pub use settings::{ServerError, ServerSettings, MAX_SOLVE_WINDOW};
pub use status::{
    holds, judge_event, judge_status, query_status_until_answered, send_goal, GoalOutcome,
    GoalWatch,
};

use admission::{admit_goal, admit_odom, admit_scan, subscribe_fleet};
use planning::PlanningThreads;
use state::PlannerState;
use std::future::Future;
use std::sync::Arc;

/// Serves the fleet on `session` until `shutdown` resolves. Robots are planned on threads
/// of its own ([`ServerSettings::planning_threads`]).
pub async fn serve(
    session: zenoh::Session,
    mut settings: ServerSettings,
    observer: Option<Arc<dyn PlanObserver>>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServerError> {
    settings.resolve()?;
    let state = Arc::new(PlannerState::new(session, settings, observer)?);
    let _telemetry_watch = planning::watch_telemetry(&state).await?;
    // However serve ends (shutdown, error, or its task aborted), the planning threads end
    // too.
    let _planning = PlanningThreads::start(&state)?;
    // The other planners: each robot is planned by one of the live ones.
    let _planners = handover::follow_planners(&state).await?;
    // The robots, by their tokens, and their frames.
    let _robots = admission::follow_robots(&state).await?;
    let _scans = subscribe_fleet(&state, "scan", admit_scan).await?;
    let _odom = subscribe_fleet(&state, "odom", admit_odom).await?;
    let _goals = subscribe_fleet(&state, "goal", admit_goal).await?;
    let _status = status::answer_status(&state).await?;
    // In the background: alone in the fleet, the planner would wait for nobody.
    let seed_goals = tokio::spawn(handover::take_goals_from_other_planners(state.clone()));
    // Declared last, once the planner can answer.
    let _planner_alive = handover::announce(&state).await?;

    tracing::info!(prefix = %state.keys.prefix(), planner = %state.planner_id, model = %state.settings.perception.model,
        deadline_ms = state.settings.deadline_ms, "planner serving");
    shutdown.await;
    seed_goals.abort();
    tracing::info!("planner stopped");
    Ok(())
}
