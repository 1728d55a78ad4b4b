//! What the tests that run the real binaries share: where the binaries are, running one to
//! completion, and a child process that dies with the test.

#![allow(dead_code)] // each test file uses its own part of this

use std::ffi::OsStr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};

/// `robot-agent` flags for robot tb3_0 of the paper's world on the simulator.
pub const PAPER_AGENT: [&str; 7] = [
    "run", "--driver", "sim", "--world", "paper", "--robot", "tb3_0",
];

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

pub fn planner_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_planner-server"))
}

/// `robot-agent` is built beside `planner-server` by `cargo test --workspace` (its own
/// package has integration tests, so cargo builds its binary).
pub fn agent_bin() -> PathBuf {
    let path = planner_bin().with_file_name("robot-agent");
    assert!(
        path.exists(),
        "{} is missing: run `cargo test --workspace` or `cargo build -p robot-agent` first",
        path.display()
    );
    path
}

/// Runs `bin` with `args` from the repository's root, to completion.
pub fn run<S: AsRef<OsStr>>(bin: &Path, args: &[S]) -> Output {
    Command::new(bin)
        .args(args)
        .current_dir(repo())
        .output()
        .expect("runs")
}

/// Kills the process when the test ends, however it ends.
pub struct Process(pub Child);

impl Drop for Process {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `bin` with `args` from the repository's root, its stderr into the file `log`, its
/// stdout kept for the test to read.
pub fn spawn<S: AsRef<OsStr>>(bin: &Path, args: &[S], log: &Path) -> Process {
    let file = std::fs::File::create(log).expect("log file");
    let child = Command::new(bin)
        .args(args)
        .current_dir(repo())
        .stdout(Stdio::piped())
        .stderr(file)
        .spawn()
        .expect("spawns");
    Process(child)
}
