//! The real-time faces of `kerf run`: `--backend sim` (the simulated machine)
//! and `--backend stepdir` (step/dir signals, `--output trace.vcd`).
//!
//! Before the first sample: the program's bounding box is checked against the
//! travel (refused with its line), and the whole sample stream is pre-passed
//! once (its length for the progress bar, its peak axis speeds for the
//! override's limits, and for stepdir every step rate and pulse). Then the
//! program runs in real time through `kerf_rt::run_job`, with a progress bar on
//! a terminal (nothing when stdout is not one) and the operator's keys and
//! signals, and ends with a summary.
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

use std::io::{IsTerminal, Write};
use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::Duration;

use kerf_config::Config;
use kerf_rt::retime::{RetimeLimits, Retimed};
use kerf_rt::sim::{self, Bounds, Sim};
use kerf_rt::stepdir::{self, StepDir, StepDirConfig};
use kerf_rt::{Backend, Control, Event, Item, LoopConfig, MAX_AXES, Outcome, Report, Sample, Setup, State, run_job};

/// The real-time backends `kerf run` drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Choice {
    Sim,
    StepDir,
}

impl Choice {
    fn describe(self) -> &'static str {
        match self {
            Choice::Sim => "the simulated machine (sim)",
            Choice::StepDir => "the step/dir generator (stepdir)",
        }
    }
}

/// A program's sample stream, built afresh for each pass.
pub type Items<'a> = Box<dyn Iterator<Item = Result<Item, String>> + Send + 'a>;

/// Turns the interpolator's samples into the loop's items: a `Line` event
/// whenever the source line changes, then the sample.
pub fn items_of<const D: usize, I>(samples: I) -> impl Iterator<Item = Result<Item, String>> + Send
where
    I: Iterator<Item = kerf_interp::Sample<D>> + Send,
{
    let mut line = 0u32;
    let mut pending: Option<Sample> = None;
    let mut samples = samples;
    std::iter::from_fn(move || {
        if let Some(s) = pending.take() {
            return Some(Ok(Item::Sample(s)));
        }
        let s = samples.next()?;
        let mut pos = [0.0; MAX_AXES];
        for (p, v) in pos.iter_mut().zip(s.position.iter()) {
            *p = *v;
        }
        let sample = Sample { t_s: s.t_s, pos_mm: pos };
        if s.line != line && s.line != 0 {
            line = s.line;
            pending = Some(sample);
            return Some(Ok(Item::Event(Event::Line(line))));
        }
        Some(Ok(Item::Sample(sample)))
    })
}

/// The bounding box of a program's motion segments, line by line.
pub fn bounds_of<const D: usize>(segments: impl IntoIterator<Item = kerf_interp::Segment<D>>) -> Bounds {
    use kerf_geom::Path as _;
    let mut b = Bounds::new();
    for seg in segments {
        if let kerf_interp::SegmentKind::Motion(m) = &seg.kind {
            let bb = m.path.bounding_box();
            b.include_box(seg.line, bb.min.as_slice(), bb.max.as_slice());
        }
    }
    b
}

/// What `kerf run` hands over for a real-time run.
pub struct Job<'a, 's> {
    pub config: &'a Config,
    pub period_s: f64,
    pub choice: Choice,
    /// The VCD trace of `stepdir` (none: no trace).
    pub output: Option<&'a Path>,
    /// For messages: the program's file name.
    pub program: &'a str,
    /// Where the machine is before the first sample.
    pub start_mm: [f64; MAX_AXES],
    pub bounds: Bounds,
    /// Builds the sample stream (called twice: the pre-pass, then the run).
    pub items: &'a mut dyn FnMut() -> Items<'s>,
}

/// Runs `job` in real time; messages on stderr, the summary on stdout.
pub fn run(job: Job<'_, '_>) -> ExitCode {
    match run_inner(job) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("kerf run: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Peaks of the stream found by the pre-pass.
struct Pre {
    samples: u64,
    peak_vel_mm_s: Vec<f64>,
}

fn prepass(job: &mut Job<'_, '_>, setup: &Setup) -> Result<Pre, String> {
    let n = job.config.axes.len().min(MAX_AXES);
    let mut peak = vec![0.0f64; n];
    let mut count = 0u64;
    let mut prev: Option<Sample> = None;
    let mut error = None;
    let stream = (job.items)().map_while(|it| match it {
        Ok(Item::Sample(s)) => Some(Some(s)),
        Ok(_) => Some(None),
        Err(e) => {
            error = Some(e);
            None
        }
    });
    let mut samples = stream.flatten().inspect(|s| {
        count += 1;
        if let Some(p) = prev {
            let dt = s.t_s - p.t_s;
            if dt > 0.0 {
                for (i, v) in peak.iter_mut().enumerate() {
                    *v = v.max((s.pos_mm[i] - p.pos_mm[i]).abs() / dt);
                }
            }
        }
        prev = Some(*s);
    });
    if job.choice == Choice::StepDir {
        let cfg = StepDirConfig::from_config(job.config).map_err(|e| e.to_string())?;
        stepdir::prepass(&cfg, setup, &mut samples).map_err(|e| format!("{}: refused before motion: {e}", job.program))?;
    } else {
        samples.by_ref().for_each(drop);
    }
    drop(samples);
    if let Some(e) = error {
        return Err(e);
    }
    Ok(Pre { samples: count, peak_vel_mm_s: peak })
}

fn run_inner(mut job: Job<'_, '_>) -> Result<ExitCode, String> {
    let config = job.config;
    let axes: Vec<String> = config.axes.iter().map(|a| a.name.clone()).collect();
    let setup = Setup { axes, period_s: job.period_s, start_mm: job.start_mm };
    sim::check_travel(&job.bounds, &sim::machine_axes(config)).map_err(|e| format!("{}: {e}", job.program))?;
    let pre = prepass(&mut job, &setup)?;

    let mut backend: Box<dyn Backend> = match job.choice {
        Choice::Sim => Box::new(Sim::new(config)),
        Choice::StepDir => {
            let cfg = StepDirConfig::from_config(config).map_err(|e| e.to_string())?;
            let vcd: Option<Box<dyn Write + Send>> = match job.output {
                Some(p) => {
                    let f = std::fs::File::create(p).map_err(|e| format!("cannot create {}: {e}", p.display()))?;
                    Some(Box::new(std::io::BufWriter::new(f)))
                }
                None => None,
            };
            Box::new(StepDir::new(cfg, vcd).map_err(|e| e.to_string())?)
        }
    };

    let v_max: Vec<f64> = config.axes.iter().map(|a| a.max_velocity_mm_s).collect();
    let a_max: Vec<f64> = config.axes.iter().map(|a| a.max_accel_mm_s2).collect();
    let j_max: Vec<f64> = config.axes.iter().map(|a| a.max_jerk_mm_s3).collect();
    let limits = RetimeLimits::for_axes(&pre.peak_vel_mm_s, &v_max, &a_max, &j_max);
    let pulled = Arc::new(AtomicU64::new(0));
    let counter = pulled.clone();
    let stream = (job.items)().inspect(move |it| {
        if let Ok(Item::Sample(_)) = it {
            counter.fetch_add(1, Ordering::Relaxed);
        }
    });
    let mut source = Retimed::new(stream, job.period_s, limits);
    let loop_cfg = LoopConfig { period_s: job.period_s, ..LoopConfig::from_config(config) };
    let control = Control::new();

    let ui = Ui::start(&control, pulled, pre.samples);
    let result = run_job(&mut source, &mut *backend, &setup, &loop_cfg, &control);
    ui.stop();
    let report = result.map_err(|e| format!("{}: {e}", job.program))?;
    for w in &report.warnings {
        eprintln!("kerf run: warning: {w}");
    }
    println!("kerf run: {} on {}, period {} s", job.program, job.choice.describe(), job.period_s);
    print!("{}", summary(&report));
    if !report.backend_summary.is_empty() {
        println!("{}", report.backend_summary);
    }
    if let Some(p) = job.output.filter(|_| job.choice == Choice::StepDir) {
        println!("trace written to {}", p.display());
    }
    Ok(if report.outcome.is_completed() { ExitCode::SUCCESS } else { ExitCode::FAILURE })
}

fn axes_text(pos: &[f64; MAX_AXES], names: usize) -> String {
    let letters = ["x", "y", "z", "a", "b", "c"];
    (0..names.min(MAX_AXES)).map(|i| format!("{}={}", letters[i], pos[i])).collect::<Vec<_>>().join(" ")
}

/// The closing summary: how it ended, program time, wall time, samples,
/// deadline misses, worst lateness, underruns.
pub fn summary(r: &Report) -> String {
    let stop = r.last.map(|s| axes_text(&s.pos_mm, 3)).unwrap_or_else(|| "the start".into());
    let how = match &r.outcome {
        Outcome::Completed => "completed".to_string(),
        Outcome::Aborted => format!("aborted at line {}, stopped at {stop}; the machine is in alarm", r.line),
        Outcome::EmergencyStop => format!("emergency stop at line {}, stopped at {stop}", r.line),
        Outcome::Fault(e) => format!("stopped by a fault at line {}: {e}; stopped at {stop}", r.line),
    };
    format!(
        "{how}\nprogram time {:.3} s, wall time {:.3} s, samples {}, deadline misses {}, worst lateness {:.1} us, underruns {}\n",
        r.program_time_s,
        r.wall_time_s,
        r.counters.samples,
        r.counters.deadline_misses,
        r.counters.worst_lateness_s * 1e6,
        r.counters.underruns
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

const SIGNALS: [libc::c_int; 6] =
    [libc::SIGINT, libc::SIGTERM, libc::SIGTSTP, libc::SIGCONT, libc::SIGUSR1, libc::SIGUSR2];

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
            apply(control, if n >= 2 { Key::EmergencyStop } else { Key::Abort });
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
        let mut fds = libc::pollfd { fd: 0, events: libc::POLLIN, revents: 0 };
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
                while !flag.load(Ordering::Acquire) {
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
    let bar = indicatif::ProgressBar::with_draw_target(Some(total), indicatif::ProgressDrawTarget::stdout());
    if let Ok(style) = indicatif::ProgressStyle::with_template("[{elapsed_precise}] {wide_bar} {percent:>3}% {msg}") {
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
        for (b, k) in [(b' ', Key::ToggleHold), (b'!', Key::Hold), (b'~', Key::Resume), (b'+', Key::OverrideUp)] {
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
        assert_eq!(c.commands().feed_override_pct, 100, "two signals before a poll count once");
        unsafe { libc::raise(libc::SIGINT) };
        unsafe { libc::raise(libc::SIGINT) };
        s.poll(&c, &mut seen);
        assert_eq!(c.alarm(), Some(kerf_rt::AlarmCause::EmergencyStop), "a second interrupt is an emergency stop");
    }

    #[test]
    fn items_carry_a_line_event_before_each_new_line() {
        let mk = |i: u64, line: u32| kerf_interp::Sample::<3> {
            index: i,
            t_s: i as f64 * 0.001,
            position: kerf_geom::Point::<3>::new(i as f64, 0.0, 0.0),
            line,
        };
        let items: Vec<Item> = items_of([mk(0, 0), mk(1, 4), mk(2, 4), mk(3, 5)].into_iter()).map(Result::unwrap).collect();
        let kinds: Vec<String> = items
            .iter()
            .map(|i| match i {
                Item::Sample(s) => format!("s{}", s.pos_mm[0]),
                Item::Event(Event::Line(n)) => format!("l{n}"),
                other => format!("{other:?}"),
            })
            .collect();
        assert_eq!(kinds, ["s0", "l4", "s1", "s2", "l5", "s3"]);
    }
}
