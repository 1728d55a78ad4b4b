//! The mutations: what a noisy serial line, a flipped bit on Wi-Fi, a truncated file, a
//! splice of two frames or a hand-edited settings file does to real inputs, stacked one to
//! four at a time.

use rand::{Rng, RngCore};

/// Integers that break length prefixes, counters and varints: zero, one, the edges of each
/// width, and a little past them.
const INTERESTING_U64: [u64; 12] = [
    0,
    1,
    0x7f,
    0x80,
    0xff,
    0xffff,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_ffff,
    0x1_0000_0000,
    i64::MAX as u64,
    u64::MAX,
];

/// Numbers a hand-edited text file can hold that a parser must refuse or survive.
const INTERESTING_NUMBERS: [&str; 14] = [
    "0",
    "-0",
    "-1",
    "1e309",
    "-1e309",
    "nan",
    "inf",
    "-inf",
    "1e-320",
    "4294967296",
    "18446744073709551616",
    "99999999999999999999999999",
    "0.000000000000000000001",
    "9007199254740993",
];

/// How the inputs of one target are mutated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grammar {
    /// Bytes: flips, interesting integers, truncation, insertion, repeats, splices.
    Binary,
    /// Text as well: numbers replaced by extreme ones, lines dropped, repeated and swapped.
    Text,
}

/// `input` mutated by one to four stacked mutations, at most `max_len` bytes; `other` is
/// another input of the corpus to splice with.
pub fn mutate(
    rng: &mut impl RngCore,
    input: &[u8],
    other: &[u8],
    grammar: Grammar,
    max_len: usize,
) -> Vec<u8> {
    let mut out = input.to_vec();
    let stacked = 1 + rng.random_range(0..4);
    for _ in 0..stacked {
        let kinds = match grammar {
            Grammar::Binary => 8,
            Grammar::Text => 11,
        };
        match rng.random_range(0..kinds) {
            0 => flip_bits(rng, &mut out),
            1 => set_byte(rng, &mut out),
            2 => set_integer(rng, &mut out),
            3 => truncate(rng, &mut out),
            4 => delete_range(rng, &mut out),
            5 => insert_bytes(rng, &mut out),
            6 => repeat_range(rng, &mut out),
            7 => splice(rng, &mut out, other),
            8 => replace_number(rng, &mut out),
            9 => drop_or_repeat_line(rng, &mut out),
            _ => swap_lines(rng, &mut out),
        }
        out.truncate(max_len);
    }
    out
}

/// An index into a buffer of `len` bytes (`len` > 0).
fn at(rng: &mut impl RngCore, len: usize) -> usize {
    rng.random_range(0..len)
}

fn flip_bits(rng: &mut impl RngCore, out: &mut [u8]) {
    if out.is_empty() {
        return;
    }
    for _ in 0..1 + rng.random_range(0..8) {
        let i = at(rng, out.len());
        out[i] ^= 1 << rng.random_range(0..8);
    }
}

fn set_byte(rng: &mut impl RngCore, out: &mut [u8]) {
    if out.is_empty() {
        return;
    }
    let i = at(rng, out.len());
    out[i] = match rng.random_range(0..6) {
        0 => 0x00,
        1 => 0xff,
        2 => 0x7f,
        3 => 0x80,
        _ => rng.random(),
    };
}

/// 1, 2, 4 or 8 bytes at a random place set to an interesting integer, either byte order.
fn set_integer(rng: &mut impl RngCore, out: &mut [u8]) {
    let width = 1usize << rng.random_range(0..4);
    if out.len() < width {
        return;
    }
    let i = at(rng, out.len() - width + 1);
    let value = INTERESTING_U64[rng.random_range(0..INTERESTING_U64.len())];
    let bytes = if rng.random() {
        value.to_le_bytes()
    } else {
        value.to_be_bytes()
    };
    let bytes = if rng.random() {
        &bytes[..width]
    } else {
        &bytes[8 - width..]
    };
    out[i..i + width].copy_from_slice(bytes);
}

fn truncate(rng: &mut impl RngCore, out: &mut Vec<u8>) {
    let keep = rng.random_range(0..=out.len());
    out.truncate(keep);
}

fn delete_range(rng: &mut impl RngCore, out: &mut Vec<u8>) {
    if out.is_empty() {
        return;
    }
    let start = at(rng, out.len());
    let end = (start + 1 + rng.random_range(0..64)).min(out.len());
    out.drain(start..end);
}

/// Random bytes, or a run of 0xff (an endless varint), inserted somewhere.
fn insert_bytes(rng: &mut impl RngCore, out: &mut Vec<u8>) {
    let i = rng.random_range(0..=out.len());
    let n = 1 + rng.random_range(0..64);
    let fill: Vec<u8> = if rng.random_range(0..4) == 0 {
        vec![0xff; n]
    } else {
        (0..n).map(|_| rng.random()).collect()
    };
    out.splice(i..i, fill);
}

/// A stretch repeated up to eight times in place: a packet sent twice, a list that grows.
fn repeat_range(rng: &mut impl RngCore, out: &mut Vec<u8>) {
    if out.is_empty() {
        return;
    }
    let start = at(rng, out.len());
    let end = (start + 1 + rng.random_range(0..256)).min(out.len());
    let chunk = out[start..end].to_vec();
    for _ in 0..1 + rng.random_range(0..8) {
        out.splice(end..end, chunk.iter().copied());
    }
}

/// The start of this input and the end of another: two frames cut into each other.
fn splice(rng: &mut impl RngCore, out: &mut Vec<u8>, other: &[u8]) {
    let cut = rng.random_range(0..=out.len());
    let from = rng.random_range(0..=other.len());
    out.truncate(cut);
    out.extend_from_slice(&other[from..]);
}

/// A number in the text replaced by an extreme one.
fn replace_number(rng: &mut impl RngCore, out: &mut Vec<u8>) {
    let starts: Vec<usize> = (0..out.len())
        .filter(|&i| out[i].is_ascii_digit() && (i == 0 || !out[i - 1].is_ascii_digit()))
        .collect();
    if starts.is_empty() {
        return;
    }
    let start = starts[at(rng, starts.len())];
    let end = (start..out.len())
        .find(|&i| !(out[i].is_ascii_digit() || out[i] == b'.' || out[i] == b'e'))
        .unwrap_or(out.len());
    let number = INTERESTING_NUMBERS[rng.random_range(0..INTERESTING_NUMBERS.len())];
    out.splice(start..end, number.bytes());
}

/// The byte ranges of the lines, newlines included.
fn lines(out: &[u8]) -> Vec<(usize, usize)> {
    let mut spans = Vec::new();
    let mut start = 0;
    for (i, &b) in out.iter().enumerate() {
        if b == b'\n' {
            spans.push((start, i + 1));
            start = i + 1;
        }
    }
    if start < out.len() {
        spans.push((start, out.len()));
    }
    spans
}

fn drop_or_repeat_line(rng: &mut impl RngCore, out: &mut Vec<u8>) {
    let spans = lines(out);
    if spans.is_empty() {
        return;
    }
    let (start, end) = spans[at(rng, spans.len())];
    if rng.random() {
        out.drain(start..end);
    } else {
        let line = out[start..end].to_vec();
        out.splice(end..end, line);
    }
}

fn swap_lines(rng: &mut impl RngCore, out: &mut Vec<u8>) {
    let spans = lines(out);
    if spans.len() < 2 {
        return;
    }
    let i = at(rng, spans.len() - 1);
    let (a, b) = (spans[i], spans[i + 1]);
    let first = out[a.0..a.1].to_vec();
    let second = out[b.0..b.1].to_vec();
    let swapped: Vec<u8> = second.into_iter().chain(first).collect();
    out.splice(a.0..b.1, swapped);
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn mutations_change_inputs_stay_bounded_and_repeat_from_a_seed() {
        let input = b"[a]\nx = 12.5\ny = 3\n".to_vec();
        let draw = |seed| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            (0..2000)
                .map(|_| mutate(&mut rng, &input, b"other", Grammar::Text, 64))
                .collect::<Vec<_>>()
        };
        let a = draw(7);
        assert_eq!(a, draw(7), "the same seed draws the same inputs");
        assert_ne!(a, draw(8));
        assert!(a.iter().all(|m| m.len() <= 64));
        let changed = a.iter().filter(|m| **m != input).count();
        assert!(changed > 1800, "{changed} of 2000 changed");
        // Every kind shows up: some shorter, some longer, some with an extreme number.
        assert!(a.iter().any(|m| m.len() < input.len()));
        assert!(a.iter().any(|m| m.len() > input.len()));
        assert!(a
            .iter()
            .any(|m| String::from_utf8_lossy(m).contains("1e309")));
    }

    #[test]
    fn line_edits_keep_the_other_lines_whole() {
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut text = b"one\ntwo\nthree\n".to_vec();
        swap_lines(&mut rng, &mut text);
        let mut got: Vec<&[u8]> = text.split(|&b| b == b'\n').collect();
        got.sort();
        assert_eq!(got, [&b""[..], b"one", b"three", b"two"]);
    }
}
