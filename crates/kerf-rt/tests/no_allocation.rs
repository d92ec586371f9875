//! The realtime contract, checked with a counting allocator: no backend
//! allocates in its per-sample calls, and the realtime loop's thread
//! allocates nothing from its first executed sample to its last, through a
//! feed hold, a resume, an underrun at rest and one at speed
//! (`testing::realtime_conformance`). kerf-link's board backend runs the same
//! suite in its own tests.

use kerf_rt::dryrun::{DryRun, Format};
use kerf_rt::sim::Sim;
use kerf_rt::stepdir::{StepDir, StepDirConfig};
use kerf_rt::testing::{self, AllocProbe, CountingAllocator, Recorder, VecSource};
use kerf_rt::{Backend, Control, LoopConfig, Pacing, run_job};

#[global_allocator]
static ALLOC: CountingAllocator = CountingAllocator;

#[test]
fn the_probe_sees_allocations() {
    assert!(testing::counting_allocator_installed());
    let (v, n) = testing::allocations_in(|| vec![1u8; 10]);
    assert_eq!(v.len(), 10);
    assert!(n >= 1);
    // A backend that allocates per sample fails the suite.
    let mut r = Recorder::new(Pacing::WallClock);
    r.capacity = 0;
    let e = testing::realtime_conformance(r).unwrap_err();
    assert!(e.contains("allocations"), "{e}");
}

#[test]
fn the_simulated_machine_allocates_nothing_per_sample() {
    let r = testing::realtime_conformance(Sim::new(&kerf_config::Config::builtin()));
    eprintln!("{r:?}");
    r.unwrap();
}

#[test]
fn step_dir_with_a_trace_allocates_nothing_per_sample() {
    let cfg = StepDirConfig::from_config(&kerf_config::Config::builtin()).unwrap();
    let b = StepDir::new(cfg, Some(Box::new(std::io::sink()))).unwrap();
    let r = testing::realtime_conformance(b);
    eprintln!("{r:?}");
    r.unwrap();
}

#[test]
fn step_dir_without_a_trace_allocates_nothing_per_sample() {
    let cfg = StepDirConfig::from_config(&kerf_config::Config::builtin()).unwrap();
    let r = testing::realtime_conformance(StepDir::new(cfg, None).unwrap());
    eprintln!("{r:?}");
    r.unwrap();
}

#[test]
fn the_dry_run_allocates_nothing_per_sample() {
    for format in [Format::Csv, Format::Jsonl] {
        let r = testing::realtime_conformance(DryRun::new(Box::new(std::io::sink()), format));
        eprintln!("{r:?}");
        r.unwrap();
    }
}

/// The loop thread as a whole, on a plain two-move job that completes.
#[test]
fn the_loop_thread_allocates_nothing_on_a_completed_job() {
    let period_s = 0.001;
    let items = testing::chain(
        vec![
            testing::smooth_line(&[0.0; 3], &[5.0, 2.0, -1.0], 0.15, period_s, 1),
            testing::smooth_line(&[5.0, 2.0, -1.0], &[0.0; 3], 0.15, period_s, 2),
        ],
        period_s,
    );
    let cfg = LoopConfig {
        period_s,
        lead_s: 0.05,
        fifo_priority: 0,
        lock_memory: false,
        spin_s: 0.0,
        producer_fifo: true,
    };
    let mut probe = AllocProbe::new(Sim::new(&kerf_config::Config::builtin()), true);
    assert_eq!(probe.pacing(), Pacing::WallClock);
    let report = run_job(
        &mut VecSource::new(items),
        &mut probe,
        &testing::setup_xyz(period_s, [0.0; 3]),
        &cfg,
        &Control::new(),
    )
    .unwrap();
    assert!(report.outcome.is_completed(), "{:?}", report.outcome);
    assert!(probe.calls > 300);
    assert_eq!(probe.allocations, 0, "first at {:?}", probe.first);
}
