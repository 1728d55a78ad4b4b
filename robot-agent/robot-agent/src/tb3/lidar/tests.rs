use super::*;
use std::collections::VecDeque;
use tb3_hw::lidar::{lds01, lds02};

#[derive(Debug, Default)]
struct Wire {
    to_host: VecDeque<Vec<u8>>,
    from_host: Vec<u8>,
}

impl Read for Wire {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let Some(chunk) = self.to_host.pop_front() else {
            return Err(ErrorKind::TimedOut.into());
        };
        let n = chunk.len().min(buf.len());
        buf[..n].copy_from_slice(&chunk[..n]);
        if n < chunk.len() {
            self.to_host.push_front(chunk[n..].to_vec());
        }
        Ok(n)
    }
}

impl Write for Wire {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.from_host.extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn an_lds01_is_started_decoded_turned_and_stopped() {
    let ranges: Vec<f32> = (0..360).map(|i| 1.0 + i as f32 * 0.001).collect();
    let mut wire = Wire::default();
    // A revolution and a half of noise-free packets, then the next revolution's start
    // (the decoder emits a revolution when the next one begins).
    for _ in 0..3 {
        for p in lds01::encode_revolution(&ranges, 3000) {
            wire.to_host.push_back(p.to_vec());
        }
    }
    let turned = LidarMount {
        robot_from_sensor: proto::Pose2::new(
            proto::burger::ROBOT_FROM_SENSOR.x_m,
            0.0,
            std::f64::consts::FRAC_PI_2,
        ),
    };
    let mut s = LidarStream::start(wire, LidarModel::Lds01, turned).expect("starts");
    let mut scans = Vec::new();
    for _ in 0..400 {
        if let Some(scan) = s.pump().expect("reads") {
            scans.push(scan);
        }
    }
    assert!(!scans.is_empty(), "{:?}", s.stats());
    let scan = &scans[0];
    assert_eq!(scan.ranges_m.len(), 360);
    assert!((scan.angle_min_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    for (i, r) in scan.ranges_m.iter().enumerate() {
        assert!(
            (r - ranges[i]).abs() < 2e-3,
            "beam {i}: {r} vs {}",
            ranges[i]
        );
    }
    s.stop().expect("stops");
    assert_eq!(s.port.from_host, b"be");
    assert_eq!((scan.range_min_m, scan.range_max_m), (0.12, 3.5));
}

#[test]
fn an_lds02_stream_carries_the_rated_window_not_the_drivers() {
    // Ranges from 0.10 m to about 2 m: the first few lie in the LDS-02's 0.16 m blind zone.
    let ranges: Vec<f32> = (0..360).map(|i| 0.10 + i as f32 * 0.005).collect();
    let mut encoder = lds02::Lds02Encoder::new(lds02::Lds02Options::default(), 1800, 360);
    let mut wire = Wire::default();
    for _ in 0..3 {
        for p in encoder.encode_revolution(&ranges) {
            wire.to_host.push_back(p.to_vec());
        }
    }
    let mut s = LidarStream::start(wire, LidarModel::Lds02, LidarMount::default()).expect("starts");
    let scan = (0..400)
        .find_map(|_| s.pump().expect("reads"))
        .unwrap_or_else(|| panic!("no revolution: {:?}", s.stats()));
    assert_eq!((scan.range_min_m, scan.range_max_m), (0.16, 8.0));
    let returns: Vec<f32> = scan
        .ranges_m
        .iter()
        .copied()
        .filter(|r| !r.is_nan())
        .collect();
    assert!(returns.len() > 300, "{}", returns.len());
    assert!(
        returns.iter().all(|&r| (0.16..=8.0).contains(&r)),
        "{returns:?}"
    );
    assert!(
        scan.ranges_m.iter().any(|r| r.is_nan()),
        "the blind-zone returns are no returns"
    );
    assert!(s.port.from_host.is_empty(), "the LDS-02 takes no commands");
}

/// A revolution is refused when more than a fifth of the packets since the last one were
/// refused, or when the sensor reports a turn slower than 2 Hz or faster than 15 Hz.
#[test]
fn a_revolution_of_refused_packets_or_a_wrong_rate_is_not_trusted() {
    let at = |packets, bad, rejected| DecoderStats {
        packets,
        bad_packets: bad,
        rejected_packets: rejected,
        ..DecoderStats::default()
    };
    let before = at(60, 1, 0);
    // 60 good packets at 5 Hz, 2 refused: trusted.
    assert_eq!(
        revolution_fault(Some(&before), &at(120, 2, 1), Some(5.0)),
        None
    );
    // 40 good, 20 refused: a third.
    let f = revolution_fault(Some(&before), &at(100, 11, 10), Some(5.0)).expect("refused");
    assert!(f.contains("20 of 60"), "{f}");
    // The sensor says it turns at 1.4 Hz, or at 20 Hz.
    let f = revolution_fault(Some(&before), &at(120, 1, 0), Some(1.4)).expect("slow");
    assert!(f.contains("1.4 Hz"), "{f}");
    assert!(revolution_fault(Some(&before), &at(120, 1, 0), Some(20.0)).is_some());
    // The first revolution: its packets only; a sensor that reports no rate: packets only.
    assert_eq!(revolution_fault(None, &at(60, 0, 0), Some(5.0)), None);
    assert!(revolution_fault(None, &at(30, 30, 0), None).is_some());
    assert_eq!(revolution_fault(Some(&before), &at(120, 1, 0), None), None);
}
