//! Which robots this planner takes and which of their frames it admits: robots join and
//! leave with their liveliness tokens, every frame is checked against the robot its key
//! names, and past capacity a scan is shed at the door instead of queued into staleness.

use super::state::{PlannerState, RobotSlot};
use crate::operator_goal::{self, GoalAdmission};
use crate::transit::MIN_FUTURE_NS;
use fleet_glue::flags::{declare_error, TransportError};
use fleet_glue::lock_unpoisoned;
use proto::msg::{self, Message};
use proto::RobotId;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant, SystemTime};
use zenoh::pubsub::Subscriber;
use zenoh::sample::SampleKind;

/// Odometry frames kept per robot: 0.4 s at 20 Hz, more than a scan ever waits.
const ODOM_HISTORY: usize = 8;

/// Follows the robots' liveliness tokens: a robot joins when its token appears and is
/// forgotten when it goes.
pub(super) async fn follow_robots(
    state: &Arc<PlannerState>,
) -> Result<Subscriber<()>, TransportError> {
    let alive_key = state.keys.all("alive");
    let s = state.clone();
    state
        .session
        .liveliness()
        .declare_subscriber(alive_key.clone())
        .history(true)
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let Some(robot) = s.keys.robot_of(key, "alive") else {
                return;
            };
            match sample.kind() {
                SampleKind::Put => join(&s, robot),
                SampleKind::Delete => leave(&s, &robot),
            }
        })
        .await
        .map_err(declare_error("liveliness subscriber", &alive_key))
}

fn join(state: &PlannerState, robot: RobotId) {
    let mut robots = lock_unpoisoned(&state.robots);
    if robots.contains_key(&robot) {
        return;
    }
    tracing::info!(%robot, "robot joined");
    let slot = Arc::new(RobotSlot::new(robot.clone(), state.settings.solve_window));
    robots.insert(robot, slot);
}

fn leave(state: &PlannerState, robot: &RobotId) {
    if let Some(slot) = lock_unpoisoned(&state.robots).remove(robot) {
        slot.gone.store(true, Ordering::Relaxed);
        lock_unpoisoned(&state.poses).remove(robot);
        tracing::info!(%robot, "robot left");
    }
}

/// Declares a subscriber on every robot's `leaf` key. Each sample is decoded and handed to
/// `accept` with the robot its key names (`None` if it names none); a frame that does not
/// decode, or that `accept` refuses (it says why), is counted against that robot, or as
/// unattributed when the robot is not live.
pub(super) async fn subscribe_fleet<F>(
    state: &Arc<PlannerState>,
    leaf: &'static str,
    accept: F,
) -> Result<Subscriber<()>, TransportError>
where
    F: Fn(&PlannerState, Option<&RobotId>, Message) -> Result<(), &'static str>
        + Send
        + Sync
        + 'static,
{
    let key_expr = state.keys.all(leaf);
    let s = state.clone();
    state
        .session
        .declare_subscriber(key_expr.clone())
        .callback(move |sample| {
            let key = sample.key_expr().as_str();
            let robot = s.keys.robot_of(key, leaf);
            let refused = match msg::decode(&sample.payload().to_bytes()) {
                Ok(message) => accept(&s, robot.as_ref(), message)
                    .err()
                    .map(str::to_string),
                Err(e) => Some(e.to_string()),
            };
            if let Some(why) = refused {
                s.reject(robot.as_ref(), key, &why);
            }
        })
        .await
        .map_err(declare_error("subscriber", &key_expr))
}

/// A robot's scan: it becomes the robot's newest, queued for the planning threads if it
/// gets past the door ([`PlannerState::door`]).
pub(super) fn admit_scan(
    state: &PlannerState,
    robot: Option<&RobotId>,
    message: Message,
) -> Result<(), &'static str> {
    let Message::Scan(scan) = message else {
        return Err("not this robot's scan");
    };
    if Some(&scan.robot) != robot {
        return Err("not this robot's scan");
    }
    let slot = state
        .slot(&scan.robot)
        .ok_or("scan from a robot without a live token")?;
    let now = Instant::now();
    let admitted = {
        let mut st = lock_unpoisoned(&slot.state);
        st.counters.scans_received += 1;
        let Some(held_ns) = st.arrival.observe(
            scan.epoch,
            scan.stamp_ns,
            state.clock.at(now),
            state.future_ns(),
        ) else {
            // Not taken as the robot's newest: a forged or corrupted frame may be refused,
            // never let stop the scans after it.
            return Err("a scan stamped ahead of its robot's clock (from the future)");
        };
        st.last_scan_at = Some(now);
        let held = Duration::from_nanos(held_ns);
        let served_ns = st.served_ns;
        if st.queued {
            // Its older scan is still waiting: this one takes its place.
            st.counters.scans_skipped +=
                u64::from(st.newest_scan.replace((scan, now, held)).is_some());
            None
        } else {
            let admitted = match state.door(held) {
                Door::Open => Some(Admitted::Queue(served_ns)),
                // The queue is full: in place of a robot served more lately. Only for a
                // robot this planner plans: another planner's robot, never served here,
                // would always win, and its scan is then left unplanned.
                Door::Full if state.owns(&slot.id) => state
                    .ready
                    .rescue(
                        slot.clone(),
                        served_ns,
                        state.clock.at(now),
                        state.settings.rescue_after_ms.saturating_mul(1_000_000),
                    )
                    .ok()
                    .map(Admitted::InPlaceOf),
                Door::Full | Door::Spent => None,
            };
            match admitted {
                Some(_) => {
                    st.newest_scan = Some((scan, now, held));
                    st.queued = true;
                }
                None => st.counters.scans_shed += 1,
            }
            admitted
        }
    };
    match admitted {
        Some(Admitted::Queue(served_ns)) => state.ready.push(slot, served_ns),
        Some(Admitted::InPlaceOf(out)) => {
            // Out of the queue already: its scan is shed.
            let mut st = lock_unpoisoned(&out.state);
            st.counters.scans_shed += u64::from(st.newest_scan.take().is_some());
            st.queued = false;
        }
        None => {}
    }
    Ok(())
}

/// A robot's odometry: kept for its scans' poses, and its pose for the others' neighbours.
pub(super) fn admit_odom(
    state: &PlannerState,
    robot: Option<&RobotId>,
    message: Message,
) -> Result<(), &'static str> {
    let Message::Odom(odom) = message else {
        return Err("not this robot's odometry");
    };
    if Some(&odom.robot) != robot {
        return Err("not this robot's odometry");
    }
    let slot = state
        .slot(&odom.robot)
        .ok_or("odometry from a robot without a live token")?;
    let mut st = lock_unpoisoned(&slot.state);
    // The robot's scans and odometry share its clock: odometry stamped ahead of what its
    // scans show would be kept as the newest and make every real one after it late news.
    let arrived = state.clock.at(Instant::now());
    if st
        .arrival
        .is_from_the_future(odom.stamp_ns, arrived, state.future_ns())
    {
        return Err("odometry stamped ahead of its robot's clock (from the future)");
    }
    // Kept in stamp order; a frame older than the newest is late news and is dropped. Seq 0
    // is a restarted agent: a new clock.
    if odom.seq == 0 {
        st.odom.clear();
    }
    if st.odom.back().is_none_or(|o| odom.stamp_ns >= o.stamp_ns) {
        if st.odom.len() == ODOM_HISTORY {
            st.odom.pop_front();
        }
        let now = Instant::now();
        lock_unpoisoned(&state.poses).update_stamped(
            &odom.robot,
            odom.pose,
            odom.v_mps,
            odom.omega_radps,
            odom.stamp_ns,
            now,
        );
        st.odom.push_back(odom);
    }
    Ok(())
}

/// An operator's goal for a robot, kept if newer than the one known (live robot or not).
pub(super) fn admit_goal(
    state: &PlannerState,
    robot: Option<&RobotId>,
    message: Message,
) -> Result<(), &'static str> {
    let Message::Goal(g) = message else {
        return Err("not this robot's goal");
    };
    if Some(&g.robot) != robot {
        return Err("not this robot's goal");
    }
    let now_ns = operator_goal::seq_at(SystemTime::now());
    let mut goals = lock_unpoisoned(&state.goals);
    match operator_goal::admit(
        goals.get(&g.robot),
        &g,
        now_ns,
        state.settings.max_goal_range_m,
    ) {
        GoalAdmission::Refused(why) => {
            tracing::info!(robot = %g.robot, target = ?g.target, seq = g.seq, why, "goal refused");
            return Err(why);
        }
        // The goal held, announced again by its agent: nothing changes.
        GoalAdmission::Older | GoalAdmission::Again(_) => {}
        GoalAdmission::New(kept) => {
            match g.target {
                Some(t) => tracing::info!(robot = %g.robot, x_m = t.x_m, y_m = t.y_m,
                    theta_rad = ?t.theta_rad, seq = g.seq, "goal set"),
                None => tracing::info!(robot = %g.robot, seq = g.seq, "goal cancelled"),
            }
            goals.insert(g.robot.clone(), kept);
            drop(goals);
            if let Some(slot) = state.slot(&g.robot) {
                lock_unpoisoned(&slot.state).at_goal = false;
            }
        }
    }
    Ok(())
}

/// A scan at the planner's door.
enum Door {
    Open,
    /// The queue ahead would take longer than `queue_wait_ms`: the scan gets in only in
    /// place of a robot served clearly more lately.
    Full,
    /// Held up so long on its way that the queue would take it past its budget: shed.
    Spent,
}

/// How a scan got past the door: queued (its robot last served at the ns given), or in
/// place of another robot, whose scan is shed.
enum Admitted {
    Queue(u64),
    InPlaceOf(Arc<RobotSlot>),
}

impl PlannerState {
    /// Counts a refused frame against its robot, or as unattributed when it names no live
    /// robot.
    fn reject(&self, robot: Option<&RobotId>, key: &str, why: &str) {
        let counted = robot
            .and_then(|r| self.slot(r))
            .map(|slot| lock_unpoisoned(&slot.state).counters.rejected += 1)
            .is_some();
        if !counted {
            self.rejected_unattributed.fetch_add(1, Ordering::Relaxed);
        }
        tracing::debug!(key, why, "frame rejected");
    }

    /// How far ahead of its robot's clock a frame may be stamped before it is refused as
    /// from the future, ns: [`MIN_FUTURE_NS`], or the scan budget when that is longer (in
    /// lockstep, an hour: simulated time outruns the planner's clock there).
    pub(super) fn future_ns(&self) -> u64 {
        MIN_FUTURE_NS.max(self.settings.scan_budget_ms.saturating_mul(1_000_000))
    }

    /// How long a scan may take from its stamp to a planning thread (`scan_budget_ms`).
    pub(super) fn budget(&self) -> Duration {
        Duration::from_millis(self.settings.scan_budget_ms)
    }

    /// What a scan queued now would wait before a planning thread takes it: the robots
    /// ahead of it, shared over the threads, at the smoothed time per scan.
    fn expected_wait(&self) -> Duration {
        let ahead = self.ready.ready_len() as u64;
        let per_scan_ns = self.work_ns.load(Ordering::Relaxed);
        Duration::from_nanos(
            ahead.saturating_mul(per_scan_ns) / self.planning_threads.max(1) as u64,
        )
    }

    /// How the door stands for a scan held up for `held` on its way: waiting through the
    /// queue would spend the rest of the scan's budget, or the queue ahead is longer than
    /// `queue_wait_ms`, or neither.
    fn door(&self, held: Duration) -> Door {
        let wait = self.expected_wait();
        if held + wait > self.budget() {
            Door::Spent
        } else if wait > Duration::from_millis(self.settings.queue_wait_ms) {
            Door::Full
        } else {
            Door::Open
        }
    }

    /// Folds one scan's wall time into [`PlannerState::work_ns`] (weight 1/16: a few dozen
    /// scans), the time per scan that [`PlannerState::door`] reckons with.
    pub(super) fn record_work(&self, took: Duration) {
        let took_ns = u64::try_from(took.as_nanos()).unwrap_or(u64::MAX);
        let old = self.work_ns.load(Ordering::Relaxed);
        let new = if old == 0 {
            took_ns
        } else {
            old - old / 16 + took_ns / 16
        };
        self.work_ns.store(new, Ordering::Relaxed);
    }
}
