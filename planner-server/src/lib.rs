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
