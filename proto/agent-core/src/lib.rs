//! The agent loop every robot runs, the real ones on their Raspberry Pi (`robot-agent`) and
//! the simulated ones of the planner's runs over Zenoh: publish scans and odometry, declare
//! liveliness, pass every command through the [`gate::CommandGate`] (deadlines, order, hold
//! time, watchdog stop), and drive the robot through an [`agent::Driver`]. The simulator's
//! driver ([`agent::SimDriver`], over `fleet-sim`) is here too; the hardware drivers (ROS 2,
//! a bare TurtleBot3) are `robot-agent`'s, so that a planner that runs simulated robots links
//! none of them.

pub mod agent;
pub mod gate;
pub mod nominal;
