//! `robot-agent` as a user runs it: bad settings are refused at start, naming what is wrong.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_robot-agent"));
    c.current_dir(Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."));
    c
}

fn stderr_of(args: &[&str]) -> String {
    let out = bin().args(args).output().expect("runs");
    assert!(!out.status.success(), "{args:?} should fail");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn run_help_lists_the_shared_zenoh_flags() {
    let out = bin().args(["run", "--help"]).output().expect("runs");
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--mode",
        "--connect",
        "--listen",
        "--no-multicast-scouting",
        "--config",
        "--hold-ms",
    ] {
        assert!(help.contains(flag), "{flag} missing from:\n{help}");
    }
}

#[test]
fn run_refuses_bad_settings_before_opening_a_session() {
    let world = "paper";
    let err = stderr_of(&[
        "run",
        "--world",
        world,
        "--robot",
        "nobody",
        "--no-multicast-scouting",
    ]);
    assert!(err.contains("nobody"), "{err}");
    let err = stderr_of(&[
        "run",
        "--world",
        world,
        "--robot",
        "tb3_0",
        "--hold-ms",
        "0",
    ]);
    assert!(err.contains("hold_ms"), "{err}");
    let err = stderr_of(&[
        "run", "--world", world, "--robot", "tb3_0", "--prefix", "a/*",
    ]);
    assert!(err.contains("prefix"), "{err}");
    let err = stderr_of(&["run", "--world", "missing.toml", "--robot", "tb3_0"]);
    assert!(err.contains("missing.toml"), "{err}");
    let err = stderr_of(&[
        "run",
        "--world",
        world,
        "--robot",
        "tb3_0",
        "-e",
        "not an endpoint",
    ]);
    assert!(err.contains("connect/endpoints"), "{err}");
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path();
    let settings = dir.join("agent.toml");
    std::fs::write(&settings, "hold_msec = 100\n").expect("settings file");
    let err = stderr_of(&[
        "run",
        "--world",
        world,
        "--robot",
        "tb3_0",
        "--settings",
        settings.to_str().expect("utf-8 path"),
    ]);
    assert!(
        err.contains("agent.toml") && err.contains("hold_msec"),
        "{err}"
    );
    // Another robot's credentials: refused before anything is opened.
    let config = dir.join("robot-tb3_1.json5");
    std::fs::write(
        &config,
        r#"{ mode: "client", transport: { auth: { usrpwd: { user: "tb3_1", password: "pw" } } } }"#,
    )
    .expect("config file");
    let err = stderr_of(&[
        "run",
        "--world",
        world,
        "--robot",
        "tb3_0",
        "--config",
        config.to_str().expect("utf-8 path"),
    ]);
    assert!(
        err.contains("`tb3_1`") && err.contains("robot-tb3_0.json5"),
        "{err}"
    );
}
