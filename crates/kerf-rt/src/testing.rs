//! Test sources, a recording backend and the backend conformance checks, for
//! tests and benchmarks (here and in the crates that implement a backend or a
//! source). Nothing in the machine's own path uses this module.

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
    F: FnMut(&Commands) -> Result<Option<Item>, String> + Send,
{
    type Error = String;
    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, String> {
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
