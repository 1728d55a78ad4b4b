//! Files and tables of a run: `<robot>.csv`, `summary.json` and the paper's area tables (its
//! figures are [`crate::figures`]'). Pure: strings out, the binary writes them.

use crate::sim::{FootprintSource, RobotRun, SimConfig, TraceRow};
use fleet_sim::world::World;
use planner_core::perception::{fit_model, Ellipse, ModelKind, ModelSettings};
use serde::Serialize;
use std::fmt::Write;

/// `<robot>.csv`: the columns of DESIGN section 6 (`x, y, theta` the true pose), then the
/// diagnostics, then the pose the robot believed (its odometry, which the planner was given),
/// then the nominal command the step filtered (filter mode; NaN in goal mode).
pub fn trace_csv(trace: &[TraceRow]) -> String {
    let mut out = String::from(
        "t,x,y,theta,v,omega,omega_ref,min_h,clf_v,status,fallback,clusters,clearance_m,odom_x,odom_y,odom_theta,nominal_v,nominal_omega\n",
    );
    for r in trace {
        let _ = writeln!(
            out,
            "{:.3},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{},{},{},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6}",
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
            r.odom_theta,
            r.nominal_v,
            r.nominal_omega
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
