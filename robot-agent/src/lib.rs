//! The agent that runs on each robot: it publishes scans and odometry, declares its
//! liveliness, passes every command through the [`gate::CommandGate`] (deadlines, order,
//! hold time, watchdog stop), and drives the robot through a [`agent::Driver`]: the built-in
//! simulator ([`agent::SimDriver`], over `fleet-sim`) or a robot's own ROS 2 graph
//! ([`ros2`]) or a bare TurtleBot3's serial ports ([`tb3`]). [`base`] describes the robot base a hardware driver drives.

pub mod agent;
pub mod base;
pub mod gate;
pub mod ros2;
pub mod tb3;
