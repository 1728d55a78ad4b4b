//! `robot-agent scan --driver ros2|tb3` against the emulators the project tests its drivers
//! on: `tb3-sim` (a TurtleBot3 on ROS 2 over Zenoh, its own router on a free loopback port)
//! and the TurtleBot3 emulator's pseudo-terminals. A noise-free world, so that the scan each
//! emulator was told to return is the simulator's ray cast at the robot's start, which
//! `scan --driver sim` gives.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

const WORLD: &str = r#"
name = "box"
[lidar]
beams = 360
range_min = 0.12
range_max = 3.5
rate_hz = 5.0
noise_std = 0.0
[[obstacles]]
kind = "rect"
center = [1.0, 0.0]
size = [0.2, 1.2]
[[obstacles]]
kind = "rect"
center = [0.0, 1.4]
size = [2.5, 0.1]
[[robots]]
id = "tb3_0"
start = [0.1, -0.2, 0.3]
goal = [0.5, 0.5]
"#;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_robot-agent"))
}

fn ok_json(out: Output) -> Value {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("a scan file")
}

/// The world file in `dir`, and what `scan --driver sim` captures in it at the start.
fn world_and_expected(dir: &Path) -> (PathBuf, Value) {
    let world = dir.join("box.toml");
    std::fs::write(&world, WORLD).expect("world written");
    let w = world.display().to_string();
    let expected = ok_json(
        bin()
            .args(["scan", "--driver", "sim", "--world", &w, "--robot", "tb3_0"])
            .output()
            .expect("runs"),
    );
    (world, expected)
}

/// A range of a scan file: `None` for no return (null, 0 or NaN as the driver wrote it).
fn range(v: &Value) -> Option<f64> {
    v.as_f64().filter(|r| r.is_finite() && *r > 0.0)
}

/// `got` is the scan `expected` describes: the same beams and returns within `tol_m`, taken
/// at the same pose (within `pose_tol`).
fn assert_same_scan(got: &Value, expected: &Value, tol_m: f64, pose_tol: f64) {
    for key in ["angle_min", "angle_increment"] {
        let (g, e) = (
            got[key].as_f64().expect(key),
            expected[key].as_f64().expect(key),
        );
        assert!((g - e).abs() < 1e-6, "{key}: {g} vs {e}");
    }
    let (g, e) = (
        got["ranges"].as_array().expect("ranges"),
        expected["ranges"].as_array().expect("ranges"),
    );
    assert_eq!(g.len(), e.len(), "beams");
    let mut returns = 0;
    for (i, (g, e)) in g.iter().zip(e).enumerate() {
        match (range(g), range(e)) {
            (None, None) => {}
            (Some(g), Some(e)) => {
                returns += 1;
                assert!((g - e).abs() <= tol_m, "beam {i}: {g} vs {e}");
            }
            other => panic!("beam {i}: {other:?}"),
        }
    }
    assert!(returns > 50, "the obstacles are in view: {returns} returns");
    for key in ["pose", "sensor_offset"] {
        for (g, e) in got[key]
            .as_array()
            .expect(key)
            .iter()
            .zip(expected[key].as_array().expect(key))
        {
            let (g, e) = (g.as_f64().expect("x"), e.as_f64().expect("x"));
            assert!((g - e).abs() <= pose_tol, "{key}: {got} vs {expected}");
        }
    }
}

/// Kills the child when the test ends.
struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn a_scan_from_the_ros2_driver_is_the_one_tb3_sim_publishes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (world, expected) = world_and_expected(dir.path());
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let w = world.display().to_string();
    let _robot = Child(
        bin()
            .args([
                "tb3-sim",
                "--world",
                &w,
                "--robot",
                "tb3_0",
                "--ros-listen",
                &endpoint,
            ])
            .stdout(Stdio::null())
            .spawn()
            .expect("tb3-sim starts"),
    );
    // The router is up once it takes a connection.
    let start = std::time::Instant::now();
    while std::net::TcpStream::connect(("127.0.0.1", port)).is_err() {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "tb3-sim never listened"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let got = ok_json(
        bin()
            .args([
                "scan",
                "--driver",
                "ros2",
                "--ros-connect",
                &endpoint,
                "--initial-pose=0.1,-0.2,0.3",
                "--timeout-s",
                "20",
            ])
            .output()
            .expect("runs"),
    );
    // CDR carries the ray cast's f32 ranges as they are.
    assert_same_scan(&got, &expected, 1e-6, 1e-6);

    // Nothing there: the timeout names what it waited for.
    let out = bin()
        .args([
            "scan",
            "--driver",
            "ros2",
            "--ros-connect",
            &endpoint,
            "--ros-namespace",
            "/nobody",
            "--timeout-s",
            "1",
        ])
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("within 1 s") && err.contains("/nobody") && err.contains(&endpoint),
        "{err}"
    );
}

#[test]
fn a_scan_from_the_tb3_driver_is_the_one_the_emulated_lidar_sends() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (world, expected) = world_and_expected(dir.path());
    let w = fleet_sim::world::World::open(&world).expect("world");
    let emulator = tb3_emulator::Tb3Emulator::start(
        w,
        0,
        tb3_emulator::EmulatorSettings {
            calibration_ms: 20,
            ..Default::default()
        },
    )
    .expect("emulator");
    let settings = dir.path().join("agent.toml");
    std::fs::write(&settings, "[tb3]\ngyro_calibration_s = 0.05\n").expect("settings");
    let got = ok_json(
        bin()
            .args([
                "scan",
                "--driver",
                "tb3",
                "--settings",
                &settings.display().to_string(),
                "--opencr",
                &emulator.opencr_path().display().to_string(),
                "--lidar",
                &emulator.lidar_path().display().to_string(),
                "--initial-pose=0.1,-0.2,0.3",
                "--timeout-s",
                "20",
            ])
            .output()
            .expect("runs"),
    );
    // The LDS-01 sends whole millimetres; the wheels have not turned.
    assert_same_scan(&got, &expected, 0.0011, 1e-6);
    drop(emulator);
}
