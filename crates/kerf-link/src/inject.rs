//! Fault injection on a byte stream: drop, corrupt and delay bytes, drop whole
//! frames, and limit the rate to a baud rate. Deterministic for a given seed.
//!
//! Bytes keep their order (a serial line is FIFO): a delayed byte holds back
//! every byte after it. Frame drops remove everything from the byte after a
//! delimiter up to and including the next delimiter, so the stream stays
//! delimited.

use std::collections::VecDeque;

/// A small, fast, seedable generator (SplitMix64).
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }
    pub fn chance(&mut self, p: f64) -> bool {
        p > 0.0 && self.unit() < p
    }
}

/// Rates of the faults of one direction.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Faults {
    /// Probability that a byte is replaced by another value.
    pub corrupt: f64,
    /// Probability that a byte is lost.
    pub drop: f64,
    /// Probability that a frame (delimiter to delimiter) is lost whole.
    pub drop_frame: f64,
    /// Probability that a byte (and so everything after it) is held back by `delay_s`.
    pub delay: f64,
    pub delay_s: f64,
    /// Bytes per second the line carries (8N1: baud / 10); 0 for no limit.
    pub bytes_per_s: f64,
}

impl Faults {
    /// Parses `corrupt=0.01,drop=0,drop-frame=0.01,delay=0.001,delay-ms=20,baud=115200`
    /// (any subset, in any order).
    pub fn parse(spec: &str) -> Result<Self, String> {
        let mut f = Faults::default();
        for part in spec.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| format!("fault '{part}': expected key=value (corrupt, drop, drop-frame, delay, delay-ms, baud)"))?;
            let v: f64 = value
                .trim()
                .parse()
                .map_err(|_| format!("fault '{part}': '{value}' is not a number"))?;
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("fault '{part}': expected a number >= 0"));
            }
            let rate = |v: f64| {
                if v <= 1.0 {
                    Ok(v)
                } else {
                    Err(format!("fault '{part}': a rate is at most 1"))
                }
            };
            match key.trim() {
                "corrupt" => f.corrupt = rate(v)?,
                "drop" => f.drop = rate(v)?,
                "drop-frame" => f.drop_frame = rate(v)?,
                "delay" => f.delay = rate(v)?,
                "delay-ms" => f.delay_s = v * 1e-3,
                "baud" => f.bytes_per_s = v / 10.0,
                other => {
                    return Err(format!(
                        "fault '{other}': expected corrupt, drop, drop-frame, delay, delay-ms or baud"
                    ));
                }
            }
        }
        Ok(f)
    }

    pub fn is_none(&self) -> bool {
        self.corrupt == 0.0
            && self.drop == 0.0
            && self.drop_frame == 0.0
            && self.delay == 0.0
            && self.bytes_per_s == 0.0
    }
}

/// What an [`Injector`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct InjectStats {
    pub bytes_in: u64,
    pub bytes_out: u64,
    pub corrupted: u64,
    pub dropped: u64,
    pub frames_dropped: u64,
    pub delayed: u64,
}

/// One direction of a faulty line.
#[derive(Debug, Clone)]
pub struct Injector {
    faults: Faults,
    rng: Rng,
    /// The next byte starts a frame.
    at_frame_start: bool,
    /// Bytes are being dropped to the end of the frame.
    dropping_frame: bool,
    /// Bytes waiting, with the time each may leave.
    queue: VecDeque<(u64, u8)>,
    /// When the line is free for the next byte (rate limit and FIFO order).
    next_free_us: f64,
    pub stats: InjectStats,
}

impl Injector {
    pub fn new(faults: Faults, seed: u64) -> Self {
        Self {
            faults,
            rng: Rng::new(seed),
            at_frame_start: true,
            dropping_frame: false,
            queue: VecDeque::new(),
            next_free_us: 0.0,
            stats: InjectStats::default(),
        }
    }

    pub fn faults(&self) -> &Faults {
        &self.faults
    }

    /// Bytes entering the line at `now_us`.
    pub fn push(&mut self, bytes: &[u8], now_us: u64) {
        let f = self.faults;
        for &b in bytes {
            self.stats.bytes_in += 1;
            if self.at_frame_start && b != 0 {
                self.dropping_frame = self.rng.chance(f.drop_frame);
                if self.dropping_frame {
                    self.stats.frames_dropped += 1;
                }
            }
            self.at_frame_start = b == 0;
            if self.dropping_frame {
                if b == 0 {
                    self.dropping_frame = false;
                }
                continue;
            }
            if self.rng.chance(f.drop) {
                self.stats.dropped += 1;
                continue;
            }
            let mut out = b;
            if self.rng.chance(f.corrupt) {
                out ^= (self.rng.next_u64() % 255 + 1) as u8;
                self.stats.corrupted += 1;
            }
            let mut t = (now_us as f64).max(self.next_free_us);
            if self.rng.chance(f.delay) {
                t += f.delay_s * 1e6;
                self.stats.delayed += 1;
            }
            if f.bytes_per_s > 0.0 {
                t += 1e6 / f.bytes_per_s;
            }
            self.next_free_us = t;
            self.queue.push_back((t as u64, out));
        }
    }

    /// Moves the bytes due by `now_us` to `out`.
    pub fn pop_ready(&mut self, now_us: u64, out: &mut Vec<u8>) {
        while let Some(&(t, b)) = self.queue.front() {
            if t > now_us {
                break;
            }
            out.push(b);
            self.queue.pop_front();
            self.stats.bytes_out += 1;
        }
    }

    /// When the next waiting byte is due.
    pub fn next_due_us(&self) -> Option<u64> {
        self.queue.front().map(|(t, _)| *t)
    }

    pub fn is_empty(&self) -> bool {
        self.queue.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_faults_passes_every_byte_at_once() {
        let mut i = Injector::new(Faults::default(), 1);
        i.push(b"abc\0def", 10);
        let mut out = Vec::new();
        i.pop_ready(10, &mut out);
        assert_eq!(out, b"abc\0def");
    }

    #[test]
    fn rates_come_out_near_the_asked_ones() {
        let f = Faults {
            corrupt: 0.01,
            drop: 0.02,
            ..Faults::default()
        };
        let mut i = Injector::new(f, 7);
        i.push(&vec![1u8; 100_000], 0);
        let s = i.stats;
        assert!((800..1200).contains(&s.corrupted), "{s:?}");
        assert!((1700..2300).contains(&s.dropped), "{s:?}");
    }

    #[test]
    fn a_dropped_frame_goes_with_its_delimiter_only() {
        let f = Faults {
            drop_frame: 1.0,
            ..Faults::default()
        };
        let mut i = Injector::new(f, 3);
        i.push(b"\0abc\0def\0", 0);
        let mut out = Vec::new();
        i.pop_ready(0, &mut out);
        assert_eq!(out, b"\0");
        assert_eq!(i.stats.frames_dropped, 2);
    }

    #[test]
    fn the_baud_limit_spaces_bytes_ten_bits_apart() {
        let f = Faults::parse("baud=115200").unwrap();
        let mut i = Injector::new(f, 3);
        i.push(&[1u8; 1152], 0);
        let mut out = Vec::new();
        i.pop_ready(50_000, &mut out);
        assert!((570..=577).contains(&out.len()), "{}", out.len());
        i.pop_ready(100_001, &mut out);
        assert_eq!(out.len(), 1152);
    }

    #[test]
    fn specs_name_what_is_wrong() {
        assert!(
            Faults::parse("corrupt=2")
                .unwrap_err()
                .contains("at most 1")
        );
        assert!(
            Faults::parse("flip=0.1")
                .unwrap_err()
                .contains("expected corrupt")
        );
        assert!(Faults::parse("corrupt").unwrap_err().contains("key=value"));
        assert_eq!(
            Faults::parse("delay=0.5,delay-ms=20").unwrap().delay_s,
            0.02
        );
    }
}
