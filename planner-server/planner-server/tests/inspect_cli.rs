//! `planner-server inspect` as a user runs it: files in, JSON or a clear error out.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_planner-server"))
}

fn shipped(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../proto/fleet-sim")
        .join(rel)
}

fn write_tmp(name: &str, text: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("inspect_cli");
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write tmp");
    path
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("run planner-server")
}

fn stdout_json(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is JSON")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn shipped_paper_scan_gives_the_documented_json() {
    let scan = shipped("scans/paper_360.json");
    for model in [
        "circle-centroid",
        "circle-min",
        "ellipse-paper",
        "ellipse-cover",
        "ellipse-mvee",
    ] {
        let v = stdout_json(&run(&[
            "inspect",
            "--scan",
            scan.to_str().expect("utf-8"),
            "--model",
            model,
        ]));
        let labels = v["labels"].as_array().expect("labels");
        assert_eq!(labels.len(), v["points"].as_array().expect("points").len());
        let clusters = v["clusters"].as_array().expect("clusters");
        assert!(
            !clusters.is_empty(),
            "the paper scene has obstacles in view"
        );
        for c in clusters {
            let m = &c["model"];
            assert_eq!(m["kind"], model);
            for key in ["a", "b", "phi", "area", "coverage"] {
                assert!(m[key].as_f64().is_some_and(f64::is_finite), "{key} in {m}");
            }
            assert_eq!(m["center"].as_array().expect("center").len(), 2);
            let size = c["size"].as_u64().expect("size") as usize;
            let id = c["id"].as_i64().expect("id");
            assert_eq!(
                labels.iter().filter(|l| l.as_i64() == Some(id)).count(),
                size
            );
            assert!(!c["hull"].as_array().expect("hull").is_empty());
            if model.starts_with("circle") {
                assert_eq!(m["a"], m["b"]);
                assert_eq!(m["phi"], 0.0);
            }
            if model != "ellipse-paper" {
                assert_eq!(m["coverage"], 1.0);
            }
        }
    }
}

/// Each cluster lists its pieces, each with a size, a model of the cluster's fields and a hull;
/// the pieces' sizes add up to the cluster's, and a single-piece cluster lists none.
#[test]
fn clusters_list_their_pieces() {
    let room = shipped("scans/room_2048.json");
    let v = stdout_json(&run(&["inspect", "--scan", room.to_str().expect("utf-8")]));
    let clusters = v["clusters"].as_array().expect("clusters");
    let mut split = 0;
    for c in clusters {
        let pieces = c["pieces"].as_array().expect("pieces");
        if pieces.is_empty() {
            continue;
        }
        split += 1;
        assert!(pieces.len() >= 2, "{c}");
        let sizes: u64 = pieces
            .iter()
            .map(|p| p["size"].as_u64().expect("size"))
            .sum();
        assert_eq!(sizes, c["size"].as_u64().expect("size"));
        for p in pieces {
            let m = &p["model"];
            assert_eq!(m["kind"], c["model"]["kind"]);
            for key in ["a", "b", "phi", "area"] {
                assert!(m[key].as_f64().is_some_and(f64::is_finite), "{key} in {m}");
            }
            assert_eq!(m["coverage"], 1.0);
            assert_eq!(m["center"].as_array().expect("center").len(), 2);
            assert!(!p["hull"].as_array().expect("hull").is_empty());
        }
    }
    assert!(split > 0, "the room's walls split into pieces");
    // A short wall is one piece.
    let mut csv = String::from("x,y\n");
    for i in 0..20 {
        csv += &format!("{},1.0\n", i as f64 * 0.01);
    }
    let path = write_tmp("short_wall.csv", &csv);
    let v = stdout_json(&run(&[
        "inspect",
        "--points",
        path.to_str().expect("utf-8"),
    ]));
    assert_eq!(v["clusters"][0]["pieces"], serde_json::json!([]));
}

#[test]
fn points_csv_with_two_blobs_and_noise() {
    let mut csv = String::from("x,y\n# a comment\n");
    for i in 0..6 {
        csv += &format!("{},0.0\n", i as f64 * 0.03);
    }
    csv += "\n5.0,5.0\n";
    for i in 0..6 {
        csv += &format!("2.0,{}\n", i as f64 * 0.03);
    }
    let path = write_tmp("blobs.csv", &csv);
    let v = stdout_json(&run(&[
        "inspect",
        "--points",
        path.to_str().expect("utf-8"),
    ]));
    let labels: Vec<i64> = v["labels"]
        .as_array()
        .expect("labels")
        .iter()
        .filter_map(Value::as_i64)
        .collect();
    assert_eq!(labels, [0, 0, 0, 0, 0, 0, -1, 1, 1, 1, 1, 1, 1]);
    assert_eq!(v["clusters"].as_array().expect("clusters").len(), 2);
}

#[test]
fn empty_inputs_give_zero_clusters_and_exit_zero() {
    let csv = write_tmp("header_only.csv", "x,y\n");
    let v = stdout_json(&run(&["inspect", "--points", csv.to_str().expect("utf-8")]));
    assert_eq!(v["clusters"].as_array().expect("clusters").len(), 0);
    let scan = write_tmp(
        "empty_scan.json",
        r#"{"angle_min": 0.0, "angle_increment": 0.0174533, "range_min": 0.12, "range_max": 3.5, "ranges": []}"#,
    );
    let v = stdout_json(&run(&["inspect", "--scan", scan.to_str().expect("utf-8")]));
    assert_eq!(v["clusters"].as_array().expect("clusters").len(), 0);
    // All returns invalid (LDS-01 zeros, LDS-02 nulls): still zero clusters.
    let scan = write_tmp(
        "no_returns.json",
        r#"{"angle_min": 0.0, "angle_increment": 0.5, "range_min": 0.12, "range_max": 3.5, "ranges": [0.0, null, 0.0, 9.0]}"#,
    );
    let v = stdout_json(&run(&["inspect", "--scan", scan.to_str().expect("utf-8")]));
    assert_eq!(v["clusters"].as_array().expect("clusters").len(), 0);
}

fn assert_refused(out: &Output, needles: &[&str]) {
    assert!(
        !out.status.success(),
        "should fail; stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    let err = stderr(out);
    for n in needles {
        assert!(err.contains(n), "stderr lacks {n:?}:\n{err}");
    }
}

#[test]
fn bad_files_are_refused_naming_file_and_line_or_field() {
    let missing = "/nonexistent/scan.json";
    assert_refused(&run(&["inspect", "--scan", missing]), &[missing]);

    let nan = write_tmp("nan.csv", "x,y\n0,0\n0.1,NaN\n");
    assert_refused(
        &run(&["inspect", "--points", nan.to_str().expect("utf-8")]),
        &["nan.csv", "line 3", "not finite"],
    );

    let word = write_tmp("word.csv", "x,y\n0,0\n0.1,0.2\nabc,1\n");
    assert_refused(
        &run(&["inspect", "--points", word.to_str().expect("utf-8")]),
        &["word.csv", "line 4", "not a number"],
    );

    let header = write_tmp("header.csv", "a,b\n0,0\n");
    assert_refused(
        &run(&["inspect", "--points", header.to_str().expect("utf-8")]),
        &["header.csv", "line 1", "x,y"],
    );

    let fields = write_tmp("fields.csv", "x,y\n0,0,0\n");
    assert_refused(
        &run(&["inspect", "--points", fields.to_str().expect("utf-8")]),
        &["line 2", "2 fields"],
    );

    let broken = write_tmp(
        "broken.json",
        "{\"angle_min\": 0.0,\n \"angle_increment\": oops}",
    );
    assert_refused(
        &run(&["inspect", "--scan", broken.to_str().expect("utf-8")]),
        &["broken.json", "line 2"],
    );

    let no_ranges = write_tmp(
        "no_ranges.json",
        r#"{"angle_min": 0.0, "angle_increment": 0.1, "range_min": 0.1, "range_max": 3.5}"#,
    );
    assert_refused(
        &run(&["inspect", "--scan", no_ranges.to_str().expect("utf-8")]),
        &["no_ranges.json", "ranges"],
    );

    let typo = write_tmp(
        "typo.json",
        r#"{"angle_min": 0.0, "angle_incr": 0.1, "range_min": 0.1, "range_max": 3.5, "ranges": []}"#,
    );
    assert_refused(
        &run(&["inspect", "--scan", typo.to_str().expect("utf-8")]),
        &["typo.json", "angle_incr"],
    );

    let window = write_tmp(
        "window.json",
        r#"{"angle_min": 0.0, "angle_increment": 0.1, "range_min": 4.0, "range_max": 3.5, "ranges": [1.0]}"#,
    );
    assert_refused(
        &run(&["inspect", "--scan", window.to_str().expect("utf-8")]),
        &["window.json", "range_min"],
    );

    let text_range = write_tmp(
        "text_range.json",
        r#"{"angle_min": 0.0, "angle_increment": 0.1, "range_min": 0.1, "range_max": 3.5, "ranges": [1.0, "far"]}"#,
    );
    assert_refused(
        &run(&["inspect", "--scan", text_range.to_str().expect("utf-8")]),
        &["text_range.json", "line 1"],
    );
}

#[test]
fn bad_settings_are_refused_before_any_file_is_read() {
    // The file does not exist: an error about settings proves they were checked first.
    let missing = "/nonexistent/points.csv";
    for args in [
        ["--eps", "0"],
        ["--eps", "-0.1"],
        ["--eps", "nan"],
        ["--min-points", "0"],
    ] {
        let mut all = vec!["inspect", "--points", missing];
        all.extend(args);
        let out = run(&all);
        assert_refused(&out, &[args[0]]);
        assert!(!stderr(&out).contains(missing), "{}", stderr(&out));
    }
    assert_refused(&run(&["inspect"]), &["--points"]);
    assert_refused(
        &run(&["inspect", "--points", "a.csv", "--scan", "b.json"]),
        &["cannot be used with"],
    );
}

#[test]
fn help_explains_parameters_and_units() {
    let out = run(&["inspect", "--help"]);
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for needle in [
        "--eps",
        "metres",
        "--min-points",
        "itself included",
        "ellipse-mvee",
        "x,y",
    ] {
        assert!(help.contains(needle), "help lacks {needle:?}");
    }
    let top = run(&["--help"]);
    assert!(String::from_utf8_lossy(&top.stdout).contains("inspect"));
}
