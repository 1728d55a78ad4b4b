//! The fleet chaos run (issue 31): twelve simulated robots on the real agent loop in real
//! time, each patrolling its lane of `chaos_hall` (start to goal and back, again and again),
//! two `planner-server serve` processes sharing them, one router, and faults on a seeded
//! schedule, each kind many times: a planner SIGKILLed and restarted, a planner SIGSTOPped for
//! 2 s, the router restarted, a robot's link down for 1 s and for 5 s, a LiDAR blank (no
//! returns) for 2 s, an odometry jump, a burst of garbage on a robot's keys.
//!
//! Judged from the simulator's truth (exact geometry: contacts) and the agents' own state:
//! how long each affected robot took to stop and to move again, whether any robot moved on a
//! command older than its hold, whether any patrol leg was lost (a goal not reached within
//! [`LEG_TIMEOUT`]), the processes' memory, and panics.
//!
//! Where the faults are real and where they are stand-ins: the planners are processes and get
//! real signals; the router restarts for real (its session closed and opened again on the same
//! ports). Where the machine allows (root, iproute2), each planner runs in a network namespace
//! of its own and each robot's traffic leaves through one of its own ([`netns`]), joined to
//! the router by veth pairs, and a link goes down with `ip link set down` in the robot's
//! namespace. The robots themselves share one simulator (exact geometry between them), so
//! they live in one process, and their traffic reaches their namespaces through a forwarder
//! each ([`link`]). Without namespaces everything is on loopback and the forwarder stands in
//! for the link, stopping both ways as a dropped Wi-Fi link does. The LiDAR and odometry
//! faults are in the robot's driver.

pub mod link;
pub mod netns;

use crate::fuzz::mutate::{mutate, Grammar};
use fleet_glue::flags::{Mode, ZenohArgs};
use fleet_glue::lock_unpoisoned;
use fleet_sim::sim::Simulator;
use fleet_sim::world::World;
use link::Link;
use netns::{Namespaces, Netns};
use planner_server::netsim::RunningAgent;
use proto::clock::{Clock, MonotonicClock};
use proto::keys::Keys;
use proto::msg::{self, Message};
use proto::{LaserScan, Pose2, RobotId};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_agent::agent::{AgentSettings, AgentStats, Driver, DriverError, OdomReading, SimDriver};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

/// A patrol leg not finished in this long is a goal lost: a 4 m leg takes about 25 s.
pub const LEG_TIMEOUT: Duration = Duration::from_secs(90);

/// A robot within this of its target, in its own odometry frame (as the robot knows where it
/// is), has finished its leg.
const ARRIVED_M: f64 = 0.08;

/// A robot stopped this near either end of its lane is waiting for its next goal, m.
const AT_AN_END_M: f64 = 0.25;

/// How long the operator waits for a robot to hold a goal before sending it again.
const GOAL_RESEND: Duration = Duration::from_secs(1);

/// How long after a fault's end a robot's stop is still put down to it.
const STOP_WINDOW_AFTER: Duration = Duration::from_secs(1);

/// How often the run looks at every robot.
const SAMPLE: Duration = Duration::from_millis(20);

/// How long a killed planner stays dead before it is started again.
const RESTART_AFTER: Duration = Duration::from_secs(2);

/// What the faults do to one robot's sensors, set by the schedule, read by its driver.
#[derive(Debug, Default)]
struct SensorFaults {
    /// Robot clock until which the LiDAR returns nothing, ns.
    blank_until_ns: AtomicU64,
    /// What the odometry adds to the truth: x, y (m) and heading (rad), after its jumps.
    odom_offset: Mutex<(f64, f64, f64)>,
}

/// The simulator's driver with [`SensorFaults`] applied.
#[derive(Debug)]
struct FaultyDriver {
    sim: SimDriver,
    faults: Arc<SensorFaults>,
}

impl Driver for FaultyDriver {
    fn advance(&mut self, now_ns: u64) -> Result<Option<LaserScan>, DriverError> {
        let scan = self.sim.advance(now_ns)?;
        Ok(scan.map(|mut s| {
            if now_ns < self.faults.blank_until_ns.load(Ordering::SeqCst) {
                s.ranges_m.iter_mut().for_each(|r| *r = f32::INFINITY);
            }
            s
        }))
    }

    fn odometry(&self) -> OdomReading {
        let mut o = self.sim.odometry();
        let (dx, dy, dth) = *lock_unpoisoned(&self.faults.odom_offset);
        o.pose = Pose2::new(o.pose.x_m + dx, o.pose.y_m + dy, o.pose.theta_rad + dth);
        o
    }

    fn set_velocity(&mut self, v: f64, omega: f64, now_ns: u64) -> Result<(), DriverError> {
        self.sim.set_velocity(v, omega, now_ns)
    }
}

/// The fault kinds, in the report's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum FaultKind {
    PlannerKill,
    PlannerStop,
    RouterRestart,
    LinkDown1s,
    LinkDown5s,
    LidarBlank,
    OdomJump,
    Garbage,
}

impl FaultKind {
    pub const ALL: [FaultKind; 8] = [
        FaultKind::PlannerKill,
        FaultKind::PlannerStop,
        FaultKind::RouterRestart,
        FaultKind::LinkDown1s,
        FaultKind::LinkDown5s,
        FaultKind::LidarBlank,
        FaultKind::OdomJump,
        FaultKind::Garbage,
    ];

    pub fn name(self) -> &'static str {
        match self {
            FaultKind::PlannerKill => "planner SIGKILL, restarted 2 s later",
            FaultKind::PlannerStop => "planner SIGSTOP for 2 s",
            FaultKind::RouterRestart => "router restart (1 s down)",
            FaultKind::LinkDown1s => "a robot's link down 1 s",
            FaultKind::LinkDown5s => "a robot's link down 5 s",
            FaultKind::LidarBlank => "a LiDAR blank (no returns) 2 s",
            FaultKind::OdomJump => "an odometry jump (0.2 m, 0.1 rad)",
            FaultKind::Garbage => "1 s of garbage on a robot's keys",
        }
    }
}

/// One fault as it happened.
#[derive(Clone, Debug)]
pub struct Fault {
    pub kind: FaultKind,
    /// Since the run's start.
    pub start: Duration,
    pub end: Duration,
    /// What it hit: a robot's or a planner's name, or the router.
    pub target: String,
    /// The robots it could stop: the target robot, the planner's robots, or all.
    affected: Vec<usize>,
    /// Per affected robot: when it stopped after the start, and when it moved again after
    /// the end (zero when it never stopped).
    stopped_after: BTreeMap<usize, Duration>,
    moving_after: BTreeMap<usize, Duration>,
    pub contacts: usize,
    pub legs_lost: usize,
}

impl Fault {
    /// The longest time an affected robot took to stop, if any did.
    pub fn longest_stop(&self) -> Option<Duration> {
        self.stopped_after.values().max().copied()
    }

    /// The longest time an affected robot that stopped took to move again after the end;
    /// `None` when one never did before the run ended.
    pub fn longest_recovery(&self) -> Option<Duration> {
        if self
            .stopped_after
            .keys()
            .any(|i| !self.moving_after.contains_key(i))
        {
            return None;
        }
        Some(
            self.moving_after
                .values()
                .max()
                .copied()
                .unwrap_or_default(),
        )
    }
}

/// How the run went.
#[derive(Clone, Debug, Default)]
pub struct ChaosReport {
    pub duration: Duration,
    pub faults: Vec<Fault>,
    pub legs_done: usize,
    pub legs_lost: usize,
    /// Times a robot held another goal than the operator's (garbage that decoded as a goal),
    /// until the operator sent its own again.
    pub goals_taken_by_garbage: usize,
    pub contacts: usize,
    /// The oldest command any robot moved on (since the gate last applied one), ms.
    pub max_command_age_moving_ms: f64,
    /// The agents' hold, ms.
    pub hold_ms: u64,
    /// Resident set at the start (once settled) and end, KiB: this process (robots and
    /// router), and each planner process that ran the longest.
    pub rss_kib: Vec<(String, u64, u64)>,
    /// Lines of "panicked" in the planners' logs, and agent tasks that failed.
    pub panics: Vec<String>,
    /// Where the run's members were: network namespaces, or loopback and why.
    pub isolation: String,
    /// Robots that never moved again after some fault (ids).
    pub never_recovered: Vec<String>,
    /// What happened when: each fault, each leg lost, each robot that did not move again.
    pub events: Vec<String>,
}

impl ChaosReport {
    /// Per fault kind: count, longest stop, longest recovery, contacts, legs lost; as
    /// Markdown.
    pub fn table(&self) -> String {
        let mut out = format!("{}\n\n", self.isolation);
        out.push_str(
            "| fault | count | longest time to stop (s) | longest time to move again (s) | contacts | goals lost |\n|---|---|---|---|---|---|\n",
        );
        for kind in FaultKind::ALL {
            let of: Vec<&Fault> = self.faults.iter().filter(|f| f.kind == kind).collect();
            if of.is_empty() {
                continue;
            }
            let stop = of.iter().filter_map(|f| f.longest_stop()).max();
            let never = of.iter().any(|f| f.longest_recovery().is_none());
            let recover = of.iter().filter_map(|f| f.longest_recovery()).max();
            let _ = writeln!(
                out,
                "| {} | {} | {} | {} | {} | {} |",
                kind.name(),
                of.len(),
                stop.map_or("never stopped".into(), |d| format!(
                    "{:.2}",
                    d.as_secs_f64()
                )),
                if never {
                    "did not, by the end".into()
                } else {
                    recover.map_or("-".into(), |d| format!("{:.2}", d.as_secs_f64()))
                },
                of.iter().map(|f| f.contacts).sum::<usize>(),
                of.iter().map(|f| f.legs_lost).sum::<usize>(),
            );
        }
        let _ = writeln!(
            out,
            "\n{:.0} s, {} faults; {} patrol legs done, {} lost (not done in {} s), {} goals taken by garbage and sent again; {} contacts; oldest command moved on {:.0} ms (hold {} ms); panics: {}",
            self.duration.as_secs_f64(),
            self.faults.len(),
            self.legs_done,
            self.legs_lost,
            LEG_TIMEOUT.as_secs(),
            self.goals_taken_by_garbage,
            self.contacts,
            self.max_command_age_moving_ms,
            self.hold_ms,
            self.panics.len()
        );
        for (who, start, end) in &self.rss_kib {
            let _ = writeln!(out, "RSS {who}: {start} -> {end} KiB");
        }
        if self.legs_lost > 0 || !self.never_recovered.is_empty() || self.goals_taken_by_garbage > 0
        {
            let _ = writeln!(out, "\nwhat happened when:");
            for e in &self.events {
                let _ = writeln!(out, "{e}");
            }
        }
        out
    }
}

/// Whether the run puts its members in network namespaces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NetnsUse {
    /// Where the machine allows; loopback otherwise, saying why.
    Auto,
    /// Namespaces, or the run does not start.
    Require,
    /// Loopback only.
    Off,
}

impl std::str::FromStr for NetnsUse {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "auto" => Ok(NetnsUse::Auto),
            "require" => Ok(NetnsUse::Require),
            "off" => Ok(NetnsUse::Off),
            other => Err(format!("{other:?}: one of auto, require, off")),
        }
    }
}

/// What the run is given.
#[derive(Clone, Debug)]
pub struct ChaosOptions {
    pub duration: Duration,
    pub seed: u64,
    /// A new fault starts this often (they overlap when one lasts longer).
    pub fault_every: Duration,
    /// The `planner-server` binary.
    pub planner_bin: PathBuf,
    /// Where the planners' logs go.
    pub logs: PathBuf,
    pub prefix: String,
    pub netns: NetnsUse,
}

/// A planner process that can be killed, stopped and started again.
#[derive(Debug)]
struct PlannerProcess {
    id: String,
    /// The router's endpoint as the planner reaches it.
    router: String,
    /// The planner's namespace, if it has one.
    netns: Option<Netns>,
    child: Option<Child>,
    started: Instant,
    /// (RSS once settled, KiB; when taken) of the instance that has run longest, and the
    /// current instance's.
    longest: Option<(Duration, u64, u64)>,
    settled_kib: Option<u64>,
    restarts: u32,
}

impl PlannerProcess {
    /// Starts (or starts again) the planner's process, in its namespace when it has one.
    fn spawn(&self, opts: &ChaosOptions) -> std::io::Result<Child> {
        let id = &self.id;
        let log = std::fs::File::create(opts.logs.join(format!("{id}-{}.log", self.restarts)))?;
        let mut command = match &self.netns {
            Some(ns) => {
                let mut c = Command::new("ip");
                c.args(ns.exec_prefix()).arg(&opts.planner_bin);
                c
            }
            None => Command::new(&opts.planner_bin),
        };
        command
            .args(["serve", "--prefix", &opts.prefix, "--id", id])
            .args([
                "-m",
                "client",
                "-e",
                &self.router,
                "--no-multicast-scouting",
            ])
            .stdout(Stdio::null())
            .stderr(log)
            .spawn()
    }

    fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    fn signal(&self, sig: &str) {
        if let Some(pid) = self.pid() {
            let _ = Command::new("kill").args([sig, &pid.to_string()]).status();
        }
    }

    /// The current instance's RSS, KiB.
    fn rss_kib(&self) -> Option<u64> {
        fleet_swarm::proc_usage(Some(self.pid()?)).map(|u| u.rss_kib)
    }

    /// Notes the current instance's figures before it goes.
    fn close_instance(&mut self) {
        let now = self.rss_kib();
        if let (Some(settled), Some(now)) = (self.settled_kib, now) {
            let lived = self.started.elapsed();
            if self.longest.is_none_or(|(l, _, _)| lived > l) {
                self.longest = Some((lived, settled, now));
            }
        }
        self.settled_kib = None;
    }

    fn kill(&mut self) {
        self.close_instance();
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for PlannerProcess {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// One robot as the run keeps it.
struct RobotRun {
    id: RobotId,
    stats: Arc<Mutex<AgentStats>>,
    faults: Arc<SensorFaults>,
    link: Arc<Link>,
    agent: RunningAgent,
    /// The patrol: start and goal, and which is next.
    legs: [[f64; 2]; 2],
    next: usize,
    leg_started: Instant,
    /// Whether the robot has held this leg's goal, and when the operator last sent it.
    confirmed: bool,
    sent: Option<Instant>,
    /// When the gate last applied a command, and how many it had then.
    applied: (u64, Instant),
}

/// The router, restartable on its ports.
struct RouterProcess {
    /// Loopback first, then one per namespace.
    endpoints: Vec<String>,
    session: Option<zenoh::Session>,
}

impl RouterProcess {
    async fn open(endpoints: &[String]) -> Result<zenoh::Session, String> {
        let args = ZenohArgs::loopback(Mode::Router, &[], endpoints);
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            match args.open().await {
                Ok(s) => return Ok(s),
                // The port may take a moment to be free again.
                Err(e) if Instant::now() < deadline => {
                    tracing::debug!(%e, "router reopening");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
                Err(e) => return Err(format!("router on {endpoints:?}: {e}")),
            }
        }
    }
}

/// Runs the chaos run; the report, or why it could not run.
pub async fn run(opts: &ChaosOptions) -> Result<ChaosReport, String> {
    std::fs::create_dir_all(&opts.logs).map_err(|e| format!("{}: {e}", opts.logs.display()))?;
    let world = World::from_toml(
        std::path::Path::new("chaos_hall"),
        fleet_sim::builtin::world("chaos_hall").ok_or("the chaos_hall world is built in")?,
    )
    .map_err(|e| e.to_string())?;
    let mut rng = ChaCha8Rng::seed_from_u64(opts.seed);
    let keys = Keys::new(&opts.prefix).map_err(|e| e.to_string())?;

    // The namespaces, where the machine allows: each planner's, each robot's link.
    let members: Vec<String> = ["p1", "p2"]
        .into_iter()
        .map(String::from)
        .chain((0..world.robots.len()).map(|i| format!("r{i}")))
        .collect();
    let (namespaces, isolation) = match opts.netns {
        NetnsUse::Off => (None, "loopback processes (namespaces off)".to_owned()),
        use_ => match Namespaces::create(&members) {
            Ok(n) => (
                Some(n),
                "network namespaces: each planner and each robot's link in its own, veth pairs to the router's; links taken down with `ip link set down`".to_owned(),
            ),
            Err(e) if use_ == NetnsUse::Auto => {
                (None, format!("loopback processes (no network namespaces here: {e}); links taken down in the robots' forwarders"))
            }
            Err(e) => return Err(format!("network namespaces: {e}")),
        },
    };
    let ns_of = |member: &str| namespaces.as_ref().and_then(|n| n.member(member)).cloned();

    // The router, on a port of its own, on loopback and on each namespace's pair.
    let port = {
        let probe = std::net::TcpListener::bind("127.0.0.1:0").map_err(|e| e.to_string())?;
        probe.local_addr().map_err(|e| e.to_string())?.port()
    };
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let upstream: std::net::SocketAddr = format!("127.0.0.1:{port}")
        .parse()
        .map_err(|e| format!("{e}"))?;
    let router_endpoint = |ns: &Netns| format!("tcp/{}", netns::router_addr(ns, port));
    let endpoints: Vec<String> = std::iter::once(endpoint.clone())
        .chain(
            namespaces
                .iter()
                .flat_map(|n| n.members.iter().map(router_endpoint)),
        )
        .collect();
    let mut router = RouterProcess {
        session: Some(RouterProcess::open(&endpoints).await?),
        endpoints,
    };

    // The planners.
    let mut planners = Vec::new();
    for id in ["p1", "p2"] {
        let netns = ns_of(id);
        let mut p = PlannerProcess {
            id: id.into(),
            router: netns.as_ref().map_or(endpoint.clone(), router_endpoint),
            netns,
            child: None,
            started: Instant::now(),
            longest: None,
            settled_kib: None,
            restarts: 0,
        };
        p.child = Some(p.spawn(opts).map_err(|e| {
            format!(
                "{}: {e} (build it: cargo build -p planner-server)",
                opts.planner_bin.display()
            )
        })?);
        planners.push(p);
    }

    // The robots: one simulator, each robot's agent on its own session through its own link.
    let sim = Arc::new(Mutex::new(Simulator::new(world.clone(), opts.seed, 0.01)));
    let clock = MonotonicClock::starting_now();
    let agent_settings = AgentSettings {
        prefix: opts.prefix.clone(),
        ..AgentSettings::default()
    };
    let mut robots = Vec::new();
    for (i, r) in world.robots.iter().enumerate() {
        let (link, upstream) = match ns_of(&format!("r{i}")) {
            Some(ns) => (
                Arc::new(Link::through(ns.clone())),
                netns::router_addr(&ns, port),
            ),
            None => (Arc::new(Link::default()), upstream),
        };
        let (robot_endpoint, _forwarder) = link::forward(upstream, link.clone())
            .await
            .map_err(|e| e.to_string())?;
        let session = ZenohArgs::loopback(Mode::Client, &[robot_endpoint], &[])
            .open()
            .await
            .map_err(|e| e.to_string())?;
        let faults = Arc::new(SensorFaults::default());
        let driver = FaultyDriver {
            sim: SimDriver::new(sim.clone(), i),
            faults: faults.clone(),
        };
        let stats = Arc::new(Mutex::new(AgentStats::default()));
        let agent = RunningAgent::spawn(
            session,
            r.id.clone(),
            driver,
            agent_settings.clone(),
            clock,
            r.goal,
            stats.clone(),
        );
        robots.push(RobotRun {
            id: r.id.clone(),
            stats,
            faults,
            link,
            agent,
            legs: [[r.start.x_m, r.start.y_m], r.goal],
            next: 1,
            leg_started: Instant::now(),
            // The first leg's goal is the world file's, which the agent starts with.
            confirmed: false,
            sent: Some(Instant::now()),
            applied: (0, Instant::now()),
        });
    }

    // The operator: sets each next goal, and sends the garbage.
    let operator = ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&endpoint), &[])
        .open()
        .await
        .map_err(|e| e.to_string())?;
    let real_frames: Arc<Mutex<BTreeMap<String, Vec<u8>>>> = Arc::default();
    let frames = real_frames.clone();
    let _capture = operator
        .declare_subscriber(format!("{}/*/*", opts.prefix))
        .callback(move |sample| {
            lock_unpoisoned(&frames).insert(
                sample.key_expr().to_string(),
                sample.payload().to_bytes().to_vec(),
            );
        })
        .await
        .map_err(|e| e.to_string())?;

    let started = Instant::now();
    let own_rss_start = crate::fuzz::rss_kib().map(|(now, _)| now);
    let mut report = ChaosReport {
        hold_ms: agent_settings.hold_ms,
        isolation,
        ..ChaosReport::default()
    };
    let mut next_fault = started + Duration::from_secs(15);
    let mut pending: Vec<(Instant, Pending)> = Vec::new();
    let mut active: Vec<usize> = Vec::new();
    let mut collided = vec![false; robots.len()];
    let mut last_sample = Instant::now();
    let mut order: Vec<FaultKind> = Vec::new();

    while started.elapsed() < opts.duration {
        tokio::time::sleep(SAMPLE.saturating_sub(last_sample.elapsed())).await;
        last_sample = Instant::now();
        let now = Instant::now();
        let t = now - started;

        // Settled planner memory, 10 s after each start.
        for p in &mut planners {
            if p.settled_kib.is_none() && p.started.elapsed() > Duration::from_secs(10) {
                p.settled_kib = p.rss_kib();
            }
        }

        // The truth, and each robot's state.
        let (commands, odom_poses, contacts): (Vec<(f64, f64)>, Vec<Pose2>, Vec<bool>) = {
            let s = lock_unpoisoned(&sim);
            (
                s.robots.iter().map(|r| r.command).collect(),
                s.robots.iter().map(|r| r.odom).collect(),
                s.robots.iter().map(|r| r.collided).collect(),
            )
        };
        for (i, r) in robots.iter_mut().enumerate() {
            let stats = lock_unpoisoned(&r.stats).clone();
            if stats.gate.applied > r.applied.0 {
                r.applied = (stats.gate.applied, now);
            }
            let moving = commands[i] != (0.0, 0.0);
            // A robot at either end of its lane waits for its next goal: not a fault's stop.
            let (dx, dy, _) = *lock_unpoisoned(&r.faults.odom_offset);
            let (x, y) = (odom_poses[i].x_m + dx, odom_poses[i].y_m + dy);
            let at_an_end = r
                .legs
                .iter()
                .any(|end| (x - end[0]).hypot(y - end[1]) < AT_AN_END_M);
            if moving {
                let age_ms = r.applied.1.elapsed().as_secs_f64() * 1e3;
                report.max_command_age_moving_ms = report.max_command_age_moving_ms.max(age_ms);
            }
            if contacts[i] && !collided[i] {
                collided[i] = true;
                report.contacts += 1;
                for &f in &active {
                    report.faults[f].contacts += 1;
                }
            }
            for &f in &active {
                let fault = &mut report.faults[f];
                if !fault.affected.contains(&i) {
                    continue;
                }
                // A stop is the fault's when it begins while the fault lasts or within a
                // second of its end (the hold, and a scan's way); later ones are traffic's.
                let attributable = t <= fault.end + STOP_WINDOW_AFTER;
                if !moving && !at_an_end && attributable && !fault.stopped_after.contains_key(&i) {
                    fault.stopped_after.insert(i, t - fault.start);
                }
                if moving && t >= fault.end && fault.stopped_after.contains_key(&i) {
                    fault.moving_after.entry(i).or_insert(t - fault.end);
                }
            }
            // The patrol, in the robot's own odometry frame.
            let target = r.legs[r.next];
            let arrived = (x - target[0]).hypot(y - target[1]) < ARRIVED_M;
            let lost = r.leg_started.elapsed() > LEG_TIMEOUT;
            if arrived || lost {
                if arrived {
                    report.legs_done += 1;
                } else {
                    report.legs_lost += 1;
                    for &f in &active {
                        report.faults[f].legs_lost += 1;
                    }
                    let st = &stats;
                    report.events.push(format!(
                        "{:6.1} s  leg lost: {} to {target:?}, at ({x:.2}, {y:.2}), following {:?}, holding goal {:?}, velocity {:?}, {} commands applied, {} watchdog stops",
                        t.as_secs_f64(), r.id, st.following, st.goal, st.velocity, st.gate.applied, st.gate.watchdog_stops
                    ));
                }
                r.next = 1 - r.next;
                r.leg_started = now;
                r.confirmed = false;
                r.sent = None;
            }
            // The operator, as `planner-server goal` does, sends the goal again until the
            // robot holds it (a goal sent while the router restarts is lost), and again when
            // something else took its place (a garbage frame that decoded as a goal: on a
            // fleet without credentials, any client may set one).
            let target = r.legs[r.next];
            let held = stats.goal;
            let holds = held.is_some_and(|g| (g[0] - target[0]).hypot(g[1] - target[1]) < 1e-6);
            if holds {
                r.confirmed = true;
            } else if r.sent.is_none_or(|at| at.elapsed() >= GOAL_RESEND) {
                if r.confirmed {
                    report.goals_taken_by_garbage += 1;
                    report.events.push(format!(
                        "{:6.1} s  {} held {held:?} instead of its goal {target:?}: sent again",
                        t.as_secs_f64(),
                        r.id
                    ));
                    r.confirmed = false;
                }
                let goal = planner_server::operator_goal::at(
                    r.id.clone(),
                    Some(proto::msg::GoalTarget::at(target[0], target[1])),
                    SystemTime::now(),
                );
                if let Ok(bytes) = msg::encode(&Message::Goal(goal)) {
                    let _ = operator.put(keys.goal(&r.id), bytes).await;
                }
                r.sent = Some(now);
            }
        }
        // A fault stays active (watched) until 20 s after its end.
        active.retain(|&f| t < report.faults[f].end + Duration::from_secs(20));

        // Ends of faults in progress.
        let mut due = Vec::new();
        pending.retain(|(at, p)| {
            if *at <= now {
                due.push(p.clone());
                false
            } else {
                true
            }
        });
        for p in due {
            match p {
                Pending::LinkUp(i) => robots[i].link.set_down(false)?,
                Pending::PlannerCont(k) => planners[k].signal("-CONT"),
                Pending::PlannerStart(k) => {
                    let p = &mut planners[k];
                    p.restarts += 1;
                    match p.spawn(opts) {
                        Ok(child) => {
                            p.child = Some(child);
                            p.started = Instant::now();
                        }
                        Err(e) => return Err(format!("restarting {}: {e}", p.id)),
                    }
                }
                Pending::RouterOpen => {
                    router.session = Some(RouterProcess::open(&router.endpoints).await?);
                }
            }
        }

        // The next fault.
        if now >= next_fault && t + Duration::from_secs(25) < opts.duration {
            next_fault = now + opts.fault_every;
            if order.is_empty() {
                // Every kind once per round, in a seeded order.
                order = FaultKind::ALL.to_vec();
                for k in (1..order.len()).rev() {
                    order.swap(k, rng.random_range(0..=k));
                }
            }
            let kind = order.pop().unwrap_or(FaultKind::Garbage);
            let robot = rng.random_range(0..robots.len());
            let planner = rng.random_range(0..planners.len());
            let following = |p: &PlannerProcess| -> Vec<usize> {
                robots
                    .iter()
                    .enumerate()
                    .filter(|(_, r)| {
                        lock_unpoisoned(&r.stats)
                            .following
                            .as_ref()
                            .map(|f| f.as_str())
                            == Some(p.id.as_str())
                    })
                    .map(|(i, _)| i)
                    .collect()
            };
            let (length, target, affected) = match kind {
                FaultKind::PlannerKill => {
                    let affected = following(&planners[planner]);
                    planners[planner].kill();
                    pending.push((now + RESTART_AFTER, Pending::PlannerStart(planner)));
                    (RESTART_AFTER, planners[planner].id.clone(), affected)
                }
                FaultKind::PlannerStop => {
                    let affected = following(&planners[planner]);
                    planners[planner].signal("-STOP");
                    let d = Duration::from_secs(2);
                    pending.push((now + d, Pending::PlannerCont(planner)));
                    (d, planners[planner].id.clone(), affected)
                }
                FaultKind::RouterRestart => {
                    if let Some(s) = router.session.take() {
                        let _ = s.close().await;
                    }
                    let d = Duration::from_secs(1);
                    pending.push((now + d, Pending::RouterOpen));
                    (d, "router".into(), (0..robots.len()).collect())
                }
                FaultKind::LinkDown1s | FaultKind::LinkDown5s => {
                    let d = Duration::from_secs(if kind == FaultKind::LinkDown1s { 1 } else { 5 });
                    robots[robot].link.set_down(true)?;
                    pending.push((now + d, Pending::LinkUp(robot)));
                    (d, robots[robot].id.to_string(), vec![robot])
                }
                FaultKind::LidarBlank => {
                    let d = Duration::from_secs(2);
                    let until = clock.now_ns() + d.as_nanos() as u64;
                    robots[robot]
                        .faults
                        .blank_until_ns
                        .store(until, Ordering::SeqCst);
                    (d, robots[robot].id.to_string(), vec![robot])
                }
                FaultKind::OdomJump => {
                    let mut off = lock_unpoisoned(&robots[robot].faults.odom_offset);
                    // Back and forth, so that jumps do not add up over a long run.
                    let sign = if off.0 > 0.0 { -1.0 } else { 1.0 };
                    *off = (off.0 + sign * 0.2, off.1, off.2 + sign * 0.1);
                    (Duration::ZERO, robots[robot].id.to_string(), vec![robot])
                }
                FaultKind::Garbage => {
                    let frames = lock_unpoisoned(&real_frames).clone();
                    let id = robots[robot].id.clone();
                    let mine: Vec<(String, Vec<u8>)> = [
                        keys.scan(&id),
                        keys.odom(&id),
                        keys.cmd(&id),
                        keys.goal(&id),
                    ]
                    .into_iter()
                    .filter_map(|k| frames.get(&k).map(|f| (k, f.clone())))
                    .collect();
                    // On a task of its own, so that the run keeps watching while it lasts.
                    let (session, seed) = (operator.clone(), rng.random::<u64>());
                    tokio::spawn(async move {
                        let mut rng = ChaCha8Rng::seed_from_u64(seed);
                        let deadline = Instant::now() + Duration::from_secs(1);
                        while !mine.is_empty() && Instant::now() < deadline {
                            let (key, frame) = &mine[rng.random_range(0..mine.len())];
                            let (_, other) = &mine[rng.random_range(0..mine.len())];
                            let max_len = 4 * frame.len().max(64);
                            let bytes = mutate(&mut rng, frame, other, Grammar::Binary, max_len);
                            let _ = session.put(key.clone(), bytes).await;
                            tokio::time::sleep(Duration::from_millis(5)).await;
                        }
                    });
                    (Duration::from_secs(1), id.to_string(), vec![robot])
                }
            };
            report.events.push(format!(
                "{:6.1} s  {} on {target} (robots {affected:?})",
                t.as_secs_f64(),
                kind.name()
            ));
            report.faults.push(Fault {
                kind,
                start: t,
                end: t + length,
                target,
                affected,
                stopped_after: BTreeMap::new(),
                moving_after: BTreeMap::new(),
                contacts: 0,
                legs_lost: 0,
            });
            active.push(report.faults.len() - 1);
        }
    }
    report.duration = started.elapsed();

    // The legs under way at the end that have overrun are lost too.
    for r in &robots {
        if r.leg_started.elapsed() > LEG_TIMEOUT {
            report.legs_lost += 1;
        }
    }
    for f in &report.faults {
        if f.longest_recovery().is_none() {
            for i in f
                .stopped_after
                .keys()
                .filter(|i| !f.moving_after.contains_key(i))
            {
                let id = robots[*i].id.to_string();
                if !report.never_recovered.contains(&id) {
                    report.never_recovered.push(id);
                }
            }
        }
    }

    // Memory, then everything down.
    if let (Some(start), Some((end, _))) = (own_rss_start, crate::fuzz::rss_kib()) {
        report
            .rss_kib
            .push(("robots and router (this process)".into(), start, end));
    }
    for p in &mut planners {
        p.close_instance();
        if let Some((lived, settled, end)) = p.longest {
            report.rss_kib.push((
                format!(
                    "planner {} (its longest-lived instance, {:.0} s)",
                    p.id,
                    lived.as_secs_f64()
                ),
                settled,
                end,
            ));
        }
        p.signal("-CONT");
        p.kill();
    }
    for r in robots {
        if let Err(e) = r.agent.stop(Duration::from_secs(10)).await {
            report.panics.push(format!("agent {}: {e}", r.id));
        }
    }
    let _ = operator.close().await;
    if let Some(s) = router.session.take() {
        let _ = s.close().await;
    }
    for entry in std::fs::read_dir(&opts.logs)
        .map_err(|e| e.to_string())?
        .flatten()
    {
        let text = std::fs::read_to_string(entry.path()).unwrap_or_default();
        for line in text.lines().filter(|l| l.contains("panicked")) {
            report
                .panics
                .push(format!("{}: {line}", entry.file_name().to_string_lossy()));
        }
    }
    Ok(report)
}

/// What a fault still has to do when its time comes.
#[derive(Clone, Debug)]
enum Pending {
    LinkUp(usize),
    PlannerCont(usize),
    PlannerStart(usize),
    RouterOpen,
}
