//! Property tests: the parsers never panic on arbitrary bytes, encoders and decoders
//! round-trip, and noise or cut packets between intact packets lose none of the intact ones.

use proptest::collection::vec;
use proptest::prelude::*;
use tb3_hw::dxl::{encode_instruction, encode_status, Instruction, Packet, Parser};
use tb3_hw::lidar::lds01::{self, Lds01Decoder};
use tb3_hw::lidar::lds02::{Lds02Decoder, Lds02Encoder, Lds02Options};
use tb3_hw::lidar::lds03::{Lds03Decoder, Lds03Encoder};
use tb3_hw::lidar::{LidarDecoder, LidarModel, SerialLidar};
use tb3_hw::table::Sensors;

/// Feeds `bytes` in chunks whose sizes cycle through `chunk_sizes` (each at least 1).
fn push_chunked<T>(
    bytes: &[u8],
    chunk_sizes: &[usize],
    mut push: impl FnMut(&[u8]) -> Vec<T>,
) -> Vec<T> {
    let mut out = Vec::new();
    let mut pos = 0;
    let mut k = 0;
    while pos < bytes.len() {
        let size = chunk_sizes
            .get(k % chunk_sizes.len().max(1))
            .copied()
            .unwrap_or(1)
            .max(1);
        let end = (pos + size).min(bytes.len());
        out.extend(push(&bytes[pos..end]));
        pos = end;
        k += 1;
    }
    out
}

/// Interleaves packets with noise: noise[i] goes before packet i.
fn interleave(packets: &[Vec<u8>], noise: &[Vec<u8>]) -> Vec<u8> {
    let mut stream = Vec::new();
    for (i, packet) in packets.iter().enumerate() {
        if let Some(n) = noise.get(i) {
            stream.extend_from_slice(n);
        }
        stream.extend_from_slice(packet);
    }
    stream
}

/// Bytes rich in header fragments of every protocol, to reach the parsers' deeper states.
fn header_rich_bytes() -> impl Strategy<Value = Vec<u8>> {
    let piece = prop_oneof![
        any::<u8>().prop_map(|b| vec![b]),
        Just(vec![0xFF, 0xFF, 0xFD, 0x00]),
        Just(vec![0xFF, 0xFF, 0xFD, 0xFD]),
        (0u8..60).prop_map(|k| vec![0xFA, 0xA0 + k]),
        Just(vec![0x54, 0x2C]),
        Just(vec![0xAA, 0x55]),
        vec(any::<u8>(), 0..12),
    ];
    vec(piece, 0..200).prop_map(|pieces| pieces.concat())
}

fn any_instruction() -> impl Strategy<Value = Instruction> {
    prop_oneof![
        Just(Instruction::Ping),
        (any::<u16>(), any::<u16>())
            .prop_map(|(address, length)| Instruction::Read { address, length }),
        (any::<u16>(), vec(any::<u8>(), 0..40))
            .prop_map(|(address, data)| Instruction::Write { address, data }),
        // Stuffing-heavy data.
        (
            any::<u16>(),
            vec(prop_oneof![Just(0xFFu8), Just(0xFD), any::<u8>()], 0..40)
        )
            .prop_map(|(address, data)| Instruction::Write { address, data }),
    ]
}

fn any_packet() -> impl Strategy<Value = (Vec<u8>, Packet)> {
    prop_oneof![
        (any::<u8>(), any_instruction()).prop_map(|(id, instruction)| {
            let bytes =
                encode_instruction(id, &instruction).expect("a packet within the LEN field");
            let packet = Packet::Instruction(tb3_hw::dxl::InstructionPacket {
                id,
                code: instruction.code(),
                params: instruction.params(),
            });
            (bytes, packet)
        }),
        (
            any::<u8>(),
            any::<u8>(),
            vec(prop_oneof![Just(0xFFu8), Just(0xFD), any::<u8>()], 0..200)
        )
            .prop_map(|(id, error, params)| {
                let bytes =
                    encode_status(id, error, &params).expect("a packet within the LEN field");
                (
                    bytes,
                    Packet::Status(tb3_hw::dxl::StatusPacket { id, error, params }),
                )
            }),
    ]
}

/// The scans from one decoder, pushed in chunks.
fn decode_all(decoder: &mut dyn LidarDecoder, bytes: &[u8], chunks: &[usize]) -> Vec<Vec<f32>> {
    push_chunked(bytes, chunks, |chunk| decoder.push(chunk))
        .into_iter()
        .map(|scan| scan.ranges_m)
        .collect()
}

/// Bytes after the last packet of a test stream. A decoder holds a candidate back until the
/// bytes that decide it arrive: a cut packet whose header announces more bytes than follow,
/// or a packet whose bytes hold a header that might open a packet of its own (see
/// `good_packet_inside`). On a real link more packets follow; here, this tail (longer than
/// the longest LDS-03 packet) plays their part.
const TAIL: [u8; 800] = [0x00; 800];

/// Equal ranges, NaN equal to NaN.
fn same_ranges(got: &[f32], want: &[f32]) -> bool {
    got.len() == want.len()
        && got
            .iter()
            .zip(want)
            .all(|(g, w)| (g.is_nan() && w.is_nan()) || (g - w).abs() < 1e-6)
}

/// Noise without the LDS-02 header byte 0x54. The LDS-02's CRC-8 matches random bytes 1 time
/// in 256, so noise that holds a header forges a packet now and then (with a plausible angle
/// span, about once in 10^5 of these test cases); the decoder cannot tell such a packet from a
/// real one, so noise that can forge one cannot round-trip exactly.
fn lds02_noise(max_len: usize) -> impl Strategy<Value = Vec<u8>> {
    vec(
        any::<u8>().prop_map(|b| if b == 0x54 { 0x55 } else { b }),
        0..max_len,
    )
}

/// Millimetre ranges to metres, 0 as the given no-echo value.
fn to_m(ranges_mm: &[u16], no_echo: f32) -> Vec<f32> {
    ranges_mm
        .iter()
        .map(|&mm| {
            if mm == 0 {
                no_echo
            } else {
                f32::from(mm) / 1000.0
            }
        })
        .collect()
}

/// Per-packet cut lengths: `None` keeps a packet whole. A cut packet is always followed by a
/// whole one: never two cuts in a row (two cut LDS-01 packets whose lengths add up to 42 look
/// like one whole packet), and never a cut last packet (what follows it in a test is the
/// tail, which a checksum can match by chance as well as anything else).
fn cuts(n: usize) -> impl Strategy<Value = Vec<Option<usize>>> {
    vec(
        prop_oneof![3 => Just(None), 1 => (1usize..200).prop_map(Some)],
        n,
    )
    .prop_map(|mut cuts| {
        for i in 1..cuts.len() {
            if cuts[i - 1].is_some() {
                cuts[i] = None;
            }
        }
        if let Some(last) = cuts.last_mut() {
            *last = None;
        }
        cuts
    })
}

/// Applies cuts to packets; returns the stream and how many packets stayed whole.
fn cut_stream(packets: &[Vec<u8>], cuts: &[Option<usize>]) -> (Vec<u8>, u64) {
    let mut stream = Vec::new();
    let mut whole = 0;
    for (packet, cut) in packets.iter().zip(cuts) {
        match cut {
            Some(len) if *len < packet.len() => stream.extend_from_slice(&packet[..*len]),
            _ => {
                stream.extend_from_slice(packet);
                whole += 1;
            }
        }
    }
    (stream, whole)
}

/// Cases for a property test: `default`, or `PROPTEST_CASES` when set (a deep run:
/// `PROPTEST_CASES=20000 cargo test -p tb3-hw`).
fn proptest_cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|cases| cases.parse().ok())
        .unwrap_or(default)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(proptest_cases(200)))]

    #[test]
    fn parsers_never_panic_on_arbitrary_bytes(
        bytes in vec(any::<u8>(), 0..3000),
        chunks in vec(1usize..100, 1..8),
    ) {
        let mut parser = Parser::new();
        push_chunked(&bytes, &chunks, |c| parser.push(c));
        parser.flush_stale();
        prop_assert_eq!(parser.pending(), 0);
        for model in [LidarModel::Lds01, LidarModel::Lds02, LidarModel::Lds03] {
            let mut decoder = model.decoder();
            push_chunked(&bytes, &chunks, |c| decoder.push(c));
        }
    }

    #[test]
    fn parsers_never_panic_on_header_rich_bytes(
        bytes in header_rich_bytes(),
        chunks in vec(1usize..100, 1..8),
    ) {
        let mut parser = Parser::with_max_length_field(300);
        push_chunked(&bytes, &chunks, |c| parser.push(c));
        parser.flush_stale();
        let stats = parser.stats();
        prop_assert_eq!(stats.packets == 0, stats.bytes_skipped == bytes.len() as u64);
        for model in [LidarModel::Lds01, LidarModel::Lds02, LidarModel::Lds03] {
            let mut decoder = model.decoder();
            push_chunked(&bytes, &chunks, |c| decoder.push(c));
        }
        let mut corrected = Lds02Decoder::new(Lds02Options { beams: 7, offset_correction: true });
        push_chunked(&bytes, &chunks, |c| corrected.push(c));
    }

    #[test]
    fn dxl_packets_survive_noise_and_cut_replies(
        packets in vec(any_packet(), 1..12),
        noise in vec(vec(any::<u8>(), 0..30), 12),
        cut_lens in cuts(12),
        chunks in vec(1usize..64, 1..6),
    ) {
        let (bytes, expected): (Vec<Vec<u8>>, Vec<Packet>) = packets.into_iter().unzip();
        // Noise before each packet; some packets cut short, after which the link goes quiet
        // and the driver's timeout flushes the parser, as a request-reply client does.
        let mut parser = Parser::new();
        let mut got = Vec::new();
        let mut whole = Vec::new();
        for (i, (packet, decoded)) in bytes.iter().zip(&expected).enumerate() {
            got.extend(push_chunked(&noise[i], &chunks, |c| parser.push(c)));
            match cut_lens[i] {
                Some(len) if len < packet.len() => {
                    got.extend(push_chunked(&packet[..len], &chunks, |c| parser.push(c)));
                    got.extend(parser.flush_stale());
                }
                _ => {
                    got.extend(push_chunked(packet, &chunks, |c| parser.push(c)));
                    whole.push(decoded.clone());
                }
            }
        }
        got.extend(parser.flush_stale());
        // Every whole packet comes out, in order, and nothing else. (Noise could forge a
        // packet: a header FF FF FD 00 and a matching CRC-16, odds of 2^-48 per position.)
        prop_assert_eq!(got, whole);
    }

    #[test]
    fn dxl_round_trip_and_byte_accounting(
        packets in vec(any_packet(), 0..10),
        noise in vec(vec(any::<u8>(), 0..20), 10),
    ) {
        let (bytes, expected): (Vec<Vec<u8>>, Vec<Packet>) = packets.into_iter().unzip();
        let stream = interleave(&bytes, &noise);
        let mut parser = Parser::new();
        let got = parser.push(&stream);
        prop_assert_eq!(&got, &expected);
        let packet_bytes: usize = bytes.iter().map(Vec::len).sum();
        let stats = parser.stats();
        prop_assert_eq!(
            stats.bytes_skipped as usize + packet_bytes + parser.pending(),
            stream.len()
        );
        prop_assert_eq!(stats.packets as usize, expected.len());
    }

    #[test]
    fn sensors_block_round_trips(block in vec(any::<u8>(), 172)) {
        let sensors = Sensors::decode(&block).expect("172 bytes");
        let again = Sensors::decode(&sensors.encode()).expect("172 bytes");
        prop_assert_eq!(again.encode(), sensors.encode());
        // Registered bytes survive exactly.
        let encoded = sensors.encode();
        for (address, len) in [(10usize, 4usize), (18, 2), (42, 8), (60, 24), (96, 16), (128, 16), (150, 24)] {
            prop_assert_eq!(&encoded[address - 10..address - 10 + len], &block[address - 10..address - 10 + len]);
        }
    }

    #[test]
    fn lds01_round_trips_through_noise(
        ranges_mm in vec(0u16..=3500, 360),
        speed in 0u16..=4000,
        // The LDS-01 has no confirmed checksum: noise holding its sync byte 0xFA can forge
        // a header, so this noise has none (forged headers are tested in the unit tests).
        noise in vec(vec(any::<u8>().prop_map(|b| if b == 0xFA { 0xFB } else { b }), 0..50), 60),
        chunks in vec(1usize..200, 1..6),
    ) {
        let ranges = to_m(&ranges_mm, 0.0);
        let packets: Vec<Vec<u8>> =
            lds01::encode_revolution(&ranges, speed).iter().map(|p| p.to_vec()).collect();
        let stream = interleave(&packets, &noise);
        let mut decoder = Lds01Decoder::new();
        let scans = decode_all(&mut decoder, &stream, &chunks);
        prop_assert_eq!(scans.len(), 1);
        prop_assert!(same_ranges(&scans[0], &ranges));
        prop_assert_eq!(decoder.stats().packets, 60);
        let noise_len: usize = noise.iter().map(Vec::len).sum();
        prop_assert_eq!(decoder.stats().bytes_skipped as usize, noise_len);
    }

    #[test]
    fn lds01_cut_packets_are_refused(
        ranges_mm in vec(1u16..=3500, 360),
        cut_lens in cuts(60),
        chunks in vec(1usize..200, 1..6),
    ) {
        let ranges = to_m(&ranges_mm, 0.0);
        let packets: Vec<Vec<u8>> =
            lds01::encode_revolution(&ranges, 3000).iter().map(|p| p.to_vec()).collect();
        let (stream, whole) = cut_stream(&packets, &cut_lens);
        let mut decoder = Lds01Decoder::new();
        let scans = decode_all(&mut decoder, &stream, &chunks);
        // Every whole packet is accepted, nothing else (a cut last packet stays pending).
        prop_assert_eq!(decoder.stats().packets, whole);
        for scan in &scans {
            for (got, want) in scan.iter().zip(&ranges) {
                prop_assert!(*got == 0.0 || (got - want).abs() < 1e-6);
            }
        }
    }

    #[test]
    fn lds02_round_trips_through_noise(
        // Up to the LD08's 8 m: a distance of 0x2C54 = 11348 mm holds a header (54 2C), and
        // with it, 1 time in 256, a false packet that makes the decoder refuse the real one.
        ranges_mm in vec(prop_oneof![1 => Just(0u16), 9 => 1u16..=8000], 360),
        noise in vec(lds02_noise(60), 90),
        chunks in vec(1usize..200, 1..6),
    ) {
        let options = Lds02Options { beams: 360, offset_correction: false };
        let ranges = to_m(&ranges_mm, f32::NAN);
        let mut encoder = Lds02Encoder::new(options, 2300, 360);
        let mut packets = Vec::new();
        for _ in 0..3 {
            packets.extend(encoder.encode_revolution(&ranges).iter().map(|p| p.to_vec()));
        }
        let mut stream = interleave(&packets, &noise);
        stream.extend(TAIL);
        let mut decoder = Lds02Decoder::new(options);
        let scans = decode_all(&mut decoder, &stream, &chunks);
        // The first two turns; the third waits for the next wrap.
        prop_assert_eq!(scans.len(), 2);
        for scan in &scans {
            prop_assert!(same_ranges(scan, &ranges));
        }
        prop_assert_eq!(decoder.stats().packets, 90);
    }

    #[test]
    fn lds02_cut_packets_lose_only_themselves(
        ranges_mm in vec(1u16..=8000, 360),
        cut_lens in cuts(90),
        noise in vec(lds02_noise(20), 90),
        chunks in vec(1usize..200, 1..6),
    ) {
        let mut encoder = Lds02Encoder::new(Lds02Options::default(), 2300, 360);
        let ranges = to_m(&ranges_mm, f32::NAN);
        let mut packets = Vec::new();
        for _ in 0..3 {
            packets.extend(encoder.encode_revolution(&ranges).iter().map(|p| p.to_vec()));
        }
        let (cut, whole) = cut_stream(&packets, &cut_lens);
        // Noise goes in front of the cut stream's start as well, to shift every offset.
        let mut stream = noise.concat();
        stream.extend(cut);
        stream.extend(TAIL);
        let mut decoder = Lds02Decoder::default();
        decode_all(&mut decoder, &stream, &chunks);
        prop_assert_eq!(decoder.stats().packets, whole);
    }

    #[test]
    fn lds03_round_trips_through_noise(
        ranges_mm in vec(prop_oneof![1 => Just(0u16), 9 => 1u16..=16383], 360),
        noise in vec(vec(any::<u8>(), 0..60), 20),
        chunks in vec(1usize..200, 1..6),
    ) {
        let ranges = to_m(&ranges_mm, f32::NAN);
        let encoder = Lds03Encoder::new(360, 60);
        let mut packets = Vec::new();
        for _ in 0..2 {
            packets.extend(encoder.encode_revolution(&ranges));
        }
        let mut stream = interleave(&packets, &noise);
        stream.extend(TAIL);
        let mut decoder = Lds03Decoder::default();
        let scans = decode_all(&mut decoder, &stream, &chunks);
        prop_assert_eq!(scans.len(), 1);
        prop_assert!(same_ranges(&scans[0], &ranges));
        prop_assert_eq!(decoder.stats().packets, 20);
    }

    #[test]
    fn lds03_cut_packets_lose_only_themselves(
        ranges_mm in vec(1u16..=16383, 360),
        cut_lens in cuts(30),
        chunks in vec(1usize..200, 1..6),
    ) {
        let ranges = to_m(&ranges_mm, f32::NAN);
        let encoder = Lds03Encoder::new(360, 60);
        let mut packets = Vec::new();
        for _ in 0..3 {
            packets.extend(encoder.encode_revolution(&ranges));
        }
        let (mut stream, whole) = cut_stream(&packets, &cut_lens);
        stream.extend(TAIL);
        let mut decoder = Lds03Decoder::default();
        decode_all(&mut decoder, &stream, &chunks);
        prop_assert_eq!(decoder.stats().packets, whole);
    }
}
