//! The worlds and scans this crate carries (`worlds/`, `scans/` beside its sources), by name:
//! `paper`, `room`, `three`; with the `fixtures` feature also the structured suite
//! (`structured/corridor`, ...) and the scans `paper_360`, `room_2048`. Commands take a name
//! wherever they take a world file, so they work from any directory.

include!(concat!(env!("OUT_DIR"), "/builtin.rs"));

/// The TOML of the built-in world `name`.
pub fn world(name: &str) -> Option<&'static str> {
    WORLDS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

/// The built-in worlds under `folder/` (`structured`), as (name, TOML), in name order.
pub fn worlds_in(folder: &str) -> Vec<(&'static str, &'static str)> {
    let prefix = format!("{folder}/");
    WORLDS
        .iter()
        .filter(|(n, _)| n.starts_with(&prefix))
        .copied()
        .collect()
}

/// The JSON of the built-in scan `name`.
pub fn scan(name: &str) -> Option<&'static str> {
    SCANS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

/// The text of scan file `spec`, or, where no file of that name exists, of the built-in scan
/// of that name (`paper_360`, `room_2048`).
pub fn read_scan(spec: &std::path::Path) -> std::io::Result<String> {
    match std::fs::read_to_string(spec) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => spec
            .to_str()
            .and_then(scan)
            .map(str::to_owned)
            .ok_or_else(|| {
                std::io::Error::new(
                    std::io::ErrorKind::NotFound,
                    format!(
                        "no such file, and no built-in scan of that name (built in: {})",
                        SCANS.iter().map(|(n, _)| *n).collect::<Vec<_>>().join(", ")
                    ),
                )
            }),
        other => other,
    }
}

/// Every built-in world's name, for messages.
pub fn world_names() -> impl Iterator<Item = &'static str> {
    WORLDS.iter().map(|(n, _)| *n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_world_is_carried() {
        assert!(world("paper").is_some_and(|t| t.contains("[[obstacles]]")));
        assert!(world("room").is_some() && world("three").is_some());
        assert!(world("nonexistent").is_none());
    }

    #[cfg(feature = "fixtures")]
    #[test]
    fn the_structured_suite_and_the_scans_are_carried_with_the_fixtures() {
        assert!(worlds_in("structured").len() >= 50);
        assert!(scan("paper_360").is_some_and(|t| t.contains("ranges")));
    }
}
