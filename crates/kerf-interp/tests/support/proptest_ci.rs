//! How kerf's property tests run (brief: a fixed seed in CI, tracked files
//! never rewritten; a long randomised soak by hand).
//!
//! `config(cases)` gives `cases` cases from a fixed seed, replaying the
//! regressions file next to the test (`*.proptest-regressions`) first and
//! never writing it: a new failure is printed with its seed (add the `cc`
//! line to the file by hand if it should be kept). `KERF_SOAK=N` runs N cases
//! from a random seed instead (still without writing the file), for a soak by
//! hand: `KERF_SOAK=5000 cargo test --release -p kerf-interp --test planned`.
//!
//! Included by path (`#[path = ...] mod proptest_ci;`) from every crate's
//! property tests that use it.

#![allow(dead_code)]

use proptest::test_runner::{
    Config, FailurePersistence, FileFailurePersistence, PersistedSeed, RngSeed,
};

/// Reads the regressions file like proptest's own persistence; saves nothing.
#[derive(Debug, Clone, PartialEq)]
struct ReadOnly(FileFailurePersistence);

impl FailurePersistence for ReadOnly {
    fn load_persisted_failures2(&self, source_file: Option<&'static str>) -> Vec<PersistedSeed> {
        self.0.load_persisted_failures2(source_file)
    }

    fn save_persisted_failure2(
        &mut self,
        _source_file: Option<&'static str>,
        seed: PersistedSeed,
        shrunken_value: &dyn std::fmt::Debug,
    ) {
        eprintln!(
            "proptest: a failing case (not written to the regressions file; add it by hand to keep it):\ncc {seed} # shrinks to {shrunken_value:?}"
        );
    }

    fn box_clone(&self) -> Box<dyn FailurePersistence> {
        Box::new(self.clone())
    }

    fn eq(&self, other: &dyn FailurePersistence) -> bool {
        other
            .as_any()
            .downcast_ref::<Self>()
            .is_some_and(|o| o == self)
    }

    fn as_any(&self) -> &dyn std::any::Any {
        self
    }
}

/// The seed of every CI run.
const SEED: u64 = 0x6b65_7266_2d70_7274;

/// `cases` cases from the fixed seed, or `KERF_SOAK` cases from a random one;
/// `PROPTEST_RNG_SEED=N` (by hand, to replay a seed a soak reported) runs
/// from seed N instead.
pub fn config(cases: u32) -> Config {
    let soak = std::env::var("KERF_SOAK")
        .ok()
        .and_then(|v| v.parse::<u32>().ok());
    let seed = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|v| v.parse::<u64>().ok());
    Config {
        cases: soak.unwrap_or(cases),
        rng_seed: match (seed, soak) {
            (Some(n), _) => RngSeed::Fixed(n),
            (None, Some(_)) => RngSeed::Random,
            (None, None) => RngSeed::Fixed(SEED),
        },
        failure_persistence: Some(Box::new(ReadOnly(FileFailurePersistence::SourceParallel(
            "proptest-regressions",
        )))),
        ..Config::default()
    }
}
