//! XCDR1 ("plain CDR") little-endian, the payload format of ROS 2 samples on both rmw_zenoh and
//! zenoh-bridge-ros2dds.
//!
//! A payload is the 4-byte encapsulation header `00 01 00 00` (CDR_LE, options zero) followed by
//! the message body. Every primitive is aligned to its own size (1, 2, 4 or 8) counted from the
//! first byte after the header, with padding bytes in between. A string is a `u32` length that
//! counts the NUL terminator, then the bytes, then the NUL. A sequence is a `u32` element count
//! then the elements; a fixed-size array is the elements alone. Nested structs are inlined.
//!
//! The reader is strict: it refuses anything but CDR_LE, names the field it was reading when
//! the data ran out, refuses sequence counts that cannot fit in the bytes left, strings without
//! their NUL or not UTF-8, and more than 3 bytes after the message (a writer may pad the body to
//! a multiple of 4; rosbags does not). It never panics, whatever the input. Padding bytes are
//! not checked: XCDR1 does not say what they hold.

use thiserror::Error;

/// The encapsulation header of a little-endian XCDR1 payload: representation id CDR_LE (`00 01`)
/// then two option bytes, written as zero.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// Bytes a writer may leave after the message body to pad it to a multiple of 4.
pub const MAX_TRAILING_PADDING: usize = 3;

/// Why a payload was refused. Field names are the ROS field paths, e.g. `header.frame_id`.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum CdrError {
    /// Fewer than 4 bytes: not even the encapsulation header.
    #[error("payload of {len} bytes is shorter than the 4-byte encapsulation header")]
    MissingHeader { len: usize },
    /// The representation id is not CDR_LE (big-endian, parameter-list or XCDR2 encodings).
    #[error(
        "encapsulation {kind} (id {id0:02x} {id1:02x}) refused: only CDR_LE (00 01, XCDR1 \
         little-endian) is supported",
        id0 = id[0],
        id1 = id[1]
    )]
    UnsupportedEncapsulation { id: [u8; 2], kind: &'static str },
    /// Option bits that XTypes reserves (all but the 2 padding-count bits) are set.
    #[error("encapsulation options {options:02x?} have reserved bits set")]
    ReservedOptions { options: [u8; 2] },
    /// The data ended inside `field`.
    #[error(
        "truncated at {field}: needs {needed} bytes at body offset {offset}, only {available} left"
    )]
    Truncated {
        field: &'static str,
        offset: usize,
        needed: usize,
        available: usize,
    },
    /// A sequence or string claims more elements than the bytes left could hold.
    #[error(
        "{field} claims {count} elements of at least {element_size} bytes, only {available} \
         bytes left"
    )]
    AbsurdLength {
        field: &'static str,
        count: u32,
        element_size: usize,
        available: usize,
    },
    /// A string whose length is 0 or whose last byte is not NUL.
    #[error("string {field} is not NUL-terminated")]
    StringWithoutNul { field: &'static str },
    /// A string whose bytes are not UTF-8.
    #[error("string {field} is not UTF-8")]
    StringNotUtf8 { field: &'static str },
    /// More than [`MAX_TRAILING_PADDING`] bytes after the message.
    #[error("{count} bytes after the end of the message (at most 3 bytes of padding allowed)")]
    TrailingBytes { count: usize },
}

/// The name of an encapsulation representation id, for the error message.
fn encapsulation_kind(id: [u8; 2]) -> &'static str {
    match id {
        [0x00, 0x00] => "CDR_BE (big-endian)",
        [0x00, 0x01] => "CDR_LE",
        [0x00, 0x02] => "PL_CDR_BE (parameter list, big-endian)",
        [0x00, 0x03] => "PL_CDR_LE (parameter list)",
        [0x00, 0x06] => "CDR2_BE (XCDR2, big-endian)",
        [0x00, 0x07] => "CDR2_LE (XCDR2)",
        [0x00, 0x08] => "D_CDR2_BE (delimited XCDR2, big-endian)",
        [0x00, 0x09] => "D_CDR2_LE (delimited XCDR2)",
        [0x00, 0x0a] => "PL_CDR2_BE (parameter list XCDR2, big-endian)",
        [0x00, 0x0b] => "PL_CDR2_LE (parameter list XCDR2)",
        _ => "unknown",
    }
}

/// Builds one XCDR1 little-endian payload, header included.
#[derive(Debug, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl Default for CdrWriter {
    fn default() -> Self {
        Self::new()
    }
}

impl CdrWriter {
    /// A payload holding only the encapsulation header.
    pub fn new() -> Self {
        Self::with_capacity(0)
    }

    /// As [`CdrWriter::new`], with room for `body_bytes` after the header.
    pub fn with_capacity(body_bytes: usize) -> Self {
        let mut buf = Vec::with_capacity(CDR_LE_HEADER.len() + body_bytes);
        buf.extend_from_slice(&CDR_LE_HEADER);
        Self { buf }
    }

    /// Zero padding up to the next multiple of `size`, counted from the end of the header.
    fn align(&mut self, size: usize) {
        let body = self.buf.len() - CDR_LE_HEADER.len();
        let pad = (size - body % size) % size;
        self.buf.resize(self.buf.len() + pad, 0);
    }

    pub fn write_u8(&mut self, v: u8) {
        self.buf.push(v);
    }

    pub fn write_u16(&mut self, v: u16) {
        self.align(2);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn write_u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn write_i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn write_u64(&mut self, v: u64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn write_f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    pub fn write_f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }

    /// A sequence or string length. Lengths beyond `u32::MAX` cannot be expressed in CDR; the
    /// messages here are far below that (a LaserScan is 4 bytes a beam), so it saturates rather
    /// than failing.
    /// A sequence's element count (or a string's length), as a `u32`.
    pub fn write_len(&mut self, len: usize) {
        self.write_u32(u32::try_from(len).unwrap_or(u32::MAX));
    }

    /// A string: length counting the NUL, the bytes, the NUL.
    pub fn write_string(&mut self, s: &str) {
        self.write_len(s.len() + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }

    /// A `float32[]`: count, then the values.
    pub fn write_f32_sequence(&mut self, values: &[f32]) {
        self.write_len(values.len());
        for &v in values {
            self.write_f32(v);
        }
    }

    /// A `uint8[]`: count, then the bytes.
    pub fn write_u8_sequence(&mut self, values: &[u8]) {
        self.write_len(values.len());
        self.buf.extend_from_slice(values);
    }

    /// A `bool`: one byte, 0 or 1.
    pub fn write_bool(&mut self, v: bool) {
        self.write_u8(u8::from(v));
    }

    /// A `float64[N]`: the values alone, no count.
    pub fn write_f64_array(&mut self, values: &[f64]) {
        for &v in values {
            self.write_f64(v);
        }
    }

    /// The payload, header included. No trailing padding is added, as rosbags and the ROS 2
    /// serializers leave the body at its natural length.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// Reads one XCDR1 little-endian payload; see the module docs for what it refuses.
#[derive(Debug, Clone)]
pub struct CdrReader<'a> {
    /// The body: everything after the encapsulation header.
    body: &'a [u8],
    /// Next byte to read in `body`.
    pos: usize,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header and starts reading the body after it.
    pub fn new(payload: &'a [u8]) -> Result<Self, CdrError> {
        let Some((header, body)) = payload.split_first_chunk::<4>() else {
            return Err(CdrError::MissingHeader { len: payload.len() });
        };
        let id = [header[0], header[1]];
        if id != [CDR_LE_HEADER[0], CDR_LE_HEADER[1]] {
            return Err(CdrError::UnsupportedEncapsulation {
                id,
                kind: encapsulation_kind(id),
            });
        }
        // XTypes 7.6.3.1.2: the two low bits of the last option byte may carry the number of
        // padding bytes at the end; the rest is reserved and must be zero.
        let options = [header[2], header[3]];
        if options[0] != 0 || options[1] & !0b11 != 0 {
            return Err(CdrError::ReservedOptions { options });
        }
        Ok(Self { body, pos: 0 })
    }

    /// Body bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.body.len().saturating_sub(self.pos)
    }

    /// Skips padding to the next multiple of `size`, then takes `N` bytes for `field`.
    fn take<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], CdrError> {
        let pad = (N - self.pos % N) % N;
        let start = self.pos.saturating_add(pad);
        let bytes = self
            .body
            .get(start..)
            .and_then(|rest| rest.first_chunk::<N>())
            .ok_or(CdrError::Truncated {
                field,
                offset: start,
                needed: N,
                available: self.body.len().saturating_sub(start),
            })?;
        self.pos = start + N;
        Ok(*bytes)
    }

    pub fn read_u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        self.take::<1>(field).map(u8::from_le_bytes)
    }

    pub fn read_u16(&mut self, field: &'static str) -> Result<u16, CdrError> {
        self.take::<2>(field).map(u16::from_le_bytes)
    }

    pub fn read_u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        self.take::<4>(field).map(u32::from_le_bytes)
    }

    pub fn read_i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        self.take::<4>(field).map(i32::from_le_bytes)
    }

    pub fn read_u64(&mut self, field: &'static str) -> Result<u64, CdrError> {
        self.take::<8>(field).map(u64::from_le_bytes)
    }

    pub fn read_f32(&mut self, field: &'static str) -> Result<f32, CdrError> {
        self.take::<4>(field).map(f32::from_le_bytes)
    }

    pub fn read_f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        self.take::<8>(field).map(f64::from_le_bytes)
    }

    /// A sequence or string count, refused when `count` elements of at least `element_size`
    /// bytes cannot fit in what is left, so a corrupt count never drives a large allocation.
    pub fn read_len(
        &mut self,
        field: &'static str,
        element_size: usize,
    ) -> Result<usize, CdrError> {
        let count = self.read_u32(field)?;
        let available = self.remaining();
        usize::try_from(count)
            .ok()
            .filter(|&n| {
                n.checked_mul(element_size)
                    .is_some_and(|bytes| bytes <= available)
            })
            .ok_or(CdrError::AbsurdLength {
                field,
                count,
                element_size,
                available,
            })
    }

    /// A string: length counting the NUL, the bytes, the NUL. Interior NULs are kept, as the
    /// ROS 2 C++ serializers keep them.
    pub fn read_string(&mut self, field: &'static str) -> Result<String, CdrError> {
        let len = self.read_len(field, 1)?;
        // read_len checked that `len` bytes are there.
        let bytes = self
            .body
            .get(self.pos..self.pos + len)
            .ok_or(CdrError::Truncated {
                field,
                offset: self.pos,
                needed: len,
                available: self.remaining(),
            })?;
        let Some((&0, text)) = bytes.split_last() else {
            return Err(CdrError::StringWithoutNul { field });
        };
        let text = std::str::from_utf8(text).map_err(|_| CdrError::StringNotUtf8 { field })?;
        self.pos += len;
        Ok(text.to_owned())
    }

    /// A `float32[]`: count, then the values.
    pub fn read_f32_sequence(&mut self, field: &'static str) -> Result<Vec<f32>, CdrError> {
        let n = self.read_len(field, 4)?;
        let mut values = Vec::with_capacity(n);
        for _ in 0..n {
            values.push(self.read_f32(field)?);
        }
        Ok(values)
    }

    /// A `uint8[]`: count, then the bytes.
    pub fn read_u8_sequence(&mut self, field: &'static str) -> Result<Vec<u8>, CdrError> {
        let n = self.read_len(field, 1)?;
        let mut values = Vec::with_capacity(n);
        for _ in 0..n {
            values.push(self.read_u8(field)?);
        }
        Ok(values)
    }

    /// A `bool`: any byte but 0 is true, as the ROS 2 deserializers read it.
    pub fn read_bool(&mut self, field: &'static str) -> Result<bool, CdrError> {
        Ok(self.read_u8(field)? != 0)
    }

    /// A `float64[N]`: the values alone, no count.
    pub fn read_f64_array<const N: usize>(
        &mut self,
        field: &'static str,
    ) -> Result<[f64; N], CdrError> {
        let mut values = [0.0; N];
        for v in &mut values {
            *v = self.read_f64(field)?;
        }
        Ok(values)
    }

    /// Ends the message: at most [`MAX_TRAILING_PADDING`] bytes may be left.
    pub fn finish(self) -> Result<(), CdrError> {
        match self.remaining() {
            count if count > MAX_TRAILING_PADDING => Err(CdrError::TrailingBytes { count }),
            _ => Ok(()),
        }
    }
}

/// A message type with one CDR layout: `write` and `read` give the body field by field, and
/// `encode` / `decode` wrap them with the header and the end-of-message check.
pub trait CdrMessage: Sized {
    /// The ROS type name, e.g. `sensor_msgs/msg/LaserScan`.
    const TYPE_NAME: &'static str;

    /// Appends the fields, in ROS order.
    fn write(&self, w: &mut CdrWriter);

    /// Reads the fields, in ROS order.
    fn read(r: &mut CdrReader<'_>) -> Result<Self, CdrError>;

    /// The whole payload, header included.
    fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write(&mut w);
        w.finish()
    }

    /// One whole payload: header, the message, at most 3 bytes of padding.
    fn decode(payload: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(payload)?;
        let msg = Self::read(&mut r)?;
        r.finish()?;
        Ok(msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn body(payload: &[u8]) -> &[u8] {
        payload.get(4..).expect("payload has a header")
    }

    #[test]
    fn alignment_counts_from_the_end_of_the_header() {
        let mut w = CdrWriter::new();
        w.write_u8(7);
        w.write_u16(0x0102);
        w.write_f64(1.0);
        w.write_u8(9);
        w.write_u32(3);
        let bytes = w.finish();
        assert_eq!(bytes.get(..4), Some(&CDR_LE_HEADER[..]));
        let mut expected = vec![7, 0, 2, 1, 0, 0, 0, 0];
        expected.extend_from_slice(&1.0f64.to_le_bytes());
        expected.extend_from_slice(&[9, 0, 0, 0, 3, 0, 0, 0]);
        assert_eq!(body(&bytes), &expected[..]);

        let mut r = CdrReader::new(&bytes).expect("header");
        assert_eq!(r.read_u8("a"), Ok(7));
        assert_eq!(r.read_u16("b"), Ok(0x0102));
        assert_eq!(r.read_f64("c"), Ok(1.0));
        assert_eq!(r.read_u8("d"), Ok(9));
        assert_eq!(r.read_u32("e"), Ok(3));
        assert_eq!(r.finish(), Ok(()));
    }

    #[test]
    fn strings_count_their_nul() {
        let mut w = CdrWriter::new();
        w.write_string("");
        w.write_string("odom");
        let bytes = w.finish();
        assert_eq!(
            body(&bytes),
            &[1, 0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, b'o', b'd', b'o', b'm', 0][..]
        );
        let mut r = CdrReader::new(&bytes).expect("header");
        assert_eq!(r.read_string("a").as_deref(), Ok(""));
        assert_eq!(r.read_string("b").as_deref(), Ok("odom"));
        // 17 body bytes: the 3 a writer might pad with are allowed, none are here.
        assert_eq!(r.finish(), Ok(()));
    }

    #[test]
    fn other_encapsulations_are_refused_by_name() {
        let be = CdrReader::new(&[0, 0, 0, 0]).expect_err("big-endian");
        assert!(matches!(
            be,
            CdrError::UnsupportedEncapsulation { id: [0, 0], .. }
        ));
        assert!(be.to_string().contains("big-endian"), "{be}");
        let xcdr2 = CdrReader::new(&[0, 7, 0, 0]).expect_err("XCDR2");
        assert!(xcdr2.to_string().contains("CDR2_LE"), "{xcdr2}");
        assert!(matches!(
            CdrReader::new(&[0, 1, 0]),
            Err(CdrError::MissingHeader { len: 3 })
        ));
        assert!(matches!(
            CdrReader::new(&[0, 1, 0x80, 0]),
            Err(CdrError::ReservedOptions { .. })
        ));
        // The padding-count bits are allowed.
        assert!(CdrReader::new(&[0, 1, 0, 3]).is_ok());
    }

    #[test]
    fn truncation_names_the_field() {
        let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 2, 3]).expect("header");
        assert_eq!(
            r.read_u32("header.stamp.sec"),
            Err(CdrError::Truncated {
                field: "header.stamp.sec",
                offset: 0,
                needed: 4,
                available: 3
            })
        );
    }

    #[test]
    fn absurd_sequence_lengths_are_refused_before_allocating() {
        let payload = [0, 1, 0, 0, 0xff, 0xff, 0xff, 0xff, 0, 0, 0, 0];
        let mut r = CdrReader::new(&payload).expect("header");
        assert!(matches!(
            r.read_f32_sequence("ranges"),
            Err(CdrError::AbsurdLength {
                field: "ranges",
                count: u32::MAX,
                ..
            })
        ));
        // Two f32s claimed, one present.
        let payload = [0, 1, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0];
        let mut r = CdrReader::new(&payload).expect("header");
        assert!(matches!(
            r.read_f32_sequence("ranges"),
            Err(CdrError::AbsurdLength { count: 2, .. })
        ));
    }

    #[test]
    fn bad_strings_are_refused() {
        let no_nul = [0, 1, 0, 0, 2, 0, 0, 0, b'a', b'b'];
        let mut r = CdrReader::new(&no_nul).expect("header");
        assert_eq!(
            r.read_string("frame_id"),
            Err(CdrError::StringWithoutNul { field: "frame_id" })
        );
        let zero_len = [0, 1, 0, 0, 0, 0, 0, 0];
        let mut r = CdrReader::new(&zero_len).expect("header");
        assert_eq!(
            r.read_string("frame_id"),
            Err(CdrError::StringWithoutNul { field: "frame_id" })
        );
        let not_utf8 = [0, 1, 0, 0, 2, 0, 0, 0, 0xff, 0];
        let mut r = CdrReader::new(&not_utf8).expect("header");
        assert_eq!(
            r.read_string("frame_id"),
            Err(CdrError::StringNotUtf8 { field: "frame_id" })
        );
    }

    #[test]
    fn at_most_three_trailing_bytes() {
        let mut payload = vec![0, 1, 0, 0, 5, 0, 0, 0];
        for extra in 0..=4 {
            let mut r = CdrReader::new(&payload).expect("header");
            assert_eq!(r.read_u32("x"), Ok(5));
            let result = r.finish();
            if extra <= 3 {
                assert_eq!(result, Ok(()), "{extra} trailing bytes");
            } else {
                assert_eq!(result, Err(CdrError::TrailingBytes { count: 4 }));
            }
            payload.push(0);
        }
    }
}
