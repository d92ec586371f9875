//! Random programs on random machines through the planner, the exact
//! interpolator and the sample stream's checker: no breach of any limit, the
//! chord tolerance or the programmed path, and every program ends within a
//! bound of periods (see `planner_case.rs`).
#![no_main]

use libfuzzer_sys::fuzz_target;

mod planner_case;

fuzz_target!(|data: &[u8]| {
    if let Some(case) = planner_case::case(data)
        && let Err(e) = planner_case::run(&case)
    {
        panic!("{e}\n{case:#?}");
    }
});
