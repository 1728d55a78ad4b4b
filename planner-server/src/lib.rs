//! The off-board planner: perception (DBSCAN and enclosing models) and, as it lands, the
//! CBF-CLF safety filter and the Zenoh server.

pub mod inspect;
pub mod perception;
pub mod report;
pub mod safety;
pub mod sim;
