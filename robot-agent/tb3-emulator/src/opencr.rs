//! The OpenCR thread: reads the host's bytes from the master side, answers the instructions,
//! and applies the OpenCR faults to the answers.

use crate::noise::NoiseRng;
use crate::{write_or_drop, Shared};
use serialport::TTYPort;
use std::io::{ErrorKind, Read};
use std::time::{Duration, Instant};
use tb3_hw::dxl::{Packet, Parser};

/// Bytes of a packet that has not completed after this long of silence are dropped, as the
/// firmware's receiver times a packet out, so that a cut packet does not swallow the next
/// good one.
const STALE_PACKET: Duration = Duration::from_millis(20);
/// Salt for the noise generator of this stream.
const NOISE_SALT: u64 = 0x0CC0_0200;

pub(crate) fn run(shared: &Shared, mut reader: TTYPort, mut writer: TTYPort, seed: u64) {
    let mut parser = Parser::new();
    let mut rng = NoiseRng::new(seed, NOISE_SALT);
    let mut answers_sent: u64 = 0;
    let mut last_byte_at = Instant::now();
    let mut buf = [0u8; 1024];
    while !shared.stopping() {
        let packets = match reader.read(&mut buf) {
            Ok(0) => {
                std::thread::sleep(Duration::from_millis(2));
                Vec::new()
            }
            Ok(n) => {
                last_byte_at = Instant::now();
                parser.push(&buf[..n])
            }
            Err(error)
                if matches!(
                    error.kind(),
                    ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                ) =>
            {
                if parser.pending() > 0 && last_byte_at.elapsed() >= STALE_PACKET {
                    parser.flush_stale()
                } else {
                    Vec::new()
                }
            }
            Err(error) => {
                tracing::debug!(%error, "tb3 emulator: OpenCR read failed");
                std::thread::sleep(crate::POLL_INTERVAL);
                Vec::new()
            }
        };
        shared.core().bad_bytes_from_host = parser.stats().bytes_skipped;
        for packet in packets {
            // Status packets (another device's replies, or an echo) are not for us.
            let Packet::Instruction(instruction) = packet else {
                continue;
            };
            let faults = &shared.faults;
            if faults.opencr_silent() {
                continue;
            }
            let (answer, delay) = {
                let mut core = shared.core();
                let answer = core.answer(&instruction, Instant::now());
                (answer, core.take_answer_delay())
            };
            if let Some(delay) = delay {
                // The firmware answers a calibration only when it is done, and reads nothing
                // meanwhile: what the host sends waits in the line.
                std::thread::sleep(delay);
            }
            let Some(mut answer) = answer else {
                continue;
            };
            answers_sent += 1;
            let corrupt_every = u64::from(faults.opencr_corrupt_every());
            if corrupt_every > 0 && answers_sent % corrupt_every == 0 {
                // Invert the CRC's high byte: the CRC no longer matches.
                if let Some(last) = answer.last_mut() {
                    *last ^= 0xFF;
                }
            }
            let noise = faults.opencr_noise_bytes() as usize;
            let bytes = if noise > 0 {
                let mut bytes = rng.bytes(noise);
                bytes.extend_from_slice(&answer);
                bytes
            } else {
                answer
            };
            let dropped = write_or_drop(&mut writer, &bytes);
            if dropped > 0 {
                shared.core().opencr_bytes_dropped += dropped;
            }
        }
    }
}
