//! The LiDAR's serial stream: the model's start command, bytes into its decoder, whole
//! revolutions out as the agent's scans (counter-clockwise from the Burger's `base_scan`), and
//! the stop command at the end.
//!
//! The decoders write the range window the vendor's ROS driver publishes (the LDS-02's is 0.0
//! to 100.0); the scans this stream gives carry the model's rated window instead
//! ([`LidarModel::with_rated_window`]), so that the planner knows how near the sensor is blind
//! (0.16 m on the LDS-02), and returns outside it are no returns.

use crate::base::LidarMount;
use proto::LaserScan;
use std::io::{ErrorKind, Read, Write};
use tb3_hw::lidar::{DecoderStats, LidarDecoder, LidarModel, SerialLidar};

/// Slowest and fastest turn a TurtleBot3 LiDAR is trusted at, as it reports it, Hz: the
/// LDS-01 turns at 5, the LDS-02 at 5 or above, the LDS-03 at about 10. Slower, the beams of
/// one scan are taken too far apart for one pose (a motor failing); faster, the decoder is
/// splitting turns.
pub const REVOLUTION_HZ: (f64, f64) = (2.0, 15.0);

/// Packets refused (checksum or structure) past this share of those seen since the last
/// revolution make it untrusted: a cable or a port failing, whose revolutions are partly
/// noise that passed.
pub const MAX_REFUSED_SHARE: f64 = 0.2;

/// Why a revolution should not be trusted, from the decoder's counts `before` it (at the
/// previous revolution; `None` for the first) and `after` it, and the turn rate the sensor
/// itself reported, Hz (the packets' own speed field, not the arrival times, which a loaded
/// host would stretch): `None` when it should.
pub fn revolution_fault(
    before: Option<&DecoderStats>,
    after: &DecoderStats,
    reported_hz: Option<f64>,
) -> Option<String> {
    let zero = DecoderStats::default();
    let b = before.unwrap_or(&zero);
    let good = after.packets.saturating_sub(b.packets);
    let refused = (after.bad_packets + after.rejected_packets)
        .saturating_sub(b.bad_packets + b.rejected_packets);
    let seen = good + refused;
    if seen > 0 && refused as f64 > MAX_REFUSED_SHARE * seen as f64 {
        return Some(format!(
            "{refused} of {seen} LiDAR packets refused since the last revolution (checksum or framing)"
        ));
    }
    let (lo, hi) = REVOLUTION_HZ;
    match reported_hz {
        Some(hz) if !(lo..=hi).contains(&hz) => Some(format!(
            "the LiDAR reports turning at {hz:.1} Hz, outside {lo}-{hi} Hz"
        )),
        _ => None,
    }
}

/// One LiDAR on one port.
#[derive(Debug)]
pub struct LidarStream<P> {
    port: P,
    model: LidarModel,
    decoder: Box<dyn LidarDecoder>,
    mount: LidarMount,
}

impl<P: Read + Write> LidarStream<P> {
    /// Starts the sensor (LDS-01 `b`, LDS-03 its start frame; the LDS-02 streams from power-on)
    /// and decodes what it sends from then on.
    pub fn start(mut port: P, model: LidarModel, mount: LidarMount) -> std::io::Result<Self> {
        let start = model.start_command();
        if !start.is_empty() {
            port.write_all(start)?;
            port.flush()?;
        }
        Ok(Self {
            port,
            model,
            decoder: model.decoder(),
            mount,
        })
    }

    /// Reads what the port has (waiting at most its read timeout) and returns the newest
    /// revolution it completed, if any, with the model's rated window. Older revolutions
    /// completed by the same read are dropped: the planner works on the newest scan only.
    pub fn pump(&mut self) -> std::io::Result<Option<LaserScan>> {
        let mut buf = [0u8; 1024];
        let n = match self.port.read(&mut buf) {
            Ok(n) => n,
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                ) =>
            {
                return Ok(None)
            }
            Err(e) => return Err(e),
        };
        Ok(self
            .decoder
            .push(&buf[..n])
            .pop()
            .map(|scan| self.mount.reexpress(self.model.with_rated_window(scan))))
    }

    /// Stops the sensor's motor (LDS-01, LDS-03).
    pub fn stop(&mut self) -> std::io::Result<()> {
        let stop = self.model.stop_command();
        if !stop.is_empty() {
            self.port.write_all(stop)?;
            self.port.flush()?;
        }
        Ok(())
    }

    /// The turn rate the sensor reported in its newest packet, Hz, if its packets carry one.
    pub fn reported_hz(&self) -> Option<f64> {
        self.decoder.reported_hz()
    }

    pub fn stats(&self) -> DecoderStats {
        self.decoder.stats()
    }
}

#[cfg(test)]
mod tests;
