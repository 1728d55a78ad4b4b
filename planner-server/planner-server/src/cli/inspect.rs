//! `planner-server inspect`: cluster one scan or point set and print the clusters and
//! obstacle models as JSON (and with `--plot`, draw them).

use anyhow::{Context, Result};
use clap::Args;
use fleet_glue::choice::choice;
use planner_core::perception::{
    DbscanSettings, ModelKind, ModelSettings, PerceptionSettings, PieceSettings,
};
use planner_server::figures;
use planner_server::inspect::{inspect, inspect_recorded, InspectInput, InspectReport};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// A points file: CSV with the header `x,y`, then one point per line, in metres, world frame.
    #[arg(
        long,
        value_name = "FILE.csv",
        conflicts_with_all = ["scan", "mcap"],
        required_unless_present_any = ["scan", "mcap"]
    )]
    points: Option<PathBuf>,
    /// A scan file: JSON with angle_min, angle_increment (rad), range_min, range_max (m),
    /// ranges (m; 0.0 or null for no return), optional pose [x, y, theta] of the robot in the
    /// world and sensor_offset [x, y, yaw] of the LiDAR on the robot.
    #[arg(long, value_name = "FILE.json", conflicts_with = "mcap")]
    scan: Option<PathBuf>,
    /// A recording (MCAP, from `--record` of `planner-server` or `robot-agent run`): inspect
    /// the scan of --robot at or just before --at, with the pose and LiDAR mount recorded
    /// with it. The output's `recorded_scan` says which scan it was.
    #[arg(long, value_name = "FILE.mcap", requires_all = ["robot", "at"])]
    mcap: Option<PathBuf>,
    /// With --mcap: the robot whose scan to inspect.
    #[arg(long, value_name = "ID", requires = "mcap")]
    robot: Option<String>,
    /// With --mcap: seconds after the recording's first message; the robot's scan at or just
    /// before it is taken.
    #[arg(long, value_name = "SECONDS", requires = "mcap")]
    at: Option<f64>,
    /// DBSCAN neighbourhood radius in metres (> 0). Points closer than this are neighbours.
    /// Raise it if one obstacle splits into several clusters; lower it if two obstacles merge.
    #[arg(long, default_value_t = DbscanSettings::default().eps_m, value_parser = positive_m, allow_hyphen_values = true)]
    eps: f64,
    /// DBSCAN core-point count (>= 1): a point is core when at least this many points,
    /// itself included, lie within --eps. Raise it to turn sparse returns into noise.
    #[arg(long, default_value_t = DbscanSettings::default().min_points as u32, value_parser = clap::value_parser!(u32).range(1..))]
    min_points: u32,
    /// Obstacle model fitted to each cluster.
    #[arg(long, value_parser = choice::<ModelKind>(), default_value_t = ModelKind::default())]
    model: ModelKind,
    /// Smallest semi-axis in metres any model reports (single points, walls seen edge-on).
    #[arg(long, default_value_t = ModelSettings::default().min_semi_axis_m, value_parser = positive_m)]
    min_semi_axis: f64,
    /// Fit one model per cluster, as the paper does, instead of splitting concave or long
    /// clusters into pieces.
    #[arg(long)]
    no_pieces: bool,
    /// Every point of a piece lies within this of the piece's chord, m.
    #[arg(long, default_value_t = PieceSettings::default().tolerance_m, value_parser = positive_m)]
    piece_tolerance: f64,
    /// Pieces longer than this are cut into equal parts, m.
    #[arg(long, default_value_t = PieceSettings::default().max_length_m, value_parser = positive_m)]
    piece_max_length: f64,
    /// Clusters whose model lies farther than this from the sensor keep one model, m (raise it
    /// to see every cluster's pieces).
    #[arg(long, default_value_t = PieceSettings::default().split_range_m, value_parser = positive_m)]
    piece_split_range: f64,
    /// Print the JSON on one line instead of indented.
    #[arg(long)]
    compact: bool,
    /// Also draw the points, the clusters (a colour each, noise grey), each cluster's model
    /// and its pieces' models to this SVG file.
    #[arg(long, value_name = "FILE.svg")]
    plot: Option<PathBuf>,
}

/// A distance flag's value: a positive number of metres.
fn positive_m(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    proto::positive("distance", v)
        .map_err(|_| format!("must be a positive distance in metres, got {s}"))
}

pub fn run(args: InspectArgs) -> Result<()> {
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
        pieces: PieceSettings {
            enabled: !args.no_pieces,
            tolerance_m: args.piece_tolerance,
            max_length_m: args.piece_max_length,
            split_range_m: args.piece_split_range,
            ..PieceSettings::default()
        },
        ..PerceptionSettings::default()
    };
    settings.validate()?;
    // What was inspected, for the figure's title.
    let shown = match (&args.points, &args.scan, &args.mcap) {
        (Some(p), _, _) | (None, Some(p), _) => p.display().to_string(),
        (None, None, Some(m)) => format!(
            "{} {} at {} s",
            m.display(),
            args.robot.as_deref().unwrap_or_default(),
            args.at.unwrap_or(0.0)
        ),
        (None, None, None) => String::new(),
    };
    let (percept, recorded) = match (args.points, args.scan, args.mcap) {
        (Some(p), _, _) => (inspect(&InspectInput::Points(p), &settings)?, None),
        (None, Some(s), _) => (inspect(&InspectInput::Scan(s), &settings)?, None),
        (None, None, Some(m)) => {
            let (robot, at_s) = (args.robot.unwrap_or_default(), args.at.unwrap_or(0.0));
            anyhow::ensure!(
                at_s.is_finite() && at_s >= 0.0,
                "--at must be a number of seconds >= 0, got {at_s}"
            );
            let (percept, r) = inspect_recorded(&m, &robot, at_s, &settings)?;
            tracing::info!(robot, at_s = r.at_s, stamp_ns = r.stamp_ns, "recorded scan");
            (percept, Some(r))
        }
        (None, None, None) => {
            anyhow::bail!("give --points FILE.csv, --scan FILE.json or --mcap FILE.mcap")
        }
    };
    tracing::info!(
        points = percept.points.len(),
        clusters = percept.clusters.len(),
        noise = percept.labels.iter().filter(|&&l| l < 0).count(),
        "inspected"
    );
    let report = InspectReport::new(&percept, &settings);
    let mut value = serde_json::to_value(&report)?;
    if let (Some(r), Some(o)) = (recorded, value.as_object_mut()) {
        o.insert("recorded_scan".into(), serde_json::to_value(r)?);
    }
    let json = if args.compact {
        serde_json::to_string(&value)
    } else {
        serde_json::to_string_pretty(&value)
    }
    .context("serialising the report")?;
    if let Some(plot) = &args.plot {
        let title = format!(
            "{shown}: {} points, {} clusters, {}, eps {} m, min_points {}",
            report.points.len(),
            report.clusters.len(),
            report.model,
            report.eps_m,
            report.min_points
        );
        let svg = figures::inspect_svg(&report, &title)?;
        std::fs::write(plot, svg).with_context(|| format!("writing {}", plot.display()))?;
    }
    println!("{json}");
    Ok(())
}
