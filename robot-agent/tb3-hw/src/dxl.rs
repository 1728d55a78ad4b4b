//! DYNAMIXEL Protocol 2.0, as DynamixelSDK (`c++/src/dynamixel_sdk/protocol2_packet_handler.cpp`)
//! and the OpenCR firmware's Dynamixel2Arduino slave speak it.
//!
//! Wire format: `FF FF FD 00 ID LEN_L LEN_H INST params CRC_L CRC_H`. LEN counts everything
//! after itself: the instruction, the (stuffed) parameters and the CRC, so an instruction
//! packet has LEN = params + 3 and a status packet (instruction 0x55 followed by an error
//! byte) LEN = params + 4 (SDK `:263-305`). The CRC-16 covers every byte before it, after
//! stuffing (`:273,291`).
//!
//! Byte stuffing (SDK `:194-261`): inside the instruction-and-parameters region every
//! `FF FF FD` is sent as `FF FF FD FD`, so that the header never appears inside a packet; LEN
//! counts the added bytes. This module stuffs and un-stuffs that whole region (instruction
//! byte included); the SDK starts its scan at the first parameter, which is the same thing for
//! every real instruction code (none is 0xFF).
//!
//! The OpenCR firmware accepts only PING, READ and WRITE (Dynamixel2Arduino
//! `src/utility/slave.cpp:502,648-672`), so [`Instruction`] has exactly those three.

use crate::crc::crc16_buypass;
use crate::framing::{Framing, Step};
use thiserror::Error;

/// The four bytes that open every packet: the header `FF FF FD` and the reserved byte 0.
pub const HEADER: [u8; 4] = [0xFF, 0xFF, 0xFD, 0x00];
/// PING: asks a device to answer with its model number and firmware version.
pub const INST_PING: u8 = 0x01;
/// READ: parameters are the start address (u16) and the byte count (u16).
pub const INST_READ: u8 = 0x02;
/// WRITE: parameters are the start address (u16) and the data.
pub const INST_WRITE: u8 = 0x03;
/// The instruction byte of every status (reply) packet.
pub const INST_STATUS: u8 = 0x55;
/// The broadcast ID (the OpenCR answers no broadcast READ or WRITE).
pub const BROADCAST_ID: u8 = 0xFE;
/// Bit 7 of a status packet's error byte: the device has a hardware alert.
pub const ALERT_BIT: u8 = 0x80;
/// Bytes before the part that LEN counts: header (4), ID, LEN_L, LEN_H.
pub const PREFIX_LEN: usize = 7;
/// The parser's default cap on the LEN field. DynamixelSDK refuses longer packets
/// (`RXPACKET_MAX_LEN`, `:37-38,332`); the OpenCR's longest reply (172 bytes read) has LEN 176.
pub const DEFAULT_MAX_LENGTH_FIELD: u16 = 1024;

/// The smallest LEN of any packet: instruction byte and CRC.
const MIN_LENGTH_FIELD: u16 = 3;
/// The CRC's two bytes at the end of every packet.
const CRC_LEN: usize = 2;

/// Errors while building or interpreting packets (never I/O: this crate does none).
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum DxlError {
    /// The packet would not fit the 16-bit LEN field.
    #[error("packet too long: LEN would be {length_field}, more than the 16-bit field holds")]
    TooLong {
        /// The LEN value the packet would need.
        length_field: usize,
    },
    /// An instruction code other than PING, READ or WRITE.
    #[error("instruction 0x{code:02X} is not PING (0x01), READ (0x02) or WRITE (0x03)")]
    UnsupportedInstruction {
        /// The instruction byte.
        code: u8,
    },
    /// A known instruction with the wrong number of parameter bytes.
    #[error("instruction 0x{code:02X} with {params_len} parameter bytes is malformed")]
    MalformedParams {
        /// The instruction byte.
        code: u8,
        /// How many parameter bytes the packet carried.
        params_len: usize,
    },
}

/// The error number in the low 7 bits of a status packet's error byte (SDK `:53-61`).
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq)]
pub enum DeviceError {
    /// 1: the device failed to process the instruction.
    #[error("device error 1 (result fail): the device failed to process the instruction")]
    ResultFail,
    /// 2: undefined instruction, or an action without a reg write.
    #[error("device error 2 (instruction): the device does not know this instruction")]
    Instruction,
    /// 3: the device received a packet whose CRC did not match.
    #[error("device error 3 (CRC): the device received a packet with a bad CRC")]
    Crc,
    /// 4: the value is outside the item's range.
    #[error("device error 4 (data range): the value is outside the item's range")]
    DataRange,
    /// 5: the data is shorter than the item.
    #[error("device error 5 (data length): the data is shorter than the item")]
    DataLength,
    /// 6: the value exceeds the item's limit.
    #[error("device error 6 (data limit): the value exceeds the item's limit")]
    DataLimit,
    /// 7: read-only, write-only or undefined item, or the item is locked (torque on).
    #[error("device error 7 (access): the item cannot be accessed that way")]
    Access,
    /// Any other number (the protocol defines 1 to 7).
    #[error("device error {0} (undefined by Protocol 2.0)")]
    Unknown(u8),
}

impl DeviceError {
    /// The error in a status packet's error byte, or `None` when its number is 0. The alert
    /// bit (bit 7) is not an error of the instruction: see [`StatusPacket::alert`].
    pub fn from_error_byte(error_byte: u8) -> Option<Self> {
        Some(match error_byte & !ALERT_BIT {
            0 => return None,
            1 => Self::ResultFail,
            2 => Self::Instruction,
            3 => Self::Crc,
            4 => Self::DataRange,
            5 => Self::DataLength,
            6 => Self::DataLimit,
            7 => Self::Access,
            other => Self::Unknown(other),
        })
    }

    /// The error number as the protocol writes it (1 to 7, or the unknown number).
    pub fn number(self) -> u8 {
        match self {
            Self::ResultFail => 1,
            Self::Instruction => 2,
            Self::Crc => 3,
            Self::DataRange => 4,
            Self::DataLength => 5,
            Self::DataLimit => 6,
            Self::Access => 7,
            Self::Unknown(number) => number & !ALERT_BIT,
        }
    }
}

/// The error byte of a status packet, for an emulator: the error number and the alert bit.
pub fn error_byte(error: Option<DeviceError>, alert: bool) -> u8 {
    let number = error.map_or(0, DeviceError::number);
    if alert {
        number | ALERT_BIT
    } else {
        number
    }
}

/// The instructions the OpenCR firmware understands.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Instruction {
    /// PING (no parameters).
    Ping,
    /// READ `length` bytes starting at `address`.
    Read {
        /// First control-table address.
        address: u16,
        /// Number of bytes.
        length: u16,
    },
    /// WRITE `data` starting at `address`.
    Write {
        /// First control-table address.
        address: u16,
        /// The bytes to write (little-endian values).
        data: Vec<u8>,
    },
}

impl Instruction {
    /// The instruction byte.
    pub fn code(&self) -> u8 {
        match self {
            Self::Ping => INST_PING,
            Self::Read { .. } => INST_READ,
            Self::Write { .. } => INST_WRITE,
        }
    }

    /// The parameter bytes, before stuffing.
    pub fn params(&self) -> Vec<u8> {
        match self {
            Self::Ping => Vec::new(),
            Self::Read { address, length } => {
                let mut params = Vec::with_capacity(4);
                params.extend_from_slice(&address.to_le_bytes());
                params.extend_from_slice(&length.to_le_bytes());
                params
            }
            Self::Write { address, data } => {
                let mut params = Vec::with_capacity(2 + data.len());
                params.extend_from_slice(&address.to_le_bytes());
                params.extend_from_slice(data);
                params
            }
        }
    }

    /// Interprets an instruction byte and its (un-stuffed) parameters.
    pub fn from_parts(code: u8, params: &[u8]) -> Result<Self, DxlError> {
        let malformed = DxlError::MalformedParams {
            code,
            params_len: params.len(),
        };
        match code {
            INST_PING if params.is_empty() => Ok(Self::Ping),
            INST_READ => match params {
                [a0, a1, l0, l1] => Ok(Self::Read {
                    address: u16::from_le_bytes([*a0, *a1]),
                    length: u16::from_le_bytes([*l0, *l1]),
                }),
                _ => Err(malformed),
            },
            INST_WRITE => match params {
                [a0, a1, data @ ..] => Ok(Self::Write {
                    address: u16::from_le_bytes([*a0, *a1]),
                    data: data.to_vec(),
                }),
                _ => Err(malformed),
            },
            INST_PING => Err(malformed),
            _ => Err(DxlError::UnsupportedInstruction { code }),
        }
    }
}

/// A parsed instruction packet (what a device, or the emulator, receives).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InstructionPacket {
    /// The addressed device.
    pub id: u8,
    /// The instruction byte.
    pub code: u8,
    /// The parameters, un-stuffed.
    pub params: Vec<u8>,
}

impl InstructionPacket {
    /// The instruction, if it is one the OpenCR understands and is well formed.
    pub fn instruction(&self) -> Result<Instruction, DxlError> {
        Instruction::from_parts(self.code, &self.params)
    }
}

/// A parsed status packet (a device's reply).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct StatusPacket {
    /// The replying device.
    pub id: u8,
    /// The raw error byte: bit 7 alert, low bits the error number.
    pub error: u8,
    /// The parameters (for a READ, the data), un-stuffed.
    pub params: Vec<u8>,
}

impl StatusPacket {
    /// Whether the device flags a hardware alert (bit 7); the instruction itself may still
    /// have succeeded.
    pub fn alert(&self) -> bool {
        self.error & ALERT_BIT != 0
    }

    /// The error of the instruction, if any.
    pub fn device_error(&self) -> Option<DeviceError> {
        DeviceError::from_error_byte(self.error)
    }

    /// The parameters if the instruction succeeded, else its error.
    pub fn result(&self) -> Result<&[u8], DeviceError> {
        match self.device_error() {
            None => Ok(&self.params),
            Some(error) => Err(error),
        }
    }
}

/// Either kind of packet; the parser yields both, since the emulator parses instructions.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Packet {
    /// Instruction byte other than 0x55.
    Instruction(InstructionPacket),
    /// Instruction byte 0x55.
    Status(StatusPacket),
}

impl Packet {
    /// The packet's device ID.
    pub fn id(&self) -> u8 {
        match self {
            Self::Instruction(packet) => packet.id,
            Self::Status(packet) => packet.id,
        }
    }
}

/// Encodes a packet with any instruction byte: header, ID, LEN, stuffed `code` and
/// `params`, CRC.
pub fn encode_packet(id: u8, code: u8, params: &[u8]) -> Result<Vec<u8>, DxlError> {
    let mut region = Vec::with_capacity(1 + params.len());
    region.push(code);
    region.extend_from_slice(params);
    let stuffed = stuff(&region);
    let length_field = stuffed.len() + CRC_LEN;
    let length = u16::try_from(length_field).map_err(|_| DxlError::TooLong { length_field })?;

    let mut packet = Vec::with_capacity(PREFIX_LEN + length_field);
    packet.extend_from_slice(&HEADER);
    packet.push(id);
    packet.extend_from_slice(&length.to_le_bytes());
    packet.extend_from_slice(&stuffed);
    let crc = crc16_buypass(&packet);
    packet.extend_from_slice(&crc.to_le_bytes());
    Ok(packet)
}

/// Encodes an instruction packet for device `id`.
pub fn encode_instruction(id: u8, instruction: &Instruction) -> Result<Vec<u8>, DxlError> {
    encode_packet(id, instruction.code(), &instruction.params())
}

/// Encodes a status packet (for the emulator): `error_byte` as [`error_byte`] builds it,
/// then `params`.
pub fn encode_status(id: u8, error_byte: u8, params: &[u8]) -> Result<Vec<u8>, DxlError> {
    let mut body = Vec::with_capacity(1 + params.len());
    body.push(error_byte);
    body.extend_from_slice(params);
    encode_packet(id, INST_STATUS, &body)
}

/// Inserts an `FD` after every `FF FF FD` in `region`.
fn stuff(region: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(region.len() + region.len() / 3);
    let mut ff_run = 0usize;
    for &byte in region {
        out.push(byte);
        match byte {
            0xFF => ff_run += 1,
            0xFD if ff_run >= 2 => {
                out.push(0xFD);
                ff_run = 0;
            }
            _ => ff_run = 0,
        }
    }
    out
}

/// Removes the `FD` after every `FF FF FD` in `region`. A missing stuffing byte (a sender
/// that did not stuff) is tolerated: the bytes are kept as they are.
fn unstuff(region: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(region.len());
    let mut ff_run = 0usize;
    let mut drop_next_fd = false;
    for &byte in region {
        if drop_next_fd {
            drop_next_fd = false;
            if byte == 0xFD {
                continue;
            }
        }
        out.push(byte);
        match byte {
            0xFF => ff_run += 1,
            0xFD if ff_run >= 2 => {
                drop_next_fd = true;
                ff_run = 0;
            }
            _ => ff_run = 0,
        }
    }
    out
}

/// What the parser has thrown away, cumulative since it was made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ParserStats {
    /// Whole packets delivered.
    pub packets: u64,
    /// Bytes that ended up in no delivered packet (noise, and the bytes of rejected or cut
    /// packets, which are rescanned one byte on).
    pub bytes_skipped: u64,
    /// Candidate packets whose CRC did not match.
    pub crc_errors: u64,
    /// Candidate packets with a LEN below the minimum or above the cap, or a status packet
    /// too short to hold its error byte.
    pub length_errors: u64,
    /// Incomplete packets given up by [`Parser::flush_stale`].
    pub cut_packets: u64,
}

/// A streaming Protocol 2.0 parser: bytes in, whole packets out.
///
/// It finds the header `FF FF FD 00`, checks LEN against a cap, waits for the whole packet,
/// checks the CRC and un-stuffs. Any rejected candidate is abandoned one byte on, so a real
/// packet that starts inside noise, a cut packet or a bad one is still found.
#[derive(Clone, Debug)]
pub struct Parser {
    buf: Vec<u8>,
    max_length_field: u16,
    stats: ParserStats,
}

impl Default for Parser {
    fn default() -> Self {
        Self::new()
    }
}

impl Parser {
    /// A parser with the default LEN cap [`DEFAULT_MAX_LENGTH_FIELD`].
    pub fn new() -> Self {
        Self::with_max_length_field(DEFAULT_MAX_LENGTH_FIELD)
    }

    /// A parser that rejects any packet whose LEN exceeds `max_length_field` (at least the
    /// minimum LEN, 3). A tight cap resyncs faster after a noise header claiming a long packet.
    pub fn with_max_length_field(max_length_field: u16) -> Self {
        Self {
            buf: Vec::new(),
            max_length_field: max_length_field.max(MIN_LENGTH_FIELD),
            stats: ParserStats::default(),
        }
    }

    /// Feeds bytes; returns every packet they complete, in order.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<Packet> {
        self.frames(bytes)
    }

    /// The link went quiet: whatever is buffered will not be completed. Gives up any
    /// incomplete packet (counted in [`ParserStats::cut_packets`]), returns the packets that
    /// start inside it, and empties the buffer.
    pub fn flush_stale(&mut self) -> Vec<Packet> {
        let mut packets = self.push(&[]);
        while !self.buf.is_empty() {
            if self.buf.starts_with(&HEADER) {
                self.stats.cut_packets += 1;
            }
            // Abandon the first byte and rescan the rest.
            self.buf.remove(0);
            self.stats.bytes_skipped += 1;
            packets.extend(self.push(&[]));
        }
        packets
    }

    /// Bytes buffered (a packet in progress, or a possible start of a header).
    pub fn pending(&self) -> usize {
        self.buf.len()
    }

    /// The counters so far.
    pub fn stats(&self) -> ParserStats {
        self.stats
    }
}

impl Framing for Parser {
    type Packet = Packet;

    fn buffer(&mut self) -> &mut Vec<u8> {
        &mut self.buf
    }

    fn count_skipped(&mut self, count: usize) {
        self.stats.bytes_skipped += count as u64;
    }

    fn step(&mut self, pos: &mut usize) -> Step<Packet> {
        let may_open = |tail: &[u8]| HEADER.starts_with(tail);
        if let Some(step) = self.seek_header(pos, HEADER.len(), |w| w == HEADER, may_open) {
            return step;
        }
        let rest = &self.buf[*pos..];
        let Some(&[id, len_lo, len_hi]) = rest.get(HEADER.len()..PREFIX_LEN) else {
            return Step::NeedMore;
        };
        let length_field = u16::from_le_bytes([len_lo, len_hi]);
        if !(MIN_LENGTH_FIELD..=self.max_length_field).contains(&length_field) {
            self.stats.length_errors += 1;
            self.skip(pos, 1);
            return Step::Skipped;
        }
        let total = PREFIX_LEN + usize::from(length_field);
        let Some(packet) = rest.get(..total) else {
            return Step::NeedMore;
        };
        let (covered, crc_bytes) = packet.split_at(total - CRC_LEN);
        let crc_received = u16::from_le_bytes([crc_bytes[0], crc_bytes[1]]);
        if crc16_buypass(covered) != crc_received {
            self.stats.crc_errors += 1;
            self.skip(pos, 1);
            return Step::Skipped;
        }
        let region = unstuff(&covered[PREFIX_LEN..]);
        let parsed = match region.split_first() {
            Some((&INST_STATUS, body)) => match body.split_first() {
                Some((&error, params)) => Packet::Status(StatusPacket {
                    id,
                    error,
                    params: params.to_vec(),
                }),
                None => {
                    self.stats.length_errors += 1;
                    self.skip(pos, 1);
                    return Step::Skipped;
                }
            },
            Some((&code, params)) => Packet::Instruction(InstructionPacket {
                id,
                code,
                params: params.to_vec(),
            }),
            // Unreachable: LEN >= 3 leaves at least the instruction byte.
            None => {
                self.stats.length_errors += 1;
                self.skip(pos, 1);
                return Step::Skipped;
            }
        };
        *pos += total;
        self.stats.packets += 1;
        Step::Packet(parsed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::crc::bitwise::crc16 as crc_bitwise;

    /// Appends the bitwise CRC to hand-written bytes.
    fn with_crc(mut bytes: Vec<u8>) -> Vec<u8> {
        let crc = crc_bitwise(&bytes);
        bytes.extend_from_slice(&crc.to_le_bytes());
        bytes
    }

    #[test]
    fn golden_read_172_bytes_at_10_from_id_200() {
        let golden = [
            0xFF, 0xFF, 0xFD, 0x00, 0xC8, 0x07, 0x00, 0x02, 0x0A, 0x00, 0xAC, 0x00, 0xB6, 0x2F,
        ];
        let encoded = encode_instruction(
            200,
            &Instruction::Read {
                address: 10,
                length: 172,
            },
        )
        .expect("a short packet");
        assert_eq!(encoded, golden);
        assert_eq!(crc_bitwise(&golden[..12]), 0x2FB6);
    }

    #[test]
    fn golden_ping_matches_the_emanual_example() {
        // ROBOTIS e-manual's Protocol 2.0 PING example for ID 1.
        let golden = [0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x03, 0x00, 0x01, 0x19, 0x4E];
        assert_eq!(
            encode_instruction(1, &Instruction::Ping).expect("a short packet"),
            golden
        );
        assert_eq!(with_crc(golden[..8].to_vec()), golden);
    }

    #[test]
    fn golden_write_with_stuffed_params() {
        // WRITE to ID 1, address 0x0010, data FF FF FD 01: the data's FF FF FD gets an FD;
        // LEN = inst 1 + address 2 + stuffed data 5 + CRC 2 = 10.
        let hand = with_crc(vec![
            0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x0A, 0x00, 0x03, 0x10, 0x00, 0xFF, 0xFF, 0xFD, 0xFD,
            0x01,
        ]);
        assert_eq!(
            hand,
            [
                0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x0A, 0x00, 0x03, 0x10, 0x00, 0xFF, 0xFF, 0xFD, 0xFD,
                0x01, 0x67, 0x85
            ]
        );
        let write = Instruction::Write {
            address: 0x10,
            data: vec![0xFF, 0xFF, 0xFD, 0x01],
        };
        assert_eq!(encode_instruction(1, &write).expect("a short packet"), hand);

        let mut parser = Parser::new();
        let packets = parser.push(&hand);
        assert_eq!(
            packets,
            [Packet::Instruction(InstructionPacket {
                id: 1,
                code: INST_WRITE,
                params: vec![0x10, 0x00, 0xFF, 0xFF, 0xFD, 0x01],
            })]
        );
        let Packet::Instruction(instruction) = &packets[0] else {
            panic!("not an instruction");
        };
        assert_eq!(
            instruction.instruction().expect("a well-formed WRITE"),
            write
        );
    }

    #[test]
    fn golden_status_with_stuffed_params() {
        // Status from ID 200, no error, params FF FF FD: LEN = 0x55, error, 4 stuffed, CRC = 8.
        let hand = with_crc(vec![
            0xFF, 0xFF, 0xFD, 0x00, 0xC8, 0x08, 0x00, 0x55, 0x00, 0xFF, 0xFF, 0xFD, 0xFD,
        ]);
        assert_eq!(&hand[13..], &[0xF5, 0x29]);
        assert_eq!(
            encode_status(200, 0, &[0xFF, 0xFF, 0xFD]).expect("a short packet"),
            hand
        );
        let packets = Parser::new().push(&hand);
        assert_eq!(
            packets,
            [Packet::Status(StatusPacket {
                id: 200,
                error: 0,
                params: vec![0xFF, 0xFF, 0xFD],
            })]
        );
    }

    #[test]
    fn stuffing_round_trips_tricky_runs() {
        for region in [
            &[0xFF, 0xFF, 0xFD][..],
            &[0xFF, 0xFF, 0xFF, 0xFD],
            &[0xFF, 0xFF, 0xFD, 0xFD],
            &[0xFF, 0xFF, 0xFD, 0xFF, 0xFF, 0xFD],
            &[0xFF, 0xFD, 0xFF, 0xFF],
            &[0x55, 0x00, 0xFF, 0xFF, 0xFD, 0xFD, 0xFD],
        ] {
            assert_eq!(unstuff(&stuff(region)), region, "{region:02X?}");
        }
        assert_eq!(
            stuff(&[0xFF, 0xFF, 0xFD, 0xFD]),
            [0xFF, 0xFF, 0xFD, 0xFD, 0xFD]
        );
        assert_eq!(
            stuff(&[0xFF, 0xFF, 0xFF, 0xFD]),
            [0xFF, 0xFF, 0xFF, 0xFD, 0xFD]
        );
    }

    #[test]
    fn parser_resyncs_after_noise_cut_packets_and_bad_crc() {
        let good = encode_status(200, 0, &[1, 2, 3]).expect("a short packet");
        let mut bad_crc = good.clone();
        let last = bad_crc.len() - 1;
        bad_crc[last] ^= 0x01;
        let cut = &good[..9];

        let mut stream = vec![0x00, 0xFF, 0x13, 0xFF, 0xFF];
        stream.extend_from_slice(cut);
        stream.extend_from_slice(&good);
        stream.extend_from_slice(&bad_crc);
        stream.extend_from_slice(&[0xFF, 0xFF, 0xFD]);
        stream.extend_from_slice(&good);

        // Byte by byte, to exercise every partial state.
        let mut parser = Parser::new();
        let mut packets = Vec::new();
        for &byte in &stream {
            packets.extend(parser.push(&[byte]));
        }
        assert_eq!(packets.len(), 2);
        let stats = parser.stats();
        assert_eq!(stats.packets, 2);
        assert!(stats.crc_errors >= 2, "{stats:?}");
        assert_eq!(
            stats.bytes_skipped as usize + 2 * good.len() + parser.pending(),
            stream.len()
        );
    }

    #[test]
    fn parser_caps_absurd_lengths() {
        // A header claiming 60000 bytes, then a real packet: the real packet comes out at
        // once, with no wait for 60000 bytes.
        let mut stream = vec![0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x60, 0xEA];
        let good = encode_instruction(200, &Instruction::Ping).expect("a short packet");
        stream.extend_from_slice(&good);
        let mut parser = Parser::new();
        assert_eq!(parser.push(&stream).len(), 1);
        assert_eq!(parser.stats().length_errors, 1);

        // LEN below the minimum.
        let mut parser = Parser::new();
        let mut stream = vec![0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x02, 0x00];
        stream.extend_from_slice(&good);
        assert_eq!(parser.push(&stream).len(), 1);
        assert_eq!(parser.stats().length_errors, 1);

        // A tight cap refuses a packet the default accepts.
        let long = encode_status(200, 0, &[0u8; 200]).expect("a short packet");
        assert_eq!(Parser::new().push(&long).len(), 1);
        let mut tight = Parser::with_max_length_field(180);
        assert!(tight.push(&long).is_empty());
        assert_eq!(tight.stats().length_errors, 1);
    }

    #[test]
    fn status_without_error_byte_is_a_length_error() {
        let short = with_crc(vec![0xFF, 0xFF, 0xFD, 0x00, 0xC8, 0x03, 0x00, 0x55]);
        let mut parser = Parser::new();
        assert!(parser.push(&short).is_empty());
        assert_eq!(parser.stats().length_errors, 1);
    }

    #[test]
    fn flush_stale_gives_up_a_cut_packet_and_finds_what_follows() {
        // A header claiming 100 bytes followed by a whole short packet and silence: only the
        // flush can tell the first is cut.
        let good = encode_instruction(200, &Instruction::Ping).expect("a short packet");
        let mut stream = vec![0xFF, 0xFF, 0xFD, 0x00, 0xC8, 100, 0x00, 0x02];
        stream.extend_from_slice(&good);
        let mut parser = Parser::new();
        assert!(parser.push(&stream).is_empty());
        let flushed = parser.flush_stale();
        assert_eq!(flushed.len(), 1);
        assert_eq!(parser.pending(), 0);
        assert_eq!(parser.stats().cut_packets, 1);
        assert_eq!(parser.stats().bytes_skipped, 8);
    }

    #[test]
    fn device_errors_decode_from_the_error_byte() {
        let cases = [
            (0x00, None),
            (0x01, Some(DeviceError::ResultFail)),
            (0x02, Some(DeviceError::Instruction)),
            (0x03, Some(DeviceError::Crc)),
            (0x04, Some(DeviceError::DataRange)),
            (0x05, Some(DeviceError::DataLength)),
            (0x06, Some(DeviceError::DataLimit)),
            (0x07, Some(DeviceError::Access)),
            (0x08, Some(DeviceError::Unknown(8))),
            (0x80, None),
            (0x87, Some(DeviceError::Access)),
        ];
        for (byte, expected) in cases {
            assert_eq!(DeviceError::from_error_byte(byte), expected, "{byte:#04x}");
            let status = StatusPacket {
                id: 200,
                error: byte,
                params: vec![],
            };
            assert_eq!(status.alert(), byte & 0x80 != 0);
            assert_eq!(status.result().is_ok(), expected.is_none());
            assert_eq!(error_byte(expected, status.alert()), byte);
        }
    }

    #[test]
    fn instructions_refuse_malformed_params() {
        assert_eq!(
            Instruction::from_parts(INST_READ, &[1, 2, 3]),
            Err(DxlError::MalformedParams {
                code: INST_READ,
                params_len: 3
            })
        );
        assert!(Instruction::from_parts(INST_WRITE, &[1]).is_err());
        assert!(Instruction::from_parts(INST_PING, &[1]).is_err());
        assert_eq!(
            Instruction::from_parts(0x83, &[]),
            Err(DxlError::UnsupportedInstruction { code: 0x83 })
        );
        assert_eq!(
            Instruction::from_parts(INST_WRITE, &[0x13, 0x00]),
            Ok(Instruction::Write {
                address: 19,
                data: vec![]
            })
        );
    }

    #[test]
    fn encoding_refuses_packets_beyond_the_len_field() {
        let err = encode_packet(1, INST_WRITE, &vec![0u8; 65_533]).expect_err("LEN 65536");
        assert!(matches!(
            err,
            DxlError::TooLong {
                length_field: 65_536
            }
        ));
        assert!(encode_packet(1, INST_WRITE, &vec![0u8; 65_532]).is_ok());
    }
}
