//! Sample encoding: positions as link integers, predicted, residuals as varints.
//!
//! Every position becomes an `i64` in the stream's [`Units`]:
//!
//! - `Quantised { bits }`: `n = round_half_even(x * 2^bits)`, read back as
//!   `n * 2^-bits`. Both steps are exact in f64 (a power of two only moves the
//!   exponent), so host and board compute the same value on every IEEE-754
//!   machine, and the host knows bit for bit what the board will execute:
//!   [`Units::quantise`]. The default 2^-16 mm (15.3 nm) is 82 quanta per step at
//!   800 steps/mm and errs by at most 7.6 nm, 1/130 of a 1 um chord tolerance.
//! - `Exact`: the f64's bits, mapped to an order-preserving integer (positive
//!   values as their bits, negative ones below zero). Every f64 except NaN goes
//!   through unchanged, -0.0 included.
//!
//! The integers of each axis are predicted from the previous ones by a
//! polynomial of the stream's order (order 3: `3a - 3b + c`, a constant third
//! difference), and the residual, in wrapping i64 arithmetic, travels as a
//! zigzag LEB128 varint. On a smooth path at 1 ms and 2^-16 mm the order-3
//! residual is a few quanta: one byte per axis. A keyframe sends the value
//! itself and restarts the prediction from it (history all equal to it).

use crate::error::LinkError;
use crate::wire::{Put, Reader, Units, unzigzag, zigzag};
use kerf_rt::MAX_AXES;

/// Highest predictor order.
pub const MAX_ORDER: u8 = 4;
/// Finest quantum: 2^-30 mm.
pub const MAX_QUANTUM_BITS: u8 = 30;
/// Longest varint: a residual never takes more.
pub const MAX_VARINT: usize = 10;

const SIGN: u64 = 1 << 63;

impl Units {
    /// The link integer of a position, or `None` where the units cannot carry it
    /// (NaN or infinite, or beyond 2^53 quanta).
    pub fn to_link(self, x_mm: f64) -> Option<i64> {
        if !x_mm.is_finite() {
            return None;
        }
        match self {
            Units::Quantised { bits } => {
                let q = (x_mm * scale(bits)).round_ties_even();
                // 2^53: every integer up to it is exact in f64.
                if q.abs() > 9_007_199_254_740_992.0 {
                    return None;
                }
                Some(q as i64)
            }
            Units::Exact => {
                let b = x_mm.to_bits();
                Some(if b & SIGN == 0 {
                    b as i64
                } else {
                    -((b & !SIGN) as i64) - 1
                })
            }
        }
    }

    /// The position a link integer stands for. Exact units give back every f64
    /// bit pattern, NaNs included: the board checks finiteness.
    pub fn from_link(self, n: i64) -> f64 {
        match self {
            Units::Quantised { bits } => n as f64 / scale(bits),
            Units::Exact => {
                let b = if n >= 0 {
                    n as u64
                } else {
                    ((-(n + 1)) as u64) | SIGN
                };
                f64::from_bits(b)
            }
        }
    }

    /// What a board executes for the host position `x_mm`.
    pub fn quantise(self, x_mm: f64) -> Option<f64> {
        self.to_link(x_mm).map(|n| self.from_link(n))
    }

    /// Checked units: quantum bits within 0..=30.
    pub fn valid(self) -> bool {
        match self {
            Units::Quantised { bits } => bits <= MAX_QUANTUM_BITS,
            Units::Exact => true,
        }
    }
}

fn scale(bits: u8) -> f64 {
    f64::from(1u32 << u32::from(bits.min(MAX_QUANTUM_BITS)))
}

/// The polynomial predictor of one stream: the last four integers of each axis.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Predictor {
    order: u8,
    axes: usize,
    /// `history[axis][0]` is the most recent value.
    history: [[i64; 4]; MAX_AXES],
}

impl Predictor {
    /// `order` is clamped to 0..=4, `axes` to 1..=6.
    pub fn new(order: u8, axes: usize) -> Self {
        Self {
            order: order.min(MAX_ORDER),
            axes: axes.clamp(1, MAX_AXES),
            history: [[0; 4]; MAX_AXES],
        }
    }

    pub fn axes(&self) -> usize {
        self.axes
    }

    fn predict(&self, axis: usize) -> i64 {
        let [a, b, c, d] = self.history[axis];
        match self.order {
            0 => 0,
            1 => a,
            2 => a.wrapping_mul(2).wrapping_sub(b),
            3 => a
                .wrapping_mul(3)
                .wrapping_sub(b.wrapping_mul(3))
                .wrapping_add(c),
            _ => a
                .wrapping_mul(4)
                .wrapping_sub(b.wrapping_mul(6))
                .wrapping_add(c.wrapping_mul(4))
                .wrapping_sub(d),
        }
    }

    fn record(&mut self, axis: usize, v: i64, keyframe: bool) {
        let h = &mut self.history[axis];
        if keyframe {
            *h = [v; 4];
        } else {
            *h = [v, h[0], h[1], h[2]];
        }
    }

    /// Appends the residuals of one sample (`raw[..axes]`).
    pub fn encode(&mut self, raw: &[i64; MAX_AXES], keyframe: bool, out: &mut Vec<u8>) {
        for (axis, &v) in raw.iter().enumerate().take(self.axes) {
            let r = if keyframe {
                v
            } else {
                v.wrapping_sub(self.predict(axis))
            };
            out.varint(zigzag(r));
            self.record(axis, v, keyframe);
        }
    }

    /// Reads the residuals of one sample back into link integers.
    pub(crate) fn decode(
        &mut self,
        r: &mut Reader<'_>,
        keyframe: bool,
    ) -> Result<[i64; MAX_AXES], LinkError> {
        let mut raw = [0i64; MAX_AXES];
        for (axis, slot) in raw.iter_mut().enumerate().take(self.axes) {
            let res = unzigzag(r.varint()?);
            let v = if keyframe {
                res
            } else {
                res.wrapping_add(self.predict(axis))
            };
            self.record(axis, v, keyframe);
            *slot = v;
        }
        Ok(raw)
    }
}

/// Decodes the residual bytes of a DATA frame: `count` samples, the first a
/// keyframe if `keyframe`. Calls `f` with each sample's integers.
pub fn decode_samples(
    predictor: &mut Predictor,
    residuals: &[u8],
    count: u8,
    keyframe: bool,
    mut f: impl FnMut([i64; MAX_AXES]),
) -> Result<(), LinkError> {
    let mut r = Reader::new(residuals, "DATA frame: residuals");
    for i in 0..count {
        f(predictor.decode(&mut r, keyframe && i == 0)?);
    }
    if !r.is_empty() {
        return Err(LinkError::Malformed {
            what: "DATA frame: bytes after the last sample",
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn round_trip(
        order: u8,
        axes: usize,
        samples: &[[i64; MAX_AXES]],
        key_every: usize,
    ) -> Vec<[i64; MAX_AXES]> {
        let mut enc = Predictor::new(order, axes);
        let mut dec = Predictor::new(order, axes);
        let mut out = Vec::new();
        for chunk in samples.chunks(key_every.max(1)) {
            let mut bytes = Vec::new();
            for (i, s) in chunk.iter().enumerate() {
                enc.encode(s, i == 0, &mut bytes);
            }
            decode_samples(&mut dec, &bytes, chunk.len() as u8, true, |s| out.push(s)).unwrap();
        }
        out
    }

    /// The DATA test vector of docs/kerf-link.md, section 16.
    #[test]
    fn the_documented_data_frame_decodes_to_its_samples() {
        use crate::frame::FrameDecoder;
        use crate::wire::HostMsg;
        let wire = [
            0x03, 0x10, 0x01, 0x01, 0x01, 0x01, 0x01, 0x06, 0x01, 0x02, 0x80, 0x80, 0x04, 0x01,
            0x03, 0x02, 0x01, 0x05, 0x8b, 0x02, 0x61, 0xcd, 0x00,
        ];
        let mut body = Vec::new();
        FrameDecoder::new().push(&wire, |f| body = f.unwrap().to_vec());
        let HostMsg::Data {
            epoch: 1,
            seq: 0,
            first_index: 0,
            keyframe: true,
            count: 2,
            residuals,
        } = HostMsg::decode(&body).unwrap()
        else {
            panic!("not the DATA frame")
        };
        let mut p = Predictor::new(3, 3);
        let mut got = Vec::new();
        decode_samples(&mut p, residuals, 2, true, |s| got.push(s)).unwrap();
        assert_eq!(got, vec![[32768, 0, 0, 0, 0, 0], [32769, -1, 0, 0, 0, 0]]);
        let u = Units::Quantised { bits: 16 };
        assert_eq!(
            (u.from_link(32769), u.from_link(-1)),
            (0.5000152587890625, -0.0000152587890625)
        );
    }

    #[test]
    fn quantised_units_are_exact_multiples_of_the_quantum() {
        let u = Units::Quantised { bits: 16 };
        assert_eq!(u.to_link(1.0), Some(65536));
        assert_eq!(u.quantise(0.1), Some(6554.0 / 65536.0));
        // half a quantum rounds to even
        assert_eq!(u.to_link(0.5 / 65536.0), Some(0));
        assert_eq!(u.to_link(1.5 / 65536.0), Some(2));
        assert_eq!(u.to_link(f64::NAN), None);
        assert_eq!(u.to_link(1e12), None);
    }

    #[test]
    fn exact_units_keep_negative_zero_subnormals_and_extremes() {
        let u = Units::Exact;
        for x in [
            0.0,
            -0.0,
            5e-324,
            -5e-324,
            f64::MAX,
            f64::MIN,
            1.0,
            -1.0,
            123.456,
        ] {
            let n = u.to_link(x).unwrap();
            assert_eq!(u.from_link(n).to_bits(), x.to_bits(), "{x}");
        }
        assert!(u.to_link(-0.0).unwrap() < u.to_link(0.0).unwrap());
        assert!(u.to_link(-1.0).unwrap() < u.to_link(-0.5).unwrap());
        assert_eq!(u.to_link(f64::INFINITY), None);
    }

    #[test]
    fn a_line_at_constant_speed_costs_one_byte_per_axis() {
        let u = Units::Quantised { bits: 16 };
        let mut p = Predictor::new(3, 3);
        let mut bytes = Vec::new();
        for i in 0..1000 {
            let t = i as f64 * 0.001;
            let raw = [
                u.to_link(10.0 + 141.4 * t).unwrap(),
                u.to_link(-5.0 + 141.4 * t).unwrap(),
                0,
                0,
                0,
                0,
            ];
            p.encode(&raw, i == 0, &mut bytes);
        }
        assert!(bytes.len() < 3 * 1000 + 20, "{} bytes", bytes.len());
    }

    proptest! {
        #[test]
        fn random_walks_round_trip_in_every_order(
            order in 0u8..=4,
            axes in 1usize..=6,
            key_every in 1usize..40,
            steps in prop::collection::vec(prop::array::uniform6(-2000i64..2000), 1..200),
            start in prop::array::uniform6(any::<i64>()),
        ) {
            let mut s = start;
            let mut samples = Vec::new();
            for d in steps {
                for a in 0..MAX_AXES {
                    s[a] = s[a].wrapping_add(d[a]);
                }
                let mut k = s;
                for v in k.iter_mut().skip(axes) { *v = 0; }
                samples.push(k);
            }
            prop_assert_eq!(round_trip(order, axes, &samples, key_every), samples);
        }

        #[test]
        fn arbitrary_integers_round_trip(order in 0u8..=4, samples in prop::collection::vec(prop::array::uniform6(any::<i64>()), 1..50)) {
            prop_assert_eq!(round_trip(order, 6, &samples, 1000), samples);
        }

        #[test]
        fn exact_units_round_trip_every_finite_f64(bits in any::<u64>()) {
            let x = f64::from_bits(bits);
            prop_assume!(x.is_finite());
            let n = Units::Exact.to_link(x).unwrap();
            prop_assert_eq!(Units::Exact.from_link(n).to_bits(), bits);
        }

        #[test]
        fn exact_units_preserve_order(a in -1e6f64..1e6, b in -1e6f64..1e6) {
            let (na, nb) = (Units::Exact.to_link(a).unwrap(), Units::Exact.to_link(b).unwrap());
            prop_assert_eq!(a < b, na < nb);
        }

        #[test]
        fn quantising_twice_changes_nothing(x in -1e4f64..1e4, bits in 0u8..=30) {
            let u = Units::Quantised { bits };
            let q = u.quantise(x).unwrap();
            prop_assert_eq!(u.quantise(q).unwrap().to_bits(), q.to_bits());
            prop_assert!((q - x).abs() <= 0.5 / f64::from(1u32 << bits));
        }

        #[test]
        fn residual_bytes_never_panic_the_decoder(bytes in prop::collection::vec(any::<u8>(), 0..100), count in 1u8..20, order in 0u8..=4) {
            let mut p = Predictor::new(order, 3);
            let _ = decode_samples(&mut p, &bytes, count, true, |_| {});
        }
    }
}
