//! `planner-server bench`: time the plan step on a scan, a points file or a built-in scene.

use super::shared::load_settings;
use anyhow::{Context, Result};
use clap::Args;
use fleet_glue::choice::choice;
use fleet_glue::flags::{parse_pose, parse_xy};
use planner_core::perception::ModelKind;
use planner_core::safety::{Controller, QpSolver, SafetySettings};
use planner_server::runs;
use proto::clock::MonotonicClock;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// A scan file (JSON, as `inspect --scan` takes).
    #[arg(long, value_name = "FILE.json", conflicts_with_all = ["points", "scene"])]
    scan: Option<PathBuf>,
    /// A points file (CSV with an `x,y` header, world frame, m).
    #[arg(long, value_name = "FILE.csv", conflicts_with = "scene")]
    points: Option<PathBuf>,
    /// A built-in scene: `paper` (360 beams, three rectangles) or `room` (2048 beams, ten
    /// obstacles and four walls). The default when no file is given.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(planner_server::bench::SCENES))]
    scene: Option<String>,
    /// Robot pose `X,Y,THETA` (m, m, rad) [default: the file's, the scene's, or the origin].
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    pose: Option<proto::Pose2>,
    /// Goal `X,Y` (m) [default: the scene's, or (2, 0)].
    #[arg(long, value_name = "X,Y", value_parser = parse_xy, allow_hyphen_values = true)]
    goal: Option<[f64; 2]>,
    /// Obstacle model [default: the settings file's, else ellipse-mvee].
    #[arg(long, value_parser = choice::<ModelKind>())]
    model: Option<ModelKind>,
    /// How the QP is solved [default: the settings file's, else exact].
    #[arg(long, value_parser = choice::<QpSolver>())]
    qp_solver: Option<QpSolver>,
    /// Which controller: `clearance` or `paper` (with the paper's perception: one model per
    /// cluster) [default: the settings file's, else clearance].
    #[arg(long, value_parser = choice::<Controller>())]
    controller: Option<Controller>,
    /// Planner settings (TOML, the file `serve` reads; see deploy/planner.toml): the plan step
    /// runs with its [perception] and [safety] tables and its footprint (the Burger when it
    /// names none); --model, --controller and --qp-solver, when given, win over it.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Timed plan steps (after a tenth as many untimed ones).
    #[arg(long, default_value_t = 2000, value_parser = clap::value_parser!(u32).range(1..))]
    iters: u32,
    /// Print `{"median_ns", "p99_ns", "iters", "points", "clusters", "model", ...}`.
    #[arg(long)]
    json: bool,
}

/// The worlds of the built-in bench scenes ([`planner_server::bench::SCENES`]), carried in
/// the binary so that `bench --scene` works from any directory.
fn scene_world(name: &str) -> Option<&'static str> {
    planner_server::bench::SCENES
        .contains(&name)
        .then(|| fleet_sim::builtin::world(name))
        .flatten()
}

pub fn run(args: BenchArgs) -> Result<()> {
    let (input, scene_goal) = match (&args.scan, &args.points, &args.scene) {
        (Some(path), _, _) | (None, Some(path), _) => {
            let text = fleet_sim::builtin::read_scan(path)
                .with_context(|| format!("reading {}", path.display()))?;
            let input = planner_server::bench::read_input(path, &text, args.points.is_some())?;
            (input, [2.0, 0.0])
        }
        (None, None, scene) => {
            let name = scene.as_deref().unwrap_or("paper");
            scene_world(name)
                .and_then(|text| planner_server::bench::scene(name, text))
                .with_context(|| format!("unknown scene `{name}`"))?
        }
    };
    let input = match args.pose {
        Some(pose) => input.at(pose),
        None => input,
    };
    let settings = load_settings(args.settings.as_deref())?;
    let config = runs::run_config(&settings, args.model, args.controller);
    let perception = config.perception;
    let safety = SafetySettings {
        qp_solver: args.qp_solver.unwrap_or(config.safety.qp_solver),
        ..config.safety
    };
    let report = planner_server::bench::bench_plan(
        &input,
        args.goal.unwrap_or(scene_goal),
        perception,
        safety,
        args.iters as usize,
        &MonotonicClock::starting_now(),
    )?;
    if args.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        println!(
            "plan step ({} / {}, {} QP): median {:.1} us, p99 {:.1} us over {} iterations; safety filter median {:.1} us; {} points, {} clusters, {} models (pieces counted), last status {}; memory {} cells, {:.1} KiB",
            report.model,
            report.controller,
            match safety.qp_solver {
                QpSolver::Exact => "exact",
                QpSolver::Clarabel => "Clarabel",
            },
            report.median_ns as f64 * 1e-3,
            report.p99_ns as f64 * 1e-3,
            report.iters,
            report.qp_median_ns as f64 * 1e-3,
            report.points,
            report.clusters,
            report.models,
            report.status,
            report.memory_cells,
            report.memory_bytes as f64 / 1024.0
        );
    }
    Ok(())
}
