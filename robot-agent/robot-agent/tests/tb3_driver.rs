//! The tb3 driver alone on the emulator's pseudo-terminals, its agent loop played by the test:
//! when the loop goes silent the driver stops the robot itself and holds the heartbeat, and
//! when the loop comes back the robot drives only what it is asked from then on, never the
//! motion asked for before the silence.

use robot_agent::agent::Driver;
use robot_agent::base::BaseSettings;
use robot_agent::tb3::driver::{Tb3Driver, Tb3Stats};
use robot_agent::tb3::Tb3Settings;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tb3_emulator::{EmulatorSettings, EmulatorState, Tb3Emulator};

fn paper_world() -> fleet_sim::world::World {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../proto/fleet-sim/worlds/paper.toml");
    fleet_sim::world::World::from_file(&path).expect("paper world")
}

/// Turns of a 100 Hz agent loop for `for_`: `advance`, and `set_velocity` when `command` is
/// given.
fn turns(driver: &mut Tb3Driver, start: Instant, for_: Duration, command: Option<(f64, f64)>) {
    let end = Instant::now() + for_;
    while Instant::now() < end {
        let now_ns = start.elapsed().as_nanos() as u64;
        driver.advance(now_ns).expect("advances");
        if let Some((v, omega)) = command {
            driver.set_velocity(v, omega, now_ns).expect("sets");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn wait_until(emulator: &Tb3Emulator, what: &str, cond: impl Fn(&EmulatorState) -> bool) -> f64 {
    let start = Instant::now();
    while !cond(&emulator.state()) {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{what}: {:?}",
            emulator.state()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    start.elapsed().as_secs_f64()
}

/// 300 ms of loop turns asking for `command`, then waits until the board drives it.
fn drive(emulator: &Tb3Emulator, driver: &mut Tb3Driver, start: Instant, command: (f64, f64)) {
    turns(driver, start, Duration::from_millis(300), Some(command));
    wait_until(emulator, "driving", |s| s.commanded_mps_radps == command);
}

/// An emulated robot, and the driver opened on its ports (a short gyro calibration).
fn driver_on_emulator() -> (Tb3Emulator, Tb3Driver, Arc<Mutex<Tb3Stats>>) {
    let emulator = Tb3Emulator::start(
        paper_world(),
        0,
        EmulatorSettings {
            calibration_ms: 20,
            ..EmulatorSettings::default()
        },
    )
    .expect("emulator");
    let settings = Tb3Settings {
        opencr: emulator.opencr_path().display().to_string(),
        lidar: emulator.lidar_path().display().to_string(),
        gyro_calibration_s: 0.05,
        ..Tb3Settings::default()
    };
    let stats = Arc::new(Mutex::new(Tb3Stats::default()));
    let driver =
        Tb3Driver::open(&settings, &BaseSettings::default(), stats.clone()).expect("opens");
    (emulator, driver, stats)
}

#[test]
fn a_silent_agent_loop_stops_the_robot_and_its_old_motion_never_returns() {
    let (emulator, mut driver, stats) = driver_on_emulator();
    let start = Instant::now();

    drive(&emulator, &mut driver, start, (0.1, 0.0));

    // The loop stops: no advance, no command.
    let stopped_s = wait_until(&emulator, "stopped by the driver", |s| {
        s.commanded_mps_radps == (0.0, 0.0)
    });
    let held = emulator.state();
    std::thread::sleep(Duration::from_millis(200));
    let later = emulator.state();
    eprintln!("silent loop: the board was at zero {stopped_s:.3} s after the loop's last turn");
    assert!(
        stopped_s < 0.65,
        "agent_silence_ms is 200: the zero took {stopped_s:.3} s"
    );
    assert_eq!(
        later.heartbeat_changes, held.heartbeat_changes,
        "the heartbeat goes on for a silent agent: {later:?}"
    );
    assert_eq!(
        later.watchdog_stops, 0,
        "the driver's zero, not the watchdog's"
    );

    // The loop comes back, turning without a command at first: the robot stays stopped.
    turns(&mut driver, start, Duration::from_millis(400), None);
    let back = emulator.state();
    assert_eq!(
        back.commanded_mps_radps,
        (0.0, 0.0),
        "the motion asked before the silence came back: {back:?}"
    );
    assert!(
        back.heartbeat_changes > later.heartbeat_changes,
        "no heartbeat after the loop came back: {back:?}"
    );
    // A fresh command drives.
    drive(&emulator, &mut driver, start, (0.05, 0.2));
    assert_eq!(crate_stats(&stats).agent_silences, 1);

    drop(driver);
    // The emulator's drive follows its registers at its next physics step.
    std::thread::sleep(Duration::from_millis(100));
    let end = emulator.stop();
    assert_eq!(end.commanded_mps_radps, (0.0, 0.0), "{end:?}");
    assert!(!end.torque_enabled, "{end:?}");
}

fn crate_stats(stats: &Mutex<Tb3Stats>) -> Tb3Stats {
    fleet_glue::lock_unpoisoned(stats).clone()
}

/// The board's line goes quiet for 0.7 s while the agent keeps asking for the same motion:
/// the firmware's watchdog zeroes what it drives (and does not restore it), so when the
/// line comes back the driver writes the command again and the robot drives on.
#[test]
fn after_a_heartbeat_lapse_the_unchanged_command_is_written_again() {
    let (emulator, mut driver, stats) = driver_on_emulator();
    let start = Instant::now();
    drive(&emulator, &mut driver, start, (0.1, 0.0));

    emulator.faults().set_opencr_silent(true);
    turns(
        &mut driver,
        start,
        Duration::from_millis(700),
        Some((0.1, 0.0)),
    );
    let lapsed = emulator.state();
    assert_eq!(lapsed.commanded_mps_radps, (0.0, 0.0), "{lapsed:?}");
    assert!(lapsed.watchdog_stops >= 1, "{lapsed:?}");

    emulator.faults().set_opencr_silent(false);
    turns(
        &mut driver,
        start,
        Duration::from_millis(500),
        Some((0.1, 0.0)),
    );
    let back = emulator.state();
    assert_eq!(
        back.commanded_mps_radps,
        (0.1, 0.0),
        "the command was not written again after the lapse: {back:?}"
    );
    assert!(crate_stats(&stats).commands_rewritten >= 1);
    drop(driver);
    emulator.stop();
}
