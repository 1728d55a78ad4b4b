//! The planner's status: what it answers on its own status key (every robot's counters,
//! goal and pose), and the asking side that operators and tests use: a query asked until a
//! planner answers, a goal put until a planner's status shows it, and the wait for what
//! becomes of it (the robot's goal events, and its planner's status for whoever missed them).

use super::state::{PlannerState, RobotSlot};
use fleet_glue::flags::{declare_error, TransportError};
use fleet_glue::lock_unpoisoned;
use fleet_glue::status::query_status;
use proto::keys::Keys;
use proto::msg::{self, GoalEvent, GoalEventKind, Message, RobotStatus, Status};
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
                    goal: goals.get(&slot.id).and_then(|g| g.target).map(|t| t.xy()),
                    goal_theta_rad: goals
                        .get(&slot.id)
                        .and_then(|g| g.target)
                        .and_then(|t| t.theta_rad),
                    goal_seq: goals.get(&slot.id).map_or(0, |g| g.seq),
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
            .any(|r| r.robot == goal.robot && holds(r, goal));
        if seen {
            return Ok(true);
        }
        if start.elapsed() > timeout {
            return Ok(false);
        }
        tokio::time::sleep(Duration::from_millis(200)).await;
    }
}

/// Whether `status` shows `goal` held: its target (a cancel: none, with a seq).
pub fn holds(status: &RobotStatus, goal: &proto::msg::Goal) -> bool {
    match goal.target {
        Some(t) => status.goal == Some(t.xy()) && status.goal_theta_rad == t.theta_rad,
        None => status.goal.is_none() && status.goal_seq > 0,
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

/// What became of a goal an operator waited for.
#[derive(Clone, Debug, PartialEq)]
pub enum GoalOutcome {
    /// At the goal (and its heading), the robot's pose then, when an event said so.
    Reached(Option<proto::Pose2>),
    /// The robot gave up on it.
    Stuck,
    /// A cancel took it.
    Cancelled,
    /// Another goal took its place.
    Superseded,
    /// Nothing came of it within the wait.
    TimedOut,
}

impl GoalOutcome {
    /// The exit status of `planner-server goal --wait`: 0 reached, 3 stuck, 4 cancelled or
    /// superseded, 5 timed out (1 is left to errors).
    pub fn exit_code(&self) -> i32 {
        match self {
            GoalOutcome::Reached(_) => 0,
            GoalOutcome::Stuck => 3,
            GoalOutcome::Cancelled | GoalOutcome::Superseded => 4,
            GoalOutcome::TimedOut => 5,
        }
    }
}

/// What `event` says of `goal`, if it is about it: events of other goals say nothing, but a
/// cancel of a later seq ends it.
pub fn judge_event(event: &GoalEvent, goal: &proto::msg::Goal) -> Option<GoalOutcome> {
    if event.robot != goal.robot {
        return None;
    }
    match event.kind {
        GoalEventKind::Cancelled => Some(GoalOutcome::Cancelled),
        _ if event.target != goal.target => None,
        GoalEventKind::Reached => Some(GoalOutcome::Reached(Some(event.pose))),
        GoalEventKind::Stuck => Some(GoalOutcome::Stuck),
    }
}

/// What the status of the planner that plans the robot says of `goal`, once a planner has
/// confirmed it: `None` while it is still under way (or no planner plans the robot).
pub fn judge_status(statuses: &[Status], goal: &proto::msg::Goal) -> Option<GoalOutcome> {
    let r = statuses
        .iter()
        .flat_map(|s| &s.robots)
        .find(|r| r.robot == goal.robot && r.planning)?;
    if !holds(r, goal) {
        return Some(match r.goal {
            None => GoalOutcome::Cancelled,
            Some(_) => GoalOutcome::Superseded,
        });
    }
    if r.at_goal {
        Some(GoalOutcome::Reached(r.pose))
    } else if r.stuck {
        Some(GoalOutcome::Stuck)
    } else {
        None
    }
}

/// The robot's goal events, subscribed before its goal is sent so that none is missed.
#[derive(Debug)]
pub struct GoalWatch {
    events: zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
}

impl GoalWatch {
    pub async fn declare(
        session: &zenoh::Session,
        keys: &Keys,
        robot: &proto::RobotId,
    ) -> Result<Self, TransportError> {
        let key = keys.goal_event(robot);
        let events = session
            .declare_subscriber(key.clone())
            .await
            .map_err(declare_error("subscriber", &key))?;
        Ok(Self { events })
    }

    /// Waits until `goal`, which a planner has confirmed, is reached, given up, cancelled or
    /// superseded, or `timeout` (if any) passes. Events end the wait at once; the planners'
    /// status, asked every half second, ends it for an event that was lost.
    pub async fn wait(
        &self,
        session: &zenoh::Session,
        keys: &Keys,
        goal: &proto::msg::Goal,
        timeout: Option<Duration>,
    ) -> Result<GoalOutcome, TransportError> {
        const STATUS_EVERY: Duration = Duration::from_millis(500);
        let start = Instant::now();
        let mut next_status = Instant::now() + STATUS_EVERY;
        loop {
            let left = timeout.map(|t| t.saturating_sub(start.elapsed()));
            if left == Some(Duration::ZERO) {
                return Ok(GoalOutcome::TimedOut);
            }
            let until_status = next_status.saturating_duration_since(Instant::now());
            let nap = left.map_or(until_status, |l| l.min(until_status));
            match tokio::time::timeout(nap, self.events.recv_async()).await {
                Ok(Ok(sample)) => match msg::decode(&sample.payload().to_bytes()) {
                    Ok(Message::GoalEvent(e)) => {
                        if let Some(outcome) = judge_event(&e, goal) {
                            return Ok(outcome);
                        }
                    }
                    _ => tracing::debug!(key = %sample.key_expr(), "not a goal event"),
                },
                // The session is closing: nothing more will come.
                Ok(Err(_)) => return Ok(GoalOutcome::TimedOut),
                Err(_) => {}
            }
            if Instant::now() >= next_status {
                let statuses = query_status(session, keys, STATUS_EVERY).await?;
                if let Some(outcome) = judge_status(&statuses, goal) {
                    return Ok(outcome);
                }
                next_status = Instant::now() + STATUS_EVERY;
            }
        }
    }
}

#[cfg(test)]
mod goal_wait_tests {
    use super::*;
    use proto::msg::{Goal, GoalTarget};
    use proto::{PlannerId, Pose2, RobotId};

    fn robot() -> RobotId {
        RobotId::new("tb3_0").expect("id")
    }

    fn goal(target: Option<GoalTarget>) -> Goal {
        Goal {
            robot: robot(),
            seq: 5,
            target,
        }
    }

    fn status(goal: Option<[f64; 2]>, theta: Option<f64>, at_goal: bool, stuck: bool) -> Status {
        Status {
            planner: PlannerId::new("p1").expect("id"),
            robots: vec![RobotStatus {
                robot: robot(),
                scan_age_ns: 0,
                solve_median_ns: 0,
                solve_p99_ns: 0,
                deadline_misses: 0,
                fallbacks: 0,
                rejected: 0,
                scans_received: 0,
                commands_sent: 0,
                scans_skipped: 0,
                scans_shed: 0,
                qp_infeasible: 0,
                sensor_faults: 0,
                last_sensor_fault: None,
                goal,
                goal_theta_rad: theta,
                goal_seq: 5,
                at_goal,
                stuck,
                recoveries: 0,
                pose: Some(Pose2::new(1.0, 2.0, 0.5)),
                base: None,
                planning: true,
                filtered: 0,
                filter_changed: 0,
                last_filter: None,
            }],
            rejected_unattributed: 0,
        }
    }

    #[test]
    fn the_planners_status_ends_a_wait_by_what_it_holds() {
        let t = GoalTarget {
            theta_rad: Some(0.5),
            ..GoalTarget::at(1.0, 2.0)
        };
        let g = goal(Some(t));
        let under_way = [status(Some([1.0, 2.0]), Some(0.5), false, false)];
        assert_eq!(judge_status(&under_way, &g), None);
        let there = [status(Some([1.0, 2.0]), Some(0.5), true, false)];
        assert_eq!(
            judge_status(&there, &g),
            Some(GoalOutcome::Reached(Some(Pose2::new(1.0, 2.0, 0.5))))
        );
        let stuck = [status(Some([1.0, 2.0]), Some(0.5), false, true)];
        assert_eq!(judge_status(&stuck, &g), Some(GoalOutcome::Stuck));
        // The point without the heading is another goal.
        let other = [status(Some([1.0, 2.0]), None, true, false)];
        assert_eq!(judge_status(&other, &g), Some(GoalOutcome::Superseded));
        let cancelled = [status(None, None, false, false)];
        assert_eq!(judge_status(&cancelled, &g), Some(GoalOutcome::Cancelled));
        // Only the planner that plans the robot counts.
        let mut elsewhere = there.clone();
        elsewhere[0].robots[0].planning = false;
        assert_eq!(judge_status(&elsewhere, &g), None);
    }

    #[test]
    fn events_end_a_wait_only_for_their_goal_but_any_cancel_does() {
        let t = GoalTarget::at(1.0, 2.0);
        let g = goal(Some(t));
        let event = |target, kind| GoalEvent {
            robot: robot(),
            planner: PlannerId::new("p1").expect("id"),
            seq: 5,
            target,
            kind,
            pose: Pose2::new(1.0, 2.0, 0.0),
        };
        assert!(matches!(
            judge_event(&event(Some(t), GoalEventKind::Reached), &g),
            Some(GoalOutcome::Reached(Some(_)))
        ));
        let earlier = Some(GoalTarget::at(0.0, 0.0));
        assert_eq!(
            judge_event(&event(earlier, GoalEventKind::Reached), &g),
            None
        );
        assert_eq!(
            judge_event(&event(Some(t), GoalEventKind::Stuck), &g),
            Some(GoalOutcome::Stuck)
        );
        assert_eq!(
            judge_event(&event(None, GoalEventKind::Cancelled), &g),
            Some(GoalOutcome::Cancelled)
        );
        assert_eq!(GoalOutcome::TimedOut.exit_code(), 5);
    }
}
