//! The planner fuzz target's property (`fuzz/fuzz_targets/planner_case.rs`)
//! on a fixed set of inputs: the seed corpus and every case the fuzzer ever
//! found (`fuzz/corpus/planner/`), and 48 pseudo-random inputs from a fixed
//! seed. The long randomised soak is the fuzz target itself, run by hand
//! (`cargo fuzz run -s none planner`, docs/planner.md).

#[path = "../../../fuzz/fuzz_targets/planner_case.rs"]
mod planner_case;

fn check(name: &str, data: &[u8]) {
    if let Some(case) = planner_case::case(data)
        && let Err(e) = planner_case::run(&case)
    {
        panic!("{name}: {e}\n{case:#?}");
    }
}

#[test]
fn the_fuzz_corpus_keeps_every_limit_and_ends() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz/corpus/planner");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    files.sort();
    assert!(!files.is_empty(), "no corpus in {dir}");
    for f in files {
        let data = std::fs::read(&f).unwrap();
        check(&f.display().to_string(), &data);
    }
}

#[test]
fn random_programs_from_a_fixed_seed_keep_every_limit_and_end() {
    // xorshift64*: the same 48 inputs on every run.
    let mut x: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = || {
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    };
    for k in 0..48 {
        let len = 32 + (next() % 224) as usize;
        let data: Vec<u8> = (0..len).map(|_| (next() >> 56) as u8).collect();
        check(&format!("seed case {k}"), &data);
    }
}

/// What the fuzzer found that is not fixed yet (`fuzz/known/planner/`, each
/// described in its README): ignored so CI stays green on what is fixed, run
/// with `cargo test -p kerf-interp --test planner_fuzz -- --ignored`. A case
/// moves to `fuzz/corpus/planner/` (the test above) once it passes.
#[test]
#[ignore = "known planner failures found by the fuzz target (issue 11): fuzz/known/planner/README.md"]
fn the_known_failures_of_the_fuzz_target() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../fuzz/known/planner");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_none())
        .collect();
    files.sort();
    let mut failed = Vec::new();
    for f in files {
        let data = std::fs::read(&f).unwrap();
        if let Some(case) = planner_case::case(&data)
            && let Err(e) = planner_case::run(&case)
        {
            failed.push(format!("{}: {e}", f.display()));
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n"));
}
