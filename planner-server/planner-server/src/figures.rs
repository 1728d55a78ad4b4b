//! Figures as SVG, drawn with `plotters`: `demo`'s trajectories and barrier values, `sim
//! --plot`'s paths, `eval`'s comparison and its thumbnails of failed runs, `inspect
//! --plot`'s clusters and models, and `study table2`'s ratios and grid. Pure: data in, an SVG string out; the binary writes it.
//!
//! Every world figure goes through `world_chart`: equal aspect (a metre is as long across
//! as up), axes in metres with ticks, the world's obstacles in grey, and a legend.

use crate::eval::EvalReport;
use crate::inspect::{InspectReport, ModelReport};
use crate::report::AreaRow;
use crate::sim::{RobotRun, TraceRow};
use crate::study::{Knob, Study};
use fleet_sim::geometry::Shape;
use fleet_sim::world::World;
use planner_core::perception::ModelKind;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Why a figure could not be drawn (plotters' own error, as text: it is generic over the
/// backend and not `Send`).
#[derive(Debug, thiserror::Error)]
#[error("drawing the figure {figure}: {reason}")]
pub struct FigureError {
    pub figure: &'static str,
    pub reason: String,
}

/// Turns plotters' error into ours, naming the figure.
fn fail<E: std::fmt::Display>(figure: &'static str) -> impl Fn(E) -> FigureError {
    move |e| FigureError {
        figure,
        reason: e.to_string(),
    }
}

/// Colours of the lines (paths, models, controllers), one per series in turn. Red is left
/// out: it marks contacts.
pub const SERIES_COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The contact marker's colour (a filled triangle), used for nothing else.
pub const CONTACT_COLOUR: RGBColor = RGBColor(214, 0, 28);
/// Obstacles' fill.
pub const OBSTACLE_COLOUR: RGBColor = RGBColor(170, 170, 170);
/// Noise points of `inspect`.
const NOISE_COLOUR: RGBColor = RGBColor(160, 160, 160);
/// Stroke width of a robot's path and of a cluster's model, px; other lines are thinner.
pub const PATH_STROKE_PX: u32 = 2;
/// Stroke width of a model's piece in `inspect --plot`, px.
pub const PIECE_STROKE_PX: u32 = 1;
/// Segments of an ellipse's or a circle's outline.
const OUTLINE_SEGMENTS: usize = 72;

/// `colour` as SVG writes it (`#RRGGBB`), for readers that look for a series.
pub fn svg_colour(colour: RGBColor) -> String {
    format!("#{:02X}{:02X}{:02X}", colour.0, colour.1, colour.2)
}

fn series_colour(k: usize) -> RGBColor {
    SERIES_COLOURS[k % SERIES_COLOURS.len()]
}

/// A rectangle of the world, m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bounds {
    pub x0_m: f64,
    pub x1_m: f64,
    pub y0_m: f64,
    pub y1_m: f64,
}

impl Bounds {
    /// Nothing yet: the first point included sets it.
    pub fn empty() -> Self {
        Bounds {
            x0_m: f64::INFINITY,
            x1_m: f64::NEG_INFINITY,
            y0_m: f64::INFINITY,
            y1_m: f64::NEG_INFINITY,
        }
    }

    /// The world's obstacles and every robot's start and goal.
    pub fn of_world(world: &World) -> Self {
        let mut b = Bounds::empty();
        for shape in &world.shapes {
            match shape {
                Shape::Polygon { vertices } => vertices.iter().for_each(|v| b.include(v[0], v[1])),
                Shape::Circle { center, radius_m } => {
                    b.include(center[0] - radius_m, center[1] - radius_m);
                    b.include(center[0] + radius_m, center[1] + radius_m);
                }
            }
        }
        for r in &world.robots {
            b.include(r.start.x_m, r.start.y_m);
            b.include(r.goal[0], r.goal[1]);
        }
        b
    }

    /// Grows to hold `(x_m, y_m)`; a point that is not finite is left out.
    pub fn include(&mut self, x_m: f64, y_m: f64) {
        if x_m.is_finite() && y_m.is_finite() {
            self.x0_m = self.x0_m.min(x_m);
            self.x1_m = self.x1_m.max(x_m);
            self.y0_m = self.y0_m.min(y_m);
            self.y1_m = self.y1_m.max(y_m);
        }
    }

    /// `margin_m` more on every side; an empty rectangle becomes the square of 1 m about
    /// the origin, and a line or a point gets some width.
    fn padded(self, margin_m: f64) -> Self {
        if self.x0_m > self.x1_m || self.y0_m > self.y1_m {
            return Bounds {
                x0_m: -1.0,
                x1_m: 1.0,
                y0_m: -1.0,
                y1_m: 1.0,
            };
        }
        Bounds {
            x0_m: self.x0_m - margin_m,
            x1_m: self.x1_m + margin_m,
            y0_m: self.y0_m - margin_m,
            y1_m: self.y1_m + margin_m,
        }
    }

    fn width_m(&self) -> f64 {
        self.x1_m - self.x0_m
    }

    fn height_m(&self) -> f64 {
        self.y1_m - self.y0_m
    }

    /// Widened about its centre, across or up, so that a plot area of `w_px` by `h_px`
    /// shows a metre as long across as up.
    fn with_aspect(self, w_px: f64, h_px: f64) -> Self {
        let scale = (w_px / self.width_m()).min(h_px / self.height_m());
        let (cx, cy) = (0.5 * (self.x0_m + self.x1_m), 0.5 * (self.y0_m + self.y1_m));
        let (hw, hh) = (0.5 * w_px / scale, 0.5 * h_px / scale);
        Bounds {
            x0_m: cx - hw,
            x1_m: cx + hw,
            y0_m: cy - hh,
            y1_m: cy + hh,
        }
    }
}

/// Layout of a chart: the margin about it and the label areas below and left of it, px.
const MARGIN_PX: u32 = 12;
const X_LABEL_PX: u32 = 40;
const Y_LABEL_PX: u32 = 56;
/// Height of a panel's title, px.
const TITLE_PX: u32 = 28;

/// The size of a world figure whose plot area holds `bounds` at equal aspect in `width_px`
/// and has `legend_px` more on its right for the legend; its height kept between a third
/// and one and a half of `width_px`.
fn world_figure_size(bounds: Bounds, width_px: u32, legend_px: u32) -> (u32, u32) {
    let plot_w = f64::from(width_px - 2 * MARGIN_PX - Y_LABEL_PX);
    let plot_h = plot_w * bounds.height_m() / bounds.width_m();
    let h = plot_h + f64::from(2 * MARGIN_PX + X_LABEL_PX + TITLE_PX);
    let h = h.clamp(f64::from(width_px) / 3.0, 1.5 * f64::from(width_px));
    (width_px + legend_px, h.round() as u32)
}

type SvgArea<'s> = DrawingArea<SVGBackend<'s>, Shift>;
type XyChart<'a, 's> =
    ChartContext<'a, SVGBackend<'s>, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// A chart of the world on `area`: `bounds` (widened to equal aspect, and on the right by
/// `legend_px` of empty world where the legend goes), axes `x [m]` and `y [m]` with ticks,
/// and `world`'s obstacles filled grey (in the legend as "obstacle"). Callers draw on it and
/// then [`legend`].
fn world_chart<'a, 's>(
    area: &'a SvgArea<'s>,
    bounds: Bounds,
    world: Option<&World>,
    legend_px: u32,
    figure: &'static str,
) -> Result<XyChart<'a, 's>, FigureError> {
    let (w, h) = area.dim_in_pixel();
    let plot_w = f64::from(
        w.saturating_sub(2 * MARGIN_PX + Y_LABEL_PX + legend_px)
            .max(10),
    );
    let plot_h = f64::from(h.saturating_sub(2 * MARGIN_PX + X_LABEL_PX).max(10));
    let mut b = bounds.with_aspect(plot_w, plot_h);
    b.x1_m += f64::from(legend_px) * b.width_m() / plot_w;
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(b.x0_m..b.x1_m, b.y0_m..b.y1_m)
        .map_err(fail(figure))?;
    chart
        .configure_mesh()
        .x_desc("x [m]")
        .y_desc("y [m]")
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(215, 215, 215))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(fail(figure))?;
    if let Some(world) = world {
        let style = OBSTACLE_COLOUR.filled();
        let outlines: Vec<Vec<(f64, f64)>> = world.shapes.iter().map(shape_outline).collect();
        chart
            .draw_series(outlines.into_iter().map(|o| Polygon::new(o, style)))
            .map_err(fail(figure))?
            .label("obstacle")
            .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], style));
    }
    Ok(chart)
}

/// The legend of `chart`, in its upper right corner over a white veil.
fn legend<'a, 's: 'a>(
    chart: &mut XyChart<'a, 's>,
    figure: &'static str,
) -> Result<(), FigureError> {
    legend_at(chart, SeriesLabelPosition::UpperRight, figure)
}

/// The legend of `chart` at `position`, over a white veil.
fn legend_at<'a, 's: 'a>(
    chart: &mut XyChart<'a, 's>,
    position: SeriesLabelPosition,
    figure: &'static str,
) -> Result<(), FigureError> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(120, 120, 120))
        .label_font(("sans-serif", 13))
        .draw()
        .map_err(fail(figure))
}

/// An obstacle's outline, m (a circle as a polygon of [`OUTLINE_SEGMENTS`] sides).
fn shape_outline(shape: &Shape) -> Vec<(f64, f64)> {
    match shape {
        Shape::Polygon { vertices } => vertices.iter().map(|v| (v[0], v[1])).collect(),
        Shape::Circle { center, radius_m } => {
            ellipse_outline([center[0], center[1]], *radius_m, *radius_m, 0.0)
        }
    }
}

/// An ellipse's closed outline (first point repeated last), m: centre, semi-axes and the
/// major axis's angle from +x.
fn ellipse_outline(center: [f64; 2], a_m: f64, b_m: f64, phi_rad: f64) -> Vec<(f64, f64)> {
    let (s, c) = phi_rad.sin_cos();
    (0..=OUTLINE_SEGMENTS)
        .map(|k| {
            let t = std::f64::consts::TAU * k as f64 / OUTLINE_SEGMENTS as f64;
            let (u, v) = (a_m * t.cos(), b_m * t.sin());
            (center[0] + c * u - s * v, center[1] + s * u + c * v)
        })
        .collect()
}

/// The caption over a panel, and the area below it.
fn titled<'s>(
    area: &SvgArea<'s>,
    title: &str,
    figure: &'static str,
) -> Result<SvgArea<'s>, FigureError> {
    area.titled(title, ("sans-serif", 16)).map_err(fail(figure))
}

/// How a robot's run ended, for the marker at its end.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Ending {
    /// At its goal without contact: no marker.
    Reached,
    /// Touched an obstacle or another robot here, m.
    Contact([f64; 2]),
    /// Stopped short of its goal here, m (out of time, or stuck).
    Stopped([f64; 2]),
}

/// One robot's path on a world figure.
#[derive(Clone, Debug, PartialEq)]
pub struct RobotPath {
    pub label: String,
    /// The true positions, m, one per planning step.
    pub points_m: Vec<[f64; 2]>,
    pub start_m: [f64; 2],
    pub goal_m: [f64; 2],
    pub ending: Ending,
}

impl RobotPath {
    /// Robot `index` of `world` as `run` drove it, under `label`.
    pub fn of_run(world: &World, index: usize, run: &RobotRun, label: String) -> Self {
        let points_m: Vec<[f64; 2]> = run.trace.iter().map(|t| [t.x, t.y]).collect();
        let (start_m, goal_m) = world.robots.get(index).map_or(
            (points_m.first().copied().unwrap_or_default(), [f64::NAN; 2]),
            |r| ([r.start.x_m, r.start.y_m], r.goal),
        );
        RobotPath {
            label,
            start_m,
            goal_m,
            ending: ending_of(run),
            points_m,
        }
    }
}

/// How `run` ended: a contact where the trace first reports no clearance (the simulator
/// stops a robot at its first contact, so its last position otherwise), short of the goal at
/// its last position, or at its goal.
pub fn ending_of(run: &RobotRun) -> Ending {
    let at = |t: &TraceRow| [t.x, t.y];
    let last = run.trace.last().map(at).unwrap_or([f64::NAN; 2]);
    if run.summary.collided {
        let first = run.trace.iter().find(|t| t.clearance_m <= 0.0).map(at);
        Ending::Contact(first.unwrap_or(last))
    } else if run.summary.reached {
        Ending::Reached
    } else {
        Ending::Stopped(last)
    }
}

/// Draws `paths` on `chart`: each in its own colour from the `first_colour`th of
/// [`SERIES_COLOURS`] on (in the legend under its label), every
/// start (filled circle) and goal (ring), and the endings: contacts as red triangles,
/// stops short of the goal as crosses. Start, goal, contact and stop are each one legend
/// entry, with the number of contacts in the contact's.
fn draw_paths(
    chart: &mut XyChart<'_, '_>,
    paths: &[RobotPath],
    first_colour: usize,
    figure: &'static str,
) -> Result<(), FigureError> {
    for (k, path) in paths.iter().enumerate() {
        let style = series_colour(first_colour + k).stroke_width(PATH_STROKE_PX);
        chart
            .draw_series(LineSeries::new(
                path.points_m.iter().map(|p| (p[0], p[1])),
                style,
            ))
            .map_err(fail(figure))?
            .label(path.label.clone())
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
    }
    let black = BLACK.filled();
    chart
        .draw_series(
            paths
                .iter()
                .map(|p| Circle::new((p.start_m[0], p.start_m[1]), 4, black)),
        )
        .map_err(fail(figure))?
        .label("start")
        .legend(move |(x, y)| Circle::new((x + 7, y), 4, black));
    let ring = BLACK.stroke_width(2);
    chart
        .draw_series(
            paths
                .iter()
                .filter(|p| p.goal_m.iter().all(|v| v.is_finite()))
                .map(|p| Circle::new((p.goal_m[0], p.goal_m[1]), 6, ring)),
        )
        .map_err(fail(figure))?
        .label("goal")
        .legend(move |(x, y)| Circle::new((x + 7, y), 6, ring));
    let (mut contacts, mut stops): (Vec<[f64; 2]>, Vec<[f64; 2]>) = (Vec::new(), Vec::new());
    // A run without a step has no position to mark (NaN): counted in the legend, not drawn.
    let finite = |at: &&[f64; 2]| at.iter().all(|v| v.is_finite());
    for p in paths {
        match p.ending {
            Ending::Contact(at) => contacts.push(at),
            Ending::Stopped(at) => stops.push(at),
            Ending::Reached => {}
        }
    }
    let red = CONTACT_COLOUR.filled();
    chart
        .draw_series(
            contacts
                .iter()
                .filter(finite)
                .map(|c| TriangleMarker::new((c[0], c[1]), 8, red)),
        )
        .map_err(fail(figure))?
        .label(format!("contact ({})", contacts.len()))
        .legend(move |(x, y)| TriangleMarker::new((x + 7, y), 7, red));
    if !stops.is_empty() {
        let cross = BLACK.stroke_width(2);
        chart
            .draw_series(
                stops
                    .iter()
                    .filter(finite)
                    .map(|s| Cross::new((s[0], s[1]), 6, cross)),
            )
            .map_err(fail(figure))?
            .label(format!("stopped short ({})", stops.len()))
            .legend(move |(x, y)| Cross::new((x + 7, y), 5, cross));
    }
    Ok(())
}

/// The bounds of `world` and of every point of `paths`, with a margin.
fn paths_bounds(world: &World, paths: &[RobotPath]) -> Bounds {
    let mut b = Bounds::of_world(world);
    for p in paths {
        p.points_m.iter().for_each(|q| b.include(q[0], q[1]));
    }
    b.padded(0.3)
}

/// `sim --plot`'s `paths.svg`: the world, every robot's path with its start and goal, and
/// where robots touched something.
pub fn paths_svg(world: &World, paths: &[RobotPath], title: &str) -> Result<String, FigureError> {
    world_figure(world, paths, title, (760, 200), "paths.svg")
}

/// A failed run's thumbnail: the world, that robot's path, and where it failed.
pub fn failure_svg(world: &World, path: &RobotPath, title: &str) -> Result<String, FigureError> {
    world_figure(
        world,
        std::slice::from_ref(path),
        title,
        (380, 170),
        "failure thumbnail",
    )
}

fn world_figure(
    world: &World,
    paths: &[RobotPath],
    title: &str,
    (width_px, legend_px): (u32, u32),
    figure: &'static str,
) -> Result<String, FigureError> {
    let bounds = paths_bounds(world, paths);
    let mut svg = String::new();
    {
        let size = world_figure_size(bounds, width_px, legend_px);
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(fail(figure))?;
        let area = titled(&root, title, figure)?;
        let mut chart = world_chart(&area, bounds, Some(world), legend_px, figure)?;
        draw_paths(&mut chart, paths, 0, figure)?;
        legend(&mut chart, figure)?;
        root.present().map_err(fail(figure))?;
    }
    Ok(svg)
}

/// A run of `demo` under its label.
#[derive(Clone, Copy, Debug)]
pub struct LabelledRun<'a> {
    pub label: &'a str,
    pub run: &'a RobotRun,
}

/// `demo`'s `trajectories.svg` (Figs. 4, 6, 7): two panels side by side over the true
/// obstacles, the paper's controller with each model on the left (with the largest cluster
/// of each obstacle, points in black, and every model fitted to it: solid, and dashed grown
/// by `d_safe_m`), and the default configuration's runs (`default`) on the right.
pub fn trajectories_svg(
    world: &World,
    paper: &[LabelledRun<'_>],
    default: &[LabelledRun<'_>],
    rows: &[AreaRow],
    d_safe_m: f64,
) -> Result<String, FigureError> {
    const FIGURE: &str = "trajectories.svg";
    let path_of = |r: &LabelledRun<'_>| RobotPath::of_run(world, 0, r.run, r.label.to_string());
    let paper_paths: Vec<RobotPath> = paper.iter().map(path_of).collect();
    let default_paths: Vec<RobotPath> = default.iter().map(path_of).collect();
    let all: Vec<RobotPath> = paper_paths.iter().chain(&default_paths).cloned().collect();
    let bounds = paths_bounds(world, &all);
    let (panel_w, panel_h) = world_figure_size(bounds, 640, 0);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (2 * panel_w, panel_h + TITLE_PX))
            .into_drawing_area();
        root.fill(&WHITE).map_err(fail(FIGURE))?;
        let root = titled(&root, &format!("{}: trajectories", world.name), FIGURE)?;
        let (left, right) = root.split_horizontally(panel_w);
        let left = titled(
            &left,
            "the paper's controller, each model (models: solid; with d_safe: dashed)",
            FIGURE,
        )?;
        let mut chart = world_chart(&left, bounds, Some(world), 0, FIGURE)?;
        draw_area_rows(&mut chart, rows, d_safe_m)?;
        draw_paths(&mut chart, &paper_paths, 0, FIGURE)?;
        legend(&mut chart, FIGURE)?;
        let right = titled(&right, "the default configuration", FIGURE)?;
        let mut chart = world_chart(&right, bounds, Some(world), 0, FIGURE)?;
        draw_paths(&mut chart, &default_paths, paper.len(), FIGURE)?;
        legend(&mut chart, FIGURE)?;
        root.present().map_err(fail(FIGURE))?;
    }
    Ok(svg)
}

/// The largest cluster of each obstacle (black points) and every model fitted to it, in
/// the colour of the run of that model: solid, and dashed grown by `d_safe_m`.
fn draw_area_rows(
    chart: &mut XyChart<'_, '_>,
    rows: &[AreaRow],
    d_safe_m: f64,
) -> Result<(), FigureError> {
    const FIGURE: &str = "trajectories.svg";
    let dot = BLACK.filled();
    chart
        .draw_series(
            rows.iter()
                .flat_map(|r| r.cluster.iter())
                .map(|p| Circle::new((p.x, p.y), 2, dot)),
        )
        .map_err(fail(FIGURE))?;
    for row in rows {
        for (k, (_, e, _)) in row.models.iter().enumerate() {
            let colour = series_colour(k);
            let c = [e.center.x, e.center.y];
            chart
                .draw_series(LineSeries::new(
                    ellipse_outline(c, e.a_m, e.b_m, e.phi_rad),
                    colour.stroke_width(1),
                ))
                .map_err(fail(FIGURE))?;
            chart
                .draw_series(DashedLineSeries::new(
                    ellipse_outline(c, e.a_m + d_safe_m, e.b_m + d_safe_m, e.phi_rad),
                    4,
                    3,
                    colour.stroke_width(1),
                ))
                .map_err(fail(FIGURE))?;
        }
    }
    Ok(())
}

/// `demo`'s `h_and_v.svg` (Figs. 5 and 8): min h and V over time, the paper's runs on the
/// left and the default configuration's on the right (their h is another function: the
/// clearance beyond the margin, m).
pub fn h_and_v_svg(
    paper: &[LabelledRun<'_>],
    default: &[LabelledRun<'_>],
) -> Result<String, FigureError> {
    const FIGURE: &str = "h_and_v.svg";
    type Pick = fn(&TraceRow) -> f64;
    let h: Pick = |t| t.min_h;
    let v: Pick = |t| t.clf_v;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (1200, 760)).into_drawing_area();
        root.fill(&WHITE).map_err(fail(FIGURE))?;
        let root = titled(&root, "Barrier and Lyapunov values over time", FIGURE)?;
        let panels = root.split_evenly((2, 2));
        // The default configuration's colours follow the paper's, as in trajectories.svg.
        let d = paper.len();
        let specs: [(&[LabelledRun<'_>], usize, &str, &str, Pick); 4] = [
            (
                paper,
                0,
                "the paper's controller: min h (eq. 9/12)",
                "min h [m²]",
                h,
            ),
            (
                default,
                d,
                "the default configuration: min h (clearance beyond the margin)",
                "min h [m]",
                h,
            ),
            (
                paper,
                0,
                "the paper's controller: V = |p - goal|²",
                "V [m²]",
                v,
            ),
            (
                default,
                d,
                "the default configuration: V = |p - goal|²",
                "V [m²]",
                v,
            ),
        ];
        for (area, (runs, first_colour, title, y_desc, pick)) in panels.iter().zip(specs) {
            let area = titled(area, title, FIGURE)?;
            time_panel(&area, runs, first_colour, y_desc, pick)?;
        }
        root.present().map_err(fail(FIGURE))?;
    }
    Ok(svg)
}

/// One panel of [`h_and_v_svg`]: `pick` of every run against t [s] (colours from the
/// `first_colour`th on), a dashed zero line, a legend of the runs.
fn time_panel(
    area: &SvgArea<'_>,
    runs: &[LabelledRun<'_>],
    first_colour: usize,
    y_desc: &str,
    pick: fn(&TraceRow) -> f64,
) -> Result<(), FigureError> {
    const FIGURE: &str = "h_and_v.svg";
    let finite = |t: &&TraceRow| pick(t).is_finite();
    let t_max_s = runs
        .iter()
        .flat_map(|r| r.run.trace.iter().map(|t| t.t))
        .fold(1.0, f64::max);
    let (lo, hi) = runs
        .iter()
        .flat_map(|r| r.run.trace.iter().filter(finite).map(pick))
        .fold((0.0f64, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    let hi = if hi > lo { hi } else { lo + 1.0 };
    let pad = 0.05 * (hi - lo);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(0.0..t_max_s, (lo - pad)..(hi + pad))
        .map_err(fail(FIGURE))?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_desc)
        .light_line_style(RGBColor(238, 238, 238))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(fail(FIGURE))?;
    chart
        .draw_series(DashedLineSeries::new(
            [(0.0, 0.0), (t_max_s, 0.0)],
            3,
            3,
            RGBColor(120, 120, 120).stroke_width(1),
        ))
        .map_err(fail(FIGURE))?;
    for (k, r) in runs.iter().enumerate() {
        let style = series_colour(first_colour + k).stroke_width(PATH_STROKE_PX);
        chart
            .draw_series(LineSeries::new(
                r.run.trace.iter().filter(finite).map(|t| (t.t, pick(t))),
                style,
            ))
            .map_err(fail(FIGURE))?
            .label(r.label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
    }
    legend(&mut chart, FIGURE)
}

/// `eval`'s `eval.svg`: per model (across) and controller (one bar colour each, in the
/// legend), the success rate (%) above and the mean path length over the successes (m)
/// below. A configuration without a success has no path bar.
pub fn eval_svg(report: &EvalReport) -> Result<String, FigureError> {
    const FIGURE: &str = "eval.svg";
    // Configurations are named `model / controller` ([`crate::eval::EvalConfig::on`]).
    let split = |name: &str| -> (String, String) {
        match name.split_once(" / ") {
            Some((m, c)) => (m.to_string(), c.to_string()),
            None => (name.to_string(), String::new()),
        }
    };
    let mut models: Vec<String> = Vec::new();
    let mut controllers: Vec<String> = Vec::new();
    for m in &report.models {
        let (model, controller) = split(&m.model);
        if !models.contains(&model) {
            models.push(model);
        }
        if !controllers.contains(&controller) {
            controllers.push(controller);
        }
    }
    // Each bar: (model index, controller index, value).
    let bars = |value: &dyn Fn(&crate::eval::ModelEval) -> f64| -> Vec<(usize, usize, f64)> {
        report
            .models
            .iter()
            .filter(|m| value(m).is_finite())
            .map(|m| {
                let (model, controller) = split(&m.model);
                let i = models.iter().position(|x| *x == model).unwrap_or(0);
                let j = controllers
                    .iter()
                    .position(|x| *x == controller)
                    .unwrap_or(0);
                (i, j, value(m))
            })
            .collect()
    };
    let success = bars(&|m| 100.0 * m.success_rate);
    let path = bars(&|m| m.mean_path_length_m);
    let runs = report.models.first().map_or(0, |m| m.worlds);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (960, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(fail(FIGURE))?;
        let root = titled(
            &root,
            &format!(
                "eval: suite {}, profile {}, {} worlds, {runs} robot runs per configuration",
                report.suite, report.profile, report.scenes
            ),
            FIGURE,
        )?;
        let (top, bottom) = root.split_vertically(340);
        let path_max_m = path.iter().map(|b| b.2).fold(0.0, f64::max).max(0.1);
        let panels = [
            (
                &top,
                "success rate",
                BarPanel {
                    y_desc: "success [%]",
                    bars: &success,
                    // Room above 100% for the legend.
                    y_max: 125.0,
                    with_legend: true,
                    value_text: |v| format!("{v:.0}%"),
                },
            ),
            (
                &bottom,
                "mean path length over the successes",
                BarPanel {
                    y_desc: "mean path length [m]",
                    bars: &path,
                    y_max: 1.15 * path_max_m,
                    with_legend: false,
                    value_text: |v| format!("{v:.2} m"),
                },
            ),
        ];
        for (area, title, panel) in panels {
            let area = titled(area, title, FIGURE)?;
            bar_panel(&area, &models, &controllers, &panel)?;
        }
        root.present().map_err(fail(FIGURE))?;
    }
    Ok(svg)
}

/// Every figure `eval` writes, as (path under its output folder, SVG): `eval.svg`, and a
/// thumbnail per failed run, `failures/<world index>-<world>-<configuration>-<robot>.svg`.
/// `worlds` are the suite `report` was made of.
pub fn eval_figures(
    report: &EvalReport,
    worlds: &[World],
) -> Result<Vec<(String, String)>, FigureError> {
    // File names keep letters, digits, `-` and `.`; anything else (`/`, spaces) becomes `_`.
    // A run of other characters becomes one `_`.
    let file_name = |s: &str| -> String {
        let mut out = String::new();
        for c in s.chars() {
            if c.is_ascii_alphanumeric() || c == '-' || c == '.' {
                out.push(c);
            } else if !out.ends_with('_') {
                out.push('_');
            }
        }
        out
    };
    let mut out = vec![("eval.svg".to_string(), eval_svg(report)?)];
    for f in &report.failures {
        let Some(world) = worlds.get(f.world_index) else {
            continue;
        };
        let how = match f.path.ending {
            Ending::Contact(_) => "contact",
            Ending::Stopped(_) => "stopped short of the goal",
            Ending::Reached => "reached",
        };
        let title = format!("{}: {}, {}: {how}", world.name, f.path.label, f.config);
        out.push((
            format!(
                "failures/{:03}-{}-{}-{}.svg",
                f.world_index,
                file_name(&world.name),
                file_name(&f.config),
                file_name(&f.path.label)
            ),
            failure_svg(world, &f.path, &title)?,
        ));
    }
    Ok(out)
}

/// What one panel of [`eval_svg`] shows.
struct BarPanel<'a> {
    y_desc: &'a str,
    /// (model index, controller index, value).
    bars: &'a [(usize, usize, f64)],
    y_max: f64,
    with_legend: bool,
    /// A bar's value as written over it.
    value_text: fn(f64) -> String,
}

/// One panel of [`eval_svg`]: grouped bars, a model per group, a controller per colour, each
/// bar's value over it.
fn bar_panel(
    area: &SvgArea<'_>,
    models: &[String],
    controllers: &[String],
    panel: &BarPanel<'_>,
) -> Result<(), FigureError> {
    const FIGURE: &str = "eval.svg";
    let n = models.len().max(1);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(-0.5..n as f64 - 0.5, 0.0..panel.y_max)
        .map_err(fail(FIGURE))?;
    let name_at = |x: &f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            models.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        // At most n labels over n units: one a unit, at the models' whole positions.
        .x_labels(n)
        .x_desc("model")
        .y_desc(panel.y_desc)
        .x_label_formatter(&name_at)
        .y_label_formatter(&|v| {
            // 100 rather than 100.0, 2.5 rather than 2.50.
            let s = format!("{v:.2}");
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        })
        .light_line_style(RGBColor(238, 238, 238))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 14))
        .draw()
        .map_err(fail(FIGURE))?;
    let width = 0.8 / controllers.len().max(1) as f64;
    for (j, controller) in controllers.iter().enumerate() {
        let style = series_colour(j).filled();
        let left = |i: usize| i as f64 - 0.4 + width * j as f64;
        let mine = || panel.bars.iter().filter(|b| b.1 == j);
        let series =
            chart
                .draw_series(mine().map(|&(i, _, v)| {
                    Rectangle::new([(left(i), 0.0), (left(i) + width, v)], style)
                }))
                .map_err(fail(FIGURE))?;
        if panel.with_legend {
            series
                .label(format!("controller {controller}"))
                .legend(move |(x, y)| Rectangle::new([(x, y - 5), (x + 14, y + 5)], style));
        }
        let above = ("sans-serif", 12)
            .into_font()
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Bottom));
        chart
            .draw_series(mine().map(|&(i, _, v)| {
                Text::new(
                    (panel.value_text)(v),
                    (left(i) + 0.5 * width, v),
                    above.clone(),
                )
            }))
            .map_err(fail(FIGURE))?;
    }
    if panel.with_legend {
        legend(&mut chart, FIGURE)?;
    }
    Ok(())
}

/// Room for `inspect --plot`'s legend, a line per cluster, px.
const INSPECT_LEGEND_PX: u32 = 280;

/// `inspect --plot`: the points (each cluster in its colour, noise grey), each cluster's
/// model (thick outline, its cluster's colour) and its pieces' models (thin outlines).
pub fn inspect_svg(report: &InspectReport, title: &str) -> Result<String, FigureError> {
    const FIGURE: &str = "inspect plot";
    let mut bounds = Bounds::empty();
    report
        .points
        .iter()
        .for_each(|p| bounds.include(p[0], p[1]));
    let mut grow_by = |m: &ModelReport| {
        bounds.include(m.center[0] - m.a, m.center[1] - m.a);
        bounds.include(m.center[0] + m.a, m.center[1] + m.a);
    };
    for c in &report.clusters {
        grow_by(&c.model);
        c.pieces.iter().for_each(|p| grow_by(&p.model));
    }
    let bounds = bounds.padded(0.2);
    let mut svg = String::new();
    {
        let size = world_figure_size(bounds, 720, INSPECT_LEGEND_PX);
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(fail(FIGURE))?;
        let area = titled(&root, title, FIGURE)?;
        let mut chart = world_chart(&area, bounds, None, INSPECT_LEGEND_PX, FIGURE)?;
        let noise: Vec<&[f64; 2]> = report
            .points
            .iter()
            .zip(&report.labels)
            .filter(|(_, &l)| l < 0)
            .map(|(p, _)| p)
            .collect();
        let grey = NOISE_COLOUR.filled();
        chart
            .draw_series(noise.iter().map(|p| Circle::new((p[0], p[1]), 2, grey)))
            .map_err(fail(FIGURE))?
            .label(format!(
                "noise ({} of {} points)",
                noise.len(),
                report.points.len()
            ))
            .legend(move |(x, y)| Circle::new((x + 7, y), 3, grey));
        for (k, cluster) in report.clusters.iter().enumerate() {
            let colour = series_colour(k);
            let dot = colour.filled();
            chart
                .draw_series(
                    report
                        .points
                        .iter()
                        .zip(&report.labels)
                        .filter(|(_, &l)| l >= 0 && l as u32 == cluster.id)
                        .map(|(p, _)| Circle::new((p[0], p[1]), 2, dot)),
                )
                .map_err(fail(FIGURE))?
                .label(format!(
                    "cluster {} ({} points, {} pieces)",
                    cluster.id,
                    cluster.size,
                    cluster.pieces.len()
                ))
                .legend(move |(x, y)| Circle::new((x + 7, y), 3, dot));
            let m = &cluster.model;
            chart
                .draw_series(LineSeries::new(
                    ellipse_outline(m.center, m.a, m.b, m.phi),
                    colour.stroke_width(PATH_STROKE_PX),
                ))
                .map_err(fail(FIGURE))?;
            for piece in &cluster.pieces {
                let m = &piece.model;
                chart
                    .draw_series(LineSeries::new(
                        ellipse_outline(m.center, m.a, m.b, m.phi),
                        colour.stroke_width(PIECE_STROKE_PX),
                    ))
                    .map_err(fail(FIGURE))?;
            }
        }
        // What the outlines are, once for every cluster: drawn off the plot, only the legend
        // shows them.
        let model_style = BLACK.stroke_width(PATH_STROKE_PX);
        chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
            .map_err(fail(FIGURE))?
            .label(format!("model ({})", report.model))
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], model_style));
        let piece_style = BLACK.stroke_width(PIECE_STROKE_PX);
        chart
            .draw_series(std::iter::empty::<PathElement<(f64, f64)>>())
            .map_err(fail(FIGURE))?
            .label("piece's model")
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], piece_style));
        legend(&mut chart, FIGURE)?;
        root.present().map_err(fail(FIGURE))?;
    }
    Ok(svg)
}

/// `study table2`'s `table2.svg`: above, per knob, each ellipse model's path over the
/// circle's (per cent, the median over the seeds with their range as a bar) against the
/// knob's value, with the zero line (below it the paper's ordering holds), the paper's
/// Table 2 (dashed) and the centre value (dotted); below, the 2-D grid over the two most
/// influential knobs as a heat map, blue where the paper's ellipse is shorter.
pub fn study_svg(study: &Study) -> Result<String, FigureError> {
    const FIGURE: &str = "table2.svg";
    const PANEL_COLS: usize = 4;
    let models = [ModelKind::EllipsePaper, ModelKind::EllipseMvee];
    let pc = |r: f64| 100.0 * (r - 1.0);
    let paper_pc = pc(crate::study::PAPER_RATIO);
    // One y range for every panel, so that the knobs compare by eye.
    let (mut lo, mut hi) = (paper_pc.min(0.0), 0.0f64);
    for knob in Knob::ALL {
        for (s, _) in study.sweep_of(knob) {
            for m in models {
                let r = study.ratio(s, m);
                for v in [r.min, r.max].into_iter().filter(|v| v.is_finite()) {
                    (lo, hi) = (lo.min(pc(v)), hi.max(pc(v)));
                }
            }
        }
    }
    let pad = 0.05 * (hi - lo).max(1.0);
    let (lo, hi) = (lo - pad, hi + pad);
    let rows = Knob::ALL.len().div_ceil(PANEL_COLS);
    let panel_h_px = 300;
    let grid_h_px = if study.grid.is_some() { 520 } else { 0 };
    let mut svg = String::new();
    {
        let size = (1600, TITLE_PX + panel_h_px * rows as u32 + grid_h_px);
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        root.fill(&WHITE).map_err(fail(FIGURE))?;
        let root = titled(
            &root,
            &format!(
                "The paper's scene under the paper's controller: ellipse path vs circle path, one knob at a time ({} seed(s); below 0 the ellipse is shorter, as in the paper's Table 2)",
                study.seeds
            ),
            FIGURE,
        )?;
        let (top, bottom) = root.split_vertically(panel_h_px * rows as u32);
        let panels = top.split_evenly((rows, PANEL_COLS));
        for (k, (area, knob)) in panels.iter().zip(Knob::ALL).enumerate() {
            let sweep = study.sweep_of(knob);
            let (x0, x1) = sweep
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, v)| {
                    (a.min(v), b.max(v))
                });
            let xpad = 0.05 * (x1 - x0).max(1e-9);
            let (x0, x1) = (x0 - xpad, x1 + xpad);
            let area = titled(
                area,
                &format!("{} ({})", knob.name(), knob.source()),
                FIGURE,
            )?;
            let mut chart = ChartBuilder::on(&area)
                .margin(MARGIN_PX)
                .x_label_area_size(X_LABEL_PX)
                .y_label_area_size(Y_LABEL_PX)
                .build_cartesian_2d(x0..x1, lo..hi)
                .map_err(fail(FIGURE))?;
            chart
                .configure_mesh()
                .x_desc(knob.name())
                .y_desc("path vs circle [%]")
                .x_labels(6)
                .light_line_style(RGBColor(238, 238, 238))
                .label_style(("sans-serif", 12))
                .axis_desc_style(("sans-serif", 13))
                .draw()
                .map_err(fail(FIGURE))?;
            let grey = RGBColor(120, 120, 120);
            chart
                .draw_series(LineSeries::new(
                    [(x0, 0.0), (x1, 0.0)],
                    grey.stroke_width(1),
                ))
                .map_err(fail(FIGURE))?
                .label("equal paths")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], grey));
            let paper_style = BLACK.stroke_width(1);
            chart
                .draw_series(DashedLineSeries::new(
                    [(x0, paper_pc), (x1, paper_pc)],
                    5,
                    4,
                    paper_style,
                ))
                .map_err(fail(FIGURE))?
                .label(format!("the paper's Table 2 ({paper_pc:+.2}%)"))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], paper_style));
            let c = study.centre_of(knob);
            chart
                .draw_series(DashedLineSeries::new(
                    [(c, lo), (c, hi)],
                    2,
                    3,
                    grey.stroke_width(1),
                ))
                .map_err(fail(FIGURE))?
                .label("centre (the demo's value)")
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], grey));
            for (j, model) in models.into_iter().enumerate() {
                // Coloured as in demo's figures: the circle first, then the paper's ellipse, then ours.
                let colour = series_colour(j + 1);
                let style = colour.stroke_width(PATH_STROKE_PX);
                let points: Vec<(f64, crate::study::Ratio)> = sweep
                    .iter()
                    .map(|&(s, v)| (v, study.ratio(s, model)))
                    .filter(|(_, r)| r.median.is_finite())
                    .collect();
                chart
                    .draw_series(LineSeries::new(
                        points.iter().map(|(v, r)| (*v, pc(r.median))),
                        style,
                    ))
                    .map_err(fail(FIGURE))?
                    .label(format!("{model} vs circle-centroid"))
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
                chart
                    .draw_series(
                        points
                            .iter()
                            .map(|(v, r)| Circle::new((*v, pc(r.median)), 3, colour.filled())),
                    )
                    .map_err(fail(FIGURE))?;
                chart
                    .draw_series(points.iter().map(|(v, r)| {
                        PathElement::new([(*v, pc(r.min)), (*v, pc(r.max))], colour.stroke_width(1))
                    }))
                    .map_err(fail(FIGURE))?;
            }
            // In the first panel's empty lower half, out of its curves' way.
            if k == 0 {
                legend_at(&mut chart, SeriesLabelPosition::LowerRight, FIGURE)?;
            }
        }
        if let Some((kx, ky)) = study.grid {
            let halves = bottom.split_evenly((1, 2));
            for (area, model) in halves.iter().zip(models) {
                let area = titled(
                    area,
                    &format!(
                        "{model} vs circle over {} and {} [%] (blue: ellipse shorter; red frame, n hit: its runs with contact)",
                        kx.name(),
                        ky.name()
                    ),
                    FIGURE,
                )?;
                heat_map(&area, study, model, (kx, ky))?;
            }
        }
        root.present().map_err(fail(FIGURE))?;
    }
    Ok(svg)
}

/// One heat map of [`study_svg`]: a cell per grid setting, blue where `model`'s path is
/// shorter than the circle's, red where longer, its per cent written in it.
fn heat_map(
    area: &SvgArea<'_>,
    study: &Study,
    model: ModelKind,
    (kx, ky): (Knob, Knob),
) -> Result<(), FigureError> {
    const FIGURE: &str = "table2.svg";
    // (x, y, ratio, runs of `model` with contact).
    let cells: Vec<(f64, f64, f64, usize)> = study
        .settings
        .iter()
        .enumerate()
        .filter(|(_, s)| s.sweep == crate::study::Sweep::Grid)
        .map(|(i, s)| {
            (
                s.knobs[0].1,
                s.knobs[1].1,
                study.ratio(i, model).median,
                study.contacts(i, model),
            )
        })
        .collect();
    let axis = |pick: fn(&(f64, f64, f64, usize)) -> f64| {
        let mut v: Vec<f64> = cells.iter().map(pick).collect();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (xs, ys) = (axis(|c| c.0), axis(|c| c.1));
    let index = |v: &[f64], x: f64| v.iter().position(|&a| a == x).unwrap_or(0) as f64;
    // Full colour at 10% or more: a few runs that circle for minutes (c2 = 0.25) must not
    // wash out the rest.
    let worst = cells
        .iter()
        .map(|c| (100.0 * (c.2 - 1.0)).abs())
        .filter(|v| v.is_finite())
        .fold(1.0, f64::max)
        .min(10.0);
    let mut chart = ChartBuilder::on(area)
        .margin(MARGIN_PX)
        .x_label_area_size(X_LABEL_PX)
        .y_label_area_size(Y_LABEL_PX)
        .build_cartesian_2d(-0.5..xs.len() as f64 - 0.5, -0.5..ys.len() as f64 - 0.5)
        .map_err(fail(FIGURE))?;
    let label_at = |values: &[f64], x: f64| {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            values
                .get(i as usize)
                .map(|v| format!("{v}"))
                .unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels(xs.len())
        .y_labels(ys.len())
        .x_desc(kx.name())
        .y_desc(ky.name())
        .x_label_formatter(&|x| label_at(&xs, *x))
        .y_label_formatter(&|y| label_at(&ys, *y))
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13))
        .draw()
        .map_err(fail(FIGURE))?;
    let colour = |ratio: f64| {
        if !ratio.is_finite() {
            return RGBColor(200, 200, 200);
        }
        // White at equal paths, full blue (shorter) or red (longer) at the worst cell.
        let t = ((100.0 * (ratio - 1.0)).abs() / worst).min(1.0);
        let fade = |full: u8| (255.0 - t * (255.0 - f64::from(full))).round() as u8;
        if ratio < 1.0 {
            RGBColor(fade(33), fade(102), fade(172))
        } else {
            RGBColor(fade(178), fade(24), fade(43))
        }
    };
    chart
        .draw_series(cells.iter().map(|&(x, y, r, hits)| {
            let (i, j) = (index(&xs, x), index(&ys, y));
            // A cell with a contact compares nothing: grey, whatever its ratio.
            let fill = if hits > 0 {
                colour(f64::NAN)
            } else {
                colour(r)
            };
            Rectangle::new([(i - 0.5, j - 0.5), (i + 0.5, j + 0.5)], fill.filled())
        }))
        .map_err(fail(FIGURE))?;
    // A cell where the ellipse touched an obstacle is framed in the contact colour.
    chart
        .draw_series(cells.iter().filter(|c| c.3 > 0).map(|&(x, y, _, _)| {
            let (i, j) = (index(&xs, x), index(&ys, y));
            Rectangle::new(
                [(i - 0.46, j - 0.46), (i + 0.46, j + 0.46)],
                CONTACT_COLOUR.stroke_width(3),
            )
        }))
        .map_err(fail(FIGURE))?;
    let centred = ("sans-serif", 12)
        .into_font()
        .color(&BLACK)
        .pos(Pos::new(HPos::Center, VPos::Center));
    chart
        .draw_series(cells.iter().map(|&(x, y, r, hits)| {
            let ratio = if r.is_finite() {
                format!("{:+.1}", 100.0 * (r - 1.0))
            } else {
                "-".into()
            };
            let text = if hits > 0 {
                format!("{ratio}, {hits} hit")
            } else {
                ratio
            };
            Text::new(text, (index(&xs, x), index(&ys, y)), centred.clone())
        }))
        .map_err(fail(FIGURE))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_aspect_keeps_the_centre_and_makes_a_metre_as_long_both_ways() {
        let b = Bounds {
            x0_m: 0.0,
            x1_m: 4.0,
            y0_m: 0.0,
            y1_m: 1.0,
        }
        .with_aspect(400.0, 400.0);
        assert!((b.width_m() - 4.0).abs() < 1e-12 && (b.height_m() - 4.0).abs() < 1e-12);
        assert!((b.y0_m + b.y1_m - 1.0).abs() < 1e-12, "centre kept: {b:?}");
    }

    fn row(t: f64, x: f64, clearance_m: f64) -> TraceRow {
        TraceRow {
            t,
            x,
            y: 0.0,
            theta: 0.0,
            v: 0.1,
            omega: 0.0,
            omega_ref: 0.0,
            min_h: 1.0,
            clf_v: 1.0,
            status: "solved",
            fallback: false,
            clusters: 0,
            clearance_m,
            odom_x: x,
            odom_y: 0.0,
            odom_theta: 0.0,
            nominal_v: f64::NAN,
            nominal_omega: f64::NAN,
        }
    }

    #[test]
    fn a_contact_is_marked_where_the_clearance_first_reached_zero() {
        let mut run = RobotRun::new("tb3_0".into());
        run.trace = vec![row(0.0, 0.0, 0.5), row(0.2, 0.4, 0.0), row(0.4, 0.4, 0.0)];
        run.summary.collided = true;
        assert_eq!(ending_of(&run), Ending::Contact([0.4, 0.0]));
        run.summary.collided = false;
        assert_eq!(ending_of(&run), Ending::Stopped([0.4, 0.0]));
        run.summary.reached = true;
        assert_eq!(ending_of(&run), Ending::Reached);
    }

    #[test]
    fn a_run_without_a_step_is_counted_but_not_drawn() {
        let world = World::from_toml(
            std::path::Path::new("w.toml"),
            "name = \"w\"\n[[robots]]\nid = \"tb3_0\"\nstart = [0.0, 0.0, 0.0]\ngoal = [1.0, 0.0]\n",
        )
        .expect("valid world");
        let mut run = RobotRun::new("tb3_0".into());
        run.summary.collided = true;
        let path = RobotPath::of_run(&world, 0, &run, "tb3_0".into());
        assert!(matches!(path.ending, Ending::Contact(at) if at[0].is_nan()));
        let svg = paths_svg(&world, &[path], "w").expect("drawn");
        assert!(svg.contains("contact (1)"));
        let red = format!("fill=\"{}\"", svg_colour(CONTACT_COLOUR));
        assert_eq!(svg.matches(&red).count(), 1, "the legend's triangle only");
    }

    #[test]
    fn an_ellipse_outline_is_closed_and_on_the_ellipse() {
        let o = ellipse_outline([1.0, 2.0], 0.5, 0.2, 0.3);
        assert_eq!(o.len(), OUTLINE_SEGMENTS + 1);
        assert_eq!(o.first(), o.last());
        let (s, c) = 0.3f64.sin_cos();
        for (x, y) in o {
            let (dx, dy) = (x - 1.0, y - 2.0);
            let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
            assert!(((u / 0.5).powi(2) + (v / 0.2).powi(2) - 1.0).abs() < 1e-9);
        }
    }
}
