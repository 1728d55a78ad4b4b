//! The OpenCR board over its serial port: a Protocol 2.0 client (one instruction, one status
//! packet, retried when unanswered or garbled) and the start of a session (identity check,
//! torque, gyro calibration).

use super::Tb3Settings;
use std::io::{Read, Write};
use std::time::{Duration, Instant};
use tb3_hw::dxl::{self, DeviceError, DxlError, Instruction, Packet, Parser, ParserStats};
use tb3_hw::table::{self, DeviceInfo, TableError};

/// Why talking to the board failed.
#[derive(Debug, thiserror::Error)]
pub enum OpencrError {
    #[error("serial I/O on {port}: {source}")]
    Io {
        port: String,
        #[source]
        source: std::io::Error,
    },
    #[error(
        "{port}: no status packet from ID {id} after {attempts} attempts of {timeout_ms} ms each"
    )]
    NoAnswer {
        port: String,
        id: u8,
        attempts: u32,
        timeout_ms: u64,
    },
    #[error("{port}: the board refused {instruction}: {error}")]
    Device {
        port: String,
        instruction: &'static str,
        #[source]
        error: DeviceError,
    },
    #[error("{port}: {source}")]
    Table {
        port: String,
        #[source]
        source: TableError,
    },
    #[error("building an instruction: {0}")]
    Encode(#[from] DxlError),
    #[error(
        "{port} answers as model {model:#06x}, not an OpenCR ({expected:#06x}): is it the right port (--opencr)?"
    )]
    NotOpencr {
        port: String,
        model: u16,
        expected: u16,
    },
    #[error(
        "{port}: the OpenCR runs the firmware of TurtleBot3 model {model_info} (1 is the Burger): the planner assumes the Burger's footprint and limits; flash the Burger firmware, or set require_burger = false in [tb3]"
    )]
    NotBurger { port: String, model_info: u32 },
}

/// What the link has seen, cumulative.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkStats {
    /// Instructions answered without an error.
    pub answered: u64,
    /// Instructions sent again (no answer in time, or a garbled one).
    pub retries: u64,
    /// Waits for an answer that timed out.
    pub timeouts: u64,
    /// Answers carrying a device error.
    pub device_errors: u64,
    /// Bytes from the board in no good packet (noise, cut packets, bad CRCs).
    pub bytes_skipped: u64,
    /// Packets whose CRC did not match.
    pub crc_errors: u64,
    /// Answers passed over because they could not answer the instruction in flight (late
    /// answers to an earlier one that timed out).
    pub stale_answers: u64,
}

/// A Protocol 2.0 client for one device on one port: sends an instruction and waits for the
/// device's status packet, resyncing past noise. The port's own read timeout should be short
/// (a few ms to the response timeout): it bounds how long one read blocks.
#[derive(Debug)]
pub struct DxlClient<P> {
    port: P,
    port_name: String,
    id: u8,
    response_timeout: Duration,
    retries: u32,
    parser: Parser,
    stats: LinkStats,
}

/// The longest status packet the board sends: a 172-byte read, doubled for stuffing.
const MAX_LENGTH_FIELD: u16 = 2 * table::READ_LEN + 16;

impl<P: Read + Write> DxlClient<P> {
    pub fn new(
        port: P,
        port_name: impl Into<String>,
        id: u8,
        response_timeout: Duration,
        retries: u32,
    ) -> Self {
        Self {
            port,
            port_name: port_name.into(),
            id,
            response_timeout,
            retries,
            parser: Parser::with_max_length_field(MAX_LENGTH_FIELD),
            stats: LinkStats::default(),
        }
    }

    pub fn port_name(&self) -> &str {
        &self.port_name
    }

    pub fn stats(&self) -> LinkStats {
        let p: ParserStats = self.parser.stats();
        LinkStats {
            bytes_skipped: p.bytes_skipped,
            crc_errors: p.crc_errors,
            ..self.stats
        }
    }

    /// Sends `instruction` and returns the parameters of the device's answer. Unanswered or
    /// garbled attempts are repeated up to the retry count (every instruction this driver
    /// sends is idempotent: reads, and writes of absolute values). A device error is returned
    /// at once: sending the same bytes again would get the same answer.
    pub fn transact(&mut self, instruction: &Instruction) -> Result<Vec<u8>, OpencrError> {
        self.transact_with(
            instruction,
            self.retries.saturating_add(1),
            self.response_timeout,
        )
    }

    /// [`Self::transact`] with one attempt and its own wait, for an instruction the device
    /// may take long to answer (the gyro calibration) and that must not be queued twice.
    pub fn transact_once(
        &mut self,
        instruction: &Instruction,
        timeout: Duration,
    ) -> Result<Vec<u8>, OpencrError> {
        self.transact_with(instruction, 1, timeout)
    }

    fn transact_with(
        &mut self,
        instruction: &Instruction,
        attempts: u32,
        timeout: Duration,
    ) -> Result<Vec<u8>, OpencrError> {
        let bytes = dxl::encode_instruction(self.id, instruction)?;
        for attempt in 0..attempts {
            if attempt > 0 {
                self.stats.retries += 1;
            }
            self.port.write_all(&bytes).map_err(|e| self.io(e))?;
            match self.await_status(answer_len(instruction), timeout)? {
                Some(status) => {
                    return match status.result() {
                        Ok(params) => {
                            self.stats.answered += 1;
                            Ok(params.to_vec())
                        }
                        Err(error) => {
                            self.stats.device_errors += 1;
                            Err(OpencrError::Device {
                                port: self.port_name.clone(),
                                instruction: name(instruction),
                                error,
                            })
                        }
                    };
                }
                None => {
                    self.stats.timeouts += 1;
                    // Whatever half packet is buffered will not be completed.
                    self.parser.flush_stale();
                }
            }
        }
        Err(OpencrError::NoAnswer {
            port: self.port_name.clone(),
            id: self.id,
            attempts,
            timeout_ms: timeout.as_millis() as u64,
        })
    }

    /// The next status packet from our device within the response timeout that can answer an
    /// instruction whose answer carries `params_len` bytes (or any error status).
    fn await_status(
        &mut self,
        params_len: usize,
        timeout: Duration,
    ) -> Result<Option<dxl::StatusPacket>, OpencrError> {
        let deadline = Instant::now() + timeout;
        let mut buf = [0u8; 512];
        while Instant::now() < deadline {
            let n = match self.port.read(&mut buf) {
                Ok(0) => continue,
                Ok(n) => n,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::TimedOut
                            | std::io::ErrorKind::WouldBlock
                            | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    continue
                }
                Err(e) => return Err(self.io(e)),
            };
            // Our own instructions never come back on a serial line; anything else that is
            // not our device's status is passed over. So is a status of another length: the
            // late answer to an earlier instruction that timed out (a write's empty status
            // must not be taken for a 172-byte read, nor the read's for a write's).
            for packet in self.parser.push(&buf[..n]) {
                if let Packet::Status(status) = packet {
                    if status.id != self.id {
                        continue;
                    }
                    if status.params.len() == params_len || status.device_error().is_some() {
                        return Ok(Some(status));
                    }
                    self.stats.stale_answers += 1;
                }
            }
        }
        Ok(None)
    }

    fn io(&self, source: std::io::Error) -> OpencrError {
        OpencrError::Io {
            port: self.port_name.clone(),
            source,
        }
    }

    /// Reads `length` bytes at `address`, checking the answer's length.
    pub fn read(&mut self, address: u16, length: u16) -> Result<Vec<u8>, OpencrError> {
        let data = self.transact(&Instruction::Read { address, length })?;
        if data.len() != usize::from(length) {
            return Err(OpencrError::Table {
                port: self.port_name.clone(),
                source: TableError::WrongLength {
                    expected: usize::from(length),
                    got: data.len(),
                },
            });
        }
        Ok(data)
    }
}

/// How many parameter bytes the status answering `instruction` carries: a PING's model number
/// and firmware version, a READ's data, nothing for a WRITE.
fn answer_len(instruction: &Instruction) -> usize {
    match instruction {
        Instruction::Ping => 3,
        Instruction::Read { length, .. } => usize::from(*length),
        Instruction::Write { .. } => 0,
    }
}

fn name(instruction: &Instruction) -> &'static str {
    match instruction {
        Instruction::Ping => "a PING",
        Instruction::Read { .. } => "a READ",
        Instruction::Write { address, .. } => match *address {
            table::ADDR_CMD_VEL => "the cmd_vel WRITE",
            table::ADDR_HEARTBEAT => "the heartbeat WRITE",
            table::ADDR_TORQUE_ENABLE => "the torque WRITE",
            table::ADDR_IMU_CALIBRATION => "the gyro calibration WRITE",
            _ => "a WRITE",
        },
    }
}

/// The board's identity, checked: an OpenCR, and (unless `require_burger` is off) running the
/// Burger's firmware. A board that is still booting gets `connect_timeout` to answer.
pub fn identify<P: Read + Write>(
    client: &mut DxlClient<P>,
    settings: &Tb3Settings,
    connect_timeout: Duration,
) -> Result<DeviceInfo, OpencrError> {
    let start = Instant::now();
    let block = loop {
        match client.read(table::ADDR_MODEL_NUMBER, table::INFO_LEN) {
            Ok(block) => break block,
            Err(OpencrError::NoAnswer { .. }) if start.elapsed() < connect_timeout => continue,
            Err(e) => return Err(e),
        }
    };
    let info = DeviceInfo::decode(&block).map_err(|source| OpencrError::Table {
        port: client.port_name().to_owned(),
        source,
    })?;
    if info.model_number != table::MODEL_NUMBER_OPENCR {
        return Err(OpencrError::NotOpencr {
            port: client.port_name().to_owned(),
            model: info.model_number,
            expected: table::MODEL_NUMBER_OPENCR,
        });
    }
    if settings.require_burger && !info.is_burger() {
        return Err(OpencrError::NotBurger {
            port: client.port_name().to_owned(),
            model_info: info.model_info,
        });
    }
    if info.firmware_version != table::FIRMWARE_VERSION_CHECKED {
        tracing::warn!(
            port = client.port_name(),
            firmware = info.firmware_version,
            checked = table::FIRMWARE_VERSION_CHECKED,
            "the OpenCR's firmware version is not the one this driver was checked against; its control table may differ"
        );
    }
    Ok(info)
}

/// Torque on, and the gyro calibrated when the settings ask (the robot must stand still: the
/// board averages the gyro for `gyro_calibration_s`). Blocks for the calibration.
pub fn prepare<P: Read + Write>(
    client: &mut DxlClient<P>,
    settings: &Tb3Settings,
) -> Result<(), OpencrError> {
    // A stop first: the firmware holds whatever command it had before we came.
    client.transact(&table::cmd_vel_write(0.0, 0.0))?;
    client.transact(&table::torque_write(true))?;
    if settings.gyro_calibration {
        tracing::info!(
            seconds = settings.gyro_calibration_s,
            "calibrating the gyro: keep the robot still"
        );
        // Sent once, and given the whole calibration to be answered: a firmware may run the
        // calibration before it answers the write, and a retry would queue another one.
        let started = Instant::now();
        let calibration = Duration::from_secs_f64(settings.gyro_calibration_s);
        match client.transact_once(
            &table::imu_calibration_write(),
            calibration + Duration::from_secs(1),
        ) {
            Ok(_) => {}
            Err(OpencrError::NoAnswer { .. }) => tracing::warn!(
                port = client.port_name(),
                "no answer to the gyro calibration's write; going on"
            ),
            Err(e) => return Err(e),
        }
        if let Some(rest) = calibration.checked_sub(started.elapsed()) {
            std::thread::sleep(rest);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::VecDeque;

    /// A device on a fake port: it answers every instruction from a script, with optional
    /// noise and dropped answers.
    #[derive(Debug, Default)]
    struct FakePort {
        to_host: VecDeque<u8>,
        from_host: Vec<u8>,
        answers: VecDeque<Option<Vec<u8>>>,
    }

    impl Read for FakePort {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            if self.to_host.is_empty() {
                std::thread::sleep(Duration::from_millis(1));
                return Err(std::io::ErrorKind::TimedOut.into());
            }
            let n = buf.len().min(self.to_host.len());
            for b in buf.iter_mut().take(n) {
                *b = self.to_host.pop_front().unwrap_or(0);
            }
            Ok(n)
        }
    }

    impl Write for FakePort {
        fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
            self.from_host.extend_from_slice(buf);
            if let Some(Some(answer)) = self.answers.pop_front() {
                self.to_host.extend(answer);
            }
            Ok(buf.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    fn status(error: u8, params: &[u8]) -> Vec<u8> {
        dxl::encode_status(table::OPENCR_ID, error, params).expect("encodes")
    }

    fn client(answers: Vec<Option<Vec<u8>>>) -> DxlClient<FakePort> {
        let port = FakePort {
            answers: answers.into(),
            ..Default::default()
        };
        DxlClient::new(port, "fake", table::OPENCR_ID, Duration::from_millis(20), 2)
    }

    fn info_block(model: u16, model_info: u32, firmware: u8) -> Vec<u8> {
        let mut b = model.to_le_bytes().to_vec();
        b.extend(model_info.to_le_bytes());
        b.push(firmware);
        b
    }

    #[test]
    fn an_answer_after_noise_and_a_lost_one_is_found() {
        let mut noisy = vec![0xFF, 0xFF, 0xFD, 0x00, 0x13, 0x37];
        noisy.extend(status(0, &[1, 2, 3]));
        let mut c = client(vec![None, Some(noisy)]);
        let data = c.transact(&Instruction::Ping).expect("answered");
        assert_eq!(data, vec![1, 2, 3]);
        let s = c.stats();
        assert_eq!((s.answered, s.retries, s.timeouts), (1, 1, 1));
        assert!(s.bytes_skipped >= 6, "{s:?}");
    }

    #[test]
    fn a_bad_crc_is_retried_and_a_silent_device_is_named() {
        let mut bad = status(0, &[9, 0, 5]);
        let last = bad.len() - 1;
        bad[last] ^= 0x55;
        let mut c = client(vec![Some(bad), Some(status(0, &[9, 0, 5]))]);
        assert_eq!(
            c.transact(&Instruction::Ping).expect("answered"),
            vec![9, 0, 5]
        );
        assert_eq!(c.stats().crc_errors, 1);

        let mut c = client(vec![]);
        let e = c.transact(&Instruction::Ping).expect_err("silent");
        assert!(
            matches!(e, OpencrError::NoAnswer { attempts: 3, .. }),
            "{e}"
        );
        assert!(e.to_string().contains("fake"), "{e}");
    }

    #[test]
    fn a_late_answer_of_another_length_is_not_taken_for_this_one() {
        // The heartbeat write's answer arrives only after the read was sent: the read skips
        // it and takes its own.
        let mut both = status(0, &[]);
        both.extend(status(0, &[7; 172]));
        let mut c = client(vec![Some(both)]);
        let data = c.read(table::READ_START, table::READ_LEN).expect("read");
        assert_eq!(data, vec![7; 172]);
        assert_eq!(c.stats().stale_answers, 1);
    }

    #[test]
    fn a_device_error_is_returned_at_once() {
        let mut c = client(vec![Some(status(7, &[]))]);
        let e = c.transact(&table::torque_write(true)).expect_err("refused");
        assert!(
            matches!(
                e,
                OpencrError::Device {
                    error: DeviceError::Access,
                    ..
                }
            ),
            "{e}"
        );
        assert_eq!(c.stats().retries, 0);
    }

    #[test]
    fn only_an_opencr_running_the_burger_firmware_is_accepted() {
        let settings = Tb3Settings::default();
        let answer = |b: Vec<u8>| vec![Some(status(0, &b))];
        let mut c = client(answer(info_block(0x5000, 1, 5)));
        let info = identify(&mut c, &settings, Duration::ZERO).expect("accepted");
        assert!(info.is_burger());

        let mut c = client(answer(info_block(0x0406, 1, 5)));
        let e = identify(&mut c, &settings, Duration::ZERO).expect_err("refused");
        assert!(e.to_string().contains("0x0406"), "{e}");

        let mut c = client(answer(info_block(0x5000, 2, 5)));
        let e = identify(&mut c, &settings, Duration::ZERO).expect_err("refused");
        assert!(
            matches!(e, OpencrError::NotBurger { model_info: 2, .. }),
            "{e}"
        );
        let relaxed = Tb3Settings {
            require_burger: false,
            ..Default::default()
        };
        let mut c = client(answer(info_block(0x5000, 2, 5)));
        assert!(identify(&mut c, &relaxed, Duration::ZERO).is_ok());

        // An answer of the wrong length cannot be told from a late answer to something else:
        // it is passed over, and the board, saying nothing else, counts as silent.
        let mut c = client(answer(vec![0x00, 0x50]));
        let e = identify(&mut c, &settings, Duration::ZERO).expect_err("short");
        assert!(matches!(e, OpencrError::NoAnswer { .. }), "{e}");
        assert_eq!(c.stats().stale_answers, 1);
    }
}
