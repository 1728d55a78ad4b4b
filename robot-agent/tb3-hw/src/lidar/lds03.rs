//! LDS-03 (coin D4), as `coin_d4_driver` reads it with the TurtleBot3 settings
//! (`params/single_lidar_node.yaml`: 230400 baud, version 4 = `M1CT_TOF`, which sets
//! `intensity_data_flag` and 3 bytes per sample, `src/coin_d4_base_handler.cpp:91-95,108-112`).
//!
//! - Start `AA 55 F0 0F`, stop `AA 55 F5 0A`
//!   (`include/coin_d4_driver/lidar_sdk/lidar_information.hpp:29-30`).
//! - Packet (`lidar_information.hpp:132-149`, `src/lidar_sdk/lidar_data_processor.cpp:277-450`),
//!   all words little-endian:
//!   - `AA 55` (the word 0x55AA, `PH`);
//!   - CT (bit 0 set: the packet starts a revolution; then bits 1..7 hold the scan frequency,
//!     `:294-311`), LSN (number of samples);
//!   - FSA, LSA: first and last sample angle words; bit 0 is a check bit that must be 1
//!     (`:316-324,330-338`), the angle is `word >> 1` in 1/64 degree;
//!   - CS, the checksum word;
//!   - LSN x 3 bytes `b0 b1 b2`: distance = b2 x 64 + (b1 >> 2) mm, quality =
//!     (b1 & 3) x 64 + (b0 >> 2), and b0 bit 0 an "exp" flag (`:494-501`).
//! - CS = 0x55AA ^ FSA ^ LSA ^ (CT | LSN << 8) ^, for each sample, `b0` ^ (b1 | b2 << 8)
//!   (`:287,327,399-410,436-437`).
//! - Sample i is at FSA + i x (LSA - FSA) / (LSN - 1), with the wrap past 360 degrees when FSA
//!   is above 270 and LSA below 90, and the previous packet's interval when LSA < FSA
//!   otherwise (`:344-362`). The driver then adds
//!   `atan(19.16 (d - 90.15) / (90.15 d)) * 64` to the angle (`:509-533`), but its published
//!   scan places points by index, not by angle (`src/coin_d4_base_handler.cpp:463-513`), so
//!   the correction never reaches ROS; this decoder places by angle and skips it.
//! - The published scan reverses the order of reception (`:476-483`): the sensor's angles
//!   grow clockwise, and counter-clockwise angle = 360 - angle. (Inferred from that reversal;
//!   no ROBOTIS document states the direction.)
//! - A point with range <= 0.15 m and intensity <= 65 (intensity 255 with the exp flag, else
//!   the quality capped at 254) is NaN (`:486-511`); distance 0 is no echo as well.
//!
//! Framing: a candidate without its check bits or with a bad checksum is abandoned one byte
//! on; a candidate whose bytes hold the start of another good packet (a packet cut short, then
//! the next) is refused in favour of that packet. A candidate announcing more samples than have
//! arrived waits for them (at most 775 bytes, 34 ms at 230400 baud).
//!
//! Unconfirmed: the scan frequency's unit in CT (the driver only checks it lies in 10..200,
//! `:221-228`, which suggests 0.1 Hz); whether a real ring-start packet carries one sample
//! (the driver handles `LSN == 1` specially, `:344-345`, as YDLIDAR-style sensors send them;
//! the encoder sends one, the decoder accepts any).

use super::{
    range_at, range_to_mm, wrap_deg, BeamBins, DecoderStats, LidarDecoder, Revolutions,
    MIN_COVERAGE_DEG,
};
use crate::framing::{Framing, Step};
use proto::LaserScan;

/// Serial baud rate.
pub const BAUD_RATE: u32 = 230_400;
/// Starts the scan.
pub const START_COMMAND: [u8; 4] = [0xAA, 0x55, 0xF0, 0x0F];
/// Stops the scan.
pub const STOP_COMMAND: [u8; 4] = [0xAA, 0x55, 0xF5, 0x0A];
/// The packet header bytes.
pub const HEADER: [u8; 2] = [0xAA, 0x55];
/// The header as the little-endian word the checksum starts from.
pub const HEADER_WORD: u16 = 0x55AA;
/// Bytes before the samples.
pub const PREFIX_LEN: usize = 10;
/// Bytes per sample.
pub const SAMPLE_LEN: usize = 3;
/// The largest distance a sample holds (14 bits).
pub const MAX_DISTANCE_MM: u16 = 0x3FFF;
/// The range_min the driver publishes (`src/coin_d4_base_handler.cpp:466`).
pub const RANGE_MIN_M: f32 = 0.10;
/// The range_max the driver publishes (`src/coin_d4_base_handler.cpp:467`).
pub const RANGE_MAX_M: f32 = 100.0;
/// Beams per scan by default.
pub const DEFAULT_BEAMS: usize = 360;
/// Samples per packet the encoder sends: the driver's `INTENSITY_NORMAL_PACKAGE_SIZE` (130
/// bytes) is 10 + 40 x 3.
pub const ENCODER_SAMPLES_PER_PACKET: usize = 40;
/// The quality the encoder writes for a return (above the driver's 65 threshold).
pub const ENCODER_ECHO_QUALITY: u8 = 200;

/// Angles in 1/64 degree per full turn.
const FULL_TURN_Q6: f64 = 360.0 * 64.0;
/// Distances at or below this with a low intensity are invalid (`:508`).
const NEAR_INVALID_MM: u16 = 150;
/// Intensities at or below this near the sensor are invalid (`:508`).
const NEAR_INVALID_INTENSITY: u16 = 65;

/// One sample.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Lds03Sample {
    /// Distance (14 bits); 0 means no echo.
    pub distance_mm: u16,
    /// Quality, 0..255.
    pub quality: u8,
    /// The "exp" flag (b0 bit 0); the driver reports intensity 255 when it is set.
    pub exp: bool,
}

impl Lds03Sample {
    fn from_bytes(b0: u8, b1: u8, b2: u8) -> Self {
        Self {
            distance_mm: u16::from(b2) * 64 + u16::from(b1 >> 2),
            quality: ((b1 & 0x03) << 6) | (b0 >> 2),
            exp: b0 & 0x01 != 0,
        }
    }

    fn to_bytes(self) -> [u8; SAMPLE_LEN] {
        let distance = self.distance_mm.min(MAX_DISTANCE_MM);
        [
            ((self.quality & 0x3F) << 2) | u8::from(self.exp),
            (((distance & 0x3F) as u8) << 2) | (self.quality >> 6),
            (distance >> 6) as u8,
        ]
    }

    /// The intensity the driver publishes.
    pub fn intensity(&self) -> u16 {
        if self.exp {
            255
        } else {
            u16::from(self.quality).min(254)
        }
    }

    /// Whether the driver would publish this sample as a return.
    pub fn is_return(&self) -> bool {
        self.distance_mm != 0
            && !(self.distance_mm <= NEAR_INVALID_MM && self.intensity() <= NEAR_INVALID_INTENSITY)
    }
}

/// One packet.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Lds03Packet {
    /// CT: bit 0 set on the packet that starts a revolution.
    pub ct: u8,
    /// FSA word: (first angle in 1/64 degree) << 1 | check bit.
    pub first_angle_word: u16,
    /// LSA word: (last angle in 1/64 degree) << 1 | check bit.
    pub last_angle_word: u16,
    /// The samples (at most 255).
    pub samples: Vec<Lds03Sample>,
}

/// The checksum of a packet's bytes (the CS field at 8..9 is not read); `None` if the bytes
/// are shorter than the LSN they announce.
pub fn checksum(packet: &[u8]) -> Option<u16> {
    let prefix = packet.get(..PREFIX_LEN)?;
    let word = |i: usize| u16::from_le_bytes([prefix[i], prefix[i + 1]]);
    let samples_len = usize::from(prefix[3]) * SAMPLE_LEN;
    let samples = packet.get(PREFIX_LEN..PREFIX_LEN + samples_len)?;
    let mut cs = HEADER_WORD ^ word(2) ^ word(4) ^ word(6);
    for sample in samples.chunks_exact(SAMPLE_LEN) {
        cs ^= u16::from(sample[0]);
        cs ^= u16::from_le_bytes([sample[1], sample[2]]);
    }
    Some(cs)
}

impl Lds03Packet {
    /// Whether this packet starts a revolution.
    pub fn ring_start(&self) -> bool {
        self.ct & 0x01 != 0
    }

    /// CT bits 1..7 of a ring-start packet: the scan frequency (unit unconfirmed, likely
    /// 0.1 Hz).
    pub fn scan_frequency_raw(&self) -> u8 {
        self.ct >> 1
    }

    /// First sample angle in 1/64 degree (clockwise).
    pub fn first_angle_q6(&self) -> u16 {
        self.first_angle_word >> 1
    }

    /// Last sample angle in 1/64 degree.
    pub fn last_angle_q6(&self) -> u16 {
        self.last_angle_word >> 1
    }

    /// Reads a whole packet (`bytes` exactly 10 + 3 x LSN long) if the check bits and the
    /// checksum are right.
    pub fn parse(bytes: &[u8]) -> Option<Self> {
        if bytes.get(..2)? != HEADER {
            return None;
        }
        let lsn = usize::from(*bytes.get(3)?);
        if bytes.len() != PREFIX_LEN + lsn * SAMPLE_LEN {
            return None;
        }
        let word = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
        let (first_angle_word, last_angle_word) = (word(4), word(6));
        if first_angle_word & 1 == 0 || last_angle_word & 1 == 0 {
            return None;
        }
        if checksum(bytes)? != word(8) {
            return None;
        }
        let samples = bytes[PREFIX_LEN..]
            .chunks_exact(SAMPLE_LEN)
            .map(|s| Lds03Sample::from_bytes(s[0], s[1], s[2]))
            .collect();
        Some(Self {
            ct: bytes[2],
            first_angle_word,
            last_angle_word,
            samples,
        })
    }

    /// The packet's bytes, checksum included (samples beyond 255 are left out).
    pub fn encode(&self) -> Vec<u8> {
        let samples = &self.samples[..self.samples.len().min(255)];
        let mut bytes = Vec::with_capacity(PREFIX_LEN + SAMPLE_LEN * samples.len());
        bytes.extend_from_slice(&HEADER);
        bytes.push(self.ct);
        bytes.push(samples.len() as u8);
        bytes.extend_from_slice(&self.first_angle_word.to_le_bytes());
        bytes.extend_from_slice(&self.last_angle_word.to_le_bytes());
        bytes.extend_from_slice(&[0, 0]);
        for sample in samples {
            bytes.extend_from_slice(&sample.to_bytes());
        }
        let cs = checksum(&bytes).unwrap_or(0);
        bytes[8..10].copy_from_slice(&cs.to_le_bytes());
        bytes
    }
}

/// How the decoder bins samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Lds03Options {
    /// Beams per scan.
    pub beams: usize,
}

impl Default for Lds03Options {
    fn default() -> Self {
        Self {
            beams: DEFAULT_BEAMS,
        }
    }
}

/// The LDS-03 streaming decoder.
#[derive(Clone, Debug)]
pub struct Lds03Decoder {
    options: Lds03Options,
    buf: Vec<u8>,
    stats: DecoderStats,
    /// The revolution in progress, from the last ring start (none before the first).
    bins: Option<BeamBins>,
    /// The angle step of the last packet that gave one, 1/64 degree (the driver reuses it).
    last_interval_q6: f64,
    /// The raw angle of the last sample, degrees.
    last_angle_deg: Option<f64>,
    /// How much of the turn the revolution in progress has covered, degrees.
    covered_deg: f64,
    last_scan_frequency_raw: Option<u8>,
}

impl Lds03Decoder {
    /// A decoder; `options.beams` of 0 is taken as 1.
    pub fn new(options: Lds03Options) -> Self {
        Self {
            options: Lds03Options {
                beams: options.beams.max(1),
            },
            buf: Vec::new(),
            stats: DecoderStats::default(),
            bins: None,
            last_interval_q6: 0.0,
            last_angle_deg: None,
            covered_deg: 0.0,
            last_scan_frequency_raw: None,
        }
    }

    /// The scan frequency of the last ring-start packet (CT >> 1; unit unconfirmed).
    pub fn last_scan_frequency_raw(&self) -> Option<u8> {
        self.last_scan_frequency_raw
    }

    /// Whether a header inside the `total`-byte packet at the front of `rest` opens a packet
    /// with its check bits and a good checksum; `None` while that needs bytes not yet
    /// received.
    fn good_packet_inside(rest: &[u8], total: usize) -> Option<bool> {
        for j in 1..total {
            if rest.get(j) != Some(&HEADER[0]) {
                continue;
            }
            match rest.get(j + 1) {
                None => return None,
                Some(&second) if second == HEADER[1] => {}
                Some(_) => continue,
            }
            let inner = rest.get(j..)?;
            let prefix = inner.get(..PREFIX_LEN)?;
            if prefix[4] & 1 == 0 || prefix[6] & 1 == 0 {
                continue;
            }
            let inner_total = PREFIX_LEN + usize::from(prefix[3]) * SAMPLE_LEN;
            if Lds03Packet::parse(inner.get(..inner_total)?).is_some() {
                return Some(true);
            }
        }
        Some(false)
    }

    /// The angle step of a packet in 1/64 degree, as the driver computes it.
    fn interval_q6(&mut self, packet: &Lds03Packet) -> f64 {
        let lsn = packet.samples.len();
        if lsn <= 1 {
            return 0.0;
        }
        let first = f64::from(packet.first_angle_q6());
        let last = f64::from(packet.last_angle_q6());
        let gaps = (lsn - 1) as f64;
        if last < first {
            if first > 270.0 * 64.0 && last < 90.0 * 64.0 {
                self.last_interval_q6 = (FULL_TURN_Q6 + last - first) / gaps;
            }
            // Otherwise the driver keeps the previous packet's step.
        } else {
            self.last_interval_q6 = (last - first) / gaps;
        }
        self.last_interval_q6
    }
}

impl Default for Lds03Decoder {
    fn default() -> Self {
        Self::new(Lds03Options::default())
    }
}

impl Framing for Lds03Decoder {
    type Packet = Lds03Packet;

    fn buffer(&mut self) -> &mut Vec<u8> {
        &mut self.buf
    }

    fn count_skipped(&mut self, count: usize) {
        self.stats.bytes_skipped += count as u64;
    }

    fn step(&mut self, pos: &mut usize) -> Step<Lds03Packet> {
        if let Some(step) = self.seek_header(pos, 2, |w| w == HEADER, |t| t == &HEADER[..1]) {
            return step;
        }
        let rest = &self.buf[*pos..];
        let Some(prefix) = rest.get(..PREFIX_LEN) else {
            return Step::NeedMore;
        };
        if prefix[4] & 1 == 0 || prefix[6] & 1 == 0 {
            // No check bits: not a packet (the driver restarts its search the same way).
            self.stats.rejected_packets += 1;
            self.skip(pos, 1);
            return Step::Skipped;
        }
        let total = PREFIX_LEN + usize::from(prefix[3]) * SAMPLE_LEN;
        let Some(bytes) = rest.get(..total) else {
            return Step::NeedMore;
        };
        let Some(packet) = Lds03Packet::parse(bytes) else {
            // Only the checksum can fail here.
            self.stats.bad_packets += 1;
            self.skip(pos, 1);
            return Step::Skipped;
        };
        match Self::good_packet_inside(rest, total) {
            None => return Step::NeedMore,
            Some(true) => {
                // A cut packet whose checksum matched by chance over the bytes that followed:
                // refuse it, or the packet inside would be lost with it.
                self.stats.rejected_packets += 1;
                self.skip(pos, 1);
                return Step::Skipped;
            }
            Some(false) => {}
        }
        *pos += total;
        self.stats.packets += 1;
        Step::Packet(packet)
    }
}

impl Revolutions for Lds03Decoder {
    fn on_packet(&mut self, packet: &Lds03Packet, scans: &mut Vec<LaserScan>) {
        if packet.ring_start() {
            self.last_scan_frequency_raw = Some(packet.scan_frequency_raw());
            let finished = self.bins.replace(BeamBins::new(self.options.beams));
            if let Some(bins) = finished {
                if self.covered_deg >= MIN_COVERAGE_DEG {
                    self.stats.revolutions += 1;
                    scans.push(bins.into_scan(RANGE_MIN_M, RANGE_MAX_M));
                } else {
                    self.stats.partial_revolutions += 1;
                }
            }
            self.covered_deg = 0.0;
        }
        // The packet's step (the driver's rule; 0 for a single sample), and the largest step
        // between samples that still counts as covered: twice the step of this packet or of
        // the last one (a larger step is a gap of lost packets).
        let previous_interval_q6 = self.last_interval_q6;
        let interval_q6 = self.interval_q6(packet);
        let max_step_deg = 2.0 * interval_q6.max(previous_interval_q6) / 64.0 + 1e-6;
        let first_q6 = f64::from(packet.first_angle_q6());
        for (i, sample) in packet.samples.iter().enumerate() {
            let angle_deg = wrap_deg((first_q6 + interval_q6 * i as f64) / 64.0);
            if let Some(last_deg) = self.last_angle_deg {
                let step_deg = wrap_deg(angle_deg - last_deg);
                if step_deg <= max_step_deg {
                    self.covered_deg += step_deg;
                }
            }
            self.last_angle_deg = Some(angle_deg);
            let Some(bins) = self.bins.as_mut() else {
                // Before the first ring start: part of a turn that is not whole.
                continue;
            };
            if sample.is_return() {
                bins.add(
                    wrap_deg(360.0 - angle_deg),
                    f32::from(sample.distance_mm) / 1000.0,
                );
            }
        }
    }
}

impl LidarDecoder for Lds03Decoder {
    fn push(&mut self, bytes: &[u8]) -> Vec<LaserScan> {
        self.revolutions(bytes)
    }

    fn stats(&self) -> DecoderStats {
        self.stats
    }
}

/// The angle word for an angle in 1/64 degree: shifted, with the check bit.
fn angle_word(angle_q6: u16) -> u16 {
    (angle_q6 << 1) | 1
}

/// Builds the packets of simulated revolutions (for the emulator): a ring-start packet with
/// the sample at raw angle 0, then packets of [`ENCODER_SAMPLES_PER_PACKET`] samples evenly
/// spaced clockwise.
#[derive(Clone, Debug)]
pub struct Lds03Encoder {
    /// Points per revolution (at least 1).
    samples_per_revolution: usize,
    /// The scan frequency written in the ring-start CT (7 bits; unit unconfirmed).
    pub scan_frequency_raw: u8,
}

impl Lds03Encoder {
    /// An encoder sending `samples_per_revolution` points per turn.
    pub fn new(samples_per_revolution: usize, scan_frequency_raw: u8) -> Self {
        Self {
            samples_per_revolution: samples_per_revolution.max(1),
            scan_frequency_raw: scan_frequency_raw & 0x7F,
        }
    }

    /// The packets of one revolution of `ranges_m` (any evenly spaced counter-clockwise grid
    /// from 0). A range that is not positive and finite, or beyond 16.383 m, is sent as
    /// distance 0 (no echo).
    pub fn encode_revolution(&self, ranges_m: &[f32]) -> Vec<Vec<u8>> {
        let samples = self.samples_per_revolution;
        let angle_q6 = |j: usize| (j as f64 * FULL_TURN_Q6 / samples as f64).round() as u16;
        let sample = |j: usize| {
            let raw_angle_deg = f64::from(angle_q6(j)) / 64.0;
            let range_m = range_at(ranges_m, wrap_deg(360.0 - raw_angle_deg));
            let distance_mm = range_to_mm(range_m, MAX_DISTANCE_MM);
            Lds03Sample {
                distance_mm,
                quality: if distance_mm == 0 {
                    0
                } else {
                    ENCODER_ECHO_QUALITY
                },
                exp: false,
            }
        };
        let packet = |ct: u8, range: std::ops::Range<usize>| Lds03Packet {
            ct,
            first_angle_word: angle_word(angle_q6(range.start)),
            last_angle_word: angle_word(angle_q6(range.end - 1)),
            samples: range.map(sample).collect(),
        };
        let mut packets = vec![packet(0x01 | (self.scan_frequency_raw << 1), 0..1).encode()];
        let mut start = 1;
        while start < samples {
            let end = (start + ENCODER_SAMPLES_PER_PACKET).min(samples);
            packets.push(packet(0x00, start..end).encode());
            start = end;
        }
        packets
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The checksum computed word by word from the driver's description, independently.
    fn xor_words(words: &[u16]) -> u16 {
        words.iter().fold(0, |cs, w| cs ^ w)
    }

    /// A packet written out byte by byte: CT 0, 4 samples from 10.0 to 13.0 degrees.
    /// Samples: 1000 mm q 200; 0 (no echo); 100 mm q 10 (near and dim: invalid); 16383 mm.
    fn golden_packet() -> Vec<u8> {
        // FSA: 10 deg = 640 q6 -> word 1281 = 0x0501; LSA: 13 deg = 832 -> 1665 = 0x0681.
        // Sample bytes b0 = (q & 63) << 2 | exp, b1 = (d & 63) << 2 | q >> 6, b2 = d >> 6:
        //   1000 mm, q 200: b0 = 8 << 2 = 0x20, b1 = (40 << 2) | 3 = 0xA3, b2 = 15 = 0x0F
        //   0 mm, q 0:      00 00 00
        //   100 mm, q 10:   b0 = 0x28, b1 = (36 << 2) | 0 = 0x90, b2 = 1
        //   16383 mm, q 64: b0 = 0x00, b1 = (63 << 2) | 1 = 0xFD, b2 = 0xFF
        let samples = [
            0x20, 0xA3, 0x0F, 0x00, 0x00, 0x00, 0x28, 0x90, 0x01, 0x00, 0xFD, 0xFF,
        ];
        let cs = xor_words(&[
            0x55AA, 0x0400, // CT 0 | LSN 4 << 8
            0x0501, 0x0681, 0x0020, 0x0FA3, 0x0000, 0x0000, 0x0028, 0x0190, 0x0000, 0xFFFD,
        ]);
        let mut bytes = vec![0xAA, 0x55, 0x00, 0x04, 0x01, 0x05, 0x81, 0x06];
        bytes.extend_from_slice(&cs.to_le_bytes());
        bytes.extend_from_slice(&samples);
        bytes
    }

    /// A ring-start packet with one empty sample at `angle_q6`.
    fn ring_start(angle_q6: u16) -> Vec<u8> {
        let word = (angle_q6 << 1) | 1;
        let cs = xor_words(&[0x55AA, 0x0100 | 0x79, word, word, 0, 0]);
        let mut bytes = vec![0xAA, 0x55, 0x79, 0x01];
        bytes.extend_from_slice(&word.to_le_bytes());
        bytes.extend_from_slice(&word.to_le_bytes());
        bytes.extend_from_slice(&cs.to_le_bytes());
        bytes.extend_from_slice(&[0, 0, 0]);
        bytes
    }

    /// A packet of `count` empty samples one `step_deg` apart from `first_deg`, by hand.
    fn filler(first_deg: u16, count: u8, step_deg: u16) -> Vec<u8> {
        let first = ((first_deg * 64) << 1) | 1;
        let last = (((first_deg + step_deg * (u16::from(count) - 1)) * 64) << 1) | 1;
        let cs = xor_words(&[0x55AA, u16::from(count) << 8, first, last]);
        let mut bytes = vec![0xAA, 0x55, 0x00, count];
        bytes.extend_from_slice(&first.to_le_bytes());
        bytes.extend_from_slice(&last.to_le_bytes());
        bytes.extend_from_slice(&cs.to_le_bytes());
        bytes.extend(std::iter::repeat_n(0u8, 3 * usize::from(count)));
        bytes
    }

    /// Empty packets of one-degree samples from `from_deg` through `to_deg`.
    fn fillers(from_deg: u16, to_deg: u16) -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut first = from_deg;
        while first <= to_deg {
            let count = (to_deg - first + 1).min(40);
            bytes.extend(filler(first, count as u8, 1));
            first += count;
        }
        bytes
    }

    #[test]
    fn golden_packet_fields() {
        let bytes = golden_packet();
        assert_eq!(
            checksum(&bytes),
            Some(u16::from_le_bytes([bytes[8], bytes[9]]))
        );
        let packet = Lds03Packet::parse(&bytes).expect("a good checksum");
        assert!(!packet.ring_start());
        assert_eq!(packet.first_angle_q6(), 640);
        assert_eq!(packet.last_angle_q6(), 832);
        let distances: Vec<u16> = packet.samples.iter().map(|s| s.distance_mm).collect();
        assert_eq!(distances, [1000, 0, 100, 16383]);
        assert_eq!(packet.samples[0].quality, 200);
        assert_eq!(packet.samples[2].quality, 10);
        assert_eq!(packet.samples[3].quality, 64);
        let returns: Vec<bool> = packet.samples.iter().map(Lds03Sample::is_return).collect();
        assert_eq!(returns, [true, false, false, true]);
        assert_eq!(packet.encode(), bytes);
        let mut bad = bytes.clone();
        bad[12] ^= 0x04;
        assert_eq!(Lds03Packet::parse(&bad), None);
    }

    #[test]
    fn golden_packet_lands_at_360_minus_angle() {
        let mut stream = ring_start(0);
        stream.extend(fillers(1, 9));
        stream.extend(golden_packet());
        stream.extend(fillers(14, 359));
        stream.extend(ring_start(0));
        let mut decoder = Lds03Decoder::default();
        let scans = decoder.push(&stream);
        assert_eq!(scans.len(), 1);
        let ranges = &scans[0].ranges_m;
        assert_eq!(ranges.len(), 360);
        // Raw 10, 11, 12, 13 degrees clockwise: 350, 349, 348, 347 counter-clockwise.
        assert_eq!(ranges[350], 1.0);
        assert!(ranges[349].is_nan() && ranges[348].is_nan());
        assert_eq!(ranges[347], 16.383);
        assert_eq!(ranges.iter().filter(|r| r.is_finite()).count(), 2);
        assert_eq!((scans[0].range_min_m, scans[0].range_max_m), (0.10, 100.0));
        assert_eq!(decoder.last_scan_frequency_raw(), Some(0x3C));
        let stats = decoder.stats();
        assert_eq!(stats.packets, 13);
        assert_eq!((stats.revolutions, stats.partial_revolutions), (1, 0));
    }

    #[test]
    fn packets_across_360_and_reused_intervals() {
        // FSA 350 degrees, LSA 10 degrees, 3 samples: the wrap rule gives 10 degrees a step.
        let packet = Lds03Packet {
            ct: 0,
            first_angle_word: angle_word(350 * 64),
            last_angle_word: angle_word(10 * 64),
            samples: vec![
                Lds03Sample {
                    distance_mm: 500,
                    quality: 100,
                    exp: false
                };
                3
            ],
        };
        // A turn: the ring start at 0, empty samples 1..349, the packet across 360.
        let mut stream = ring_start(0);
        stream.extend(fillers(1, 349));
        stream.extend(packet.encode());
        // LSA < FSA without the wrap: the previous step (10 degrees) is reused.
        let odd = Lds03Packet {
            first_angle_word: angle_word(100 * 64),
            last_angle_word: angle_word(50 * 64),
            samples: vec![
                Lds03Sample {
                    distance_mm: 700,
                    quality: 100,
                    exp: false
                };
                2
            ],
            ..packet.clone()
        };
        stream.extend(odd.encode());
        stream.extend(ring_start(0));
        let scans = Lds03Decoder::default().push(&stream);
        assert_eq!(scans.len(), 1);
        let ranges = &scans[0].ranges_m;
        // Raw 350, 0, 10 -> 10, 0, 350 counter-clockwise.
        for beam in [10, 0, 350] {
            assert_eq!(ranges[beam], 0.5, "beam {beam}");
        }
        // Raw 100, 110 -> 260, 250.
        assert_eq!(ranges[260], 0.7);
        assert_eq!(ranges[250], 0.7);
    }

    #[test]
    fn a_turn_with_a_wide_gap_is_not_emitted() {
        // Samples 1..359 but for 100..159 (60 degrees lost): dropped at the next ring start.
        let mut stream = ring_start(0);
        stream.extend(fillers(1, 99));
        stream.extend(fillers(160, 359));
        stream.extend(ring_start(0));
        // Before the first ring start nothing is binned; a turn after it comes out.
        stream.extend(fillers(1, 359));
        stream.extend(ring_start(0));
        let mut decoder = Lds03Decoder::default();
        assert_eq!(decoder.push(&stream).len(), 1);
        let stats = decoder.stats();
        assert_eq!((stats.revolutions, stats.partial_revolutions), (1, 1));
    }

    #[test]
    fn missing_check_bits_and_bad_checksums_are_counted() {
        let mut no_check_bit = golden_packet();
        no_check_bit[4] &= !1;
        let mut bad_checksum = golden_packet();
        bad_checksum[9] ^= 0x80;
        let mut stream = no_check_bit;
        stream.extend(bad_checksum);
        stream.extend(golden_packet());
        let mut decoder = Lds03Decoder::default();
        let mut scans = Vec::new();
        for chunk in stream.chunks(5) {
            scans.extend(decoder.push(chunk));
        }
        assert!(scans.is_empty());
        let stats = decoder.stats();
        assert_eq!(stats.rejected_packets, 1);
        assert_eq!(stats.bad_packets, 1);
        assert_eq!(stats.packets, 1);
        assert_eq!(stats.bytes_skipped, 2 * 22);
    }

    #[test]
    fn encoder_round_trips() {
        let ranges: Vec<f32> = (0..360).map(|i| 0.2 + i as f32 * 0.01).collect();
        let encoder = Lds03Encoder::new(360, 60);
        let mut stream = Vec::new();
        for _ in 0..2 {
            stream.extend(encoder.encode_revolution(&ranges).concat());
        }
        let mut decoder = Lds03Decoder::default();
        let scans = decoder.push(&stream);
        assert_eq!(
            scans.len(),
            1,
            "the second revolution waits for the next ring start"
        );
        for (beam, (&got, &want)) in scans[0].ranges_m.iter().zip(&ranges).enumerate() {
            assert!((got - want).abs() < 6e-4, "beam {beam}: {got} vs {want}");
        }
        assert_eq!(decoder.last_scan_frequency_raw(), Some(60));
        // 1 ring-start packet and 9 of up to 40 samples per revolution.
        assert_eq!(decoder.stats().packets, 20);
    }
}
