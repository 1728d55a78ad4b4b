//! LDS-02 (LDROBOT LD08), as `ld08_driver` reads it.
//!
//! - 115200 baud with RTS/CTS (`src/cmd_interface_linux.cpp:62,72-78`); the driver sends no
//!   commands and finds the port by the name "CP2102" (`src/main.cpp:51-57`).
//! - 47-byte packets (`include/lipkg.hpp:34-58`): `54 2C` (the driver also accepts `54 EC`,
//!   `src/lipkg.cpp:91-97`), speed u16 (degrees per second), start angle u16 (0.01 degree),
//!   12 x [distance u16 in mm, confidence u8], end angle u16, timestamp u16, CRC-8 over the
//!   first 46 bytes (`src/lipkg.cpp:116-122`, [`crate::crc::crc8_lds02`]).
//! - Point angles: step = ((end - start + 36000) % 36000) / 11 / 100 degrees, point i at
//!   start + i x step, wrapped below 360 (`src/lipkg.cpp:129-140`). The driver divides by 11
//!   (`POINT_PER_PACK - 1`) in integer centidegrees, which truncates the step by up to 0.01
//!   degree; this decoder divides exactly, so the last point lands on the end angle.
//! - A packet whose angular span exceeds 1.5 times what the speed allows for 12 points at
//!   2300 points per second is refused (`src/lipkg.cpp:123-127`; the driver rounds the terms
//!   to whole degrees first, this decoder does not).
//! - A revolution ends at the first point whose angle is more than 350 degrees below the
//!   previous point's (`src/lipkg.cpp:177`).
//! - The sensor turns clockwise. The driver drops distance 0, and corrects each point for the
//!   offset of the sensor's optics: x = d + 5.9, y = 0.11923 d - 20.14 (mm), range
//!   sqrt(x^2 + y^2), counter-clockwise angle 360 - a + atan(y / x) (`src/transform.cpp:39-81`).
//!   [`Lds02Options::offset_correction`] applies the same correction (on by default); without
//!   it the angle is 360 - a and the range d.
//! - The driver's scan starts at the first point's angle with a step of speed / 2300 degrees;
//!   this decoder bins into a fixed grid from 0 instead (nearest bin, nearest return wins,
//!   NaN where nothing fell), as the driver also keeps the nearest return (`:246-262`).
//!
//! Framing: a candidate with a bad CRC is abandoned one byte on, so a packet that starts inside
//! noise or a cut packet is still found. The CRC-8 matches random bytes 1 time in 256, so two
//! more checks refuse what it lets through: the angle plausibility above, and a candidate whose
//! bytes hold the start of another good packet (a packet cut short and the next one after it)
//! is refused in favour of that packet. Noise holding `54 2C` and then bytes with a matching
//! CRC and plausible angles still passes, about once per 256 such headers: since a bin keeps
//! its nearest return, a forged packet can only add near returns, and a forged revolution
//! boundary leaves turns too short to emit (see [`super::MIN_COVERAGE_DEG`]).
//!
//! Unconfirmed: the timestamp's unit (the driver only stores it); the confidence scale.

use super::{
    range_at, range_to_mm, wrap_deg, BeamBins, DecoderStats, LidarDecoder, Revolutions,
    MIN_COVERAGE_DEG,
};
use crate::crc::crc8_lds02;
use crate::framing::{Framing, Step};
use proto::LaserScan;

/// Serial baud rate.
pub const BAUD_RATE: u32 = 115_200;
/// Bytes per packet.
pub const PACKET_LEN: usize = 47;
/// First byte of every packet.
pub const HEADER: u8 = 0x54;
/// Second byte: version and length.
pub const VER_LEN: u8 = 0x2C;
/// The other second byte the driver accepts, `0x2C | 0x07 << 5`.
pub const VER_LEN_ALT: u8 = 0xEC;
/// Points per packet.
pub const POINTS_PER_PACKET: usize = 12;
/// Points the sensor measures per second (`src/lipkg.cpp:124,229`).
pub const POINTS_PER_SECOND: f64 = 2300.0;
/// The range_min the driver publishes (`src/lipkg.cpp:226`).
pub const RANGE_MIN_M: f32 = 0.0;
/// The range_max the driver publishes (`src/lipkg.cpp:227`).
pub const RANGE_MAX_M: f32 = 100.0;
/// Beams per scan by default.
pub const DEFAULT_BEAMS: usize = 360;
/// The confidence the encoder writes for a return.
pub const ENCODER_ECHO_CONFIDENCE: u8 = 200;

/// The optics offset of the LD08 (`src/transform.cpp:39-43`), mm.
const OFFSET_X_MM: f64 = 5.9;
/// See [`OFFSET_X_MM`].
const OFFSET_Y_MM: f64 = -20.14;
/// The slope of the y offset with distance.
const OFFSET_SLOPE: f64 = 0.11923;
/// A revolution boundary: the angle falls by more than this.
const WRAP_DROP_DEG: f64 = 350.0;

/// Whether two bytes open a packet.
fn is_header(first: u8, second: u8) -> bool {
    first == HEADER && matches!(second, VER_LEN | VER_LEN_ALT)
}

/// One point of a packet.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Lds02Point {
    /// Raw distance; 0 means no echo.
    pub distance_mm: u16,
    /// Confidence (intensity), in the sensor's units.
    pub confidence: u8,
}

/// One 47-byte packet.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Lds02Packet {
    /// Rotation speed, degrees per second.
    pub speed_dps: u16,
    /// Angle of the first point, 0.01 degree, clockwise.
    pub start_angle_cdeg: u16,
    /// The points, clockwise.
    pub points: [Lds02Point; POINTS_PER_PACKET],
    /// Angle of the last point, 0.01 degree.
    pub end_angle_cdeg: u16,
    /// The sensor's timestamp (unit unconfirmed; milliseconds by LDROBOT's datasheets).
    pub timestamp: u16,
}

impl Lds02Packet {
    /// Reads a packet's fields if the header and CRC are right.
    pub fn parse(bytes: &[u8; PACKET_LEN]) -> Option<Self> {
        if !is_header(bytes[0], bytes[1]) {
            return None;
        }
        if crc8_lds02(&bytes[..PACKET_LEN - 1]) != bytes[PACKET_LEN - 1] {
            return None;
        }
        let word = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
        let mut points = [Lds02Point::default(); POINTS_PER_PACKET];
        for (i, point) in points.iter_mut().enumerate() {
            let at = 6 + 3 * i;
            *point = Lds02Point {
                distance_mm: word(at),
                confidence: bytes[at + 2],
            };
        }
        Some(Self {
            speed_dps: word(2),
            start_angle_cdeg: word(4),
            points,
            end_angle_cdeg: word(42),
            timestamp: word(44),
        })
    }

    /// The packet's bytes, CRC included.
    pub fn encode(&self) -> [u8; PACKET_LEN] {
        let mut bytes = [0u8; PACKET_LEN];
        bytes[0] = HEADER;
        bytes[1] = VER_LEN;
        bytes[2..4].copy_from_slice(&self.speed_dps.to_le_bytes());
        bytes[4..6].copy_from_slice(&self.start_angle_cdeg.to_le_bytes());
        for (i, point) in self.points.iter().enumerate() {
            let at = 6 + 3 * i;
            bytes[at..at + 2].copy_from_slice(&point.distance_mm.to_le_bytes());
            bytes[at + 2] = point.confidence;
        }
        bytes[42..44].copy_from_slice(&self.end_angle_cdeg.to_le_bytes());
        bytes[44..46].copy_from_slice(&self.timestamp.to_le_bytes());
        bytes[PACKET_LEN - 1] = crc8_lds02(&bytes[..PACKET_LEN - 1]);
        bytes
    }

    /// The angular span from the first to the last point, degrees.
    pub fn span_deg(&self) -> f64 {
        let span_cdeg =
            (u32::from(self.end_angle_cdeg) + 36_000 - u32::from(self.start_angle_cdeg)) % 36_000;
        f64::from(span_cdeg) / 100.0
    }

    /// Whether the angles are possible: both below 360 degrees, and a span no more than 1.5
    /// times what the speed allows for 12 points.
    pub fn is_plausible(&self) -> bool {
        let max_span_deg =
            f64::from(self.speed_dps) * POINTS_PER_PACKET as f64 / POINTS_PER_SECOND * 1.5;
        self.start_angle_cdeg < 36_000
            && self.end_angle_cdeg < 36_000
            && self.span_deg() <= max_span_deg
    }

    /// Each point's raw (clockwise) angle in degrees, in [0, 360).
    pub fn point_angles_deg(&self) -> [f64; POINTS_PER_PACKET] {
        let step_deg = self.span_deg() / (POINTS_PER_PACKET - 1) as f64;
        let start_deg = f64::from(self.start_angle_cdeg) / 100.0;
        std::array::from_fn(|i| wrap_deg(start_deg + i as f64 * step_deg))
    }
}

/// The driver's optics correction: a raw clockwise angle and distance to the
/// counter-clockwise angle (degrees, [0, 360)) and range (mm) about the turning axis.
pub fn offset_correct(raw_angle_deg: f64, distance_mm: f64) -> (f64, f64) {
    let x = distance_mm + OFFSET_X_MM;
    let y = distance_mm * OFFSET_SLOPE + OFFSET_Y_MM;
    let shift_deg = (y / x).atan().to_degrees();
    (wrap_deg(360.0 - raw_angle_deg + shift_deg), x.hypot(y))
}

/// The raw distance whose corrected range is `range_mm`, or `None` below the smallest
/// corrected range (about 21 mm, at distance 0).
pub fn offset_uncorrect(range_mm: f64) -> Option<f64> {
    // (d + ox)^2 + (k d + oy)^2 = r^2, a quadratic in d with one root >= 0 when r is large
    // enough (the corrected range grows with d for every d >= 0).
    let a = 1.0 + OFFSET_SLOPE * OFFSET_SLOPE;
    let b = 2.0 * (OFFSET_X_MM + OFFSET_SLOPE * OFFSET_Y_MM);
    let c = OFFSET_X_MM * OFFSET_X_MM + OFFSET_Y_MM * OFFSET_Y_MM - range_mm * range_mm;
    let discriminant = b * b - 4.0 * a * c;
    if !discriminant.is_finite() || discriminant < 0.0 {
        return None;
    }
    let root = (-b + discriminant.sqrt()) / (2.0 * a);
    (root >= 0.0).then_some(root)
}

/// How the decoder (and encoder) map raw points to beams.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Lds02Options {
    /// Beams per scan.
    pub beams: usize,
    /// Apply the driver's optics correction (on by default, as ld08_driver publishes).
    pub offset_correction: bool,
}

impl Default for Lds02Options {
    fn default() -> Self {
        Self {
            beams: DEFAULT_BEAMS,
            offset_correction: true,
        }
    }
}

impl Lds02Options {
    /// The counter-clockwise angle (degrees) and range (m) of a raw point with an echo.
    fn place(&self, raw_angle_deg: f64, distance_mm: u16) -> (f64, f32) {
        if self.offset_correction {
            let (angle_deg, range_mm) = offset_correct(raw_angle_deg, f64::from(distance_mm));
            (angle_deg, (range_mm / 1000.0) as f32)
        } else {
            (
                wrap_deg(360.0 - raw_angle_deg),
                f32::from(distance_mm) / 1000.0,
            )
        }
    }
}

/// The LDS-02 streaming decoder.
#[derive(Clone, Debug)]
pub struct Lds02Decoder {
    options: Lds02Options,
    buf: Vec<u8>,
    stats: DecoderStats,
    bins: BeamBins,
    /// The raw angle of the last point, to find the revolution boundary.
    last_angle_deg: Option<f64>,
    /// How much of the turn the revolution in progress has covered, degrees.
    covered_deg: f64,
    last_speed_dps: Option<u16>,
}

impl Lds02Decoder {
    /// A decoder; `options.beams` of 0 is taken as 1.
    pub fn new(options: Lds02Options) -> Self {
        let options = Lds02Options {
            beams: options.beams.max(1),
            ..options
        };
        Self {
            options,
            buf: Vec::new(),
            stats: DecoderStats::default(),
            bins: BeamBins::new(options.beams),
            last_angle_deg: None,
            covered_deg: 0.0,
            last_speed_dps: None,
        }
    }

    /// The rotation speed of the last packet, degrees per second.
    pub fn last_speed_dps(&self) -> Option<u16> {
        self.last_speed_dps
    }

    /// Whether a header inside the packet at the front of `rest` (positions 1..46) opens a
    /// plausible packet with a good CRC; `None` while that needs bytes not yet received. Real
    /// packets rarely hold a header, and more rarely one that opens a good packet.
    fn good_packet_inside(rest: &[u8]) -> Option<bool> {
        for j in 1..PACKET_LEN {
            if rest.get(j) != Some(&HEADER) {
                continue;
            }
            match rest.get(j + 1) {
                None => return None,
                Some(&second) if is_header(HEADER, second) => {}
                Some(_) => continue,
            }
            let inner = rest.get(j..)?.first_chunk::<PACKET_LEN>()?;
            if Lds02Packet::parse(inner).is_some_and(|p| p.is_plausible()) {
                return Some(true);
            }
        }
        Some(false)
    }
}

impl Default for Lds02Decoder {
    fn default() -> Self {
        Self::new(Lds02Options::default())
    }
}

impl Framing for Lds02Decoder {
    type Packet = Lds02Packet;

    fn buffer(&mut self) -> &mut Vec<u8> {
        &mut self.buf
    }

    fn count_skipped(&mut self, count: usize) {
        self.stats.bytes_skipped += count as u64;
    }

    fn step(&mut self, pos: &mut usize) -> Step<Lds02Packet> {
        if let Some(step) = self.seek_header(pos, 2, |w| is_header(w[0], w[1]), |t| t == [HEADER]) {
            return step;
        }
        let rest = &self.buf[*pos..];
        let Some(bytes) = rest.first_chunk::<PACKET_LEN>() else {
            return Step::NeedMore;
        };
        let Some(packet) = Lds02Packet::parse(bytes) else {
            // Header right, CRC wrong: rescan from the next byte (a real header may be inside).
            self.stats.bad_packets += 1;
            self.skip(pos, 1);
            return Step::Skipped;
        };
        if !packet.is_plausible() {
            // A good CRC and impossible angles (the driver drops such a packet whole; this
            // rescans, in case the CRC matched by chance over a cut packet and its successor).
            self.stats.rejected_packets += 1;
            self.skip(pos, 1);
            return Step::Skipped;
        }
        match Self::good_packet_inside(rest) {
            None => return Step::NeedMore,
            Some(true) => {
                // A cut packet whose CRC matched by chance (1 in 256) over the bytes of the
                // next one: refuse it, or the next packet would be lost with it.
                self.stats.rejected_packets += 1;
                self.skip(pos, 1);
                return Step::Skipped;
            }
            Some(false) => {}
        }
        *pos += PACKET_LEN;
        self.stats.packets += 1;
        Step::Packet(packet)
    }
}

impl Revolutions for Lds02Decoder {
    fn on_packet(&mut self, packet: &Lds02Packet, scans: &mut Vec<LaserScan>) {
        self.last_speed_dps = Some(packet.speed_dps);
        // A step between points larger than twice this packet's own is a gap (lost packets)
        // and covers nothing.
        let max_step_deg = 2.0 * packet.span_deg() / (POINTS_PER_PACKET - 1) as f64 + 1e-6;
        for (point, raw_angle_deg) in packet.points.iter().zip(packet.point_angles_deg()) {
            // Every point, with or without an echo, counts for the boundary, as in the driver.
            if let Some(last_deg) = self.last_angle_deg {
                if raw_angle_deg - last_deg < -WRAP_DROP_DEG {
                    let bins = std::mem::replace(&mut self.bins, BeamBins::new(self.options.beams));
                    if self.covered_deg >= MIN_COVERAGE_DEG {
                        self.stats.revolutions += 1;
                        scans.push(bins.into_scan(RANGE_MIN_M, RANGE_MAX_M));
                    } else {
                        self.stats.partial_revolutions += 1;
                    }
                    self.covered_deg = 0.0;
                }
                let step_deg = wrap_deg(raw_angle_deg - last_deg);
                if step_deg <= max_step_deg {
                    self.covered_deg += step_deg;
                }
            }
            self.last_angle_deg = Some(raw_angle_deg);
            if point.distance_mm != 0 {
                let (angle_deg, range_m) = self.options.place(raw_angle_deg, point.distance_mm);
                self.bins.add(angle_deg, range_m);
            }
        }
    }
}

impl LidarDecoder for Lds02Decoder {
    fn push(&mut self, bytes: &[u8]) -> Vec<LaserScan> {
        self.revolutions(bytes)
    }

    fn stats(&self) -> DecoderStats {
        self.stats
    }

    fn reported_hz(&self) -> Option<f64> {
        self.last_speed_dps().map(|dps| f64::from(dps) / 360.0)
    }
}

/// Builds the packets of simulated revolutions (for the emulator).
///
/// Each revolution is `samples_per_revolution` points (rounded up to whole packets) evenly
/// spaced clockwise from raw angle 0. A real LD08 measures 2300 points per second, so a
/// faithful choice is 2300 x 360 / speed (360 at the default 2300 degrees per second).
#[derive(Clone, Debug)]
pub struct Lds02Encoder {
    options: Lds02Options,
    /// Rotation speed written in every packet.
    pub speed_dps: u16,
    /// Points per revolution, a multiple of 12.
    samples_per_revolution: usize,
    /// The next packet's timestamp, advanced by each packet's duration (milliseconds).
    timestamp_ms: f64,
}

impl Lds02Encoder {
    /// An encoder matching a decoder with the same `options`; `samples_per_revolution` is
    /// rounded up to a multiple of 12 (at least 12).
    pub fn new(options: Lds02Options, speed_dps: u16, samples_per_revolution: usize) -> Self {
        let packets = samples_per_revolution.div_ceil(POINTS_PER_PACKET).max(1);
        Self {
            options,
            speed_dps,
            samples_per_revolution: packets * POINTS_PER_PACKET,
            timestamp_ms: 0.0,
        }
    }

    /// The raw distance to send for a raw angle, looking the range up in the revolution.
    fn distance_for(&self, ranges_m: &[f32], raw_angle_deg: f64) -> u16 {
        if !self.options.offset_correction {
            return range_to_mm(
                range_at(ranges_m, wrap_deg(360.0 - raw_angle_deg)),
                u16::MAX,
            );
        }
        // The corrected direction depends on the distance: start from the uncorrected
        // direction and refine twice (exact for ranges that vary slowly with angle).
        let mut angle_deg = wrap_deg(360.0 - raw_angle_deg);
        let mut distance_mm = 0u16;
        for _ in 0..3 {
            let range_m = range_at(ranges_m, angle_deg);
            let raw_mm = if range_m.is_finite() && range_m > 0.0 {
                offset_uncorrect(f64::from(range_m) * 1000.0)
            } else {
                None
            };
            distance_mm = match raw_mm {
                Some(mm) if mm.round() >= 1.0 && mm.round() <= f64::from(u16::MAX) => {
                    mm.round() as u16
                }
                _ => return 0,
            };
            angle_deg = offset_correct(raw_angle_deg, f64::from(distance_mm)).0;
        }
        distance_mm
    }

    /// The packets of one revolution of `ranges_m` (any evenly spaced counter-clockwise grid
    /// from 0; a range that is not positive and finite is sent as no echo).
    pub fn encode_revolution(&mut self, ranges_m: &[f32]) -> Vec<[u8; PACKET_LEN]> {
        let samples = self.samples_per_revolution;
        let step_deg = 360.0 / samples as f64;
        let packet_ms = if self.speed_dps == 0 {
            0.0
        } else {
            POINTS_PER_PACKET as f64 * step_deg / f64::from(self.speed_dps) * 1000.0
        };
        (0..samples / POINTS_PER_PACKET)
            .map(|p| {
                let first = p * POINTS_PER_PACKET;
                let angle_cdeg =
                    |i: usize| ((first + i) as f64 * step_deg * 100.0).round() as u16 % 36_000;
                let mut packet = Lds02Packet {
                    speed_dps: self.speed_dps,
                    start_angle_cdeg: angle_cdeg(0),
                    end_angle_cdeg: angle_cdeg(POINTS_PER_PACKET - 1),
                    // Wraps at 30000, as LDROBOT's datasheets describe (unconfirmed in
                    // ROBOTIS's sources, which only store it).
                    timestamp: (self.timestamp_ms.round() as u64 % 30_000) as u16,
                    ..Lds02Packet::default()
                };
                // Send the angles the decoder will compute from start and end.
                let angles_deg = packet.point_angles_deg();
                for (point, raw_angle_deg) in packet.points.iter_mut().zip(angles_deg) {
                    let distance_mm = self.distance_for(ranges_m, raw_angle_deg);
                    *point = Lds02Point {
                        distance_mm,
                        confidence: if distance_mm == 0 {
                            0
                        } else {
                            ENCODER_ECHO_CONFIDENCE
                        },
                    };
                }
                self.timestamp_ms += packet_ms;
                packet.encode()
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::crc::bitwise::crc8 as crc8_bitwise;

    /// A packet written out byte by byte: 2160 deg/s, start 90.00, end 101.00 degrees (one
    /// degree per point), distances 1000, 0, 2000, ... mm.
    fn golden_packet() -> Vec<u8> {
        let mut bytes = vec![
            0x54, 0x2C, // header, ver_len
            0x70, 0x08, // 2160 deg/s
            0x28, 0x23, // 9000 = 90.00 deg
            0xE8, 0x03, 0xC8, // 1000 mm, confidence 200
            0x00, 0x00, 0x00, // no echo
            0xD0, 0x07, 0x64, // 2000 mm
            0xA0, 0x00, 0x10, // 160 mm
            0x40, 0x1F, 0x20, // 8000 mm
            0xE8, 0x03, 0xC8, //
            0xE8, 0x03, 0xC8, //
            0xE8, 0x03, 0xC8, //
            0xE8, 0x03, 0xC8, //
            0xE8, 0x03, 0xC8, //
            0xE8, 0x03, 0xC8, //
            0xF4, 0x01, 0xC8, // 500 mm, the last point
            0x74, 0x27, // 10100 = 101.00 deg
            0x34, 0x12, // timestamp
        ];
        bytes.push(crc8_bitwise(&bytes));
        bytes
    }

    #[test]
    fn golden_packet_fields_and_angles() {
        let bytes = golden_packet();
        assert_eq!(bytes.len(), 47);
        let array: &[u8; 47] = bytes.as_slice().try_into().expect("47 bytes");
        let packet = Lds02Packet::parse(array).expect("a good CRC");
        assert_eq!(packet.speed_dps, 2160);
        assert_eq!(packet.start_angle_cdeg, 9000);
        assert_eq!(packet.end_angle_cdeg, 10_100);
        assert_eq!(packet.timestamp, 0x1234);
        assert_eq!(packet.points[0].distance_mm, 1000);
        assert_eq!(packet.points[1].distance_mm, 0);
        assert_eq!(packet.points[4].distance_mm, 8000);
        assert_eq!(packet.points[11].distance_mm, 500);
        assert_eq!(packet.points[2].confidence, 100);
        assert!(packet.is_plausible());
        // (10100 - 9000) / 11 = 100 centidegrees per point.
        let angles = packet.point_angles_deg();
        for (i, angle) in angles.iter().enumerate() {
            assert!((angle - (90.0 + i as f64)).abs() < 1e-9, "{i}: {angle}");
        }
        assert_eq!(packet.encode().as_slice(), bytes.as_slice());
        // A flipped bit fails the CRC.
        let mut bad = *array;
        bad[10] ^= 0x40;
        assert_eq!(Lds02Packet::parse(&bad), None);
    }

    /// A packet with no echo, 12 points one degree apart from `start_cdeg`, written by hand
    /// with the bitwise CRC.
    fn empty_packet(start_cdeg: u16) -> Vec<u8> {
        let end_cdeg = (start_cdeg + 1100) % 36_000;
        let mut bytes = vec![0x54, 0x2C, 0x70, 0x08];
        bytes.extend_from_slice(&start_cdeg.to_le_bytes());
        bytes.extend_from_slice(&[0u8; 36]);
        bytes.extend_from_slice(&end_cdeg.to_le_bytes());
        bytes.extend_from_slice(&[0, 0]);
        bytes.push(crc8_bitwise(&bytes));
        bytes
    }

    /// One turn of packets starting at 6, 18, ... 354 degrees, the golden packet (90) among
    /// them. The last packet runs past 360, so the turn ends inside it and comes out.
    fn stream_around_golden() -> Vec<u8> {
        (0..30u16)
            .flat_map(|p| {
                if p == 7 {
                    golden_packet()
                } else {
                    empty_packet(600 + 1200 * p)
                }
            })
            .collect()
    }

    #[test]
    fn golden_packet_uncorrected_beams_are_360_minus_angle() {
        let mut decoder = Lds02Decoder::new(Lds02Options {
            beams: 360,
            offset_correction: false,
        });
        let scans = decoder.push(&stream_around_golden());
        assert_eq!(scans.len(), 1, "{:?}", decoder.stats());
        let ranges = &scans[0].ranges_m;
        assert_eq!(ranges.len(), 360);
        // Raw 90 + i degrees clockwise is 270 - i counter-clockwise.
        assert_eq!(ranges[270], 1.0);
        assert!(ranges[269].is_nan(), "no echo stays NaN");
        assert_eq!(ranges[268], 2.0);
        assert_eq!(ranges[267], 0.16);
        assert_eq!(ranges[266], 8.0);
        assert_eq!(ranges[259], 0.5);
        let returns = ranges.iter().filter(|r| r.is_finite()).count();
        assert_eq!(returns, 11);
        assert_eq!((scans[0].range_min_m, scans[0].range_max_m), (0.0, 100.0));
        let stats = decoder.stats();
        assert_eq!(
            (stats.packets, stats.revolutions, stats.partial_revolutions),
            (30, 1, 0)
        );
    }

    #[test]
    fn golden_packet_corrected_like_the_driver() {
        let scans = Lds02Decoder::default().push(&stream_around_golden());
        assert_eq!(scans.len(), 1);
        // d = 1000: x = 1005.9, y = 99.09; range 1010.77 mm, shift +5.626 degrees.
        let x: f64 = 1005.9;
        let y: f64 = 1000.0 * 0.11923 - 20.14;
        let range_m = (x.hypot(y) / 1000.0) as f32;
        let beam = (270.0 + (y / x).atan().to_degrees()).round() as usize;
        assert_eq!(beam, 276);
        assert!((scans[0].ranges_m[beam] - range_m).abs() < 1e-6);
        assert!((range_m - 1.010_77).abs() < 1e-5);
    }

    #[test]
    fn a_turn_with_a_wide_gap_is_not_emitted() {
        // A whole turn, then one missing 4 packets (48 degrees), then the wrap that ends it.
        let mut stream = stream_around_golden();
        for p in (0..30u16).filter(|p| !(10..14).contains(p)) {
            stream.extend(empty_packet(600 + 1200 * p));
        }
        let mut decoder = Lds02Decoder::default();
        assert_eq!(decoder.push(&stream).len(), 1);
        assert_eq!(decoder.stats().partial_revolutions, 1);
    }

    #[test]
    fn offset_correction_inverts() {
        for d in [1.0, 21.0, 160.0, 1000.0, 8000.0, 60_000.0] {
            let (_, r) = offset_correct(0.0, d);
            let back = offset_uncorrect(r).expect("a corrected range");
            assert!((back - d).abs() < 1e-6, "{d} -> {r} -> {back}");
        }
        assert_eq!(offset_uncorrect(10.0), None);
        assert_eq!(offset_uncorrect(f64::NAN), None);
    }

    #[test]
    fn crc_failure_and_implausible_angles_are_counted() {
        let mut stream = golden_packet();
        stream[20] ^= 0x01; // bad CRC
        let mut implausible = Lds02Packet {
            speed_dps: 2160,
            start_angle_cdeg: 0,
            end_angle_cdeg: 9000, // 90 degrees in one packet at 6 Hz
            ..Lds02Packet::default()
        };
        stream.extend(implausible.encode());
        implausible.start_angle_cdeg = 40_000; // beyond 360 degrees
        stream.extend(implausible.encode());
        stream.extend(golden_packet());
        let mut decoder = Lds02Decoder::default();
        assert!(decoder.push(&stream).is_empty());
        let stats = decoder.stats();
        assert_eq!(stats.bad_packets, 1);
        assert_eq!(stats.rejected_packets, 2);
        assert_eq!(stats.packets, 1);
        assert_eq!(stats.bytes_skipped, 3 * 47);
    }

    #[test]
    fn encoder_round_trips_without_correction() {
        let options = Lds02Options {
            beams: 360,
            offset_correction: false,
        };
        let ranges: Vec<f32> = (0..360).map(|i| 0.2 + i as f32 * 0.01).collect();
        let mut encoder = Lds02Encoder::new(options, 2300, 360);
        let mut stream = Vec::new();
        for _ in 0..3 {
            stream.extend(encoder.encode_revolution(&ranges).concat());
        }
        let mut decoder = Lds02Decoder::new(options);
        let scans = decoder.push(&stream);
        assert_eq!(scans.len(), 2, "the third waits for the next wrap");
        for scan in &scans {
            for (beam, (&got, &want)) in scan.ranges_m.iter().zip(&ranges).enumerate() {
                assert!((got - want).abs() < 6e-4, "beam {beam}: {got} vs {want}");
            }
        }
        assert_eq!(decoder.stats().packets, 90);
    }

    #[test]
    fn encoder_round_trips_a_circle_with_correction() {
        let ranges = vec![1.5f32; 360];
        let mut encoder = Lds02Encoder::new(Lds02Options::default(), 2300, 360);
        let mut stream = Vec::new();
        for _ in 0..3 {
            stream.extend(encoder.encode_revolution(&ranges).concat());
        }
        let scans = Lds02Decoder::default().push(&stream);
        assert_eq!(scans.len(), 2);
        for scan in &scans {
            for (beam, &got) in scan.ranges_m.iter().enumerate() {
                assert!((got - 1.5).abs() < 1e-3, "beam {beam}: {got}");
            }
        }
    }
}
