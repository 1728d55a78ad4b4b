//! `fleet-swarm`: a thin command line over the `fleet_swarm` library.

use anyhow::{Context, Result};
use clap::Parser;
use fleet_glue::ZenohArgs;
use proto::scan_file::ScanFile;
use std::path::PathBuf;

/// Load generator: N light virtual robots replaying a recorded scan to a running planner;
/// reports scans/s, scan-to-command latency, deadline misses and the raw Zenoh round trip of
/// the same frame size. Quiet by default: -v for more.
#[derive(Parser, Debug)]
#[command(name = "fleet-swarm", version)]
struct SwarmArgs {
    /// More log lines: -v this project's info, -vv its debug, -vvv everything.
    #[arg(short, long, action = clap::ArgAction::Count)]
    verbose: u8,
    /// Virtual robots.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u32).range(1..))]
    robots: u32,
    /// Scans per second per robot.
    #[arg(long, default_value_t = 10.0)]
    rate: f64,
    /// Measured seconds (after the warm-up).
    #[arg(long, default_value_t = 10.0)]
    duration: f64,
    /// The scan every robot replays (a scan file, JSON, or a built-in scan's name:
    /// `paper_360`, `room_2048`).
    #[arg(long, value_name = "FILE.json", default_value = "paper_360")]
    scan: PathBuf,
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// Zenoh sessions the robots are spread over.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..))]
    sessions: u32,
    /// The robots stand on a square grid this far apart, metres, from the scan file's pose:
    /// with the default each is out of the others' range; 0 puts them all on one spot, where
    /// each one's planner sees every other.
    #[arg(long, default_value_t = 10.0)]
    spacing: f64,
    /// Seconds before the measured window, for the planner to find the robots, set up their
    /// planners and work off the backlog of their arrival.
    #[arg(long, default_value_t = 3.0)]
    warmup: f64,
    /// Each robot's goal lies this far ahead of it, metres (the robots never move, so never
    /// arrive). The plan step's guidance grid spans the robot and its goal: a far goal costs
    /// more per scan.
    #[arg(long, default_value_t = 3.0)]
    goal_ahead: f64,
    /// The planner's process id: its CPU use and peak memory are read from /proc.
    #[arg(long)]
    planner_pid: Option<u32>,
    /// Print the report as JSON.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

fn swarm(args: SwarmArgs) -> Result<()> {
    proto::positive("--rate (scans per second)", args.rate)?;
    proto::positive("--duration (seconds)", args.duration)?;
    proto::positive("--goal-ahead (metres)", args.goal_ahead)?;
    if !(args.warmup.is_finite() && args.warmup >= 0.0) {
        anyhow::bail!("--warmup: {} is not a time of 0 s or more", args.warmup);
    }
    if !(args.spacing.is_finite() && args.spacing >= 0.0) {
        anyhow::bail!(
            "--spacing: {} is not a distance of 0 m or more",
            args.spacing
        );
    }
    let text = fleet_sim::builtin::read_scan(&args.scan)
        .with_context(|| format!("reading {}", args.scan.display()))?;
    let file: ScanFile =
        serde_json::from_str(&text).with_context(|| format!("{}", args.scan.display()))?;
    let record = file
        .check()
        .map_err(|e| anyhow::anyhow!("{}: `{}`: {}", args.scan.display(), e.field, e.reason))?;
    let settings = fleet_swarm::SwarmSettings {
        robots: args.robots as usize,
        rate_hz: args.rate,
        duration_s: args.duration,
        prefix: args.prefix.clone(),
        sessions: args.sessions as usize,
        planner_pid: args.planner_pid,
        spacing_m: args.spacing,
        goal_ahead_m: args.goal_ahead,
        warmup_s: args.warmup,
        ..Default::default()
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let report = runtime.block_on(fleet_swarm::run_swarm(
        &args.zenoh,
        &settings,
        record.scan,
        record.world_from_robot,
    ))?;
    if args.json {
        println!("{}", serde_json::to_value(&report)?);
    } else {
        println!(
            "{} robots at {} Hz for {} s: {} scans ({:.0}/s), {} commands; scan to command p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms; {} deadline misses ({} unanswered)",
            report.robots, report.rate_hz, report.duration_s, report.scans_sent, report.scans_per_s,
            report.commands_received, report.latency_p50_ms, report.latency_p99_ms,
            report.latency_max_ms, report.deadline_misses, report.unanswered
        );
        let planners: Vec<String> = report
            .commands_by_planner
            .iter()
            .map(|(p, n)| format!("{p} {n}"))
            .collect();
        println!(
            "{} duplicate commands; longest a robot went without a command {:.1} ms; commands by planner: {}",
            report.duplicate_commands,
            report.max_command_gap_ms,
            planners.join(", ")
        );
        println!(
            "raw zenoh round trip, {}-byte frame: back to back p50 {:.2} ms, p99 {:.2} ms; one scan period apart p50 {:.2} ms, p99 {:.2} ms",
            report.frame_bytes, report.raw_rtt_p50_ms, report.raw_rtt_p99_ms,
            report.raw_rtt_paced_p50_ms, report.raw_rtt_paced_p99_ms
        );
        for p in &report.planners {
            println!(
                "planner {}: plans {} of the robots, {} scans shed, {} skipped for a newer one, plan step median {:.1} us (counted from the robots' arrival)",
                p.planner, p.robots_planned, p.scans_shed, p.scans_skipped, p.plan_step_median_us
            );
        }
        let mib = |kib: u64| kib as f64 / 1024.0;
        for (who, usage) in [("planner", report.planner), ("generator", report.generator)] {
            if let Some(u) = usage {
                println!(
                    "{who}: {:.1}% of one core over the window, {:.1} us of CPU per scan; RSS {:.1} MiB at the start, {:.1} at the end, peak {:.1}",
                    u.cpu_percent, u.cpu_us_per_scan, mib(u.rss_start_kib), mib(u.rss_end_kib), mib(u.peak_rss_kib)
                );
            }
        }
    }
    Ok(())
}

fn main() -> Result<()> {
    let args = SwarmArgs::parse();
    fleet_glue::init_tracing(args.verbose);
    swarm(args)
}
