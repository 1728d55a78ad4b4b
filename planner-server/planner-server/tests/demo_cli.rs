//! `planner-server demo` and `sim` as a user runs them.

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_planner-server"));
    // Defaults work from any directory: the demo's world is built in.
    c.current_dir(env!("CARGO_TARGET_TMPDIR"));
    c
}

fn tmp(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("demo_cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn files_under(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("readable dir") {
            let p = e.expect("entry").path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.push(p.strip_prefix(dir).expect("under dir").to_path_buf());
            }
        }
    }
    out.sort();
    out
}

#[test]
fn demo_reaches_the_goal_with_every_model_and_is_reproducible() {
    let (a, b) = (tmp("a"), tmp("b"));
    for dir in [&a, &b] {
        let out = bin()
            .args(["demo", "--out"])
            .arg(dir)
            .output()
            .expect("run demo");
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8_lossy(&out.stdout);
        for needle in [
            "Table 2",
            "Table 3",
            "Table 4",
            "circle-centroid",
            "ellipse-paper",
            "ellipse-mvee",
            "ellipse-mvee / clearance (default)",
        ] {
            assert!(text.contains(needle), "demo output lacks {needle}:\n{text}");
        }
    }
    let files = files_under(&a);
    assert_eq!(files, files_under(&b));
    for f in [
        "trajectories.svg",
        "h_and_v.svg",
        "ellipse-mvee/summary.json",
        "ellipse-mvee/tb3_0.csv",
    ] {
        assert!(files.contains(&PathBuf::from(f)), "missing {f}: {files:?}");
    }
    for f in &files {
        assert_eq!(
            std::fs::read(a.join(f)).expect("read"),
            std::fs::read(b.join(f)).expect("read"),
            "{} differs between two runs with the same seed",
            f.display()
        );
    }
    for (model, controller) in [
        ("circle-centroid", "paper"),
        ("ellipse-paper", "paper"),
        ("ellipse-mvee", "paper"),
        ("default", "clearance"),
    ] {
        let summary: Value = serde_json::from_slice(
            &std::fs::read(a.join(model).join("summary.json")).expect("summary"),
        )
        .expect("JSON");
        assert_eq!(summary["controller"], controller, "{model}");
        let robot = &summary["robots"][0];
        assert_eq!(robot["reached"], true, "{model}: {robot}");
        assert_eq!(robot["collided"], false, "{model}: {robot}");
        assert!(robot["min_clearance_m"].as_f64().expect("number") > 0.0);
        let csv = std::fs::read_to_string(a.join(model).join("tb3_0.csv")).expect("csv");
        assert!(csv.starts_with("t,x,y,theta,v,omega,"));
    }
}

#[test]
fn sim_refuses_a_bad_world_naming_the_file() {
    let out = bin()
        .args(["sim", "--world", "/nonexistent/w.toml", "--out"])
        .arg(tmp("bad"))
        .output()
        .expect("run sim");
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/w.toml"));
}

/// `serve` refuses a model that does not hold its points unless told to, and says why and
/// what to do, before it opens any connection.
#[test]
fn serve_refuses_the_uncovering_model_unless_asked() {
    let out = bin()
        .args([
            "serve",
            "--model",
            "ellipse-paper",
            "--no-multicast-scouting",
        ])
        .output()
        .expect("run serve");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("ellipse-paper") && err.contains("--allow-uncovering-model"),
        "{err}"
    );
}
