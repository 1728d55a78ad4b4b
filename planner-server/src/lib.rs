//! The off-board planner: perception (DBSCAN and enclosing models), the CBF-CLF safety
//! filter, the per-robot plan step, the Zenoh server for a fleet, and simulated fleets in
//! process or over Zenoh.

pub mod bench;
pub mod eval;
pub mod inspect;
pub mod netsim;
pub mod perception;
pub mod planner;
pub mod report;
pub mod safety;
pub mod server;
pub mod sim;

/// Helpers shared by the unit tests.
#[cfg(test)]
pub(crate) mod testing {
    /// Cases for a property test: `default`, or `PROPTEST_CASES` when set, so that a deep run
    /// (`PROPTEST_CASES=20000 cargo test`) needs no edit. An explicit `with_cases` would
    /// otherwise override the variable, which proptest only reads for its default config.
    pub fn proptest_cases(default: u32) -> u32 {
        std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|s| s.parse().ok())
            .unwrap_or(default)
    }
}
