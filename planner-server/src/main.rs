//! `planner-server`: a thin command line over the `planner_server` library.

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use planner_server::inspect::{inspect, InspectInput, InspectReport};
use planner_server::perception::{DbscanSettings, ModelKind, ModelSettings, PerceptionSettings};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "planner-server",
    version,
    about = "Off-board safety planner for TurtleBot fleets: DBSCAN clustering, enclosing ellipses, CBF-CLF QP."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Cluster one scan or point set and print the clusters and obstacle models as JSON.
    ///
    /// The tool for tuning --eps and --min-points: run it on a recorded scan, look at the
    /// labels and models, adjust.
    Inspect(InspectArgs),
}

#[derive(Args, Debug)]
struct InspectArgs {
    /// A points file: CSV with the header `x,y`, then one point per line, in metres, world frame.
    #[arg(
        long,
        value_name = "FILE.csv",
        conflicts_with = "scan",
        required_unless_present = "scan"
    )]
    points: Option<PathBuf>,
    /// A scan file: JSON with angle_min, angle_increment (rad), range_min, range_max (m),
    /// ranges (m; 0.0 or null for no return), optional pose [x, y, theta] of the robot in the
    /// world and sensor_offset [x, y, yaw] of the LiDAR on the robot.
    #[arg(long, value_name = "FILE.json")]
    scan: Option<PathBuf>,
    /// DBSCAN neighbourhood radius in metres (> 0). Points closer than this are neighbours.
    /// Raise it if one obstacle splits into several clusters; lower it if two obstacles merge.
    #[arg(long, default_value_t = DbscanSettings::default().eps_m, value_parser = positive_m, allow_hyphen_values = true)]
    eps: f64,
    /// DBSCAN core-point count (>= 1): a point is core when at least this many points,
    /// itself included, lie within --eps. Raise it to turn sparse returns into noise.
    #[arg(long, default_value_t = DbscanSettings::default().min_points as u32, value_parser = clap::value_parser!(u32).range(1..))]
    min_points: u32,
    /// Obstacle model fitted to each cluster.
    #[arg(long, value_enum, default_value_t = ModelKind::default())]
    model: ModelKind,
    /// Smallest semi-axis in metres any model reports (single points, walls seen edge-on).
    #[arg(long, default_value_t = ModelSettings::default().min_semi_axis_m, value_parser = positive_m)]
    min_semi_axis: f64,
    /// Print the JSON on one line instead of indented.
    #[arg(long)]
    compact: bool,
}

fn positive_m(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a positive distance in metres, got {s}"))
    }
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Command::Inspect(args) => run_inspect(args),
    }
}

fn run_inspect(args: InspectArgs) -> Result<()> {
    let settings = PerceptionSettings {
        dbscan: DbscanSettings {
            eps_m: args.eps,
            min_points: args.min_points as usize,
        },
        model: args.model,
        fit: ModelSettings {
            min_semi_axis_m: args.min_semi_axis,
            ..ModelSettings::default()
        },
    };
    settings.validate()?;
    let input = match (args.points, args.scan) {
        (Some(p), _) => InspectInput::Points(p),
        (None, Some(s)) => InspectInput::Scan(s),
        (None, None) => anyhow::bail!("give --points FILE.csv or --scan FILE.json"),
    };
    let percept = inspect(&input, &settings)?;
    tracing::info!(
        points = percept.points.len(),
        clusters = percept.clusters.len(),
        noise = percept.labels.iter().filter(|&&l| l < 0).count(),
        "inspected"
    );
    let report = InspectReport::new(&percept, &settings);
    let json = if args.compact {
        serde_json::to_string(&report)
    } else {
        serde_json::to_string_pretty(&report)
    }
    .context("serialising the report")?;
    println!("{json}");
    Ok(())
}
