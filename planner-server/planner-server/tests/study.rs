//! `planner-server study table2 --quick` as a user runs it: the files it writes, and what
//! they must say whatever the machine's speed.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn run_quick(name: &str) -> PathBuf {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("study")
        .join(name);
    let _ = std::fs::remove_dir_all(&out);
    let status = Command::new(env!("CARGO_BIN_EXE_planner-server"))
        .current_dir(env!("CARGO_TARGET_TMPDIR"))
        .args(["study", "table2", "--quick", "--out"])
        .arg(&out)
        .output()
        .expect("the binary runs");
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let stdout = String::from_utf8_lossy(&status.stdout);
    assert!(stdout.contains("centre (the demo's values)"), "{stdout}");
    for file in ["table2.csv", "table2.md", "table2.svg"] {
        assert!(
            stdout.contains(&format!("wrote {}", out.join(file).display())),
            "{stdout}"
        );
    }
    out
}

/// The CSV as rows of column name to value.
fn rows(csv: &str) -> Vec<HashMap<String, String>> {
    let mut lines = csv.lines();
    let header: Vec<String> = lines
        .next()
        .expect("a header")
        .split(',')
        .map(String::from)
        .collect();
    lines
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            assert_eq!(cells.len(), header.len(), "{line}");
            header
                .iter()
                .cloned()
                .zip(cells.into_iter().map(String::from))
                .collect()
        })
        .collect()
}

fn number(row: &HashMap<String, String>, column: &str) -> f64 {
    row[column]
        .parse()
        .unwrap_or_else(|_| panic!("{column} = {:?}", row[column]))
}

#[test]
fn the_quick_study_writes_its_table_and_figure_and_they_say_what_the_runs_did() {
    let out = run_quick("a");
    let csv = std::fs::read_to_string(out.join("table2.csv")).expect("table2.csv");
    let rows = rows(&csv);
    for column in [
        "sweep",
        "parameter",
        "value",
        "model",
        "seed",
        "reached",
        "contact",
        "path_length_m",
        "ratio_to_circle",
        "closest_obstacle2_m",
        "steer_obstacle2_rad",
    ] {
        assert!(rows[0].contains_key(column), "no column {column}");
    }
    // Every sweep ran, every setting with the three models.
    for sweep in ["one-at-a-time", "obstacles", "grid"] {
        let n = rows.iter().filter(|r| r["sweep"] == sweep).count();
        assert!(n > 0 && n % 3 == 0, "{sweep}: {n} rows");
    }
    // A ratio is finite and positive wherever both runs reached the goal.
    let by_setting = |r: &HashMap<String, String>| {
        (
            r["sweep"].clone(),
            r["parameter"].clone(),
            r["value"].clone(),
            r["parameter2"].clone(),
            r["value2"].clone(),
            r["obstacles"].clone(),
            r["seed"].clone(),
        )
    };
    let circles: HashMap<_, _> = rows
        .iter()
        .filter(|r| r["model"] == "circle-centroid")
        .map(|r| (by_setting(r), r))
        .collect();
    let mut compared = 0;
    for r in rows.iter().filter(|r| r["model"] != "circle-centroid") {
        let circle = circles[&by_setting(r)];
        if r["reached"] == "true" && circle["reached"] == "true" {
            let ratio = number(r, "ratio_to_circle");
            assert!(ratio.is_finite() && ratio > 0.0, "{r:?}");
            let expected = number(r, "path_length_m") / number(circle, "path_length_m");
            assert!((ratio - expected).abs() < 1e-5, "{r:?}");
            compared += 1;
        }
    }
    assert!(compared > 20, "{compared} ellipse runs compared");
    // The models plan differently: at the centre (the c1 sweep's 1.0), the circle's path and
    // the paper ellipse's are not the same.
    let centre = |model: &str| {
        let r = rows
            .iter()
            .find(|r| {
                r["sweep"] == "one-at-a-time"
                    && r["parameter"] == "c1"
                    && r["value"] == "1"
                    && r["model"] == model
            })
            .expect("the centre's run");
        number(r, "path_length_m")
    };
    let (circle, ellipse) = (centre("circle-centroid"), centre("ellipse-paper"));
    assert!(circle > 1.69 && ellipse > 1.69, "{circle} {ellipse}");
    assert!((circle - ellipse).abs() > 1e-3, "{circle} {ellipse}");
    // The knobs reach the runs: c2 moves the circle's path; c1 cannot (with omega the only
    // input, L_g V = 0 and the CLF row sets only the slack).
    let paths = |parameter: &str| -> Vec<f64> {
        rows.iter()
            .filter(|r| {
                r["sweep"] == "one-at-a-time"
                    && r["parameter"] == parameter
                    && r["model"] == "circle-centroid"
            })
            .map(|r| number(r, "path_length_m"))
            .collect()
    };
    let c2 = paths("c2");
    assert!(c2.iter().any(|p| (p - c2[0]).abs() > 1e-3), "{c2:?}");
    let c1 = paths("c1");
    assert!(c1.iter().all(|p| (p - c1[0]).abs() < 1e-9), "{c1:?}");

    let md = std::fs::read_to_string(out.join("table2.md")).expect("table2.md");
    for heading in [
        "## One knob at a time",
        "### start_heading_deg",
        "### noise_std_m",
        "## Grid",
        "## What each obstacle costs",
        "### How far each barrier reaches",
    ] {
        assert!(md.contains(heading), "no {heading:?} in table2.md");
    }
    let svg = std::fs::read_to_string(out.join("table2.svg")).expect("table2.svg");
    roxmltree::Document::parse(&svg).expect("table2.svg is XML");
    assert!(svg.contains("the paper&apos;s Table 2") || svg.contains("the paper's Table 2"));

    // Deterministic: a second run writes the same table.
    let again = run_quick("b");
    assert_eq!(
        std::fs::read_to_string(again.join("table2.csv")).expect("table2.csv"),
        csv
    );
}
