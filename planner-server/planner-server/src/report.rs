//! Files and tables of a run: `<robot>.csv`, `summary.json`, the paper's area tables and
//! SVG figures. Pure: strings out, the binary writes them.

use crate::sim::{FootprintSource, RobotRun, SimConfig, TraceRow};
use fleet_sim::geometry::Shape;
use fleet_sim::world::World;
use planner_core::perception::{fit_model, Ellipse, ModelKind, ModelSettings};
use serde::Serialize;
use std::fmt::Write;

/// `<robot>.csv`: the columns of DESIGN section 6 (`x, y, theta` the true pose), then the
/// diagnostics, then the pose the robot believed (its odometry, which the planner was given).
pub fn trace_csv(trace: &[TraceRow]) -> String {
    let mut out = String::from(
        "t,x,y,theta,v,omega,omega_ref,min_h,clf_v,status,fallback,clusters,clearance_m,odom_x,odom_y,odom_theta\n",
    );
    for r in trace {
        let _ = writeln!(
            out,
            "{:.3},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{:.6},{:.6},{:.6},{:.6}",
            r.t,
            r.x,
            r.y,
            r.theta,
            r.v,
            r.omega,
            r.omega_ref,
            r.min_h,
            r.clf_v,
            r.status,
            u8::from(r.fallback),
            r.clusters,
            r.clearance_m,
            r.odom_x,
            r.odom_y,
            r.odom_theta
        );
    }
    out
}

#[derive(Serialize)]
struct SummaryFile<'a> {
    world: &'a str,
    model: &'a str,
    controller: &'a str,
    seed: u64,
    /// The real robot's timing and sensors the run had (`ideal`, `lds01`, ...).
    profile: &'static str,
    /// The disc the planner kept clear, and whether the world's robot or the settings gave it.
    footprint: FootprintSummary,
    robots: Vec<&'a crate::sim::RobotSummary>,
}

#[derive(Serialize)]
struct FootprintSummary {
    offset_m: f64,
    radius_m: f64,
    /// `world` or `settings` ([`crate::sim::FootprintSource`]).
    from: &'static str,
}

/// `summary.json` of a run of `world` with `config`.
pub fn summary_json(world: &World, config: &SimConfig, runs: &[RobotRun]) -> String {
    let safety = crate::sim::safety_for(world, config);
    let file = SummaryFile {
        world: &world.name,
        model: config.perception.model.name(),
        controller: config.safety.controller.name(),
        seed: config.seed,
        profile: proto::choice::Choice::choice_name(config.profile.name),
        footprint: FootprintSummary {
            offset_m: safety.footprint_offset_m,
            radius_m: safety.footprint_radius_m,
            from: match config.footprint {
                FootprintSource::World => "world",
                FootprintSource::Settings => "settings",
            },
        },
        robots: runs.iter().map(|r| &r.summary).collect(),
    };
    serde_json::to_string_pretty(&file).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
}

/// Table 2 and more: one row per robot run, under the label of its configuration.
pub fn runs_table(labelled: &[(String, &[RobotRun])]) -> String {
    let mut out = String::from("| model | reached | contact | time (s) | path length (m) | min clearance (m) | min h | QP median (us) | QP p99 (us) | plan median (us) | plan p99 (us) | infeasible | fallbacks |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (label, runs) in labelled {
        for run in *runs {
            let s = &run.summary;
            let (median, p99) = median_p99_us(&run.plan_ns);
            let (qp_median, qp_p99) = median_p99_us(&run.qp_ns);
            let _ = writeln!(
                out,
                "| {label} | {} | {} | {:.1} | {:.4} | {:.4} | {:.4} | {qp_median:.1} | {qp_p99:.1} | {median:.1} | {p99:.1} | {} | {} |",
                s.reached, s.collided, s.time_s, s.path_length_m, s.min_clearance_m, s.min_h, s.qp_infeasible, s.fallbacks
            );
        }
    }
    out
}

/// Median and 99th percentile of `ns`, in microseconds.
pub fn median_p99_us(ns: &[u64]) -> (f64, f64) {
    let mut v = ns.to_vec();
    v.sort_unstable();
    let at = |q: f64| proto::stats::quantile_sorted(&v, q) as f64 / 1000.0;
    (at(0.5), at(0.99))
}

/// One obstacle's row of Tables 3 and 4: each model fitted to the same cluster.
#[derive(Clone, Debug, PartialEq)]
pub struct AreaRow {
    pub obstacle: usize,
    pub points: usize,
    /// The cluster's points, world frame.
    pub cluster: Vec<nalgebra::Point2<f64>>,
    /// `(kind, ellipse, coverage)` for every model compared.
    pub models: Vec<(ModelKind, Ellipse, f64)>,
}

/// For each true obstacle, the largest cluster any scan of `run` saw of it, and every model
/// in `kinds` fitted to that cluster. Obstacles never seen are left out.
pub fn area_rows(
    world: &World,
    run: &RobotRun,
    kinds: &[ModelKind],
    fit: &ModelSettings,
) -> Vec<AreaRow> {
    let nearest = |x: f64, y: f64| {
        (0..world.shapes.len()).min_by(|&a, &b| {
            world.shapes[a]
                .distance_m([x, y])
                .total_cmp(&world.shapes[b].distance_m([x, y]))
        })
    };
    let mut best: Vec<Option<&crate::sim::ClusterSnapshot>> = vec![None; world.shapes.len()];
    for snap in run.clusters.iter().flatten() {
        let Some(c) = snap.points.first() else {
            continue;
        };
        let Some(k) = nearest(c.x, c.y) else { continue };
        // A cluster that spans two obstacles belongs to neither.
        if snap.points.iter().any(|p| nearest(p.x, p.y) != Some(k)) {
            continue;
        }
        if best[k].is_none_or(|b| b.points.len() < snap.points.len()) {
            best[k] = Some(snap);
        }
    }
    best.iter()
        .enumerate()
        .filter_map(|(k, s)| s.map(|s| (k, s)))
        .map(|(k, s)| AreaRow {
            obstacle: k,
            points: s.points.len(),
            cluster: s.points.clone(),
            models: kinds
                .iter()
                .map(|&kind| {
                    let m = fit_model(kind, &s.points, &s.hull, fit);
                    (kind, m.ellipse, m.coverage)
                })
                .collect(),
        })
        .collect()
}

/// Tables 3 (`d_safe_m = 0`) and 4 (with `d_safe_m`) as Markdown: each model's area and its
/// difference from the first model's (the circle baseline).
pub fn area_table(rows: &[AreaRow], d_safe_m: f64) -> String {
    let Some(first) = rows.first() else {
        return "no obstacle was seen\n".into();
    };
    let mut out = String::from("| obstacle | points |");
    for (kind, _, _) in &first.models {
        let _ = write!(out, " {kind} area (m^2) |");
    }
    for (kind, _, _) in first.models.iter().skip(1) {
        let _ = write!(out, " {kind} vs circle |");
    }
    out.push('\n');
    out.push_str(&"|---".repeat(2 + 2 * first.models.len() - 1));
    out.push_str("|\n");
    for row in rows {
        let area = |e: &Ellipse| std::f64::consts::PI * (e.a_m + d_safe_m) * (e.b_m + d_safe_m);
        let base = area(&row.models[0].1);
        let _ = write!(out, "| {} | {} |", row.obstacle + 1, row.points);
        for (_, e, _) in &row.models {
            let _ = write!(out, " {:.6} |", area(e));
        }
        for (_, e, _) in row.models.iter().skip(1) {
            let a = area(e);
            let _ = write!(
                out,
                " {:+.6} ({:+.2}%) |",
                a - base,
                100.0 * (a - base) / base
            );
        }
        out.push('\n');
    }
    out
}

/// Share of each cluster's points every model holds, as Markdown.
pub fn coverage_table(rows: &[AreaRow]) -> String {
    let Some(first) = rows.first() else {
        return String::new();
    };
    let mut out = String::from("| obstacle |");
    for (kind, _, _) in &first.models {
        let _ = write!(out, " {kind} |");
    }
    out.push('\n');
    out.push_str(&"|---".repeat(1 + first.models.len()));
    out.push_str("|\n");
    for row in rows {
        let _ = write!(out, "| {} |", row.obstacle + 1);
        for (_, _, c) in &row.models {
            let _ = write!(out, " {:.1}% |", 100.0 * c);
        }
        out.push('\n');
    }
    out
}

/// An SVG `points` attribute: `x,y` pairs in pixels, space-separated.
fn svg_points(pixels: impl Iterator<Item = (f64, f64)>) -> String {
    pixels
        .map(|(x, y)| format!("{x:.1},{y:.1}"))
        .collect::<Vec<_>>()
        .join(" ")
}

const COLOURS: [&str; 5] = ["#d62728", "#1f77b4", "#2ca02c", "#9467bd", "#ff7f0e"];

/// A square plot area mapping world metres to SVG pixels.
struct Frame {
    x0: f64,
    y1: f64,
    scale: f64,
    pad: f64,
}

impl Frame {
    fn px(&self, x: f64, y: f64) -> (f64, f64) {
        (
            self.pad + (x - self.x0) * self.scale,
            self.pad + (self.y1 - y) * self.scale,
        )
    }
}

/// Figs. 4, 6, 7: the X-Y trajectories of every run over the true obstacles, with the
/// clusters and models (of `models_of`) from the scans of `runs[models_of]`.
pub fn trajectories_svg(
    world: &World,
    runs: &[(ModelKind, &RobotRun)],
    rows: &[AreaRow],
    d_safe_m: f64,
) -> String {
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let mut grow = |x: f64, y: f64| {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    };
    for r in &world.robots {
        grow(r.start.x_m, r.start.y_m);
        grow(r.goal[0], r.goal[1]);
    }
    for (_, run) in runs {
        for t in &run.trace {
            grow(t.x, t.y);
        }
    }
    let margin = 0.3;
    let (x0, x1, y0, y1) = (x0 - margin, x1 + margin, y0 - margin, y1 + margin);
    let size = 640.0;
    let f = Frame {
        x0,
        y1,
        scale: size / (x1 - x0).max(y1 - y0),
        pad: 40.0,
    };
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{w}\" viewBox=\"0 0 {w} {w}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n",
        w = size + 80.0
    );
    let _ = writeln!(s, "<text x=\"40\" y=\"24\" font-size=\"14\">{}: trajectories, obstacles (grey), largest cluster of each (dots) and models</text>", world.name);
    for shape in &world.shapes {
        match shape {
            Shape::Polygon { vertices } => {
                let pts = svg_points(vertices.iter().map(|v| f.px(v[0], v[1])));
                let _ = writeln!(
                    s,
                    "<polygon points=\"{pts}\" fill=\"#999\" stroke=\"black\"/>"
                );
            }
            Shape::Circle { center, radius_m } => {
                let (x, y) = f.px(center[0], center[1]);
                let _ = writeln!(s, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{:.1}\" fill=\"#999\" stroke=\"black\"/>", radius_m * f.scale);
            }
        }
    }
    for row in rows {
        for p in &row.cluster {
            let (x, y) = f.px(p.x, p.y);
            let _ = writeln!(
                s,
                "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"1.8\" fill=\"black\"/>"
            );
        }
        for (k, (_, e, _)) in row.models.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            for (d, dash) in [(0.0, ""), (d_safe_m, " stroke-dasharray=\"4 3\"")] {
                let (x, y) = f.px(e.center.x, e.center.y);
                let _ = writeln!(
                    s,
                    "<ellipse cx=\"{x:.1}\" cy=\"{y:.1}\" rx=\"{:.1}\" ry=\"{:.1}\" transform=\"rotate({:.2} {x:.1} {y:.1})\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1\"{dash}/>",
                    (e.a_m + d) * f.scale,
                    (e.b_m + d) * f.scale,
                    -e.phi_rad.to_degrees()
                );
            }
        }
    }
    for (k, (kind, run)) in runs.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let pts = svg_points(run.trace.iter().map(|t| f.px(t.x, t.y)));
        let _ = writeln!(
            s,
            "<polyline points=\"{pts}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"2\"/>"
        );
        let _ = writeln!(
            s,
            "<text x=\"{:.0}\" y=\"{:.0}\" fill=\"{colour}\">{kind} (path {:.3} m): model solid, with d_safe dashed</text>",
            50.0,
            50.0 + 16.0 * k as f64,
            run.summary.path_length_m
        );
    }
    for r in &world.robots {
        let (x, y) = f.px(r.start.x_m, r.start.y_m);
        let _ = writeln!(s, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"black\"/><text x=\"{:.1}\" y=\"{:.1}\">start</text>", x + 6.0, y + 4.0);
        let (x, y) = f.px(r.goal[0], r.goal[1]);
        let _ = writeln!(s, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"4\" fill=\"none\" stroke=\"black\"/><text x=\"{:.1}\" y=\"{:.1}\">goal</text>", x + 6.0, y + 4.0);
    }
    s.push_str("</svg>\n");
    s
}

/// Figs. 5 and 8: min h and V over time for every run, one panel each.
pub fn h_and_v_svg(runs: &[(ModelKind, &RobotRun)]) -> String {
    let (w, h) = (720.0, 520.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    );
    let t_max = runs
        .iter()
        .flat_map(|(_, r)| r.trace.iter().map(|t| t.t))
        .fold(1.0, f64::max);
    type Pick = fn(&TraceRow) -> f64;
    let panels: [(&str, Pick, f64); 2] = [
        (
            "min h over obstacles (each model in its own form)",
            |t| t.min_h,
            30.0,
        ),
        ("V = |p - goal|^2 (m^2)", |t| t.clf_v, 280.0),
    ];
    for (title, pick, top) in panels {
        let values: Vec<f64> = runs
            .iter()
            .flat_map(|(_, r)| r.trace.iter().map(pick))
            .filter(|v| v.is_finite())
            .collect();
        let lo = values.iter().copied().fold(0.0, f64::min);
        let hi = values
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
            .max(lo + 1e-9);
        let (left, width, height) = (60.0, 620.0, 200.0);
        let px = |t: f64, v: f64| {
            (
                left + t / t_max * width,
                top + 20.0 + (hi - v) / (hi - lo) * height,
            )
        };
        let _ = writeln!(
            s,
            "<text x=\"{left}\" y=\"{:.0}\" font-size=\"14\">{title}</text>",
            top + 12.0
        );
        let _ = writeln!(s, "<rect x=\"{left}\" y=\"{:.0}\" width=\"{width}\" height=\"{height}\" fill=\"none\" stroke=\"#ccc\"/>", top + 20.0);
        let (zx0, zy) = px(0.0, 0.0);
        let _ = writeln!(s, "<line x1=\"{zx0:.1}\" y1=\"{zy:.1}\" x2=\"{:.1}\" y2=\"{zy:.1}\" stroke=\"#888\" stroke-dasharray=\"2 2\"/>", left + width);
        let _ = writeln!(s, "<text x=\"4\" y=\"{:.0}\">{hi:.2}</text><text x=\"4\" y=\"{:.0}\">{lo:.2}</text><text x=\"{:.0}\" y=\"{:.0}\">t = {t_max:.1} s</text>", top + 30.0, top + 20.0 + height, left + width - 60.0, top + 36.0 + height);
        for (k, (kind, run)) in runs.iter().enumerate() {
            let colour = COLOURS[k % COLOURS.len()];
            let pts = svg_points(
                run.trace
                    .iter()
                    .filter(|t| pick(t).is_finite())
                    .map(|t| px(t.t, pick(t))),
            );
            let _ = writeln!(
                s,
                "<polyline points=\"{pts}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.5\"/>"
            );
            let _ = writeln!(
                s,
                "<text x=\"{:.0}\" y=\"{:.0}\" fill=\"{colour}\">{kind}</text>",
                left + width - 150.0,
                top + 40.0 + 14.0 * k as f64
            );
        }
    }
    s.push_str("</svg>\n");
    s
}

/// Planner status replies as JSON.
pub fn status_json(statuses: &[proto::msg::Status]) -> String {
    serde_json::to_string_pretty(statuses).unwrap_or_else(|_| "[]".into())
}

/// Planner status replies as a Markdown table, one row per robot and planner ("plans it":
/// the planner that plans the robot, of the fleet's live planners).
pub fn status_table(statuses: &[proto::msg::Status]) -> String {
    let mut out = String::from(
        "| planner | robot | plans it | scan age (ms) | scans | commands | skipped | shed | solve median (us) | solve p99 (us) | deadline misses | fallbacks | infeasible | sensor faults | rejected | goal | at goal | pose (x, y, theta) | battery (V) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for s in statuses {
        for r in &s.robots {
            let age = if r.scan_age_ns == u64::MAX {
                "-".to_string()
            } else {
                format!("{:.0}", r.scan_age_ns as f64 * 1e-6)
            };
            let goal = r
                .goal
                .map_or("-".into(), |g| format!("({:.2}, {:.2})", g[0], g[1]));
            let pose = r.pose.map_or("-".into(), |p| {
                format!("({:.2}, {:.2}, {:.2})", p.x_m, p.y_m, p.theta_rad)
            });
            // The base's own report, where its driver reads one; a status other than 0
            // (an OpenCR's -1: motors missing) is shown beside the voltage.
            let battery = r.base.map_or("-".into(), |b| match b.status {
                0 => format!("{:.2}", b.battery_v),
                st => format!("{:.2} (status {st})", b.battery_v),
            });
            let _ = writeln!(
                out,
                "| {} | {} | {} | {age} | {} | {} | {} | {} | {:.1} | {:.1} | {} | {} | {} | {} | {} | {goal} | {} | {pose} | {battery} |",
                s.planner,
                r.robot,
                if r.planning { "yes" } else { "no" },
                r.scans_received,
                r.commands_sent,
                r.scans_skipped,
                r.scans_shed,
                r.solve_median_ns as f64 * 1e-3,
                r.solve_p99_ns as f64 * 1e-3,
                r.deadline_misses,
                r.fallbacks,
                r.qp_infeasible,
                r.sensor_faults,
                r.rejected,
                r.at_goal,
            );
        }
        let _ = writeln!(
            out,
            "\n{}: {} robots, {} frames rejected that named no live robot\n",
            s.planner,
            s.robots.len(),
            s.rejected_unattributed
        );
    }
    out
}
