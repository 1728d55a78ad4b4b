//! Reading a recording back: one file's messages, each robot's channels (`/<robot>/<channel>`)
//! apart, scans and odometry decoded into the project's types, JSON channels kept as bytes for
//! the reader's own types. What `planner-server replay` and `inspect --mcap` read.

use proto::{LaserScan, Pose2};
use ros_msgs::cdr::CdrMessage;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Why a recording could not be read, naming the file and what in it.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not a readable MCAP file: {reason}")]
    Mcap { path: PathBuf, reason: String },
    #[error("{path}: {topic} at {stamp_ns} ns: {reason}")]
    Message {
        path: PathBuf,
        topic: String,
        stamp_ns: u64,
        reason: String,
    },
}

/// Odometry as recorded on `/<robot>/odom`: the pose in the world frame and the velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordedOdometry {
    pub pose: Pose2,
    pub v_mps: f64,
    pub omega_radps: f64,
}

/// One robot's channels of a file.
#[derive(Debug, Default)]
pub struct RobotChannels {
    /// `/<robot>/scan` by log time (robot clock, ns). Angles are the `f32` the message holds.
    pub scans: BTreeMap<u64, LaserScan>,
    /// `/<robot>/odom` by log time.
    pub odometry: BTreeMap<u64, RecordedOdometry>,
    /// Every JSON channel (`planner`, `decision`, `agent`, `gate`, ...) by name: its messages
    /// in file order, with their log times.
    pub json: BTreeMap<String, Vec<(u64, Vec<u8>)>>,
}

/// A recording file as read back.
#[derive(Debug)]
pub struct RecordingFile {
    pub path: PathBuf,
    /// Each robot's channels, by robot.
    pub robots: BTreeMap<String, RobotChannels>,
    /// The log time of the file's first message, ns.
    pub first_ns: Option<u64>,
}

/// The yaw of a planar quaternion (rotation about z).
fn yaw(q: &ros_msgs::msgs::Quaternion) -> f64 {
    2.0 * q.z.atan2(q.w)
}

/// Reads every message of `path`. Channels other than a robot's scan, odometry and JSON ones
/// (markers, paths, `/tf`) are skipped.
pub fn read(path: &Path) -> Result<RecordingFile, ReadError> {
    let bytes = std::fs::read(path).map_err(|source| ReadError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mcap_error = |e: mcap::McapError| ReadError::Mcap {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let mut robots: BTreeMap<String, RobotChannels> = BTreeMap::new();
    let mut first_ns: Option<u64> = None;
    for message in mcap::MessageStream::new(&bytes).map_err(mcap_error)? {
        let message = message.map_err(mcap_error)?;
        let t = message.log_time;
        first_ns = Some(first_ns.map_or(t, |f| f.min(t)));
        let topic = &message.channel.topic;
        let Some((robot, channel)) = topic.strip_prefix('/').and_then(|t| t.split_once('/')) else {
            continue;
        };
        let bad = |reason: String| ReadError::Message {
            path: path.to_path_buf(),
            topic: topic.clone(),
            stamp_ns: t,
            reason,
        };
        let part = robots.entry(robot.to_owned()).or_default();
        if message.channel.message_encoding == "json" {
            part.json
                .entry(channel.to_owned())
                .or_default()
                .push((t, message.data.into_owned()));
            continue;
        }
        match channel {
            "scan" => {
                let s = ros_msgs::msgs::LaserScan::decode(&message.data)
                    .map_err(|e| bad(e.to_string()))?;
                let scan = LaserScan {
                    angle_min_rad: f64::from(s.angle_min),
                    angle_increment_rad: f64::from(s.angle_increment),
                    range_min_m: s.range_min,
                    range_max_m: s.range_max,
                    ranges_m: s.ranges,
                };
                part.scans.insert(t, scan);
            }
            "odom" => {
                let o = ros_msgs::msgs::Odometry::decode(&message.data)
                    .map_err(|e| bad(e.to_string()))?;
                let p = &o.pose.pose;
                part.odometry.insert(
                    t,
                    RecordedOdometry {
                        pose: Pose2::new(p.position.x, p.position.y, yaw(&p.orientation)),
                        v_mps: o.twist.twist.linear.x,
                        omega_radps: o.twist.twist.angular.z,
                    },
                );
            }
            _ => {}
        }
    }
    Ok(RecordingFile {
        path: path.to_path_buf(),
        robots,
        first_ns,
    })
}

impl RecordingFile {
    /// The messages of `robot`'s JSON channel `channel` as `T`, in file order, with their log
    /// times; none when the channel is not there.
    pub fn json<T: serde::de::DeserializeOwned>(
        &self,
        robot: &str,
        channel: &str,
    ) -> Result<Vec<(u64, T)>, ReadError> {
        let Some(messages) = self.robots.get(robot).and_then(|r| r.json.get(channel)) else {
            return Ok(Vec::new());
        };
        messages
            .iter()
            .map(|(t, data)| {
                serde_json::from_slice(data)
                    .map(|v| (*t, v))
                    .map_err(|e| ReadError::Message {
                        path: self.path.clone(),
                        topic: format!("/{robot}/{channel}"),
                        stamp_ns: *t,
                        reason: e.to_string(),
                    })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ros, JsonChannel, RecordOptions, Recording, WriteMessages};

    #[test]
    fn scans_odometry_and_json_come_back_per_robot() {
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("r.mcap");
        let mut rec = Recording::create(&path, RecordOptions::default()).expect("created");
        let scan = LaserScan {
            angle_min_rad: 0.0,
            angle_increment_rad: 0.5,
            range_min_m: 0.1,
            range_max_m: 3.5,
            ranges_m: vec![1.0, f32::NAN, 2.0],
        };
        let pose = Pose2::new(1.0, -2.0, 0.75);
        rec.write_ros("/a/odom", 5, &ros::odometry("a", 5, &pose, 0.1, -0.2))
            .expect("odom");
        rec.write_ros("/a/scan", 7, &ros::scan("a", 7, &scan, 0.2))
            .expect("scan");
        let gate = JsonChannel {
            schema_name: "x",
            json_schema: "{}",
            latched: false,
        };
        rec.write_json("/b/gate", gate, 9, &serde_json::json!({"n": 3}))
            .expect("json");
        rec.write_ros("/tf", 7, &ros::transforms("a", 7, &pose, &Pose2::default()))
            .expect("tf");
        rec.finish().expect("finished");

        let file = read(&path).expect("read back");
        assert_eq!(file.first_ns, Some(5));
        let a = &file.robots["a"];
        let back = &a.scans[&7];
        assert_eq!(back.ranges_m[0], 1.0);
        assert!(back.ranges_m[1].is_nan());
        assert_eq!(back.angle_increment_rad, 0.5);
        let o = a.odometry[&5];
        assert!((o.pose.theta_rad - 0.75).abs() < 1e-12, "{o:?}");
        assert_eq!((o.pose.x_m, o.v_mps, o.omega_radps), (1.0, 0.1, -0.2));
        let rows: Vec<(u64, serde_json::Value)> = file.json("b", "gate").expect("rows");
        assert_eq!(rows, [(9, serde_json::json!({"n": 3}))]);
        assert!(file
            .json::<serde_json::Value>("a", "gate")
            .expect("none")
            .is_empty());
        let err = read(&dir.path().join("missing.mcap")).expect_err("no file");
        assert!(err.to_string().contains("missing.mcap"), "{err}");
    }
}
