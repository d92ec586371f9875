//! Counters and histograms that one thread writes and any thread reads.
//!
//! Every field is an atomic: the realtime loop records without a lock and
//! without stopping, readers take a snapshot whenever they like. A histogram
//! has a fixed set of log-linear buckets (32 per octave, so about 3 % wide), in
//! nanoseconds, allocated once when the machine is made.

use std::sync::atomic::{AtomicU64, Ordering::Relaxed};

/// Buckets below this are one nanosecond wide.
const LINEAR: u64 = 32;
/// Sub-buckets per octave above `LINEAR`: log2 of it.
const SUB_BITS: u32 = 5;
/// Largest octave kept (2^36 ns is about 69 s); larger values land in the last bucket.
const TOP_OCTAVE: u32 = 36;
const BUCKETS: usize = ((TOP_OCTAVE - SUB_BITS + 2) as usize) << SUB_BITS;

fn bucket_of(ns: u64) -> usize {
    if ns < LINEAR {
        return ns as usize;
    }
    let octave = (63 - ns.leading_zeros()).min(TOP_OCTAVE);
    let ns = ns.min((1u64 << (TOP_OCTAVE + 1)) - 1);
    let sub = (ns >> (octave - SUB_BITS)) & (LINEAR - 1);
    (((octave - SUB_BITS + 1) as usize) << SUB_BITS) + sub as usize
}

/// The largest value, in ns, that falls into bucket `i`.
fn bucket_top(i: usize) -> u64 {
    if (i as u64) < LINEAR {
        return i as u64;
    }
    let octave = (i >> SUB_BITS) as u32 + SUB_BITS - 1;
    let sub = (i as u64) & (LINEAR - 1);
    let width = 1u64 << (octave - SUB_BITS);
    ((LINEAR + sub) << (octave - SUB_BITS)) + width - 1
}

/// A histogram of durations in nanoseconds, recorded by one thread.
pub struct Histogram {
    counts: Box<[AtomicU64]>,
    max_ns: AtomicU64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            counts: (0..BUCKETS).map(|_| AtomicU64::new(0)).collect(),
            max_ns: AtomicU64::new(0),
        }
    }
}

impl Histogram {
    /// Records one duration. Lock-free, allocation-free.
    pub fn record(&self, ns: u64) {
        self.counts[bucket_of(ns)].fetch_add(1, Relaxed);
        self.max_ns.fetch_max(ns, Relaxed);
    }

    /// The largest duration recorded, seconds.
    pub fn max_s(&self) -> f64 {
        self.max_ns.load(Relaxed) as f64 * 1e-9
    }

    pub fn clear(&self) {
        for c in self.counts.iter() {
            c.store(0, Relaxed);
        }
        self.max_ns.store(0, Relaxed);
    }

    /// A copy of the counts (allocates: not for the loop thread).
    pub fn snapshot(&self) -> HistogramSnapshot {
        HistogramSnapshot {
            counts: self.counts.iter().map(|c| c.load(Relaxed)).collect(),
            max_ns: self.max_ns.load(Relaxed),
        }
    }
}

/// A histogram read at one moment.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct HistogramSnapshot {
    counts: Vec<u64>,
    max_ns: u64,
}

impl HistogramSnapshot {
    pub fn count(&self) -> u64 {
        self.counts.iter().sum()
    }

    /// The largest value recorded, exact, in seconds.
    pub fn max_s(&self) -> f64 {
        self.max_ns as f64 * 1e-9
    }

    /// The value, in seconds, below which a fraction `q` (0..=1) of the records
    /// lie: the top of the bucket holding that rank, so never an underestimate
    /// by more than the exact maximum allows. 0 when empty.
    pub fn quantile_s(&self, q: f64) -> f64 {
        let n = self.count();
        if n == 0 {
            return 0.0;
        }
        let rank = ((q.clamp(0.0, 1.0) * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, c) in self.counts.iter().enumerate() {
            seen += c;
            if seen >= rank {
                return bucket_top(i).min(self.max_ns) as f64 * 1e-9;
            }
        }
        self.max_s()
    }

    /// How many records exceed `s` seconds (counting whole buckets above it).
    pub fn count_above_s(&self, s: f64) -> u64 {
        let ns = (s * 1e9).max(0.0) as u64;
        let first = bucket_of(ns) + 1;
        self.counts.iter().skip(first).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_are_contiguous_and_ordered() {
        let mut prev_top = None;
        for i in 0..BUCKETS - 1 {
            let top = bucket_top(i);
            if let Some(p) = prev_top {
                assert!(top > p, "bucket {i}");
                assert_eq!(bucket_of(p + 1), i, "bucket {i} starts right after {p}");
            }
            assert_eq!(bucket_of(top), i, "top of bucket {i}");
            prev_top = Some(top);
        }
    }

    #[test]
    fn buckets_are_at_most_about_three_percent_wide() {
        for ns in [100u64, 1_000, 12_345, 1_000_000, 987_654_321] {
            let top = bucket_top(bucket_of(ns));
            assert!(
                top >= ns && (top - ns) as f64 <= ns as f64 / 32.0 + 1.0,
                "{ns} -> {top}"
            );
        }
    }

    #[test]
    fn quantiles_of_a_uniform_spread() {
        let h = Histogram::default();
        for ns in 1..=1000u64 {
            h.record(ns * 1000);
        }
        let s = h.snapshot();
        assert_eq!(s.count(), 1000);
        let median = s.quantile_s(0.5);
        assert!((median - 500e-6).abs() < 500e-6 / 30.0, "{median}");
        assert_eq!(s.quantile_s(1.0), 1e-3);
        assert_eq!(s.max_s(), 1e-3);
        assert!(s.count_above_s(900e-6) >= 95 && s.count_above_s(900e-6) <= 100);
    }

    #[test]
    fn huge_values_land_in_the_last_bucket() {
        let h = Histogram::default();
        h.record(u64::MAX);
        assert_eq!(h.snapshot().count(), 1);
    }
}
