//! DBSCAN over a uniform grid.
//!
//! # Core-point rule
//!
//! A point is a *core* point when at least `min_points` points, **counting itself**, lie within
//! `eps_m` of it (distance `<= eps_m`). This is scikit-learn's rule. The paper says a point is a
//! kernel point when the number of points inside its circle is "larger than" `n_min_points`;
//! reading that count as including the point itself, the paper's `n` is our `min_points = n + 1`.
//! We chose scikit-learn's rule because it is the one users tune against in practice and it makes
//! `min_points = 1` mean "every point is its own cluster or joins one", with no off-by-one.
//!
//! Border points (not core, within `eps_m` of a core point) join the cluster of the first core
//! point that reaches them during expansion; noise is labelled [`NOISE`]. Clusters are numbered
//! in scan order: cluster 0 is the one holding the lowest-indexed core point, and so on. Labels
//! are therefore a pure function of the input order.
//!
//! # Cost
//!
//! Points are bucketed into square cells of side `eps_m` (widened by one part in 10^9 so that
//! rounding in the division can never put two neighbours two cells apart) and sorted by cell,
//! row-major, with a counting sort over a dense cell table when the extent allows (any LiDAR
//! scan) and a comparison sort of the occupied cells otherwise. Each point then only visits the
//! 3 x 3 cells around it. Core counting stops at `min_points`, and expansion skips cells whose
//! points all have labels already, so a dense scan costs far less than its neighbourhood sizes
//! suggest. Expected cost O(n) for bounded density.

use super::PerceptionError;
use nalgebra::Point2;

/// Label of a point that belongs to no cluster.
pub const NOISE: i32 = -1;

/// DBSCAN parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DbscanSettings {
    /// Neighbourhood radius in metres. Default 0.1 m: at 1 degree of LDS-01 resolution, beams
    /// 3.5 m out are 6 cm apart, so one object stays one cluster out to the rated range.
    pub eps_m: f64,
    /// Points (counting the point itself) within `eps_m` that make a core point. Default 3.
    pub min_points: usize,
}

impl Default for DbscanSettings {
    fn default() -> Self {
        Self {
            eps_m: 0.1,
            min_points: 3,
        }
    }
}

impl DbscanSettings {
    pub fn validate(&self) -> Result<(), PerceptionError> {
        if !(self.eps_m.is_finite() && self.eps_m > 0.0) {
            return Err(PerceptionError::InvalidSetting {
                field: "eps_m",
                reason: format!("must be a positive finite distance, got {}", self.eps_m),
            });
        }
        if self.min_points < 1 {
            return Err(PerceptionError::InvalidSetting {
                field: "min_points",
                reason: "must be at least 1".into(),
            });
        }
        Ok(())
    }
}

/// The result of a DBSCAN run over `n` points.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Clustering {
    /// `labels[i]` is the cluster of point `i`, or [`NOISE`].
    pub labels: Vec<i32>,
    /// `core[i]` tells whether point `i` is a core point.
    pub core: Vec<bool>,
    pub cluster_count: usize,
}

const UNASSIGNED: i32 = i32::MIN;

/// Clusters `points`. Non-finite points are never core and never neighbours: they come out as
/// noise.
pub fn dbscan(
    points: &[Point2<f64>],
    settings: &DbscanSettings,
) -> Result<Clustering, PerceptionError> {
    settings.validate()?;
    let n = points.len();
    let mut clustering = Clustering {
        labels: vec![NOISE; n],
        core: vec![false; n],
        cluster_count: 0,
    };
    let grid = Grid::new(points, settings.eps_m);
    let m = grid.ids.len();
    if m == 0 {
        return Ok(clustering);
    }
    let eps2 = settings.eps_m * settings.eps_m;
    let (xs, ys) = (&grid.xs, &grid.ys);

    // Pass 1: core flags. Counting stops at `min_points`, so on dense scans a point costs a
    // handful of distance tests, not its whole neighbourhood.
    let mut core_sorted = vec![false; m];
    for (s, is_core) in core_sorted.iter_mut().enumerate() {
        let (x, y) = (xs[s], ys[s]);
        let mut count = 0usize;
        'hood: for &c in grid.hood(grid.cell_of_sorted[s]) {
            let (start, end) = grid.cells[c as usize];
            let range = start as usize..end as usize;
            for (qx, qy) in xs[range.clone()].iter().zip(&ys[range]) {
                let (dx, dy) = (qx - x, qy - y);
                if dx * dx + dy * dy <= eps2 {
                    count += 1;
                    if count >= settings.min_points {
                        break 'hood;
                    }
                }
            }
        }
        *is_core = count >= settings.min_points;
    }

    // Pass 2: expansion from core points, seeded in input order so that labels are stable.
    // A neighbour that already has a label needs no distance test: it can change nothing.
    let mut labels_sorted = vec![UNASSIGNED; m];
    let mut unlabelled: Vec<u32> = grid.cells.iter().map(|&(a, b)| b - a).collect();
    let mut stack: Vec<u32> = Vec::new();
    let mut next_label: i32 = 0;
    for &seed in &grid.sorted_of_input {
        if seed == NOT_SORTED {
            continue;
        }
        let seed = seed as usize;
        if !core_sorted[seed] || labels_sorted[seed] != UNASSIGNED {
            continue;
        }
        let label = next_label;
        next_label += 1;
        labels_sorted[seed] = label;
        unlabelled[grid.cell_of_sorted[seed] as usize] -= 1;
        stack.push(seed as u32);
        while let Some(s) = stack.pop() {
            let s = s as usize;
            let (x, y) = (xs[s], ys[s]);
            for &c in grid.hood(grid.cell_of_sorted[s]) {
                // Once a cell is fully labelled, no expansion can change it: skip it whole.
                // On dense scans this skips most of each neighbourhood.
                if unlabelled[c as usize] == 0 {
                    continue;
                }
                let (start, end) = grid.cells[c as usize];
                let range = start as usize..end as usize;
                let candidates = labels_sorted[range.clone()]
                    .iter_mut()
                    .zip(&xs[range.clone()])
                    .zip(&ys[range.clone()])
                    .zip(&core_sorted[range]);
                for (t, (((l, qx), qy), &is_core)) in (start..).zip(candidates) {
                    if *l != UNASSIGNED {
                        continue;
                    }
                    let (dx, dy) = (qx - x, qy - y);
                    if dx * dx + dy * dy <= eps2 {
                        *l = label;
                        unlabelled[c as usize] -= 1;
                        if is_core {
                            stack.push(t);
                        }
                    }
                }
            }
        }
    }

    for (s, &id) in grid.ids.iter().enumerate() {
        let label = labels_sorted[s];
        clustering.labels[id as usize] = if label == UNASSIGNED { NOISE } else { label };
        clustering.core[id as usize] = core_sorted[s];
    }
    clustering.cluster_count = next_label as usize;
    Ok(clustering)
}

const NOT_SORTED: u32 = u32::MAX;

/// Finite points sorted by grid cell (row-major), stored as contiguous coordinates, with each
/// occupied cell's range of sorted points and the occupied cells of its 3 x 3 neighbourhood.
#[derive(Debug)]
struct Grid {
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Input index of each sorted point.
    ids: Vec<u32>,
    /// Sorted position of each input point ([`NOT_SORTED`] for non-finite points).
    sorted_of_input: Vec<u32>,
    /// Occupied-cell index of each sorted point.
    cell_of_sorted: Vec<u32>,
    /// Per occupied cell: its range of sorted points.
    cells: Vec<(u32, u32)>,
    /// Per occupied cell: the occupied cells around it (itself included), `NO_CELL`-padded.
    hoods: Vec<[u32; 9]>,
}

const NO_CELL: u32 = u32::MAX;

impl Grid {
    fn new(points: &[Point2<f64>], eps_m: f64) -> Self {
        let finite = |p: &Point2<f64>| p.x.is_finite() && p.y.is_finite();
        // Keys are taken relative to the lower-left corner so that they stay small: the
        // one-part-in-10^9 widening of the cell then dominates the rounding of x / cell.
        let (mut min_x, mut min_y) = (f64::INFINITY, f64::INFINITY);
        let (mut max_x, mut max_y) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for p in points.iter().filter(|p| finite(p)) {
            min_x = min_x.min(p.x);
            min_y = min_y.min(p.y);
            max_x = max_x.max(p.x);
            max_y = max_y.max(p.y);
        }
        let inv_cell = 1.0 / (eps_m * (1.0 + 1e-9));
        // Offsets from the corner are never negative, so truncation is the floor. `as u64`
        // saturates, so absurd extents cost efficiency, never correctness: the exact distance
        // test decides membership.
        let col_of = |x: f64| ((x - min_x) * inv_cell) as u64;
        let row_of = |y: f64| ((y - min_y) * inv_cell) as u64;
        let finite_count = points.iter().filter(|p| finite(p)).count();
        let mut grid = Grid {
            xs: Vec::with_capacity(finite_count),
            ys: Vec::with_capacity(finite_count),
            ids: Vec::with_capacity(finite_count),
            sorted_of_input: vec![NOT_SORTED; points.len()],
            cell_of_sorted: Vec::with_capacity(finite_count),
            cells: Vec::new(),
            hoods: Vec::new(),
        };
        if finite_count == 0 {
            return grid;
        }
        let (cols, rows) = (
            col_of(max_x).saturating_add(1),
            row_of(max_y).saturating_add(1),
        );
        // A LiDAR scan covers a few metres: a dense table of cells, filled by counting sort,
        // costs O(n + cells). Sparse or huge extents fall back to sorting the occupied cells.
        let dense_budget = 16 * finite_count as u64 + 4096;
        if cols.saturating_mul(rows) <= dense_budget {
            grid.fill_dense(points, cols as usize, rows as usize, col_of, row_of);
        } else {
            grid.fill_sparse(points, col_of, row_of);
        }
        grid
    }

    #[inline]
    fn hood(&self, cell: u32) -> &[u32] {
        let hood = &self.hoods[cell as usize];
        let len = hood.iter().position(|&c| c == NO_CELL).unwrap_or(9);
        &hood[..len]
    }

    fn push(&mut self, points: &[Point2<f64>], id: usize, cell: u32) {
        let s = self.ids.len();
        self.sorted_of_input[id] = s as u32;
        self.xs.push(points[id].x);
        self.ys.push(points[id].y);
        self.ids.push(id as u32);
        self.cell_of_sorted.push(cell);
    }

    fn fill_dense(
        &mut self,
        points: &[Point2<f64>],
        cols: usize,
        rows: usize,
        col_of: impl Fn(f64) -> u64,
        row_of: impl Fn(f64) -> u64,
    ) {
        let dense_of = |p: &Point2<f64>| row_of(p.y) as usize * cols + col_of(p.x) as usize;
        // start[c] .. start[c + 1] will be the sorted range of dense cell c.
        let mut start = vec![0u32; cols * rows + 1];
        for p in points.iter().filter(|p| p.x.is_finite() && p.y.is_finite()) {
            start[dense_of(p) + 1] += 1;
        }
        for c in 0..cols * rows {
            start[c + 1] += start[c];
        }
        let total = start[cols * rows] as usize;
        let mut fill = start.clone();
        let mut order = vec![0u32; total];
        let mut dense_cell = vec![0u32; total];
        for (id, p) in points.iter().enumerate() {
            if p.x.is_finite() && p.y.is_finite() {
                let c = dense_of(p);
                let slot = fill[c] as usize;
                order[slot] = id as u32;
                dense_cell[slot] = c as u32;
                fill[c] += 1;
            }
        }
        // Occupied cells in row-major order, and the occupied index of each dense cell.
        let mut occupied = vec![NO_CELL; cols * rows];
        for c in 0..cols * rows {
            if start[c + 1] > start[c] {
                occupied[c] = self.cells.len() as u32;
                self.cells.push((start[c], start[c + 1]));
            }
        }
        for c in (0..cols * rows).filter(|&c| occupied[c] != NO_CELL) {
            let (row, col) = (c / cols, c % cols);
            let mut hood = [NO_CELL; 9];
            let mut k = 0;
            for r in row.saturating_sub(1)..=(row + 1).min(rows - 1) {
                for q in col.saturating_sub(1)..=(col + 1).min(cols - 1) {
                    let o = occupied[r * cols + q];
                    if o != NO_CELL {
                        hood[k] = o;
                        k += 1;
                    }
                }
            }
            self.hoods.push(hood);
        }
        for (&id, &c) in order.iter().zip(&dense_cell) {
            self.push(points, id as usize, occupied[c as usize]);
        }
    }

    fn fill_sparse(
        &mut self,
        points: &[Point2<f64>],
        col_of: impl Fn(f64) -> u64,
        row_of: impl Fn(f64) -> u64,
    ) {
        let mut keyed: Vec<(u64, u64, u32)> = points
            .iter()
            .enumerate()
            .filter(|(_, p)| p.x.is_finite() && p.y.is_finite())
            .map(|(i, p)| (row_of(p.y), col_of(p.x), i as u32))
            .collect();
        keyed.sort_unstable();
        // Occupied cells and where their points start in sorted order.
        let mut cells: Vec<((u64, u64), u32)> = Vec::new();
        for (s, k) in keyed.iter().enumerate() {
            if cells.last().is_none_or(|c| c.0 != (k.0, k.1)) {
                cells.push(((k.0, k.1), s as u32));
            }
        }
        let end_of = |c: usize| cells.get(c + 1).map_or(keyed.len() as u32, |n| n.1);
        self.cells = (0..cells.len()).map(|c| (cells[c].1, end_of(c))).collect();
        for &((row, col), _) in &cells {
            let mut hood = [NO_CELL; 9];
            let mut k = 0;
            // Saturating steps at the ends of u64 could name a cell twice: dedup by key.
            let mut seen: [(u64, u64); 9] = [(u64::MAX, u64::MAX); 9];
            for dr in [-1i64, 0, 1] {
                for dc in [-1i64, 0, 1] {
                    let key = (row.saturating_add_signed(dr), col.saturating_add_signed(dc));
                    if seen[..k].contains(&key) {
                        continue;
                    }
                    if let Ok(o) = cells.binary_search_by(|c| c.0.cmp(&key)) {
                        seen[k] = key;
                        hood[k] = o as u32;
                        k += 1;
                    }
                }
            }
            self.hoods.push(hood);
        }
        let mut cell = 0usize;
        for (s, k) in keyed.iter().enumerate() {
            while end_of(cell) as usize <= s {
                cell += 1;
            }
            self.push(points, k.2 as usize, cell as u32);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The O(n^2) definition, written as plainly as possible.
    fn brute_force(points: &[Point2<f64>], s: &DbscanSettings) -> (Vec<bool>, Vec<Vec<usize>>) {
        let n = points.len();
        let eps2 = s.eps_m * s.eps_m;
        let near = |i: usize, j: usize| (points[i] - points[j]).norm_squared() <= eps2;
        let core: Vec<bool> = (0..n)
            .map(|i| (0..n).filter(|&j| near(i, j)).count() >= s.min_points)
            .collect();
        // Connected components of core points under `near`.
        let mut component = vec![usize::MAX; n];
        let mut components = Vec::new();
        for i in 0..n {
            if !core[i] || component[i] != usize::MAX {
                continue;
            }
            let id = components.len();
            let mut members = vec![i];
            component[i] = id;
            let mut k = 0;
            while k < members.len() {
                let p = members[k];
                for q in 0..n {
                    if core[q] && component[q] == usize::MAX && near(p, q) {
                        component[q] = id;
                        members.push(q);
                    }
                }
                k += 1;
            }
            members.sort_unstable();
            components.push(members);
        }
        (core, components)
    }

    fn check_against_brute_force(points: &[Point2<f64>], s: &DbscanSettings) {
        let got = dbscan(points, s).expect("valid settings");
        let (core, components) = brute_force(points, s);
        assert_eq!(got.core, core, "core points differ");
        // Same partition of the core points, and cluster k is the k-th component by first index.
        assert_eq!(got.cluster_count, components.len());
        for (k, members) in components.iter().enumerate() {
            for &i in members {
                assert_eq!(got.labels[i], k as i32, "core point {i}");
            }
        }
        // Border points join a cluster of one of their core neighbours; noise has none.
        let eps2 = s.eps_m * s.eps_m;
        for i in (0..points.len()).filter(|&i| !core[i]) {
            let core_neighbour_labels: Vec<i32> = (0..points.len())
                .filter(|&j| core[j] && (points[i] - points[j]).norm_squared() <= eps2)
                .map(|j| got.labels[j])
                .collect();
            if core_neighbour_labels.is_empty() {
                assert_eq!(got.labels[i], NOISE, "point {i} should be noise");
            } else {
                assert!(
                    core_neighbour_labels.contains(&got.labels[i]),
                    "border point {i} labelled {} but its core neighbours are in {:?}",
                    got.labels[i],
                    core_neighbour_labels
                );
            }
        }
    }

    fn points_strategy(max: usize, extent: f64) -> impl Strategy<Value = Vec<Point2<f64>>> {
        prop::collection::vec((-extent..extent, -extent..extent), 0..max)
            .prop_map(|v| v.into_iter().map(|(x, y)| Point2::new(x, y)).collect())
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(300))]

        #[test]
        fn matches_brute_force_on_random_points(
            points in points_strategy(120, 1.0),
            eps_m in 0.01f64..0.5,
            min_points in 1usize..8,
        ) {
            check_against_brute_force(&points, &DbscanSettings { eps_m, min_points });
        }

        #[test]
        fn matches_brute_force_when_the_extent_forces_the_sparse_grid(
            points in points_strategy(80, 1.0),
            far in prop::collection::vec(any::<bool>(), 80),
            eps_m in 0.05f64..0.5,
            min_points in 1usize..6,
        ) {
            // Half the points a kilometre away: far too many cells for the dense table.
            let points: Vec<_> = points
                .iter()
                .zip(&far)
                .map(|(p, &f)| if f { Point2::new(p.x + 1000.0, p.y - 1000.0) } else { *p })
                .collect();
            check_against_brute_force(&points, &DbscanSettings { eps_m, min_points });
        }

        #[test]
        fn matches_brute_force_on_lattice_points_at_exactly_eps(
            cols in 1usize..12, rows in 1usize..12, min_points in 1usize..6,
        ) {
            // Neighbours exactly eps apart are the boundary case of the `<=` rule.
            let eps_m = 0.25;
            let points: Vec<_> = (0..cols * rows)
                .map(|k| Point2::new((k % cols) as f64 * eps_m, (k / cols) as f64 * eps_m))
                .collect();
            check_against_brute_force(&points, &DbscanSettings { eps_m, min_points });
        }

        #[test]
        fn never_panics_on_any_float(
            raw in prop::collection::vec((any::<f64>(), any::<f64>()), 0..40),
            eps_m in any::<f64>(),
            min_points in 0usize..5,
        ) {
            let points: Vec<_> = raw.into_iter().map(|(x, y)| Point2::new(x, y)).collect();
            if let Ok(c) = dbscan(&points, &DbscanSettings { eps_m, min_points }) {
                prop_assert_eq!(c.labels.len(), points.len());
                for (p, &l) in points.iter().zip(&c.labels) {
                    if !(p.x.is_finite() && p.y.is_finite()) {
                        prop_assert_eq!(l, NOISE);
                    }
                }
            }
        }
    }

    #[test]
    fn refuses_bad_settings() {
        let p = [Point2::new(0.0, 0.0)];
        for eps_m in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(dbscan(
                &p,
                &DbscanSettings {
                    eps_m,
                    min_points: 2
                }
            )
            .is_err());
        }
        assert!(dbscan(
            &p,
            &DbscanSettings {
                eps_m: 1.0,
                min_points: 0
            }
        )
        .is_err());
    }

    #[test]
    fn two_blobs_and_an_outlier() {
        let mut points: Vec<_> = (0..5).map(|i| Point2::new(i as f64 * 0.05, 0.0)).collect();
        points.push(Point2::new(5.0, 5.0));
        points.extend((0..5).map(|i| Point2::new(2.0 + i as f64 * 0.05, 0.0)));
        let c = dbscan(&points, &DbscanSettings::default()).expect("valid");
        assert_eq!(c.cluster_count, 2);
        assert_eq!(c.labels, vec![0, 0, 0, 0, 0, NOISE, 1, 1, 1, 1, 1]);
    }
}
