//! The agent that runs on each robot: agent-core's loop (scans and odometry out, liveliness,
//! the command gate, a stop on any exit; re-exported as [`agent`] and [`gate`]) over a
//! hardware driver: a robot's own ROS 2 graph ([`ros2`]) or a bare TurtleBot3's serial ports
//! ([`tb3`]), or the simulator's. [`base`] describes the robot base a hardware driver drives;
//! [`settings`] is `agent.toml`, [`overrides`] how command-line flags override it, [`drivers`]
//! which driver opens on what, [`summary`] what the binary prints when it exits, and
//! [`record`] what `run --record` writes.

pub use agent_core::{agent, gate, nominal};
pub mod base;
pub mod drivers;
pub mod overrides;
pub mod record;
pub mod ros2;
pub mod settings;
pub mod summary;
pub mod tb3;
