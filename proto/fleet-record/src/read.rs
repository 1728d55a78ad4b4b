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
    read_bytes(path, &bytes)
}

/// The longest record or chunk a recording may hold once decompressed, bytes: far above the
/// chunks any writer makes (the mcap crate's are 1 MiB), and a bound on what a corrupt
/// length field can make the reader allocate.
pub const MAX_RECORD_BYTES: usize = 64 * 1024 * 1024;

/// How much larger than its file a record may be once decompressed: zstd makes our scans and
/// markers 3 to 10 times smaller; a length far beyond that is corruption. (At least 1 MiB,
/// at most [`MAX_RECORD_BYTES`].)
const MAX_RECORD_PER_FILE_BYTE: usize = 32;

/// The bound on one record of a file of `file_len` bytes.
fn record_limit(file_len: usize) -> usize {
    file_len
        .saturating_mul(MAX_RECORD_PER_FILE_BYTE)
        .clamp(1024 * 1024, MAX_RECORD_BYTES)
}

/// mcap's reader over every record, chunks' records included, with its lengths bounded.
/// (mcap 0.26's `MessageStream` reads the records inside a chunk with no bound: a corrupted
/// length there asked for 2^59 bytes and aborted the process, found by fuzzing.)
fn bounded_reader(file_len: usize) -> mcap::sans_io::LinearReader {
    mcap::sans_io::LinearReader::new_with_options(
        mcap::sans_io::LinearReaderOptions::default()
            .with_record_length_limit(record_limit(file_len))
            .with_validate_chunk_crcs(true),
    )
}

/// The MCAP opcodes the check below walks by.
const OP_CHUNK: u8 = 0x06;
const OP_DATA_END: u8 = 0x0f;

/// What mcap 0.26's reader does not check, checked before it reads: that every record inside
/// an uncompressed chunk ends inside it (one that ran past made its remaining count
/// underflow: a panic under overflow checks, a misread without; found by fuzzing). Records
/// it cannot frame are left to mcap to report.
fn check_chunks(bytes: &[u8]) -> Result<(), String> {
    let u64_at = |b: &[u8], at: usize| -> Option<u64> {
        Some(u64::from_le_bytes(b.get(at..at + 8)?.try_into().ok()?))
    };
    let mut at = 8; // the magic
    while let (Some(&opcode), Some(len)) = (bytes.get(at), u64_at(bytes, at + 1)) {
        let body_start = at + 9;
        let Some(body) = usize::try_from(len)
            .ok()
            .and_then(|len| bytes.get(body_start..body_start.checked_add(len)?))
        else {
            return Ok(());
        };
        match opcode {
            OP_CHUNK => check_chunk(body)?,
            OP_DATA_END => return Ok(()),
            _ => {}
        }
        at = body_start + body.len();
    }
    Ok(())
}

/// One chunk's body: start and end times, uncompressed size and CRC, compression, records.
fn check_chunk(body: &[u8]) -> Result<(), String> {
    let Some(name_len) = body
        .get(28..32)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    else {
        return Ok(());
    };
    if name_len != 0 {
        return Ok(()); // compressed: mcap bounds what it decompresses
    }
    // Uncompressed: the records' length, then the records, which mcap reads as far as that
    // length says (not as far as the chunk's own record does).
    let Some(records_len) = body
        .get(32..40)
        .map(|b| u64::from_le_bytes(b.try_into().unwrap_or_default()))
    else {
        return Ok(());
    };
    let Some(records) = usize::try_from(records_len)
        .ok()
        .and_then(|n| body.get(40..40usize.checked_add(n)?))
    else {
        return Err(format!(
            "an uncompressed chunk's records ({records_len} bytes) run past the chunk"
        ));
    };
    let mut at = 0usize;
    while at < records.len() {
        let len = records
            .get(at + 1..at + 9)
            .map(|b| u64::from_le_bytes(b.try_into().unwrap_or_default()));
        let end = len
            .and_then(|len| usize::try_from(len).ok())
            .and_then(|len| (at + 9).checked_add(len));
        match end {
            Some(end) if end <= records.len() => at = end,
            _ => {
                return Err(format!(
                    "a record at byte {at} of an uncompressed chunk runs past its end"
                ))
            }
        }
    }
    Ok(())
}

/// [`read`] of a file's `bytes`, already in memory (`path` names it in errors).
pub fn read_bytes(path: &Path, bytes: &[u8]) -> Result<RecordingFile, ReadError> {
    let mcap_error = |e: mcap::McapError| ReadError::Mcap {
        path: path.to_path_buf(),
        reason: e.to_string(),
    };
    let mut robots: BTreeMap<String, RobotChannels> = BTreeMap::new();
    let mut first_ns: Option<u64> = None;
    let mut channels: BTreeMap<u16, (String, String)> = BTreeMap::new();
    check_chunks(bytes).map_err(|reason| ReadError::Mcap {
        path: path.to_path_buf(),
        reason,
    })?;
    let mut reader = bounded_reader(bytes.len());
    let mut rest = bytes;
    while let Some(event) = reader.next_event() {
        let (opcode, data) = match event.map_err(mcap_error)? {
            mcap::sans_io::LinearReadEvent::ReadRequest(need) => {
                let n = need.min(rest.len());
                reader.insert(n).copy_from_slice(&rest[..n]);
                reader.notify_read(n);
                rest = &rest[n..];
                continue;
            }
            mcap::sans_io::LinearReadEvent::Record { opcode, data } => (opcode, data),
        };
        let (header, data) = match mcap::parse_record(opcode, data).map_err(mcap_error)? {
            mcap::records::Record::Channel(c) => {
                channels.insert(c.id, (c.topic, c.message_encoding));
                continue;
            }
            mcap::records::Record::Message { header, data } => (header, data),
            _ => continue,
        };
        let Some((topic, encoding)) = channels.get(&header.channel_id) else {
            return Err(ReadError::Mcap {
                path: path.to_path_buf(),
                reason: format!(
                    "a message on channel {} before the channel's record",
                    header.channel_id
                ),
            });
        };
        let t = header.log_time;
        first_ns = Some(first_ns.map_or(t, |f| f.min(t)));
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
        if encoding == "json" {
            part.json
                .entry(channel.to_owned())
                .or_default()
                .push((t, data.into_owned()));
            continue;
        }
        match channel {
            "scan" => {
                let s = ros_msgs::msgs::LaserScan::decode(&data).map_err(|e| bad(e.to_string()))?;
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
                let o = ros_msgs::msgs::Odometry::decode(&data).map_err(|e| bad(e.to_string()))?;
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

    /// The inputs the fuzzer found (tests/fuzz/regressions): a record length of 2^59 inside
    /// a chunk aborted the process on allocation, and a record past an uncompressed chunk's
    /// end panicked on a subtraction (the second one past the records' length, inside the
    /// chunk's own: found by the 10-million run). All are errors that name the file now.
    #[test]
    fn corrupt_lengths_are_errors_not_crashes() {
        let found: [&[u8]; 3] = [
            include_bytes!("../../../tests/fuzz/regressions/mcap-recording/abort-chunk-record-length-2pow59.mcap"),
            include_bytes!("../../../tests/fuzz/regressions/mcap-recording/panic-record-past-uncompressed-chunk.mcap"),
            include_bytes!("../../../tests/fuzz/regressions/mcap-recording/panic-record-past-records-length.mcap"),
        ];
        for bytes in found {
            let err = read_bytes(Path::new("found.mcap"), bytes).expect_err("corrupt");
            assert!(err.to_string().contains("found.mcap"), "{err}");
        }
    }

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
