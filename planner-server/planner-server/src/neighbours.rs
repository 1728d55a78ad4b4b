//! Where the fleet's robots were last seen, indexed by square cells, so that a robot's
//! planner looks only at the robots near it instead of at the whole fleet on every scan (at
//! a thousand robots, a thousand locks per scan).
//!
//! A prefilter: it returns every robot that the safety filter could give a barrier row
//! (within the fleet range of the robot's pose, after the filter's own prediction of where
//! each other robot has moved since), and possibly a few more; the filter decides.

use planner_core::safety::Neighbour;
use proto::{Pose2, RobotId};
use std::collections::HashMap;
use std::time::Instant;

/// A robot reporting a speed above this (m/s) is always returned: its predicted pose can
/// lie further from its reported one than the cells allow for.
const FAST_MPS: f64 = 1.0;

/// How far the filter moves a reported pose at most (its prediction spans one second),
/// for robots up to [`FAST_MPS`]; and a margin for the footprint's offset from the axis.
const PREDICTION_M: f64 = FAST_MPS * 1.0;
const MARGIN_M: f64 = 0.2;

type Cell = (i64, i64);

#[derive(Clone, Debug)]
struct Seen {
    pose: Pose2,
    v_mps: f64,
    omega_radps: f64,
    /// When the pose arrived, on the planner's clock.
    arrived: Instant,
    cell: Option<Cell>,
}

/// The index. Each robot is in one cell (or in the fast list); a query reads the 3 x 3
/// cells around the asking robot.
#[derive(Debug)]
pub struct FleetPoses {
    cell_m: f64,
    seen: HashMap<RobotId, Seen>,
    cells: HashMap<Cell, Vec<RobotId>>,
    /// The robots in no cell (fast, or at a pose no cell holds): kept apart so that a query
    /// does not walk the whole fleet to find them.
    fast: Vec<RobotId>,
}

impl FleetPoses {
    /// For a safety filter that gives rows to robots within `fleet_range_m` of each other,
    /// footprint to footprint, with footprints of radius `footprint_radius_m`.
    pub fn new(fleet_range_m: f64, footprint_radius_m: f64) -> Self {
        // Two robots in cells that are not neighbours are more than one cell apart.
        let cell_m =
            fleet_range_m.max(0.0) + 2.0 * footprint_radius_m.max(0.0) + PREDICTION_M + MARGIN_M;
        Self {
            cell_m,
            seen: HashMap::new(),
            cells: HashMap::new(),
            fast: Vec::new(),
        }
    }

    fn cell_of(&self, pose: &Pose2) -> Option<Cell> {
        let cell = |v: f64| {
            let c = (v / self.cell_m).floor();
            // Decoding refuses non-finite poses; a far-off one still gets a cell.
            (c.is_finite() && c.abs() < 1e15).then_some(c as i64)
        };
        Some((cell(pose.x_m)?, cell(pose.y_m)?))
    }

    /// `robot`'s newest pose and velocity, which arrived at `arrived`.
    pub fn update(
        &mut self,
        robot: &RobotId,
        pose: Pose2,
        v_mps: f64,
        omega_radps: f64,
        arrived: Instant,
    ) {
        // A NaN speed counts as fast: the filter judges it.
        let fast = v_mps.is_nan() || v_mps.abs() > FAST_MPS;
        let cell = if fast { None } else { self.cell_of(&pose) };
        let seen = Seen {
            pose,
            v_mps,
            omega_radps,
            arrived,
            cell,
        };
        // Each odometry frame comes here: the robot's id is cloned only when it is new.
        let old_cell = match self.seen.get_mut(robot) {
            Some(known) => Some(std::mem::replace(known, seen).cell),
            None => {
                self.seen.insert(robot.clone(), seen);
                None
            }
        };
        if old_cell == Some(cell) {
            return;
        }
        match old_cell {
            Some(Some(c)) => self.leave_cell(robot, c),
            Some(None) => self.fast.retain(|r| r != robot),
            None => {}
        }
        match cell {
            Some(c) => self.cells.entry(c).or_default().push(robot.clone()),
            None => self.fast.push(robot.clone()),
        }
    }

    fn leave_cell(&mut self, robot: &RobotId, cell: Cell) {
        if let Some(members) = self.cells.get_mut(&cell) {
            members.retain(|r| r != robot);
            if members.is_empty() {
                self.cells.remove(&cell);
            }
        }
    }

    /// `robot` is gone.
    pub fn remove(&mut self, robot: &RobotId) {
        match self.seen.remove(robot) {
            Some(Seen { cell: Some(c), .. }) => self.leave_cell(robot, c),
            Some(Seen { cell: None, .. }) => self.fast.retain(|r| r != robot),
            None => {}
        }
    }

    /// The robots other than `robot` that may come within range of `pose`, each aged by the
    /// time from its pose's arrival to `at` (the arrival of the scan being planned: robots'
    /// clocks are not synchronised, the planner's is one clock).
    pub fn near(&self, robot: &RobotId, pose: &Pose2, at: Instant) -> Vec<Neighbour> {
        let neighbour = |s: &Seen| Neighbour {
            pose: s.pose,
            v_mps: s.v_mps,
            omega_radps: s.omega_radps,
            age_s: at.saturating_duration_since(s.arrived).as_secs_f64(),
        };
        let Some((cx, cy)) = self.cell_of(pose) else {
            return self
                .seen
                .iter()
                .filter(|(id, _)| *id != robot)
                .map(|(_, s)| neighbour(s))
                .collect();
        };
        let mut out = Vec::new();
        for dx in -1..=1 {
            for dy in -1..=1 {
                let Some(members) = self.cells.get(&(cx + dx, cy + dy)) else {
                    continue;
                };
                out.extend(
                    members
                        .iter()
                        .filter(|id| *id != robot)
                        .filter_map(|id| self.seen.get(id))
                        .map(neighbour),
                );
            }
        }
        // The fast ones, wherever they are.
        out.extend(
            self.fast
                .iter()
                .filter(|id| *id != robot)
                .filter_map(|id| self.seen.get(id))
                .map(neighbour),
        );
        out
    }

    pub fn len(&self) -> usize {
        self.seen.len()
    }

    pub fn is_empty(&self) -> bool {
        self.seen.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::time::Duration;

    const RANGE_M: f64 = 2.0;
    const FOOTPRINT_M: f64 = 0.1054;

    fn id(n: usize) -> RobotId {
        RobotId::new(format!("r{n}")).expect("id")
    }

    /// What the filter keeps: within range, footprint to footprint, of the predicted pose
    /// (the brute force over every robot, as the planner did before the index).
    fn in_range(me: &Pose2, n: &Neighbour) -> bool {
        let p = n.predicted_pose();
        let d = ((p.x_m - me.x_m).powi(2) + (p.y_m - me.y_m).powi(2)).sqrt();
        // The footprint centre sits a few cm off the axis: the index allows for it.
        d - 2.0 * FOOTPRINT_M - 0.1 <= RANGE_M
    }

    proptest! {
        #[test]
        fn every_robot_the_filter_could_keep_is_returned(
            robots in prop::collection::vec(
                ((-5.0f64..5.0), (-5.0f64..5.0), (-3.2f64..3.2), (-1.2f64..1.2), (0u64..1500)),
                1..60,
            ),
            me in ((-3.0f64..3.0), (-3.0f64..3.0)),
        ) {
            let t0 = Instant::now();
            let at = t0 + Duration::from_millis(1500);
            let mut index = FleetPoses::new(RANGE_M, FOOTPRINT_M);
            // Each robot is moved once, so that cells are left as well as joined.
            for (n, (x, y, th, v, ms)) in robots.iter().enumerate() {
                index.update(&id(n), Pose2::new(-x, -y, *th), 0.0, 0.0, t0);
                index.update(&id(n), Pose2::new(*x, *y, *th), *v, 0.3, t0 + Duration::from_millis(*ms));
            }
            let me_pose = Pose2::new(me.0, me.1, 0.0);
            let me_id = id(1000);
            let found = index.near(&me_id, &me_pose, at);
            for (n, (x, y, th, v, ms)) in robots.iter().enumerate() {
                let truth = Neighbour {
                    pose: Pose2::new(*x, *y, *th),
                    v_mps: *v,
                    omega_radps: 0.3,
                    age_s: (1500 - ms) as f64 * 1e-3,
                };
                if in_range(&me_pose, &truth) {
                    let hit = found.iter().any(|f| f.pose == truth.pose && (f.age_s - truth.age_s).abs() < 1e-9);
                    prop_assert!(hit, "robot {} at ({}, {}) moving {} m/s missed", n, x, y, v);
                }
            }
            prop_assert_eq!(index.len(), robots.len());
        }
    }

    #[test]
    fn a_robot_is_not_its_own_neighbour_and_leaves_when_removed() {
        let t = Instant::now();
        let mut index = FleetPoses::new(RANGE_M, FOOTPRINT_M);
        let here = Pose2::new(0.5, 0.5, 0.0);
        index.update(&id(0), here, 0.0, 0.0, t);
        index.update(&id(1), Pose2::new(1.0, 0.5, 0.0), 0.1, 0.0, t);
        index.update(&id(2), Pose2::new(40.0, 0.5, 0.0), 0.1, 0.0, t);
        index.update(&id(3), Pose2::new(40.0, 0.5, 0.0), 5.0, 0.0, t);
        let near = |index: &FleetPoses| index.near(&id(0), &here, t).len();
        // r1 beside it; r2 far; r3 far but fast: returned, the filter judges it.
        assert_eq!(near(&index), 2);
        // Slowed down far away, r3 leaves the fast list for its cell; and back.
        index.update(&id(3), Pose2::new(40.0, 0.5, 0.0), 0.1, 0.0, t);
        assert_eq!(near(&index), 1);
        index.update(&id(3), Pose2::new(40.0, 0.5, 0.0), 5.0, 0.0, t);
        assert_eq!(near(&index), 2);
        index.remove(&id(1));
        assert_eq!(near(&index), 1);
        index.remove(&id(3));
        assert_eq!(near(&index), 0);
        assert_eq!(index.len(), 2);
        assert!(index.cells.values().all(|m| !m.is_empty()));
        assert!(index.fast.is_empty());
    }
}
