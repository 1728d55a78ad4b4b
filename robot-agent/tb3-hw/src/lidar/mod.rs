//! Streaming decoders (bytes in, whole revolutions out) and encoders (a revolution in, packet
//! bytes out, for the emulator) for the three TurtleBot3 LiDARs.
//!
//! Every scan is a [`proto::LaserScan`] laid out the ROS way: counter-clockwise seen from above,
//! `angle_min` 0, beams evenly spaced over the whole turn, and no beam dropped. What a beam
//! without a return holds follows each vendor driver:
//! - LDS-01: 0.0, as `hls_lfcd_lds_driver` publishes the sensor's range 0 (and a packet that
//!   never arrived also leaves its six beams at 0.0, as in that driver);
//! - LDS-02 and LDS-03: NaN for a bin no return fell into (ld08_driver fills its scan with NaN
//!   the same way; the coin_d4 driver publishes NaN for its invalid points).
//!
//! The planner drops zero and non-finite returns, so both mean "no return".
//!
//! Each decoder resyncs after noise or cut packets and counts what it saw in
//! [`DecoderStats`]. Checksums are enforced where the algorithm is confirmed in the vendor
//! driver: the LDS-02 CRC-8 and the LDS-03 XOR; the LDS-01 checksum is not checked by its
//! driver and its algorithm is unconfirmed, so the LDS-01 decoder frames packets by their
//! headers instead (see [`lds01`]). A revolution is emitted only when its packets cover at
//! least [`MIN_COVERAGE_DEG`] of the turn; a packet that never arrived leaves its beams as
//! "no return" (0.0 or NaN as above).

pub mod lds01;
pub mod lds02;
pub mod lds03;

use crate::framing::Framing;
use proto::LaserScan;
use std::f64::consts::TAU;

/// What a decoder has seen, cumulative since it was made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct DecoderStats {
    /// Packets accepted.
    pub packets: u64,
    /// Candidate packets whose checksum or CRC did not match (LDS-02, LDS-03).
    pub bad_packets: u64,
    /// Candidate packets refused for their structure rather than a checksum: an LDS-01
    /// packet with another header inside it and none right after it, an LDS-02 packet with
    /// impossible angles, an LDS-03 packet without its angle check bits, and an LDS-02 or
    /// LDS-03 packet whose bytes hold the start of another good packet (it was cut short).
    pub rejected_packets: u64,
    /// Bytes that ended up in no accepted packet (noise, and rejected packets, which are
    /// rescanned one byte on).
    pub bytes_skipped: u64,
    /// Revolutions emitted.
    pub revolutions: u64,
    /// Revolutions dropped for covering less than [`MIN_COVERAGE_DEG`] of the turn: the turn
    /// in progress when the decoder started, and turns split or thinned by lost packets.
    pub partial_revolutions: u64,
}

/// A revolution is emitted only if its packets cover at least this much of the turn (90%).
/// Less would put a wide arc of "no return" into the scan that the sensor never looked at:
/// the partial turn under way when decoding starts, or a turn cut short by a packet whose
/// angle (forged by noise that passed a checksum by chance) looked like a new revolution.
pub const MIN_COVERAGE_DEG: f64 = 324.0;

/// A LiDAR decoder, whatever the model.
pub trait LidarDecoder: std::fmt::Debug + Send {
    /// Feeds bytes from the serial port; returns every revolution they complete, in order.
    fn push(&mut self, bytes: &[u8]) -> Vec<LaserScan>;
    /// The counters so far.
    fn stats(&self) -> DecoderStats;
    /// The turn rate the sensor itself reported in its newest packet, Hz, for the models
    /// whose packets carry one (LDS-01: rpm x 10; LDS-02: degrees per second). `None` before
    /// a packet, and for the LDS-03 (its scan frequency field's unit is unconfirmed).
    fn reported_hz(&self) -> Option<f64> {
        None
    }
}

/// A LiDAR decoder's framing ([`Framing`]) and what each packet does to its revolution:
/// [`LidarDecoder::push`] is [`Revolutions::revolutions`] for every model.
pub(crate) trait Revolutions: Framing {
    /// Takes one framed packet; a revolution it completes goes into `scans`.
    fn on_packet(&mut self, packet: &Self::Packet, scans: &mut Vec<LaserScan>);

    /// Feeds `bytes` and returns the revolutions they complete, in order.
    fn revolutions(&mut self, bytes: &[u8]) -> Vec<LaserScan> {
        let mut scans = Vec::new();
        for packet in self.frames(bytes) {
            self.on_packet(&packet, &mut scans);
        }
        scans
    }
}

/// The three LiDARs a TurtleBot3 ships with: the project's one enum, from `proto`, so that the
/// agent, the emulator and the simulator's worlds name a model the same way.
pub use proto::lidar::{LidarModel, UnknownLidarModel};

/// What the serial side of a [`LidarModel`] is: its baud rate, its start and stop commands
/// and its decoder. A trait because the enum is `proto`'s and the decoders are this crate's.
pub trait SerialLidar {
    /// The serial baud rate.
    fn baud_rate(self) -> u32;
    /// The bytes that start the sensor (empty: the LDS-02 streams from power-on).
    fn start_command(self) -> &'static [u8];
    /// The bytes that stop the sensor (empty: the LDS-02 takes no commands).
    fn stop_command(self) -> &'static [u8];
    /// A decoder with the model's defaults.
    fn decoder(self) -> Box<dyn LidarDecoder>;
}

impl SerialLidar for LidarModel {
    fn baud_rate(self) -> u32 {
        match self {
            Self::Lds01 => lds01::BAUD_RATE,
            Self::Lds02 => lds02::BAUD_RATE,
            Self::Lds03 => lds03::BAUD_RATE,
        }
    }

    fn start_command(self) -> &'static [u8] {
        match self {
            Self::Lds01 => lds01::START_COMMAND,
            Self::Lds02 => &[],
            Self::Lds03 => &lds03::START_COMMAND,
        }
    }

    fn stop_command(self) -> &'static [u8] {
        match self {
            Self::Lds01 => lds01::STOP_COMMAND,
            Self::Lds02 => &[],
            Self::Lds03 => &lds03::STOP_COMMAND,
        }
    }

    fn decoder(self) -> Box<dyn LidarDecoder> {
        match self {
            Self::Lds01 => Box::new(lds01::Lds01Decoder::new()),
            Self::Lds02 => Box::new(lds02::Lds02Decoder::new(lds02::Lds02Options::default())),
            Self::Lds03 => Box::new(lds03::Lds03Decoder::new(lds03::Lds03Options::default())),
        }
    }
}

/// The beam nearest a counter-clockwise angle on a grid of `beams` beams from 0.
pub(crate) fn nearest_beam(angle_ccw_deg: f64, beams: usize) -> usize {
    if beams == 0 || !angle_ccw_deg.is_finite() {
        return 0;
    }
    let per_beam_deg = 360.0 / beams as f64;
    // rem_euclid keeps it in [0, beams) for any finite angle; `as` saturates.
    ((angle_ccw_deg / per_beam_deg).round() as i64).rem_euclid(beams as i64) as usize
}

/// The range an input revolution gives at a counter-clockwise angle (encoders take a
/// revolution on any evenly spaced grid from 0).
pub(crate) fn range_at(ranges_m: &[f32], angle_ccw_deg: f64) -> f32 {
    ranges_m
        .get(nearest_beam(angle_ccw_deg, ranges_m.len()))
        .copied()
        .unwrap_or(f32::NAN)
}

/// Wraps degrees into [0, 360).
pub(crate) fn wrap_deg(angle_deg: f64) -> f64 {
    let wrapped = angle_deg.rem_euclid(360.0);
    // rem_euclid can round up to exactly 360.0 for tiny negative inputs.
    if wrapped >= 360.0 {
        0.0
    } else {
        wrapped
    }
}

/// A revolution being binned: `beams` bins counter-clockwise from 0, NaN until a return falls
/// in, the nearest return when several do.
#[derive(Clone, Debug)]
pub(crate) struct BeamBins {
    ranges_m: Vec<f32>,
}

impl BeamBins {
    pub(crate) fn new(beams: usize) -> Self {
        Self {
            ranges_m: vec![f32::NAN; beams],
        }
    }

    /// Puts a return in its nearest bin, keeping the nearer of two.
    pub(crate) fn add(&mut self, angle_ccw_deg: f64, range_m: f32) {
        if !range_m.is_finite() || range_m <= 0.0 {
            return;
        }
        let beam = nearest_beam(angle_ccw_deg, self.ranges_m.len());
        if let Some(slot) = self.ranges_m.get_mut(beam) {
            if slot.is_nan() || range_m < *slot {
                *slot = range_m;
            }
        }
    }

    pub(crate) fn into_scan(self, range_min_m: f32, range_max_m: f32) -> LaserScan {
        scan_from(self.ranges_m, range_min_m, range_max_m)
    }
}

/// A full-turn scan from its ranges.
pub(crate) fn scan_from(ranges_m: Vec<f32>, range_min_m: f32, range_max_m: f32) -> LaserScan {
    let beams = ranges_m.len().max(1);
    LaserScan {
        angle_min_rad: 0.0,
        angle_increment_rad: TAU / beams as f64,
        range_min_m,
        range_max_m,
        ranges_m,
    }
}

/// Millimetres for a range, or 0 (no echo) for a range that is not a positive finite number
/// or does not fit `max_mm`.
pub(crate) fn range_to_mm(range_m: f32, max_mm: u16) -> u16 {
    if !range_m.is_finite() || range_m <= 0.0 {
        return 0;
    }
    let mm = (f64::from(range_m) * 1000.0).round();
    if mm > f64::from(max_mm) {
        0
    } else {
        mm as u16
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_beam_rounds_and_wraps() {
        assert_eq!(nearest_beam(0.0, 360), 0);
        assert_eq!(nearest_beam(0.49, 360), 0);
        assert_eq!(nearest_beam(0.51, 360), 1);
        assert_eq!(nearest_beam(359.6, 360), 0);
        assert_eq!(nearest_beam(-1.0, 360), 359);
        assert_eq!(nearest_beam(720.0 + 90.0, 4), 1);
        assert_eq!(nearest_beam(f64::NAN, 360), 0);
        assert_eq!(nearest_beam(1e300, 360), nearest_beam(1e300, 360));
        assert_eq!(nearest_beam(10.0, 0), 0);
    }

    #[test]
    fn bins_keep_the_nearest_return() {
        let mut bins = BeamBins::new(4);
        bins.add(0.0, 2.0);
        bins.add(10.0, 1.0);
        bins.add(-10.0, 3.0);
        bins.add(90.0, f32::NAN);
        bins.add(180.0, 0.0);
        bins.add(270.0, 0.5);
        let scan = bins.into_scan(0.1, 10.0);
        assert_eq!(scan.ranges_m[0], 1.0);
        assert!(scan.ranges_m[1].is_nan() && scan.ranges_m[2].is_nan());
        assert_eq!(scan.ranges_m[3], 0.5);
        assert!((scan.angle_increment_rad - TAU / 4.0).abs() < 1e-15);
        assert_eq!(scan.angle_min_rad, 0.0);
    }

    #[test]
    fn model_names_parse() {
        assert_eq!("lds01".parse::<LidarModel>(), Ok(LidarModel::Lds01));
        assert_eq!("LDS-02".parse::<LidarModel>(), Ok(LidarModel::Lds02));
        assert_eq!("lds03".parse::<LidarModel>(), Ok(LidarModel::Lds03));
        assert!("ld19".parse::<LidarModel>().is_err());
        for model in LidarModel::ALL {
            assert_eq!(model.name().parse::<LidarModel>(), Ok(model));
            assert_eq!(model.decoder().stats(), DecoderStats::default());
        }
        assert_eq!(LidarModel::Lds01.start_command(), b"b");
        assert_eq!(LidarModel::Lds03.stop_command(), [0xAA, 0x55, 0xF5, 0x0A]);
        assert_eq!(LidarModel::Lds02.baud_rate(), 115_200);
    }

    #[test]
    fn decoders_publish_the_window_the_model_says_its_driver_publishes() {
        for (model, window) in [
            (LidarModel::Lds01, (lds01::RANGE_MIN_M, lds01::RANGE_MAX_M)),
            (LidarModel::Lds02, (lds02::RANGE_MIN_M, lds02::RANGE_MAX_M)),
            (LidarModel::Lds03, (lds03::RANGE_MIN_M, lds03::RANGE_MAX_M)),
        ] {
            let (min_m, max_m) = model.published_range_m();
            assert_eq!(window, (min_m as f32, max_m as f32), "{model}");
        }
    }

    #[test]
    fn ranges_to_millimetres() {
        assert_eq!(range_to_mm(1.2344, 65_535), 1234);
        assert_eq!(range_to_mm(1.2346, 65_535), 1235);
        assert_eq!(range_to_mm(f32::NAN, 65_535), 0);
        assert_eq!(range_to_mm(-1.0, 65_535), 0);
        assert_eq!(range_to_mm(f32::INFINITY, 65_535), 0);
        assert_eq!(range_to_mm(70.0, 65_535), 0);
        assert_eq!(range_to_mm(16.383, 16_383), 16_383);
        assert_eq!(range_to_mm(16.384, 16_383), 0);
    }
}
