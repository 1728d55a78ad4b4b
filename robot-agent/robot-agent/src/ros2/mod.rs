//! Speaking ROS 2 to a robot without ROS installed: the CDR codec and the messages a
//! TurtleBot3 publishes and subscribes.

pub mod convert;
pub mod driver;
pub mod graph;
pub mod health;
pub mod link;
pub mod liveliness;
pub mod localisation;
pub mod tb3_sim;
pub mod tf;

// The codec and the messages live in `ros-msgs`, which the planner's recordings share.
pub use ros_msgs::{cdr, diagnostics, msgs, viz};
