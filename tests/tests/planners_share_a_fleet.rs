//! Several planners share one fleet through a router, with no coordinator: each robot is
//! planned by the live planner the rendezvous hash gives it to. Sixty virtual robots at
//! 10 Hz (`fleet-swarm`), three planners; one dies, then a fourth joins. Once through one
//! router, once through a mesh of two routers (as across machines), with the planners, the
//! robots and the observer spread over both. Its own test binary, and its tests one at a
//! time, so that nothing else runs beside them: what they measure is timing.

use fleet_glue::{Mode, ZenohArgs};
use fleet_swarm::{run_swarm, SwarmSettings};
use planner_server::server::{query_status_until_answered, ServerSettings};
use proto::keys::Keys;
use proto::scan_file::ScanFile;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;
use system_tests::{within, Planner, Router};

const PREFIX: &str = "fleet_share";
const ROBOTS: usize = 60;

/// The tests of this file run one at a time.
static ONE_AT_A_TIME: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

fn planner(id: &str) -> ServerSettings {
    ServerSettings {
        prefix: PREFIX.into(),
        planner_id: id.into(),
        ..ServerSettings::default()
    }
}

/// Which planner plans each robot, by the planners' own status: exactly one each.
async fn plans(session: &zenoh::Session) -> BTreeMap<String, String> {
    let keys = Keys::new(PREFIX).expect("prefix");
    let statuses = query_status_until_answered(session, &keys, Duration::from_secs(5))
        .await
        .expect("status");
    let mut by_robot: BTreeMap<String, Vec<String>> = BTreeMap::new();
    for s in &statuses {
        for r in s.robots.iter().filter(|r| r.planning) {
            by_robot
                .entry(r.robot.to_string())
                .or_default()
                .push(s.planner.to_string());
        }
    }
    by_robot
        .into_iter()
        .map(|(robot, ps)| {
            assert_eq!(ps.len(), 1, "{robot} is planned by {ps:?}");
            (robot, ps[0].clone())
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn three_planners_share_sixty_robots_through_a_death_and_a_join() {
    let _alone = ONE_AT_A_TIME.lock().await;
    let router = Router::start().await;
    share_a_fleet(&[&router], |_| 0).await;
    router.session.close().await.expect("router closes");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 4)]
async fn planners_share_a_fleet_across_a_mesh_of_two_routers() {
    let _alone = ONE_AT_A_TIME.lock().await;
    let a = Router::start().await;
    let b = Router::start_with(ZenohArgs::loopback(
        Mode::Router,
        std::slice::from_ref(&a.endpoint),
        &[],
    ))
    .await;
    // The swarm, p1 (which dies) and p3 (which joins) on b; p0, p2 and the observer on a.
    // The frames of the robots that p0 and p2 plan, and their commands, cross between the
    // routers, and so do the planners' tokens and status.
    share_a_fleet(&[&b, &a], |who| match who {
        "p0" | "p2" | "observer" => 1,
        _ => 0,
    })
    .await;
    b.session.close().await.expect("router b closes");
    a.session.close().await.expect("router a closes");
}

/// The scenario: planners p0, p1 and p2, the swarm, p1 killed, p3 started. `router_of`
/// says on which of `routers` each one (`"swarm"`, `"observer"` or a planner's id) is a
/// client.
async fn share_a_fleet(routers: &[&Router], router_of: impl Fn(&str) -> usize) {
    let on = |who: &str| routers[router_of(who)];
    let mut planners: BTreeMap<&str, Planner> = BTreeMap::new();
    for id in ["p0", "p1", "p2"] {
        planners.insert(id, Planner::start(on(id), &planner(id)).await);
    }
    let text = std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../proto/fleet-sim/scans/paper_360.json"),
    )
    .expect("scan file");
    let file: ScanFile = serde_json::from_str(&text).expect("scan file");
    let record = file.check().expect("a valid scan");
    let settings = SwarmSettings {
        robots: ROBOTS,
        rate_hz: 10.0,
        warmup_s: 3.0,
        duration_s: 12.0,
        prefix: PREFIX.into(),
        pings: 10,
        paced_pings: 2,
        ..SwarmSettings::default()
    };
    let swarm = tokio::spawn({
        let args = on("swarm").client();
        async move { run_swarm(&args, &settings, record.scan, record.world_from_robot).await }
    });
    let observer = within(
        Duration::from_secs(10),
        "observer",
        on("observer").client().open(),
    )
    .await
    .expect("observer session");

    // Three planners: every robot has exactly one, and each has a fair share.
    tokio::time::sleep(Duration::from_secs(5)).await;
    let before = plans(&observer).await;
    assert_eq!(before.len(), ROBOTS, "every robot planned: {before:?}");
    let count = |m: &BTreeMap<String, String>, p: &str| m.values().filter(|v| *v == p).count();
    for p in ["p0", "p1", "p2"] {
        let n = count(&before, p);
        eprintln!("{p} plans {n} robots");
        assert!((8..=32).contains(&n), "{p} plans {n} of {ROBOTS}");
    }

    // p1 dies: its robots go to p0 and p2; nobody else's moves.
    planners.remove("p1").expect("p1").kill().await;
    tokio::time::sleep(Duration::from_secs(2)).await;
    let after_death = plans(&observer).await;
    assert_eq!(after_death.len(), ROBOTS);
    for (robot, p) in &before {
        let now = &after_death[robot];
        if p == "p1" {
            assert_ne!(now, "p1", "{robot} still with the dead planner");
        } else {
            assert_eq!(now, p, "{robot} moved though {p} lives");
        }
    }

    // p3 joins and takes its share, from both.
    planners.insert("p3", Planner::start(on("p3"), &planner("p3")).await);
    tokio::time::sleep(Duration::from_secs(2)).await;
    let after_join = plans(&observer).await;
    assert_eq!(after_join.len(), ROBOTS);
    let taken = count(&after_join, "p3");
    eprintln!("p3 took {taken} robots");
    assert!((5..=30).contains(&taken), "p3 took {taken}");
    for (robot, p) in &after_join {
        assert!(
            p == "p3" || *p == after_death[robot],
            "{robot} moved to {p}, not to p3"
        );
    }

    let report = within(Duration::from_secs(60), "swarm", swarm)
        .await
        .expect("swarm task")
        .expect("swarm");
    eprintln!(
        "{} scans, {} commands, p50 {:.2} ms p99 {:.2} ms, {} deadline misses, {} duplicates, longest gap {:.1} ms, by planner {:?}",
        report.scans_sent,
        report.commands_received,
        report.latency_p50_ms,
        report.latency_p99_ms,
        report.deadline_misses,
        report.duplicate_commands,
        report.max_command_gap_ms,
        report.commands_by_planner
    );
    let hold_ms = robot_agent::agent::AgentSettings::default().hold_ms as f64;
    assert!(
        report.max_command_gap_ms < hold_ms,
        "a robot went {:.1} ms without a command (hold {hold_ms} ms)",
        report.max_command_gap_ms
    );
    // Two answers to one scan only where a robot changed planner: at most the handed-over
    // scan of each robot p3 took (the dead planner answers nothing).
    assert!(
        report.duplicate_commands <= taken as u64 * 2,
        "{} duplicate commands, {taken} robots handed over",
        report.duplicate_commands
    );
    assert!(report.commands_by_planner.get("p3").is_some_and(|n| *n > 0));
    let _ = observer.close().await;
    for (_, p) in planners {
        p.kill().await;
    }
}
