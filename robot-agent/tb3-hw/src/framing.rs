//! Framing packets out of a byte stream, shared by the DYNAMIXEL parser and the three LiDAR
//! decoders: each keeps a buffer of received bytes and says how one step frames the packet at
//! a position; the loop over the buffer, the search for the next header and the count of
//! skipped bytes are here.

/// One framing step's outcome.
pub(crate) enum Step<P> {
    Packet(P),
    /// Bytes that are not a packet were skipped (and counted).
    Skipped,
    /// The rest of the buffer does not yet hold a whole packet.
    NeedMore,
}

/// A streaming framer over its own buffer.
pub(crate) trait Framing {
    type Packet;
    /// The bytes received and not yet framed.
    fn buffer(&mut self) -> &mut Vec<u8>;
    /// Adds `count` to the framer's count of skipped bytes.
    fn count_skipped(&mut self, count: usize);
    /// Frames what starts at `pos` in the buffer, moving `pos` past what it used.
    fn step(&mut self, pos: &mut usize) -> Step<Self::Packet>;

    /// Moves `pos` past `count` bytes that are not a packet, and counts them.
    fn skip(&mut self, pos: &mut usize, count: usize) {
        *pos += count;
        self.count_skipped(count);
    }

    /// The first part of a step: `None` when a header (`width` bytes that `is_header`)
    /// opens the bytes at `pos`, else the step's outcome with the bytes before the next
    /// header skipped. With no header there, the longest tail that `may_open` one (a
    /// proper prefix of a header) is kept for the bytes still to come.
    fn seek_header(
        &mut self,
        pos: &mut usize,
        width: usize,
        is_header: impl Fn(&[u8]) -> bool,
        may_open: impl Fn(&[u8]) -> bool,
    ) -> Option<Step<Self::Packet>> {
        let rest = &self.buffer()[*pos..];
        let (len, header_at) = (rest.len(), rest.windows(width).position(&is_header));
        // Only wanted when no header was found: not worked out on every packet.
        let keep = match header_at {
            Some(_) => 0,
            None => (1..width.min(len + 1))
                .rev()
                .find(|&n| may_open(&rest[len - n..]))
                .unwrap_or(0),
        };
        match header_at {
            Some(0) => None,
            Some(offset) => {
                self.skip(pos, offset);
                Some(Step::Skipped)
            }
            None => {
                self.skip(pos, len - keep);
                Some(Step::NeedMore)
            }
        }
    }

    /// Feeds `bytes` and returns the packets they complete, in order.
    fn frames(&mut self, bytes: &[u8]) -> Vec<Self::Packet> {
        self.buffer().extend_from_slice(bytes);
        let mut packets = Vec::new();
        let mut pos = 0usize;
        loop {
            match self.step(&mut pos) {
                Step::Packet(packet) => packets.push(packet),
                Step::Skipped => {}
                Step::NeedMore => break,
            }
        }
        self.buffer().drain(..pos);
        packets
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Packets `AB n`: a two-byte header and one byte of payload.
    #[derive(Default)]
    struct Abn {
        buf: Vec<u8>,
        skipped: usize,
    }

    impl Framing for Abn {
        type Packet = u8;

        fn buffer(&mut self) -> &mut Vec<u8> {
            &mut self.buf
        }

        fn count_skipped(&mut self, count: usize) {
            self.skipped += count;
        }

        fn step(&mut self, pos: &mut usize) -> Step<u8> {
            if let Some(step) = self.seek_header(pos, 2, |w| w == b"AB", |t| t == b"A") {
                return step;
            }
            match self.buf.get(*pos + 2) {
                Some(&n) => {
                    *pos += 3;
                    Step::Packet(n)
                }
                None => Step::NeedMore,
            }
        }
    }

    #[test]
    fn packets_are_framed_across_pushes_and_noise_is_counted() {
        let mut f = Abn::default();
        assert_eq!(f.frames(b"xxAB1zA"), [b'1']);
        // "zA": z skipped, A kept as the possible start of a header.
        assert_eq!((f.skipped, f.buf.as_slice()), (3, &b"A"[..]));
        assert_eq!(f.frames(b"B2AB"), [b'2']);
        assert_eq!(f.frames(b"3"), [b'3']);
        assert_eq!(f.frames(b"qqq"), Vec::<u8>::new());
        assert_eq!((f.skipped, f.buf.len()), (6, 0));
    }
}
