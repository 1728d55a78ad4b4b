//! The planning threads and the hand-off to them: each takes the next robot with a scan
//! from the ready queue, plans the robot's newest scan with the robot's own planner, and
//! publishes the command (and the plan's telemetry, when anyone reads it).

use super::handover::Handover;
use super::settings::ServerError;
use super::state::{PlannerState, RobotSlot};
use fleet_glue::flags::{declare_error, declared_key, TransportError};
use fleet_glue::lock_unpoisoned;
use planner_core::planner::{wire_status, PlanStep, RobotPlanner};
use planner_core::safety::{Neighbour, Odometry, Reference, StepStatus};
use proto::clock::MonotonicClock;
use proto::msg::{
    self, Command, FilterReport, GoalEvent, GoalEventKind, Message, Nominal, Odom, Scan, Telemetry,
};
use proto::RobotId;
use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::pubsub::Publisher;

/// What a plan step was given, beside its scan.
#[derive(Clone, Copy, Debug)]
pub struct PlanInputs<'a> {
    pub odometry: &'a Odometry,
    /// The robot's goal, if it has one (in filter mode it may not; after a cancel it has none).
    pub goal: Option<[f64; 2]>,
    /// The robot's nominal command, in filter mode: what was planned towards instead.
    pub nominal: Option<Nominal>,
    pub neighbours: &'a [Neighbour],
    /// Whether its command goes out (false: past its deadline already).
    pub sent: bool,
}

/// Sees every plan as its command goes out: the simulator keeps runs through it, and
/// `--record` writes them ([`crate::record`]).
pub trait PlanObserver: Send + Sync + std::fmt::Debug {
    fn on_plan(
        &self,
        robot: &RobotId,
        scan: &Scan,
        inputs: &PlanInputs<'_>,
        step: &PlanStep,
        planner: &RobotPlanner,
    );
}

/// Keeps [`PlannerState::telemetry_wanted`] up to date, for as long as the publisher it
/// returns lives. That publisher is never put on: only its matching status is read. The
/// listener first, then the status, so that a change in between is not missed; without a
/// listener telemetry always goes.
pub(super) async fn watch_telemetry(
    state: &Arc<PlannerState>,
) -> Result<Publisher<'static>, TransportError> {
    let telemetry_key = state.keys.all("telemetry");
    let telemetry_watch = state
        .session
        .declare_publisher(telemetry_key.clone())
        .await
        .map_err(declare_error("publisher", &telemetry_key))?;
    let s = state.clone();
    match telemetry_watch
        .matching_listener()
        .callback(move |m| s.telemetry_wanted.store(m.matching(), Ordering::Relaxed))
        .background()
        .await
    {
        Ok(()) => {
            if let Ok(status) = telemetry_watch.matching_status().await {
                state
                    .telemetry_wanted
                    .store(status.matching(), Ordering::Relaxed);
            }
        }
        Err(e) => tracing::debug!(error = %e, "no telemetry matching listener"),
    }
    Ok(telemetry_watch)
}

/// The planning threads, stopped and joined when dropped (each finishes the scan in hand).
pub(super) struct PlanningThreads {
    state: Arc<PlannerState>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl PlanningThreads {
    /// Starts [`PlannerState::planning_threads`] threads, named `planner-<n>`, on the ready
    /// queue. If one cannot start, those already started are stopped again.
    pub(super) fn start(state: &Arc<PlannerState>) -> Result<Self, ServerError> {
        let mut planning = Self {
            state: state.clone(),
            threads: Vec::new(),
        };
        for n in 0..state.planning_threads {
            let s = state.clone();
            let thread = std::thread::Builder::new()
                .name(format!("planner-{n}"))
                .spawn(move || plan_thread(&s))
                .map_err(|e| ServerError::Setting {
                    field: "planning_threads",
                    reason: format!("cannot start a planning thread: {e}"),
                })?;
            planning.threads.push(thread);
        }
        Ok(planning)
    }
}

impl Drop for PlanningThreads {
    fn drop(&mut self) {
        self.state.ready.close();
        for t in self.threads.drain(..) {
            if t.join().is_err() {
                tracing::error!("a planning thread panicked");
            }
        }
        lock_unpoisoned(&self.state.robots).clear();
    }
}

/// A robot's planner (its solver and workspaces), handover state and publishers.
#[derive(Debug)]
pub(super) struct RobotWork {
    planner: RobotPlanner,
    /// The seq of the goal the planner was last given: a goal sent again, even to the same
    /// point, is a new goal (it is how an operator sends a `stuck` robot on again).
    goal_seq: u64,
    handover: Handover,
    cmd_out: Publisher<'static>,
    /// Declared at the first telemetry the robot's plans send.
    telemetry_out: Option<Publisher<'static>>,
    /// Declared at the robot's first goal event.
    goal_event_out: Option<Publisher<'static>>,
}

/// A robot's planner, handover state and publishers (on declared keys). Commands go at the
/// highest data priority, not express: on an idle link a command still leaves at once, and
/// under load zenoh batches the commands of many robots into one write (for 1000 robots
/// this took the planner from 68-86% to 96-98% of the scans answered; the lateness it adds
/// is bounded by the batching time limit, 1 ms by default). Under congestion a command
/// waits at most the session's wait_before_drop (`BUSY_LINK_DEFAULTS` without --config) and
/// is then dropped, never queued into staleness.
fn robot_work(state: &PlannerState, robot: &RobotId) -> Result<RobotWork, String> {
    let settings = &state.settings;
    // The settings were validated when the server started.
    let planner = RobotPlanner::new(settings.perception, settings.safety)
        .map_err(|e| format!("planner settings refused: {e}"))?;
    let cmd_out =
        declare_publisher(state, state.keys.cmd(robot), true).map_err(|e| e.to_string())?;
    Ok(RobotWork {
        planner,
        goal_seq: 0,
        handover: Handover::default(),
        cmd_out,
        telemetry_out: None,
        goal_event_out: None,
    })
}

/// A publisher on `key`, declared (see [`declared_key`]); `command`s at the highest data
/// priority.
fn declare_publisher(
    state: &PlannerState,
    key: String,
    command: bool,
) -> Result<Publisher<'static>, TransportError> {
    let session = &state.session;
    let declared = declared_key(session, &key)?;
    let publisher = session.declare_publisher(declared);
    let publisher = if command {
        publisher.priority(zenoh::qos::Priority::RealTime)
    } else {
        publisher
    };
    zenoh::Wait::wait(publisher).map_err(declare_error("publisher", &key))
}

/// A planning thread: takes the next robot with a scan, plans it, until the queue closes.
fn plan_thread(state: &PlannerState) {
    let clock = MonotonicClock::default();
    while let Some(slot) = state.ready.pop() {
        if slot.gone.load(Ordering::Relaxed) {
            continue;
        }
        let (planned, took) = {
            let mut work = lock_unpoisoned(&slot.work);
            if work.is_none() {
                match robot_work(state, &slot.id) {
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
                    let planned = plan_scan(state, &slot, work, &clock);
                    (planned, started.elapsed())
                }
                None => {
                    lock_unpoisoned(&slot.state).queued = false;
                    continue;
                }
            }
        };
        match planned {
            Planned::Done => state.record_work(took),
            Planned::WaitOdometry => state.ready.defer(slot, Instant::now() + ODOM_RETRY),
        }
    }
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
    state: &PlannerState,
    slot: &RobotSlot,
    work: &mut RobotWork,
    clock: &MonotonicClock,
) -> Planned {
    let settings = &state.settings;
    let deadline_ns = settings.deadline_ms * 1_000_000;
    let (scan, arrived, held, odom) = {
        let mut st = lock_unpoisoned(&slot.state);
        let Some((scan, arrived, held)) = st.newest_scan.take() else {
            st.queued = false;
            return Planned::Done;
        };
        if held + arrived.elapsed() > state.budget() {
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
        st.served_ns = state.clock.at(Instant::now()).max(1);
        let odom = pose_at(&st.odom, scan.stamp_ns).cloned();
        (scan, arrived, held, odom)
    };
    let Some(release) = work.handover.on_scan(state.owns(&slot.id)) else {
        return Planned::Done;
    };
    if release {
        tracing::info!(robot = %slot.id, "handing the robot over to another planner");
    }
    let goal = lock_unpoisoned(&state.goals).get(&slot.id).copied();
    // Without a pose there is nothing to command, nor without a goal in goal mode: the
    // robot's own watchdog keeps it stopped. In filter mode (the scan carries the robot's
    // nominal command) the filter answers, goal or none.
    let Some(odom) = odom else {
        return Planned::Done;
    };
    let mut cancelled = false;
    let reference = match (scan.nominal, goal) {
        (Some(n), _) => Reference::Nominal(planner_core::safety::Nominal {
            v_mps: n.v_mps,
            omega_radps: n.omega_radps,
        }),
        (None, Some(held)) => {
            if held.seq != work.goal_seq {
                work.goal_seq = held.seq;
                work.planner.new_goal();
                cancelled = held.target.is_none();
            }
            match held.target {
                Some(t) => Reference::to_goal(t.xy(), t.theta_rad),
                // Cancelled: the robot is held still by the filter on a stop, which moves it
                // only to keep its rows (something closing in, or the robot inside a margin).
                None => Reference::Nominal(planner_core::safety::Nominal {
                    v_mps: 0.0,
                    omega_radps: 0.0,
                }),
            }
        }
        (None, None) => return Planned::Done,
    };
    let neighbours = state.neighbours(&slot.id, &odom.pose, &scan, arrived);
    let planner = &mut work.planner;
    let odometry = Odometry {
        pose: odom.pose,
        v_mps: odom.v_mps,
        omega_radps: odom.omega_radps,
        stamp_ns: odom.stamp_ns,
    };
    // A revolution its own driver does not trust is not planned on: a stop, as for a scan
    // the planner itself cannot trust.
    let step = match &scan.lidar_fault {
        Some(reason) => planner.refuse(format!("the robot's driver: {reason}"), clock),
        None => planner.plan_toward(
            &scan.scan,
            &odometry,
            reference,
            &neighbours,
            scan.stamp_ns,
            clock,
        ),
    };
    let filter = scan.nominal.map(|n| FilterReport {
        nominal: [n.v_mps, n.omega_radps],
        command: [step.command.v_mps, step.command.omega_radps],
    });
    let waited_ns = u64::try_from((held + arrived.elapsed()).as_nanos()).unwrap_or(u64::MAX);
    // Shown before the command goes out: the lockstep simulation (netsim) takes the plan
    // from its observer when the command arrives. A recording or live view costs the command
    // a fraction of a millisecond here (BENCHMARKS.md).
    if let Some(observer) = &state.observer {
        let inputs = PlanInputs {
            odometry: &odometry,
            goal: goal.and_then(|g| g.target).map(|t| t.xy()),
            nominal: scan.nominal,
            neighbours: &neighbours,
            sent: waited_ns <= deadline_ns,
        };
        observer.on_plan(&slot.id, &scan, &inputs, &step, planner);
    }
    let cmd = Command {
        robot: slot.id.clone(),
        planner: state.planner_id.clone(),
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
    if settings.telemetry && state.telemetry_wanted.load(Ordering::Relaxed) {
        let t = Telemetry {
            robot: slot.id.clone(),
            scan_seq: scan.seq,
            models: step.model_telemetry(&odom.pose, planner.safety()),
            solve_ns: step.plan_ns,
            status: wire_status(&step.command.status),
            fallback: step.command.fallback,
            memory_cells: u32::try_from(planner.memory().len()).unwrap_or(u32::MAX),
            remembered: planner.remembered_near(&odom.pose, planner.safety().noise_horizon_m),
            filter,
        };
        if work.telemetry_out.is_none() {
            match declare_publisher(state, state.keys.telemetry(&slot.id), false) {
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
    let at_goal = step.command.status == StepStatus::AtGoal;
    let stuck = step.command.status == StepStatus::Stuck;
    // What became of the goal, once, in goal mode.
    let event = match goal.filter(|_| scan.nominal.is_none()) {
        Some(_) if cancelled => Some(GoalEventKind::Cancelled),
        Some(g) if g.target.is_some() && at_goal && !st.at_goal => Some(GoalEventKind::Reached),
        Some(g) if g.target.is_some() && stuck && !st.stuck => Some(GoalEventKind::Stuck),
        _ => None,
    };
    st.at_goal = at_goal;
    st.stuck = stuck;
    st.recoveries = work.planner.recoveries();
    if let Some(f) = filter {
        st.filtered += 1;
        st.filter_changed += u64::from(f.changed());
        st.last_filter = Some(f);
    }
    st.solve_ns.push(step.plan_ns);
    drop(st);
    if let (Some(kind), Some(held)) = (event, goal) {
        let event = GoalEvent {
            robot: slot.id.clone(),
            planner: state.planner_id.clone(),
            seq: held.seq,
            target: held.target,
            kind,
            pose: odom.pose,
        };
        tracing::info!(robot = %slot.id, event = kind.name(), target = ?held.target, "goal event");
        publish_goal_event(state, work, &event);
    }
    Planned::Done
}

/// Puts `event` on its robot's `goal_event` key. A lost event is not retried: status carries
/// the same (`at_goal`, `stuck`, the goal held) for whoever missed it.
fn publish_goal_event(state: &PlannerState, work: &mut RobotWork, event: &GoalEvent) {
    if work.goal_event_out.is_none() {
        match declare_publisher(state, state.keys.goal_event(&event.robot), false) {
            Ok(p) => work.goal_event_out = Some(p),
            Err(e) => tracing::warn!(robot = %event.robot, error = %e, "no goal event publisher"),
        }
    }
    let bytes = msg::encode(&Message::GoalEvent(event.clone()));
    if let (Some(out), Ok(bytes)) = (&work.goal_event_out, bytes) {
        if let Err(e) = zenoh::Wait::wait(out.put(bytes)) {
            tracing::warn!(robot = %event.robot, error = %e, "goal event put failed");
        }
    }
}

/// The odometry of a scan taken at `stamp_ns`: the newest at or before it (the pose the
/// points were measured from), else the oldest kept.
pub(super) fn pose_at(history: &VecDeque<Odom>, stamp_ns: u64) -> Option<&Odom> {
    history
        .iter()
        .rev()
        .find(|o| o.stamp_ns <= stamp_ns)
        .or_else(|| history.front())
}
