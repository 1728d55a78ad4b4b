//! The planner's status: what it answers on its own status key (every robot's counters,
//! goal and pose), and the asking side that operators and tests use: a query asked until a
//! planner answers, and a goal put until a planner's status shows it.

use super::state::{PlannerState, RobotSlot};
use fleet_glue::flags::{declare_error, TransportError};
use fleet_glue::lock_unpoisoned;
use fleet_glue::status::query_status;
use proto::keys::Keys;
use proto::msg::{self, Message, RobotStatus, Status};
use proto::stats::quantile_sorted;
use std::collections::BTreeMap;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::query::Queryable;

/// Answers status queries on this planner's status key with [`PlannerState::status`].
pub(super) async fn answer_status(
    state: &Arc<PlannerState>,
) -> Result<Queryable<()>, TransportError> {
    let status_key = state.keys.status(&state.planner_id);
    let s = state.clone();
    let reply_key = status_key.clone();
    state
        .session
        .declare_queryable(status_key.clone())
        .callback(move |query| {
            let status = s.status();
            match msg::encode(&Message::Status(status)) {
                Ok(bytes) => {
                    // On this planner's own key, not the query's: replies on one key are
                    // consolidated into one, and with several planners all but one would
                    // be lost.
                    if let Err(e) = zenoh::Wait::wait(query.reply(reply_key.as_str(), bytes)) {
                        tracing::warn!(error = %e, "status reply failed");
                    }
                }
                Err(e) => tracing::error!(error = %e, "cannot encode status"),
            }
        })
        .await
        .map_err(declare_error("queryable", &status_key))
}

impl PlannerState {
    /// This planner's status: every live robot's, in id order, whichever planner plans it.
    fn status(&self) -> Status {
        let now = Instant::now();
        let goals = lock_unpoisoned(&self.goals).clone();
        let slots: BTreeMap<String, Arc<RobotSlot>> = lock_unpoisoned(&self.robots)
            .iter()
            .map(|(id, slot)| (id.to_string(), slot.clone()))
            .collect();
        let robots = slots
            .values()
            .map(|slot| {
                let st = lock_unpoisoned(&slot.state);
                let sorted = st.solve_ns.sorted();
                let pick = |q: f64| quantile_sorted(&sorted, q);
                RobotStatus {
                    robot: slot.id.clone(),
                    scan_age_ns: st.last_scan_at.map_or(u64::MAX, |t| {
                        u64::try_from(now.saturating_duration_since(t).as_nanos())
                            .unwrap_or(u64::MAX)
                    }),
                    solve_median_ns: pick(0.5),
                    solve_p99_ns: pick(0.99),
                    deadline_misses: st.counters.deadline_misses,
                    fallbacks: st.counters.fallbacks,
                    rejected: st.counters.rejected,
                    scans_received: st.counters.scans_received,
                    commands_sent: st.counters.commands_sent,
                    scans_skipped: st.counters.scans_skipped,
                    scans_shed: st.counters.scans_shed,
                    qp_infeasible: st.counters.qp_infeasible,
                    sensor_faults: st.counters.sensor_faults,
                    last_sensor_fault: st.last_sensor_fault.clone(),
                    goal: goals.get(&slot.id).map(|g| g.1),
                    goal_seq: goals.get(&slot.id).map_or(0, |g| g.0),
                    at_goal: st.at_goal,
                    stuck: st.stuck,
                    recoveries: st.recoveries,
                    pose: st.odom.back().map(|o| o.pose),
                    base: st.odom.iter().rev().find_map(|o| o.base),
                    planning: self.owns(&slot.id),
                    filtered: st.filtered,
                    filter_changed: st.filter_changed,
                    last_filter: st.last_filter,
                }
            })
            .collect();
        Status {
            planner: self.planner_id.clone(),
            robots,
            rejected_unattributed: self.rejected_unattributed.load(Ordering::Relaxed),
        }
    }
}

/// Puts `goal` on its robot's goal key until a planner's status reports it, or `timeout`
/// passes: puts made before the routes exist are lost, so one put is not enough. Whether a
/// planner confirmed it.
pub async fn send_goal(
    session: &zenoh::Session,
    keys: &Keys,
    goal: &proto::msg::Goal,
    timeout: Duration,
) -> Result<bool, TransportError> {
    let key = keys.goal(&goal.robot);
    let frame = msg::encode(&Message::Goal(goal.clone())).map_err(|e| TransportError::Declare {
        what: "goal encoding",
        key: key.clone(),
        reason: e.to_string(),
    })?;
    let start = Instant::now();
    loop {
        session
            .put(key.clone(), frame.clone())
            .await
            .map_err(declare_error("put", &key))?;
        let statuses = query_status(session, keys, Duration::from_millis(500)).await?;
        let seen = statuses
            .iter()
            .flat_map(|s| &s.robots)
            .any(|r| r.robot == goal.robot && r.goal == Some([goal.x_m, goal.y_m]));
        if seen {
            return Ok(true);
        }
        if start.elapsed() > timeout {
            return Ok(false);
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// [`query_status`], asked again until some planner answers or `timeout` has passed: a new
/// session's first query can go out before it has found the planners' queryables, and finds
/// none. Each round waits at most `QUERY_ROUND` for its replies.
pub async fn query_status_until_answered(
    session: &zenoh::Session,
    keys: &Keys,
    timeout: Duration,
) -> Result<Vec<Status>, TransportError> {
    const QUERY_ROUND: Duration = Duration::from_millis(500);
    let start = Instant::now();
    loop {
        let left = timeout.saturating_sub(start.elapsed());
        let out = query_status(
            session,
            keys,
            left.min(QUERY_ROUND).max(Duration::from_millis(1)),
        )
        .await?;
        if !out.is_empty() || start.elapsed() >= timeout {
            return Ok(out);
        }
        // A query that found no queryable returns at once: do not spin.
        tokio::time::sleep(Duration::from_millis(50).min(left)).await;
    }
}
