//! LDS-01 (HLS-LFCD), as `hls_lfcd_lds_driver/src/hlds_laser_publisher.cpp` reads it.
//!
//! - 230400 baud (`:142`); `b` starts the motor (`:47`), `e` stops it (`:52`).
//! - A revolution is 60 packets of 42 bytes (`:59,90`): `FA`, `A0 + k` (k = 0..59), the
//!   motor speed (u16, rpm x 10), six readings of [intensity u16, range u16 in mm, 2 bytes
//!   unused], and 2 bytes at 40..41 (`:90-113`).
//! - Reading n = 6k + j (one per degree) goes to beam `359 - n` of a 360-beam scan with
//!   angle_min 0 and a 1 degree increment (`:82-87,96,107`), so the sensor's own order is
//!   clockwise. Range 0 means no echo; range_min 0.12 m, range_max 3.5 m (`:85-86`).
//!
//! **Unconfirmed: the checksum.** The driver never reads bytes 40..41 and no ROBOTIS source
//! documents them, so this decoder does not check them and the encoder writes zeros there.
//! Without a checksum, a packet is framed by headers: one is accepted when the next packet's
//! header follows right after its 42 bytes, or when no header (`FA` followed by `A0..=DB`)
//! appears inside its bytes. A packet cut short and followed by the next one has that next
//! header inside its 42 bytes and is refused (counted in
//! [`DecoderStats::rejected_packets`](super::DecoderStats::rejected_packets)); the driver
//! relies on the same thing, reading packet k at offset 42 k and ignoring it unless its header
//! matches (`:90-91`). A cut packet followed by noise with no header in it cannot be told from
//! a whole one.

use super::{
    range_at, range_to_mm, scan_from, DecoderStats, LidarDecoder, Revolutions, MIN_COVERAGE_DEG,
};
use crate::framing::{Framing, Step};
use proto::LaserScan;

/// Serial baud rate.
pub const BAUD_RATE: u32 = 230_400;
/// Starts the motor and the data stream. The driver's comment says it is "not required after
/// firmware upgrade (2017.10)" (`applications/lds_driver/lds_driver.cpp:46`).
pub const START_COMMAND: &[u8] = b"b";
/// Stops the motor.
pub const STOP_COMMAND: &[u8] = b"e";
/// Bytes per packet.
pub const PACKET_LEN: usize = 42;
/// Packets per revolution.
pub const PACKETS_PER_REVOLUTION: usize = 60;
/// Readings per packet.
pub const READINGS_PER_PACKET: usize = 6;
/// Beams per scan (one per degree).
pub const BEAMS: usize = PACKETS_PER_REVOLUTION * READINGS_PER_PACKET;
/// First byte of every packet.
pub const SYNC: u8 = 0xFA;
/// Second byte of packet 0; packet k has `INDEX_BASE + k`.
pub const INDEX_BASE: u8 = 0xA0;
/// The range the driver publishes as range_min.
pub const RANGE_MIN_M: f32 = 0.12;
/// The range the driver publishes as range_max.
pub const RANGE_MAX_M: f32 = 3.5;
/// The intensity the encoder writes for a return (the sensor's scale is not documented).
pub const ENCODER_ECHO_INTENSITY: u16 = 1000;

/// One reading of a packet.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Lds01Reading {
    /// Return strength, in the sensor's units.
    pub intensity: u16,
    /// Range; 0 means no echo.
    pub range_mm: u16,
}

/// One 42-byte packet.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Lds01Packet {
    /// Packet number in the revolution, 0..59 (the header byte minus 0xA0).
    pub index: u8,
    /// Motor speed, rpm x 10.
    pub speed_rpm_x10: u16,
    /// Readings 6 k .. 6 k + 5.
    pub readings: [Lds01Reading; READINGS_PER_PACKET],
    /// Bytes 40..41, kept as received: the checksum, whose algorithm is unconfirmed.
    pub checksum_bytes: [u8; 2],
}

/// Whether two bytes open a packet.
fn is_header(first: u8, second: u8) -> bool {
    first == SYNC && (INDEX_BASE..INDEX_BASE + PACKETS_PER_REVOLUTION as u8).contains(&second)
}

impl Lds01Packet {
    /// Reads a packet's fields; `None` if the bytes do not start with a header.
    pub fn parse(bytes: &[u8; PACKET_LEN]) -> Option<Self> {
        if !is_header(bytes[0], bytes[1]) {
            return None;
        }
        let word = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
        let mut readings = [Lds01Reading::default(); READINGS_PER_PACKET];
        for (j, reading) in readings.iter_mut().enumerate() {
            let at = 4 + 6 * j;
            *reading = Lds01Reading {
                intensity: word(at),
                range_mm: word(at + 2),
            };
        }
        Some(Self {
            index: bytes[1] - INDEX_BASE,
            speed_rpm_x10: word(2),
            readings,
            checksum_bytes: [bytes[40], bytes[41]],
        })
    }

    /// The packet's bytes (the checksum bytes as stored; see the module note).
    pub fn encode(&self) -> [u8; PACKET_LEN] {
        let mut bytes = [0u8; PACKET_LEN];
        bytes[0] = SYNC;
        bytes[1] = INDEX_BASE + self.index % PACKETS_PER_REVOLUTION as u8;
        bytes[2..4].copy_from_slice(&self.speed_rpm_x10.to_le_bytes());
        for (j, reading) in self.readings.iter().enumerate() {
            let at = 4 + 6 * j;
            bytes[at..at + 2].copy_from_slice(&reading.intensity.to_le_bytes());
            bytes[at + 2..at + 4].copy_from_slice(&reading.range_mm.to_le_bytes());
        }
        bytes[40..42].copy_from_slice(&self.checksum_bytes);
        bytes
    }
}

/// The beam of reading `n` (degrees in the sensor's clockwise order), as the driver places it.
pub fn beam_of_reading(n: usize) -> usize {
    (BEAMS - 1) - (n % BEAMS)
}

/// The 60 packets of one revolution, from ranges on any evenly spaced counter-clockwise grid
/// starting at 0 (360 beams map one to one). A range that is not positive and finite, or
/// beyond 65.535 m, is sent as 0 (no echo).
pub fn encode_revolution(ranges_m: &[f32], speed_rpm_x10: u16) -> Vec<[u8; PACKET_LEN]> {
    (0..PACKETS_PER_REVOLUTION)
        .map(|k| {
            let mut packet = Lds01Packet {
                index: k as u8,
                speed_rpm_x10,
                ..Lds01Packet::default()
            };
            for (j, reading) in packet.readings.iter_mut().enumerate() {
                let beam = beam_of_reading(READINGS_PER_PACKET * k + j);
                let range_mm = range_to_mm(range_at(ranges_m, beam as f64), u16::MAX);
                *reading = Lds01Reading {
                    intensity: if range_mm == 0 {
                        0
                    } else {
                        ENCODER_ECHO_INTENSITY
                    },
                    range_mm,
                };
            }
            packet.encode()
        })
        .collect()
}

/// A revolution being assembled.
#[derive(Clone, Debug)]
struct Revolution {
    ranges_m: Vec<f32>,
    /// Packets received (indices only go forward inside a revolution, so all distinct).
    packets: usize,
}

/// The LDS-01 streaming decoder.
#[derive(Clone, Debug, Default)]
pub struct Lds01Decoder {
    buf: Vec<u8>,
    stats: DecoderStats,
    revolution: Option<Revolution>,
    last_index: Option<u8>,
    last_speed_rpm_x10: Option<u16>,
}

impl Lds01Decoder {
    /// A decoder waiting for its first packet.
    pub fn new() -> Self {
        Self::default()
    }

    /// The motor speed of the last packet, rpm x 10.
    pub fn last_speed_rpm_x10(&self) -> Option<u16> {
        self.last_speed_rpm_x10
    }

    /// Whether a header starts inside the packet at the front of `rest` (positions 1..41);
    /// `None` while the answer needs a byte not yet received.
    fn header_inside(rest: &[u8]) -> Option<bool> {
        for j in 1..PACKET_LEN {
            if rest.get(j) == Some(&SYNC) {
                match rest.get(j + 1) {
                    None => return None,
                    Some(&next) if is_header(SYNC, next) => return Some(true),
                    Some(_) => {}
                }
            }
        }
        Some(false)
    }

    fn finish_revolution(&mut self, scans: &mut Vec<LaserScan>) {
        self.last_index = None;
        if let Some(revolution) = self.revolution.take() {
            // Each packet covers 6 degrees.
            let covered_deg = (revolution.packets * READINGS_PER_PACKET) as f64;
            if covered_deg >= MIN_COVERAGE_DEG {
                self.stats.revolutions += 1;
                scans.push(scan_from(revolution.ranges_m, RANGE_MIN_M, RANGE_MAX_M));
            } else {
                self.stats.partial_revolutions += 1;
            }
        }
    }
}

impl Framing for Lds01Decoder {
    type Packet = Lds01Packet;

    fn buffer(&mut self) -> &mut Vec<u8> {
        &mut self.buf
    }

    fn count_skipped(&mut self, count: usize) {
        self.stats.bytes_skipped += count as u64;
    }

    fn step(&mut self, pos: &mut usize) -> Step<Lds01Packet> {
        if let Some(step) = self.seek_header(pos, 2, |w| is_header(w[0], w[1]), |t| t == [SYNC]) {
            return step;
        }
        let rest = &self.buf[*pos..];
        let Some(packet_bytes) = rest.first_chunk::<PACKET_LEN>() else {
            return Step::NeedMore;
        };
        let followed_by_header = rest
            .get(PACKET_LEN..PACKET_LEN + 2)
            .map(|next| is_header(next[0], next[1]));
        let accept = match (followed_by_header, Self::header_inside(rest)) {
            (Some(true), _) | (_, Some(false)) => true,
            // A header inside and none right after: this one was cut short.
            (Some(false), Some(true)) => false,
            // Wait for the bytes that decide.
            (None, _) | (Some(false), None) => return Step::NeedMore,
        };
        if !accept {
            self.stats.rejected_packets += 1;
            self.skip(pos, 1);
            return Step::Skipped;
        }
        let Some(packet) = Lds01Packet::parse(packet_bytes) else {
            // Unreachable: the header was checked above.
            self.skip(pos, 1);
            return Step::Skipped;
        };
        *pos += PACKET_LEN;
        self.stats.packets += 1;
        Step::Packet(packet)
    }
}

impl Revolutions for Lds01Decoder {
    fn on_packet(&mut self, packet: &Lds01Packet, scans: &mut Vec<LaserScan>) {
        // An index that does not go forward starts a new revolution.
        if self.last_index.is_some_and(|last| packet.index <= last) {
            self.finish_revolution(scans);
        }
        let revolution = self.revolution.get_or_insert_with(|| Revolution {
            // Beams of packets that never arrive stay 0.0, "no echo", as in the driver.
            ranges_m: vec![0.0; BEAMS],
            packets: 0,
        });
        revolution.packets += 1;
        for (j, reading) in packet.readings.iter().enumerate() {
            let n = READINGS_PER_PACKET * usize::from(packet.index) + j;
            if let Some(slot) = revolution.ranges_m.get_mut(beam_of_reading(n)) {
                *slot = f32::from(reading.range_mm) / 1000.0;
            }
        }
        self.last_index = Some(packet.index);
        self.last_speed_rpm_x10 = Some(packet.speed_rpm_x10);
        if usize::from(packet.index) == PACKETS_PER_REVOLUTION - 1 {
            self.finish_revolution(scans);
        }
    }
}

impl LidarDecoder for Lds01Decoder {
    fn push(&mut self, bytes: &[u8]) -> Vec<LaserScan> {
        self.revolutions(bytes)
    }

    fn stats(&self) -> DecoderStats {
        self.stats
    }

    fn reported_hz(&self) -> Option<f64> {
        self.last_speed_rpm_x10()
            .map(|rpm_x10| f64::from(rpm_x10) / 10.0 / 60.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Packet 5 of a revolution, written out byte by byte: speed 3000 (300 rpm), readings
    /// 30..35 with ranges 1000, 0 (no echo), 3500, 120, 65535 and 1 mm.
    fn golden_packet_5() -> Vec<u8> {
        vec![
            0xFA, 0xA5, // sync, A0 + 5
            0xB8, 0x0B, // 3000
            0x10, 0x00, 0xE8, 0x03, 0x00, 0x00, // intensity 16, range 1000
            0x00, 0x00, 0x00, 0x00, 0x00, 0x00, // no echo
            0x20, 0x01, 0xAC, 0x0D, 0x00, 0x00, // intensity 288, range 3500
            0x01, 0x00, 0x78, 0x00, 0x00, 0x00, // range 120
            0xFF, 0xFF, 0xFF, 0xFF, 0x00, 0x00, // range 65535
            0x02, 0x00, 0x01, 0x00, 0x00, 0x00, // range 1
            0x12, 0x34, // checksum bytes (not checked)
        ]
    }

    #[test]
    fn golden_packet_fields() {
        let bytes = golden_packet_5();
        let array: &[u8; 42] = bytes.as_slice().try_into().expect("42 bytes");
        let packet = Lds01Packet::parse(array).expect("a header");
        assert_eq!(packet.index, 5);
        assert_eq!(packet.speed_rpm_x10, 3000);
        let ranges: Vec<u16> = packet.readings.iter().map(|r| r.range_mm).collect();
        assert_eq!(ranges, [1000, 0, 3500, 120, 65535, 1]);
        assert_eq!(packet.readings[2].intensity, 288);
        assert_eq!(packet.checksum_bytes, [0x12, 0x34]);
        assert_eq!(packet.encode().as_slice(), bytes.as_slice());
    }

    #[test]
    fn golden_packet_lands_at_359_minus_n() {
        // Packets 0..59 in order, all ranges 0 except packet 5, the golden one.
        let mut stream = Vec::new();
        for k in 0..60u8 {
            if k == 5 {
                stream.extend(golden_packet_5());
            } else {
                let mut packet = vec![0u8; 42];
                packet[0] = 0xFA;
                packet[1] = 0xA0 + k;
                stream.extend(packet);
            }
        }
        let mut decoder = Lds01Decoder::new();
        let scans = decoder.push(&stream);
        assert_eq!(scans.len(), 1);
        let scan = &scans[0];
        assert_eq!(scan.ranges_m.len(), 360);
        assert_eq!(scan.angle_min_rad, 0.0);
        assert!((scan.angle_increment_rad - 1f64.to_radians()).abs() < 1e-12);
        assert_eq!((scan.range_min_m, scan.range_max_m), (0.12, 3.5));
        // Reading n = 30 + j at beam 359 - n.
        assert_eq!(scan.ranges_m[329], 1.0);
        assert_eq!(scan.ranges_m[328], 0.0);
        assert_eq!(scan.ranges_m[327], 3.5);
        assert_eq!(scan.ranges_m[326], 0.12);
        assert_eq!(scan.ranges_m[325], 65.535);
        assert_eq!(scan.ranges_m[324], 0.001);
        let nonzero = scan.ranges_m.iter().filter(|r| **r != 0.0).count();
        assert_eq!(nonzero, 5);
        assert_eq!(decoder.stats().packets, 60);
        assert_eq!(decoder.stats().bytes_skipped, 0);
        assert_eq!(decoder.last_speed_rpm_x10(), Some(0));
    }

    fn ramp() -> Vec<f32> {
        (0..360).map(|i| 0.2 + i as f32 * 0.005).collect()
    }

    #[test]
    fn encoder_round_trips() {
        let ranges = ramp();
        let stream: Vec<u8> = encode_revolution(&ranges, 3000).concat();
        assert_eq!(stream.len(), 2520);
        let scans = Lds01Decoder::new().push(&stream);
        assert_eq!(scans.len(), 1);
        for (beam, (&got, &want)) in scans[0].ranges_m.iter().zip(&ranges).enumerate() {
            assert!((got - want).abs() < 6e-4, "beam {beam}: {got} vs {want}");
        }
    }

    #[test]
    fn partial_revolutions_are_not_emitted() {
        let packets = encode_revolution(&ramp(), 3000);
        // Decoding starts a third of the way round: that turn is dropped.
        let mut stream: Vec<u8> = packets[20..].concat();
        stream.extend(packets.concat());
        // A turn with 7 packets lost (42 degrees): dropped as well; 6 lost: kept.
        stream.extend(packets[7..].concat());
        stream.extend(packets[6..].concat());
        let mut decoder = Lds01Decoder::new();
        let scans = decoder.push(&stream);
        assert_eq!(scans.len(), 2);
        assert_eq!(decoder.stats().revolutions, 2);
        assert_eq!(decoder.stats().partial_revolutions, 2);
    }

    #[test]
    fn a_lost_packet_leaves_zeros_and_the_revolution_still_ends() {
        let ranges = ramp();
        let packets = encode_revolution(&ranges, 3000);
        let mut stream: Vec<u8> = packets.concat();
        // Second revolution without packet 59: it ends when packet 0 comes round again.
        stream.extend(packets[..59].concat());
        stream.extend(packets[0].iter());
        let scans = Lds01Decoder::new().push(&stream);
        assert_eq!(scans.len(), 2);
        // Packet 59 holds readings 354..359, beams 5..0.
        assert!(scans[1].ranges_m[..6].iter().all(|r| *r == 0.0));
        assert!(scans[1].ranges_m[6..].iter().all(|r| *r > 0.0));
    }

    #[test]
    fn noise_and_a_cut_packet_resync() {
        let ranges = ramp();
        let packets = encode_revolution(&ranges, 3000);
        let mut stream = vec![0x00, 0xFA, 0x13, 0xFA];
        for (k, packet) in packets.iter().enumerate() {
            if k == 10 {
                // Packet 10 cut to 20 bytes, then packet 10 again whole.
                stream.extend(&packet[..20]);
            }
            stream.extend(packet.iter());
            if k == 30 {
                stream.extend([0x55, 0x01, 0x02]);
            }
        }
        let mut decoder = Lds01Decoder::new();
        let mut scans = Vec::new();
        for chunk in stream.chunks(7) {
            scans.extend(decoder.push(chunk));
        }
        assert_eq!(scans.len(), 1);
        for (&got, &want) in scans[0].ranges_m.iter().zip(&ranges) {
            assert!((got - want).abs() < 6e-4);
        }
        let stats = decoder.stats();
        assert_eq!(stats.packets, 60);
        assert_eq!(stats.rejected_packets, 1);
        assert_eq!(stats.bytes_skipped, 4 + 20 + 3);
    }
}
