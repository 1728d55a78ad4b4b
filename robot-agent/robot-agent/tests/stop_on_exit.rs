//! Any way out of the agent loop stops the base: its shutdown signal (Ctrl-C, SIGTERM), a
//! driver that fails mid-drive, and one that panics, each leave the robot commanded to zero. The agent runs on a Zenoh peer of its own on
//! loopback (scouting off); nothing answers it, which does not matter here.

use fleet_glue::flags::{Mode, ZenohArgs};
use fleet_glue::lock_unpoisoned;
use proto::clock::MonotonicClock;
use proto::{LaserScan, Pose2, RobotId};
use robot_agent::agent::{
    run_agent, AgentError, AgentSettings, AgentStats, Driver, DriverError, OdomReading,
};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// What the fake base was last told, and whether it was told to stop for good.
#[derive(Debug, Default)]
struct Base {
    velocity: (f64, f64),
    stopped: bool,
    turns: u32,
}

/// A driver that drives (it reports a scan-less revolution each turn) until turn `fail_at`,
/// where it fails or panics.
struct FailingDriver {
    base: Arc<Mutex<Base>>,
    fail_at: u32,
    panic: bool,
}

impl Driver for FailingDriver {
    fn advance(&mut self, _now_ns: u64) -> Result<Option<LaserScan>, DriverError> {
        let turns = {
            let mut b = lock_unpoisoned(&self.base);
            b.turns += 1;
            b.turns
        };
        if turns >= self.fail_at {
            if self.panic {
                panic!("the driver's hardware went away");
            }
            return Err(DriverError::Failed("serial port closed".into()));
        }
        Ok(None)
    }

    fn odometry(&self) -> OdomReading {
        OdomReading {
            pose: Pose2::default(),
            v_mps: 0.0,
            omega_radps: 0.0,
        }
    }

    fn set_velocity(&mut self, v: f64, omega: f64, _now_ns: u64) -> Result<(), DriverError> {
        // As if the robot were driving: a command was applied before the failure.
        let mut b = lock_unpoisoned(&self.base);
        b.velocity = if b.turns < 3 { (0.2, 0.1) } else { (v, omega) };
        Ok(())
    }

    fn stop(&mut self, _now_ns: u64) -> Result<(), DriverError> {
        let mut b = lock_unpoisoned(&self.base);
        b.velocity = (0.0, 0.0);
        b.stopped = true;
        Ok(())
    }
}

/// The agent over a driver that breaks at its 20th turn, failing or panicking.
async fn run_until_the_driver_breaks(panic: bool) -> (Arc<Mutex<Base>>, bool) {
    run_agent_over(20, panic, Duration::from_secs(3600)).await
}

/// Runs the agent over a driver that breaks at turn `fail_at` (by panicking when `panic`)
/// until that or until its shutdown signal comes after `shutdown_after`. Whether the loop
/// returned the driver's error.
async fn run_agent_over(
    fail_at: u32,
    panic: bool,
    shutdown_after: Duration,
) -> (Arc<Mutex<Base>>, bool) {
    let session = tokio::time::timeout(
        Duration::from_secs(20),
        ZenohArgs::loopback(Mode::Peer, &[], &[]).open(),
    )
    .await
    .expect("in time")
    .expect("peer session");
    let base = Arc::new(Mutex::new(Base::default()));
    let driver_base = base.clone();
    let task = tokio::spawn(async move {
        let mut driver = FailingDriver {
            base: driver_base,
            fail_at,
            panic,
        };
        let settings = AgentSettings {
            prefix: "stop_on_exit".into(),
            ..AgentSettings::default()
        };
        let clock = MonotonicClock::starting_now();
        let out = run_agent(
            &session,
            RobotId::new("tb3_0").expect("id"),
            &mut driver,
            &settings,
            &clock,
            None,
            Arc::new(Mutex::new(AgentStats::default())),
            tokio::time::sleep(shutdown_after),
        )
        .await;
        let _ = session.close().await;
        matches!(out, Err(AgentError::Driver(_)))
    });
    let joined = tokio::time::timeout(Duration::from_secs(20), task)
        .await
        .expect("the agent loop ends when its driver breaks");
    let driver_error = match joined {
        Ok(was_driver_error) => was_driver_error,
        Err(e) => {
            assert!(e.is_panic(), "{e}");
            false
        }
    };
    (base, driver_error)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_driver_error_mid_drive_stops_the_base() {
    let (base, driver_error) = run_until_the_driver_breaks(false).await;
    assert!(driver_error, "the loop returns the driver's error");
    let b = lock_unpoisoned(&base);
    assert!(b.stopped && b.velocity == (0.0, 0.0), "{b:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_panic_in_the_driver_stops_the_base() {
    let (base, _) = run_until_the_driver_breaks(true).await;
    let b = lock_unpoisoned(&base);
    assert!(b.stopped && b.velocity == (0.0, 0.0), "{b:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_shutdown_signal_stops_the_base() {
    let (base, driver_error) = run_agent_over(u32::MAX, false, Duration::from_millis(300)).await;
    assert!(!driver_error);
    let b = lock_unpoisoned(&base);
    assert!(b.turns > 3, "the loop ran: {b:?}");
    assert!(b.stopped && b.velocity == (0.0, 0.0), "{b:?}");
}
