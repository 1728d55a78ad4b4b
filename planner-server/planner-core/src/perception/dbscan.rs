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
//! Clusters are the connected components of core points (two core points within `eps_m` are
//! connected), numbered in scan order: cluster 0 holds the lowest-indexed core point, and so on.
//! A border point (not core, within `eps_m` of a core point) joins the cluster of its
//! lowest-indexed core neighbour; noise is labelled [`NOISE`]. Labels are therefore a pure
//! function of the input, independent of how the grid is laid out.
//!
//! # Cost
//!
//! Points are bucketed into square cells of side `eps_m / sqrt(2)` (shrunk by one part in
//! 10^9), so that the diagonal of a cell is shorter than `eps_m`: the points of one cell are all
//! neighbours of each other. We use the side `eps_m / sqrt(2)` rather than `eps_m` for that
//! property (the grid DBSCAN of Gunawan, 2013): a cell holding `min_points` points is core as a
//! whole, with no distance test, and clusters are merged cell by cell with a union-find, each
//! pair of neighbouring cells needing only one pair of points within `eps_m`. Neighbours then lie
//! in the 5 x 5 block of cells around a point.
//!
//! Rounding could break "one cell, all neighbours" on a grid of millions of cells a side, so
//! past a bound (derived at `CLIQUE_BY_CONSTRUCTION_CELLS`) each cell checks it on its
//! bounding box and falls back to point-by-point tests when it fails. A clique cell's core
//! points are one set, so the union-find links only its first one.
//!
//! Cells are laid out by a counting sort over a dense, padded cell table when the extent allows
//! (any LiDAR scan) and by a comparison sort of the points' cells otherwise. Expected cost O(n)
//! for bounded density in the dense layout, O(n log n) in the sparse one. "Sorted positions"
//! below are the points' places in that cell-by-cell order. The buffers, the table among them,
//! live in a [`DbscanWorkspace`] that a stream of scans reuses.

use super::PerceptionError;
use nalgebra::Point2;

/// Label of a point that belongs to no cluster.
pub const NOISE: i32 = -1;

/// DBSCAN parameters.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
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
        super::positive_setting("eps_m", self.eps_m)?;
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

/// Clusters `points`. Non-finite points are never core and never neighbours: they come out as
/// noise. A caller that clusters one scan after another keeps a [`DbscanWorkspace`] instead.
pub fn dbscan(
    points: &[Point2<f64>],
    settings: &DbscanSettings,
) -> Result<Clustering, PerceptionError> {
    DbscanWorkspace::default().run(points, settings)
}

/// The buffers of DBSCAN, kept from one run to the next: once it has seen the largest scan of
/// a stream, a run allocates only its result.
#[derive(Debug, Default)]
pub struct DbscanWorkspace {
    grid: Grid,
    /// Core flags by sorted position.
    core: Vec<bool>,
    sets: DisjointSets,
    /// Per cell, the sorted position of its first core point, or [`NONE`].
    first_core: Vec<u32>,
    /// Per set root, the lowest input index among its core points, and then its label;
    /// [`NONE`] elsewhere, and everywhere between runs.
    lowest_id: Vec<u32>,
    roots: Vec<u32>,
    /// Per clique cell with core points, their label.
    cell_label: Vec<u32>,
    hood: Vec<u32>,
}

impl DbscanWorkspace {
    /// [`dbscan`] with this workspace's buffers.
    pub fn run(
        &mut self,
        points: &[Point2<f64>],
        settings: &DbscanSettings,
    ) -> Result<Clustering, PerceptionError> {
        settings.validate()?;
        let eps2 = settings.eps_m * settings.eps_m;
        self.grid.build(points, settings.eps_m);
        self.find_core_points(eps2, settings.min_points);
        self.connect_core_points(eps2);
        let mut clustering = self.number_clusters(points.len());
        self.attach_border_points(eps2, &mut clustering);
        Ok(clustering)
    }

    /// Core flags by sorted position. A clique cell holding `min_points` points is core as a
    /// whole; elsewhere counting stops as soon as `min_points` is reached.
    #[inline(never)]
    fn find_core_points(&mut self, eps2: f64, min_points: usize) {
        let Self {
            grid, core, hood, ..
        } = self;
        core.clear();
        core.resize(grid.ids.len(), false);
        for (c, cell) in grid.cells.iter().enumerate() {
            let own = cell.len();
            if cell.clique && own >= min_points {
                core[cell.range()].fill(true);
                continue;
            }
            grid.hood(c, hood);
            for s in cell.range() {
                let mut count = if cell.clique { own } else { 0 };
                'hood: for &d in hood.iter() {
                    if d as usize == c && cell.clique {
                        continue;
                    }
                    for t in grid.cells[d as usize].range() {
                        if grid.near(s, t, eps2) {
                            count += 1;
                            if count >= min_points {
                                break 'hood;
                            }
                        }
                    }
                }
                core[s] = count >= min_points;
            }
        }
    }

    /// Joins core points within eps of each other. The core points of a clique cell are all
    /// within eps of each other, so its first one stands for all of them in the union-find and
    /// the others are never linked; a pair of clique cells needs one core-core pair within eps,
    /// and is skipped when its cells are already joined. Non-clique cells (rare) are joined
    /// point by point.
    #[inline(never)]
    fn connect_core_points(&mut self, eps2: f64) {
        let Self {
            grid,
            core,
            sets,
            first_core,
            ..
        } = self;
        sets.reset(grid.ids.len());
        first_core.clear();
        first_core.extend(
            grid.cells
                .iter()
                .map(|cell| cell.range().find(|&s| core[s]).map_or(NONE, |s| s as u32)),
        );
        for (cell, &first) in grid.cells.iter().zip(first_core.iter()) {
            if cell.clique || first == NONE {
                continue;
            }
            for s in cell.range().filter(|&s| core[s]) {
                for t in (s + 1..cell.range().end).filter(|&t| core[t] && grid.near(s, t, eps2)) {
                    sets.union(s, t);
                }
            }
        }
        // Who stands for core point `s` of `cell`, whose first core point is `first`.
        let representative = |cell: &Cell, first: u32, s: usize| {
            if cell.clique {
                first as usize
            } else {
                s
            }
        };
        // Immediate neighbours first, so that most of the outer ring is already joined through
        // them and skipped. Only the forward half of each ring: of the two steps between two
        // cells one is forward, so every unordered pair of cells is met once.
        for ring in [Ring::ForwardInner, Ring::ForwardOuter] {
            for (c, a) in grid.cells.iter().enumerate() {
                let fa = first_core[c];
                if fa == NONE {
                    continue;
                }
                grid.for_each_cell(c, ring, |d| {
                    let fb = first_core[d];
                    if fb == NONE {
                        return;
                    }
                    let b = &grid.cells[d];
                    if a.clique && b.clique {
                        if sets.find(fa as usize) == sets.find(fb as usize) {
                            return;
                        }
                        let linked = a
                            .range()
                            .filter(|&s| core[s])
                            .any(|s| b.range().any(|t| core[t] && grid.near(s, t, eps2)));
                        if linked {
                            sets.union(fa as usize, fb as usize);
                        }
                    } else {
                        for s in a.range().filter(|&s| core[s]) {
                            for t in b.range().filter(|&t| core[t] && grid.near(s, t, eps2)) {
                                sets.union(representative(a, fa, s), representative(b, fb, t));
                            }
                        }
                    }
                });
            }
        }
    }

    /// Labels core points: cluster ids in scan order of each set's lowest-indexed core point.
    ///
    /// A cell's slots hold its points in input order, so a clique cell's first core point is
    /// its lowest-indexed one and the only one to look at. Labels are written a run of the
    /// layout at a time, in input order: a run of a clique cell that is all core is one fill.
    #[inline(never)]
    fn number_clusters(&mut self, n: usize) -> Clustering {
        let Self {
            grid,
            core,
            sets,
            first_core,
            lowest_id,
            roots,
            cell_label,
            ..
        } = self;
        let mut clustering = Clustering {
            labels: vec![NOISE; n],
            core: vec![false; n],
            cluster_count: 0,
        };
        // Per root, the lowest input index, then the label; NONE elsewhere between runs.
        if lowest_id.len() < grid.ids.len() {
            lowest_id.resize(grid.ids.len(), NONE);
        }
        roots.clear();
        let mut note = |s: usize| {
            let root = sets.find(s);
            let lowest = &mut lowest_id[root];
            if *lowest == NONE {
                roots.push(root as u32);
            }
            *lowest = (*lowest).min(grid.ids[s]);
        };
        for (cell, &first) in grid.cells.iter().zip(first_core.iter()) {
            if first == NONE {
                continue;
            }
            if cell.clique {
                note(first as usize);
            } else {
                cell.range().filter(|&s| core[s]).for_each(&mut note);
            }
        }
        roots.sort_unstable_by_key(|&root| lowest_id[root as usize]);
        for (label, &root) in roots.iter().enumerate() {
            lowest_id[root as usize] = label as u32;
        }
        cell_label.clear();
        cell_label.extend(
            grid.cells
                .iter()
                .zip(first_core.iter())
                .map(|(cell, &first)| {
                    if cell.clique && first != NONE {
                        lowest_id[sets.find(first as usize)]
                    } else {
                        NONE
                    }
                }),
        );
        for run in &grid.runs {
            let c = run.cell as usize;
            if first_core[c] == NONE {
                continue;
            }
            let ids = run.first as usize..(run.first + run.len) as usize;
            let slots = run.slot as usize..(run.slot + run.len) as usize;
            let label = cell_label[c];
            if label != NONE && core[slots.clone()].iter().all(|&k| k) {
                clustering.labels[ids.clone()].fill(label as i32);
                clustering.core[ids].fill(true);
                continue;
            }
            for (id, s) in ids.zip(slots).filter(|&(_, s)| core[s]) {
                let label = if label != NONE {
                    label
                } else {
                    lowest_id[sets.find(s)]
                };
                clustering.labels[id] = label as i32;
                clustering.core[id] = true;
            }
        }
        for &root in roots.iter() {
            lowest_id[root as usize] = NONE;
        }
        clustering.cluster_count = roots.len();
        clustering
    }

    /// Border points join the cluster of their lowest-indexed core neighbour.
    #[inline(never)]
    fn attach_border_points(&mut self, eps2: f64, clustering: &mut Clustering) {
        let Self {
            grid, core, hood, ..
        } = self;
        for (c, cell) in grid.cells.iter().enumerate() {
            if cell.range().all(|s| core[s]) {
                continue;
            }
            grid.hood(c, hood);
            for s in cell.range().filter(|&s| !core[s]) {
                let best = hood
                    .iter()
                    .flat_map(|&d| grid.cells[d as usize].range())
                    .filter(|&t| core[t] && grid.near(s, t, eps2))
                    .min_by_key(|&t| grid.ids[t]);
                if let Some(t) = best {
                    clustering.labels[grid.ids[s] as usize] =
                        clustering.labels[grid.ids[t] as usize];
                }
            }
        }
    }
}

const NONE: u32 = u32::MAX;

/// Union-find with path halving and union by index (the lower root wins), over sorted
/// positions.
#[derive(Debug, Default)]
struct DisjointSets {
    parent: Vec<u32>,
}

impl DisjointSets {
    /// `n` singletons.
    fn reset(&mut self, n: usize) {
        self.parent.clear();
        self.parent.extend(0..n as u32);
    }

    fn find(&mut self, mut x: usize) -> usize {
        while self.parent[x] as usize != x {
            let grandparent = self.parent[self.parent[x] as usize];
            self.parent[x] = grandparent;
            x = grandparent as usize;
        }
        x
    }

    fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            let (lo, hi) = (ra.min(rb), ra.max(rb));
            self.parent[hi] = lo as u32;
        }
    }
}

/// One occupied cell: its sorted points and whether they are all neighbours of each other.
#[derive(Clone, Copy, Debug)]
struct Cell {
    row: u64,
    col: u64,
    start: u32,
    end: u32,
    clique: bool,
}

impl Cell {
    fn range(&self) -> std::ops::Range<usize> {
        self.start as usize..self.end as usize
    }
    fn len(&self) -> usize {
        (self.end - self.start) as usize
    }
}

/// Consecutive input points that fall in one cell, and where they went: input indices
/// `first..first + len` are sorted positions `slot..slot + len` of cell `cell`.
#[derive(Clone, Copy, Debug)]
struct Run {
    /// The dense table entry of the cell, until the cells are numbered.
    key: u32,
    cell: u32,
    first: u32,
    len: u32,
    slot: u32,
}

/// Finite points grouped by grid cell, stored as contiguous coordinates. Cells are in
/// row-major order in the sparse layout (it finds them by binary search) and in the order the
/// points first reach them in the dense one.
#[derive(Debug, Default)]
struct Grid {
    xs: Vec<f64>,
    ys: Vec<f64>,
    /// Input index of each sorted point.
    ids: Vec<u32>,
    cells: Vec<Cell>,
    /// Whether `table` lays out this run's cells; otherwise they are found by binary search.
    dense: bool,
    /// Dense layout: one more than the occupied-cell index of every `(row, col)`, 0 if empty,
    /// row-major with a margin of [`PAD`] empty cells on every side, so that any step of the
    /// 5 x 5 block is an index offset with no bounds test. All zeros between runs (a run
    /// clears the entries the previous one set, listed in `occupied`), so a new layout never
    /// pays for zeroing it.
    table: Vec<u32>,
    /// Row length of `table`.
    stride: usize,
    /// Each [`Ring`]'s steps as offsets in `table`, for this run's stride.
    offsets: [Vec<isize>; 3],
    occupied: Vec<u32>,
    runs: Vec<Run>,
    /// The sparse layout's sort.
    order: Vec<(u64, u64, u32)>,
}

/// Empty cells around the dense table: the reach of the 5 x 5 block.
const PAD: usize = 2;

/// Largest row or column index of a dense layout whose cells are cliques by construction.
///
/// Two points share a cell when their computed `(x - min_x) * inv_cell` truncate to the same
/// column `C` (and likewise rows). The subtraction and product are correctly rounded, and
/// `inv_cell` carries four roundings, so that value is the exact one times `1 + t` with
/// `|t| <= 6u` (`u = 2^-53`): the two differ by at most `side * (1 + (2C + 1) 7u)` in x, and in
/// y. The test `dx^2 + dy^2 <= eps2` rounds five times more. With `side = eps (1 - 1e-9) /
/// sqrt(2)`, it holds whenever `(2C + 1) 14u <= 2e-9 - 5u`, that is `C < 6.4e5`; this bound
/// keeps a factor of six in hand. The argument is one of relative errors, so it also needs
/// `eps^2` far from underflow and overflow.
const CLIQUE_BY_CONSTRUCTION_CELLS: u64 = 100_000;

impl Grid {
    #[inline(never)]
    fn build(&mut self, points: &[Point2<f64>], eps_m: f64) {
        for &k in &self.occupied {
            self.table[k as usize] = 0;
        }
        self.occupied.clear();
        self.cells.clear();
        self.runs.clear();
        self.dense = false;
        let finite = |p: &Point2<f64>| p.x.is_finite() && p.y.is_finite();
        let (mut min_x, mut min_y) = (f64::INFINITY, f64::INFINITY);
        let (mut max_x, mut max_y) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        let mut finite_count = 0usize;
        // Plain comparisons, not f64::min/max: the points are finite, so NaN handling is
        // dead weight in the hottest loop of the layout.
        for p in points.iter().filter(|p| finite(p)) {
            if p.x < min_x {
                min_x = p.x;
            }
            if p.x > max_x {
                max_x = p.x;
            }
            if p.y < min_y {
                min_y = p.y;
            }
            if p.y > max_y {
                max_y = p.y;
            }
            finite_count += 1;
        }
        // The fill writes every slot, so old contents may stay.
        self.xs.resize(finite_count, 0.0);
        self.ys.resize(finite_count, 0.0);
        self.ids.resize(finite_count, 0);
        if finite_count == 0 {
            return;
        }
        let inv_cell = std::f64::consts::SQRT_2 / (eps_m * (1.0 - 1e-9));
        // Offsets from the corner are never negative, so truncation is the floor. `as u64`
        // saturates, so absurd extents cost efficiency, never correctness: the exact distance
        // test decides membership.
        let col_of = |x: f64| (x - min_x) * inv_cell;
        let row_of = |y: f64| (y - min_y) * inv_cell;
        let (cols, rows) = (
            (col_of(max_x) as u64).saturating_add(1),
            (row_of(max_y) as u64).saturating_add(1),
        );
        // A LiDAR scan covers a few metres: a dense table of cells, filled by counting sort,
        // costs O(n). Sparse or huge extents fall back to sorting.
        let dense_budget = 16 * finite_count as u64 + 4096;
        let pad = 2 * PAD as u64;
        if cols
            .saturating_add(pad)
            .saturating_mul(rows.saturating_add(pad))
            <= dense_budget
        {
            self.fill_dense(points, cols as usize, rows as usize, col_of, row_of);
        } else {
            self.fill_sparse(points, |x| col_of(x) as u64, |y| row_of(y) as u64);
        }
        let cliques_by_construction = self.dense
            && cols.max(rows) <= CLIQUE_BY_CONSTRUCTION_CELLS
            && (1e-140..=1e140).contains(&eps_m);
        if cliques_by_construction {
            return;
        }
        // Otherwise each cell checks on its bounding box: `dx^2 + dy^2 <= eps^2` on the box
        // bounds cannot be true unless it is true for every pair, in floating point too.
        let eps2 = eps_m * eps_m;
        for cell in self.cells.iter_mut() {
            let r = cell.range();
            let (mut x0, mut x1) = (f64::INFINITY, f64::NEG_INFINITY);
            for &x in &self.xs[r.clone()] {
                if x < x0 {
                    x0 = x;
                }
                if x > x1 {
                    x1 = x;
                }
            }
            let (mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY);
            for &y in &self.ys[r] {
                if y < y0 {
                    y0 = y;
                }
                if y > y1 {
                    y1 = y;
                }
            }
            let (dx, dy) = (x1 - x0, y1 - y0);
            cell.clique = dx * dx + dy * dy <= eps2;
        }
    }

    fn fill_dense(
        &mut self,
        points: &[Point2<f64>],
        cols: usize,
        rows: usize,
        col_of: impl Fn(f64) -> f64,
        row_of: impl Fn(f64) -> f64,
    ) {
        let finite = |p: &Point2<f64>| p.x.is_finite() && p.y.is_finite();
        let stride = cols + 2 * PAD;
        let size = stride * (rows + 2 * PAD);
        if self.table.len() < size {
            self.table.resize(size, 0);
        }
        // Consecutive beams mostly fall in one cell: the points are taken a run of equal cells
        // at a time, which keeps a cell's counter out of a chain of dependent
        // read-modify-writes and copies the run in one go. Cells of the dense table fit u32
        // (its size is bounded by the point count), and a float-to-u32 cast saturates in fewer
        // instructions than one to u64.
        let mut run = Run {
            key: NONE,
            cell: NONE,
            first: 0,
            len: 0,
            slot: 0,
        };
        for (i, p) in points.iter().enumerate() {
            let key = if finite(p) {
                let (row, col) = (row_of(p.y) as u32, col_of(p.x) as u32);
                (row + PAD as u32) * stride as u32 + col + PAD as u32
            } else {
                NONE
            };
            if key == run.key {
                run.len += 1;
                continue;
            }
            if run.key != NONE {
                self.runs.push(run);
            }
            run = Run {
                key,
                first: i as u32,
                len: 1,
                ..run
            };
        }
        if run.key != NONE {
            self.runs.push(run);
        }
        // Occupied cells are few next to the table (a scan's points lie on lines): they are
        // listed as they are first met, rather than found by sweeping the table, and kept in
        // that order, which is the scan's and needs no sort.
        for run in &self.runs {
            let count = &mut self.table[run.key as usize];
            if *count == 0 {
                self.occupied.push(run.key);
            }
            *count += run.len;
        }
        self.cells.reserve(self.occupied.len());
        let mut start = 0u32;
        for &k in &self.occupied {
            let count = self.table[k as usize];
            let k = k as usize;
            self.cells.push(Cell {
                row: (k / stride - PAD) as u64,
                col: (k % stride - PAD) as u64,
                start,
                end: start,
                clique: true,
            });
            start += count;
            self.table[k] = self.cells.len() as u32;
        }
        for run in self.runs.iter_mut() {
            run.cell = self.table[run.key as usize] - 1;
            let cell = &mut self.cells[run.cell as usize];
            run.slot = cell.end;
            let (at, len) = (cell.end as usize, run.len as usize);
            cell.end += run.len;
            let source = &points[run.first as usize..][..len];
            let slots = self.xs[at..at + len]
                .iter_mut()
                .zip(&mut self.ys[at..at + len])
                .zip(&mut self.ids[at..at + len]);
            for (((x, y), id), (p, i)) in slots.zip(source.iter().zip(run.first..)) {
                *x = p.x;
                *y = p.y;
                *id = i;
            }
        }
        self.stride = stride;
        for (offsets, steps) in self.offsets.iter_mut().zip(RING_STEPS) {
            offsets.clear();
            offsets.extend(
                steps
                    .iter()
                    .map(|&(dr, dc)| dr as isize * stride as isize + dc as isize),
            );
        }
        self.dense = true;
    }

    fn fill_sparse(
        &mut self,
        points: &[Point2<f64>],
        col_of: impl Fn(f64) -> u64,
        row_of: impl Fn(f64) -> u64,
    ) {
        self.order.clear();
        self.order.extend(
            points
                .iter()
                .enumerate()
                .filter(|(_, p)| p.x.is_finite() && p.y.is_finite())
                .map(|(i, p)| (row_of(p.y), col_of(p.x), i as u32)),
        );
        self.order.sort_unstable();
        for (slot, &(row, col, id)) in self.order.iter().enumerate() {
            match self.cells.last_mut() {
                Some(cell) if (cell.row, cell.col) == (row, col) => cell.end += 1,
                _ => self.cells.push(Cell {
                    row,
                    col,
                    start: slot as u32,
                    end: slot as u32 + 1,
                    clique: true,
                }),
            }
            let cell = self.cells.len() as u32 - 1;
            match self.runs.last_mut() {
                Some(run) if run.cell == cell && run.first + run.len == id => run.len += 1,
                _ => self.runs.push(Run {
                    key: NONE,
                    cell,
                    first: id,
                    len: 1,
                    slot: slot as u32,
                }),
            }
            let p = &points[id as usize];
            self.xs[slot] = p.x;
            self.ys[slot] = p.y;
            self.ids[slot] = id;
        }
    }

    /// Whether sorted points `s` and `t` are within eps (given squared).
    #[inline]
    fn near(&self, s: usize, t: usize, eps2: f64) -> bool {
        let (dx, dy) = (self.xs[t] - self.xs[s], self.ys[t] - self.ys[s]);
        dx * dx + dy * dy <= eps2
    }

    /// The occupied cell at `(row, col)` of the sparse layout, if any.
    fn cell_at(&self, row: u64, col: u64) -> Option<usize> {
        self.cells
            .binary_search_by(|c| (c.row, c.col).cmp(&(row, col)))
            .ok()
    }

    /// Fills `out` with the occupied cells of the 5 x 5 block around cell `c` (itself included).
    fn hood(&self, c: usize, out: &mut Vec<u32>) {
        out.clear();
        self.for_each_cell(c, Ring::Hood, |d| out.push(d as u32));
    }

    /// Calls `f` with each occupied cell `ring`'s steps away from cell `c`.
    #[inline]
    fn for_each_cell(&self, c: usize, ring: Ring, mut f: impl FnMut(usize)) {
        let cell = self.cells[c];
        if self.dense {
            // The table is small (bounded by the point count) and padded by the block's reach.
            let here = (cell.row as usize + PAD) * self.stride + cell.col as usize + PAD;
            for &offset in &self.offsets[ring as usize] {
                let d = self.table[here.wrapping_add_signed(offset)];
                if d != 0 {
                    f(d as usize - 1);
                }
            }
            return;
        }
        for &(dr, dc) in RING_STEPS[ring as usize] {
            // A step off either end of u64 names no cell (and must not alias another).
            let (Some(row), Some(col)) = (
                cell.row.checked_add_signed(dr),
                cell.col.checked_add_signed(dc),
            ) else {
                continue;
            };
            if let Some(d) = self.cell_at(row, col) {
                f(d);
            }
        }
    }
}

/// The sets of steps between cells that the stages walk.
#[derive(Clone, Copy, Debug)]
enum Ring {
    /// The 5 x 5 block, the cell itself first, then the 8 cells around it, then the 16 two
    /// steps away.
    Hood,
    /// The steps of the 8 cells around that lead to later cells in row-major order.
    ForwardInner,
    /// The steps of the 16 cells two steps away that lead to later cells in row-major order.
    ForwardOuter,
}

/// Each [`Ring`]'s `(row, col)` steps.
const RING_STEPS: [&[(i64, i64)]; 3] = [&HOOD, &FORWARD_INNER, &FORWARD_OUTER];

const HOOD: [(i64, i64); 25] = [
    (0, 0),
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
    (-2, -2),
    (-2, -1),
    (-2, 0),
    (-2, 1),
    (-2, 2),
    (-1, -2),
    (-1, 2),
    (0, -2),
    (0, 2),
    (1, -2),
    (1, 2),
    (2, -2),
    (2, -1),
    (2, 0),
    (2, 1),
    (2, 2),
];

const FORWARD_INNER: [(i64, i64); 4] = [(0, 1), (1, -1), (1, 0), (1, 1)];

const FORWARD_OUTER: [(i64, i64); 8] = [
    (0, 2),
    (1, -2),
    (1, 2),
    (2, -2),
    (2, -1),
    (2, 0),
    (2, 1),
    (2, 2),
];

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
        #![proptest_config(ProptestConfig::with_cases(crate::testing::proptest_cases(300)))]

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
        fn a_reused_workspace_matches_a_fresh_run(
            runs in prop::collection::vec(
                (points_strategy(60, 1.0), 0.02f64..0.4, 1usize..5, 0u8..3),
                1..6,
            ),
        ) {
            // Dense and sparse layouts and changing extents in turn: whatever one run leaves
            // in the buffers must not leak into the next.
            let mut workspace = DbscanWorkspace::default();
            for (points, eps_m, min_points, shape) in runs {
                let points: Vec<_> = points
                    .iter()
                    .enumerate()
                    .map(|(i, p)| match shape {
                        0 => *p,
                        1 => Point2::new(p.x * 4.0, p.y * 0.5),
                        _ if i % 2 == 0 => Point2::new(p.x + 1000.0, p.y),
                        _ => *p,
                    })
                    .collect();
                let settings = DbscanSettings { eps_m, min_points };
                prop_assert_eq!(
                    workspace.run(&points, &settings).expect("valid settings"),
                    dbscan(&points, &settings).expect("valid settings")
                );
            }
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
