//! Test sources, a recording backend and the backend conformance checks, for
//! tests and benchmarks (here and in the crates that implement a backend or a
//! source). Nothing in the machine's own path uses this module.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::convert::Infallible;

use crate::backend::{Backend, BackendError, Event, MAX_AXES, Pacing, Sample, Setup};
use crate::control::Commands;
use crate::source::{Item, MotionSource};

/// The items of a rest-to-rest straight move from `from` to `to` lasting
/// `duration_s`, sampled every `period_s` from t = 0 (the start) to the end
/// exactly, on the quintic 10 τ³ - 15 τ⁴ + 6 τ⁵: peak speed 1.875 L/T, peak
/// acceleration 5.774 L/T², peak jerk 60 L/T³ (L the length, T the duration).
/// A `Line(line)` event comes first.
pub fn smooth_line(
    from: &[f64],
    to: &[f64],
    duration_s: f64,
    period_s: f64,
    line: u32,
) -> Vec<Item> {
    let n = (duration_s / period_s).round().max(1.0) as u64;
    let mut items = vec![Item::Event(Event::Line(line))];
    for k in 0..=n {
        let tau = k as f64 / n as f64;
        let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        let mut pos = [0.0; MAX_AXES];
        for (i, p) in pos.iter_mut().enumerate().take(from.len().min(to.len())) {
            *p = if k == n {
                to[i]
            } else {
                from[i] + s * (to[i] - from[i])
            };
        }
        items.push(Item::Sample(Sample {
            t_s: k as f64 * period_s,
            pos_mm: pos,
        }));
    }
    items
}

/// Joins moves into one stream: later moves' times shifted to follow on, and
/// each move's first sample (its start, equal to the previous end) dropped.
pub fn chain(moves: Vec<Vec<Item>>, period_s: f64) -> Vec<Item> {
    let mut out: Vec<Item> = Vec::new();
    let mut t_next = 0.0;
    for (m, items) in moves.into_iter().enumerate() {
        let mut first = true;
        let mut t_shift = 0.0;
        for it in items {
            match it {
                Item::Sample(mut s) => {
                    if first {
                        first = false;
                        t_shift = t_next - s.t_s;
                        if m > 0 {
                            continue;
                        }
                    }
                    s.t_s += t_shift;
                    t_next = s.t_s + period_s;
                    out.push(Item::Sample(s));
                }
                other => out.push(other),
            }
        }
    }
    out
}

/// The samples of a stream of items.
pub fn samples(items: &[Item]) -> Vec<Sample> {
    items
        .iter()
        .filter_map(|i| {
            if let Item::Sample(s) = i {
                Some(*s)
            } else {
                None
            }
        })
        .collect()
}

/// Items from a Vec, in order. Obeys only abort and emergency stop, by ending
/// at once (it cannot decelerate: wrap it in [`crate::retime::Retimed`] for that).
pub struct VecSource {
    items: std::vec::IntoIter<Item>,
}

impl VecSource {
    pub fn new(items: Vec<Item>) -> Self {
        Self {
            items: items.into_iter(),
        }
    }

    /// The items as the fallible iterator [`crate::retime::Retimed`] takes.
    pub fn iter(items: Vec<Item>) -> impl Iterator<Item = Result<Item, Infallible>> + Send {
        items.into_iter().map(Ok)
    }
}

impl MotionSource for VecSource {
    type Error = Infallible;
    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, Infallible> {
        if cmd.abort || cmd.emergency_stop {
            return Ok(None);
        }
        Ok(self.items.next())
    }
}

/// A source that calls `f` for every item: commands in, item out.
pub struct FnSource<F>(pub F);

impl<F> MotionSource for FnSource<F>
where
    F: FnMut(&Commands) -> Result<Option<Item>, BackendError> + Send,
{
    type Error = BackendError;
    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, BackendError> {
        (self.0)(cmd)
    }
}

/// What a [`Recorder`] saw, in order.
#[derive(Debug, Clone, PartialEq)]
pub enum Seen {
    Sample(Sample),
    Event(Event),
}

/// A backend that records everything (preallocated in `start`, so the loop
/// does not allocate until `capacity` items), with the pacing you choose and an
/// optional fault at a given sample.
pub struct Recorder {
    pub pacing: Pacing,
    pub capacity: usize,
    pub seen: Vec<Seen>,
    pub setup: Option<Setup>,
    /// `execute` fails on this sample (0-based) with `BackendError::Other`.
    pub fail_at: Option<usize>,
    executed: usize,
    pub finished: bool,
}

impl Recorder {
    pub fn new(pacing: Pacing) -> Self {
        Self {
            pacing,
            capacity: 1 << 16,
            seen: Vec::new(),
            setup: None,
            fail_at: None,
            executed: 0,
            finished: false,
        }
    }

    pub fn samples(&self) -> Vec<Sample> {
        self.seen
            .iter()
            .filter_map(|s| {
                if let Seen::Sample(s) = s {
                    Some(*s)
                } else {
                    None
                }
            })
            .collect()
    }
}

impl Backend for Recorder {
    fn name(&self) -> &'static str {
        "recorder"
    }
    fn pacing(&self) -> Pacing {
        self.pacing
    }
    fn start(&mut self, setup: &Setup) -> Result<(), BackendError> {
        self.seen = Vec::with_capacity(self.capacity);
        self.setup = Some(setup.clone());
        self.executed = 0;
        self.finished = false;
        Ok(())
    }
    fn execute(&mut self, s: &Sample) -> Result<(), BackendError> {
        if self.fail_at == Some(self.executed) {
            return Err(BackendError::Other("recorder: injected fault".into()));
        }
        self.executed += 1;
        self.seen.push(Seen::Sample(*s));
        Ok(())
    }
    fn event(&mut self, e: &Event) -> Result<(), BackendError> {
        self.seen.push(Seen::Event(*e));
        Ok(())
    }
    fn finish(&mut self) -> Result<String, BackendError> {
        self.finished = true;
        Ok(format!("recorder: {} samples", self.executed))
    }
}

/// Largest |velocity|, |acceleration| and |jerk| of axis `axis` over `samples`
/// (backward differences over each sample's own time step).
pub fn peaks(samples: &[Sample], axis: usize) -> (f64, f64, f64) {
    let (mut v_max, mut a_max, mut j_max) = (0.0f64, 0.0f64, 0.0f64);
    let (mut v_prev, mut a_prev) = (None::<f64>, None::<f64>);
    for w in samples.windows(2) {
        let dt = w[1].t_s - w[0].t_s;
        if dt <= 0.0 {
            continue;
        }
        let v = (w[1].pos_mm[axis] - w[0].pos_mm[axis]) / dt;
        v_max = v_max.max(v.abs());
        if let Some(vp) = v_prev {
            let a = (v - vp) / dt;
            a_max = a_max.max(a.abs());
            if let Some(ap) = a_prev {
                j_max = j_max.max(((a - ap) / dt).abs());
            }
            a_prev = Some(a);
        }
        v_prev = Some(v);
    }
    (v_max, a_max, j_max)
}

/// The setup of a 3-axis machine (x y z) at `period_s`, starting at `start`.
pub fn setup_xyz(period_s: f64, start: [f64; 3]) -> Setup {
    let mut start_mm = [0.0; MAX_AXES];
    start_mm[..3].copy_from_slice(&start);
    Setup {
        axes: vec!["x".into(), "y".into(), "z".into()],
        period_s,
        start_mm,
    }
}

/// The checks every backend passes (run them from the backend's own tests):
/// it executes a smooth move and finishes with a summary; it can run a second
/// job after finishing; a non-finite coordinate is an error or accepted, never
/// a panic; its name is not empty. `make` builds a fresh backend for the 3-axis
/// [`setup_xyz`] machine; it must accept moves within ±10 mm of the origin.
pub fn conformance<B: Backend>(mut make: impl FnMut() -> B) -> Result<(), String> {
    let setup = setup_xyz(0.001, [0.0; 3]);
    let moves = samples(&smooth_line(
        &[0.0, 0.0, 0.0],
        &[5.0, -3.0, 1.0],
        0.2,
        0.001,
        1,
    ));
    let run = |b: &mut B| -> Result<String, String> {
        b.start(&setup)
            .map_err(|e| format!("{}: start: {e}", b.name()))?;
        b.event(&Event::Line(1))
            .map_err(|e| format!("{}: event: {e}", b.name()))?;
        for s in &moves {
            b.execute(s)
                .map_err(|e| format!("{}: execute at t = {}: {e}", b.name(), s.t_s))?;
        }
        b.finish().map_err(|e| format!("{}: finish: {e}", b.name()))
    };
    let mut b = make();
    if b.name().is_empty() {
        return Err("a backend needs a name".into());
    }
    run(&mut b)?;
    let mut back = setup.clone();
    back.start_mm[..3].copy_from_slice(&[5.0, -3.0, 1.0]);
    let mut b2 = make();
    b2.start(&back)
        .map_err(|e| format!("{}: start at the end point: {e}", b2.name()))?;
    let _ = b2.finish();
    run(&mut b).map_err(|e| format!("second job: {e}"))?;
    let mut b3 = make();
    b3.start(&setup)
        .map_err(|e| format!("{}: start: {e}", b3.name()))?;
    let bad = Sample::new(0.0, &[f64::NAN, 0.0, 0.0]);
    let _ = b3.execute(&bad);
    let _ = b3.finish();
    Ok(())
}

/// An operator action a [`Scripted`] source performs.
pub type Action = Box<dyn FnMut(&crate::Control) + Send>;

/// Wraps a source and acts on the machine when the wrapped source has yielded
/// a given number of samples: a deterministic operator for tests. It also
/// records the machine's state before every call.
pub struct Scripted<S> {
    inner: S,
    control: crate::Control,
    script: Vec<(u64, Action)>,
    samples: u64,
    /// `(samples yielded so far, state)` each time the state changed.
    pub states: Vec<(u64, crate::State)>,
}

impl<S> Scripted<S> {
    /// `script`: actions by the number of samples yielded before them, in order.
    pub fn new(inner: S, control: &crate::Control, script: Vec<(u64, Action)>) -> Self {
        Self {
            inner,
            control: control.clone(),
            script,
            samples: 0,
            states: Vec::new(),
        }
    }
}

impl<S: MotionSource> MotionSource for Scripted<S> {
    type Error = S::Error;
    fn next(&mut self, _cmd: &Commands) -> Result<Option<Item>, S::Error> {
        while let Some((at, _)) = self.script.first() {
            if *at > self.samples {
                break;
            }
            let (_, mut act) = self.script.remove(0);
            act(&self.control);
        }
        let state = self.control.status().state;
        if self.states.last().is_none_or(|(_, s)| *s != state) {
            self.states.push((self.samples, state));
        }
        // The commands as they are after the actions.
        let cmd = self.control.commands();
        let item = self.inner.next(&cmd)?;
        if let Some(Item::Sample(_)) = item {
            self.samples += 1;
        }
        Ok(item)
    }
    fn braking_tail(&mut self, max: usize, tail: &mut Vec<Sample>) -> bool {
        self.inner.braking_tail(max, tail)
    }
}

// ---------------------------------------------------------------------------
// the allocation probe

thread_local! {
    /// This thread's allocations are counted.
    static WATCHING: Cell<bool> = const { Cell::new(false) };
    /// Allocations (and reallocations) this thread made while watched.
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

fn count_one() {
    // `try_with`: a thread being torn down still allocates; it is not counted.
    let _ = WATCHING.try_with(|w| {
        if w.get() {
            let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        }
    });
}

fn allocations_here() -> u64 {
    ALLOCATIONS.try_with(Cell::get).unwrap_or(0)
}

/// The system allocator, counting each thread's allocations while that
/// thread is watched ([`allocations_in`], [`AllocProbe`]). A test binary
/// that checks the realtime contract installs it:
///
/// ```ignore
/// #[global_allocator]
/// static ALLOC: kerf_rt::testing::CountingAllocator = kerf_rt::testing::CountingAllocator;
/// ```
///
/// The counters are per thread, so tests running in parallel do not see
/// each other's allocations.
pub struct CountingAllocator;

// SAFETY: every call defers to the system allocator with the same arguments;
// the counting touches only const-initialised thread locals without
// destructors (no allocation, no reentrancy).
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: the caller's contract is `System.alloc`'s.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        count_one();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count_one();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Runs `f` with this thread watched: its result and how many allocations
/// it made (0 unless [`CountingAllocator`] is the global allocator).
pub fn allocations_in<R>(f: impl FnOnce() -> R) -> (R, u64) {
    let was = WATCHING.with(|w| w.replace(true));
    let before = allocations_here();
    let r = f();
    let n = allocations_here() - before;
    WATCHING.with(|w| w.set(was));
    (r, n)
}

/// Whether [`CountingAllocator`] is the global allocator (a probe that cannot
/// see allocations must not pass).
pub fn counting_allocator_installed() -> bool {
    let ((), n) = allocations_in(|| {
        let b = std::hint::black_box(Box::new(0u64));
        drop(b);
    });
    n > 0
}

/// Where an [`AllocProbe`] first saw an allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AllocSite {
    Execute,
    Event,
    /// On the realtime loop thread between two calls to the backend (the
    /// loop's own hot path).
    Loop,
}

/// Wraps a backend and counts the allocations its `execute` and `event`
/// make (those that succeed: building the error that ends a run may
/// allocate). With `whole_thread`, the loop thread is watched from the first
/// call on, so the loop's own work between calls counts too (for
/// [`Pacing::WallClock`] backends run by `run_job`, whose loop thread is the
/// job's own; never for a backend driven from the test's thread).
pub struct AllocProbe<B> {
    pub inner: B,
    whole_thread: bool,
    /// Successful `execute` and `event` calls.
    pub calls: u64,
    pub allocations: u64,
    /// The first allocation: the call's index and where.
    pub first: Option<(u64, AllocSite)>,
    last_after: Option<u64>,
}

impl<B: Backend> AllocProbe<B> {
    pub fn new(inner: B, whole_thread: bool) -> Self {
        Self {
            inner,
            whole_thread,
            calls: 0,
            allocations: 0,
            first: None,
            last_after: None,
        }
    }

    fn note(&mut self, n: u64, site: AllocSite) {
        if n > 0 {
            self.allocations += n;
            if self.first.is_none() {
                self.first = Some((self.calls, site));
            }
        }
    }

    fn watched<R>(
        &mut self,
        site: AllocSite,
        f: impl FnOnce(&mut B) -> Result<R, BackendError>,
    ) -> Result<R, BackendError> {
        let before = allocations_here();
        if let Some(after) = self.last_after {
            self.note(before - after, AllocSite::Loop);
        }
        let was = WATCHING.with(|w| w.replace(true));
        let r = f(&mut self.inner);
        let after = allocations_here();
        WATCHING.with(|w| w.set(was || self.whole_thread));
        if r.is_ok() {
            self.note(after - before, site);
            self.calls += 1;
            self.last_after = self.whole_thread.then_some(after);
        } else {
            // The run ends here; what follows is the error path.
            self.last_after = None;
            self.whole_thread = false;
            WATCHING.with(|w| w.set(was));
        }
        r
    }
}

impl<B: Backend> Backend for AllocProbe<B> {
    fn name(&self) -> &'static str {
        self.inner.name()
    }
    fn pacing(&self) -> Pacing {
        self.inner.pacing()
    }
    fn start(&mut self, setup: &Setup) -> Result<(), BackendError> {
        self.last_after = None;
        self.inner.start(setup)
    }
    fn execute(&mut self, s: &Sample) -> Result<(), BackendError> {
        self.watched(AllocSite::Execute, |b| b.execute(s))
    }
    fn event(&mut self, e: &Event) -> Result<(), BackendError> {
        self.watched(AllocSite::Event, |b| b.event(e))
    }
    fn finish(&mut self) -> Result<String, BackendError> {
        self.last_after = None;
        self.inner.finish()
    }
}

/// The realtime contract, checked: `backend` runs a job through `run_job`
/// (its realtime loop for a [`Pacing::WallClock`] backend) with a feed hold,
/// a stall of the producer while held (an underrun at rest: the loop holds
/// the position), a resume, spindle and coolant events, and a stall in
/// motion (an underrun at speed: the loop brakes on the source's tail, or a
/// board holds for underrun and resumes); no successful `execute` or `event`
/// may allocate, nor (for a wall-clock backend) the loop thread between
/// them. Needs [`CountingAllocator`] as the test binary's global allocator.
/// Moves stay within ±10 mm of the origin of the [`setup_xyz`] machine; the
/// job must end completed or stopped by the underrun. Returns the report's
/// outcome and the number of calls watched.
pub fn realtime_conformance<B: Backend>(backend: B) -> Result<String, String> {
    if !counting_allocator_installed() {
        return Err(
            "the allocation probe needs testing::CountingAllocator as the test \
                    binary's #[global_allocator]"
                .into(),
        );
    }
    let period_s = 0.001;
    let stall = std::time::Duration::from_millis(300);
    let name = backend.name();
    let wall = backend.pacing() == Pacing::WallClock;
    let a = [0.0, 0.0, 0.0];
    let b = [6.0, -4.0, 1.5];
    let c = [-3.0, 5.0, -1.0];
    let mut items = chain(
        vec![
            smooth_line(&a, &b, 0.3, period_s, 1),
            smooth_line(&b, &c, 0.3, period_s, 2),
            smooth_line(&c, &a, 0.3, period_s, 3),
        ],
        period_s,
    );
    // Spindle and coolant before the first sample and between the moves.
    let at = items
        .iter()
        .position(|i| matches!(i, Item::Sample(_)))
        .unwrap_or(0);
    items.insert(at, Item::Event(Event::Spindle { rpm: 12_000.0 }));
    items.insert(
        at,
        Item::Event(Event::Coolant {
            mist: false,
            flood: true,
        }),
    );
    if let Some(mid) = items
        .iter()
        .position(|i| matches!(i, Item::Event(Event::Line(3))))
    {
        items.insert(
            mid,
            Item::Event(Event::Coolant {
                mist: true,
                flood: false,
            }),
        );
    }
    let peak: Vec<f64> = (0..3).map(|i| peaks(&samples(&items), i).0).collect();
    let limits =
        crate::retime::RetimeLimits::for_axes(&peak, &[200.0; 3], &[2000.0; 3], &[50_000.0; 3]);
    let source = crate::retime::Retimed::new(VecSource::iter(items), period_s, limits);
    let control = crate::Control::new();
    let script: Vec<(u64, Action)> = vec![
        (120, Box::new(|c: &crate::Control| c.hold())),
        (
            300,
            Box::new(move |_: &crate::Control| std::thread::sleep(stall)),
        ),
        (450, Box::new(|c: &crate::Control| c.resume())),
        (
            700,
            Box::new(move |_: &crate::Control| std::thread::sleep(stall)),
        ),
    ];
    let mut source = Scripted::new(source, &control, script);
    let mut probe = AllocProbe::new(backend, wall);
    let cfg = crate::LoopConfig {
        period_s,
        lead_s: 0.02,
        fifo_priority: 0,
        lock_memory: false,
        spin_s: 0.0,
        producer_fifo: true,
    };
    let report = crate::run_job(
        &mut source,
        &mut probe,
        &setup_xyz(period_s, a),
        &cfg,
        &control,
    )
    .map_err(|e| format!("{name}: {e}"))?;
    let outcome = report.outcome.to_string();
    if !(report.outcome.is_completed() || matches!(report.outcome, crate::Outcome::Underrun { .. }))
    {
        return Err(format!("{name}: the job ended {outcome}"));
    }
    if probe.calls < 500 {
        return Err(format!(
            "{name}: only {} calls before the job ended {outcome}",
            probe.calls
        ));
    }
    if !source
        .states
        .iter()
        .any(|(_, s)| *s == crate::State::Hold { at_rest: true })
    {
        return Err(format!("{name}: the feed hold never came to rest"));
    }
    let k = report.counters;
    if wall && k.underruns == 0 {
        return Err(format!("{name}: the stalls made no underrun"));
    }
    if k.dead_stops > 0 {
        return Err(format!("{name}: the underrun at speed stopped dead"));
    }
    if probe.allocations > 0 {
        return Err(format!(
            "{name}: {} allocations in {} calls through hold, resume and underrun; the first \
             at call {:?}",
            probe.allocations, probe.calls, probe.first
        ));
    }
    Ok(format!(
        "{name}: {} calls, 0 allocations; {} underrun periods ({} brakes, {} dead stops); {outcome}; {}",
        probe.calls, k.underruns, k.underrun_brakes, k.dead_stops, report.backend_summary
    ))
}
