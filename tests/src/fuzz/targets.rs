//! Every decoder that takes bytes from outside the process, each with its real inputs as
//! seeds and the checks that must hold of whatever it is fed.
//!
//! Seeds (under `tests/fuzz/`): frames captured on a live fleet's keys (`corpus/frames`, see
//! `corpus/capture.py`),
//! CDR messages from a recording of a simulated run (`corpus/cdr`) and from rosbags (the
//! agent's golden bytes), recordings (`corpus/recording`), the built-in worlds, the shipped
//! scan and settings files, and the LiDAR and DYNAMIXEL streams the emulator sends.

use super::mutate::Grammar;
use super::{Target, Verdict};
use ros_msgs::cdr::CdrMessage;
use ros_msgs::diagnostics::DiagnosticArray;
use ros_msgs::msgs::{Empty, LaserScan, Odometry, PoseWithCovarianceStamped, Twist, TwistStamped};
use ros_msgs::viz::{MarkerArray, Path as PathMsg, PoseStamped, TfMessage};
use std::path::Path;
use tb3_hw::lidar::{LidarModel, SerialLidar};

/// Where the corpus is, in the source tree.
fn corpus() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/fuzz/corpus"))
}

/// The workspace's root.
fn repo() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// Every file of `folder` whose name `keep` accepts, in name order.
fn files(folder: &Path, keep: impl Fn(&str) -> bool) -> Vec<Vec<u8>> {
    let mut names: Vec<_> = std::fs::read_dir(folder)
        .unwrap_or_else(|e| panic!("corpus folder {}: {e}", folder.display()))
        .filter_map(|entry| entry.ok().map(|e| e.path()))
        .filter(|p| p.file_name().is_some_and(|n| keep(&n.to_string_lossy())))
        .collect();
    names.sort();
    names.iter().map(|p| read(p)).collect()
}

fn read(path: &Path) -> Vec<u8> {
    std::fs::read(path).unwrap_or_else(|e| panic!("corpus file {}: {e}", path.display()))
}

/// The bytes of a `.hex` golden file (the agent's rosbags output).
fn golden(case: &str) -> Vec<u8> {
    let path = repo().join(format!("robot-agent/robot-agent/tests/data/cdr/{case}.hex"));
    let text = String::from_utf8(read(&path)).expect("hex is text");
    let digits: Vec<u8> = text.bytes().filter(|b| !b.is_ascii_whitespace()).collect();
    digits
        .chunks(2)
        .map(|pair| {
            u8::from_str_radix(std::str::from_utf8(pair).expect("ascii"), 16).expect("hex digits")
        })
        .collect()
}

/// Every target, in the order the report lists them.
pub fn all() -> Vec<Target> {
    let cdr_dir = corpus().join("cdr");
    let recorded = |prefix: &str| files(&cdr_dir, |name| name.starts_with(prefix));
    let with = |mut a: Vec<Vec<u8>>, b: Vec<Vec<u8>>| {
        a.extend(b);
        a
    };
    vec![
        Target::binary(
            "postcard frames",
            files(&corpus().join("frames"), |n| n.ends_with(".bin")),
            frame,
        ),
        Target::binary(
            "cdr LaserScan",
            with(
                vec![golden("laser_scan_lds01"), golden("laser_scan_nan5")],
                recorded("tb3_0_scan"),
            ),
            cdr::<LaserScan>,
        ),
        Target::binary(
            "cdr Odometry",
            with(vec![golden("odometry")], recorded("tb3_0_odom")),
            cdr::<Odometry>,
        ),
        Target::binary(
            "cdr Twist",
            with(vec![golden("twist")], recorded("tb3_0_cmd_vel")),
            cdr::<Twist>,
        ),
        Target::binary(
            "cdr TwistStamped",
            vec![
                golden("twist_stamped_base_link"),
                golden("twist_stamped_empty_frame"),
            ],
            cdr::<TwistStamped>,
        ),
        Target::binary(
            "cdr PoseWithCovarianceStamped",
            vec![
                golden("pose_with_covariance_stamped_amcl"),
                golden("pose_with_covariance_stamped_namespaced"),
            ],
            cdr::<PoseWithCovarianceStamped>,
        ),
        Target::binary(
            "cdr MarkerArray",
            recorded("tb3_0_obstacles"),
            cdr::<MarkerArray>,
        ),
        Target::binary("cdr Path", recorded("tb3_0_plan"), cdr::<PathMsg>),
        Target::binary(
            "cdr TFMessage",
            with(
                vec![golden("tf_map_odom"), golden("tf_static_tb3")],
                recorded("tf-"),
            ),
            cdr::<TfMessage>,
        ),
        // What the agent reads off a ROS user's graph: RViz's goals and cancels.
        Target::binary(
            "cdr PoseStamped",
            vec![
                golden("pose_stamped_rviz_goal"),
                golden("pose_stamped_odom_namespaced"),
            ],
            cdr::<PoseStamped>,
        ),
        Target::binary("cdr Empty", vec![golden("empty")], cdr::<Empty>),
        Target::binary(
            "cdr DiagnosticArray",
            vec![
                golden("diagnostic_array_agent"),
                golden("diagnostic_array_empty"),
            ],
            cdr::<DiagnosticArray>,
        ),
        Target::binary("rmw_zenoh attachment", attachments(), attachment),
        Target::binary("DYNAMIXEL status stream", dxl_streams(), dxl_stream),
        Target::binary("LDS-01 stream", lidar_streams(LidarModel::Lds01), |b| {
            lidar_stream(LidarModel::Lds01, b)
        }),
        Target::binary("LDS-02 stream", lidar_streams(LidarModel::Lds02), |b| {
            lidar_stream(LidarModel::Lds02, b)
        }),
        Target::binary("LDS-03 stream", lidar_streams(LidarModel::Lds03), |b| {
            lidar_stream(LidarModel::Lds03, b)
        }),
        Target::binary(
            "MCAP recording",
            files(&corpus().join("recording"), |n| n.ends_with(".mcap")),
            recording,
        ),
        Target::text("world file", worlds(), world),
        Target::text(
            "scan file",
            vec![
                read(&repo().join("proto/fleet-sim/scans/paper_360.json")),
                read(&repo().join("proto/fleet-sim/scans/room_2048.json")),
            ],
            scan_file,
        ),
        Target::text("points file", points_files(), points_file),
        Target::text(
            "planner settings",
            vec![read(&repo().join("deploy/planner.toml"))],
            planner_settings,
        ),
        Target::text(
            "agent settings",
            vec![read(&repo().join("deploy/agent.toml"))],
            agent_settings,
        ),
    ]
}

/// A fleet frame: refused, or decoded to a message whose encoding decodes and encodes again
/// to the same bytes (what one planner forwards, the next reads as sent).
fn frame(bytes: &[u8]) -> Result<Verdict, String> {
    let Ok(message) = proto::msg::decode(bytes) else {
        return Ok(Verdict::Refused);
    };
    let once = proto::msg::encode(&message)
        .map_err(|e| format!("a decoded frame does not encode: {e}"))?;
    let again = proto::msg::decode(&once)
        .map_err(|e| format!("a decoded frame, encoded again, does not decode: {e}"))?;
    let twice = proto::msg::encode(&again).map_err(|e| format!("{e}"))?;
    if twice != once {
        return Err("a decoded frame encodes differently each time".into());
    }
    Ok(Verdict::Accepted)
}

/// A CDR payload of `T`: refused, or decoded to a message that encodes and decodes again to
/// the same bytes.
fn cdr<T: CdrMessage>(bytes: &[u8]) -> Result<Verdict, String> {
    let Ok(message) = T::decode(bytes) else {
        return Ok(Verdict::Refused);
    };
    let once = message.encode();
    let again = T::decode(&once).map_err(|e| {
        format!(
            "a decoded {}, encoded again, does not decode: {e}",
            T::TYPE_NAME
        )
    })?;
    if again.encode() != once {
        return Err(format!(
            "a decoded {} encodes differently each time",
            T::TYPE_NAME
        ));
    }
    Ok(Verdict::Accepted)
}

fn attachments() -> Vec<Vec<u8>> {
    use robot_agent::ros2::graph::Attachment;
    [(0i64, 0i64), (17, 1_766_000_000_123_456_789)]
        .into_iter()
        .map(|(sequence_number, source_timestamp_ns)| {
            Attachment {
                sequence_number,
                source_timestamp_ns,
                gid: *b"\x01\x0f\xa2\x5c\x33\x90\x00\x00\x01\x00\x00\x00\x00\x00\x12\x03",
            }
            .encode()
            .to_vec()
        })
        .collect()
}

/// The attachment rmw_zenoh puts on every sample: refused, or the same 33 bytes back.
fn attachment(bytes: &[u8]) -> Result<Verdict, String> {
    use robot_agent::ros2::graph::Attachment;
    match Attachment::decode(bytes) {
        Err(_) => Ok(Verdict::Refused),
        Ok(a) if a.encode()[..] == *bytes => Ok(Verdict::Accepted),
        Ok(_) => Err("an attachment encodes to other bytes than it was read from".into()),
    }
}

/// What the OpenCR answers the agent: the sensor block, a device-info block, an empty write
/// status, and the instruction echo a half-duplex line can carry.
fn dxl_streams() -> Vec<Vec<u8>> {
    use tb3_hw::dxl::{encode_instruction, encode_status};
    use tb3_hw::table::{DeviceInfo, Sensors};
    let sensors = Sensors {
        uptime_ms: 123_456,
        heartbeat: 17,
        battery_voltage_cv: 1190,
        battery_percentage_x100: 8_450,
        orientation_wxyz: [0.995, 0.0, 0.0, 0.0998],
        wheel_velocity_0229rpm: [52, 48],
        wheel_position_ticks: [40_960, -2_048],
        torque_enabled: true,
        ..Sensors::default()
    };
    let block = sensors.encode();
    // The device-info block: model number, model information, firmware version.
    let mut info = vec![0u8; usize::from(tb3_hw::table::INFO_LEN)];
    info[..2].copy_from_slice(&tb3_hw::table::MODEL_NUMBER_OPENCR.to_le_bytes());
    info[2..6].copy_from_slice(&tb3_hw::table::MODEL_INFO_BURGER.to_le_bytes());
    info[6] = tb3_hw::table::FIRMWARE_VERSION_CHECKED;
    let status = |params: &[u8]| encode_status(200, 0, params).expect("a status packet");
    let echo = encode_instruction(200, &Sensors::read()).expect("an instruction");
    vec![
        [status(&block), status(&[]), status(&block)].concat(),
        [echo, status(&block)].concat(),
        [
            encode_instruction(200, &DeviceInfo::read()).expect("an instruction"),
            status(&info),
        ]
        .concat(),
    ]
}

/// Where a stream of `len` bytes is cut into reads, drawn from its own bytes so that a kept
/// input replays the same cuts.
fn cuts(bytes: &[u8]) -> Vec<usize> {
    let mut h = super::hash_bytes(bytes) | 1;
    let mut cuts = Vec::new();
    let mut at = 0usize;
    while at < bytes.len() {
        h ^= h << 13;
        h ^= h >> 7;
        h ^= h << 17;
        at += 1 + (h % 300) as usize;
        cuts.push(at.min(bytes.len()));
    }
    cuts
}

/// A DYNAMIXEL byte stream: the same packets whether it arrives at once or in reads of any
/// size, and every status block decoded or refused.
fn dxl_stream(bytes: &[u8]) -> Result<Verdict, String> {
    use tb3_hw::dxl::{Packet, Parser};
    use tb3_hw::table::{DeviceInfo, Sensors};
    let mut whole = Parser::new();
    let mut at_once = whole.push(bytes);
    at_once.extend(whole.flush_stale());
    let mut pieces = Parser::new();
    let mut start = 0;
    let mut in_reads = Vec::new();
    for end in cuts(bytes) {
        in_reads.extend(pieces.push(&bytes[start..end]));
        start = end;
    }
    in_reads.extend(pieces.flush_stale());
    if at_once != in_reads {
        return Err(format!(
            "{} packets at once, {} in reads",
            at_once.len(),
            in_reads.len()
        ));
    }
    let mut accepted = false;
    for packet in &at_once {
        if let Packet::Status(status) = packet {
            if let Ok(block) = status.result() {
                accepted |= Sensors::decode(block).is_ok() | DeviceInfo::decode(block).is_ok();
            }
        }
    }
    Ok(if accepted {
        Verdict::Accepted
    } else {
        Verdict::Refused
    })
}

/// The ranges of the paper's recorded scan: what the emulator's LiDAR sends.
fn paper_ranges() -> Vec<f32> {
    let path = repo().join("proto/fleet-sim/scans/paper_360.json");
    let text = String::from_utf8(read(&path)).expect("a scan file is text");
    let (scan, _, _) =
        planner_server::inspect::parse_scan_json(&path, &text).expect("the paper's scan file");
    scan.ranges_m
}

/// Three revolutions of the paper's scan as `model` sends them (the emulator's settings), and
/// the same with a revolution's packets cut in half.
fn lidar_streams(model: LidarModel) -> Vec<Vec<u8>> {
    use tb3_hw::lidar::{lds01, lds02, lds03};
    let ranges = paper_ranges();
    let revolution: Vec<u8> = match model {
        LidarModel::Lds01 => lds01::encode_revolution(&ranges, 3000).concat(),
        LidarModel::Lds02 => lds02::Lds02Encoder::new(lds02::Lds02Options::default(), 2160, 383)
            .encode_revolution(&ranges)
            .concat(),
        LidarModel::Lds03 => lds03::Lds03Encoder::new(360, 60)
            .encode_revolution(&ranges)
            .concat(),
    };
    let three = revolution.repeat(3);
    let cut = [&revolution[..revolution.len() / 2], &three[..]].concat();
    vec![three, cut]
}

/// A LiDAR byte stream: the same revolutions whether it arrives at once or in reads of any
/// size, each with as many ranges as its angles say and no range below zero.
fn lidar_stream(model: LidarModel, bytes: &[u8]) -> Result<Verdict, String> {
    let mut whole = model.decoder();
    let at_once = whole.push(bytes);
    let mut pieces = model.decoder();
    let mut start = 0;
    let mut in_reads = Vec::new();
    for end in cuts(bytes) {
        in_reads.extend(pieces.push(&bytes[start..end]));
        start = end;
    }
    let bits = |scans: &[proto::LaserScan]| -> Vec<Vec<u32>> {
        scans
            .iter()
            .map(|s| s.ranges_m.iter().map(|r| r.to_bits()).collect())
            .collect()
    };
    if bits(&at_once) != bits(&in_reads) || whole.stats() != pieces.stats() {
        return Err(format!(
            "{} revolutions at once ({:?}), {} in reads ({:?})",
            at_once.len(),
            whole.stats(),
            in_reads.len(),
            pieces.stats()
        ));
    }
    for scan in &at_once {
        if scan.ranges_m.iter().any(|r| *r < 0.0) {
            return Err("a revolution with a negative range".into());
        }
        if !(scan.angle_increment_rad.is_finite() && scan.angle_min_rad.is_finite()) {
            return Err("a revolution with non-finite angles".into());
        }
    }
    Ok(if at_once.is_empty() {
        Verdict::Refused
    } else {
        Verdict::Accepted
    })
}

/// A recording, as `replay` and `inspect --mcap` read it.
fn recording(bytes: &[u8]) -> Result<Verdict, String> {
    Ok(
        if fleet_record::read::read_bytes(Path::new("fuzzed.mcap"), bytes).is_ok() {
            Verdict::Accepted
        } else {
            Verdict::Refused
        },
    )
}

/// A text decoder's verdict on `bytes`: text as `read_to_string` gives it (invalid UTF-8 is
/// refused before any parser sees it), accepted when `parses`.
fn on_text(bytes: &[u8], parses: impl FnOnce(&str) -> bool) -> Result<Verdict, String> {
    Ok(match std::str::from_utf8(bytes) {
        Ok(t) if parses(t) => Verdict::Accepted,
        _ => Verdict::Refused,
    })
}

fn worlds() -> Vec<Vec<u8>> {
    fleet_sim::builtin::world_names()
        .filter_map(fleet_sim::builtin::world)
        .map(|t| t.as_bytes().to_vec())
        .collect()
}

fn world(bytes: &[u8]) -> Result<Verdict, String> {
    on_text(bytes, |t| {
        fleet_sim::world::World::from_toml(Path::new("fuzzed.toml"), t).is_ok()
    })
}

fn scan_file(bytes: &[u8]) -> Result<Verdict, String> {
    on_text(bytes, |t| {
        planner_server::inspect::parse_scan_json(Path::new("fuzzed.json"), t).is_ok()
    })
}

/// The paper's scan as the points file `inspect --points` and `bench` take.
fn points_files() -> Vec<Vec<u8>> {
    let ranges = paper_ranges();
    let mut csv = String::from("x,y\n");
    for (i, r) in ranges.iter().enumerate().filter(|(_, r)| r.is_finite()) {
        let a = (i as f64).to_radians();
        csv.push_str(&format!(
            "{:.4},{:.4}\n",
            f64::from(*r) * a.cos(),
            f64::from(*r) * a.sin()
        ));
    }
    vec![csv.into_bytes()]
}

fn points_file(bytes: &[u8]) -> Result<Verdict, String> {
    on_text(bytes, |t| {
        planner_server::inspect::parse_points_csv(Path::new("fuzzed.csv"), t).is_ok()
    })
}

fn planner_settings(bytes: &[u8]) -> Result<Verdict, String> {
    use planner_server::server::ServerSettings;
    on_text(bytes, |t| {
        fleet_glue::settings_text::<ServerSettings>("fuzzed.toml", t)
            .is_ok_and(|settings| settings.validate().is_ok())
    })
}

fn agent_settings(bytes: &[u8]) -> Result<Verdict, String> {
    use robot_agent::settings::AgentFile;
    on_text(bytes, |t| {
        fleet_glue::settings_text::<AgentFile>("fuzzed.toml", t)
            .is_ok_and(|settings| settings.validate().is_ok())
    })
}

/// The two kinds of target, for [`all`].
impl Target {
    fn binary(name: &'static str, seeds: Vec<Vec<u8>>, check: Check) -> Self {
        Self::of(name, Grammar::Binary, seeds, check)
    }

    fn text(name: &'static str, seeds: Vec<Vec<u8>>, check: Check) -> Self {
        Self::of(name, Grammar::Text, seeds, check)
    }

    fn of(name: &'static str, grammar: Grammar, seeds: Vec<Vec<u8>>, check: Check) -> Self {
        Self {
            name,
            grammar,
            seeds,
            check,
        }
    }
}

/// What a target runs on one input.
type Check = fn(&[u8]) -> Result<Verdict, String>;
