//! What the binary prints when it exits, built from the counters: `run`'s summary (the agent's
//! lines, then the ros2 or tb3 driver's; or one JSON object with `--json`), `tb3-sim`'s and
//! `tb3-emulate`'s. The lines are the interface scripts and people read, so their words and
//! numbers are kept here, one function each, and pinned by the tests below.

use crate::drivers::DriverCounters;
use crate::record::RecordSummary;
use crate::ros2::driver::Ros2Stats;
use crate::ros2::tb3_sim::Tb3SimStats;
use crate::tb3::driver::Tb3Stats;
use agent_core::agent::AgentSummary;
use proto::RobotId;

/// `run`'s exit summary: the agent's counts and latency, and its driver's own counters.
#[derive(Clone, Debug, PartialEq)]
pub struct RunSummary {
    pub agent: AgentSummary,
    /// The ros2 driver's counters, with `--driver ros2`.
    pub ros2: Option<Ros2Stats>,
    /// The tb3 driver's counters, with `--driver tb3`.
    pub tb3: Option<Tb3Stats>,
    /// What `--record` wrote.
    pub recording: Option<RecordSummary>,
}

impl RunSummary {
    pub fn new(agent: AgentSummary, driver: DriverCounters) -> Self {
        Self {
            agent,
            ros2: driver.ros2,
            tb3: driver.tb3,
            recording: None,
        }
    }

    /// With what `--record` wrote: one more line, or `recording` in the JSON.
    pub fn with_recording(self, recording: Option<RecordSummary>) -> Self {
        Self { recording, ..self }
    }

    /// The text summary: the agent's two lines, then one line per driver counters present.
    pub fn lines(&self) -> Vec<String> {
        let robot = &self.agent.robot;
        let mut lines = agent_lines(&self.agent).to_vec();
        lines.extend(self.ros2.as_ref().map(|r| ros2_line(robot, r)));
        lines.extend(self.tb3.as_ref().map(|t| tb3_line(robot, t)));
        lines.extend(self.recording.as_ref().map(|r| record_line(robot, r)));
        lines
    }

    /// The `--json` summary: [`AgentSummary`]'s fields, and the driver's counters under
    /// `ros2` or `tb3`, and what `--record` wrote under `recording`.
    pub fn to_json(&self) -> serde_json::Result<serde_json::Value> {
        let mut v = serde_json::to_value(&self.agent)?;
        if let (Some(r), Some(o)) = (&self.ros2, v.as_object_mut()) {
            o.insert("ros2".into(), serde_json::to_value(r)?);
        }
        if let (Some(t), Some(o)) = (&self.tb3, v.as_object_mut()) {
            o.insert("tb3".into(), serde_json::to_value(t)?);
        }
        if let (Some(r), Some(o)) = (&self.recording, v.as_object_mut()) {
            o.insert("recording".into(), serde_json::to_value(r)?);
        }
        Ok(v)
    }
}

/// The agent's lines, whatever the driver: what it published and what the gate did with the
/// commands, then the scan-to-command latency.
pub fn agent_lines(summary: &AgentSummary) -> [String; 2] {
    let robot = &summary.robot;
    let g = &summary.gate;
    [
        format!(
            "{robot}: {} scans published, {} commands applied, {} rejected (late {}, stale {}, duplicate {}, undecodable {}), {} watchdog stops",
            summary.scans_published,
            g.applied,
            summary.rejected,
            g.late,
            g.stale,
            g.duplicate,
            g.undecodable,
            g.watchdog_stops
        ),
        format!(
            "{robot}: scan published to command received, {} commands: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            summary.latency_samples,
            summary.latency_p50_ms,
            summary.latency_p99_ms,
            summary.latency_max_ms
        ),
    ]
}

/// The ros2 driver's line: the robot's topics in and out, and the last problem if any.
pub fn ros2_line(robot: &str, r: &Ros2Stats) -> String {
    format!(
        "{robot}: ROS 2: {} scans in ({} undecodable, {} refused, {} held back without fresh odometry), {} odometry in ({} undecodable, {} refused), {} cmd_vel out ({} failed){}",
        r.scans_received,
        r.scans_undecodable,
        r.scans_refused,
        r.scans_without_odometry,
        r.odom_received,
        r.odom_undecodable,
        r.odom_refused,
        r.cmd_vel_published,
        r.cmd_vel_failed,
        last_problem(&r.last_problem)
    )
}

/// The tb3 driver's line: the board, its link, the LiDAR stream, and the last problem if any.
pub fn tb3_line(robot: &str, t: &Tb3Stats) -> String {
    let o = &t.opencr;
    let l = &t.lidar;
    format!(
        "{robot}: TurtleBot3: battery {:.2} V, {} sensor reads, {} heartbeats, {} cmd_vel writes; OpenCR link {} answered, {} retries, {} timeouts, {} device errors, {} bytes skipped; LiDAR {} revolutions ({} partial), {} packets, {} bad, {} bytes skipped; {} scans held back without fresh odometry{}",
        t.battery_v,
        t.sensor_reads,
        t.heartbeats,
        t.cmd_vel_writes,
        o.answered,
        o.retries,
        o.timeouts,
        o.device_errors,
        o.bytes_skipped,
        l.revolutions,
        l.partial_revolutions,
        l.packets,
        l.bad_packets,
        l.bytes_skipped,
        t.scans_without_odometry,
        last_problem(&t.last_problem)
    )
}

/// `--record`'s line: the messages and files written, what the loop dropped and what handing
/// the events over cost it.
pub fn record_line(robot: &str, r: &RecordSummary) -> String {
    let files: Vec<String> = r.files.iter().map(|p| p.display().to_string()).collect();
    let per_event_us = if r.events > 0 {
        r.loop_cost_total_us / r.events as f64
    } else {
        0.0
    };
    format!(
        "{robot}: recorded {} messages in {} ({} events dropped); the loop spent {per_event_us:.1} µs per event on it (max {:.1} µs)",
        r.messages,
        files.join(", "),
        r.dropped,
        r.loop_cost_max_us
    )
}

fn last_problem(problem: &Option<String>) -> String {
    problem
        .as_ref()
        .map(|p| format!("; last problem: {p}"))
        .unwrap_or_default()
}

/// `tb3-sim`'s two lines: what the simulated robot published and received, how close it came,
/// then the scan-to-`cmd_vel` latency as the robot saw it.
pub fn tb3_sim_lines(robot: &RobotId, s: &Tb3SimStats) -> [String; 2] {
    let (p50, p99, max) = s.scan_to_cmd_vel_p50_p99_max_ns();
    [
        format!(
            "{robot} (simulated TurtleBot3): {} scans, {} odometry, {} cmd_vel received ({} dropped); {}; closest approach {:.3} m over {:.2} m driven",
            s.scans_published,
            s.odom_published,
            s.cmd_vel_received,
            s.cmd_vel_undecodable,
            contact(s.collided),
            s.min_clearance_m,
            s.path_length_m
        ),
        format!(
            "{robot} (simulated TurtleBot3): scan published to the next cmd_vel received, {} scans: p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            s.scan_to_cmd_vel_ns.len(),
            p50 as f64 * 1e-6,
            p99 as f64 * 1e-6,
            max as f64 * 1e-6
        ),
    ]
}

/// `tb3-emulate`'s line: how the emulated robot fared and what its board and LiDAR did.
#[cfg(feature = "emulator")]
pub fn tb3_emulator_line(robot: &str, s: &tb3_emulator::EmulatorState) -> String {
    format!(
        "{robot} (emulated TurtleBot3): {}; closest approach {:.3} m over {:.2} m driven in {:.1} s; {} instructions answered ({} refused, {} bad bytes from the host), {} cmd_vel writes, {} heartbeat changes, {} watchdog stops, {} LiDAR revolutions sent",
        contact(s.collided),
        s.min_clearance_m,
        s.path_length_m,
        s.time_s,
        s.instructions_answered,
        s.instructions_refused,
        s.bad_bytes_from_host,
        s.cmd_vel_writes,
        s.heartbeat_changes,
        s.watchdog_stops,
        s.lidar_revolutions_sent
    )
}

fn contact(collided: bool) -> &'static str {
    if collided {
        "CONTACT"
    } else {
        "no contact"
    }
}

#[cfg(test)]
mod tests;
