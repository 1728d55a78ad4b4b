//! `run --record`: what the robot saw and did, as an MCAP recording ([`fleet_record`]), in the
//! channels and types the planner's recordings use where they mean the same. Per robot
//! `<robot>`:
//! - `/<robot>/agent` (JSON, schema [`AGENT_SCHEMA`]), once, first: the driver, the gate's
//!   hold and age limit, the LiDAR's mount;
//! - `/<robot>/scan` (`sensor_msgs/msg/LaserScan`): every scan published, in
//!   `<robot>/base_scan`;
//! - `/<robot>/odom` (`nav_msgs/msg/Odometry`): every odometry published, world frame;
//! - `/tf` (`tf2_msgs/msg/TFMessage`): `world -> <robot>/base_footprint` at each scan's stamp,
//!   and the LiDAR's mount;
//! - `/<robot>/cmd_vel` (`geometry_msgs/msg/Twist`): the velocity given to the base, each time
//!   it changes: an applied command, a watchdog stop, the stop on the way out (so one message
//!   per applied command, per watchdog stop, and one last stop);
//! - `/<robot>/gate` (JSON, schema [`GATE_SCHEMA`]): one message per frame received on the
//!   command key: the command, its age and deadline margin on arrival, the gate's verdict
//!   and the velocity given to the base after it.
//!
//! Times are the robot's clock (the agent's, from its start), ns, as in the planner's
//! recordings. The loop never waits for the file: it pushes each event onto a bounded queue
//! that a thread of its own empties every 50 ms ([`AgentRecorder`]); when the queue is full
//! (the disk is far slower than the loop) events are dropped and counted, never the loop
//! delayed. Files
//! rotate by size ([`fleet_record::RecordOptions`]), as `planner-server serve --record` does.

use agent_core::agent::{AgentEvent, AgentObserver, OdomReading};
use fleet_glue::lock_unpoisoned;
use fleet_record::ros as to_ros;
use fleet_record::{JsonChannel, RecordError, RecordOptions, Recording, WriteMessages};
use proto::{LaserScan, Pose2};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// The JSON schema of `/<robot>/gate`.
pub const GATE_SCHEMA: &str = r#"{
  "title": "fleet-safety command gate",
  "type": "object",
  "properties": {
    "received_ns": {"type": "integer", "description": "when the frame arrived, robot clock"},
    "verdict": {"type": "string", "description": "applied, late, stale, duplicate, wrong_robot, invalid, other_run, unpublished, too_old, other_planner, or undecodable (not a command)"},
    "planner": {"type": ["string", "null"]},
    "epoch": {"type": ["integer", "null"]},
    "scan_seq": {"type": ["integer", "null"]},
    "scan_stamp_ns": {"type": ["integer", "null"]},
    "deadline_ns": {"type": ["integer", "null"]},
    "age_ms": {"type": ["number", "null"], "description": "received_ns - scan_stamp_ns: the scan-to-command latency"},
    "deadline_margin_ms": {"type": ["number", "null"], "description": "deadline_ns - received_ns: negative when late"},
    "command_v_mps": {"type": ["number", "null"]},
    "command_omega_radps": {"type": ["number", "null"]},
    "release": {"type": ["boolean", "null"]},
    "applied_v_mps": {"type": "number", "description": "the velocity given to the base after the verdict"},
    "applied_omega_radps": {"type": "number"},
    "following": {"type": ["string", "null"], "description": "the planner the gate follows after it"}
  }
}"#;

/// The JSON schema of `/<robot>/agent`.
pub const AGENT_SCHEMA: &str = r#"{
  "title": "fleet-safety agent",
  "type": "object",
  "properties": {
    "robot": {"type": "string"},
    "driver": {"type": "string", "description": "sim, ros2 or tb3"},
    "hold_ms": {"type": "integer"},
    "max_command_age_ms": {"type": "integer"},
    "robot_from_sensor": {"type": "array", "description": "the LiDAR's mount: x_m, y_m, theta_rad"}
  }
}"#;

/// `/<robot>/agent`: latched, so that each rotated file has it.
const AGENT_CHANNEL: JsonChannel = JsonChannel {
    schema_name: "fleet_safety/Agent",
    json_schema: AGENT_SCHEMA,
    latched: true,
};

/// `/<robot>/gate`.
const GATE_CHANNEL: JsonChannel = JsonChannel {
    schema_name: "fleet_safety/GateVerdict",
    json_schema: GATE_SCHEMA,
    latched: false,
};

/// `/<robot>/agent`, as [`AGENT_SCHEMA`] describes it.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct AgentRecord {
    pub robot: String,
    pub driver: String,
    pub hold_ms: u64,
    pub max_command_age_ms: u64,
    pub robot_from_sensor: [f64; 3],
}

/// `/<robot>/gate`, as [`GATE_SCHEMA`] describes it.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct GateRow {
    pub received_ns: u64,
    pub verdict: String,
    pub planner: Option<String>,
    pub epoch: Option<u64>,
    pub scan_seq: Option<u64>,
    pub scan_stamp_ns: Option<u64>,
    pub deadline_ns: Option<u64>,
    pub age_ms: Option<f64>,
    pub deadline_margin_ms: Option<f64>,
    pub command_v_mps: Option<f64>,
    pub command_omega_radps: Option<f64>,
    pub release: Option<bool>,
    pub applied_v_mps: f64,
    pub applied_omega_radps: f64,
    pub following: Option<String>,
}

/// A signed difference `a - b` of two robot-clock times, ms.
fn diff_ms(a: u64, b: u64) -> f64 {
    (a as f64 - b as f64) * 1e-6
}

impl GateRow {
    fn of(c: &agent_core::agent::CommandEvent<'_>) -> Self {
        let cmd = c.command;
        let finite = |v: f64| v.is_finite().then_some(v);
        Self {
            received_ns: c.received_ns,
            verdict: c.verdict.map_or("undecodable", |v| v.name()).to_owned(),
            planner: cmd.map(|c| c.planner.to_string()),
            epoch: cmd.map(|c| c.epoch),
            scan_seq: cmd.map(|c| c.scan_seq),
            scan_stamp_ns: cmd.map(|c| c.scan_stamp_ns),
            deadline_ns: cmd.map(|c| c.deadline_ns),
            age_ms: cmd.map(|m| diff_ms(c.received_ns, m.scan_stamp_ns)),
            deadline_margin_ms: cmd.map(|m| diff_ms(m.deadline_ns, c.received_ns)),
            // An `invalid` command's NaN has no JSON: null.
            command_v_mps: cmd.and_then(|c| finite(c.v_mps)),
            command_omega_radps: cmd.and_then(|c| finite(c.omega_radps)),
            release: cmd.map(|c| c.release),
            applied_v_mps: c.v_mps,
            applied_omega_radps: c.omega_radps,
            following: c.following.map(ToString::to_string),
        }
    }
}

/// An event as the writer thread gets it: owned.
#[derive(Debug)]
enum Owned {
    Odometry {
        stamp_ns: u64,
        odom: OdomReading,
    },
    Scan {
        stamp_ns: u64,
        scan: LaserScan,
    },
    Gate(Box<GateRow>),
    Velocity {
        stamp_ns: u64,
        v_mps: f64,
        omega_radps: f64,
    },
}

/// What a finished recording holds.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RecordSummary {
    /// The files written, in order.
    pub files: Vec<PathBuf>,
    pub messages: u64,
    /// Events the loop dropped because the writer had fallen behind (or had stopped on an
    /// error).
    pub dropped: u64,
    /// Events handed over by the loop.
    pub events: u64,
    /// Time the loop spent handing events over, in all and at most once, µs.
    pub loop_cost_total_us: f64,
    pub loop_cost_max_us: f64,
}

/// Events the queue holds before the loop drops them: at 5 scans, 20 odometries and 5
/// commands a second, about half a minute of a stalled disk.
const QUEUE_EVENTS: usize = 1024;

/// How often the writer takes what the loop queued. The loop only pushes onto a vector
/// behind a lock the writer holds for a swap: no wake-up, no system call on the loop's side.
const WRITE_PERIOD: Duration = Duration::from_millis(50);

/// The events queued by the loop for the writer, and whether the loop is done.
#[derive(Debug, Default)]
struct Queue {
    events: Mutex<Vec<Owned>>,
    closed: AtomicBool,
    /// The writer stopped on an error.
    failed: AtomicBool,
}

/// Records the agent loop's events ([`AgentObserver`]) on a thread of its own.
#[derive(Debug)]
pub struct AgentRecorder {
    queue: Arc<Queue>,
    worker: JoinHandle<Result<(Vec<PathBuf>, u64), RecordError>>,
    events: AtomicU64,
    dropped: AtomicU64,
    cost_total_ns: AtomicU64,
    cost_max_ns: AtomicU64,
}

impl AgentRecorder {
    /// Starts recording to `path` (rotated files beside it), `/<robot>/agent` written first.
    /// The file is created here, so that a bad path fails before the agent starts.
    pub fn start(
        path: &Path,
        options: RecordOptions,
        agent: &AgentRecord,
    ) -> Result<Self, RecordError> {
        let mut recording = Recording::create(path, options)?;
        let robot = agent.robot.clone();
        recording.write_json(&format!("/{robot}/agent"), AGENT_CHANNEL, 0, agent)?;
        let [x, y, theta] = agent.robot_from_sensor;
        let mount = Pose2::new(x, y, theta);
        let queue = Arc::new(Queue::default());
        let events = queue.clone();
        let worker = std::thread::Builder::new()
            .name("record".into())
            .spawn(move || write_events(recording, &robot, &mount, &events))
            .map_err(|source| RecordError::Create {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(Self {
            queue,
            worker,
            events: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            cost_total_ns: AtomicU64::new(0),
            cost_max_ns: AtomicU64::new(0),
        })
    }

    /// Writes what is queued and ends the recording.
    pub fn finish(self) -> Result<RecordSummary, RecordError> {
        let Self {
            queue,
            worker,
            events,
            dropped,
            cost_total_ns,
            cost_max_ns,
        } = self;
        queue.closed.store(true, Ordering::Release);
        let (files, messages) = worker.join().unwrap_or_else(|panic| {
            std::panic::resume_unwind(panic);
        })?;
        Ok(RecordSummary {
            files,
            messages,
            dropped: dropped.into_inner(),
            events: events.into_inner(),
            loop_cost_total_us: cost_total_ns.into_inner() as f64 * 1e-3,
            loop_cost_max_us: cost_max_ns.into_inner() as f64 * 1e-3,
        })
    }
}

impl AgentObserver for AgentRecorder {
    fn on_event(&self, event: &AgentEvent<'_>) {
        let start = Instant::now();
        let owned = match *event {
            AgentEvent::Odometry { stamp_ns, odom, .. } => Owned::Odometry {
                stamp_ns,
                odom: *odom,
            },
            AgentEvent::Scan { stamp_ns, scan, .. } => Owned::Scan {
                stamp_ns,
                scan: scan.clone(),
            },
            AgentEvent::Command(ref c) => Owned::Gate(Box::new(GateRow::of(c))),
            AgentEvent::Velocity {
                stamp_ns,
                v_mps,
                omega_radps,
                ..
            } => Owned::Velocity {
                stamp_ns,
                v_mps,
                omega_radps,
            },
        };
        self.events.fetch_add(1, Ordering::Relaxed);
        let mut queued = lock_unpoisoned(&self.queue.events);
        if self.queue.failed.load(Ordering::Relaxed) {
            // The writer stopped on an error, which it has logged.
            drop(queued);
            self.dropped.fetch_add(1, Ordering::Relaxed);
        } else if queued.len() >= QUEUE_EVENTS {
            drop(queued);
            if self.dropped.fetch_add(1, Ordering::Relaxed) == 0 {
                tracing::warn!("recording: the writer has fallen behind; events are dropped (counted in the summary)");
            }
        } else {
            queued.push(owned);
        }
        let ns = u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.cost_total_ns.fetch_add(ns, Ordering::Relaxed);
        self.cost_max_ns.fetch_max(ns, Ordering::Relaxed);
    }
}

/// The writer thread: every event into `recording` until the loop's end, or the first error
/// (logged, and returned by [`AgentRecorder::finish`]).
fn write_events(
    mut recording: Recording,
    robot: &str,
    mount: &Pose2,
    queue: &Queue,
) -> Result<(Vec<PathBuf>, u64), RecordError> {
    let (scan_topic, odom_topic, cmd_topic, gate_topic) = (
        format!("/{robot}/scan"),
        format!("/{robot}/odom"),
        format!("/{robot}/cmd_vel"),
        format!("/{robot}/gate"),
    );
    let mut pose = Pose2::default();
    let mut batch = Vec::with_capacity(QUEUE_EVENTS);
    loop {
        // Whatever the loop queued before it closed the queue is in this last batch.
        let last = queue.closed.load(Ordering::Acquire);
        std::mem::swap(&mut *lock_unpoisoned(&queue.events), &mut batch);
        for event in batch.drain(..) {
            let written = match event {
                Owned::Odometry { stamp_ns, odom } => {
                    pose = odom.pose;
                    recording.write_ros(
                        &odom_topic,
                        stamp_ns,
                        &to_ros::odometry(
                            robot,
                            stamp_ns,
                            &odom.pose,
                            odom.v_mps,
                            odom.omega_radps,
                        ),
                    )
                }
                // The scan's own odometry came just before it, of the same stamp.
                Owned::Scan { stamp_ns, scan } => recording
                    .write_ros(
                        &scan_topic,
                        stamp_ns,
                        &to_ros::scan(robot, stamp_ns, &scan, 0.0),
                    )
                    .and_then(|()| {
                        recording.write_ros(
                            "/tf",
                            stamp_ns,
                            &to_ros::transforms(robot, stamp_ns, &pose, mount),
                        )
                    }),
                Owned::Gate(row) => {
                    recording.write_json(&gate_topic, GATE_CHANNEL, row.received_ns, &*row)
                }
                Owned::Velocity {
                    stamp_ns,
                    v_mps,
                    omega_radps,
                } => recording.write_ros(
                    &cmd_topic,
                    stamp_ns,
                    &ros_msgs::msgs::Twist::planar(v_mps, omega_radps),
                ),
            };
            if let Err(e) = written {
                tracing::warn!(error = %e, "recording stopped");
                // Whatever reached the file stays readable up to its last chunk; the loop
                // drops (and counts) what comes.
                queue.failed.store(true, Ordering::Release);
                let _ = recording.finish();
                return Err(e);
            }
        }
        if last {
            break;
        }
        std::thread::sleep(WRITE_PERIOD);
    }
    let messages = recording.messages();
    Ok((recording.finish()?, messages))
}
