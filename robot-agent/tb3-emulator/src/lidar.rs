//! The LiDAR thread: watches the master side for start and stop commands, and while running
//! writes one revolution every `1 / rate_hz` seconds, encoded as the model sends it and spread
//! over the revolution in chunks of whole packets (a real sensor never sends a turn at once).

use crate::noise::NoiseRng;
use crate::{write_or_drop, Shared};
use serialport::{SerialPort, TTYPort};
use std::collections::VecDeque;
use std::io::{ErrorKind, Read};
use std::time::{Duration, Instant};
use tb3_hw::lidar::lds02::{Lds02Encoder, Lds02Options, POINTS_PER_SECOND};
use tb3_hw::lidar::lds03::Lds03Encoder;
use tb3_hw::lidar::{lds01, LidarModel, SerialLidar};

/// Chunks each revolution is written in.
const CHUNKS_PER_REVOLUTION: usize = 8;
/// LDS-03 samples per revolution (one per degree, as the decoder's default grid).
const LDS03_SAMPLES: usize = 360;
/// Salt for the noise generator of this stream.
const NOISE_SALT: u64 = 0x0001_D500;
/// The longest start or stop command (LDS-03: 4 bytes).
const COMMAND_WINDOW: usize = 8;

/// The model's encoder, set up for the revolution rate.
#[derive(Debug)]
enum Encoder {
    Lds01 { speed_rpm_x10: u16 },
    Lds02(Lds02Encoder),
    Lds03(Lds03Encoder),
}

impl Encoder {
    fn new(model: LidarModel, rate_hz: f64) -> Self {
        match model {
            LidarModel::Lds01 => Self::Lds01 {
                speed_rpm_x10: (rate_hz * 600.0).round().clamp(0.0, f64::from(u16::MAX)) as u16,
            },
            LidarModel::Lds02 => {
                // A real LD08 measures 2300 points a second, whatever it turns at.
                let samples = (POINTS_PER_SECOND / rate_hz).round().max(12.0) as usize;
                let speed_dps = (rate_hz * 360.0).round().clamp(1.0, f64::from(u16::MAX)) as u16;
                Self::Lds02(Lds02Encoder::new(
                    Lds02Options::default(),
                    speed_dps,
                    samples,
                ))
            }
            LidarModel::Lds03 => {
                // CT's scan frequency, in 0.1 Hz as the driver's 10..200 check suggests (the
                // unit is unconfirmed); 7 bits.
                let frequency_raw = (rate_hz * 10.0).round().clamp(0.0, 127.0) as u8;
                Self::Lds03(Lds03Encoder::new(LDS03_SAMPLES, frequency_raw))
            }
        }
    }

    fn encode(&mut self, ranges_m: &[f32]) -> Vec<Vec<u8>> {
        match self {
            Self::Lds01 { speed_rpm_x10 } => lds01::encode_revolution(ranges_m, *speed_rpm_x10)
                .into_iter()
                .map(|packet| packet.to_vec())
                .collect(),
            Self::Lds02(encoder) => encoder
                .encode_revolution(ranges_m)
                .into_iter()
                .map(|packet| packet.to_vec())
                .collect(),
            Self::Lds03(encoder) => encoder.encode_revolution(ranges_m),
        }
    }
}

/// The LiDAR stream's state, moved into its thread.
#[derive(Debug)]
pub(crate) struct LidarStream {
    model: LidarModel,
    period: Duration,
    encoder: Encoder,
    rng: NoiseRng,
    /// LiDAR packets sent so far (for the corruption fault's count).
    packets_sent: u64,
}

impl LidarStream {
    pub(crate) fn new(model: LidarModel, rate_hz: f64, seed: u64) -> Self {
        Self {
            model,
            period: Duration::from_secs_f64(1.0 / rate_hz),
            encoder: Encoder::new(model, rate_hz),
            rng: NoiseRng::new(seed, NOISE_SALT),
            packets_sent: 0,
        }
    }

    /// One revolution of the current scan, as chunks of bytes with the faults applied.
    fn revolution(&mut self, shared: &Shared) -> Vec<Vec<u8>> {
        let ranges_m = shared.core().scan_from_zero();
        let mut packets = self.encoder.encode(&ranges_m);
        let corrupt_every = u64::from(shared.faults.lidar_corrupt_every());
        for packet in &mut packets {
            self.packets_sent += 1;
            if corrupt_every > 0 && self.packets_sent % corrupt_every == 0 {
                let middle = packet.len() / 2;
                if let Some(byte) = packet.get_mut(middle) {
                    *byte ^= 0xFF;
                }
            }
        }
        let chunks = CHUNKS_PER_REVOLUTION.min(packets.len()).max(1);
        let noise = shared.faults.lidar_noise_bytes() as usize;
        let noise_chunk = self.rng.below(chunks);
        let total = packets.len();
        let mut packets = packets.into_iter();
        (0..chunks)
            .map(|j| {
                // Chunk j holds packets [j * total / chunks, (j + 1) * total / chunks).
                let count = (j + 1) * total / chunks - j * total / chunks;
                let mut chunk = Vec::new();
                if noise > 0 && j == noise_chunk {
                    chunk.extend(self.rng.bytes(noise));
                }
                for packet in packets.by_ref().take(count) {
                    chunk.extend_from_slice(&packet);
                }
                chunk
            })
            .collect()
    }

    pub(crate) fn run(mut self, shared: &Shared, mut reader: TTYPort, mut writer: TTYPort) {
        let start_command = self.model.start_command();
        let stop_command = self.model.stop_command();
        // The LDS-02 takes no commands and streams from power-on.
        let mut running = start_command.is_empty();
        shared.core().lidar_running = running;
        let mut window: VecDeque<u8> = VecDeque::with_capacity(COMMAND_WINDOW);
        // Chunks due, with the time each is due at; the last one of a revolution is marked.
        let mut due: VecDeque<(Instant, Vec<u8>, bool)> = VecDeque::new();
        let mut next_revolution = Instant::now();
        let mut buf = [0u8; 256];
        while !shared.stopping() {
            // Sleep in the read until the next chunk is due (at most the poll interval).
            let wake_at = due.front().map_or(next_revolution, |(at, _, _)| *at);
            let wait = wake_at
                .saturating_duration_since(Instant::now())
                .clamp(Duration::from_millis(1), crate::POLL_INTERVAL);
            if let Err(error) = reader.set_timeout(wait) {
                tracing::debug!(%error, "tb3 emulator: LiDAR timeout not set");
            }
            match reader.read(&mut buf) {
                Ok(n) => {
                    for &byte in &buf[..n] {
                        if window.len() == COMMAND_WINDOW {
                            window.pop_front();
                        }
                        window.push_back(byte);
                        let ends_with = |command: &[u8]| {
                            !command.is_empty()
                                && window.len() >= command.len()
                                && window
                                    .iter()
                                    .rev()
                                    .zip(command.iter().rev())
                                    .all(|(a, b)| a == b)
                        };
                        if ends_with(start_command) {
                            let mut core = shared.core();
                            core.lidar_start_commands += 1;
                            core.lidar_running = true;
                            if !running {
                                running = true;
                                next_revolution = Instant::now();
                            }
                            window.clear();
                        } else if ends_with(stop_command) {
                            let mut core = shared.core();
                            core.lidar_stop_commands += 1;
                            core.lidar_running = false;
                            running = false;
                            // The rest of the turn under way is not sent.
                            due.clear();
                            window.clear();
                        }
                    }
                    if n == 0 {
                        std::thread::sleep(Duration::from_millis(1));
                    }
                }
                Err(error)
                    if matches!(
                        error.kind(),
                        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                    ) => {}
                Err(error) => {
                    tracing::debug!(%error, "tb3 emulator: LiDAR read failed");
                    std::thread::sleep(crate::POLL_INTERVAL);
                }
            }

            let now = Instant::now();
            if running && due.is_empty() && now >= next_revolution {
                let chunks = self.revolution(shared);
                let last = chunks.len().saturating_sub(1);
                let spacing = self.period / CHUNKS_PER_REVOLUTION as u32;
                for (j, chunk) in chunks.into_iter().enumerate() {
                    due.push_back((next_revolution + spacing * j as u32, chunk, j == last));
                }
                next_revolution += self.period;
                // Far behind (a stalled machine): start afresh rather than send a burst.
                if next_revolution + self.period < now {
                    next_revolution = now + self.period;
                }
            }
            while due.front().is_some_and(|(at, _, _)| *at <= Instant::now()) {
                let Some((_, chunk, last)) = due.pop_front() else {
                    break;
                };
                let dropped = write_or_drop(&mut writer, &chunk);
                let mut core = shared.core();
                core.lidar_bytes_dropped += dropped;
                if last {
                    core.lidar_revolutions_sent += 1;
                }
            }
        }
    }
}
