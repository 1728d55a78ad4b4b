//! `planner-server inspect`: cluster one scan or point set and print the clusters and
//! obstacle models as JSON (and with `--plot`, draw them).

use anyhow::{Context, Result};
use clap::Args;
use fleet_glue::choice::choice;
use planner_core::perception::{
    DbscanSettings, ModelKind, ModelSettings, PerceptionSettings, PieceSettings,
};
use planner_server::figures;
use planner_server::inspect::{inspect, InspectInput, InspectReport};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct InspectArgs {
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
    if let Some(plot) = &args.plot {
        let shown = match &input {
            InspectInput::Points(p) | InspectInput::Scan(p) => p.display(),
        };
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
