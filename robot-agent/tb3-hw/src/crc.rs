//! The two CRCs the TurtleBot3 links use, both table-driven with tables built at compile time.
//!
//! - CRC-16/BUYPASS (polynomial 0x8005, initial value 0, no reflection, no final XOR) protects
//!   DYNAMIXEL Protocol 2.0 packets (DynamixelSDK `protocol2_packet_handler.cpp`, the table at
//!   `:143-192`).
//! - The LDS-02 (LD08) CRC-8 (polynomial 0x4D, initial value 0, no reflection, no final XOR)
//!   protects each 47-byte LiDAR packet (ld08_driver `src/lipkg.cpp:33-57,116-122`).

/// CRC-16/BUYPASS polynomial, most significant bit first.
const POLY_16: u16 = 0x8005;
/// LDS-02 CRC-8 polynomial, most significant bit first.
const POLY_8: u8 = 0x4D;

/// The CRC-16 of each byte value, for a byte-at-a-time update.
const TABLE_16: [u16; 256] = table_16();
/// The CRC-8 of each byte value.
const TABLE_8: [u8; 256] = table_8();

const fn table_16() -> [u16; 256] {
    let mut table = [0u16; 256];
    let mut byte = 0;
    while byte < 256 {
        let mut crc = (byte as u16) << 8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ POLY_16
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[byte] = crc;
        byte += 1;
    }
    table
}

const fn table_8() -> [u8; 256] {
    let mut table = [0u8; 256];
    let mut byte = 0;
    while byte < 256 {
        let mut crc = byte as u8;
        let mut bit = 0;
        while bit < 8 {
            crc = if crc & 0x80 != 0 {
                (crc << 1) ^ POLY_8
            } else {
                crc << 1
            };
            bit += 1;
        }
        table[byte] = crc;
        byte += 1;
    }
    table
}

/// Continues a CRC-16/BUYPASS over more bytes (start from 0 for a fresh CRC).
pub fn crc16_update(mut crc: u16, data: &[u8]) -> u16 {
    for &byte in data {
        let index = usize::from((crc >> 8) as u8 ^ byte);
        crc = (crc << 8) ^ TABLE_16[index];
    }
    crc
}

/// CRC-16/BUYPASS of `data`, as DYNAMIXEL Protocol 2.0 computes it.
pub fn crc16_buypass(data: &[u8]) -> u16 {
    crc16_update(0, data)
}

/// The LDS-02 CRC-8 of `data` (the first 46 bytes of a packet).
pub fn crc8_lds02(data: &[u8]) -> u8 {
    data.iter()
        .fold(0u8, |crc, &byte| TABLE_8[usize::from(crc ^ byte)])
}

/// Bitwise forms of both CRCs, independent of the tables: the tests' reference.
#[cfg(test)]
pub(crate) mod bitwise {
    /// CRC-16/BUYPASS, bit by bit.
    pub(crate) fn crc16(data: &[u8]) -> u16 {
        let mut crc = 0u16;
        for &byte in data {
            crc ^= u16::from(byte) << 8;
            for _ in 0..8 {
                crc = if crc & 0x8000 != 0 {
                    (crc << 1) ^ 0x8005
                } else {
                    crc << 1
                };
            }
        }
        crc
    }

    /// The LDS-02 CRC-8 (poly 0x4D, init 0), bit by bit.
    pub(crate) fn crc8(data: &[u8]) -> u8 {
        let mut crc = 0u8;
        for &byte in data {
            crc ^= byte;
            for _ in 0..8 {
                crc = if crc & 0x80 != 0 {
                    (crc << 1) ^ 0x4D
                } else {
                    crc << 1
                };
            }
        }
        crc
    }
}

#[cfg(test)]
mod tests {
    use super::bitwise::{crc16 as bitwise_16, crc8 as bitwise_8};
    use super::*;

    #[test]
    fn crc16_check_value_is_buypass() {
        // The catalogued check value of CRC-16/BUYPASS (a.k.a. CRC-16/UMTS).
        assert_eq!(crc16_buypass(b"123456789"), 0xFEE8);
        assert_eq!(crc16_buypass(b""), 0);
    }

    #[test]
    fn crc16_update_is_incremental() {
        let whole = crc16_buypass(b"123456789");
        let split = crc16_update(crc16_buypass(b"1234"), b"56789");
        assert_eq!(whole, split);
    }

    #[test]
    fn crc16_table_matches_bitwise_and_the_sdk_table() {
        for byte in 0..=255u8 {
            assert_eq!(crc16_buypass(&[byte]), bitwise_16(&[byte]), "{byte}");
        }
        // First entries of DynamixelSDK's table (protocol2_packet_handler.cpp:143-192).
        assert_eq!(&TABLE_16[..4], &[0x0000, 0x8005, 0x800F, 0x000A]);
        assert_eq!(TABLE_16[255], 0x0202);
    }

    #[test]
    fn crc8_check_value_and_vendor_table() {
        // CRC-8, poly 0x4D, init 0, unreflected: check value computed by the bitwise form.
        assert_eq!(crc8_lds02(b"123456789"), bitwise_8(b"123456789"));
        assert_eq!(crc8_lds02(b"123456789"), 0xC3);
        for byte in 0..=255u8 {
            assert_eq!(crc8_lds02(&[byte]), bitwise_8(&[byte]), "{byte}");
        }
        // Entries of ld08_driver's CrcTable (src/lipkg.cpp:33-57): first three and last.
        assert_eq!(&TABLE_8[..3], &[0x00, 0x4D, 0x9A]);
        assert_eq!(TABLE_8[255], 0xA8);
    }
}
