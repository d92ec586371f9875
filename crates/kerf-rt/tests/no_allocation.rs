//! The realtime loop's hot path allocates nothing: a counting allocator
//! watches the loop thread from its first executed sample to its last, with
//! the simulated machine and with step/dir writing a trace.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

use kerf_rt::sim::Sim;
use kerf_rt::stepdir::{StepDir, StepDirConfig};
use kerf_rt::testing::{self, VecSource};
use kerf_rt::{Backend, BackendError, Control, Event, LoopConfig, Pacing, Sample, Setup, run_job};

struct Counting;

thread_local! {
    /// Set on the loop thread by the probe backend.
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

// SAFETY: defers to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if WATCHED.with(|w| w.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if WATCHED.with(|w| w.get()) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Wraps a backend; from its first `execute` on, the calling thread is watched.
struct Probe<B>(B);

impl<B: Backend> Backend for Probe<B> {
    fn name(&self) -> &'static str {
        self.0.name()
    }
    fn pacing(&self) -> Pacing {
        self.0.pacing()
    }
    fn start(&mut self, setup: &Setup) -> Result<(), BackendError> {
        self.0.start(setup)
    }
    fn execute(&mut self, s: &Sample) -> Result<(), BackendError> {
        WATCHED.with(|w| w.set(true));
        self.0.execute(s)
    }
    fn event(&mut self, e: &Event) -> Result<(), BackendError> {
        self.0.event(e)
    }
    fn finish(&mut self) -> Result<String, BackendError> {
        self.0.finish()
    }
}

fn check(backend: &mut dyn Backend) {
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
    let control = Control::new();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    let report = run_job(
        &mut VecSource::new(items),
        backend,
        &testing::setup_xyz(period_s, [0.0; 3]),
        &cfg,
        &control,
    )
    .unwrap();
    assert!(report.outcome.is_completed(), "{:?}", report.outcome);
    assert!(report.counters.samples > 300);
    assert_eq!(
        ALLOCATIONS.load(Ordering::Relaxed) - before,
        0,
        "allocations on the loop thread"
    );
}

#[test]
fn the_loop_thread_allocates_nothing_with_sim_and_with_stepdir() {
    // One test, so the two runs do not share the counter concurrently.
    check(&mut Probe(Sim::new(&kerf_config::Config::builtin())));
    let cfg = StepDirConfig::from_config(&kerf_config::Config::builtin()).unwrap();
    check(&mut Probe(
        StepDir::new(cfg, Some(Box::new(std::io::sink()))).unwrap(),
    ));
}
