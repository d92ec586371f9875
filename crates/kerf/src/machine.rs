//! The real-time faces of `kerf run`: `--backend sim` (the simulated machine)
//! and `--backend stepdir` (step/dir signals, `--output trace.vcd`).
//!
//! Before the first sample, one pass over the program (validation included)
//! finds the extent of every axis, checked against the travel (refused with
//! the line that leaves it), the peak axis speeds (the override's limits) and,
//! for stepdir, every step rate and pulse (refused with its line). Then the
//! program runs in real time through `kerf_rt::run_job`: the sampler on its own
//! thread, time-scaled under the operator's commands by
//! `kerf_rt::retime::Retimed` (until the planner obeys them itself), executed
//! by the loop. A progress bar shows on a terminal (nothing when stdout is not
//! one), the keys and signals below act on the machine, and a summary closes:
//! program time, wall time, samples, deadline misses, worst lateness,
//! underruns, then the backend's own. Exit status: 0 completed, 1 refused
//! before motion, 2 usage or IO, 3 stopped before the end (abort, emergency
//! stop, fault).
//!
//! Keys (when stdin is a terminal; no Enter needed):
//!
//! | key | does |
//! |---|---|
//! | space | hold / resume |
//! | `!` | feed hold |
//! | `~` | resume |
//! | `+` | feed override +10 % |
//! | `-` | feed override -10 % |
//! | `0` | feed override back to 100 % |
//! | `q` | abort: stop within the limits |
//! | `e` | emergency stop: at once |
//!
//! Signals: SIGINT (Ctrl-C) and SIGTERM abort, a second one is an emergency
//! stop; SIGTSTP (Ctrl-Z) holds, SIGCONT resumes; SIGUSR1 and SIGUSR2 raise and
//! lower the override by 10 %.

use std::io::{self, IsTerminal, Write};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

use kerf_rt::retime::{RetimeLimits, Retimed};
use kerf_rt::sim::{self, Bounds, Sim};
use kerf_rt::stepdir::{Prepass, StepDir, StepDirConfig};
use kerf_rt::{
    Backend, Control, Event, Item, LoopConfig, MAX_AXES, Outcome, Report, Sample, State, run_job,
};

use crate::run::{self, Failure, SampleSink};

mod board;

/// The real-time backends `kerf run` drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    Sim,
    StepDir,
    Board,
}

impl Choice {
    fn describe(self) -> &'static str {
        match self {
            Choice::Sim => "the simulated machine (sim)",
            Choice::StepDir => "the step/dir generator (stepdir)",
            Choice::Board => "the kerf-link board (board)",
        }
    }
}

/// Exit status of a run that started but did not complete (abort, emergency
/// stop, fault); 0, 1 and 2 are as for the dry run.
const STOPPED: u8 = 3;

/// `kerf run PROGRAM --backend sim|stepdir`.
pub fn run(args: &run::Args, choice: Choice) -> ExitCode {
    match run_inner(args, choice) {
        Ok(code) => code,
        Err(f) => f.report("run"),
    }
}

fn sample_of(t_s: f64, position: &[f64]) -> Sample {
    Sample::new(t_s, position)
}

/// Pass 1: the program's extent per axis, its peak axis speeds, its length,
/// and for stepdir every step rate and pulse, before anything moves.
struct Check {
    bounds: Bounds,
    peak_vel_mm_s: [f64; MAX_AXES],
    first: Option<Sample>,
    prev: Option<Sample>,
    samples: u64,
    steps: Option<Prepass>,
    /// Why the step generator refused the program, with the line.
    refused: Option<String>,
    steps_config: Option<StepDirConfig>,
    axes: Vec<String>,
    period_s: f64,
    /// The machine state the program leaves (pass 1's interpreter).
    machine: Option<kerf_gcode::MachineState>,
}

impl SampleSink for Check {
    fn sample(&mut self, t_s: f64, line: u32, position: &[f64]) -> io::Result<()> {
        let s = sample_of(t_s, position);
        self.bounds.include_point(line, position);
        if let Some(p) = self.prev {
            let dt = s.t_s - p.t_s;
            if dt > 0.0 {
                for (i, v) in self
                    .peak_vel_mm_s
                    .iter_mut()
                    .enumerate()
                    .take(position.len())
                {
                    *v = v.max((s.pos_mm[i] - p.pos_mm[i]).abs() / dt);
                }
            }
        }
        if self.first.is_none() {
            self.first = Some(s);
            if let Some(cfg) = &self.steps_config {
                let setup = kerf_rt::Setup {
                    axes: self.axes.clone(),
                    period_s: self.period_s,
                    start_mm: s.pos_mm,
                };
                match Prepass::new(cfg, &setup) {
                    Ok(p) => self.steps = Some(p),
                    Err(e) => return self.refuse(format!("{e}")),
                }
            }
        }
        if let Some(p) = &mut self.steps
            && let Err(e) = p.sample(&s)
        {
            return self.refuse(format!("line {line}: {e}"));
        }
        self.prev = Some(s);
        self.samples += 1;
        Ok(())
    }
}

impl Check {
    fn refuse(&mut self, why: String) -> io::Result<()> {
        self.refused = Some(why);
        Err(io::Error::other("refused"))
    }
}

/// Pass 2: the samples, as the loop's items, into a bounded channel; a `Line`
/// event whenever the source line changes.
struct Feed {
    tx: std::sync::mpsc::SyncSender<Result<Item, kerf_rt::BackendError>>,
    line: u32,
}

impl SampleSink for Feed {
    fn sample(&mut self, t_s: f64, line: u32, position: &[f64]) -> io::Result<()> {
        let gone = |_| io::Error::from(io::ErrorKind::BrokenPipe);
        if line != self.line && line != 0 {
            self.line = line;
            self.tx
                .send(Ok(Item::Event(Event::Line(line))))
                .map_err(gone)?;
        }
        self.tx
            .send(Ok(Item::Sample(sample_of(t_s, position))))
            .map_err(gone)
    }
}

fn run_inner(args: &run::Args, choice: Choice) -> Result<ExitCode, Failure> {
    let mut setup = run::Setup::new(&args.sample)?;
    setup.verify |= args.verify;
    if choice == Choice::Board {
        // A real board: its probe is not the simulated surface. With the
        // planned profile the board probes and reads its inputs itself
        // (`board`: pass 1 checks the program with every probe running to
        // its end point and every M66 waiting its timeout).
        setup.inputs = if setup.profile == run::Profile::Planned {
            kerf_interp::sim_world::Inputs::Board { waits: true }
        } else {
            kerf_interp::sim_world::Inputs::Unavailable
        };
    }
    if args.verify && setup.profile != run::Profile::Planned {
        return Err(Failure::Usage(
            "--verify checks the planned profile's contract; the constant profile keeps no limits by design".into(),
        ));
    }
    let config = &setup.config.clone();
    let program = setup.program.display().to_string();
    if choice != Choice::StepDir && args.output.is_some() {
        return Err(Failure::Usage(
            "--output is for --backend dry-run (samples) and stepdir (the VCD trace)".into(),
        ));
    }
    let steps_config = match choice {
        Choice::StepDir => {
            Some(StepDirConfig::from_config(config).map_err(|e| Failure::Usage(e.to_string()))?)
        }
        Choice::Sim | Choice::Board => None,
    };

    // Pass 1, before motion: validation, travel, step rates.
    let mut check = Check {
        bounds: Bounds::new(),
        peak_vel_mm_s: [0.0; MAX_AXES],
        first: None,
        prev: None,
        samples: 0,
        steps: None,
        refused: None,
        steps_config: steps_config.clone(),
        axes: setup.axes.clone(),
        period_s: setup.period_s,
        machine: None,
    };
    let checked = run::sample_program(&setup, &mut check, None);
    if let Ok(summary) = &checked {
        check.machine = Some(summary.machine.clone());
    }
    if let Some(why) = check.refused.take() {
        return Err(Failure::Invalid(vec![format!("{program}: {why}")]));
    }
    // A breach of the sample stream's contract found before motion: the
    // program is refused, nothing moves.
    let checked = checked.map_err(|f| match f {
        Failure::Stopped(m) => Failure::Invalid(vec![m]),
        f => f,
    });
    let smoothed = checked?.smoothing;
    sim::check_travel(&check.bounds, &sim::machine_axes(config))
        .map_err(|e| Failure::Invalid(vec![format!("{program}: {e}")]))?;
    if let Some(p) = check.steps.take() {
        p.finish()
            .map_err(|e| Failure::Invalid(vec![format!("{program}: {e}")]))?;
    }
    let start_mm = check.first.map_or([0.0; MAX_AXES], |s| s.pos_mm);
    let rt_setup = kerf_rt::Setup {
        axes: setup.axes.clone(),
        period_s: setup.period_s,
        start_mm,
    };

    if choice == Choice::Board && setup.profile == run::Profile::Planned {
        let port = args
            .port
            .clone()
            .or_else(|| config.board.port.clone())
            .ok_or_else(|| {
                Failure::Usage("--backend board needs --port DEVICE (or [board] port)".into())
            })?;
        if io::stdin().is_terminal() {
            crate::report!(
                "kerf run: keys: space hold/resume, + / - override by 10 %, 0 override 100 %, q abort, e emergency stop"
            );
        }
        let control = Control::new();
        return board::run(board::BoardRun {
            setup: &mut setup,
            program: &program,
            port,
            start_mm,
            loop_cfg: LoopConfig {
                period_s: rt_setup.period_s,
                ..LoopConfig::from_config(config)
            },
            control: &control,
            pulled: Arc::new(AtomicU64::new(0)),
            total_samples: check.samples,
            smoothing_line: smoothed
                .filter(|st| st.moves_smoothed > 0 || st.merged_moves > 0)
                .map_or(String::new(), |st| {
                    format!("smoothing: {}\n", run::smoothing_text(&st))
                }),
        });
    }
    let mut backend: Box<dyn Backend> = match (choice, steps_config) {
        (Choice::StepDir, Some(cfg)) => {
            let vcd: Option<Box<dyn Write + Send>> = match &args.output {
                Some(p) => {
                    let f = std::fs::File::create(p)
                        .map_err(|e| Failure::Usage(format!("{}: {e}", p.display())))?;
                    Some(Box::new(io::BufWriter::with_capacity(1 << 16, f)))
                }
                None => None,
            };
            Box::new(StepDir::new(cfg, vcd).map_err(|e| Failure::Usage(e.to_string()))?)
        }
        (Choice::Board, _) => {
            let port = args
                .port
                .clone()
                .or_else(|| config.board.port.clone())
                .ok_or_else(|| {
                    Failure::Usage("--backend board needs --port DEVICE (or [board] port)".into())
                })?;
            let mut cfg = config.clone();
            cfg.period_s = setup.period_s;
            Box::new(
                kerf_link::BoardBackend::open(&port, &cfg)
                    .map_err(|e| Failure::Usage(e.to_string()))?,
            )
        }
        _ => Box::new(Sim::new(config)),
    };

    // Pass 2, in real time. The planned profile: the program's moves fed
    // from their own thread to the planner, which obeys the operator itself.
    // The constant profile: the sampler on its own thread, time-scaled under
    // the operator's commands on the producer thread.
    let pulled = Arc::new(AtomicU64::new(0));
    // The machine state the program leaves, from the planned reader.
    let (state_tx, state_rx) = std::sync::mpsc::channel::<kerf_gcode::MachineState>();
    let mut source: Box<dyn kerf_rt::MotionSource<Error = kerf_rt::BackendError>> =
        if setup.profile == run::Profile::Planned {
            let mut cfg = config.clone();
            cfg.period_s = setup.period_s;
            cfg.interpolator = setup.interp;
            let (feeder, mut planned) = kerf_rt::planned::channel(&cfg, start_mm)
                .map_err(|e| Failure::Usage(e.to_string()))?;
            planned.set_verify(setup.verify);
            let mut moves = run::ProgramMoves::open(&setup)?;
            let state_tx = state_tx.clone();
            std::thread::Builder::new()
                .name("kerf-reader".into())
                .spawn(move || {
                    for m in moves.by_ref() {
                        let Ok(m) = m else { return };
                        if !feeder.push_waiting(m) {
                            return;
                        }
                    }
                    let _ = state_tx.send(moves.machine().clone());
                    feeder.finish();
                })
                .map_err(|e| Failure::Usage(format!("cannot start the reader: {e}")))?;
            Box::new(Counted::new(planned, pulled.clone()))
        } else {
            let (tx, rx) = std::sync::mpsc::sync_channel(4096);
            let stream_setup = setup.clone();
            std::thread::Builder::new()
                .name("kerf-sampler".into())
                .spawn(move || {
                    let mut feed = Feed { tx, line: 0 };
                    match run::sample_program(&stream_setup, &mut feed, None) {
                        Ok(_) | Err(Failure::BrokenPipe) => {}
                        Err(Failure::Usage(m) | Failure::Stopped(m)) => {
                            drop(feed.tx.send(Err(kerf_rt::BackendError::Source(m))))
                        }
                        Err(Failure::Invalid(m)) => drop(
                            feed.tx
                                .send(Err(kerf_rt::BackendError::Source(m.join("; ")))),
                        ),
                    }
                })
                .map_err(|e| Failure::Usage(format!("cannot start the sampler: {e}")))?;
            let v_max: Vec<f64> = config.axes.iter().map(|a| a.max_velocity_mm_s).collect();
            let a_max: Vec<f64> = config.axes.iter().map(|a| a.max_accel_mm_s2).collect();
            let j_max: Vec<f64> = config.axes.iter().map(|a| a.max_jerk_mm_s3).collect();
            let limits = RetimeLimits::for_axes(
                &check.peak_vel_mm_s[..v_max.len().min(MAX_AXES)],
                &v_max,
                &a_max,
                &j_max,
            );
            let counter = pulled.clone();
            let stream = rx.into_iter().inspect(move |it| {
                if let Ok(Item::Sample(_)) = it {
                    counter.fetch_add(1, Ordering::Relaxed);
                }
            });
            Box::new(Retimed::new(stream, setup.period_s, limits))
        };
    let loop_cfg = LoopConfig {
        period_s: setup.period_s,
        ..LoopConfig::from_config(config)
    };
    let control = Control::new();

    if io::stdin().is_terminal() {
        crate::report!(
            "kerf run: keys: space hold/resume, + / - override by 10 %, 0 override 100 %, q abort, e emergency stop"
        );
    }
    let ui = Ui::start(&control, pulled, check.samples);
    let result = run_job(&mut source, &mut *backend, &rt_setup, &loop_cfg, &control);
    ui.stop();
    drop(source);
    let report = result.map_err(|e| Failure::Usage(format!("{program}: {e}")))?;
    for w in &report.warnings {
        crate::report!("kerf run: warning: {w}");
    }
    let mut out = io::stdout().lock();
    let text = format!(
        "kerf run: {program} on {}, period {} s\n{}{}{}\n{}",
        choice.describe(),
        setup.period_s,
        summary(&report),
        // Said only when the smoother did something.
        smoothed
            .filter(|st| st.moves_smoothed > 0 || st.merged_moves > 0)
            .map_or(String::new(), |st| format!(
                "smoothing: {}\n",
                run::smoothing_text(&st)
            )),
        report.backend_summary,
        match (&args.output, choice) {
            (Some(p), Choice::StepDir) => format!("trace written to {}\n", p.display()),
            _ => String::new(),
        }
    );
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .map_err(|e| Failure::Usage(format!("stdout: {e}")))?;
    drop(state_tx);
    if report.outcome.is_completed() {
        // Offsets and tools the program set are kept (not after an abort: the
        // interpreter reads ahead of the machine).
        let machine = match state_rx.try_recv() {
            Ok(m) => Some(m),
            Err(_) => check.machine.take(),
        };
        if let Some(m) = machine {
            setup.save_state(&m)?;
        }
    }
    Ok(if report.outcome.is_completed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(STOPPED)
    })
}

/// Counts the samples of the program a source yields (the progress bar):
/// once the source says it is held at rest ([`Item::Held`]: a feed hold, an
/// M0 pause, a tool change), the samples that only repeat that position are
/// not progress, and the count stays until the machine moves again.
struct Counted<S> {
    inner: S,
    pulled: Arc<AtomicU64>,
    /// Held at rest (since `Item::Held`), at this position once the first
    /// sample after it came.
    held_at: Option<Option<[f64; MAX_AXES]>>,
}

impl<S> Counted<S> {
    fn new(inner: S, pulled: Arc<AtomicU64>) -> Self {
        Self {
            inner,
            pulled,
            held_at: None,
        }
    }
}

impl<S: kerf_rt::MotionSource> kerf_rt::MotionSource for Counted<S> {
    type Error = kerf_rt::BackendError;
    fn next(&mut self, cmd: &kerf_rt::Commands) -> Result<Option<Item>, Self::Error> {
        let item = self.inner.next(cmd).map_err(Into::into)?;
        match &item {
            // The next sample is the position it rests at.
            Some(Item::Held) => self.held_at = Some(None),
            Some(Item::Sample(s)) => {
                let resting = match self.held_at {
                    Some(Some(at)) => at == s.pos_mm,
                    Some(None) => {
                        self.held_at = Some(Some(s.pos_mm));
                        true
                    }
                    None => false,
                };
                if resting {
                    // No progress while the machine stands held.
                } else {
                    self.held_at = None;
                    self.pulled.fetch_add(1, Ordering::Relaxed);
                }
            }
            _ => {}
        }
        Ok(item)
    }
    fn braking_tail(&mut self, max: usize, tail: &mut Vec<kerf_rt::Sample>) -> bool {
        self.inner.braking_tail(max, tail)
    }
}

/// `--backend dry-run`: run.rs's sample stream printed by kerf-rt's dry-run
/// backend, through the same `Backend` trait as the machines, as fast as the
/// samples come. The backend starts (the CSV header) at the first sample, once
/// the program has passed validation, or at `finish` if there was none.
pub struct DrySink {
    backend: kerf_rt::dryrun::DryRun,
    axes: Vec<String>,
    period_s: f64,
    started: bool,
}

impl DrySink {
    pub fn new(
        out: Box<dyn Write + Send>,
        format: kerf_rt::dryrun::Format,
        setup: &run::Setup,
    ) -> Self {
        Self {
            backend: kerf_rt::dryrun::DryRun::new(out, format),
            axes: setup.axes.clone(),
            period_s: setup.period_s,
            started: false,
        }
    }

    fn start(&mut self, start_mm: &[f64]) -> io::Result<()> {
        if !self.started {
            self.started = true;
            let start_mm = sample_of(0.0, start_mm).pos_mm;
            self.backend
                .start(&kerf_rt::Setup {
                    axes: self.axes.clone(),
                    period_s: self.period_s,
                    start_mm,
                })
                .map_err(into_io)?;
        }
        Ok(())
    }

    /// Writes the header if no sample came, and flushes.
    pub fn finish(mut self) -> io::Result<()> {
        self.start(&[])?;
        self.backend.finish().map(drop).map_err(into_io)
    }
}

impl SampleSink for DrySink {
    fn sample(&mut self, t_s: f64, _line: u32, position: &[f64]) -> io::Result<()> {
        self.start(position)?;
        self.backend
            .execute(&sample_of(t_s, position))
            .map_err(into_io)
    }
}

/// Keeps an IO error's kind (a closed pipe stays a closed pipe).
fn into_io(e: kerf_rt::BackendError) -> io::Error {
    match e {
        kerf_rt::BackendError::Io(e) => e,
        other => io::Error::other(other.to_string()),
    }
}

fn axes_text(pos: &[f64; MAX_AXES], names: usize) -> String {
    let letters = ["x", "y", "z", "a", "b", "c"];
    (0..names.min(MAX_AXES))
        .map(|i| format!("{}={}", letters[i], pos[i]))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The closing summary: how it ended, program time, wall time, samples,
/// deadline misses, worst lateness, underruns.
pub fn summary(r: &Report) -> String {
    let stop = r
        .last
        .map(|s| axes_text(&s.pos_mm, 3))
        .unwrap_or_else(|| "the start".into());
    let how = match &r.outcome {
        Outcome::Completed => "completed".to_string(),
        Outcome::Aborted => format!(
            "aborted at line {}, stopped at {stop}; the machine is in alarm",
            r.line
        ),
        Outcome::EmergencyStop => format!("emergency stop at line {}, stopped at {stop}", r.line),
        Outcome::Fault(e) => format!(
            "stopped by a fault at line {}: {e}; stopped at {stop}",
            r.line
        ),
        Outcome::Underrun { line } => format!(
            "stopped: underrun at line {line}: the motion was not computed in time, the machine braked to rest at {stop}{}; the machine is in alarm",
            if r.counters.dead_stops > 0 {
                " (stopped dead: no braking tail)"
            } else {
                " along the path"
            }
        ),
    };
    format!(
        "{how}\nprogram time {:.3} s, wall time {:.3} s, samples {}, deadline misses {}, worst lateness {:.1} us, underruns {} (braked {}, dead stops {})\n",
        r.program_time_s,
        r.wall_time_s,
        r.counters.samples,
        r.counters.deadline_misses,
        r.counters.worst_lateness_s * 1e6,
        r.counters.underruns,
        r.counters.underrun_brakes,
        r.counters.dead_stops
    )
}

/// What a key does.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Key {
    ToggleHold,
    Hold,
    Resume,
    OverrideUp,
    OverrideDown,
    OverrideReset,
    Abort,
    EmergencyStop,
}

/// The key map (see the module documentation).
pub fn key(byte: u8) -> Option<Key> {
    Some(match byte {
        b' ' => Key::ToggleHold,
        b'!' => Key::Hold,
        b'~' => Key::Resume,
        b'+' | b'=' => Key::OverrideUp,
        b'-' | b'_' => Key::OverrideDown,
        b'0' => Key::OverrideReset,
        b'q' | b'Q' => Key::Abort,
        b'e' | b'E' => Key::EmergencyStop,
        _ => return None,
    })
}

/// Applies a key (or the signal mapped to it) to the machine.
pub fn apply(control: &Control, k: Key) {
    match k {
        Key::ToggleHold => {
            if control.commands().hold {
                control.resume()
            } else {
                control.hold()
            }
        }
        Key::Hold => control.hold(),
        Key::Resume => control.resume(),
        Key::OverrideUp => {
            control.adjust_feed_override(10);
        }
        Key::OverrideDown => {
            control.adjust_feed_override(-10);
        }
        Key::OverrideReset => {
            control.set_feed_override(100);
        }
        Key::Abort => control.abort(),
        Key::EmergencyStop => control.emergency_stop(),
    }
}

// Signals set bits here; the UI thread turns them into commands.
static PENDING: AtomicU32 = AtomicU32::new(0);
static INTERRUPTS: AtomicU32 = AtomicU32::new(0);
const SIG_HOLD: u32 = 1;
const SIG_RESUME: u32 = 2;
const SIG_UP: u32 = 4;
const SIG_DOWN: u32 = 8;

extern "C" fn on_signal(sig: libc::c_int) {
    // Only atomics: async-signal-safe.
    let bit = match sig {
        libc::SIGINT | libc::SIGTERM => {
            INTERRUPTS.fetch_add(1, Ordering::SeqCst);
            0
        }
        libc::SIGTSTP => SIG_HOLD,
        libc::SIGCONT => SIG_RESUME,
        libc::SIGUSR1 => SIG_UP,
        libc::SIGUSR2 => SIG_DOWN,
        _ => 0,
    };
    PENDING.fetch_or(bit, Ordering::SeqCst);
}

const SIGNALS: [libc::c_int; 6] = [
    libc::SIGINT,
    libc::SIGTERM,
    libc::SIGTSTP,
    libc::SIGCONT,
    libc::SIGUSR1,
    libc::SIGUSR2,
];

/// The handlers installed for a run, and the ones they replaced.
struct Signals {
    old: Vec<(libc::c_int, libc::sigaction)>,
}

impl Signals {
    fn install() -> Self {
        PENDING.store(0, Ordering::SeqCst);
        INTERRUPTS.store(0, Ordering::SeqCst);
        let mut old = Vec::new();
        for sig in SIGNALS {
            // SAFETY: a zeroed sigaction is valid; the handler only touches atomics;
            // `prev` receives the old action.
            unsafe {
                let mut act: libc::sigaction = std::mem::zeroed();
                act.sa_sigaction = on_signal as extern "C" fn(libc::c_int) as usize;
                act.sa_flags = libc::SA_RESTART;
                libc::sigemptyset(&mut act.sa_mask);
                let mut prev: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(sig, &act, &mut prev) == 0 {
                    old.push((sig, prev));
                }
            }
        }
        Self { old }
    }

    /// Turns what the signals asked for since the last call into commands.
    fn poll(&self, control: &Control, interrupts_seen: &mut u32) {
        let bits = PENDING.swap(0, Ordering::SeqCst);
        if bits & SIG_HOLD != 0 {
            apply(control, Key::Hold);
        }
        if bits & SIG_RESUME != 0 {
            apply(control, Key::Resume);
        }
        if bits & SIG_UP != 0 {
            apply(control, Key::OverrideUp);
        }
        if bits & SIG_DOWN != 0 {
            apply(control, Key::OverrideDown);
        }
        let n = INTERRUPTS.load(Ordering::SeqCst);
        if n > *interrupts_seen {
            apply(
                control,
                if n >= 2 {
                    Key::EmergencyStop
                } else {
                    Key::Abort
                },
            );
            *interrupts_seen = n;
        }
    }
}

impl Drop for Signals {
    fn drop(&mut self) {
        for (sig, prev) in &self.old {
            // SAFETY: restores the action saved by `install`.
            unsafe { libc::sigaction(*sig, prev, std::ptr::null_mut()) };
        }
    }
}

/// stdin without line buffering or echo (signals stay on), restored on drop.
struct RawStdin {
    saved: libc::termios,
}

impl RawStdin {
    fn enter() -> Option<Self> {
        if !std::io::stdin().is_terminal() {
            return None;
        }
        // SAFETY: tcgetattr/tcsetattr on fd 0 with valid termios structs.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            if libc::tcgetattr(0, &mut t) != 0 {
                return None;
            }
            let saved = t;
            t.c_lflag &= !(libc::ICANON | libc::ECHO);
            t.c_cc[libc::VMIN] = 0;
            t.c_cc[libc::VTIME] = 0;
            if libc::tcsetattr(0, libc::TCSANOW, &t) != 0 {
                return None;
            }
            Some(Self { saved })
        }
    }

    /// Waits up to `timeout` for a key; returns the bytes read.
    fn read(&self, timeout: Duration, buf: &mut [u8]) -> usize {
        let mut fds = libc::pollfd {
            fd: 0,
            events: libc::POLLIN,
            revents: 0,
        };
        // SAFETY: one valid pollfd; `buf` is valid for its length.
        unsafe {
            if libc::poll(&mut fds, 1, timeout.as_millis() as libc::c_int) <= 0 {
                return 0;
            }
            let n = libc::read(0, buf.as_mut_ptr().cast(), buf.len());
            n.max(0) as usize
        }
    }
}

impl Drop for RawStdin {
    fn drop(&mut self) {
        // SAFETY: restores the settings saved by `enter`.
        unsafe { libc::tcsetattr(0, libc::TCSANOW, &self.saved) };
    }
}

/// The operator's side during a run: signals, keys, the progress bar.
struct Ui {
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl Ui {
    fn start(control: &Control, pulled: Arc<AtomicU64>, total: u64) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let control = control.clone();
        let thread = std::thread::Builder::new()
            .name("kerf-ui".into())
            .spawn(move || {
                let signals = Signals::install();
                let raw = RawStdin::enter();
                let bar = std::io::stdout().is_terminal().then(|| progress_bar(total));
                let mut interrupts = 0;
                let mut buf = [0u8; 16];
                let mut tool = control.status().tool;
                while !flag.load(Ordering::Acquire) {
                    // M6: the machine holds for a manual tool change.
                    let st = control.status();
                    if st.tool != tool {
                        tool = st.tool;
                        if raw.is_some() {
                            eprintln!(
                                "kerf run: line {}: change to tool {tool}, then press space (or ~) to resume",
                                st.line
                            );
                        } else {
                            eprintln!(
                                "kerf run: line {}: change to tool {tool} (no terminal to ask on: resuming)",
                                st.line
                            );
                            apply(&control, Key::Resume);
                        }
                    }
                    let n = match &raw {
                        Some(r) => r.read(Duration::from_millis(50), &mut buf),
                        None => {
                            std::thread::sleep(Duration::from_millis(50));
                            0
                        }
                    };
                    for b in &buf[..n] {
                        if let Some(k) = key(*b) {
                            apply(&control, k);
                        }
                    }
                    signals.poll(&control, &mut interrupts);
                    if let Some(bar) = &bar {
                        let st = control.status();
                        bar.set_position(pulled.load(Ordering::Relaxed).min(total));
                        bar.set_message(format!(
                            "{:<10} F {:7.1} mm/s {:3}%  line {}",
                            state_text(st.state),
                            st.feed_mm_s,
                            st.feed_override_pct,
                            st.line
                        ));
                    }
                }
                if let Some(bar) = bar {
                    bar.finish_and_clear();
                }
                drop(raw);
                drop(signals);
            })
            .ok();
        Self { stop, thread }
    }

    fn stop(mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn state_text(s: State) -> &'static str {
    match s {
        State::Idle => "Idle",
        State::Run => "Run",
        State::Hold { at_rest: false } => "Holding",
        State::Hold { at_rest: true } => "Hold",
        State::Alarm => "Alarm",
    }
}

fn progress_bar(total: u64) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(total),
        indicatif::ProgressDrawTarget::stdout(),
    );
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "[{elapsed_precise}] {wide_bar} {percent:>3}% {msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_map_to_the_documented_actions() {
        let c = Control::new();
        for (b, k) in [
            (b' ', Key::ToggleHold),
            (b'!', Key::Hold),
            (b'~', Key::Resume),
            (b'+', Key::OverrideUp),
        ] {
            assert_eq!(key(b), Some(k));
        }
        assert_eq!(key(b'x'), None);
        apply(&c, Key::OverrideUp);
        apply(&c, Key::OverrideUp);
        assert_eq!(c.commands().feed_override_pct, 120);
        apply(&c, Key::OverrideDown);
        assert_eq!(c.commands().feed_override_pct, 110);
        apply(&c, Key::OverrideReset);
        assert_eq!(c.commands().feed_override_pct, 100);
    }

    /// Issue 15: the progress bar's count does not rise while the machine
    /// stands in a feed hold, and rises again once it moves.
    #[test]
    fn progress_stands_still_during_a_hold() {
        use kerf_rt::MotionSource as _;
        let config = kerf_config::Config::builtin();
        let moves = kerf_grbl::convert::interpret(
            "G21 G90 G1 X50 F3000\nG1 X100\n",
            "hold.nc",
            kerf_gcode::Config::default(),
        )
        .unwrap();
        let (feeder, planned) = kerf_rt::planned::channel(&config, [0.0; MAX_AXES]).unwrap();
        for m in moves {
            feeder.try_push(m).unwrap();
        }
        feeder.finish();
        let pulled = Arc::new(AtomicU64::new(0));
        let mut source = Counted::new(planned, pulled.clone());
        let mut cmd = kerf_rt::Commands::default();
        for _ in 0..200 {
            source.next(&cmd).unwrap();
        }
        let before_hold = pulled.load(Ordering::Relaxed);
        assert!(before_hold > 100, "{before_hold}");
        cmd.hold = true;
        let mut held = false;
        for _ in 0..20_000 {
            if let Some(Item::Held) = source.next(&cmd).unwrap() {
                held = true;
                break;
            }
        }
        assert!(held, "the hold came to rest");
        let at_rest = pulled.load(Ordering::Relaxed);
        for _ in 0..2000 {
            assert!(matches!(source.next(&cmd).unwrap(), Some(Item::Sample(_))));
        }
        assert_eq!(
            pulled.load(Ordering::Relaxed),
            at_rest,
            "2000 periods held at rest are no progress"
        );
        cmd.hold = false;
        for _ in 0..200 {
            source.next(&cmd).unwrap();
        }
        assert!(
            pulled.load(Ordering::Relaxed) > at_rest + 100,
            "moving again"
        );
    }

    #[test]
    fn signals_become_commands() {
        let c = Control::new();
        let s = Signals::install();
        let mut seen = 0;
        // SAFETY: raising a signal whose handler is installed above.
        unsafe { libc::raise(libc::SIGUSR1) };
        s.poll(&c, &mut seen);
        assert_eq!(c.commands().feed_override_pct, 110);
        unsafe { libc::raise(libc::SIGUSR2) };
        unsafe { libc::raise(libc::SIGUSR2) };
        s.poll(&c, &mut seen);
        assert_eq!(
            c.commands().feed_override_pct,
            100,
            "two signals before a poll count once"
        );
        unsafe { libc::raise(libc::SIGINT) };
        unsafe { libc::raise(libc::SIGINT) };
        s.poll(&c, &mut seen);
        assert_eq!(
            c.alarm(),
            Some(kerf_rt::AlarmCause::EmergencyStop),
            "a second interrupt is an emergency stop"
        );
    }
}
