//! Framing: COBS-delimited frames with a CRC-32C.
//!
//! On the wire a frame is `COBS(body ++ crc32c(body) as LE u32) ++ 0x00`. COBS
//! removes every zero byte from the encoded bytes, so 0x00 delimits frames and
//! a receiver that starts in the middle of a frame, or loses bytes, is back in
//! step at the next zero. Bodies are at most [`MAX_BODY`] bytes so the COBS
//! overhead is exactly one byte. CRC-32C (Castagnoli, the iSCSI polynomial)
//! detects every burst up to 32 bits and leaves 2^-32 of random damage
//! undetected; a 16-bit CRC would let one damaged frame in 65536 through, which
//! a long job on a noisy cable would meet.

use crate::error::LinkError;

/// Largest body (message bytes, without the CRC) a frame carries.
pub const MAX_BODY: usize = 250;
/// Largest COBS-encoded frame, without its delimiter: body + CRC + 1.
pub const MAX_ENCODED: usize = MAX_BODY + 4 + 1;
/// Bytes a frame adds to its body: the CRC, the COBS code byte and the delimiter.
pub const OVERHEAD: usize = 4 + 1 + 1;

const CRC32C: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISCSI);

/// The CRC of a body as kerf-link computes it.
pub fn crc32c(bytes: &[u8]) -> u32 {
    CRC32C.checksum(bytes)
}

/// Appends one frame carrying `body` to `out`.
pub fn encode_frame(body: &[u8], out: &mut Vec<u8>) -> Result<(), LinkError> {
    if body.is_empty() || body.len() > MAX_BODY {
        return Err(LinkError::Malformed {
            what: "outgoing frame: body of 1..=250 bytes",
        });
    }
    let mut raw = [0u8; MAX_BODY + 4];
    raw[..body.len()].copy_from_slice(body);
    raw[body.len()..body.len() + 4].copy_from_slice(&crc32c(body).to_le_bytes());
    let raw = &raw[..body.len() + 4];
    let mut enc = [0u8; MAX_ENCODED];
    let n = cobs::try_encode(raw, &mut enc).map_err(|_| LinkError::Malformed {
        what: "outgoing frame: COBS",
    })?;
    out.extend_from_slice(&enc[..n]);
    out.push(0);
    Ok(())
}

/// Why received bytes did not make a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// More than [`MAX_ENCODED`] bytes without a delimiter.
    TooLong,
    /// Not valid COBS.
    Cobs,
    /// Shorter than a type byte and a CRC.
    TooShort,
    /// The CRC does not match.
    Crc,
}

/// Counts of what a [`FrameDecoder`] saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameStats {
    pub frames: u64,
    pub too_long: u64,
    pub cobs: u64,
    pub too_short: u64,
    pub crc: u64,
}

impl FrameStats {
    pub fn bad(&self) -> u64 {
        self.too_long + self.cobs + self.too_short + self.crc
    }
}

/// Turns a byte stream into checked frame bodies. Allocation-free: one buffer
/// for the frame being received and one for its decoding.
pub struct FrameDecoder {
    buf: [u8; MAX_ENCODED],
    len: usize,
    /// Bytes are being skipped up to the next delimiter (the frame was too long).
    skipping: bool,
    body: [u8; MAX_ENCODED],
    pub stats: FrameStats,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    pub fn new() -> Self {
        Self {
            buf: [0; MAX_ENCODED],
            len: 0,
            skipping: false,
            body: [0; MAX_ENCODED],
            stats: FrameStats::default(),
        }
    }

    /// Feeds bytes; calls `on_frame` with each good body (CRC stripped) or error.
    pub fn push(&mut self, bytes: &[u8], mut on_frame: impl FnMut(Result<&[u8], FrameError>)) {
        for &b in bytes {
            if b != 0 {
                if self.skipping {
                    continue;
                }
                if self.len == MAX_ENCODED {
                    self.skipping = true;
                    self.len = 0;
                    self.stats.too_long += 1;
                    on_frame(Err(FrameError::TooLong));
                    continue;
                }
                self.buf[self.len] = b;
                self.len += 1;
                continue;
            }
            // A delimiter: whatever came before it is one frame.
            let len = std::mem::take(&mut self.len);
            if std::mem::take(&mut self.skipping) || len == 0 {
                continue;
            }
            match self.decode(len) {
                Ok(n) => {
                    self.stats.frames += 1;
                    on_frame(Ok(&self.body[..n]));
                }
                Err(e) => {
                    match e {
                        FrameError::TooLong => self.stats.too_long += 1,
                        FrameError::Cobs => self.stats.cobs += 1,
                        FrameError::TooShort => self.stats.too_short += 1,
                        FrameError::Crc => self.stats.crc += 1,
                    }
                    on_frame(Err(e));
                }
            }
        }
    }

    fn decode(&mut self, len: usize) -> Result<usize, FrameError> {
        let report =
            cobs::decode(&self.buf[..len], &mut self.body).map_err(|_| FrameError::Cobs)?;
        let n = report.frame_size();
        if !(5..=MAX_BODY + 4).contains(&n) {
            return Err(FrameError::TooShort);
        }
        let (body, crc) = self.body[..n].split_at(n - 4);
        let mut c = [0u8; 4];
        c.copy_from_slice(crc);
        if crc32c(body) != u32::from_le_bytes(c) {
            return Err(FrameError::Crc);
        }
        Ok(n - 4)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn decode_all(bytes: &[u8]) -> (Vec<Vec<u8>>, Vec<FrameError>) {
        let mut d = FrameDecoder::new();
        let (mut good, mut bad) = (Vec::new(), Vec::new());
        d.push(bytes, |r| match r {
            Ok(b) => good.push(b.to_vec()),
            Err(e) => bad.push(e),
        });
        (good, bad)
    }

    /// The test vectors of docs/kerf-link.md, section 16.
    #[test]
    fn frames_match_the_documented_vectors() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        let check = |body: &[u8], wire: &[u8]| {
            let mut out = Vec::new();
            encode_frame(body, &mut out).unwrap();
            assert_eq!(out, wire);
        };
        check(&[0x23], &[0x06, 0x23, 0x7b, 0x2e, 0x90, 0x61, 0x00]);
        check(
            &[0x20, 0x07],
            &[0x07, 0x20, 0x07, 0x3b, 0xf0, 0x20, 0x5a, 0x00],
        );
    }

    #[test]
    fn frame_has_no_zero_byte_before_its_delimiter() {
        let mut out = Vec::new();
        encode_frame(&[0, 0, 1, 0, 2], &mut out).unwrap();
        assert_eq!(out.iter().filter(|b| **b == 0).count(), 1);
        assert_eq!(*out.last().unwrap(), 0);
        assert_eq!(out.len(), 5 + OVERHEAD);
    }

    #[test]
    fn a_flipped_bit_is_a_crc_error_and_the_next_frame_still_decodes() {
        let mut out = Vec::new();
        encode_frame(b"first", &mut out).unwrap();
        let first_len = out.len();
        encode_frame(b"second", &mut out).unwrap();
        out[2] ^= 0x10;
        let (good, bad) = decode_all(&out);
        assert_eq!(good, vec![b"second".to_vec()]);
        assert_eq!(bad.len(), 1);
        assert!(first_len < out.len());
    }

    #[test]
    fn garbage_longer_than_a_frame_is_skipped_to_the_next_delimiter() {
        let mut bytes = vec![7u8; 1000];
        bytes.push(0);
        encode_frame(b"ok", &mut bytes).unwrap();
        let (good, bad) = decode_all(&bytes);
        assert_eq!(good, vec![b"ok".to_vec()]);
        assert_eq!(bad, vec![FrameError::TooLong]);
    }

    #[test]
    fn bodies_outside_1_to_250_bytes_are_refused() {
        let mut out = Vec::new();
        assert!(encode_frame(&[], &mut out).is_err());
        assert!(encode_frame(&[1; MAX_BODY + 1], &mut out).is_err());
        assert!(encode_frame(&[1; MAX_BODY], &mut out).is_ok());
        assert_eq!(out.len(), MAX_ENCODED + 1);
    }

    proptest! {
        #[test]
        fn frames_round_trip(bodies in prop::collection::vec(prop::collection::vec(any::<u8>(), 1..=MAX_BODY), 1..6)) {
            let mut wire = Vec::new();
            for b in &bodies {
                encode_frame(b, &mut wire).unwrap();
            }
            let (good, bad) = decode_all(&wire);
            prop_assert!(bad.is_empty());
            prop_assert_eq!(good, bodies);
        }

        #[test]
        fn decoding_split_anywhere_gives_the_same_frames(body in prop::collection::vec(any::<u8>(), 1..=MAX_BODY), cut in 0usize..300) {
            let mut wire = Vec::new();
            encode_frame(&body, &mut wire).unwrap();
            encode_frame(&body, &mut wire).unwrap();
            let cut = cut.min(wire.len());
            let mut d = FrameDecoder::new();
            let mut got = Vec::new();
            d.push(&wire[..cut], |r| got.push(r.map(|b| b.to_vec())));
            d.push(&wire[cut..], |r| got.push(r.map(|b| b.to_vec())));
            prop_assert_eq!(got, vec![Ok(body.clone()), Ok(body)]);
        }

        #[test]
        fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2000)) {
            let _ = decode_all(&bytes);
        }
    }
}
