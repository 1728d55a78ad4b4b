use super::*;
use agent_core::gate::GateStats;

/// Every counter a different number, so that a line naming the wrong one shows.
fn agent() -> AgentSummary {
    AgentSummary {
        robot: "tb3_0".into(),
        scans_published: 101,
        odom_published: 102,
        gate: GateStats {
            applied: 90,
            late: 1,
            stale: 2,
            duplicate: 3,
            undecodable: 4,
            watchdog_stops: 5,
            other_planner: 6,
            ..Default::default()
        },
        following: Some("planner_a".into()),
        rejected: 16,
        latency_p50_ms: 1.234,
        latency_p99_ms: 5.678,
        latency_max_ms: 9.999,
        latency_samples: 90,
        nominal: Default::default(),
        nominal_latency_p50_ms: 0.0,
        nominal_latency_p99_ms: 0.0,
    }
}

fn ros2() -> Ros2Stats {
    Ros2Stats {
        scans_received: 11,
        scans_undecodable: 12,
        scans_refused: 13,
        scans_without_odometry: 14,
        odom_received: 15,
        odom_undecodable: 16,
        odom_refused: 17,
        cmd_vel_published: 18,
        cmd_vel_failed: 19,
        cmd_in_received: 20,
        cmd_in_undecodable: 21,
        goals_received: 22,
        goals_refused: 23,
        cancels_received: 24,
        tf_map_applied: 25,
        tf_refused: 26,
        tf_static_taken: 27,
        mount_from_tf: None,
        scans_without_map: 28,
        diagnostics_published: 29,
        last_problem: None,
    }
}

fn tb3() -> Tb3Stats {
    let mut t = Tb3Stats {
        battery_v: 11.987,
        sensor_reads: 21,
        heartbeats: 22,
        cmd_vel_writes: 23,
        scans_without_odometry: 24,
        last_problem: Some("LiDAR silent".into()),
        ..Default::default()
    };
    t.opencr.answered = 31;
    t.opencr.retries = 32;
    t.opencr.timeouts = 33;
    t.opencr.device_errors = 34;
    t.opencr.bytes_skipped = 35;
    t.lidar.revolutions = 41;
    t.lidar.partial_revolutions = 42;
    t.lidar.packets = 43;
    t.lidar.bad_packets = 44;
    t.lidar.bytes_skipped = 45;
    t
}

#[test]
fn the_sim_summary_names_the_gates_counters_and_the_latency() {
    let s = RunSummary::new(agent(), DriverCounters::default());
    assert_eq!(
        s.lines(),
        [
            "tb3_0: 101 scans published, 90 commands applied, 16 rejected (late 1, stale 2, duplicate 3, undecodable 4), 5 watchdog stops",
            "tb3_0: scan published to command received, 90 commands: p50 1.23 ms, p99 5.68 ms, max 10.00 ms",
        ]
    );
    let v = s.to_json().expect("serialises");
    assert_eq!(v["robot"], "tb3_0");
    assert_eq!(v["gate"]["late"], 1);
    assert_eq!(v["rejected"], 16);
    assert_eq!(v["latency_samples"], 90);
    assert!(v.get("ros2").is_none() && v.get("tb3").is_none(), "{v}");
}

#[test]
fn the_ros2_summary_adds_the_topics_counters() {
    let mut r = ros2();
    let s = RunSummary::new(
        agent(),
        DriverCounters {
            ros2: Some(r.clone()),
            tb3: None,
        },
    );
    let lines = s.lines();
    assert_eq!(lines.len(), 3);
    assert_eq!(
        lines[2],
        "tb3_0: ROS 2: 11 scans in (12 undecodable, 13 refused, 14 held back without fresh odometry), 15 odometry in (16 undecodable, 17 refused), 18 cmd_vel out (19 failed)"
    );
    r.last_problem = Some("odom: bad CDR".into());
    assert!(ros2_line("tb3_0", &r).ends_with("(19 failed); last problem: odom: bad CDR"));
    let v = s.to_json().expect("serialises");
    assert_eq!(v["ros2"]["scans_without_odometry"], 14);
    assert_eq!(v["ros2"]["cmd_vel_failed"], 19);
    assert_eq!(
        v["scans_published"], 101,
        "the agent's fields stay at the top"
    );
    assert!(v.get("tb3").is_none(), "{v}");
}

#[test]
fn the_tb3_summary_adds_the_board_and_the_lidar() {
    let s = RunSummary::new(
        agent(),
        DriverCounters {
            ros2: None,
            tb3: Some(tb3()),
        },
    );
    let lines = s.lines();
    assert_eq!(lines.len(), 3);
    assert_eq!(
        lines[2],
        "tb3_0: TurtleBot3: battery 11.99 V, 21 sensor reads, 22 heartbeats, 23 cmd_vel writes; OpenCR link 31 answered, 32 retries, 33 timeouts, 34 device errors, 35 bytes skipped; LiDAR 41 revolutions (42 partial), 43 packets, 44 bad, 45 bytes skipped; 24 scans held back without fresh odometry; last problem: LiDAR silent"
    );
    let v = s.to_json().expect("serialises");
    assert_eq!(v["tb3"]["opencr"]["timeouts"], 33);
    assert_eq!(v["tb3"]["lidar"]["partial_revolutions"], 42);
    assert_eq!(v["tb3"]["last_problem"], "LiDAR silent");
    assert!(v.get("ros2").is_none(), "{v}");
}

#[test]
fn the_tb3_sim_summary_names_contact_and_latency() {
    let robot = RobotId::new("tb3_1").expect("valid id");
    let mut s = Tb3SimStats::default();
    s.scans_published = 50;
    s.odom_published = 60;
    s.cmd_vel_received = 70;
    s.cmd_vel_undecodable = 2;
    s.min_clearance_m = 0.12345;
    s.path_length_m = 3.456;
    s.scan_to_cmd_vel_ns.extend([2_000_000, 4_000_000]);
    let [first, second] = tb3_sim_lines(&robot, &s);
    assert_eq!(
        first,
        "tb3_1 (simulated TurtleBot3): 50 scans, 60 odometry, 70 cmd_vel received (2 dropped); no contact; closest approach 0.123 m over 3.46 m driven"
    );
    assert!(
        second.starts_with("tb3_1 (simulated TurtleBot3): scan published to the next cmd_vel received, 2 scans: p50 "),
        "{second}"
    );
    assert!(second.contains(", max 4.00 ms"), "{second}");
    s.collided = true;
    assert!(tb3_sim_lines(&robot, &s)[0].contains("; CONTACT; "));
}

#[cfg(feature = "emulator")]
#[test]
fn the_emulator_summary_names_its_counters() {
    let s = tb3_emulator::EmulatorState {
        time_s: 12.34,
        pose: proto::Pose2::default(),
        collided: false,
        min_clearance_m: 0.5,
        path_length_m: 1.25,
        torque_enabled: false,
        commanded_mps_radps: (0.0, 0.0),
        last_moving_at: None,
        heartbeat_changes: 7,
        watchdog_stops: 1,
        calibrations: 1,
        instructions_answered: 300,
        instructions_refused: 2,
        bad_bytes_from_host: 3,
        lidar_running: false,
        lidar_revolutions_sent: 60,
        lidar_start_commands: 1,
        lidar_stop_commands: 1,
        cmd_vel_writes: 40,
        wheel_ticks: [0, 0],
        opencr_bytes_dropped: 0,
        lidar_bytes_dropped: 0,
    };
    assert_eq!(
        tb3_emulator_line("tb3_0", &s),
        "tb3_0 (emulated TurtleBot3): no contact; closest approach 0.500 m over 1.25 m driven in 12.3 s; 300 instructions answered (2 refused, 3 bad bytes from the host), 40 cmd_vel writes, 7 heartbeat changes, 1 watchdog stops, 60 LiDAR revolutions sent"
    );
}
