//! Embeds the worlds of `worlds/` and the scans of `scans/` in the library, so that a
//! command can name them (`--world paper`, `--world structured/corridor`) from any directory
//! and an installed binary carries them. `worlds/structured/` and `scans/` only with the
//! `fixtures` feature.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

fn files(dir: &Path, extension: &str, found: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            files(&path, extension, found);
        } else if path.extension().is_some_and(|e| e == extension) {
            found.push(path);
        }
    }
}

fn table(root: &Path, folder: &str, extension: &str, skip: &[&str], out: &mut String) {
    let dir = root.join(folder);
    println!("cargo:rerun-if-changed={}", dir.display());
    let mut found = Vec::new();
    files(&dir, extension, &mut found);
    found.retain(|path| !skip.iter().any(|s| path.starts_with(dir.join(s))));
    found.sort();
    for path in found {
        // The name is the path under the folder, without the extension, with `/` between
        // folders on every platform.
        let name = path
            .strip_prefix(&dir)
            .expect("found under its folder")
            .with_extension("")
            .components()
            .map(|c| c.as_os_str().to_string_lossy().into_owned())
            .collect::<Vec<_>>()
            .join("/");
        println!("cargo:rerun-if-changed={}", path.display());
        writeln!(out, "    ({name:?}, include_str!({:?})),", path.display()).expect("write");
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets it"));
    // The structured suite and the recorded scans only with the `fixtures` feature: a robot's
    // agent needs neither.
    let fixtures = std::env::var_os("CARGO_FEATURE_FIXTURES").is_some();
    let structured: &[&str] = if fixtures { &[] } else { &["structured"] };
    let mut code = String::from(
        "/// Built-in worlds: (name, TOML).\npub static WORLDS: &[(&str, &str)] = &[\n",
    );
    table(&root, "worlds", "toml", structured, &mut code);
    code.push_str(
        "];\n/// Built-in scans: (name, JSON).\npub static SCANS: &[(&str, &str)] = &[\n",
    );
    if fixtures {
        table(&root, "scans", "json", &[], &mut code);
    }
    code.push_str("];\n");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets it")).join("builtin.rs");
    std::fs::write(out, code).expect("write builtin.rs");
}
