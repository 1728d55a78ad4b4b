//! `diagnostic_msgs`: the `/diagnostics` topic, where ROS 2 nodes report their health for
//! `rqt_robot_monitor` and the diagnostic aggregator. Field order as in ROS 2 Humble and Jazzy
//! (the same for these types). [`DiagnosticArray`] implements [`CdrMessage`]; its statuses and
//! key/values are inlined in it.

use crate::cdr::{CdrError, CdrMessage, CdrReader, CdrWriter};
use crate::msgs::Header;

/// `diagnostic_msgs/msg/KeyValue`: one named value of a status, both as text.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// `diagnostic_msgs/msg/DiagnosticStatus`: the state of one component.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DiagnosticStatus {
    /// One of [`DiagnosticStatus::OK`], [`WARN`](DiagnosticStatus::WARN),
    /// [`ERROR`](DiagnosticStatus::ERROR), [`STALE`](DiagnosticStatus::STALE): a ROS `byte`,
    /// one byte on the wire.
    pub level: u8,
    /// The component, conventionally `node: part`.
    pub name: String,
    /// A human-readable summary.
    pub message: String,
    /// The hardware the component runs on, or empty.
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/msg/DiagnosticArray`: what a node publishes on `/diagnostics`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

fn write_status(w: &mut CdrWriter, s: &DiagnosticStatus) {
    w.write_u8(s.level);
    w.write_string(&s.name);
    w.write_string(&s.message);
    w.write_string(&s.hardware_id);
    w.write_len(s.values.len());
    for kv in &s.values {
        w.write_string(&kv.key);
        w.write_string(&kv.value);
    }
}

fn read_status(r: &mut CdrReader<'_>) -> Result<DiagnosticStatus, CdrError> {
    let level = r.read_u8("status.level")?;
    let name = r.read_string("status.name")?;
    let message = r.read_string("status.message")?;
    let hardware_id = r.read_string("status.hardware_id")?;
    // A key/value: two strings of at least 5 bytes.
    let n = r.read_len("status.values", 10)?;
    let values = (0..n)
        .map(|_| {
            Ok(KeyValue {
                key: r.read_string("status.values.key")?,
                value: r.read_string("status.values.value")?,
            })
        })
        .collect::<Result<_, CdrError>>()?;
    Ok(DiagnosticStatus {
        level,
        name,
        message,
        hardware_id,
        values,
    })
}

impl CdrMessage for DiagnosticArray {
    const TYPE_NAME: &'static str = "diagnostic_msgs/msg/DiagnosticArray";

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.write_len(self.status.len());
        for s in &self.status {
            write_status(w, s);
        }
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError> {
        let header = Header::read(r)?;
        // A status: the level byte, three strings of at least 5 bytes, a 4-byte count.
        let n = r.read_len("status", 20)?;
        let status = (0..n).map(|_| read_status(r)).collect::<Result<_, _>>()?;
        Ok(Self { header, status })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::tests::{assert_prefixes_refused, assert_round_trip, header};
    use crate::msgs::Time;
    use proptest::prelude::*;

    /// Any text, multi-byte UTF-8 and interior NULs included, so lengths and padding vary.
    fn text() -> impl Strategy<Value = String> {
        "(\\PC|\0){0,12}"
    }

    fn key_value() -> impl Strategy<Value = KeyValue> {
        (text(), text()).prop_map(|(key, value)| KeyValue { key, value })
    }

    fn status() -> impl Strategy<Value = DiagnosticStatus> {
        (
            any::<u8>(),
            text(),
            text(),
            text(),
            proptest::collection::vec(key_value(), 0..5),
        )
            .prop_map(
                |(level, name, message, hardware_id, values)| DiagnosticStatus {
                    level,
                    name,
                    message,
                    hardware_id,
                    values,
                },
            )
    }

    fn diagnostic_array() -> impl Strategy<Value = DiagnosticArray> {
        (header(), proptest::collection::vec(status(), 0..5))
            .prop_map(|(header, status)| DiagnosticArray { header, status })
    }

    proptest! {
        #[test]
        fn diagnostic_arrays_round_trip(array in diagnostic_array()) {
            let bytes = array.encode();
            prop_assert_eq!(DiagnosticArray::decode(&bytes), Ok(array));
            assert_round_trip::<DiagnosticArray>(&bytes)?;
            assert_prefixes_refused::<DiagnosticArray>(&bytes)?;
        }

        /// Arbitrary bytes, with and without a valid header, never panic the decoder.
        #[test]
        fn random_bytes_never_panic(
            valid_header in any::<bool>(),
            body in proptest::collection::vec(any::<u8>(), 0..400),
        ) {
            let mut bytes = if valid_header { vec![0, 1, 0, 0] } else { Vec::new() };
            bytes.extend_from_slice(&body);
            let _ = DiagnosticArray::decode(&bytes);
        }
    }

    fn two_statuses() -> DiagnosticArray {
        DiagnosticArray {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: String::new(),
            },
            status: vec![
                DiagnosticStatus {
                    level: DiagnosticStatus::OK,
                    name: "agent: planner".into(),
                    message: "ok".into(),
                    hardware_id: "tb3_1".into(),
                    values: vec![KeyValue {
                        key: "solve_ms".into(),
                        value: "1.2".into(),
                    }],
                },
                DiagnosticStatus {
                    level: DiagnosticStatus::WARN,
                    name: "agent: lidar".into(),
                    message: "late".into(),
                    hardware_id: String::new(),
                    values: vec![KeyValue {
                        key: "age_ms".into(),
                        value: "212".into(),
                    }],
                },
            ],
        }
    }

    /// The level byte needs no alignment, the name after it is aligned to 4: here 3 pad bytes
    /// follow the level (golden case `diagnostic_array_agent` has a level after an unaligned
    /// string end, with 1).
    #[test]
    fn a_status_lays_out_as_xcdr1_says() {
        let bytes = DiagnosticArray {
            header: Header::default(),
            status: vec![DiagnosticStatus {
                level: DiagnosticStatus::ERROR,
                name: "ab".into(),
                ..DiagnosticStatus::default()
            }],
        }
        .encode();
        let want: &[u8] = &[
            0, 0, 0, 0, 0, 0, 0, 0, // stamp
            1, 0, 0, 0, 0, 0, 0, 0, // frame_id "" + NUL, padded to 4
            1, 0, 0, 0, // status: one
            2, 0, 0, 0, // level ERROR, padded to 4
            3, 0, 0, 0, b'a', b'b', 0, 0, // name "ab" + NUL, padded
            1, 0, 0, 0, 0, 0, 0, 0, // message ""
            1, 0, 0, 0, 0, // hardware_id ""
        ];
        let (body, values) = bytes[4..].split_at(want.len() + 3);
        assert_eq!(&body[..want.len()], want);
        assert_eq!(values, &[0, 0, 0, 0], "values: none, after 3 pad bytes");
    }

    /// Truncations name the field they cut, down to a key/value of the second status.
    #[test]
    fn errors_name_the_field() {
        let bytes = two_statuses().encode();
        // Body offsets: the count at 16; the first status at 20 (hardware_id at 52, values at
        // 64, its key at 68 and value at 84); the second at 92 (name at 96, message at 116), its
        // last key at 140 and value at 152; 160 bytes in all. Cuts before 60 fail on the count:
        // two statuses need at least 40 bytes after it.
        assert_eq!(bytes.len(), 4 + 160);
        for (body_cut, want) in [
            (10, "header.frame_id"),
            (19, "status"),
            (59, "status"),
            (60, "status.hardware_id"),
            (66, "status.values"),
            (80, "status.values.key"),
            (90, "status.values.value"),
            (92, "status.level"),
            (105, "status.name"),
            (122, "status.message"),
            (150, "status.values.key"),
            (159, "status.values.value"),
        ] {
            let cut = bytes.get(..4 + body_cut).expect("long enough");
            match DiagnosticArray::decode(cut) {
                Err(CdrError::Truncated { field, .. } | CdrError::AbsurdLength { field, .. }) => {
                    assert_eq!(field, want, "cut at body offset {body_cut}");
                }
                other => panic!("cut at body offset {body_cut}: {other:?}"),
            }
        }
        // A status count no body could hold is refused before allocating.
        let mut absurd = bytes.clone();
        absurd.splice(4 + 16..4 + 20, u32::MAX.to_le_bytes());
        assert!(matches!(
            DiagnosticArray::decode(&absurd),
            Err(CdrError::AbsurdLength {
                field: "status",
                count: u32::MAX,
                element_size: 20,
                ..
            })
        ));
    }
}
