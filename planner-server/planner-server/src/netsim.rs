//! Simulated fleets over real Zenoh: the planner ([`serve`]) and the simulated robots have
//! sessions of their own on loopback, as separate processes would, and every command crosses
//! Zenoh and the robot's [`CommandGate`].
//!
//! - Lockstep: at each tick the simulator publishes every robot's odometry of the instant
//!   (robots done too: they are still the others' neighbours), then the scans due, waits for
//!   the answers, then moves the physics one LiDAR period. The robots share one session, so
//!   that the planner has the whole tick's odometry before any of its scans: zenoh keeps one
//!   session's frames of one priority in order, and with a session each a scan could overtake
//!   the others' odometry and be planned with their poses of the tick before, aged by the
//!   frames' arrival. The planner ages a neighbour by the stamps ([`crate::neighbours`]),
//!   here the one simulated clock, so each scan is planned with every other robot as it is at
//!   the scan's instant, at age 0, as in process. Simulated time stands still while the
//!   planner works, so deadlines and scan budgets are switched off and the run is
//!   deterministic: it produces the same files as the in-process [`crate::sim::run`] (the
//!   recoveries come from the planner's status).
//! - Real time: each robot runs the real agent loop ([`run_agent`]) on the wall clock over a
//!   shared simulated world; deadlines, holds and the watchdog are live.

use crate::server::{query_status, serve, PlanInputs, PlanObserver, ServerError, ServerSettings};
use crate::sim::{
    perception_for, safety_for, DueScan, Lockstep, NominalSource, RobotRun, SimConfig,
};
use agent_core::agent::{
    publish, run_agent, AgentError, AgentSettings, AgentStats, Driver, RobotLink, SimDriver,
};
use agent_core::gate::{CommandGate, Verdict};
use fleet_glue::flags::{open_on_free_loopback_port, Mode, TransportError, ZenohArgs};
use fleet_glue::lock_unpoisoned;
use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use planner_core::planner::{PlanStep, RobotPlanner};
use planner_core::safety::StepStatus;
use proto::clock::MonotonicClock;
use proto::keys::Keys;
use proto::msg::{self, Goal, GoalTarget, Message, Odom, Scan};
use proto::{Pose2, RobotId};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The planner's deadline, scan budget and odometry wait in lockstep: no limit. The settings
/// are milliseconds of wall time, and in lockstep the robots wait for every answer, so an hour
/// is never reached; it stays far from the overflow a `u64::MAX` would risk in their sums.
const LOCKSTEP_NO_LIMIT_MS: u64 = 3_600_000;

/// How a simulated fleet is run over Zenoh.
#[derive(Clone, Debug)]
pub struct NetSimOptions {
    /// Wall clock with live deadlines, instead of lockstep.
    pub realtime: bool,
    /// Every session connects as a client of this router. Without one, the planner listens
    /// on `listen` (a free loopback port if `None`) and the robots connect to it as peers.
    pub router: Option<String>,
    pub listen: Option<String>,
    /// The planner's settings; its perception, safety and footprint are replaced by the run's.
    pub server: ServerSettings,
    /// The agents' settings (real time; lockstep uses the hold time only).
    pub agent: AgentSettings,
    /// Lockstep: how long to wait for an answer before the robot is left to its own gate.
    pub reply_timeout: Duration,
    /// How long to wait for the planner to see every robot before giving up.
    pub connect_timeout: Duration,
    /// Also shown every plan (`--record`: [`crate::record::RecordingObserver`]).
    pub observer: Option<Arc<dyn PlanObserver>>,
}

impl Default for NetSimOptions {
    fn default() -> Self {
        Self {
            realtime: false,
            router: None,
            listen: None,
            server: ServerSettings::default(),
            agent: AgentSettings::default(),
            reply_timeout: Duration::from_secs(5),
            connect_timeout: Duration::from_secs(20),
            observer: None,
        }
    }
}

/// Why a run over Zenoh failed.
#[derive(Debug, thiserror::Error)]
pub enum NetSimError {
    #[error(transparent)]
    Transport(#[from] TransportError),
    #[error(transparent)]
    Server(#[from] ServerError),
    #[error(transparent)]
    Agent(#[from] AgentError),
    #[error("{0}")]
    Setup(String),
}

/// One plan as the planner made it, kept for the run's files.
#[derive(Clone, Debug)]
struct Recorded {
    robot: RobotId,
    scan_seq: u64,
    stamp_ns: u64,
    pose: Pose2,
    step: PlanStep,
    clearance_m: f64,
}

/// Keeps every plan the planner makes; in real time it also reads the clearance of that
/// instant off the shared world.
#[derive(Debug)]
struct Recorder {
    world: Option<Arc<Mutex<Simulator>>>,
    index_of: Vec<RobotId>,
    plans: Mutex<Vec<Recorded>>,
    also: Option<Arc<dyn PlanObserver>>,
}

impl PlanObserver for Recorder {
    fn on_plan(
        &self,
        robot: &RobotId,
        scan: &Scan,
        inputs: &PlanInputs<'_>,
        step: &PlanStep,
        planner: &RobotPlanner,
    ) {
        if let Some(also) = &self.also {
            also.on_plan(robot, scan, inputs, step, planner);
        }
        let pose = &inputs.odometry.pose;
        let clearance_m = match (&self.world, self.index_of.iter().position(|r| r == robot)) {
            (Some(world), Some(i)) => lock_unpoisoned(world).clearance_m(i),
            _ => f64::NAN,
        };
        lock_unpoisoned(&self.plans).push(Recorded {
            robot: robot.clone(),
            scan_seq: scan.seq,
            stamp_ns: scan.stamp_ns,
            pose: *pose,
            step: step.clone(),
            clearance_m,
        });
    }
}

impl Recorder {
    /// The first plan made for `robot`'s scan `scan_seq`, forgetting every plan of it (a
    /// scan sent again is planned again).
    fn take(&self, robot: &RobotId, scan_seq: u64) -> Option<PlanStep> {
        let mut plans = lock_unpoisoned(&self.plans);
        let mut first = None;
        plans.retain(|p| {
            let this = &p.robot == robot && p.scan_seq == scan_seq;
            if this && first.is_none() {
                first = Some(p.step.clone());
            }
            !this
        });
        first
    }

    fn reached(&self, robot: &RobotId) -> bool {
        lock_unpoisoned(&self.plans)
            .iter()
            .any(|p| &p.robot == robot && p.step.command.status == StepStatus::AtGoal)
    }
}

/// The planner's session and the flags of the robots' sessions: clients of the router when
/// there is one, else peers of the planner, which listens on `opts.listen` or a free loopback
/// port.
async fn open_topology(opts: &NetSimOptions) -> Result<(zenoh::Session, ZenohArgs), NetSimError> {
    if let Some(router) = &opts.router {
        let client = ZenohArgs::loopback(Mode::Client, std::slice::from_ref(router), &[]);
        return Ok((client.open().await?, client));
    }
    let (session, listen) = match &opts.listen {
        Some(l) => (
            ZenohArgs::loopback(Mode::Peer, &[], std::slice::from_ref(l))
                .open()
                .await?,
            l.clone(),
        ),
        None => open_on_free_loopback_port(&ZenohArgs::loopback(Mode::Peer, &[], &[])).await?,
    };
    Ok((
        session,
        ZenohArgs::loopback(Mode::Peer, std::slice::from_ref(&listen), &[]),
    ))
}

/// Waits until the planner reports every robot of `ids` with a goal, re-sending `nudge`
/// (goal announcements) meanwhile: puts made before routes exist are lost.
async fn wait_until_seen<F, Fut>(
    session: &zenoh::Session,
    keys: &Keys,
    ids: &[RobotId],
    timeout: Duration,
    mut nudge: F,
) -> Result<(), NetSimError>
where
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = ()>,
{
    let start = Instant::now();
    loop {
        nudge().await;
        let statuses = query_status(session, keys, Duration::from_millis(500)).await?;
        let seen = ids.iter().all(|id| {
            statuses
                .iter()
                .flat_map(|s| &s.robots)
                .any(|r| &r.robot == id && r.goal.is_some())
        });
        if seen {
            return Ok(());
        }
        if start.elapsed() > timeout {
            return Err(NetSimError::Setup(format!(
                "the planner did not see all {} robots with their goals within {:?}",
                ids.len(),
                timeout
            )));
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
}

/// How long lockstep waits for an answer before it sends the scan again.
const RESEND_AFTER: Duration = Duration::from_millis(250);

/// One simulated robot's end of Zenoh in lockstep, on the session the robots share.
struct LockstepLink {
    id: RobotId,
    link: RobotLink,
    gate: CommandGate,
    /// The epoch this link's scans carry and its gate expects.
    epoch: u64,
    seq: u64,
    /// The seq of the next odometry frame (one every tick, and one with each scan sent again).
    odom_seq: u64,
    goal: [f64; 2],
    /// Answers applied: once the planner's status counts as many commands sent, its figures
    /// for the robot include the last plan.
    answered: u64,
}

/// A robot's odometry as the planner is told it: the pose and the velocity it reports.
type Odometry = (Pose2, (f64, f64));

/// Robot `i`'s odometry now: what its wheels report, under the profile's odometry error (as
/// [`DueScan`] gives it for the robots due).
fn odometry_of(sim: &Simulator, i: usize) -> Odometry {
    (sim.robots[i].odom, sim.odometry_velocity(i))
}

impl LockstepLink {
    async fn open(
        session: &zenoh::Session,
        keys: &Keys,
        id: RobotId,
        goal: [f64; 2],
        hold_ns: u64,
    ) -> Result<Self, NetSimError> {
        let link = RobotLink::declare(session, keys, &id).await?;
        let epoch: u64 = rand::random();
        Ok(Self {
            // Lockstep: simulated time stands still while the planner works, so commands are
            // never old; the epoch is the link's own.
            gate: CommandGate::new(id.clone(), hold_ns, LOCKSTEP_NO_LIMIT_MS * 1_000_000, epoch),
            epoch,
            id,
            link,
            seq: 0,
            odom_seq: 0,
            goal,
            answered: 0,
        })
    }

    async fn announce_goal(&self) {
        let goal = Message::Goal(Goal {
            robot: self.id.clone(),
            seq: 0,
            target: Some(GoalTarget::at(self.goal[0], self.goal[1])),
        });
        publish(&self.link.goal, &goal).await;
    }

    /// Publishes the robot's odometry of `now_ns`.
    async fn publish_odom(&mut self, (pose, (v_mps, omega_radps)): Odometry, now_ns: u64) {
        let odom = Message::Odom(Odom {
            robot: self.id.clone(),
            seq: self.odom_seq,
            stamp_ns: now_ns,
            pose,
            v_mps,
            omega_radps,
            base: None,
        });
        self.odom_seq += 1;
        publish(&self.link.odom, &odom).await;
    }

    /// Publishes the scan under a new seq, which it returns. The robot's odometry of the
    /// instant went before it.
    async fn send(&mut self, due: &DueScan, now_ns: u64) -> u64 {
        let seq = self.seq;
        self.seq += 1;
        self.gate.published(seq);
        self.publish_scan(due, seq, now_ns).await;
        seq
    }

    /// Publishes odometry and scan of `seq` again, when an answer went missing.
    async fn resend(&mut self, due: &DueScan, seq: u64, now_ns: u64) {
        self.publish_odom((due.pose, due.velocity), now_ns).await;
        self.publish_scan(due, seq, now_ns).await;
    }

    async fn publish_scan(&self, due: &DueScan, seq: u64, now_ns: u64) {
        let scan = Message::Scan(Scan {
            robot: self.id.clone(),
            epoch: self.epoch,
            seq,
            stamp_ns: now_ns,
            scan: due.scan.clone(),
            lidar_fault: None,
            // In filter mode the scan carries the robot's nominal, as an agent's does.
            nominal: due.nominal.map(|n| msg::Nominal {
                v_mps: n.v_mps,
                omega_radps: n.omega_radps,
                age_ns: 0,
            }),
        });
        publish(&self.link.scan, &scan).await;
    }

    /// Offers every command that arrives to the gate until the answer to `seq` is applied
    /// or `timeout` passes. True when it was applied.
    async fn await_answer(&mut self, seq: u64, now_ns: u64, timeout: Duration) -> bool {
        let until = tokio::time::Instant::now() + timeout;
        loop {
            let Ok(Ok(sample)) =
                tokio::time::timeout_at(until, self.link.commands.recv_async()).await
            else {
                return false;
            };
            match msg::decode(&sample.payload().to_bytes()) {
                Ok(Message::Command(cmd)) => {
                    let answers = cmd.scan_seq == seq;
                    if self.gate.offer(&cmd, now_ns) == Verdict::Applied && answers {
                        self.answered += 1;
                        return true;
                    }
                }
                _ => self.gate.note_undecodable(),
            }
        }
    }
}

/// Runs `world` over Zenoh, in lockstep or in real time (`opts.realtime`).
pub async fn run_over_zenoh(
    world: &World,
    config: &SimConfig,
    opts: &NetSimOptions,
) -> Result<Vec<RobotRun>, NetSimError> {
    // The world with the profile's LiDAR, for the planner and the simulator alike.
    if opts.realtime && config.nominal != NominalSource::None {
        return Err(NetSimError::Setup(
            "filter mode (a teleop nominal) runs in lockstep only".into(),
        ));
    }
    let world = &config.profile.world(world.clone());
    let mut server = opts.server.clone();
    server.perception = perception_for(world, config);
    server.safety = safety_for(world, config);
    // The run's footprint is in `safety` already (the world's robot, or the one the settings
    // named): the server must not resolve another over it.
    server.footprint = None;
    if !opts.realtime {
        // Simulated time stands still while the planner works: nothing can be late.
        server.deadline_ms = LOCKSTEP_NO_LIMIT_MS;
        server.scan_budget_ms = LOCKSTEP_NO_LIMIT_MS;
        // Every scan is planned from the pose it was taken at, however late that arrives.
        server.odom_wait_ms = LOCKSTEP_NO_LIMIT_MS;
    }
    server.validate()?;
    let keys = Keys::new(&server.prefix)
        .map_err(|e| NetSimError::Setup(format!("prefix `{}`: {e}", server.prefix)))?;
    let (planner_session, robot_args) = open_topology(opts).await?;
    let shared_world = opts.realtime.then(|| {
        Arc::new(Mutex::new(Simulator::with_profile(
            world.clone(),
            config.seed,
            config.physics_dt_s,
            config.profile,
        )))
    });
    let recorder = Arc::new(Recorder {
        world: shared_world.clone(),
        index_of: world.robots.iter().map(|r| r.id.clone()).collect(),
        plans: Mutex::new(Vec::new()),
        also: opts.observer.clone(),
    });
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let stopped = |mut rx: tokio::sync::watch::Receiver<bool>| async move {
        let _ = rx.wait_for(|s| *s).await;
    };
    let planner = tokio::spawn(serve(
        planner_session.clone(),
        server,
        Some(recorder.clone() as Arc<dyn PlanObserver>),
        stopped(stop_rx.clone()),
    ));
    let net = Net {
        keys: &keys,
        robot_args: &robot_args,
        planner_session: &planner_session,
        recorder: &recorder,
    };
    let result = match &shared_world {
        None => lockstep(world, config, opts, &net).await,
        Some(shared) => realtime(world, config, opts, &net, shared).await,
    };
    let _ = stop_tx.send(true);
    match tokio::time::timeout(Duration::from_secs(5), planner).await {
        Ok(Ok(Err(e))) => return Err(e.into()),
        Ok(Err(e)) => return Err(NetSimError::Setup(format!("planner task: {e}"))),
        _ => {}
    }
    let _ = planner_session.close().await;
    result
}

/// What a run's robots need to reach the planner, and the planner's record of plans.
struct Net<'a> {
    keys: &'a Keys,
    robot_args: &'a ZenohArgs,
    planner_session: &'a zenoh::Session,
    recorder: &'a Recorder,
}

async fn lockstep(
    world: &World,
    config: &SimConfig,
    opts: &NetSimOptions,
    net: &Net<'_>,
) -> Result<Vec<RobotRun>, NetSimError> {
    // One session for every robot: see the module's documentation.
    let session = net.robot_args.open().await?;
    let result = lockstep_on(&session, world, config, opts, net).await;
    let _ = session.close().await;
    result
}

async fn lockstep_on(
    session: &zenoh::Session,
    world: &World,
    config: &SimConfig,
    opts: &NetSimOptions,
    net: &Net<'_>,
) -> Result<Vec<RobotRun>, NetSimError> {
    let Net {
        keys,
        planner_session,
        recorder,
        ..
    } = *net;
    let mut links = Vec::new();
    for r in &world.robots {
        links.push(
            LockstepLink::open(session, keys, r.id.clone(), r.goal, opts.agent.hold_ns()).await?,
        );
    }
    let ids: Vec<RobotId> = links.iter().map(|l| l.id.clone()).collect();
    wait_until_seen(
        planner_session,
        keys,
        &ids,
        opts.connect_timeout,
        || async {
            for l in &links {
                l.announce_goal().await;
            }
        },
    )
    .await?;
    let mut lockstep = Lockstep::new(world, config);
    loop {
        let due = lockstep.due();
        let now_ns = (lockstep.sim.time_s * 1e9).round() as u64;
        // Every robot's odometry of the instant, then the scans: in process, every robot of a
        // tick plans with the others' poses before any moves.
        for (i, link) in links.iter_mut().enumerate() {
            let odometry = match due.iter().find(|d| d.robot == i) {
                Some(d) => (d.pose, d.velocity),
                None => odometry_of(&lockstep.sim, i),
            };
            link.publish_odom(odometry, now_ns).await;
        }
        let mut seqs = Vec::with_capacity(due.len());
        for d in &due {
            seqs.push(links[d.robot].send(d, now_ns).await);
        }
        for (d, seq) in due.iter().zip(seqs) {
            let link = &mut links[d.robot];
            // Frames can be dropped under load (zenoh's default congestion control for
            // data): an answer that does not come is asked for again, with the same seq.
            let give_up = Instant::now() + opts.reply_timeout;
            let mut answered = false;
            while !answered && Instant::now() < give_up {
                answered = link.await_answer(seq, now_ns, RESEND_AFTER).await;
                if !answered {
                    tracing::debug!(robot = %link.id, seq, "no answer yet: scan sent again");
                    link.resend(d, seq, now_ns).await;
                }
            }
            let (v, omega) = link.gate.velocity(now_ns);
            let step = if answered {
                recorder.take(&link.id, seq)
            } else {
                tracing::warn!(robot = %link.id, seq, "no answer in lockstep");
                None
            };
            lockstep.record(d, step.as_ref(), v, omega);
        }
        if !lockstep.advance(!due.is_empty()) {
            break;
        }
    }
    let recoveries = planners_recoveries(planner_session, keys, &links, opts.reply_timeout).await;
    let mut runs = lockstep.finish();
    match recoveries {
        Some(recoveries) => {
            for (run, n) in runs.iter_mut().zip(recoveries) {
                run.summary.recoveries = usize::try_from(n).unwrap_or(usize::MAX);
            }
        }
        None => tracing::warn!("the planner's status did not come: recoveries not counted"),
    }
    Ok(runs)
}

/// The recoveries each robot's planner started, from the planner's status, asked until it
/// counts at least the commands each robot applied (a plan's figures are written just after
/// its command goes), or `timeout` passes.
async fn planners_recoveries(
    session: &zenoh::Session,
    keys: &Keys,
    links: &[LockstepLink],
    timeout: Duration,
) -> Option<Vec<u64>> {
    let start = Instant::now();
    loop {
        let statuses = query_status(session, keys, Duration::from_millis(500))
            .await
            .ok()?;
        let found: Option<Vec<u64>> = links
            .iter()
            .map(|l| {
                statuses
                    .iter()
                    .flat_map(|s| &s.robots)
                    .find(|r| r.robot == l.id && r.commands_sent >= l.answered)
                    .map(|r| r.recoveries)
            })
            .collect();
        if found.is_some() || start.elapsed() > timeout {
            return found;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
}

/// Simulated robots in real time, each running the real agent loop with its own Zenoh
/// session, over one shared world on one robot clock. Tests drive fleets through it.
#[derive(Debug)]
pub struct AgentFleet {
    pub world: Arc<Mutex<Simulator>>,
    pub clock: MonotonicClock,
    pub ids: Vec<RobotId>,
    pub stats: Vec<Arc<Mutex<AgentStats>>>,
    agents: Vec<Option<RunningAgent>>,
}

/// An agent loop on a task of its own, on its own session, until [`RunningAgent::stop`].
#[derive(Debug)]
pub struct RunningAgent {
    halt: tokio::sync::watch::Sender<bool>,
    task: tokio::task::JoinHandle<Result<AgentStats, AgentError>>,
}

impl RunningAgent {
    /// Runs robot `id`'s agent loop on `session` with `driver`, towards `goal`; the session
    /// is closed when the loop ends.
    #[allow(clippy::too_many_arguments)]
    pub fn spawn(
        session: zenoh::Session,
        id: RobotId,
        mut driver: impl Driver + 'static,
        settings: AgentSettings,
        clock: MonotonicClock,
        goal: [f64; 2],
        stats: Arc<Mutex<AgentStats>>,
    ) -> Self {
        let (halt, mut halted) = tokio::sync::watch::channel(false);
        let task = tokio::spawn(async move {
            let stop = async move {
                let _ = halted.wait_for(|h| *h).await;
            };
            let out = run_agent(
                &session,
                id,
                &mut driver,
                &settings,
                &clock,
                Some(goal),
                stats,
                stop,
            )
            .await;
            let _ = session.close().await;
            out
        });
        Self { halt, task }
    }

    /// Gives the loop its shutdown signal and waits at most `limit` for it: its final
    /// figures, or why not.
    pub async fn stop(self, limit: Duration) -> Result<AgentStats, NetSimError> {
        let _ = self.halt.send(true);
        match tokio::time::timeout(limit, self.task).await {
            Ok(Ok(Ok(stats))) => Ok(stats),
            Ok(Ok(Err(e))) => Err(e.into()),
            Ok(Err(e)) => Err(NetSimError::Setup(format!("agent task: {e}"))),
            Err(_) => Err(NetSimError::Setup(format!(
                "agent did not stop in {limit:?}"
            ))),
        }
    }
}

impl AgentFleet {
    /// Starts an agent for every robot of `world` except those in `hold_back`, robot `i`
    /// with the session flags `args(i)`. Each robot announces its world-file goal.
    pub async fn start(
        world: Arc<Mutex<Simulator>>,
        clock: MonotonicClock,
        settings: &AgentSettings,
        args: impl Fn(usize) -> ZenohArgs,
        hold_back: &[usize],
    ) -> Result<Self, NetSimError> {
        let ids: Vec<RobotId> = lock_unpoisoned(&world)
            .world
            .robots
            .iter()
            .map(|r| r.id.clone())
            .collect();
        let mut fleet = Self {
            world,
            clock,
            stats: ids
                .iter()
                .map(|_| Arc::new(Mutex::new(AgentStats::default())))
                .collect(),
            agents: ids.iter().map(|_| None).collect(),
            ids,
        };
        for i in 0..fleet.ids.len() {
            if !hold_back.contains(&i) {
                fleet.start_one(i, settings, &args(i)).await?;
            }
        }
        Ok(fleet)
    }

    /// Starts (or restarts) robot `i`'s agent.
    pub async fn start_one(
        &mut self,
        i: usize,
        settings: &AgentSettings,
        args: &ZenohArgs,
    ) -> Result<(), NetSimError> {
        let session = args.open().await?;
        let driver = SimDriver::new(self.world.clone(), i);
        let goal = lock_unpoisoned(&self.world).world.robots[i].goal;
        let agent = RunningAgent::spawn(
            session,
            self.ids[i].clone(),
            driver,
            settings.clone(),
            self.clock,
            goal,
            self.stats[i].clone(),
        );
        self.agents[i] = Some(agent);
        Ok(())
    }

    /// Stops robot `i`'s agent (its token goes) and returns its final figures.
    pub async fn stop_one(&mut self, i: usize) -> Result<Option<AgentStats>, NetSimError> {
        let Some(agent) = self.agents[i].take() else {
            return Ok(None);
        };
        match agent.stop(Duration::from_secs(10)).await {
            Ok(stats) => Ok(Some(stats)),
            Err(NetSimError::Setup(why)) => {
                Err(NetSimError::Setup(format!("agent {}: {why}", self.ids[i])))
            }
            Err(e) => Err(e),
        }
    }

    /// Stops every agent.
    pub async fn stop(&mut self) -> Result<(), NetSimError> {
        for i in 0..self.agents.len() {
            self.stop_one(i).await?;
        }
        Ok(())
    }

    /// Robot `i`'s distance from its goal, m.
    pub fn distance_to_goal_m(&self, i: usize) -> f64 {
        let sim = lock_unpoisoned(&self.world);
        let (p, g) = (sim.robots[i].pose, sim.world.robots[i].goal);
        (p.x_m - g[0]).hypot(p.y_m - g[1])
    }

    pub fn stats(&self, i: usize) -> AgentStats {
        lock_unpoisoned(&self.stats[i]).clone()
    }
}

async fn realtime(
    world: &World,
    config: &SimConfig,
    opts: &NetSimOptions,
    net: &Net<'_>,
    shared: &Arc<Mutex<Simulator>>,
) -> Result<Vec<RobotRun>, NetSimError> {
    let Net {
        keys,
        robot_args,
        planner_session,
        recorder,
    } = *net;
    let settings = AgentSettings {
        prefix: keys.prefix().to_string(),
        ..opts.agent.clone()
    };
    let mut fleet = AgentFleet::start(
        shared.clone(),
        MonotonicClock::starting_now(),
        &settings,
        |_| robot_args.clone(),
        &[],
    )
    .await?;
    let seen = wait_until_seen(
        planner_session,
        keys,
        &fleet.ids,
        opts.connect_timeout,
        || async {},
    )
    .await;
    let start = Instant::now();
    while seen.is_ok() {
        let done =
            world.robots.iter().enumerate().all(|(i, r)| {
                recorder.reached(&r.id) || lock_unpoisoned(shared).robots[i].collided
            });
        if done || start.elapsed().as_secs_f64() > config.max_time_s {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    fleet.stop().await?;
    seen?;
    let late: Vec<u64> = (0..fleet.ids.len())
        .map(|i| fleet.stats(i).gate.late)
        .collect();
    let plans = std::mem::take(&mut *lock_unpoisoned(&recorder.plans));
    let sim = lock_unpoisoned(shared);
    let runs = world
        .robots
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut run = RobotRun::new(r.id.to_string());
            for p in plans.iter().filter(|p| p.robot == r.id) {
                let v = (p.step.command.v_mps, p.step.command.omega_radps);
                run.push_step(
                    p.stamp_ns as f64 * 1e-9,
                    &p.pose,
                    &p.pose,
                    Some(&p.step),
                    None,
                    v,
                    p.clearance_m,
                );
            }
            let robot = &sim.robots[i];
            run.summary.collided = robot.collided;
            run.summary.path_length_m = robot.path_length_m;
            run.summary.min_clearance_m = robot.min_clearance_m;
            run.summary.deadline_misses = late[i] as usize;
            if !run.summary.reached {
                run.summary.time_s = sim.time_s;
            }
            run
        })
        .collect();
    Ok(runs)
}
