//! A small deterministic random byte source for the fault injectors (xorshift64*): noise
//! bytes need no statistical quality, only variety and repeatability for a seed.

/// xorshift64* (Vigna, "An experimental exploration of Marsaglia's xorshift generators").
#[derive(Clone, Debug)]
pub(crate) struct NoiseRng {
    state: u64,
}

impl NoiseRng {
    /// A generator for `seed`; `salt` tells the emulator's streams apart.
    pub(crate) fn new(seed: u64, salt: u64) -> Self {
        // The state must not be zero; mixing in an odd constant guarantees variety.
        let state = (seed ^ salt).wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        Self { state }
    }

    pub(crate) fn next_u64(&mut self) -> u64 {
        let mut x = self.state;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.state = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// A number in `0..n` (0 when `n` is 0).
    pub(crate) fn below(&mut self, n: usize) -> usize {
        if n == 0 {
            0
        } else {
            (self.next_u64() % n as u64) as usize
        }
    }

    /// `count` random bytes.
    pub(crate) fn bytes(&mut self, count: usize) -> Vec<u8> {
        (0..count).map(|_| (self.next_u64() >> 56) as u8).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn repeatable_and_varied() {
        let a = NoiseRng::new(7, 1).bytes(64);
        assert_eq!(a, NoiseRng::new(7, 1).bytes(64));
        assert_ne!(a, NoiseRng::new(7, 2).bytes(64));
        let distinct: std::collections::HashSet<u8> = a.iter().copied().collect();
        assert!(distinct.len() > 20);
    }
}
