//! Planners sharing a fleet: each follows the others' liveliness tokens, plans the robots the
//! live planners' rendezvous gives it, takes the goals known so far when it joins, and hands
//! a robot over with one last `release` command when the robot passes to another planner.

use super::state::PlannerState;
use crate::operator_goal::{self, GoalAdmission};
use fleet_glue::flags::{declare_error, TransportError};
use fleet_glue::lock_unpoisoned;
use fleet_glue::status::query_status;
use proto::msg::{Goal, GoalTarget};
use proto::RobotId;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Subscriber;
use zenoh::sample::SampleKind;

/// How long a starting planner asks the others for the robots' goals, and each round.
const JOIN_GOALS_WAIT: Duration = Duration::from_secs(1);
const JOIN_GOALS_ROUND: Duration = Duration::from_millis(250);

/// How many of a robot's scans a planner that no longer owns it spends on trying to send
/// its last (`release`) command, which needs a pose, a goal and a scan on time.
const RELEASE_ATTEMPTS: u32 = 5;

impl PlannerState {
    /// Whether this planner plans `robot`: the one the live planners' rendezvous gives it to.
    pub(super) fn owns(&self, robot: &RobotId) -> bool {
        proto::share::owner(lock_unpoisoned(&self.planners).iter(), robot) == Some(&self.planner_id)
    }
}

/// Follows the other planners' liveliness tokens into [`PlannerState::planners`].
pub(super) async fn follow_planners(
    state: &Arc<PlannerState>,
) -> Result<Subscriber<()>, TransportError> {
    let planners_key = state.keys.all_planners_alive();
    let s = state.clone();
    state
        .session
        .liveliness()
        .declare_subscriber(planners_key.clone())
        .history(true)
        .callback(move |sample| {
            let Some(planner) = s.keys.planner_of(sample.key_expr().as_str()) else {
                return;
            };
            if planner == s.planner_id {
                return;
            }
            let mut planners = lock_unpoisoned(&s.planners);
            let changed = match sample.kind() {
                SampleKind::Put => planners.insert(planner.clone()),
                SampleKind::Delete => planners.remove(&planner),
            };
            if changed {
                tracing::info!(%planner, live = planners.len(), kind = ?sample.kind(), "planners changed");
            }
        })
        .await
        .map_err(declare_error("liveliness subscriber", &planners_key))
}

/// Takes the robots' goals from the status of the planners already in the fleet, so that a
/// planner joining a running fleet can plan the robots it is given at once instead of
/// waiting for their next announcement. Asks for at most [`JOIN_GOALS_WAIT`], in the
/// background of [`serve`](super::serve): a planner alone in the fleet waits for nobody.
pub(super) async fn take_goals_from_other_planners(state: Arc<PlannerState>) {
    let start = Instant::now();
    let mut statuses = Vec::new();
    // Its own queryable answers too, and first: wait for another's.
    while statuses.is_empty() && start.elapsed() < JOIN_GOALS_WAIT {
        let Ok(mut answers) = query_status(&state.session, &state.keys, JOIN_GOALS_ROUND).await
        else {
            return;
        };
        answers.retain(|st| st.planner != state.planner_id);
        statuses = answers;
    }
    let now_ns = operator_goal::seq_at(SystemTime::now());
    let mut goals = lock_unpoisoned(&state.goals);
    for r in statuses.iter().flat_map(|st| &st.robots) {
        // No goal and no seq: the robot never had one. No goal with a seq: a cancel.
        if r.goal.is_none() && r.goal_seq == 0 {
            continue;
        }
        // Checked as a goal from the wire: a status is a frame like any other.
        let goal = Goal {
            robot: r.robot.clone(),
            seq: r.goal_seq,
            target: r.goal.map(|[x_m, y_m]| GoalTarget {
                x_m,
                y_m,
                theta_rad: r.goal_theta_rad,
            }),
        };
        match operator_goal::admit(
            goals.get(&r.robot),
            &goal,
            now_ns,
            state.settings.max_goal_range_m,
        ) {
            GoalAdmission::New(kept) => {
                goals.insert(r.robot.clone(), kept);
            }
            GoalAdmission::Refused(why) => {
                tracing::info!(robot = %r.robot, why, "a goal in another planner's status refused");
            }
            GoalAdmission::Older | GoalAdmission::Again(_) => {}
        }
    }
    tracing::debug!(known = goals.len(), "goals taken from the other planners");
}

/// Declares this planner's liveliness token: agents that follow this planner let go of it
/// as soon as the token goes, instead of waiting out their hold; the other planners hand it
/// its robots when it appears.
pub(super) async fn announce(state: &PlannerState) -> Result<LivelinessToken, TransportError> {
    let planner_alive_key = state.keys.planner_alive(&state.planner_id);
    state
        .session
        .liveliness()
        .declare_token(planner_alive_key.clone())
        .await
        .map_err(declare_error("liveliness token", &planner_alive_key))
}

/// Whether a planner commands one robot, and owes it a last command. When the robot passes
/// to another planner, the one that was commanding it sends one more command marked
/// `release`, so that the robot's agent takes the next planner's at once instead of waiting
/// out its hold; that command is owed until one is actually sent (a scan without a pose or
/// goal, or too late, sends nothing), for at most [`RELEASE_ATTEMPTS`] scans.
#[derive(Debug, Default)]
pub(super) struct Handover {
    commanding: bool,
    release_attempts_left: u32,
}

impl Handover {
    /// For a new scan of the robot, whether this planner `owns` it now: `None` to leave the
    /// scan, `Some(release)` to plan it, with `release` set on the command.
    pub(super) fn on_scan(&mut self, owns: bool) -> Option<bool> {
        if owns {
            self.commanding = true;
            self.release_attempts_left = RELEASE_ATTEMPTS;
            return Some(false);
        }
        if !self.commanding {
            return None;
        }
        if self.release_attempts_left == 0 {
            self.commanding = false;
            return None;
        }
        self.release_attempts_left -= 1;
        Some(true)
    }

    /// The `release` command went out: the robot is no longer this planner's.
    pub(super) fn released(&mut self) {
        self.commanding = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_release_is_owed_until_one_is_sent() {
        let mut h = Handover::default();
        assert_eq!(h.on_scan(false), None, "never ours: left alone");
        assert_eq!(h.on_scan(true), Some(false));
        // Passed on: the next scans carry the release until one goes out.
        assert_eq!(h.on_scan(false), Some(true));
        assert_eq!(h.on_scan(false), Some(true), "the first was not sent");
        h.released();
        assert_eq!(h.on_scan(false), None, "released: no more commands");
        // A release that can never be sent is given up after its attempts.
        assert_eq!(h.on_scan(true), Some(false));
        let tries = (0..10).filter(|_| h.on_scan(false).is_some()).count();
        assert_eq!(tries, RELEASE_ATTEMPTS as usize);
        // Coming back ends the release.
        assert_eq!(h.on_scan(true), Some(false));
        assert_eq!(h.on_scan(true), Some(false));
    }
}
