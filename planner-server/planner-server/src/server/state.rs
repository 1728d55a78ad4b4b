//! The planner's whole state, one value shared by the Zenoh callbacks and the planning
//! threads: the robots it knows and what each keeps between scans, the ready queue, and the
//! fleet's goals, poses and live planners, each part behind its own lock or atomic.

use super::planning::{PlanObserver, RobotWork};
use super::settings::{ServerError, ServerSettings};
use crate::neighbours::FleetPoses;
use crate::operator_goal::HeldGoal;
use crate::ready::ReadyQueue;
use crate::transit::ArrivalDelay;
use fleet_glue::lock_unpoisoned;
use planner_core::safety::Neighbour;
use proto::clock::MonotonicClock;
use proto::keys::Keys;
use proto::msg::{FilterReport, Odom, Scan};
use proto::{PlannerId, Pose2, RobotId};
use std::collections::{BTreeSet, HashMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Everything a running planner knows, behind one `Arc`.
pub(super) struct PlannerState {
    /// The fleet's keys, under `settings.prefix`.
    pub(super) keys: Keys,
    /// The settings, resolved: `safety` holds the footprint's disc.
    pub(super) settings: ServerSettings,
    /// This planner's id (`settings.planner_id`).
    pub(super) planner_id: PlannerId,
    /// The robots whose liveliness token is up, whichever planner plans them.
    pub(super) robots: Mutex<HashMap<RobotId, Arc<RobotSlot>>>,
    /// Robots with a scan to plan.
    pub(super) ready: ReadyQueue<Arc<RobotSlot>>,
    /// How many planning threads take from `ready`: `settings.planning_threads`, or one
    /// per core this process may run on when that is 0.
    pub(super) planning_threads: usize,
    /// The planner's clock for arrival times, ns.
    pub(super) clock: MonotonicClock,
    /// A smoothed wall time of planning one scan (plan step, publishing), ns: with the
    /// queue's length, what a new scan would wait.
    pub(super) work_ns: AtomicU64,
    /// Operator goals by robot (cancels too), kept across the robot's comings and goings.
    pub(super) goals: Mutex<HashMap<RobotId, HeldGoal>>,
    /// Frames refused that could not be counted against a live robot.
    pub(super) rejected_unattributed: AtomicU64,
    /// The robots' newest poses, for each one's neighbours ([`PlannerState::neighbours`]).
    pub(super) poses: Mutex<FleetPoses>,
    /// The live planners of the fleet (their tokens), this one included.
    pub(super) planners: Mutex<BTreeSet<PlannerId>>,
    /// The session the planner serves on; the planning threads declare the robots'
    /// publishers on it.
    pub(super) session: zenoh::Session,
    /// Sees every plan before its command goes out, if anyone asked to.
    pub(super) observer: Option<Arc<dyn PlanObserver>>,
    /// Whether anyone subscribes to any robot's telemetry (the matching status of one
    /// publisher on every robot's telemetry key, kept by a listener): without a subscriber
    /// telemetry is neither built nor sent, and a robot's telemetry publisher is declared
    /// only once some is. One listener for the fleet rather than one per robot: each
    /// declaration a robot's planner made (key, publisher, listener) was matched against
    /// every resource, and a thousand robots joining at once cost the planner seconds.
    pub(super) telemetry_wanted: AtomicBool,
}

impl PlannerState {
    /// The state of a planner starting with resolved `settings`: no robots yet, and itself
    /// the only live planner it knows.
    pub(super) fn new(
        session: zenoh::Session,
        settings: ServerSettings,
        observer: Option<Arc<dyn PlanObserver>>,
    ) -> Result<Self, ServerError> {
        let keys = Keys::new(&settings.prefix).map_err(|e| ServerError::Setting {
            field: "prefix",
            reason: e.to_string(),
        })?;
        let planner_id =
            PlannerId::new(settings.planner_id.clone()).map_err(|e| ServerError::Setting {
                field: "planner_id",
                reason: e.to_string(),
            })?;
        let poses = FleetPoses::new(
            settings.safety.fleet_range_m,
            settings.safety.footprint_radius_m,
        );
        let planning_threads = match settings.planning_threads {
            0 => std::thread::available_parallelism().map_or(1, usize::from),
            n => n,
        };
        Ok(Self {
            keys,
            settings,
            planner_id: planner_id.clone(),
            robots: Mutex::new(HashMap::new()),
            ready: ReadyQueue::default(),
            planning_threads,
            clock: MonotonicClock::starting_now(),
            work_ns: AtomicU64::new(0),
            goals: Mutex::new(HashMap::new()),
            rejected_unattributed: AtomicU64::new(0),
            poses: Mutex::new(poses),
            planners: Mutex::new(BTreeSet::from([planner_id])),
            session,
            observer,
            telemetry_wanted: AtomicBool::new(true),
        })
    }

    /// The live robot `robot`, if its token is up.
    pub(super) fn slot(&self, robot: &RobotId) -> Option<Arc<RobotSlot>> {
        lock_unpoisoned(&self.robots).get(robot).cloned()
    }

    /// The other robots near `robot` (at `pose`) for its `scan`, which arrived at `arrived`:
    /// each at its pose of the scan's instant, aged from the pose's capture to that instant
    /// on the robots' clocks as the planner maps them (see [`crate::neighbours`]).
    pub(super) fn neighbours(
        &self,
        robot: &RobotId,
        pose: &Pose2,
        scan: &Scan,
        arrived: Instant,
    ) -> Vec<Neighbour> {
        lock_unpoisoned(&self.poses).near(robot, pose, arrived, scan.stamp_ns)
    }
}

/// One live robot: what the callbacks and the planning threads share about it, and what
/// only the thread planning it touches.
#[derive(Debug)]
pub(super) struct RobotSlot {
    pub(super) id: RobotId,
    /// What the callbacks (frames in) and the planning threads (plans out) share.
    pub(super) state: Mutex<RobotState>,
    /// What planning the robot keeps from scan to scan; taken by one planning thread at a
    /// time (the robot is queued at most once).
    pub(super) work: Mutex<Option<RobotWork>>,
    /// The robot's token went: a scan still queued is not planned.
    pub(super) gone: AtomicBool,
}

impl RobotSlot {
    /// A robot that just joined, with its plan-step times' ring allocated
    /// (`solve_window` times).
    pub(super) fn new(id: RobotId, solve_window: usize) -> Self {
        Self {
            id,
            state: Mutex::new(RobotState {
                solve_ns: SolveWindow::new(solve_window),
                ..RobotState::default()
            }),
            work: Mutex::new(None),
            gone: AtomicBool::new(false),
        }
    }
}

#[derive(Debug, Default)]
pub(super) struct RobotState {
    /// The ring of one: the newest scan, when it arrived, and how long it was held up on
    /// its way (see [`ArrivalDelay`]).
    pub(super) newest_scan: Option<(Scan, Instant, Duration)>,
    pub(super) arrival: ArrivalDelay,
    pub(super) last_scan_at: Option<Instant>,
    /// Recent odometry, oldest first: a scan is planned from the pose of its own instant.
    pub(super) odom: VecDeque<Odom>,
    pub(super) at_goal: bool,
    /// The last plan gave up on the goal (status `stuck`), and the recoveries started.
    pub(super) stuck: bool,
    pub(super) recoveries: u64,
    /// Plan steps on a nominal command (filter mode), those the filter changed, and the
    /// newest one's nominal and command.
    pub(super) filtered: u64,
    pub(super) filter_changed: u64,
    pub(super) last_filter: Option<FilterReport>,
    pub(super) last_sensor_fault: Option<String>,
    pub(super) solve_ns: SolveWindow,
    pub(super) counters: Counters,
    /// In the planners' queue (at most once).
    pub(super) queued: bool,
    /// When a planning thread last took the robot's scan to plan it (whether a command
    /// came of it or not: a robot without a goal needs none), on [`PlannerState::clock`],
    /// ns (0: never).
    pub(super) served_ns: u64,
}

/// A robot's frames and plans as counted for its status.
#[derive(Debug, Default)]
pub(super) struct Counters {
    pub(super) scans_received: u64,
    pub(super) commands_sent: u64,
    pub(super) scans_skipped: u64,
    pub(super) scans_shed: u64,
    pub(super) deadline_misses: u64,
    pub(super) fallbacks: u64,
    pub(super) qp_infeasible: u64,
    pub(super) sensor_faults: u64,
    pub(super) rejected: u64,
}

/// A robot's newest plan-step times, ns, for its status: a ring allocated and written whole
/// when the robot joins, so that the planner's memory does not creep up for minutes as the
/// rings fill (8 KB a robot at the default 1000).
#[derive(Debug, Default)]
pub(super) struct SolveWindow {
    ns: Box<[u64]>,
    /// Where the next time goes.
    next: usize,
    len: usize,
}

impl SolveWindow {
    fn new(capacity: usize) -> Self {
        Self {
            ns: vec![u64::MAX; capacity].into_boxed_slice(),
            next: 0,
            len: 0,
        }
    }

    /// Keeps `ns`, in place of the oldest once the ring is full.
    pub(super) fn push(&mut self, ns: u64) {
        if self.ns.is_empty() {
            return;
        }
        self.ns[self.next] = ns;
        self.next = (self.next + 1) % self.ns.len();
        self.len = (self.len + 1).min(self.ns.len());
    }

    /// The times kept, smallest first. Until the ring is full they are its first `len`.
    pub(super) fn sorted(&self) -> Vec<u64> {
        let mut out = self.ns[..self.len].to_vec();
        out.sort_unstable();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_solve_window_keeps_the_newest_times() {
        let mut w = SolveWindow::new(3);
        assert!(w.sorted().is_empty());
        w.push(30);
        w.push(10);
        assert_eq!(w.sorted(), [10, 30]);
        w.push(20);
        w.push(5);
        // 30 was the oldest.
        assert_eq!(w.sorted(), [5, 10, 20]);
        let mut none = SolveWindow::default();
        none.push(1);
        assert!(none.sorted().is_empty());
    }
}
