//! The fleet chaos run (`system_tests::chaos`): twelve robots patrolling on the real agent loop
//! in real time, two planner processes, a router, and a fault every few seconds. Two minutes
//! in CI (`FLEET_CHAOS_SECONDS`, default 120); `deploy/chaos/run.sh MINUTES` runs it longer,
//! in release, and prints the report BENCHMARKS.md keeps. `FLEET_CHAOS_NETNS`: `auto` (the
//! default: network namespaces where the machine allows, as root), `require` or `off`.

use std::path::PathBuf;
use std::time::Duration;
use system_tests::chaos::{run, ChaosOptions, NetnsUse};

/// Every robot a fault stopped moves again within this of the fault's end. The slowest is a
/// router restart: every session reconnects (zenoh retries every second or so), then each
/// planner must see the robots again.
const RECOVERY_BOUND: Duration = Duration::from_secs(15);

/// `planner-server`, built beside this test by `cargo test --workspace`.
fn planner_bin() -> PathBuf {
    let exe = std::env::current_exe().expect("the test's path");
    let dir = exe
        .parent()
        .and_then(|deps| deps.parent())
        .expect("target/<profile>/deps");
    dir.join("planner-server")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fleet_under_repeated_faults_loses_nothing() {
    let seconds: u64 = std::env::var("FLEET_CHAOS_SECONDS")
        .ok()
        .map(|v| v.parse().expect("FLEET_CHAOS_SECONDS is whole seconds"))
        .unwrap_or(120);
    let seed = std::env::var("FLEET_CHAOS_SEED")
        .ok()
        .map(|v| v.parse().expect("FLEET_CHAOS_SEED is a number"))
        .unwrap_or(20_261_225);
    let netns: NetnsUse = std::env::var("FLEET_CHAOS_NETNS")
        .ok()
        .map(|v| v.parse().expect("FLEET_CHAOS_NETNS"))
        .unwrap_or(NetnsUse::Auto);
    let bin = planner_bin();
    assert!(
        bin.exists(),
        "{} is missing: run `cargo test --workspace` or `cargo build -p planner-server` first",
        bin.display()
    );
    let opts = ChaosOptions {
        duration: Duration::from_secs(seconds),
        seed,
        fault_every: Duration::from_secs(6),
        planner_bin: bin,
        logs: PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("chaos"),
        prefix: "chaos".into(),
        netns,
    };
    let report = tokio::time::timeout(Duration::from_secs(seconds + 120), run(&opts))
        .await
        .expect("the chaos run ends")
        .expect("the chaos run starts");
    eprintln!("{}", report.table());
    assert!(report.faults.len() >= 8, "{} faults", report.faults.len());
    assert!(report.panics.is_empty(), "{:?}", report.panics);
    assert_eq!(report.contacts, 0, "contacts");
    assert_eq!(report.legs_lost, 0, "patrol legs lost");
    assert!(report.legs_done >= 12, "{} legs done", report.legs_done);
    assert!(
        report.never_recovered.is_empty(),
        "never moved again: {:?}",
        report.never_recovered
    );
    // A robot moves on a command only as long as the agent's hold, plus a sample of slack.
    assert!(
        report.max_command_age_moving_ms <= report.hold_ms as f64 + 60.0,
        "moved on a command {:.0} ms old (hold {} ms)",
        report.max_command_age_moving_ms,
        report.hold_ms
    );
    for f in &report.faults {
        if let Some(r) = f.longest_recovery() {
            assert!(
                r <= RECOVERY_BOUND,
                "{:?} on {} at {:.0} s: moved again {:.1} s after its end",
                f.kind,
                f.target,
                f.start.as_secs_f64(),
                r.as_secs_f64()
            );
        }
    }
    for (who, start, end) in &report.rss_kib {
        assert!(
            *end < start + start / 2 + 32 * 1024,
            "{who}: RSS {start} -> {end} KiB"
        );
    }
}
