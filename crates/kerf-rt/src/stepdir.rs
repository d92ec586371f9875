//! The `stepdir` backend: step and direction signals per axis.
//!
//! Each axis turns its commanded position into a step count,
//! `round(pos_mm * steps_per_mm)`. Between two samples the position moves
//! linearly; every half-step it crosses is a step, its rising edge timed at the
//! exact crossing (rounded up to the nanosecond), so at every sample the count equals the
//! commanded position rounded to steps: never off by more than half a step, no
//! step lost. Pulses keep the configured timing (`[stepdir]`): high for at least
//! `min_pulse_s`, low for at least as long before the next, and a direction
//! change at least `dir_setup_s` before the next rising edge. An edge those rules
//! would push past its sample is an error, as is an axis asked for more than its
//! `max_step_rate_hz`; [`Prepass`] finds both before motion.
//!
//! The trace: every edge goes, through a second lock-free ring, to a writer
//! thread that writes a VCD file (1 ns timescale, one `step` and one `dir`
//! wire per axis, dir high = positive) that GTKWave opens. The loop thread does
//! no IO. `finish` reports steps per axis and the highest step rates.

use std::fmt::Write as _;
use std::io::Write;
use std::thread::JoinHandle;

use crate::backend::{
    Backend, BackendError, Event, MAX_AXES, Pacing, Sample, SampleProblem, Setup, TraceProblem,
};

/// Edges the trace ring holds (the writer drains it every millisecond).
const TRACE_RING: usize = 1 << 20;

/// One axis of the step generator.
#[derive(Debug, Clone, PartialEq)]
pub struct StepAxis {
    pub name: String,
    pub steps_per_mm: f64,
    pub max_step_rate_hz: f64,
}

/// The step generator's configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct StepDirConfig {
    pub axes: Vec<StepAxis>,
    pub min_pulse_s: f64,
    pub dir_setup_s: f64,
}

impl StepDirConfig {
    /// The axes and `[stepdir]` timing of `config`. Refused when an axis' maximum
    /// rate leaves no room for a pulse and a gap of `min_pulse_s` each.
    pub fn from_config(config: &kerf_config::Config) -> Result<Self, BackendError> {
        let c = Self {
            axes: config
                .axes
                .iter()
                .map(|a| StepAxis {
                    name: a.name.clone(),
                    steps_per_mm: a.steps_per_mm,
                    max_step_rate_hz: a.max_step_rate_hz,
                })
                .collect(),
            min_pulse_s: config.stepdir.min_pulse_s,
            dir_setup_s: config.stepdir.dir_setup_s,
        };
        c.validate()?;
        Ok(c)
    }

    fn validate(&self) -> Result<(), BackendError> {
        if !(self.min_pulse_s.is_finite() && self.min_pulse_s > 0.0) {
            return Err(BackendError::Setting {
                key: "stepdir.min_pulse_s",
                value: self.min_pulse_s,
                expected: "positive",
            });
        }
        if !(self.dir_setup_s.is_finite() && self.dir_setup_s >= 0.0) {
            return Err(BackendError::Setting {
                key: "stepdir.dir_setup_s",
                value: self.dir_setup_s,
                expected: "0 or more",
            });
        }
        if self.axes.len() > MAX_AXES {
            return Err(BackendError::TooManyAxes {
                backend: "stepdir",
                count: self.axes.len(),
                max: MAX_AXES,
            });
        }
        for a in &self.axes {
            if !(a.steps_per_mm.is_finite() && a.steps_per_mm > 0.0) {
                return Err(BackendError::StepsPerMm {
                    axis: a.name.clone(),
                });
            }
            let fastest = 1.0 / (2.0 * self.min_pulse_s);
            if a.max_step_rate_hz.is_nan()
                || a.max_step_rate_hz <= 0.0
                || a.max_step_rate_hz > fastest * (1.0 + 1e-12)
            {
                return Err(BackendError::PulseRate {
                    axis: a.name.clone(),
                    rate_hz: a.max_step_rate_hz,
                    min_pulse_s: self.min_pulse_s,
                    fastest_hz: fastest,
                });
            }
        }
        Ok(())
    }
}

/// One edge of one signal: signal `2 i` is axis i's step, `2 i + 1` its dir.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    /// Nanoseconds since the first sample.
    pub t_ns: u64,
    pub signal: u8,
    pub high: bool,
}

/// Steps of one axis over a run.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisSteps {
    pub name: String,
    /// Step pulses emitted, both directions.
    pub pulses: u64,
    /// Step count at the end (position in steps, from 0 mm).
    pub count: i64,
    /// Highest step rate asked for between two samples, steps/s.
    pub peak_rate_hz: f64,
    pub max_rate_hz: f64,
}

/// What a step/dir run did.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct StepSummary {
    pub axes: Vec<AxisSteps>,
    pub samples: u64,
    pub edges: u64,
}

impl std::fmt::Display for StepSummary {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "stepdir: {} samples, {} edges", self.samples, self.edges)?;
        let mut top: Option<&AxisSteps> = None;
        for a in &self.axes {
            write!(
                f,
                "\n  {}: {} steps (count {:+}), highest rate {:.0} steps/s of {:.0}",
                a.name, a.pulses, a.count, a.peak_rate_hz, a.max_rate_hz
            )?;
            if top.is_none_or(|t| a.peak_rate_hz > t.peak_rate_hz) {
                top = Some(a);
            }
        }
        if let Some(t) = top {
            write!(
                f,
                "\n  highest step rate: {:.0} steps/s on {}",
                t.peak_rate_hz, t.name
            )?;
        }
        Ok(())
    }
}

/// One axis' step state.
#[derive(Debug, Clone)]
struct Stepper {
    steps_per_mm: f64,
    max_rate_hz: f64,
    count: i64,
    dir_up: bool,
    /// Time of the last falling step edge (ns); the next rise waits a pulse width after it.
    last_fall: i64,
    /// Earliest next rising edge after a direction change (ns).
    dir_ready: i64,
    pulses: u64,
    peak_rate_hz: f64,
}

/// The step generator without its output: shared by the backend and [`prepass`].
struct Engine {
    names: Vec<String>,
    steppers: Vec<Stepper>,
    pulse_ns: i64,
    dir_setup_ns: i64,
    /// Time (ns since the first sample) and step positions of the previous sample.
    prev_t: i64,
    prev_steps: [f64; MAX_AXES],
    origin_ns: Option<i64>,
    /// This period's edges (and the pulses' falling edges left from the last one).
    buf: Vec<Edge>,
    /// Edges after the last sample, carried into the next period.
    pending: Vec<Edge>,
    samples: u64,
    edges: u64,
}

impl Engine {
    fn new(cfg: &StepDirConfig) -> Self {
        Self {
            names: cfg.axes.iter().map(|a| a.name.clone()).collect(),
            steppers: cfg
                .axes
                .iter()
                .map(|a| Stepper {
                    steps_per_mm: a.steps_per_mm,
                    max_rate_hz: a.max_step_rate_hz,
                    count: 0,
                    dir_up: true,
                    last_fall: i64::MIN / 4,
                    dir_ready: i64::MIN / 4,
                    pulses: 0,
                    peak_rate_hz: 0.0,
                })
                .collect(),
            pulse_ns: (cfg.min_pulse_s * 1e9).ceil() as i64,
            dir_setup_ns: (cfg.dir_setup_s * 1e9).ceil() as i64,
            prev_t: 0,
            prev_steps: [0.0; MAX_AXES],
            origin_ns: None,
            buf: Vec::new(),
            pending: Vec::new(),
            samples: 0,
            edges: 0,
        }
    }

    /// Allocates the edge buffers for `setup.period_s` and puts every axis at
    /// the start position.
    fn start(&mut self, setup: &Setup) -> Result<(), BackendError> {
        if setup.axes.len() != self.names.len()
            || setup.axes.iter().zip(&self.names).any(|(a, b)| a != b)
        {
            return Err(BackendError::Axes {
                backend: "stepdir",
                job: setup.axes.iter().map(|a| a.to_string()).collect(),
                machine: self.names.iter().map(|a| a.to_string()).collect(),
            });
        }
        let mut cap = 0usize;
        for (i, st) in self.steppers.iter_mut().enumerate() {
            let s = setup.start_mm[i] * st.steps_per_mm;
            if !s.is_finite() || s.abs() > 1e15 {
                return Err(BackendError::StartNotSteps {
                    axis: self.names[i].to_string(),
                    pos_mm: setup.start_mm[i],
                });
            }
            st.count = s.round() as i64;
            self.prev_steps[i] = s;
            let per_period = (st.max_rate_hz * setup.period_s).ceil().min(1e7) as usize;
            cap += 2 * (per_period + 2) + 2;
        }
        self.buf = Vec::with_capacity(cap + self.names.len());
        self.pending = Vec::with_capacity(2 * self.names.len() + 2);
        self.origin_ns = None;
        self.samples = 0;
        self.edges = 0;
        Ok(())
    }

    /// Steps from the previous sample to `s`; hands the edges that are due
    /// (up to `s`'s time, in time order) to `emit`.
    fn step(
        &mut self,
        s: &Sample,
        emit: &mut impl FnMut(&[Edge]) -> Result<(), BackendError>,
    ) -> Result<(), BackendError> {
        if !s.t_s.is_finite() || s.t_s.abs() > 1e9 {
            return Err(BackendError::Sample {
                backend: "stepdir",
                t_s: s.t_s,
                problem: SampleProblem::Time,
            });
        }
        let t_abs = (s.t_s * 1e9).round() as i64;
        let origin = *self.origin_ns.get_or_insert(t_abs);
        let t1 = t_abs - origin;
        let t0 = if self.samples == 0 { t1 } else { self.prev_t };
        if t1 < t0 {
            return Err(BackendError::Sample {
                backend: "stepdir",
                t_s: s.t_s,
                problem: SampleProblem::BackInTime,
            });
        }
        self.buf.clear();
        self.buf.append(&mut self.pending);
        let (w, ds) = (self.pulse_ns, self.dir_setup_ns);
        for (i, st) in self.steppers.iter_mut().enumerate() {
            let s0 = self.prev_steps[i];
            let s1 = s.pos_mm[i] * st.steps_per_mm;
            if !s1.is_finite() || s1.abs() > 1e15 {
                return Err(BackendError::Sample {
                    backend: "stepdir",
                    t_s: s.t_s,
                    problem: SampleProblem::NotAStepCount {
                        axis: self.names[i].to_string(),
                        pos_mm: s.pos_mm[i],
                    },
                });
            }
            let target = s1.round() as i64;
            let dt = t1 - t0;
            if dt > 0 {
                let rate = (s1 - s0).abs() / (dt as f64 * 1e-9);
                st.peak_rate_hz = st.peak_rate_hz.max(rate);
                if rate > st.max_rate_hz * (1.0 + 1e-9) {
                    return Err(step_rate(&self.names[i], rate, st.max_rate_hz));
                }
            }
            while st.count != target {
                let up = target > st.count;
                let boundary = st.count as f64 + if up { 0.5 } else { -0.5 };
                let frac = if s1 != s0 {
                    ((boundary - s0) / (s1 - s0)).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                // At or just after the crossing, and inside (t0, t1]: a sample's count
                // is the rises up to and including its time.
                let desired = (t0 + (frac * dt as f64).ceil() as i64).clamp(t0 + 1, t1.max(t0 + 1));
                if up != st.dir_up {
                    let t_dir = (desired - ds).max(st.last_fall).max(t0);
                    push(
                        &mut self.buf,
                        Edge {
                            t_ns: t_dir as u64,
                            signal: (2 * i + 1) as u8,
                            high: up,
                        },
                    )?;
                    st.dir_up = up;
                    st.dir_ready = t_dir + ds;
                }
                let rise = desired.max(st.dir_ready).max(st.last_fall + w);
                if rise > t1 {
                    if dt == 0 {
                        return Err(step_rate(&self.names[i], f64::INFINITY, st.max_rate_hz));
                    }
                    return Err(BackendError::Pulses {
                        axis: self.names[i].to_string(),
                        t_s: s.t_s,
                        pulse_ns: w,
                        dir_setup_ns: ds,
                    });
                }
                push(
                    &mut self.buf,
                    Edge {
                        t_ns: rise as u64,
                        signal: (2 * i) as u8,
                        high: true,
                    },
                )?;
                push(
                    &mut self.buf,
                    Edge {
                        t_ns: (rise + w) as u64,
                        signal: (2 * i) as u8,
                        high: false,
                    },
                )?;
                st.last_fall = rise + w;
                st.count += if up { 1 } else { -1 };
                st.pulses += 1;
            }
            self.prev_steps[i] = s1;
        }
        self.prev_t = t1;
        self.samples += 1;
        self.buf.sort_unstable_by_key(|e| (e.t_ns, e.signal));
        let due = self.buf.partition_point(|e| e.t_ns <= t1 as u64);
        self.pending.extend_from_slice(&self.buf[due..]);
        self.edges += due as u64;
        emit(&self.buf[..due])
    }

    /// Hands the edges still pending (falling edges after the last sample) to `emit`.
    fn flush(
        &mut self,
        emit: &mut impl FnMut(&[Edge]) -> Result<(), BackendError>,
    ) -> Result<(), BackendError> {
        self.pending.sort_unstable_by_key(|e| (e.t_ns, e.signal));
        self.edges += self.pending.len() as u64;
        let r = emit(&self.pending);
        self.pending.clear();
        r
    }

    fn summary(&self) -> StepSummary {
        StepSummary {
            axes: self
                .names
                .iter()
                .zip(&self.steppers)
                .map(|(n, s)| AxisSteps {
                    name: n.clone(),
                    pulses: s.pulses,
                    count: s.count,
                    peak_rate_hz: s.peak_rate_hz,
                    max_rate_hz: s.max_rate_hz,
                })
                .collect(),
            samples: self.samples,
            edges: self.edges,
        }
    }
}

fn push(buf: &mut Vec<Edge>, e: Edge) -> Result<(), BackendError> {
    if buf.len() == buf.capacity() {
        return Err(BackendError::Edges {
            capacity: buf.capacity(),
        });
    }
    buf.push(e);
    Ok(())
}

fn step_rate(axis: &str, rate_hz: f64, max_hz: f64) -> BackendError {
    BackendError::StepRate {
        axis: axis.to_string(),
        rate_hz,
        max_hz,
    }
}

/// The step generator without output, fed one sample at a time: the check
/// before motion. Its errors are the ones the real run would stop with.
pub struct Prepass {
    engine: Engine,
}

impl Prepass {
    pub fn new(cfg: &StepDirConfig, setup: &Setup) -> Result<Self, BackendError> {
        cfg.validate()?;
        let mut engine = Engine::new(cfg);
        engine.start(setup)?;
        Ok(Self { engine })
    }

    pub fn sample(&mut self, s: &Sample) -> Result<(), BackendError> {
        self.engine.step(s, &mut |_: &[Edge]| Ok(()))
    }

    /// The steps the run would make.
    pub fn finish(mut self) -> Result<StepSummary, BackendError> {
        self.engine.flush(&mut |_: &[Edge]| Ok(()))?;
        Ok(self.engine.summary())
    }
}

/// [`Prepass`] over a whole sample stream.
pub fn prepass(
    cfg: &StepDirConfig,
    setup: &Setup,
    samples: impl IntoIterator<Item = Sample>,
) -> Result<StepSummary, BackendError> {
    let mut p = Prepass::new(cfg, setup)?;
    for s in samples {
        p.sample(&s)?;
    }
    p.finish()
}

/// The trace writer: the far end of the edge ring.
struct Trace {
    ring: rtrb::Producer<Edge>,
    writer: JoinHandle<std::io::Result<()>>,
}

/// The step/dir backend.
pub struct StepDir {
    cfg: StepDirConfig,
    engine: Engine,
    out: Option<Box<dyn Write + Send>>,
    trace: Option<Trace>,
    pacing: Pacing,
    /// Edges the trace ring had no room for.
    lost: u64,
}

impl StepDir {
    /// A step generator writing its VCD trace to `vcd` (buffer it), or none.
    pub fn new(
        cfg: StepDirConfig,
        vcd: Option<Box<dyn Write + Send>>,
    ) -> Result<Self, BackendError> {
        cfg.validate()?;
        Ok(Self {
            engine: Engine::new(&cfg),
            cfg,
            out: vcd,
            trace: None,
            pacing: Pacing::WallClock,
            lost: 0,
        })
    }

    /// Runs as fast as possible instead of in real time (traces, tests).
    pub fn as_fast_as_possible(mut self) -> Self {
        self.pacing = Pacing::AsFastAsPossible;
        self
    }

    pub fn summary(&self) -> StepSummary {
        self.engine.summary()
    }

    fn emit_into(
        trace: &mut Option<Trace>,
        lost: &mut u64,
    ) -> impl FnMut(&[Edge]) -> Result<(), BackendError> {
        move |edges: &[Edge]| {
            let Some(t) = trace.as_mut() else {
                return Ok(());
            };
            for e in edges {
                if t.ring.push(*e).is_err() {
                    *lost += 1;
                }
            }
            if *lost > 0 {
                return Err(BackendError::Trace(TraceProblem::Lost { lost: *lost }));
            }
            Ok(())
        }
    }
}

impl Backend for StepDir {
    fn name(&self) -> &'static str {
        "stepdir"
    }

    fn pacing(&self) -> Pacing {
        self.pacing
    }

    fn start(&mut self, setup: &Setup) -> Result<(), BackendError> {
        self.engine = Engine::new(&self.cfg);
        self.engine.start(setup)?;
        self.lost = 0;
        if let Some(out) = self.out.take() {
            let (ring, consumer) = rtrb::RingBuffer::new(TRACE_RING);
            let names = self.engine.names.clone();
            let writer = std::thread::Builder::new()
                .name("kerf-vcd".into())
                .spawn(move || write_vcd(out, &names, consumer))?;
            self.trace = Some(Trace { ring, writer });
        }
        Ok(())
    }

    fn execute(&mut self, s: &Sample) -> Result<(), BackendError> {
        let mut emit = Self::emit_into(&mut self.trace, &mut self.lost);
        self.engine.step(s, &mut emit)
    }

    fn event(&mut self, _event: &Event) -> Result<(), BackendError> {
        Ok(())
    }

    fn finish(&mut self) -> Result<String, BackendError> {
        let flushed = {
            let mut emit = Self::emit_into(&mut self.trace, &mut self.lost);
            self.engine.flush(&mut emit)
        };
        let mut summary = self.engine.summary().to_string();
        if let Some(t) = self.trace.take() {
            drop(t.ring);
            match t.writer.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return Err(BackendError::Io(e)),
                Err(_) => {
                    return Err(BackendError::Trace(TraceProblem::Panicked));
                }
            }
            let _ = write!(summary, "\n  trace: {} edges", self.engine.edges);
        }
        flushed?;
        Ok(summary)
    }
}

/// VCD identifier of signal `i`: printable ASCII from '!'.
fn vcd_id(i: usize) -> char {
    char::from(b'!' + i as u8)
}

fn write_vcd(
    out: Box<dyn Write + Send>,
    axes: &[String],
    mut ring: rtrb::Consumer<Edge>,
) -> std::io::Result<()> {
    let mut w = std::io::BufWriter::with_capacity(1 << 16, out);
    writeln!(w, "$version kerf stepdir $end")?;
    writeln!(w, "$timescale 1ns $end")?;
    writeln!(w, "$scope module kerf $end")?;
    for (i, a) in axes.iter().enumerate() {
        writeln!(w, "$var wire 1 {} {a}_step $end", vcd_id(2 * i))?;
        writeln!(w, "$var wire 1 {} {a}_dir $end", vcd_id(2 * i + 1))?;
    }
    writeln!(w, "$upscope $end")?;
    writeln!(w, "$enddefinitions $end")?;
    writeln!(w, "#0")?;
    writeln!(w, "$dumpvars")?;
    for i in 0..axes.len() {
        writeln!(w, "0{}", vcd_id(2 * i))?;
        writeln!(w, "1{}", vcd_id(2 * i + 1))?;
    }
    writeln!(w, "$end")?;
    let mut now = 0u64;
    loop {
        let finished = ring.is_abandoned();
        while let Ok(e) = ring.pop() {
            if e.t_ns != now {
                writeln!(w, "#{}", e.t_ns)?;
                now = e.t_ns;
            }
            writeln!(
                w,
                "{}{}",
                if e.high { '1' } else { '0' },
                vcd_id(e.signal as usize)
            )?;
        }
        if finished {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }
    w.flush()
}
