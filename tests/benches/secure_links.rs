//! What TLS costs a fleet: scan-to-command latency (on the robots' clocks) through a router
//! loaded from generated credentials, without `--tls` (tcp/) and with it (quic/, and with
//! `--with-tls` also tls/ for comparison), in alternating rounds of one run so that every
//! link sees the same machine. Each round: a router, a planner and the three agents of
//! `three.toml` in real time, every one on its generated config, in this process.
//!
//!     cargo bench -p system-tests --bench secure_links [-- --rounds N --seconds S --with-tls]

use fleet_glue::Link;
use fleet_sim::sim::Simulator;
use planner_server::netsim::AgentFleet;
use planner_server::server::ServerSettings;
use proto::clock::MonotonicClock;
use robot_agent::agent::AgentSettings;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use system_tests::{within, world, Credentials, Planner};

const IDS: [&str; 3] = ["tb3_0", "tb3_1", "tb3_2"];

/// One round on one kind of link: the latencies of every command applied in `seconds`.
async fn round(link: Link, seconds: f64) -> Vec<u64> {
    let creds = Credentials::generate(&IDS, "fleet", link);
    let router = creds.router().await;
    let planner = Planner::start_with(
        &creds.role("planner.json5", &router),
        &ServerSettings::default(),
    )
    .await;
    let w = world("three.toml");
    let sim = Arc::new(Mutex::new(Simulator::new(w, 0, 0.01)));
    let mut fleet = AgentFleet::start(
        sim,
        MonotonicClock::starting_now(),
        &AgentSettings::default(),
        |i| creds.role(&format!("robot-{}.json5", IDS[i]), &router),
        &[],
    )
    .await
    .expect("agents start");
    tokio::time::sleep(Duration::from_secs_f64(seconds)).await;
    let latencies: Vec<u64> = (0..IDS.len())
        .flat_map(|i| fleet.stats(i).latencies_ns)
        .collect();
    within(Duration::from_secs(30), "agents stop", fleet.stop())
        .await
        .expect("agents stop");
    planner.kill().await;
    router.session.close().await.expect("router closes");
    latencies
}

fn flag(args: &[String], name: &str, default: f64) -> f64 {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name} {v}: not a number"))
        })
        .unwrap_or(default)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let rounds = flag(&args, "--rounds", 3.0) as usize;
    let seconds = flag(&args, "--seconds", 20.0);
    // As many workers as the system tests use: the router, the planner and three agents
    // share them.
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(4)
        .enable_all()
        .build()
        .expect("runtime");
    // tcp/ is the baseline; quic/ is what `--tls` generates; tls/ (TLS over TCP) only with
    // --with-tls, as it can drop a link or crash the run (eclipse-zenoh/zenoh#2557).
    const LINKS: [(Link, &str); 3] = [
        (Link::Tcp, "tcp + user/password + ACL"),
        (Link::Quic, "quic + mTLS + user/password + ACL"),
        (Link::Tls, "tls + mTLS + user/password + ACL"),
    ];
    let with_tls = args.iter().any(|a| a == "--with-tls");
    let links = &LINKS[..if with_tls { 3 } else { 2 }];
    let mut latencies: Vec<Vec<u64>> = vec![Vec::new(); links.len()];
    for r in 0..rounds {
        for (i, &(link, _)) in links.iter().enumerate() {
            let lat = runtime.block_on(round(link, seconds));
            let (p50, p99, _) = proto::stats::p50_p99_max(lat.iter().copied());
            eprintln!(
                "round {}/{rounds} {link}: {} commands, p50 {:.2} ms, p99 {:.2} ms",
                r + 1,
                lat.len(),
                p50 as f64 * 1e-6,
                p99 as f64 * 1e-6
            );
            latencies[i].extend(lat);
        }
    }
    println!("scan to command through the router, {rounds} rounds of {seconds} s per link, 3 robots at 5 Hz:");
    println!("| link | commands | p50 ms | p99 ms | max ms | p50 / tcp | p99 / tcp |");
    println!("|---|---|---|---|---|---|---|");
    let (tcp_p50, tcp_p99, _) = proto::stats::p50_p99_max(latencies[0].iter().copied());
    for ((_, name), lat) in links.iter().zip(&latencies) {
        let (p50, p99, max) = proto::stats::p50_p99_max(lat.iter().copied());
        println!(
            "| {name} | {} | {:.2} | {:.2} | {:.2} | x{:.2} | x{:.2} |",
            lat.len(),
            p50 as f64 * 1e-6,
            p99 as f64 * 1e-6,
            max as f64 * 1e-6,
            p50 as f64 / tcp_p50.max(1) as f64,
            p99 as f64 / tcp_p99.max(1) as f64
        );
    }
}
