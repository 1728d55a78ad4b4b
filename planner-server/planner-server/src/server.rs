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
//! The plan step itself is [`RobotPlanner`], shared with the in-process simulator.

use crate::neighbours::FleetPoses;
use crate::ready::ReadyQueue;
use crate::transit::ArrivalDelay;
use fleet_glue::flags::{declare_error, declared_key, TransportError};
use fleet_glue::lock_unpoisoned;
pub use fleet_glue::status::query_status;
use planner_core::footprint::FootprintSpec;
use planner_core::perception::PerceptionSettings;
use planner_core::planner::{wire_status, PlanError, PlanStep, RobotPlanner};
use planner_core::safety::{SafetySettings, StepStatus};
use proto::clock::MonotonicClock;
use proto::keys::Keys;
use proto::msg::{self, Command, Message, Odom, RobotStatus, Scan, Status, Telemetry};
use proto::stats::quantile_sorted;
use proto::{PlannerId, Pose2, RobotId};
use serde::{de, Deserialize, Deserializer};
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::future::Future;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use zenoh::sample::SampleKind;

/// Settings of `planner-server serve` (`planner.toml`); every field has a default. `sim`,
/// `eval`, `demo` and `bench` read the same file (`--settings`) for its perception, safety
/// and footprint.
#[derive(Clone, Debug, PartialEq, Deserialize)]
// The derived reading is wrapped by the `Deserialize` impl below, which checks `footprint`
// against the `[safety]` footprint keys.
#[serde(remote = "Self", default, deny_unknown_fields)]
pub struct ServerSettings {
    /// Key prefix of the fleet. Default `fleet`.
    pub prefix: String,
    /// This planner's id: its status key is `<prefix>/planner/<id>/status`. Default `main`.
    pub planner_id: String,
    /// A command's deadline after the stamp of the scan it answers, ms, on the robot's
    /// clock. Default 150: the LiDAR period (200 ms at 5 Hz) less a margin, so that a
    /// robot never drives on an answer to a scan older than its newest.
    pub deadline_ms: u64,
    /// A scan that waited longer than this for a planning thread is shed when a thread gets
    /// to it, ms. Default 100.
    pub scan_budget_ms: u64,
    /// A scan is shed at the door when the queue ahead of it would take longer than this to
    /// plan, ms: past capacity, answered scans wait at most about this long, and the others
    /// cost only their reception. At most `scan_budget_ms`. Default 20.
    pub queue_wait_ms: u64,
    /// How long a scan waits for the odometry of its own instant when it overtook it on
    /// the way, ms; then the newest pose is used. Default 20.
    pub odom_wait_ms: u64,
    /// Past capacity: a robot of this planner's whose scans have gone this long unplanned,
    /// and whose scan finds the queue full, takes the place of the queued robot served most
    /// recently (if that one was served more than 50 ms later), so that the answers go to
    /// the robots about to stop rather than to those whose scans happen to land while the
    /// door is open, ms. Default 150: half the agent's default hold, so that the answer can
    /// come before the robot stops. 0: a robot served clearly longer ago always may.
    pub rescue_after_ms: u64,
    /// Publish telemetry (models, h values, solve time) for every plan. Default true.
    pub telemetry: bool,
    /// Plan steps kept per robot for the status figures, at most [`MAX_SOLVE_WINDOW`].
    /// Default 1000.
    pub solve_window: usize,
    /// Threads that plan, each taking the next robot with a scan. Default 0: one per core
    /// this process may run on.
    pub planning_threads: usize,
    /// The robot's size: `"burger"`, `"waffle"`, `"waffle-pi"`, a disc `{ radius_m, offset_m }`
    /// or `{ polygon = [[x, y], ...] }` ([`FootprintSpec`]). Its disc replaces
    /// `safety.footprint_offset_m` and `footprint_radius_m` when the settings are resolved
    /// ([`ServerSettings::resolve`], which [`serve`] calls). Default `None`: not named, the
    /// Burger (`safety`'s own defaults). A file that writes those `[safety]` keys names a disc
    /// with them, and `footprint` is that disc; a file may not write both. A named footprint
    /// also wins over a simulated world's robot (`planner_server::sim::safety_for`).
    pub footprint: Option<FootprintSpec>,
    pub perception: PerceptionSettings,
    pub safety: SafetySettings,
}

/// The `[safety]` keys that give the footprint's disc directly.
const SAFETY_FOOTPRINT_KEYS: [&str; 2] = ["footprint_offset_m", "footprint_radius_m"];

impl<'de> Deserialize<'de> for ServerSettings {
    /// The derived reading, with one rule across the tables: `footprint` and `[safety]`'s
    /// `footprint_offset_m` / `footprint_radius_m` both say how big the robot is, so a file
    /// sets one or the other, and the `[safety]` keys alone name that disc as `footprint`.
    /// Read through a table first, to see which keys the file wrote; toml's messages then
    /// name the key's path (`in safety.cruise_speed_mps`) rather than its line.
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let table = toml::Table::deserialize(deserializer)?;
        let in_safety: Vec<&str> = match table.get("safety") {
            Some(toml::Value::Table(safety)) => SAFETY_FOOTPRINT_KEYS
                .into_iter()
                .filter(|k| safety.contains_key(*k))
                .collect(),
            _ => Vec::new(),
        };
        let named = table.contains_key("footprint");
        let mut settings = ServerSettings::deserialize(toml::Value::Table(table))
            .map_err(|e| de::Error::custom(e.to_string().trim_end()))?;
        if in_safety.is_empty() {
            return Ok(settings);
        }
        let keys = in_safety.join("` and `");
        if named {
            return Err(de::Error::custom(format!(
                "`footprint` and `[safety] {keys}` both set the robot's footprint: keep \
                 `footprint` (a model, a disc or a polygon, whose disc becomes the [safety] \
                 values) or the [safety] keys, not both"
            )));
        }
        let disc = FootprintSpec::Disc {
            offset_m: settings.safety.footprint_offset_m,
            radius_m: settings.safety.footprint_radius_m,
        };
        disc.validate()
            .map_err(|e| de::Error::custom(format!("`[safety] {keys}`: {e}")))?;
        settings.footprint = Some(disc);
        Ok(settings)
    }
}

impl Default for ServerSettings {
    fn default() -> Self {
        Self {
            prefix: "fleet".into(),
            planner_id: "main".into(),
            deadline_ms: 150,
            scan_budget_ms: 100,
            queue_wait_ms: 20,
            odom_wait_ms: 20,
            rescue_after_ms: 150,
            telemetry: true,
            solve_window: 1000,
            planning_threads: 0,
            footprint: None,
            perception: PerceptionSettings::default(),
            safety: SafetySettings::default(),
        }
    }
}

/// A refused server setting or a failure of the service.
#[derive(Debug, thiserror::Error)]
pub enum ServerError {
    #[error("planner setting `{field}`: {reason}")]
    Setting { field: &'static str, reason: String },
    #[error(transparent)]
    Transport(#[from] TransportError),
}

impl ServerSettings {
    pub fn validate(&self) -> Result<(), ServerError> {
        let bad = |field: &'static str, reason: String| ServerError::Setting { field, reason };
        Keys::new(&self.prefix).map_err(|e| bad("prefix", e.to_string()))?;
        PlannerId::new(self.planner_id.clone()).map_err(|e| bad("planner_id", e.to_string()))?;
        if self.deadline_ms == 0 {
            return Err(bad("deadline_ms", "must be positive".into()));
        }
        if self.scan_budget_ms == 0 {
            return Err(bad("scan_budget_ms", "must be positive".into()));
        }
        if self.queue_wait_ms == 0 || self.queue_wait_ms > self.scan_budget_ms {
            return Err(bad(
                "queue_wait_ms",
                format!(
                    "{} ms: must be positive and at most scan_budget_ms ({} ms)",
                    self.queue_wait_ms, self.scan_budget_ms
                ),
            ));
        }
        if self.solve_window == 0 || self.solve_window > MAX_SOLVE_WINDOW {
            return Err(bad(
                "solve_window",
                format!(
                    "{}: must be from 1 to {MAX_SOLVE_WINDOW} (each robot's window is allocated when it joins)",
                    self.solve_window
                ),
            ));
        }
        if let Some(footprint) = &self.footprint {
            footprint
                .validate()
                .map_err(|e| bad("footprint", e.to_string()))?;
        }
        // The planner's own check, the one every plan loop's planner passes.
        match RobotPlanner::new(self.perception, self.resolved_safety()) {
            Ok(_) => Ok(()),
            Err(PlanError::Perception(e)) => Err(bad("perception", e.to_string())),
            Err(PlanError::Safety(e)) => Err(bad("safety", e.to_string())),
        }
    }

    /// `safety` with the footprint's disc in `footprint_offset_m` and `footprint_radius_m`
    /// when one is named, else `safety` as it is.
    pub fn resolved_safety(&self) -> SafetySettings {
        match &self.footprint {
            Some(footprint) => footprint.applied_to(self.safety),
            None => self.safety,
        }
    }

    /// Validates the settings and writes the footprint's disc into `safety`: what the
    /// planners then plan with. `footprint` stays, so that a simulation knows it was named.
    pub fn resolve(&mut self) -> Result<(), ServerError> {
        self.validate()?;
        self.safety = self.resolved_safety();
        Ok(())
    }
}

/// Sees every plan before its command goes out: the simulator records runs through it.
pub trait PlanObserver: Send + Sync {
    fn on_plan(&self, robot: &RobotId, scan: &Scan, pose: &Pose2, step: &PlanStep);
}

#[derive(Debug, Default)]
struct Counters {
    scans_received: u64,
    commands_sent: u64,
    scans_skipped: u64,
    scans_shed: u64,
    deadline_misses: u64,
    fallbacks: u64,
    qp_infeasible: u64,
    sensor_faults: u64,
    rejected: u64,
}

#[derive(Debug, Default)]
struct RobotState {
    /// The ring of one: the newest scan, when it arrived, and how long it was held up on
    /// its way (see [`ArrivalDelay`]).
    newest_scan: Option<(Scan, Instant, Duration)>,
    arrival: ArrivalDelay,
    last_scan_at: Option<Instant>,
    /// Recent odometry, oldest first: a scan is planned from the pose of its own instant.
    odom: VecDeque<Odom>,
    at_goal: bool,
    /// The last plan gave up on the goal (status `stuck`), and the recoveries started.
    stuck: bool,
    recoveries: u64,
    last_sensor_fault: Option<String>,
    solve_ns: SolveWindow,
    counters: Counters,
    /// In the planners' queue (at most once).
    queued: bool,
    /// When a planning thread last took the robot's scan to plan it (whether a command
    /// came of it or not: a robot without a goal needs none), on [`Shared::clock`], ns (0:
    /// never).
    served_ns: u64,
}

/// The largest `solve_window`: 800 KB a robot.
pub const MAX_SOLVE_WINDOW: usize = 100_000;

/// A robot's newest plan-step times, ns, for its status: a ring allocated and written whole
/// when the robot joins, so that the planner's memory does not creep up for minutes as the
/// rings fill (8 KB a robot at the default 1000).
#[derive(Debug, Default)]
struct SolveWindow {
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
    fn push(&mut self, ns: u64) {
        if self.ns.is_empty() {
            return;
        }
        self.ns[self.next] = ns;
        self.next = (self.next + 1) % self.ns.len();
        self.len = (self.len + 1).min(self.ns.len());
    }

    /// The times kept, smallest first. Until the ring is full they are its first `len`.
    fn sorted(&self) -> Vec<u64> {
        let mut out = self.ns[..self.len].to_vec();
        out.sort_unstable();
        out
    }
}

#[derive(Debug)]
struct RobotSlot {
    id: RobotId,
    state: Mutex<RobotState>,
    /// What planning the robot keeps from scan to scan; taken by one planning thread at a
    /// time (the robot is queued at most once).
    work: Mutex<Option<RobotWork>>,
    /// The robot's token went: a scan still queued is not planned.
    gone: std::sync::atomic::AtomicBool,
}

/// A robot's planner (its solver and workspaces), handover state and publishers.
#[derive(Debug)]
struct RobotWork {
    planner: RobotPlanner,
    /// The seq of the goal the planner was last given: a goal sent again, even to the same
    /// point, is a new goal (it is how an operator sends a `stuck` robot on again).
    goal_seq: u64,
    handover: Handover,
    cmd_out: zenoh::pubsub::Publisher<'static>,
    /// Declared at the first telemetry the robot's plans send.
    telemetry_out: Option<zenoh::pubsub::Publisher<'static>>,
}

struct Shared {
    keys: Keys,
    settings: ServerSettings,
    planner_id: PlannerId,
    robots: Mutex<HashMap<RobotId, Arc<RobotSlot>>>,
    /// Robots with a scan to plan.
    ready: ReadyQueue<Arc<RobotSlot>>,
    /// Planning threads.
    threads: usize,
    /// The planner's clock for arrival times, ns.
    clock: MonotonicClock,
    /// A smoothed wall time of planning one scan (plan step, publishing), ns: with the
    /// queue's length, what a new scan would wait.
    work_ns: AtomicU64,
    /// Operator goals by robot, kept across the robot's comings and goings: `(seq, xy)`.
    goals: Mutex<HashMap<RobotId, (u64, [f64; 2])>>,
    rejected_unattributed: AtomicU64,
    /// The robots' newest poses, for each one's neighbours.
    poses: Mutex<FleetPoses>,
    /// The live planners of the fleet (their tokens), this one included.
    planners: Mutex<BTreeSet<PlannerId>>,
    session: zenoh::Session,
    observer: Option<Arc<dyn PlanObserver>>,
    /// Whether anyone subscribes to any robot's telemetry (the matching status of one
    /// publisher on every robot's telemetry key, kept by a listener): without a subscriber
    /// telemetry is neither built nor sent, and a robot's telemetry publisher is declared
    /// only once some is. One listener for the fleet rather than one per robot: each
    /// declaration a robot's planner made (key, publisher, listener) was matched against
    /// every resource, and a thousand robots joining at once cost the planner seconds.
    telemetry_wanted: std::sync::atomic::AtomicBool,
}

impl Shared {
    /// Whether this planner plans `robot`: the one the live planners' rendezvous gives it to.
    fn owns(&self, robot: &RobotId) -> bool {
        proto::share::owner(lock_unpoisoned(&self.planners).iter(), robot) == Some(&self.planner_id)
    }

    fn slot(&self, robot: &RobotId) -> Option<Arc<RobotSlot>> {
        lock_unpoisoned(&self.robots).get(robot).cloned()
    }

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

/// Serves the fleet on `session` until `shutdown` resolves. Robots are planned on threads
/// of its own ([`ServerSettings::planning_threads`]).
pub async fn serve(
    session: zenoh::Session,
    mut settings: ServerSettings,
    observer: Option<Arc<dyn PlanObserver>>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), ServerError> {
    settings.resolve()?;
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
    let threads = match settings.planning_threads {
        0 => std::thread::available_parallelism().map_or(1, usize::from),
        n => n,
    };
    let shared = Arc::new(Shared {
        keys: keys.clone(),
        settings,
        planner_id: planner_id.clone(),
        robots: Mutex::new(HashMap::new()),
        ready: ReadyQueue::default(),
        threads,
        clock: MonotonicClock::starting_now(),
        work_ns: AtomicU64::new(0),
        goals: Mutex::new(HashMap::new()),
        rejected_unattributed: AtomicU64::new(0),
        poses: Mutex::new(poses),
        planners: Mutex::new(BTreeSet::from([planner_id.clone()])),
        session: session.clone(),
        observer,
        telemetry_wanted: std::sync::atomic::AtomicBool::new(true),
    });
    // Never put on: only its matching status is read. The listener first, then the status,
    // so that a change in between is not missed; without a listener telemetry always goes.
    let telemetry_key = keys.all("telemetry");
    let telemetry_watch = session
        .declare_publisher(telemetry_key.clone())
        .await
        .map_err(declare_error("publisher", &telemetry_key))?;
    let s = shared.clone();
    match telemetry_watch
        .matching_listener()
        .callback(move |m| s.telemetry_wanted.store(m.matching(), Ordering::Relaxed))
        .background()
        .await
    {
        Ok(()) => {
            if let Ok(status) = telemetry_watch.matching_status().await {
                shared
                    .telemetry_wanted
                    .store(status.matching(), Ordering::Relaxed);
            }
        }
        Err(e) => tracing::debug!(error = %e, "no telemetry matching listener"),
    }
    // However serve ends (shutdown, error, or its task aborted), the planning threads end
    // too.
    let mut planning = PlanningThreads(shared.clone(), Vec::new());
    for n in 0..threads {
        let s = shared.clone();
        let thread = std::thread::Builder::new()
            .name(format!("planner-{n}"))
            .spawn(move || plan_thread(&s))
            .map_err(|e| ServerError::Setting {
                field: "planning_threads",
                reason: format!("cannot start a planning thread: {e}"),
            })?;
        planning.1.push(thread);
    }

    // The other planners: each robot is planned by one of the live ones.
    let planners_key = keys.all_planners_alive();
    let s = shared.clone();
    let _planners = session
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
        .map_err(declare_error("liveliness subscriber", &planners_key))?;

    let alive_key = keys.all("alive");
    let s = shared.clone();
    let _alive = session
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
        .map_err(declare_error("liveliness subscriber", &alive_key))?;

    let _scans = subscribe_fleet(
        &session,
        &shared,
        "scan",
        |s, robot, message| match message {
            Message::Scan(scan) if Some(&scan.robot) == robot => {
                let slot = s
                    .slot(&scan.robot)
                    .ok_or("scan from a robot without a live token")?;
                let now = Instant::now();
                let admitted = {
                    let mut st = lock_unpoisoned(&slot.state);
                    st.counters.scans_received += 1;
                    st.last_scan_at = Some(now);
                    let held = Duration::from_nanos(st.arrival.observe(
                        scan.epoch,
                        scan.stamp_ns,
                        s.clock.at(now),
                    ));
                    let served_ns = st.served_ns;
                    if st.queued {
                        // Its older scan is still waiting: this one takes its place.
                        st.counters.scans_skipped +=
                            u64::from(st.newest_scan.replace((scan, now, held)).is_some());
                        None
                    } else {
                        let admitted = match s.door(held) {
                            Door::Open => Some(Admitted::Queue(served_ns)),
                            // The queue is full: in place of a robot served more lately.
                            // Only for a robot this planner plans: another planner's
                            // robot, never served here, would always win, and its scan
                            // is then left unplanned.
                            Door::Full if s.owns(&slot.id) => s
                                .ready
                                .rescue(
                                    slot.clone(),
                                    served_ns,
                                    s.clock.at(now),
                                    s.settings.rescue_after_ms.saturating_mul(1_000_000),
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
                    Some(Admitted::Queue(served_ns)) => s.ready.push(slot, served_ns),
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
            _ => Err("not this robot's scan"),
        },
    )
    .await?;

    let _odom = subscribe_fleet(
        &session,
        &shared,
        "odom",
        |s, robot, message| match message {
            Message::Odom(odom) if Some(&odom.robot) == robot => {
                let slot = s
                    .slot(&odom.robot)
                    .ok_or("odometry from a robot without a live token")?;
                let mut st = lock_unpoisoned(&slot.state);
                // Kept in stamp order; a frame older than the newest is late news and is
                // dropped. Seq 0 is a restarted agent: a new clock.
                if odom.seq == 0 {
                    st.odom.clear();
                }
                if st.odom.back().is_none_or(|o| odom.stamp_ns >= o.stamp_ns) {
                    if st.odom.len() == ODOM_HISTORY {
                        st.odom.pop_front();
                    }
                    let now = Instant::now();
                    lock_unpoisoned(&s.poses).update(
                        &odom.robot,
                        odom.pose,
                        odom.v_mps,
                        odom.omega_radps,
                        now,
                    );
                    st.odom.push_back(odom);
                }
                Ok(())
            }
            _ => Err("not this robot's odometry"),
        },
    )
    .await?;

    let _goals = subscribe_fleet(&session, &shared, "goal", |s, robot, message| match message {
        Message::Goal(g) if Some(&g.robot) == robot => {
            let mut goals = lock_unpoisoned(&s.goals);
            let newer = goals.get(&g.robot).is_none_or(|(seq, _)| g.seq > *seq);
            if newer {
                tracing::info!(robot = %g.robot, x_m = g.x_m, y_m = g.y_m, seq = g.seq, "goal set");
                goals.insert(g.robot.clone(), (g.seq, [g.x_m, g.y_m]));
                drop(goals);
                if let Some(slot) = s.slot(&g.robot) {
                    lock_unpoisoned(&slot.state).at_goal = false;
                }
            }
            Ok(())
        }
        _ => Err("not this robot's goal"),
    })
    .await?;

    let status_key = keys.status(&planner_id);
    let s = shared.clone();
    let reply_key = status_key.clone();
    let _status = session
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
        .map_err(declare_error("queryable", &status_key))?;

    // A planner joining a running fleet takes the robots' goals from the planners already
    // there (their status), so that it can plan the robots it is given at once instead of
    // waiting for their next announcement. In the background: alone, it would wait for
    // nobody.
    let (s, q) = (shared.clone(), session.clone());
    let seed_goals = tokio::spawn(async move {
        let start = Instant::now();
        let mut statuses = Vec::new();
        // Its own queryable answers too, and first: wait for another's.
        while statuses.is_empty() && start.elapsed() < JOIN_GOALS_WAIT {
            let Ok(mut answers) = query_status(&q, &s.keys, JOIN_GOALS_ROUND).await else {
                return;
            };
            answers.retain(|st| st.planner != s.planner_id);
            statuses = answers;
        }
        let mut goals = lock_unpoisoned(&s.goals);
        for r in statuses.iter().flat_map(|st| &st.robots) {
            if let Some(xy) = r.goal {
                let newer = goals.get(&r.robot).is_none_or(|(seq, _)| r.goal_seq > *seq);
                if newer {
                    goals.insert(r.robot.clone(), (r.goal_seq, xy));
                }
            }
        }
        tracing::debug!(known = goals.len(), "goals taken from the other planners");
    });

    // Declared last, once the planner can answer: agents that follow this planner let go of
    // it as soon as the token goes, instead of waiting out their hold; the other planners
    // hand it its robots when it appears.
    let planner_alive_key = keys.planner_alive(&planner_id);
    let _planner_alive = session
        .liveliness()
        .declare_token(planner_alive_key.clone())
        .await
        .map_err(declare_error("liveliness token", &planner_alive_key))?;

    tracing::info!(prefix = %keys.prefix(), planner = %planner_id, model = %shared.settings.perception.model,
        deadline_ms = shared.settings.deadline_ms, "planner serving");
    shutdown.await;
    seed_goals.abort();
    tracing::info!("planner stopped");
    Ok(())
}

/// Declares a subscriber on every robot's `leaf` key. Each sample is decoded and handed to
/// `accept` with the robot its key names (`None` if it names none); a frame that does not
/// decode, or that `accept` refuses (it says why), is counted against that robot, or as
/// unattributed when the robot is not live.
async fn subscribe_fleet<F>(
    session: &zenoh::Session,
    shared: &Arc<Shared>,
    leaf: &'static str,
    accept: F,
) -> Result<zenoh::pubsub::Subscriber<()>, TransportError>
where
    F: Fn(&Shared, Option<&RobotId>, Message) -> Result<(), &'static str> + Send + Sync + 'static,
{
    let key_expr = shared.keys.all(leaf);
    let s = shared.clone();
    session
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

/// The planning threads, stopped and joined when dropped (each finishes the scan in hand).
struct PlanningThreads(Arc<Shared>, Vec<std::thread::JoinHandle<()>>);

impl Drop for PlanningThreads {
    fn drop(&mut self) {
        self.0.ready.close();
        for t in self.1.drain(..) {
            if t.join().is_err() {
                tracing::error!("a planning thread panicked");
            }
        }
        lock_unpoisoned(&self.0.robots).clear();
    }
}

fn join(shared: &Arc<Shared>, robot: RobotId) {
    let mut robots = lock_unpoisoned(&shared.robots);
    if robots.contains_key(&robot) {
        return;
    }
    tracing::info!(%robot, "robot joined");
    let slot = Arc::new(RobotSlot {
        id: robot.clone(),
        state: Mutex::new(RobotState {
            solve_ns: SolveWindow::new(shared.settings.solve_window),
            ..RobotState::default()
        }),
        work: Mutex::new(None),
        gone: std::sync::atomic::AtomicBool::new(false),
    });
    robots.insert(robot, slot);
}

fn leave(shared: &Shared, robot: &RobotId) {
    if let Some(slot) = lock_unpoisoned(&shared.robots).remove(robot) {
        slot.gone.store(true, Ordering::Relaxed);
        lock_unpoisoned(&shared.poses).remove(robot);
        tracing::info!(%robot, "robot left");
    }
}

/// Odometry frames kept per robot: 0.4 s at 20 Hz, more than a scan ever waits.
const ODOM_HISTORY: usize = 8;

/// The odometry of a scan taken at `stamp_ns`: the newest at or before it (the pose the
/// points were measured from), else the oldest kept.
fn pose_at(history: &VecDeque<Odom>, stamp_ns: u64) -> Option<&Odom> {
    history
        .iter()
        .rev()
        .find(|o| o.stamp_ns <= stamp_ns)
        .or_else(|| history.front())
}

/// How long a starting planner asks the others for the robots' goals, and each round.
const JOIN_GOALS_WAIT: Duration = Duration::from_secs(1);
const JOIN_GOALS_ROUND: Duration = Duration::from_millis(250);

/// How many of a robot's scans a planner that no longer owns it spends on trying to send
/// its last (`release`) command, which needs a pose, a goal and a scan on time.
const RELEASE_ATTEMPTS: u32 = 5;

/// Whether a planner commands one robot, and owes it a last command. When the robot passes
/// to another planner, the one that was commanding it sends one more command marked
/// `release`, so that the robot's agent takes the next planner's at once instead of waiting
/// out its hold; that command is owed until one is actually sent (a scan without a pose or
/// goal, or too late, sends nothing), for at most [`RELEASE_ATTEMPTS`] scans.
#[derive(Debug, Default)]
struct Handover {
    commanding: bool,
    release_attempts_left: u32,
}

impl Handover {
    /// For a new scan of the robot, whether this planner `owns` it now: `None` to leave the
    /// scan, `Some(release)` to plan it, with `release` set on the command.
    fn on_scan(&mut self, owns: bool) -> Option<bool> {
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
    fn released(&mut self) {
        self.commanding = false;
    }
}

/// A robot's planner, handover state and publishers (on declared keys). Commands go at the
/// highest data priority, not express: on an idle link a command still leaves at once, and
/// under load zenoh batches the commands of many robots into one write (for 1000 robots
/// this took the planner from 68-86% to 96-98% of the scans answered; the lateness it adds
/// is bounded by the batching time limit, 1 ms by default). Under congestion a command
/// waits at most the session's wait_before_drop (`BUSY_LINK_DEFAULTS` without --config) and
/// is then dropped, never queued into staleness.
fn robot_work(shared: &Shared, robot: &RobotId) -> Result<RobotWork, String> {
    let settings = &shared.settings;
    // The settings were validated when the server started.
    let planner = RobotPlanner::new(settings.perception, settings.safety)
        .map_err(|e| format!("planner settings refused: {e}"))?;
    let cmd_out =
        declare_publisher(shared, shared.keys.cmd(robot), true).map_err(|e| e.to_string())?;
    Ok(RobotWork {
        planner,
        goal_seq: 0,
        handover: Handover::default(),
        cmd_out,
        telemetry_out: None,
    })
}

/// A publisher on `key`, declared (see [`declared_key`]); `command`s at the highest data
/// priority.
fn declare_publisher(
    shared: &Shared,
    key: String,
    command: bool,
) -> Result<zenoh::pubsub::Publisher<'static>, TransportError> {
    let session = &shared.session;
    let declared = declared_key(session, &key)?;
    let publisher = session.declare_publisher(declared);
    let publisher = if command {
        publisher.priority(zenoh::qos::Priority::RealTime)
    } else {
        publisher
    };
    zenoh::Wait::wait(publisher).map_err(declare_error("publisher", &key))
}

impl Shared {
    fn budget(&self) -> Duration {
        Duration::from_millis(self.settings.scan_budget_ms)
    }

    /// What a scan queued now would wait before a planning thread takes it: the robots
    /// ahead of it, shared over the threads, at the smoothed time per scan.
    fn expected_wait(&self) -> Duration {
        let ahead = self.ready.ready_len() as u64;
        let per_scan_ns = self.work_ns.load(Ordering::Relaxed);
        Duration::from_nanos(ahead.saturating_mul(per_scan_ns) / self.threads.max(1) as u64)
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

    /// Folds one scan's wall time into [`Shared::work_ns`] (weight 1/16: a few dozen scans).
    fn record_work(&self, took: Duration) {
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

/// A planning thread: takes the next robot with a scan, plans it, until the queue closes.
fn plan_thread(shared: &Shared) {
    let clock = MonotonicClock::default();
    while let Some(slot) = shared.ready.pop() {
        if slot.gone.load(Ordering::Relaxed) {
            continue;
        }
        let (planned, took) = {
            let mut work = lock_unpoisoned(&slot.work);
            if work.is_none() {
                match robot_work(shared, &slot.id) {
                    Ok(w) => *work = Some(w),
                    Err(e) => {
                        tracing::error!(robot = %slot.id, error = %e, "cannot plan the robot")
                    }
                }
            }
            match work.as_mut() {
                // Timed from here: a robot's first scan also sets up its planner and
                // publishers, which is not what each scan in the queue will cost.
                Some(work) => {
                    let started = Instant::now();
                    let planned = plan_scan(shared, &slot, work, &clock);
                    (planned, started.elapsed())
                }
                None => {
                    lock_unpoisoned(&slot.state).queued = false;
                    continue;
                }
            }
        };
        match planned {
            Planned::Done => shared.record_work(took),
            Planned::WaitOdometry => shared.ready.defer(slot, Instant::now() + ODOM_RETRY),
        }
    }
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

/// How often a scan that overtook its odometry looks again.
const ODOM_RETRY: Duration = Duration::from_millis(1);

enum Planned {
    Done,
    /// The scan is newer than every pose and may wait a little more for its own: queue the
    /// robot again shortly (its scan is kept).
    WaitOdometry,
}

/// Plans the robot's newest scan and publishes the command: the work of one queue entry.
fn plan_scan(
    shared: &Shared,
    slot: &RobotSlot,
    work: &mut RobotWork,
    clock: &MonotonicClock,
) -> Planned {
    let settings = &shared.settings;
    let deadline_ns = settings.deadline_ms * 1_000_000;
    let (scan, arrived, held, odom) = {
        let mut st = lock_unpoisoned(&slot.state);
        let Some((scan, arrived, held)) = st.newest_scan.take() else {
            st.queued = false;
            return Planned::Done;
        };
        if held + arrived.elapsed() > shared.budget() {
            st.counters.scans_shed += 1;
            st.queued = false;
            return Planned::Done;
        }
        // Frames on different keys may arrive out of order: a scan newer than every pose
        // waits up to odom_wait_ms for its own, then takes the newest.
        let caught_up = st.odom.back().is_some_and(|o| o.stamp_ns >= scan.stamp_ns);
        if !caught_up && arrived.elapsed() < Duration::from_millis(settings.odom_wait_ms) {
            st.newest_scan = Some((scan, arrived, held));
            return Planned::WaitOdometry;
        }
        st.queued = false;
        // Served now, whatever comes of it: a robot without a goal, which is sent nothing,
        // must not take others' places at a full door for ever.
        st.served_ns = shared.clock.at(Instant::now()).max(1);
        let odom = pose_at(&st.odom, scan.stamp_ns).cloned();
        (scan, arrived, held, odom)
    };
    let Some(release) = work.handover.on_scan(shared.owns(&slot.id)) else {
        return Planned::Done;
    };
    if release {
        tracing::info!(robot = %slot.id, "handing the robot over to another planner");
    }
    let goal = lock_unpoisoned(&shared.goals).get(&slot.id).copied();
    // Without a pose or a goal there is nothing to command: the robot's own watchdog keeps
    // it stopped.
    let (Some(odom), Some((goal_seq, goal))) = (odom, goal) else {
        return Planned::Done;
    };
    if goal_seq != work.goal_seq {
        work.goal_seq = goal_seq;
        work.planner.new_goal();
    }
    let neighbours = lock_unpoisoned(&shared.poses).near(&slot.id, &odom.pose, arrived);
    let planner = &mut work.planner;
    // A revolution its own driver does not trust is not planned on: a stop, as for a scan
    // the planner itself cannot trust.
    let step = match &scan.lidar_fault {
        Some(reason) => planner.refuse(format!("the robot's driver: {reason}"), clock),
        None => planner.plan(
            &scan.scan,
            &odom.pose,
            goal,
            &neighbours,
            scan.stamp_ns,
            clock,
        ),
    };
    if let Some(observer) = &shared.observer {
        observer.on_plan(&slot.id, &scan, &odom.pose, &step);
    }
    let waited_ns = u64::try_from((held + arrived.elapsed()).as_nanos()).unwrap_or(u64::MAX);
    let cmd = Command {
        robot: slot.id.clone(),
        planner: shared.planner_id.clone(),
        epoch: scan.epoch,
        scan_seq: scan.seq,
        scan_stamp_ns: scan.stamp_ns,
        deadline_ns: scan.stamp_ns.saturating_add(deadline_ns),
        v_mps: step.command.v_mps,
        omega_radps: step.command.omega_radps,
        release,
    };
    // The robot's clock has run at least `waited` since the stamp (the time held up on the
    // way and the time here): past the deadline, the command can only be refused, so it is
    // not sent.
    let late = waited_ns > deadline_ns;
    let mut sent = false;
    if !late {
        if let Ok(bytes) = msg::encode(&Message::Command(cmd)) {
            match zenoh::Wait::wait(work.cmd_out.put(bytes)) {
                Ok(()) => sent = true,
                Err(e) => tracing::warn!(robot = %slot.id, error = %e, "command put failed"),
            }
        }
    }
    if sent && release {
        work.handover.released();
    }
    if settings.telemetry && shared.telemetry_wanted.load(Ordering::Relaxed) {
        let t = Telemetry {
            robot: slot.id.clone(),
            scan_seq: scan.seq,
            models: step.model_telemetry(&odom.pose, planner.safety()),
            solve_ns: step.plan_ns,
            status: wire_status(&step.command.status),
            fallback: step.command.fallback,
            memory_cells: u32::try_from(planner.memory().len()).unwrap_or(u32::MAX),
            remembered: planner.remembered_near(&odom.pose, planner.safety().noise_horizon_m),
        };
        if work.telemetry_out.is_none() {
            match declare_publisher(shared, shared.keys.telemetry(&slot.id), false) {
                Ok(p) => work.telemetry_out = Some(p),
                Err(e) => tracing::debug!(robot = %slot.id, error = %e, "no telemetry publisher"),
            }
        }
        if let (Some(out), Ok(bytes)) = (&work.telemetry_out, msg::encode(&Message::Telemetry(t))) {
            if let Err(e) = zenoh::Wait::wait(out.put(bytes)) {
                tracing::debug!(robot = %slot.id, error = %e, "telemetry put failed");
            }
        }
    }
    let mut st = lock_unpoisoned(&slot.state);
    if late {
        st.counters.deadline_misses += 1;
    } else {
        st.counters.commands_sent += 1;
    }
    st.counters.fallbacks += u64::from(step.command.fallback);
    st.counters.qp_infeasible += u64::from(step.command.status == StepStatus::Infeasible);
    if let StepStatus::SensorFault(reason) = &step.command.status {
        st.counters.sensor_faults += 1;
        st.last_sensor_fault = Some(reason.clone());
    }
    st.at_goal = step.command.status == StepStatus::AtGoal;
    st.stuck = step.command.status == StepStatus::Stuck;
    st.recoveries = work.planner.recoveries();
    st.solve_ns.push(step.plan_ns);
    Planned::Done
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

    #[test]
    fn a_scan_is_planned_from_the_pose_of_its_instant() {
        let robot = RobotId::new("r").expect("id");
        let odom = |stamp_ns: u64| Odom {
            robot: robot.clone(),
            seq: stamp_ns,
            stamp_ns,
            pose: Pose2::new(stamp_ns as f64, 0.0, 0.0),
            v_mps: 0.0,
            omega_radps: 0.0,
            base: None,
        };
        let history: VecDeque<Odom> = [10, 20, 30].into_iter().map(odom).collect();
        let stamp = |s: u64| pose_at(&history, s).map(|o| o.stamp_ns);
        assert_eq!(stamp(25), Some(20));
        assert_eq!(stamp(30), Some(30));
        assert_eq!(stamp(99), Some(30));
        assert_eq!(stamp(5), Some(10), "older than all: the oldest");
        assert_eq!(pose_at(&VecDeque::new(), 5), None);
    }

    #[test]
    fn settings_read_from_toml_and_name_bad_fields() {
        let s: ServerSettings = toml::from_str(
            "deadline_ms = 120\n[perception]\nmodel = \"circle-min\"\n[safety]\ncruise_speed_mps = 0.15\n",
        )
        .expect("valid toml");
        assert_eq!(s.deadline_ms, 120);
        assert_eq!(s.safety.cruise_speed_mps, 0.15);
        s.validate().expect("valid");
        let err = toml::from_str::<ServerSettings>("deadline_msec = 1\n").expect_err("unknown");
        assert!(err.to_string().contains("deadline_msec"), "{err}");
        let bad = ServerSettings {
            scan_budget_ms: 0,
            ..Default::default()
        };
        let err = bad.validate().expect_err("refused");
        assert!(err.to_string().contains("scan_budget_ms"), "{err}");
        let bad = ServerSettings {
            queue_wait_ms: 150,
            ..Default::default()
        };
        let err = bad.validate().expect_err("refused");
        assert!(err.to_string().contains("queue_wait_ms"), "{err}");
        let err = toml::from_str::<ServerSettings>("[safety]\ncruise_speed = 0.1\n")
            .expect_err("unknown");
        assert!(
            err.to_string().contains("cruise_speed") && err.to_string().contains("safety"),
            "{err}"
        );
    }

    #[test]
    fn the_footprint_is_named_once_and_resolved_into_safety() {
        let disc = |s: &ServerSettings| (s.safety.footprint_offset_m, s.safety.footprint_radius_m);
        // Not named: the Burger, safety's defaults.
        let mut s = ServerSettings::default();
        s.resolve().expect("valid");
        assert_eq!(s.safety, SafetySettings::default());
        let mut s: ServerSettings = toml::from_str("footprint = \"burger\"\n").expect("valid");
        s.resolve().expect("valid");
        assert_eq!(s.safety, SafetySettings::default());

        let mut s: ServerSettings =
            toml::from_str("footprint = \"waffle\"\n[safety]\ncruise_speed_mps = 0.15\n")
                .expect("valid");
        assert_eq!(s.footprint, Some(FootprintSpec::Waffle));
        assert_eq!(disc(&s), (-0.0233, 0.1054), "resolved only when validated");
        s.resolve().expect("valid");
        assert_eq!(disc(&s), (-0.064, 0.1881));
        assert_eq!(s.safety.cruise_speed_mps, 0.15);
        s.resolve().expect("resolving twice changes nothing");
        assert_eq!(disc(&s), (-0.064, 0.1881));

        let mut s: ServerSettings =
            toml::from_str("footprint = { radius_m = 0.25 }\n").expect("valid");
        s.resolve().expect("valid");
        assert_eq!(disc(&s), (0.0, 0.25));

        // The [safety] keys alone name a disc.
        let s: ServerSettings =
            toml::from_str("[safety]\nfootprint_radius_m = 0.2\n").expect("valid");
        assert_eq!(
            s.footprint,
            Some(FootprintSpec::Disc {
                offset_m: -0.0233,
                radius_m: 0.2
            })
        );
        assert_eq!(s.resolved_safety(), s.safety);

        // Both: refused, naming both.
        for key in ["footprint_radius_m", "footprint_offset_m"] {
            let err = toml::from_str::<ServerSettings>(&format!(
                "footprint = \"waffle\"\n[safety]\n{key} = 0.01\n"
            ))
            .expect_err("both")
            .to_string();
            assert!(
                err.contains("`footprint`") && err.contains(&format!("[safety] {key}")),
                "{err}"
            );
        }
        let err = toml::from_str::<ServerSettings>(
            "footprint = { polygon = [[0.1, 0.0], [0.0, 0.1], [nan, 0.0]] }\n",
        )
        .expect_err("not finite")
        .to_string();
        assert!(err.contains("vertex 2"), "{err}");
        let err = toml::from_str::<ServerSettings>("[safety]\nfootprint_radius_m = -0.2\n")
            .expect_err("negative")
            .to_string();
        assert!(err.contains("[safety] footprint_radius_m"), "{err}");

        // Made in code: checked by validate, naming the field.
        let bad = ServerSettings {
            footprint: Some(FootprintSpec::Polygon {
                vertices: vec![[0.1, 0.0], [0.0, 0.1]],
            }),
            ..ServerSettings::default()
        };
        let err = bad.validate().expect_err("two vertices").to_string();
        assert!(
            err.contains("`footprint`") && err.contains("3 vertices"),
            "{err}"
        );
    }

    #[test]
    fn a_settings_file_with_both_footprints_is_refused_naming_the_file() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("planner.toml");
        std::fs::write(
            &path,
            "footprint = \"waffle-pi\"\n[safety]\nfootprint_offset_m = 0.0\nfootprint_radius_m = 0.2\n",
        )
        .expect("write");
        let err = fleet_glue::settings_file::<ServerSettings>(Some(&path))
            .expect_err("both")
            .to_string();
        assert!(
            err.contains("planner.toml")
                && err.contains("`footprint`")
                && err.contains("footprint_offset_m` and `footprint_radius_m"),
            "{err}"
        );
    }
}
