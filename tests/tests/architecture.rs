//! docs/architecture.md says how the workspace is laid out; `cargo metadata` says how it is.
//! They must agree: the crate table (name, folder, workspace dependencies) and the rules of
//! what may depend on what.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A workspace crate as cargo sees it.
#[derive(Debug, PartialEq)]
struct Crate {
    folder: String,
    /// Normal dependencies on other workspace crates; optional ones marked `(optional)`.
    depends_on: BTreeSet<String>,
}

fn from_cargo() -> BTreeMap<String, Crate> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--no-deps",
            "--offline",
        ])
        .current_dir(repo())
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).expect("metadata JSON");
    let root = PathBuf::from(meta["workspace_root"].as_str().expect("workspace_root"));
    let mut crates = BTreeMap::new();
    for package in meta["packages"].as_array().expect("packages") {
        let manifest = PathBuf::from(package["manifest_path"].as_str().expect("manifest_path"));
        let folder = manifest
            .parent()
            .expect("a folder")
            .strip_prefix(&root)
            .expect("inside the workspace")
            .to_string_lossy()
            .replace('\\', "/");
        let depends_on = package["dependencies"]
            .as_array()
            .expect("dependencies")
            .iter()
            .filter(|d| d["path"].is_string() && d["kind"].is_null())
            .map(|d| {
                let name = d["name"].as_str().expect("name").to_owned();
                if d["optional"].as_bool() == Some(true) {
                    format!("{name} (optional)")
                } else {
                    name
                }
            })
            .collect();
        let name = package["name"].as_str().expect("name").to_owned();
        crates.insert(name, Crate { folder, depends_on });
    }
    crates
}

fn from_docs() -> BTreeMap<String, Crate> {
    let text = std::fs::read_to_string(repo().join("docs/architecture.md")).expect("the doc");
    let start = text
        .find("<!-- crate table")
        .expect("docs/architecture.md has the crate table marker");
    let end = text
        .find("<!-- end of crate table -->")
        .expect("docs/architecture.md has the end marker");
    let mut crates = BTreeMap::new();
    for row in text[start..end].lines().filter(|l| l.starts_with("| `")) {
        let cells: Vec<&str> = row.trim_matches('|').split('|').map(str::trim).collect();
        let [name, folder, depends_on] = cells[..] else {
            panic!("docs/architecture.md: a crate row has three cells: {row}");
        };
        let depends_on = depends_on
            .split(',')
            .map(str::trim)
            .filter(|d| !d.is_empty())
            .map(str::to_owned)
            .collect();
        crates.insert(
            name.trim_matches('`').to_owned(),
            Crate {
                folder: folder.trim_matches('`').to_owned(),
                depends_on,
            },
        );
    }
    crates
}

#[test]
fn the_crate_table_is_the_workspace() {
    let cargo = from_cargo();
    let docs = from_docs();
    let names = |m: &BTreeMap<String, Crate>| m.keys().cloned().collect::<BTreeSet<_>>();
    assert_eq!(
        names(&docs),
        names(&cargo),
        "docs/architecture.md's crate table lists other crates than the workspace has"
    );
    for (name, actual) in &cargo {
        assert_eq!(
            &docs[name], actual,
            "docs/architecture.md's row of `{name}` (left) disagrees with cargo metadata (right)"
        );
    }
}

/// The part a folder belongs to: its first component.
fn part(folder: &str) -> &str {
    folder.split('/').next().expect("a component")
}

#[test]
fn every_crate_is_in_a_folder_of_its_name_inside_its_part() {
    let cargo = from_cargo();
    for (name, c) in &cargo {
        if c.folder == "tests" {
            continue;
        }
        let parts: Vec<&str> = c.folder.split('/').collect();
        assert_eq!(
            parts.len(),
            2,
            "`{name}` is at {}: a crate sits one folder deep, in its part",
            c.folder
        );
        assert_eq!(parts[1], name, "`{name}` is in a folder of another name");
        for (other, o) in &cargo {
            assert!(
                other == name || !c.folder.starts_with(&format!("{}/", o.folder)),
                "`{name}` ({}) sits inside `{other}` ({})",
                c.folder,
                o.folder
            );
        }
    }
}

#[test]
fn the_planner_links_no_robot_and_the_robot_nothing_of_the_planner() {
    let cargo = from_cargo();
    for (name, c) in &cargo {
        let here = part(&c.folder);
        for dependency in &c.depends_on {
            let dependency = dependency.trim_end_matches(" (optional)");
            let there = part(&cargo[dependency].folder);
            let allowed = match here {
                "proto" => there == "proto",
                "planner-server" => there == "proto" || there == "planner-server",
                "robot-agent" => there == "proto" || there == "robot-agent",
                _ => true,
            };
            assert!(
                allowed,
                "`{name}` ({here}/) depends on `{dependency}` ({there}/): see docs/architecture.md"
            );
        }
    }
    assert!(
        cargo["proto"].depends_on.is_empty(),
        "proto depends on no workspace crate"
    );
}
