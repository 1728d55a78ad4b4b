//! ROS 2 without ROS: the messages this project exchanges with ROS 2 nodes and writes to
//! recordings, their XCDR1 codec, and their `ros2msg` schemas (the text MCAP readers such as
//! Foxglove and `ros2 bag` decode them with). Pure: no I/O.

/// The field paths of a nested struct, e.g. `fields!("twist.linear": x, y, z)`.
macro_rules! fields {
    ($prefix:literal: $($f:ident),+) => {
        [$(concat!($prefix, ".", stringify!($f))),+]
    };
}

pub mod cdr;
pub mod diagnostics;
pub mod msgs;
pub mod schema;
pub mod viz;
