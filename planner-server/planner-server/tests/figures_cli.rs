//! The figures (`demo`, `sim --plot`, `eval`, `inspect --plot`) as a user gets them: each
//! SVG read back with an XML parser of its own (roxmltree, not plotters) and checked against
//! what the same run reported in its JSON.

use planner_server::figures::PIECE_STROKE_PX;
use planner_server::figures::{svg_colour, CONTACT_COLOUR, OBSTACLE_COLOUR, PATH_STROKE_PX};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_planner-server"));
    c.current_dir(env!("CARGO_TARGET_TMPDIR"));
    c
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("figures_cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).expect("readable")).expect("JSON")
}

/// What a test looks for in a figure: its elements by tag, their attributes and its text.
struct Figure {
    text: String,
}

impl Figure {
    fn open(path: &Path) -> Self {
        let text =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        // Parsed once here so that a malformed file fails with its name.
        roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        Figure { text }
    }

    fn doc(&self) -> roxmltree::Document<'_> {
        roxmltree::Document::parse(&self.text).expect("parsed in open")
    }

    /// Every element `tag`'s attributes `names`, in document order.
    fn attrs(&self, tag: &str, names: &[&str]) -> Vec<Vec<String>> {
        self.doc()
            .descendants()
            .filter(|n| n.has_tag_name(tag))
            .map(|n| {
                names
                    .iter()
                    .map(|a| n.attribute(*a).unwrap_or_default().to_string())
                    .collect()
            })
            .collect()
    }

    /// Polylines of `stroke_px` with more than two points: series, not legend samples.
    fn lines(&self, stroke_px: u32) -> Vec<String> {
        self.attrs("polyline", &["stroke-width", "points", "stroke"])
            .into_iter()
            .filter(|a| a[0] == stroke_px.to_string() && a[1].split_whitespace().count() > 2)
            .map(|a| a[2].clone())
            .collect()
    }

    /// Elements `tag` filled `colour`.
    fn filled(&self, tag: &str, colour: &str) -> usize {
        self.attrs(tag, &["fill"])
            .iter()
            .filter(|a| a[0].eq_ignore_ascii_case(colour))
            .count()
    }

    /// The text of every `<text>`, trimmed.
    fn texts(&self) -> Vec<String> {
        self.doc()
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .map(|n| n.text().unwrap_or_default().trim().to_string())
            .collect()
    }

    fn assert_texts(&self, what: &str, needles: &[&str]) {
        let texts = self.texts();
        for needle in needles {
            assert!(
                texts.iter().any(|t| t == needle),
                "{what} has no text `{needle}`: {texts:?}"
            );
        }
    }
}

/// A world with a glass partition across one robot's route (`materials`, built in): that
/// robot's LiDAR sees through it and it drives into it, the other reaches its goal.
#[test]
fn sim_plot_draws_every_path_and_marks_each_contact() {
    let out = tmp("sim");
    ok(bin()
        .args([
            "sim",
            "--world",
            "materials",
            "--in-process",
            "--plot",
            "--out",
        ])
        .arg(&out)
        .output()
        .expect("run sim"));
    let summary = json(&out.join("summary.json"));
    let robots = summary["robots"].as_array().expect("robots");
    let contacts = robots.iter().filter(|r| r["collided"] == true).count();
    assert!(contacts >= 1, "the glass should be hit: {summary}");
    let fig = Figure::open(&out.join("paths.svg"));
    fig.assert_texts(
        "paths.svg",
        &["x [m]", "y [m]", "obstacle", "start", "goal"],
    );
    let paths = fig.lines(PATH_STROKE_PX);
    assert_eq!(paths.len(), robots.len(), "one path per robot");
    assert!(paths[0] != paths[1], "each path its own colour: {paths:?}");
    for r in robots {
        fig.assert_texts("paths.svg", &[r["id"].as_str().expect("id")]);
    }
    // A filled triangle per contact, and the legend's.
    assert_eq!(
        fig.filled("polygon", &svg_colour(CONTACT_COLOUR)),
        contacts + 1
    );
    fig.assert_texts("paths.svg", &[&format!("contact ({contacts})")]);
    // The world's seven obstacles.
    assert_eq!(fig.filled("polygon", &svg_colour(OBSTACLE_COLOUR)), 7);
}

#[test]
fn demo_figures_have_axes_units_and_the_default_run_beside_the_papers() {
    let out = tmp("demo");
    ok(bin()
        .args(["demo", "--in-process", "--out"])
        .arg(&out)
        .output()
        .expect("run demo"));
    let fig = Figure::open(&out.join("trajectories.svg"));
    fig.assert_texts(
        "trajectories.svg",
        &[
            "x [m]",
            "y [m]",
            "circle-centroid",
            "ellipse-paper",
            "ellipse-mvee",
            "ellipse-mvee / clearance (default)",
            "ellipse-mvee / clearance (default), lds01",
            "the default configuration",
        ],
    );
    // Three paper runs and the default configuration's two, one path each.
    assert_eq!(fig.lines(PATH_STROKE_PX).len(), 5);
    let fig = Figure::open(&out.join("h_and_v.svg"));
    fig.assert_texts(
        "h_and_v.svg",
        &["t [s]", "min h [m²]", "min h [m]", "V [m²]"],
    );
    // min h and V of each of the five runs.
    assert_eq!(fig.lines(PATH_STROKE_PX).len(), 10);
}

#[test]
fn eval_draws_its_comparison_and_a_thumbnail_per_failed_run() {
    let out = tmp("eval");
    let worlds = out.join("worlds");
    std::fs::create_dir_all(&worlds).expect("dir");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../proto/fleet-sim/worlds/materials.toml"),
        worlds.join("materials.toml"),
    )
    .expect("copy the world");
    let run = ok(bin()
        .args(["eval", "--suite", "structured", "--worlds"])
        .arg(&worlds)
        .args(["--models", "ellipse-mvee,circle-min", "--out"])
        .arg(&out)
        .output()
        .expect("run eval"));
    let report = json(&out.join("eval.json"));
    let models = report["models"].as_array().expect("models");
    assert_eq!(models.len(), 4);
    let per_world = report["per_world"].as_array().expect("per_world");
    let count = |field: &str| -> usize {
        per_world
            .iter()
            .flat_map(|w| w[field].as_array().expect("array").iter())
            .map(|n| n.as_u64().expect("count") as usize)
            .sum()
    };
    let runs: usize = per_world
        .iter()
        .map(|w| w["robots"].as_u64().expect("robots") as usize * models.len())
        .sum();
    let failed = runs - count("successes");
    let contacts = count("contacts");
    assert!(
        failed > 0 && contacts > 0,
        "the glass should be hit: {report}"
    );

    // The summary, whatever the log level, and no progress bar off a terminal.
    let stdout = String::from_utf8_lossy(&run.stdout);
    let line = format!("{runs} robot runs over 1 worlds and 4 configurations: ");
    assert!(stdout.contains(&line), "{stdout}");
    assert!(
        stdout.contains(&format!("{contacts} contacts, {failed} failed")),
        "{stdout}"
    );
    assert!(!String::from_utf8_lossy(&run.stderr).contains("worlds, eta"));

    let fig = Figure::open(&out.join("eval.svg"));
    fig.assert_texts(
        "eval.svg",
        &[
            "success [%]",
            "mean path length [m]",
            "model",
            "ellipse-mvee",
            "circle-min",
            "controller clearance",
            "controller paper",
        ],
    );
    // A success bar per configuration, a path bar per configuration with a success, and the
    // legend's sample of each controller.
    let with_success = models
        .iter()
        .filter(|m| m["successes"].as_u64() > Some(0))
        .count();
    let bars: usize = (0..2)
        .map(|j| {
            fig.filled(
                "rect",
                &svg_colour(planner_server::figures::SERIES_COLOURS[j]),
            )
        })
        .sum();
    assert_eq!(bars, models.len() + with_success + 2);
    // Each configuration's success rate written over its bar.
    for m in models {
        let rate = 100.0 * m["success_rate"].as_f64().expect("rate");
        fig.assert_texts("eval.svg", &[&format!("{rate:.0}%")]);
    }

    let thumbnails: Vec<PathBuf> = std::fs::read_dir(out.join("failures"))
        .expect("failures/")
        .map(|e| e.expect("entry").path())
        .collect();
    assert_eq!(thumbnails.len(), failed, "{thumbnails:?}");
    let mut contact_marks = 0;
    for t in &thumbnails {
        let fig = Figure::open(t);
        fig.assert_texts(&t.display().to_string(), &["x [m]", "y [m]"]);
        assert_eq!(fig.lines(PATH_STROKE_PX).len(), 1, "{}", t.display());
        contact_marks += fig.filled("polygon", &svg_colour(CONTACT_COLOUR)) - 1;
    }
    assert_eq!(contact_marks, contacts);
}

#[test]
fn inspect_plot_draws_a_model_per_cluster_and_per_piece() {
    let out = tmp("inspect");
    std::fs::create_dir_all(&out).expect("dir");
    let plot = out.join("room.svg");
    let scan =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../proto/fleet-sim/scans/room_2048.json");
    let run = ok(bin()
        .args(["inspect", "--piece-split-range", "10", "--scan"])
        .arg(&scan)
        .arg("--plot")
        .arg(&plot)
        .output()
        .expect("run inspect"));
    let report: Value = serde_json::from_slice(&run.stdout).expect("JSON");
    let clusters = report["clusters"].as_array().expect("clusters");
    let pieces: usize = clusters
        .iter()
        .map(|c| c["pieces"].as_array().expect("pieces").len())
        .sum();
    assert!(clusters.len() > 1 && pieces > 0, "{report}");
    let points = report["points"].as_array().expect("points").len();
    let noise = report["labels"]
        .as_array()
        .expect("labels")
        .iter()
        .filter(|l| l.as_i64() < Some(0))
        .count();

    let fig = Figure::open(&plot);
    fig.assert_texts("inspect plot", &["x [m]", "y [m]"]);
    assert_eq!(
        fig.lines(PATH_STROKE_PX).len(),
        clusters.len(),
        "a model per cluster"
    );
    assert_eq!(
        fig.lines(PIECE_STROKE_PX).len(),
        pieces,
        "a model per piece"
    );
    // Every point, and the legend's noise and cluster samples.
    assert_eq!(fig.attrs("circle", &[]).len(), points + 1 + clusters.len());
    fig.assert_texts(
        "inspect plot",
        &[&format!("noise ({noise} of {points} points)")],
    );
    for c in clusters {
        let label = format!(
            "cluster {} ({} points, {} pieces)",
            c["id"],
            c["size"],
            c["pieces"].as_array().expect("pieces").len()
        );
        fig.assert_texts("inspect plot", &[&label]);
    }
}

#[test]
fn inspect_plot_names_the_file_it_cannot_write() {
    let scan =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../proto/fleet-sim/scans/paper_360.json");
    let out = bin()
        .arg("inspect")
        .arg("--scan")
        .arg(&scan)
        .args(["--plot", "/nonexistent/dir/plot.svg"])
        .output()
        .expect("run inspect");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/dir/plot.svg"));
}
