//! The TurtleBot3 hardware protocols, with no I/O at all: a driver and an emulator feed bytes
//! in and take packets, sensor readings and scans out.
//!
//! - [`crc`]: CRC-16/BUYPASS (DYNAMIXEL Protocol 2.0) and the LDS-02 CRC-8.
//! - [`dxl`]: DYNAMIXEL Protocol 2.0 packets (the OpenCR board answers as ID 200): encoders
//!   for instruction and status packets, and a streaming parser that resyncs.
//! - [`table`]: the OpenCR control table, the 172-byte sensor block that `turtlebot3_node`
//!   polls, and the `cmd_vel` write.
//! - [`odometry`]: wheel (or IMU yaw) odometry as `turtlebot3_node` integrates it.
//! - [`lidar`]: streaming decoders and encoders for the LDS-01, LDS-02 (LD08) and LDS-03
//!   (coin_d4), assembling whole revolutions into [`proto::LaserScan`].
//!
//! The facts come from ROBOTIS's public sources; each module names the files it follows and
//! says which facts are unconfirmed.

pub mod crc;
pub mod dxl;
mod framing;
pub mod lidar;
pub mod odometry;
pub mod table;
