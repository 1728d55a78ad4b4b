//! The reference heading of the clearance controller: where to steer, so that the safety
//! filter has a reference that goes around obstacles instead of into them.
//!
//! A barrier on the body's position can only brake for an obstacle ahead: the turn rate
//! barely moves the body's centre, so a reference that points at the goal through a wall
//! ends in a stop in front of it. The guidance picks, among evenly spaced headings, the one
//! closest to the goal's bearing along which the footprint can travel `look_m` (or to the
//! goal) without touching any point the LiDAR saw or any other robot. It keeps its previous
//! choice while that is nearly as good, so that a symmetric obstacle does not make it
//! hesitate between two sides, and it steers right of other robots ahead (they pass each
//! other left side to left side, and a crowd circulates one way round).
//!
//! It only shapes the reference: safety comes from the barrier rows, whatever it picks.

use nalgebra::{Point2, Vector2};
use std::f64::consts::TAU;

/// Settings of the reference heading.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct GuidanceSettings {
    /// Evenly spaced candidate headings. Default 72 (5 degrees apart).
    pub headings: usize,
    /// How far ahead a heading must be free to count as open, m. Default 1.0.
    pub look_m: f64,
    /// Extra width kept from obstacles along a heading, beyond the footprint and margin, m.
    /// Default 0.05: a gap the robot would pass with less to spare is left to a wider way
    /// round, since LiDAR noise makes the models of its sides wobble by about a centimetre.
    pub extra_m: f64,
    /// A previous heading is kept while its alignment with the goal (cosine) is within this of
    /// the best open heading's. Default 0.25.
    pub hysteresis: f64,
    /// Other robots ahead within this distance push the reference to the right, m.
    /// Default 1.5.
    pub pass_range_m: f64,
    /// The push at contact distance, scaled down linearly to 0 at `pass_range_m`, rad.
    /// Default 0.8.
    pub pass_bias_rad: f64,
    /// Cell of the grid the way to the goal is searched on, m. Default 0.1.
    pub grid_cell_m: f64,
    /// The grid covers the robot and the goal and this much around them, m. Default 3.0: the
    /// way round a wall or out of a dead end may lead this far off the line to the goal.
    pub grid_margin_m: f64,
    /// Largest grid, cells; a goal farther away is searched for on a coarser grid. Default
    /// 6400.
    pub grid_max_cells: usize,
    /// How far along the way to the goal the heading aims, m. Default 0.8.
    pub carrot_m: f64,
    /// Cells this much beyond the reach of an obstacle cost three times as much to cross, m.
    /// Default 0.15.
    pub grid_caution_m: f64,
}

impl Default for GuidanceSettings {
    fn default() -> Self {
        Self {
            headings: 72,
            look_m: 1.0,
            extra_m: 0.05,
            hysteresis: 0.25,
            pass_range_m: 1.5,
            pass_bias_rad: 0.8,
            grid_cell_m: 0.1,
            grid_margin_m: 3.0,
            grid_max_cells: 6400,
            carrot_m: 0.8,
            grid_caution_m: 0.15,
        }
    }
}

/// An obstacle the guidance steers around: a disc (a LiDAR point has radius 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disc {
    pub center: Point2<f64>,
    pub radius_m: f64,
}

/// The chosen heading and how far it is free.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Guidance {
    /// World-frame heading to steer to, rad.
    pub heading_rad: f64,
    /// Free travel along it, m, at most `look_m`.
    pub free_m: f64,
    /// Length of the way to the goal found on the grid (the straight line when the goal is in
    /// plain view), m; `None` when the grid holds no way there. The progress watch measures
    /// progress along it.
    pub way_m: Option<f64>,
}

/// Buffers kept from step to step.
#[derive(Clone, Debug, Default)]
pub struct GuidanceWorkspace {
    /// Unit vector of each candidate heading.
    directions: Vec<Vector2<f64>>,
    free_m: Vec<f64>,
    /// The grid's cells: blocked, and each cell's path cost to the goal (`u32::MAX`: not
    /// reached).
    blocked: Vec<bool>,
    occupied: Vec<bool>,
    near: Vec<bool>,
    offsets: Vec<(i64, i64)>,
    near_offsets: Vec<(i64, i64)>,
    cost: Vec<u32>,
    parent: Vec<u32>,
    path: Vec<u32>,
    /// The last way found (its cells' centres, world frame) and the goal it led to: its cells
    /// cost less to cross next time, so that of two ways nearly as long the robot keeps to
    /// the one it took, rather than swinging between them as the view changes.
    previous_way: Vec<Point2<f64>>,
    previous_goal: Option<Point2<f64>>,
    preferred: Vec<bool>,
    heap: std::collections::BinaryHeap<std::cmp::Reverse<(u32, u32)>>,
}

impl GuidanceWorkspace {
    /// The last way found to the goal, cell centres from the robot on, world frame: this
    /// step's, or an earlier one's when this step found none.
    pub fn last_way(&self) -> &[Point2<f64>] {
        &self.previous_way
    }

    fn prepare(&mut self, n: usize, look_m: f64) {
        if self.directions.len() != n {
            self.directions = (0..n)
                .map(|k| {
                    let (s, c) = (TAU * k as f64 / n as f64).sin_cos();
                    Vector2::new(c, s)
                })
                .collect();
        }
        self.free_m.clear();
        self.free_m.resize(n, look_m);
    }

    /// Shortens the free distance of every heading along which a disc of `reach_m` about
    /// `origin` meets `obstacle` (swept disc against a disc: `reach_m` plus its radius).
    fn block(&mut self, origin: &Point2<f64>, obstacle: &Disc, reach_m: f64, look_m: f64) {
        let n = self.directions.len();
        let d = obstacle.center - origin;
        let r = reach_m + obstacle.radius_m;
        let dist2 = d.norm_squared();
        if dist2 > (look_m + r) * (look_m + r) {
            return;
        }
        if dist2 <= r * r {
            // Already within reach: every heading that does not move away is blocked now.
            for k in 0..n {
                if self.directions[k].dot(&d) > 0.0 {
                    self.free_m[k] = 0.0;
                }
            }
            return;
        }
        let step = TAU / n as f64;
        let k0 = (d.y.atan2(d.x) / step).round() as i64;
        let hit = |dir: &Vector2<f64>| -> Option<f64> {
            let along = dir.dot(&d);
            let across = dir.x * d.y - dir.y * d.x;
            (along > 0.0 && across.abs() < r).then(|| along - (r * r - across * across).sqrt())
        };
        for sign in [1i64, -1] {
            let mut j = if sign == 1 { 0 } else { 1 };
            loop {
                let k = (k0 + sign * j).rem_euclid(n as i64) as usize;
                let Some(t) = hit(&self.directions[k]) else {
                    break;
                };
                self.free_m[k] = self.free_m[k].min(t.max(0.0));
                j += 1;
                if j as usize > n / 2 {
                    break;
                }
            }
        }
    }
}

/// A point `carrot_m` along the shortest way from `origin` to `goal`, and the way's length,
/// m, for a footprint of `reach_m` off every point, searched on a grid of what the robot sees
/// and remembers (what it has not seen counts as free). `None` when the goal cannot be
/// reached on the grid (the grid is then no help, and the heading aims at the goal itself).
///
/// Cells within `reach_m` of a point are blocked, cells near a point or another robot dearer;
/// the way is found by A* on the cells, and the carrot is the cell of it `carrot_m` from the
/// robot.
fn carrot(
    origin: &Point2<f64>,
    goal: &Point2<f64>,
    points: &[Point2<f64>],
    robots: &[Disc],
    reach_m: f64,
    s: &GuidanceSettings,
    ws: &mut GuidanceWorkspace,
) -> Option<(Point2<f64>, f64)> {
    let margin = s.grid_margin_m;
    let (x0, y0) = (origin.x.min(goal.x) - margin, origin.y.min(goal.y) - margin);
    let (x1, y1) = (origin.x.max(goal.x) + margin, origin.y.max(goal.y) + margin);
    // Coarser cells for far goals, so that the grid stays within its budget.
    let area_cells = (x1 - x0) * (y1 - y0) / (s.grid_cell_m * s.grid_cell_m);
    let cell = s.grid_cell_m
        * (area_cells / s.grid_max_cells.max(16) as f64)
            .sqrt()
            .max(1.0);
    // Checked before any cast: a goal absurdly far (or a non-finite one) gives no grid.
    let (fx, fy) = ((x1 - x0) / cell + 1.0, (y1 - y0) / cell + 1.0);
    let cells = fx * fy;
    if cells.is_nan() || cells > 4.0 * s.grid_max_cells.max(16) as f64 {
        return None;
    }
    let (nx, ny) = (fx.ceil() as usize, fy.ceil() as usize);
    let index = |p: &Point2<f64>| -> Option<(usize, usize)> {
        let (i, j) = ((p.x - x0) / cell, (p.y - y0) / cell);
        (i >= 0.0 && j >= 0.0 && (i as usize) < nx && (j as usize) < ny)
            .then_some((i as usize, j as usize))
    };
    // Blocked cells: first the cells that hold a point (many points share one), then each
    // of those grown by the reach, as a disc of cell offsets.
    let blocked = &mut ws.blocked;
    blocked.clear();
    blocked.resize(nx * ny, false);
    let occupied = &mut ws.occupied;
    occupied.clear();
    occupied.resize(nx * ny, false);
    // A disc of cells as rows: `(dj, w)` covers cells `di` in `-w..=w` of row `dj`.
    let grow = |radius_m: f64, rows: &mut Vec<(i64, i64)>| {
        rows.clear();
        // A cell is blocked when its centre is within the radius of a point in the cell the
        // offset leads from; half a cell's diagonal covers where in its cell the point lies.
        let rc = radius_m / cell + std::f64::consts::FRAC_1_SQRT_2;
        let span = rc.floor() as i64;
        for dj in -span..=span {
            let w = (rc * rc - (dj * dj) as f64).sqrt().floor() as i64;
            rows.push((dj, w));
        }
    };
    let mark = |cells: &mut Vec<bool>, (ci, cj): (usize, usize), rows: &[(i64, i64)]| {
        for &(dj, w) in rows {
            let j = cj as i64 + dj;
            if j < 0 || j >= ny as i64 {
                continue;
            }
            let (i0, i1) = ((ci as i64 - w).max(0), (ci as i64 + w).min(nx as i64 - 1));
            let row = j as usize * nx;
            cells[row + i0 as usize..=row + i1 as usize].fill(true);
        }
    };
    // Cells within `caution_m` beyond the reach cost three times as much to cross: the way
    // keeps to open space where it can, and does not swap between two near-equal ways
    // through gaps barely wide enough as the view changes.
    let near = &mut ws.near;
    near.clear();
    near.resize(nx * ny, false);
    grow(reach_m, &mut ws.offsets);
    grow(reach_m + s.grid_caution_m, &mut ws.near_offsets);
    for p in points {
        if let Some((i, j)) = index(p) {
            let c = j * nx + i;
            if !occupied[c] {
                occupied[c] = true;
                mark(blocked, (i, j), &ws.offsets);
                mark(near, (i, j), &ws.near_offsets);
            }
        }
    }
    // Other robots move on and make way (their rows and the pass bias see to the meeting):
    // their cells cost more to cross but are not closed, or a robot in a corridor would send
    // the one facing it all the way round the outside.
    for r in robots {
        if let Some(ij) = index(&r.center) {
            grow(
                r.radius_m + reach_m + s.grid_caution_m,
                &mut ws.near_offsets,
            );
            mark(near, ij, &ws.near_offsets);
        }
    }
    let (gi, gj) = index(goal)?;
    let (si, sj) = index(origin)?;
    // A goal in plain view (no blocked cell on the segment to it) is the target itself: no
    // search, and no half-cell wobble from aiming at cell centres.
    let to_goal = goal - origin;
    let samples = (2.0 * to_goal.norm() / cell).ceil() as usize + 1;
    let in_view = (1..=samples).all(|k| {
        let p = origin + to_goal * (k as f64 / samples as f64);
        index(&p).is_none_or(|(i, j)| !blocked[j * nx + i] || j * nx + i == gj * nx + gi)
    });
    if in_view {
        return Some((*goal, to_goal.norm()));
    }
    // The robot's own cell is blocked when it is near an obstacle: the search starts there
    // anyway and only steps into free cells.
    let (start, goal_cell) = (sj * nx + si, gj * nx + gi);
    let cost = &mut ws.cost;
    cost.clear();
    cost.resize(nx * ny, u32::MAX);
    let parent = &mut ws.parent;
    parent.clear();
    parent.resize(nx * ny, u32::MAX);
    // The last way's cells, for a new way to the same goal.
    let preferred = &mut ws.preferred;
    preferred.clear();
    preferred.resize(nx * ny, false);
    if ws.previous_goal == Some(*goal) {
        for p in &ws.previous_way {
            if let Some((i, j)) = index(p) {
                preferred[j * nx + i] = true;
            }
        }
    }
    let heap = &mut ws.heap;
    heap.clear();
    // A* with steps of 8 (side) and 12 (diagonal), three quarters of that on the last way's
    // cells, and the octile distance at the lower rates as the heuristic (admissible and
    // consistent), so that open ground costs a line of cells.
    let octile = |c: usize| -> u32 {
        let (di, dj) = ((c % nx).abs_diff(gi) as u32, (c / nx).abs_diff(gj) as u32);
        6 * di.max(dj) + 3 * di.min(dj)
    };
    cost[start] = 0;
    heap.push(std::cmp::Reverse((octile(start), start as u32)));
    let steps: [(i64, i64, u32); 8] = [
        (1, 0, 8),
        (-1, 0, 8),
        (0, 1, 8),
        (0, -1, 8),
        (1, 1, 12),
        (1, -1, 12),
        (-1, 1, 12),
        (-1, -1, 12),
    ];
    let mut found = false;
    while let Some(std::cmp::Reverse((f, c))) = heap.pop() {
        let c = c as usize;
        if f != cost[c] + octile(c) {
            continue;
        }
        if c == goal_cell {
            found = true;
            break;
        }
        let (ci, cj) = ((c % nx) as i64, (c / nx) as i64);
        for &(di, dj, w) in &steps {
            let (i, j) = (ci + di, cj + dj);
            if i < 0 || j < 0 || i >= nx as i64 || j >= ny as i64 {
                continue;
            }
            let n = j as usize * nx + i as usize;
            // The goal's own cell is entered even when it is blocked (a goal by a wall).
            let w = if near[n] { 3 * w } else { w };
            let w = if preferred[n] { w / 4 * 3 } else { w };
            if (blocked[n] && n != goal_cell) || cost[n] <= cost[c] + w {
                continue;
            }
            cost[n] = cost[c] + w;
            parent[n] = c as u32;
            heap.push(std::cmp::Reverse((cost[n] + octile(n), n as u32)));
        }
    }
    if !found {
        return None;
    }
    // The way from the robot, then the cell of it `carrot_m` along.
    let path = &mut ws.path;
    path.clear();
    let mut at = goal_cell;
    while at != start && parent[at] != u32::MAX {
        path.push(at as u32);
        at = parent[at] as usize;
    }
    path.reverse();
    ws.previous_goal = Some(*goal);
    ws.previous_way.clear();
    ws.previous_way.extend(path.iter().map(|&c| {
        let c = c as usize;
        Point2::new(
            x0 + ((c % nx) as f64 + 0.5) * cell,
            y0 + ((c / nx) as f64 + 0.5) * cell,
        )
    }));
    let mut along_cells = 0.0;
    let mut here = start;
    let mut carrot_cell = None;
    for &c in path.iter() {
        let c = c as usize;
        let diagonal = c % nx != here % nx && c / nx != here / nx;
        along_cells += if diagonal {
            std::f64::consts::SQRT_2
        } else {
            1.0
        };
        here = c;
        if carrot_cell.is_none() && along_cells * cell >= s.carrot_m {
            carrot_cell = Some(c);
        }
    }
    let way_m = along_cells * cell;
    let here = carrot_cell.unwrap_or(goal_cell);
    if here == goal_cell {
        return Some((*goal, way_m));
    }
    Some((
        Point2::new(
            x0 + ((here % nx) as f64 + 0.5) * cell,
            y0 + ((here / nx) as f64 + 0.5) * cell,
        ),
        way_m,
    ))
}

/// Picks the heading for a footprint of radius `reach_m` at `origin` (its centre, world
/// frame) towards `goal`. `points` are LiDAR points (world frame), `robots` the other
/// robots' bodies, `previous` the heading chosen last step. Pure.
#[allow(clippy::too_many_arguments)]
pub fn guide(
    origin: &Point2<f64>,
    goal: &Point2<f64>,
    points: &[Point2<f64>],
    robots: &[Disc],
    reach_m: f64,
    previous: Option<f64>,
    s: &GuidanceSettings,
    ws: &mut GuidanceWorkspace,
) -> Guidance {
    let n = s.headings.max(4);
    ws.prepare(n, s.look_m);
    let reach_m = reach_m + s.extra_m;
    for p in points {
        ws.block(
            origin,
            &Disc {
                center: *p,
                radius_m: 0.0,
            },
            reach_m,
            s.look_m,
        );
    }
    // "Ahead" is towards the goal, not along the robot's heading: a push that came and went
    // as the robot turned would make it turn back and forth.
    let to_goal = goal - origin;
    let mut bias_rad: f64 = 0.0;
    for r in robots {
        ws.block(origin, r, reach_m, s.look_m);
        let d = r.center - origin;
        let gap_m = d.norm() - r.radius_m - reach_m;
        if d.dot(&to_goal) > 0.0 && d.norm() < to_goal.norm() && gap_m < s.pass_range_m {
            let share = (1.0 - gap_m.max(0.0) / s.pass_range_m).clamp(0.0, 1.0);
            bias_rad = bias_rad.max(s.pass_bias_rad * share);
        }
    }
    // Aim along the way to the goal rather than straight at it: round wall ends, through
    // doorways and corners.
    let found = carrot(origin, goal, points, robots, reach_m, s, ws);
    let target = found.map_or(*goal, |(target, _)| target);
    let to_target = target - origin;
    let goal_bearing = to_target.y.atan2(to_target.x) - bias_rad;
    let goal_dir = Vector2::new(goal_bearing.cos(), goal_bearing.sin());
    let need_m = s.look_m.min(to_target.norm()).min(to_goal.norm());
    let alignment = |k: usize| ws.directions[k].dot(&goal_dir);
    let open = |k: usize| ws.free_m[k] >= need_m - 1e-9;
    // Which side of the goal's bearing a heading lies on: +1 left, -1 right, 0 within half a
    // step of it.
    let step = TAU / n as f64;
    let side = |heading: f64| {
        let off = proto::wrap_angle(heading - goal_bearing);
        if off.abs() <= 0.5 * step {
            0.0
        } else {
            off.signum()
        }
    };
    let best_where = |keep: &dyn Fn(usize) -> bool| {
        (0..n)
            .filter(|&k| open(k) && keep(k))
            .max_by(|&a, &b| alignment(a).total_cmp(&alignment(b)))
    };
    let previous_k = previous.map(|p| ((p / step).round() as i64).rem_euclid(n as i64) as usize);
    let best_open = best_where(&|_| true);
    let chosen = match (best_open, previous_k) {
        // Nothing is open that far: the most open heading, the better aligned of equals.
        (None, _) => (0..n)
            .max_by(|&a, &b| {
                ws.free_m[a]
                    .total_cmp(&ws.free_m[b])
                    .then(alignment(a).total_cmp(&alignment(b)))
            })
            .unwrap_or(0),
        (Some(best), None) => best,
        (Some(best), Some(prev)) => {
            let prev_side = side(TAU * prev as f64 / n as f64);
            if open(prev) && alignment(prev) >= alignment(best) - s.hysteresis {
                prev
            } else if side(TAU * best as f64 / n as f64) == 0.0 || prev_side == 0.0 {
                best
            } else {
                // While the way to the goal is closed, go round on the side taken before
                // (as a wall follower does) unless the other side is clearly better: turning
                // back at every change of view between two equal ways round is how a robot
                // ends up pacing in front of a wide obstacle, and keeping a side that leads
                // away is how it misses the turn at a corridor's corner.
                match best_where(&|k| side(TAU * k as f64 / n as f64) == prev_side) {
                    Some(k) if alignment(k) >= alignment(best) - s.hysteresis => k,
                    _ => best,
                }
            }
        }
    };
    Guidance {
        heading_rad: TAU * chosen as f64 / n as f64,
        free_m: ws.free_m[chosen],
        way_m: found.map(|(_, way_m)| way_m),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(points: &[Point2<f64>], robots: &[Disc], previous: Option<f64>) -> Guidance {
        guide(
            &Point2::new(0.0, 0.0),
            &Point2::new(3.0, 0.0),
            points,
            robots,
            0.14,
            previous,
            &GuidanceSettings::default(),
            &mut GuidanceWorkspace::default(),
        )
    }

    fn wall(x: f64, y0: f64, y1: f64) -> Vec<Point2<f64>> {
        let n = ((y1 - y0) / 0.01) as usize;
        (0..=n)
            .map(|i| Point2::new(x, y0 + (y1 - y0) * i as f64 / n as f64))
            .collect()
    }

    #[test]
    fn free_space_points_at_the_goal() {
        let g = run(&[], &[], None);
        assert_eq!(g.heading_rad, 0.0);
        assert_eq!(g.free_m, 1.0);
    }

    #[test]
    fn a_wall_across_the_way_is_rounded_at_its_near_end() {
        // Wall 0.6 m ahead from y = -0.3 (near end) to y = 2.5.
        let g = run(&wall(0.6, -0.3, 2.5), &[], None);
        let h = proto::wrap_angle(g.heading_rad);
        assert!(h < -0.3, "should head right of the near end, got {h}");
        assert!(g.free_m >= 1.0 - 1e-9);
    }

    /// At a wall whose two ends are equally far, the side taken before is kept: the last
    /// way's cells cost less, and the heading keeps its side. The side is first chosen with
    /// the wall a little off centre, as a robot meets it, then the view becomes symmetric.
    #[test]
    fn the_previous_side_is_kept_at_a_symmetric_wall() {
        let s = GuidanceSettings::default();
        for (shift, side) in [(-0.3, 1.0), (0.3, -1.0)] {
            let mut ws = GuidanceWorkspace::default();
            let step = |points: &[Point2<f64>], previous, ws: &mut GuidanceWorkspace| {
                guide(
                    &Point2::new(0.0, 0.0),
                    &Point2::new(3.0, 0.0),
                    points,
                    &[],
                    0.14,
                    previous,
                    &s,
                    ws,
                )
            };
            // The nearer end is on `side`.
            let first = step(&wall(0.6, -1.5 + shift, 1.5 + shift), None, &mut ws);
            assert_eq!(
                proto::wrap_angle(first.heading_rad).signum(),
                side,
                "{first:?}"
            );
            let symmetric = wall(0.6, -1.5, 1.5);
            let mut previous = Some(first.heading_rad);
            for _ in 0..5 {
                let g = step(&symmetric, previous, &mut ws);
                assert_eq!(proto::wrap_angle(g.heading_rad).signum(), side, "{g:?}");
                previous = Some(g.heading_rad);
            }
        }
    }

    #[test]
    fn an_oncoming_robot_is_passed_on_the_right() {
        let other = Disc {
            center: Point2::new(1.2, 0.0),
            radius_m: 0.106,
        };
        let g = run(&[], &[other], None);
        assert!(
            proto::wrap_angle(g.heading_rad) < 0.0,
            "turns right, got {}",
            g.heading_rad
        );
    }

    /// A U whose pocket faces the robot, the goal behind its base: the way round an arm, not
    /// into the pocket, where a heading that only looks a metre ahead would go.
    #[test]
    fn a_pocket_between_robot_and_goal_is_gone_round() {
        let mut u = wall(1.0, -0.6, 0.6);
        for y in [-0.6, 0.6] {
            u.extend((0..=70).map(|i| Point2::new(0.3 + 0.01 * i as f64, y)));
        }
        let g = run(&u, &[], None);
        let h = proto::wrap_angle(g.heading_rad);
        assert!(h.abs() > 0.6, "heads into the pocket: {h}");
    }

    #[test]
    fn a_gap_wide_enough_is_taken() {
        // A wall at x = 0.6 with a 0.6 m gap centred at y = 0.45.
        let mut w = wall(0.6, -2.0, 0.15);
        w.extend(wall(0.6, 0.75, 2.0));
        let g = run(&w, &[], None);
        let h = proto::wrap_angle(g.heading_rad);
        // Through the gap: the heading passes y in (0.15, 0.65) at x = 0.6.
        let y = 0.6 * h.tan();
        assert!(
            y > 0.15 + 0.1 && y < 0.65 - 0.1,
            "heading {h} meets the wall at {y}"
        );
    }
}
