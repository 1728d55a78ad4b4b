//! A load generator: many light virtual robots in one process, each with its own keys and
//! liveliness token, replaying one recorded scan to a real planner, measuring what comes
//! back; then the raw Zenoh round trip of a frame of the same size, as the floor.

use fleet_glue::status::query_status;
use fleet_glue::{declare_error, declared_key, lock_unpoisoned, TransportError, ZenohArgs};
use proto::clock::{Clock, MonotonicClock};
use proto::keys::Keys;
use proto::msg::{self, Goal, GoalTarget, Message, Odom, Scan};
use proto::stats::quantile_sorted;
use proto::{LaserScan, Pose2, RobotId};
use serde::Serialize;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What the swarm does.
#[derive(Clone, Debug, PartialEq)]
pub struct SwarmSettings {
    pub robots: usize,
    /// Scans per second per robot.
    pub rate_hz: f64,
    /// Measured time, after the warm-up.
    pub duration_s: f64,
    /// Time for the planner to find the robots and their goals before measuring.
    pub warmup_s: f64,
    pub prefix: String,
    /// Robot ids are `<id_prefix>_<n>`.
    pub id_prefix: String,
    /// Zenoh sessions the robots are spread over.
    pub sessions: usize,
    /// Round trips of the raw floor measurement, back to back.
    pub pings: usize,
    /// Round trips of the raw floor measurement one scan period apart, as one robot's scans
    /// come: an idle machine parks its threads between them, and waking them is part of the
    /// round trip a robot at `rate_hz` sees.
    pub paced_pings: usize,
    /// The planner's process, whose CPU and memory over the window are reported.
    pub planner_pid: Option<u32>,
    /// The robots stand on a square grid this far apart, m (see [`place`]): a fleet spreads
    /// over its site, and each robot's planner sees the ones near it. 0 stacks them all on
    /// one pose, where each sees all the others.
    pub spacing_m: f64,
    /// Each robot's goal lies this far ahead of it, m. The robots never move, so they never
    /// arrive; the distance matters to the plan step, whose guidance lays a grid over the
    /// box around the robot and its goal (capped in cells, coarser for far goals).
    pub goal_ahead_m: f64,
}

/// A robot announces its goal with its first scan and then every this many scans: spread
/// over the period with the scans rather than all robots at once, and again for planners
/// that join later.
const GOAL_EVERY_SCANS: u64 = 20;

impl Default for SwarmSettings {
    fn default() -> Self {
        Self {
            robots: 10,
            rate_hz: 10.0,
            duration_s: 10.0,
            warmup_s: 3.0,
            prefix: "fleet".into(),
            id_prefix: "swarm".into(),
            sessions: 4,
            pings: 500,
            paced_pings: 30,
            planner_pid: None,
            spacing_m: 10.0,
            goal_ahead_m: 3.0,
        }
    }
}

/// The figures of one swarm run.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct SwarmReport {
    pub robots: usize,
    pub rate_hz: f64,
    pub duration_s: f64,
    pub scans_sent: u64,
    pub scans_per_s: f64,
    pub commands_received: u64,
    /// Scan published to its command received.
    pub latency_p50_ms: f64,
    pub latency_p99_ms: f64,
    pub latency_max_ms: f64,
    /// Commands that arrived past their deadline, plus scans never answered.
    pub deadline_misses: u64,
    pub unanswered: u64,
    pub frame_bytes: usize,
    /// Raw Zenoh round trip of a frame of the same size (put, echo, put back; at the QoS the
    /// agent sends with), back to back on an otherwise idle fleet.
    pub raw_rtt_p50_ms: f64,
    pub raw_rtt_p99_ms: f64,
    /// The same, one scan period apart.
    pub raw_rtt_paced_p50_ms: f64,
    pub raw_rtt_paced_p99_ms: f64,
    /// Second and later answers to one scan (several planners answering one robot).
    pub duplicate_commands: u64,
    /// The longest any robot went between two commands (or from its last command to the end
    /// of the window), of the scans sent in the window.
    pub max_command_gap_ms: f64,
    /// Commands by the planner that sent them.
    pub commands_by_planner: std::collections::BTreeMap<String, u64>,
    /// The planner's use over the window (with `planner_pid`).
    pub planner: Option<WindowUsage>,
    /// The generator's own.
    pub generator: Option<WindowUsage>,
    /// What each planner's status said of the swarm's robots at the end.
    pub planners: Vec<PlannerFigures>,
}

/// A planner's figures for the swarm's robots, from its status at the end of the run. Its
/// counters run from each robot's arrival: the warm-up is included.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct PlannerFigures {
    pub planner: String,
    /// The swarm's robots this planner plans.
    pub robots_planned: usize,
    /// Scans dropped because they could not be planned in time (at the door or later).
    pub scans_shed: u64,
    /// Scans replaced by a newer one of the same robot before they were planned.
    pub scans_skipped: u64,
    /// The median over its robots of each one's median plan step, us.
    pub plan_step_median_us: f64,
}

#[derive(Debug, Default)]
struct Tally {
    latencies_ns: Vec<u64>,
    late: u64,
    duplicates: u64,
    by_planner: std::collections::BTreeMap<String, u64>,
}

/// One robot's answers: which of its recent scans were answered, when the last command
/// came, and the longest wait between two.
#[derive(Debug, Default)]
struct RobotTally {
    answered: std::collections::BTreeSet<u64>,
    last_ns: Option<u64>,
    max_gap_ns: u64,
}

/// Answered seqs a robot remembers for spotting a second answer: a planner answers within a
/// few periods or never, so older ones are forgotten and memory stays flat on long runs.
const ANSWERS_KEPT: usize = 256;

impl RobotTally {
    /// Records an answer to `seq`; false if that scan was answered before.
    fn answer(&mut self, seq: u64) -> bool {
        let first = self.answered.insert(seq);
        if self.answered.len() > ANSWERS_KEPT {
            self.answered.pop_first();
        }
        first
    }
}

/// Where robot `n` of `count` stands: on a square grid `spacing_m` apart with `origin` at
/// its first corner, all facing as `origin` does (at 0, all on `origin`).
pub fn place(origin: Pose2, n: usize, count: usize, spacing_m: f64) -> Pose2 {
    let columns = (count as f64).sqrt().ceil().max(1.0) as usize;
    let (row, column) = (n / columns, n % columns);
    Pose2::new(
        origin.x_m + spacing_m * column as f64,
        origin.y_m + spacing_m * row as f64,
        origin.theta_rad,
    )
}

/// One virtual robot's publishers.
struct RobotPublishers {
    scan: zenoh::pubsub::Publisher<'static>,
    odom: zenoh::pubsub::Publisher<'static>,
    goal: zenoh::pubsub::Publisher<'static>,
}

/// The epoch of every virtual robot's scans: the swarm measures answers, it gates nothing.
const SWARM_EPOCH: u64 = 1;

fn quantile_ms(sorted_ns: &[u64], q: f64) -> f64 {
    quantile_sorted(sorted_ns, q) as f64 * 1e-6
}

/// Runs the swarm against whatever planner serves `settings.prefix` on the network `args`
/// reaches. Every robot replays `scan`, at `pose` moved to its place on the grid.
pub async fn run_swarm(
    args: &ZenohArgs,
    settings: &SwarmSettings,
    scan: LaserScan,
    pose: Pose2,
) -> Result<SwarmReport, TransportError> {
    let keys = Keys::new(&settings.prefix).map_err(|e| TransportError::Setting {
        field: "prefix",
        value: settings.prefix.clone(),
        reason: e.to_string(),
    })?;
    let mut sessions = Vec::new();
    for _ in 0..settings.sessions.max(1) {
        sessions.push(
            args.open_with(fleet_glue::flags::BUSY_LINK_DEFAULTS)
                .await?,
        );
    }
    let clock = MonotonicClock::starting_now();
    let tally = Arc::new(Mutex::new(Tally::default()));
    // Only answers to scans sent in the measured window count.
    let window_start_ns = Arc::new(AtomicU64::new(u64::MAX));
    let mut ids = Vec::new();
    let mut keep = Vec::new();
    let mut robot_tallies = Vec::new();
    let mut publishers = Vec::new();
    for n in 0..settings.robots {
        let id = RobotId::new(format!("{}_{n}", settings.id_prefix)).map_err(|e| {
            TransportError::Setting {
                field: "id_prefix",
                value: settings.id_prefix.clone(),
                reason: e.to_string(),
            }
        })?;
        let session = &sessions[n % sessions.len()];
        let cmd_key = keys.cmd(&id);
        let (t, w) = (tally.clone(), window_start_ns.clone());
        let mine = Arc::new(Mutex::new(RobotTally::default()));
        robot_tallies.push(mine.clone());
        let sub = session
            .declare_subscriber(cmd_key.clone())
            .callback(move |sample| {
                let now_ns = clock.now_ns();
                if let Ok(Message::Command(c)) = msg::decode(&sample.payload().to_bytes()) {
                    if c.scan_stamp_ns >= w.load(Ordering::Relaxed) {
                        let first = {
                            let mut r = lock_unpoisoned(&mine);
                            if let Some(last) = r.last_ns {
                                r.max_gap_ns = r.max_gap_ns.max(now_ns.saturating_sub(last));
                            }
                            r.last_ns = Some(now_ns);
                            r.answer(c.scan_seq)
                        };
                        let mut t = lock_unpoisoned(&t);
                        *t.by_planner.entry(c.planner.to_string()).or_insert(0) += 1;
                        if first {
                            t.latencies_ns.push(now_ns.saturating_sub(c.scan_stamp_ns));
                            t.late += u64::from(now_ns > c.deadline_ns);
                        } else {
                            t.duplicates += 1;
                        }
                    }
                }
            })
            .await
            .map_err(declare_error("subscriber", &cmd_key))?;
        let alive_key = keys.alive(&id);
        let token = session
            .liveliness()
            .declare_token(alive_key.clone())
            .await
            .map_err(declare_error("liveliness token", &alive_key))?;
        // Publishers on declared keys, as the agent's own: not express, so that under load
        // zenoh batches frames (one write for many) instead of one write each.
        let publisher = |key: String| {
            let session = session.clone();
            async move {
                let declared = declared_key(&session, &key)?;
                session
                    .declare_publisher(declared)
                    .await
                    .map_err(declare_error("publisher", &key))
            }
        };
        publishers.push(RobotPublishers {
            scan: publisher(keys.scan(&id)).await?,
            odom: publisher(keys.odom(&id)).await?,
            goal: publisher(keys.goal(&id)).await?,
        });
        keep.push((sub, token));
        ids.push(id);
    }
    let poses: Vec<Pose2> = (0..ids.len())
        .map(|n| place(pose, n, ids.len(), settings.spacing_m))
        .collect();
    let goal_of = |n: usize| {
        Message::Goal(Goal {
            robot: ids[n].clone(),
            seq: 0,
            // Ahead, beyond the goal tolerance: every scan gets a moving command.
            target: Some(GoalTarget::at(
                poses[n].x_m + settings.goal_ahead_m,
                poses[n].y_m,
            )),
        })
    };
    let frame_of = |n: usize, seq: u64, stamp_ns: u64| {
        let id = &ids[n];
        let odom = Message::Odom(Odom {
            robot: id.clone(),
            seq,
            stamp_ns,
            pose: poses[n],
            v_mps: 0.0,
            omega_radps: 0.0,
            base: None,
        });
        let scan = Message::Scan(Scan {
            robot: id.clone(),
            epoch: SWARM_EPOCH,
            seq,
            stamp_ns,
            scan: scan.clone(),
            lidar_fault: None,
            nominal: None,
        });
        (msg::encode(&odom).ok(), msg::encode(&scan).ok())
    };
    let frame_bytes = frame_of(0, 0, 0).1.map_or(0, |f| f.len());

    // Scans go out round robin, spread evenly over each period.
    let period = Duration::from_secs_f64(1.0 / settings.rate_hz);
    let slot = period / settings.robots.max(1) as u32;
    let mut tick = tokio::time::interval(slot.max(Duration::from_micros(20)));
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
    let start = Instant::now();
    let warmup = Duration::from_secs_f64(settings.warmup_s);
    let end = warmup + Duration::from_secs_f64(settings.duration_s);
    let mut seq = vec![0u64; ids.len()];
    let (mut sent, mut next) = (0u64, 0usize);
    let mut window_sent = 0u64;
    let mut usage_at_start = (None, None);
    while start.elapsed() < end {
        tick.tick().await;
        let elapsed = start.elapsed();
        if elapsed >= warmup && window_start_ns.load(Ordering::Relaxed) == u64::MAX {
            window_start_ns.store(clock.now_ns(), Ordering::Relaxed);
            usage_at_start = (
                settings.planner_pid.and_then(|p| proc_usage(Some(p))),
                proc_usage(None),
            );
        }
        let n = next;
        next = (next + 1) % ids.len().max(1);
        if seq[n] % GOAL_EVERY_SCANS == 0 {
            if let Ok(bytes) = msg::encode(&goal_of(n)) {
                let _ = publishers[n].goal.put(bytes).await;
            }
        }
        let (odom, scan) = frame_of(n, seq[n], clock.now_ns());
        seq[n] += 1;
        if let (Some(odom), Some(scan)) = (odom, scan) {
            let _ = publishers[n].odom.put(odom).await;
            let _ = publishers[n].scan.put(scan).await;
            sent += 1;
            window_sent += u64::from(elapsed >= warmup);
        }
    }
    let window_end_ns = clock.now_ns();
    let window_s =
        window_end_ns.saturating_sub(window_start_ns.load(Ordering::Relaxed)) as f64 * 1e-9;
    let usage = |at_start: Option<ProcUsage>, pid: Option<u32>| {
        let end = proc_usage(pid)?;
        Some(WindowUsage::between(at_start?, end, window_s, window_sent))
    };
    let planner_usage = settings
        .planner_pid
        .and_then(|p| usage(usage_at_start.0, Some(p)));
    let generator_usage = usage(usage_at_start.1, None);
    // Stragglers.
    tokio::time::sleep(Duration::from_millis(500)).await;
    // While the robots are still there.
    let planners = planner_figures(&sessions[0], &keys, &settings.id_prefix).await;
    let mut t = std::mem::take(&mut *lock_unpoisoned(&tally));
    let window_start = window_start_ns.load(Ordering::Relaxed);
    let max_gap_ns = robot_tallies
        .iter()
        .map(|r| {
            let r = lock_unpoisoned(r);
            // A robot that went quiet before the end waited at least until then.
            let tail = window_end_ns.saturating_sub(r.last_ns.unwrap_or(window_start));
            r.max_gap_ns.max(tail)
        })
        .max()
        .unwrap_or(0);
    drop(keep);
    drop(publishers);
    t.latencies_ns.sort_unstable();
    let received = t.latencies_ns.len() as u64;
    let unanswered = window_sent.saturating_sub(received);
    let rtt = raw_round_trip(
        &sessions,
        &keys,
        frame_bytes,
        settings.pings,
        Duration::ZERO,
    )
    .await?;
    let paced_rtt = raw_round_trip(
        &sessions,
        &keys,
        frame_bytes,
        settings.paced_pings,
        Duration::from_secs_f64(1.0 / settings.rate_hz),
    )
    .await?;
    for s in sessions {
        let _ = s.close().await;
    }
    tracing::info!(sent, window_sent, received, "swarm done");
    Ok(SwarmReport {
        robots: settings.robots,
        rate_hz: settings.rate_hz,
        duration_s: settings.duration_s,
        scans_sent: window_sent,
        scans_per_s: window_sent as f64 / settings.duration_s,
        commands_received: received,
        latency_p50_ms: quantile_ms(&t.latencies_ns, 0.5),
        latency_p99_ms: quantile_ms(&t.latencies_ns, 0.99),
        latency_max_ms: quantile_ms(&t.latencies_ns, 1.0),
        deadline_misses: t.late + unanswered,
        unanswered,
        frame_bytes,
        raw_rtt_p50_ms: quantile_ms(&rtt, 0.5),
        raw_rtt_p99_ms: quantile_ms(&rtt, 0.99),
        raw_rtt_paced_p50_ms: quantile_ms(&paced_rtt, 0.5),
        raw_rtt_paced_p99_ms: quantile_ms(&paced_rtt, 0.99),
        duplicate_commands: t.duplicates,
        max_command_gap_ms: max_gap_ns as f64 * 1e-6,
        commands_by_planner: t.by_planner,
        planner: planner_usage,
        generator: generator_usage,
        planners,
    })
}

/// Asks every planner for its status and sums what it says of the robots named
/// `<id_prefix>_*`. A planner that does not answer within 2 s is left out.
async fn planner_figures(
    session: &zenoh::Session,
    keys: &Keys,
    id_prefix: &str,
) -> Vec<PlannerFigures> {
    let statuses = query_status(session, keys, Duration::from_secs(2))
        .await
        .unwrap_or_default();
    let mine = format!("{id_prefix}_");
    statuses
        .iter()
        .map(|status| {
            let robots: Vec<_> = status
                .robots
                .iter()
                .filter(|r| r.robot.as_str().starts_with(&mine))
                .collect();
            let mut medians: Vec<u64> = robots
                .iter()
                .filter(|r| r.planning && r.commands_sent > 0)
                .map(|r| r.solve_median_ns)
                .collect();
            medians.sort_unstable();
            PlannerFigures {
                planner: status.planner.to_string(),
                robots_planned: robots.iter().filter(|r| r.planning).count(),
                scans_shed: robots.iter().map(|r| r.scans_shed).sum(),
                scans_skipped: robots.iter().map(|r| r.scans_skipped).sum(),
                plan_step_median_us: quantile_sorted(&medians, 0.5) as f64 * 1e-3,
            }
        })
        .collect()
}

/// Put a frame of `bytes` from one session, echo it back from another, `pings` times with
/// `gap` between the end of one and the next; the sorted round trips, ns.
async fn raw_round_trip(
    sessions: &[zenoh::Session],
    keys: &Keys,
    bytes: usize,
    pings: usize,
    gap: Duration,
) -> Result<Vec<u64>, TransportError> {
    let (a, b) = (&sessions[0], &sessions[sessions.len() - 1]);
    let ping_key = format!("{}/swarm_floor/ping", keys.prefix());
    let pong_key = format!("{}/swarm_floor/pong", keys.prefix());
    let echo_to = b.clone();
    let pong_for_echo = pong_key.clone();
    let _echo = b
        .declare_subscriber(ping_key.clone())
        .callback(move |sample| {
            let bytes = sample.payload().to_bytes().into_owned();
            let _ = zenoh::Wait::wait(echo_to.put(pong_for_echo.as_str(), bytes));
        })
        .await
        .map_err(declare_error("subscriber", &ping_key))?;
    let pongs = a
        .declare_subscriber(pong_key.clone())
        .await
        .map_err(declare_error("subscriber", &pong_key))?;
    tokio::time::sleep(Duration::from_millis(300)).await;
    let payload = vec![0xA5u8; bytes];
    let mut out = Vec::with_capacity(pings);
    for _ in 0..pings {
        if !gap.is_zero() {
            tokio::time::sleep(gap).await;
        }
        let t0 = Instant::now();
        let _ = a.put(ping_key.as_str(), payload.clone()).await;
        if let Ok(Ok(_)) =
            tokio::time::timeout(Duration::from_millis(500), pongs.recv_async()).await
        {
            out.push(u64::try_from(t0.elapsed().as_nanos()).unwrap_or(u64::MAX));
        }
    }
    out.sort_unstable();
    Ok(out)
}

/// What a process has used, from /proc.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProcUsage {
    /// CPU seconds, user and system.
    pub cpu_s: f64,
    pub rss_kib: u64,
    pub peak_rss_kib: u64,
}

/// What process `pid` (or this process, with `None`) has used, from /proc.
pub fn proc_usage(pid: Option<u32>) -> Option<ProcUsage> {
    let dir = pid.map_or_else(|| "/proc/self".to_string(), |p| format!("/proc/{p}"));
    let stat = std::fs::read_to_string(format!("{dir}/stat")).ok()?;
    // Fields after the command name, which is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    let status = std::fs::read_to_string(format!("{dir}/status")).ok()?;
    let kib = |field: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(field))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
    };
    Some(ProcUsage {
        // USER_HZ is 100 on every Linux this runs on.
        cpu_s: ticks / 100.0,
        rss_kib: kib("VmRSS:")?,
        peak_rss_kib: kib("VmHWM:")?,
    })
}

/// What a process used over the measured window.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct WindowUsage {
    /// CPU over the window, percent of one core.
    pub cpu_percent: f64,
    /// CPU per scan sent in the window, microseconds.
    pub cpu_us_per_scan: f64,
    /// Resident memory at the window's start and end, and the peak since the process began.
    pub rss_start_kib: u64,
    pub rss_end_kib: u64,
    pub peak_rss_kib: u64,
}

impl WindowUsage {
    fn between(start: ProcUsage, end: ProcUsage, window_s: f64, scans: u64) -> Self {
        let cpu_s = (end.cpu_s - start.cpu_s).max(0.0);
        Self {
            cpu_percent: 100.0 * cpu_s / window_s.max(f64::MIN_POSITIVE),
            cpu_us_per_scan: 1e6 * cpu_s / scans.max(1) as f64,
            rss_start_kib: start.rss_kib,
            rss_end_kib: end.rss_kib,
            peak_rss_kib: end.peak_rss_kib,
        }
    }
}
