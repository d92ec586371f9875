//! `kerf send PROGRAM --to HOST:PORT` (kerfd) or `--port DEVICE` (a grbl
//! board): stream a program with grbl's character counting.
//!
//! The whole program is validated by kerf's front end first; nothing is sent
//! if any line is wrong. To kerfd the program's own lines go out (kerfd plans
//! NURBS natively); to a grbl board the converted program goes out (NURBS as
//! checked biarcs, see `kerf convert`), after kerf has asked the board where
//! it stands (the program starts from there) and how it cuts arcs (`$12`).
//! A progress bar runs on a terminal.
//!
//! While streaming, standard input (a terminal) takes commands, one per line
//! followed by Enter: `!` feed hold, `~` resume, `reset` (feed hold, then a
//! soft reset once the machine is at rest), `feed+10`, `feed-10`, `feed+1`,
//! `feed-1`, `feed-100` (back to 100 %), `rapid-50`, `rapid-25`,
//! `rapid-100`, `spindle+10`, ... (the names of `kerf_grbl::Realtime::name`).
//! Ctrl-C (SIGINT) or SIGTERM stops the job the same way as `reset` and says
//! where the machine stopped; a second Ctrl-C resets at once. Exit status: 0
//! the job completed, 1 it did not (an error:N, an alarm, a reset), 130 it
//! was interrupted, 2 a usage, connection or IO error.

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicU32, Ordering};
use std::sync::mpsc;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use kerf_config::Config;
use kerf_gcode::Position;
use kerf_gcode::{Interpreter, MoveKind, Parameters, Program};
use kerf_grbl::board::{ProbeReport, machine_position};
use kerf_grbl::convert::{CollectMoves, ConvertOptions, Writer, convert_program, interpret};
use kerf_grbl::link::{Command, Event, Link, LinkOptions, ProgramLine, open_serial};
use kerf_grbl::{Error, MachineState, Realtime};
use kerf_interp::sim_world::{Inputs, WorldInterpreter};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The part program.
    #[arg(value_name = "PROGRAM")]
    pub program: PathBuf,
    /// kerfd's address (grbl 1.1 over TCP).
    #[arg(
        long,
        value_name = "HOST:PORT",
        conflicts_with = "port",
        required_unless_present = "port"
    )]
    pub to: Option<String>,
    /// A grbl board's serial device (the program is converted for it).
    #[arg(long, value_name = "DEVICE")]
    pub port: Option<String>,
    /// Serial baud rate (default: the config's grbl.baud).
    #[arg(long, allow_negative_numbers = true)]
    pub baud: Option<u32>,
    /// The receiver's receive buffer, bytes (default: the config's
    /// grbl.rx_buffer_bytes, 128).
    #[arg(long, value_name = "BYTES", allow_negative_numbers = true)]
    pub rx_buffer: Option<usize>,
    /// Run the whole program through check mode ($C) first; stream it for
    /// real only if every line is accepted.
    #[arg(long)]
    pub check: bool,
    /// Conversion tolerance for a grbl board, mm (default: the config's).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub tolerance: Option<f64>,
    /// Machine configuration (TOML); default: the built-in machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// Why `kerf send` stopped.
enum Failure {
    Usage(String),
    Invalid(String),
    Job(Error),
    /// A probe's outcome could not be had (the board stopped in alarm).
    Probe(String),
    /// The board is not idle (an alarm, a hold) before anything was sent:
    /// exit 1, with the way out.
    NotIdle(String),
}

/// How to get a grbl board in `state` back to Idle with kerf's commands.
fn way_out(state: &str, place: &str) -> String {
    if state.starts_with("Alarm") {
        format!(
            "clear the alarm with `kerf unlock {place}` (grbl's $X; or home with $H where the board has switches), then send again"
        )
    } else if state.starts_with("Hold") || state.starts_with("Door") {
        "resume it (`~`) or soft-reset it (0x18), then send again".into()
    } else {
        "wait until it is Idle, then send again".into()
    }
}

pub fn run(args: &Args) -> ExitCode {
    match send(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(m)) => {
            crate::report!("kerf send: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Invalid(m)) => {
            crate::report!("{m}");
            crate::report!("kerf send: the program has errors; nothing was sent");
            ExitCode::from(1)
        }
        Err(Failure::Job(e)) => {
            let place = match (&args.to, &args.port) {
                (Some(to), _) => format!("--to {to}"),
                (None, Some(port)) => format!("--port {port}"),
                (None, None) => String::new(),
            };
            match &e {
                Error::NotIdle { state } => crate::report!(
                    "kerf send: the machine is in state {state}; nothing was sent: {}",
                    way_out(state, &place)
                ),
                // error:9, G-code locked out: the machine is in Alarm.
                Error::BoardError { code: 9, .. } => {
                    crate::report!("kerf send: {e}");
                    crate::report!(
                        "kerf send: the machine is in Alarm: {}",
                        way_out("Alarm", &place)
                    );
                }
                _ => crate::report!("kerf send: {e}"),
            }
            job_status(&e)
        }
        Err(Failure::NotIdle(m)) | Err(Failure::Probe(m)) => {
            crate::report!("kerf send: {m}");
            ExitCode::from(1)
        }
    }
}

fn job_status(e: &Error) -> ExitCode {
    ExitCode::from(match e {
        Error::Io(_) | Error::Port { .. } | Error::NoBanner { .. } | Error::Silent { .. } => 2,
        Error::Interrupted { .. } => 130,
        _ => 1,
    })
}

fn send(args: &Args) -> Result<(), Failure> {
    let config = crate::convert::load_config(args.config.as_ref()).map_err(Failure::Usage)?;
    let name = args.program.display().to_string();
    let text = read_program(&args.program)?;
    let rx = args.rx_buffer.unwrap_or(config.grbl.rx_buffer_bytes);
    if let Some(addr) = &args.to {
        // kerfd reads the program as `kerf check` does, grbl's `$` lines
        // included (`$X`, `$H`...).
        crate::diag::validate_text(&text, &name, kerf_gcode::Config::default(), &[Some(0.0); 6])
            .map_err(Failure::Invalid)?;
        let lines = raw_lines(&text, &name)?;
        let stream =
            TcpStream::connect(addr).map_err(|e| Failure::Usage(format!("{addr}: {e}")))?;
        stream
            .set_read_timeout(Some(Duration::from_millis(5)))
            .map_err(|e| Failure::Usage(e.to_string()))?;
        let _ = stream.set_nodelay(true);
        let options = LinkOptions {
            rx_buffer_bytes: rx,
            allow_oversize_lines: true,
            ..LinkOptions::default()
        };
        stream_lines(Link::new(stream, options), &lines, args.check)
    } else if let Some(port) = &args.port {
        run_on_grbl(
            &text,
            &name,
            &config,
            port,
            args.baud,
            Some(rx),
            args.tolerance,
            args.check,
        )
    } else {
        Err(Failure::Usage(
            "give --to HOST:PORT (kerfd) or --port DEVICE (a grbl board)".into(),
        ))
    }
}

/// The grbl backend: validate, ask the board where it stands and how it
/// cuts arcs, convert from there, stream to the board on `port`.
/// `kerf run PROGRAM --backend grbl --port DEVICE` is this.
///
/// kerf's coordinates are the board's work coordinates: the program starts
/// at the board's work position, so an axis the program does not name stays
/// where the board is, as on grbl itself.
#[allow(clippy::too_many_arguments)]
fn run_on_grbl(
    text: &str,
    name: &str,
    config: &Config,
    port: &str,
    baud: Option<u32>,
    rx: Option<usize>,
    tolerance: Option<f64>,
    check: bool,
) -> Result<(), Failure> {
    let tolerance_mm = tolerance.unwrap_or(config.grbl.convert_tolerance_mm);
    // Validated before the board is opened: a bad program never reaches it.
    crate::diag::validate_text(text, name, kerf_gcode::Config::default(), &[Some(0.0); 6])
        .map_err(Failure::Invalid)?;
    let text = &crate::diag::for_grbl_board(text, name).map_err(Failure::Invalid)?;
    let validated = interpret(text, name, kerf_gcode::Config::default())
        .map_err(|e| Failure::Invalid(e.to_string()))?;
    let probes = validated
        .iter()
        .any(|m| matches!(m.kind, MoveKind::Probe { .. }));
    let device = open_serial(port, baud.unwrap_or(config.grbl.baud)).map_err(Failure::Job)?;
    let mut link = Link::new(device, LinkOptions::default());
    link.connect().map_err(Failure::Job)?;
    let info = link.board_info().map_err(Failure::Job)?;
    if !matches!(info.state, MachineState::Idle | MachineState::Check) {
        let state = info.state.name();
        return Err(Failure::NotIdle(format!(
            "the board on {port} is in state {state}; nothing was sent: {}",
            way_out(&state, &format!("--port {port}"))
        )));
    }
    let start = info.wpos_mm();
    let arcs = info.settings.arcs();
    let mut rx_bytes = rx.unwrap_or(config.grbl.rx_buffer_bytes);
    if let Some(board_rx) = info.rx_buffer_bytes {
        rx_bytes = rx_bytes.min(board_rx);
    }
    crate::report!(
        "kerf: grbl {} on {port} at X{:.3} Y{:.3} Z{:.3} (work), $12={} mm, {:.4} mm per step; the program starts there",
        info.version.as_deref().unwrap_or("(no version)"),
        start[0],
        start[1],
        start[2],
        arcs.arc_tolerance_mm,
        info.settings.step_mm()
    );
    let mut initial = Position::default();
    initial.0[..3].copy_from_slice(&start);
    let options = ConvertOptions {
        tolerance_mm,
        arcs,
        start_mm: Some(start),
        ..ConvertOptions::default()
    };
    let interp = kerf_gcode::Config {
        initial_position: initial,
        ..kerf_gcode::Config::default()
    };
    let converted = convert_program(text, name, interp, &options)
        .map_err(|e| Failure::Invalid(e.to_string()))?;
    let link = link.with_options(LinkOptions {
        rx_buffer_bytes: rx_bytes,
        ..LinkOptions::default()
    });
    if probes {
        let probing = Probing {
            text,
            name,
            interp: kerf_gcode::Config {
                initial_position: initial,
                ..kerf_gcode::Config::default()
            },
            options: &options,
            wco_mm: info.wco_mm,
        };
        return run_probing(link, &probing, &converted.lines, check);
    }
    stream_connected(link, &converted.lines, check)
}

/// A program that probes, for [`run_probing`].
struct Probing<'a> {
    text: &'a str,
    name: &'a str,
    interp: kerf_gcode::Config,
    options: &'a ConvertOptions,
    /// The board's work offset: kerf's coordinates are its work
    /// coordinates, its reports are machine positions.
    wco_mm: [f64; 3],
}

/// A program with probe moves (G38.2-G38.5) on a grbl board: interpreted
/// and converted a piece at a time, each piece ending with a probe move.
/// A piece is streamed and run to rest; the board's `[PRB:x,y,z:s]` (and
/// where it came to rest) set `#5061`-`#5070` and the position before the
/// next line is interpreted, so nothing after a probe reaches the board
/// before its outcome is known. A probe that fails (grbl's ALARM:4/5) ends
/// the job there.
fn run_probing<P: std::io::Read + std::io::Write>(
    mut link: Link<P>,
    p: &Probing<'_>,
    whole: &[ProgramLine],
    check: bool,
) -> Result<(), Failure> {
    let (tx, controls) = mpsc::channel::<Command>();
    spawn_stdin_controls(tx.clone());
    let _interrupts = Interrupts::install(tx);
    if check {
        // Check mode probes nothing: the program as converted up front.
        check_pass(&mut link, whole, &controls)?;
    }
    let invalid = |e: kerf_gcode::Error| {
        Failure::Invalid(
            Error::Convert {
                file: p.name.into(),
                line: e.line,
                message: e.to_string(),
            }
            .to_string(),
        )
    };
    let world = WorldInterpreter::new(Interpreter::new(p.interp.clone()), Inputs::External);
    let mut program = Program::new(world, Parameters::new(), kerf_gcode::Options::default());
    let mut subs = kerf_gcode::NoSubroutines;
    let mut sink = CollectMoves::default();
    let mut writer = Writer::new(p.options, p.name).map_err(|e| Failure::Invalid(e.to_string()))?;
    let mut lines = Vec::new();
    let started = std::time::Instant::now();
    let mut sent = 0usize;
    let convert = |sink: &mut CollectMoves, writer: &mut Writer, lines: &mut Vec<ProgramLine>| {
        for m in sink.moves.drain(..) {
            writer
                .push(&m, lines)
                .map_err(|e| Failure::Invalid(e.to_string()))?;
        }
        Ok::<(), Failure>(())
    };
    for (n, bytes) in kerf_gcode::lines(p.text.as_bytes()) {
        program.line(n, bytes, &mut subs, &mut sink);
        if let Some(e) = sink.error.take() {
            return Err(invalid(e));
        }
        convert(&mut sink, &mut writer, &mut lines)?;
        let Some(probe_line) = program.machine().probe_pending() else {
            continue;
        };
        let (prb, mpos) = stream_piece(&mut link, &lines, &controls)?;
        sent += lines.len();
        lines.clear();
        let Some(prb) = prb else {
            return Err(Failure::Probe(format!(
                "{}:{probe_line}: the board sent no [PRB:] report for the probe (grbl built \
                 without MESSAGE_PROBE_COORDINATES?): where it tripped is unknown; stopped there",
                p.name
            )));
        };
        let interp = &program.machine().interp;
        let kerf = |b: [f64; 3]| {
            let mut q = interp.state().position;
            for ((q, b), w) in q.0.iter_mut().zip(b).zip(p.wco_mm) {
                *q = b - w;
            }
            q
        };
        let (trip, rest) = (kerf(prb.mpos_mm), kerf(mpos));
        crate::report!(
            "kerf: {}:{probe_line}: {} (work X{:.3} Y{:.3} Z{:.3}); going on from there",
            p.name,
            if prb.tripped {
                "the probe tripped"
            } else {
                "no contact"
            },
            trip.0[0],
            trip.0[1],
            trip.0[2]
        );
        program
            .machine_mut()
            .probe_done(prb.tripped.then_some(trip), rest);
        // The board stands where the probe stopped it.
        writer = Writer::new(
            &ConvertOptions {
                start_mm: Some(rest.xyz()),
                ..p.options.clone()
            },
            p.name,
        )
        .map_err(|e| Failure::Invalid(e.to_string()))?;
    }
    program.finish(&mut subs, &mut sink);
    if let Some(e) = sink.error.take() {
        return Err(invalid(e));
    }
    convert(&mut sink, &mut writer, &mut lines)?;
    let (_, mpos) = stream_piece(&mut link, &lines, &controls)?;
    sent += lines.len();
    crate::report!(
        "kerf send: {sent} lines sent in {:.1} s, the machine at X{:.3} Y{:.3} Z{:.3}",
        started.elapsed().as_secs_f64(),
        mpos[0],
        mpos[1],
        mpos[2]
    );
    Ok(())
}

/// Streams `lines` and runs them to rest; the board's probe report among
/// its answers, and its machine position at the end.
fn stream_piece<P: std::io::Read + std::io::Write>(
    link: &mut Link<P>,
    lines: &[ProgramLine],
    controls: &mpsc::Receiver<Command>,
) -> Result<(Option<ProbeReport>, [f64; 3]), Failure> {
    let inches = link.reports_inches();
    let mut prb = None;
    let summary = link
        .stream(lines, controls, &mut |e| {
            if let Event::Message(m) = e {
                match m.strip_prefix("PRB:") {
                    Some(body) => prb = ProbeReport::parse(body, inches),
                    None => crate::report!("[{m}]"),
                }
            }
        })
        .map_err(Failure::Job)?;
    let mpos = match &summary.final_status {
        Some(r) => machine_position(r, link.last_wco(), link.reports_inches()),
        None => link.last_position().unwrap_or_default(),
    };
    Ok((prb, mpos))
}

/// `$C` on, the lines through the board's check mode, `$C` off.
fn check_pass<P: std::io::Read + std::io::Write>(
    link: &mut Link<P>,
    lines: &[ProgramLine],
    controls: &mpsc::Receiver<Command>,
) -> Result<(), Failure> {
    let (_, r) = link
        .command("$C", Duration::from_secs(5))
        .map_err(Failure::Job)?;
    if let Err(code) = r {
        return Err(Failure::Job(Error::BoardError {
            code,
            source_line: 0,
            text: "$C".into(),
        }));
    }
    let checked = run_job(link, lines, controls, "checking");
    let _ = link.command("$C", Duration::from_secs(5));
    let _ = link.wait_for_banner();
    checked?;
    crate::report!("kerf send: check mode accepted all {} lines", lines.len());
    Ok(())
}

/// Entry for `kerf run PROGRAM --backend grbl --port DEVICE`.
#[allow(dead_code)]
pub fn run_backend(program: &Path, config: &Config, port: &str) -> ExitCode {
    let name = program.display().to_string();
    let result = read_program(program)
        .and_then(|text| run_on_grbl(&text, &name, config, port, None, None, None, false));
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Usage(m)) => {
            crate::report!("kerf run: {m}");
            ExitCode::from(2)
        }
        Err(Failure::Invalid(m)) => {
            crate::report!("{m}");
            crate::report!("kerf run: the program has errors; nothing was run");
            ExitCode::from(1)
        }
        Err(Failure::NotIdle(m)) | Err(Failure::Probe(m)) => {
            crate::report!("kerf run: {m}");
            ExitCode::from(1)
        }
        Err(Failure::Job(e)) => {
            crate::report!("kerf run: {e}");
            // A board that cannot be opened or reached is 2, as on every
            // backend (README, "Exit status").
            job_status(&e)
        }
    }
}

fn read_program(path: &Path) -> Result<String, Failure> {
    let bytes =
        std::fs::read(path).map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?;
    String::from_utf8(bytes).map_err(|e| {
        Failure::Invalid(format!(
            "{}: byte {} is not UTF-8",
            path.display(),
            e.utf8_error().valid_up_to()
        ))
    })
}

/// The program's lines as they are, refusing bytes a grbl receiver would
/// take for realtime commands.
fn raw_lines(text: &str, name: &str) -> Result<Vec<ProgramLine>, Failure> {
    let mut out = Vec::new();
    for (i, line) in crate::lines::split(text).enumerate() {
        let n = i as u32 + 1;
        for (col, ch) in line.char_indices() {
            let c = ch as u32;
            if c >= 0x80 || matches!(ch, '?' | '!' | '~' | '\u{18}') {
                return Err(Failure::Invalid(format!(
                    "{name}:{n}:{}: character {ch:?} would reach the receiver as a realtime command; expected ASCII without ? ! ~",
                    col + 1
                )));
            }
        }
        out.push(ProgramLine {
            text: line.to_string(),
            source_line: n,
        });
    }
    Ok(out)
}

fn stream_lines<P: std::io::Read + std::io::Write>(
    mut link: Link<P>,
    lines: &[ProgramLine],
    check: bool,
) -> Result<(), Failure> {
    link.connect().map_err(Failure::Job)?;
    stream_connected(link, lines, check)
}

fn stream_connected<P: std::io::Read + std::io::Write>(
    mut link: Link<P>,
    lines: &[ProgramLine],
    check: bool,
) -> Result<(), Failure> {
    let (tx, controls) = mpsc::channel::<Command>();
    spawn_stdin_controls(tx.clone());
    let _interrupts = Interrupts::install(tx);
    if check {
        check_pass(&mut link, lines, &controls)?;
    }
    run_job(&mut link, lines, &controls, "sending")
}

fn run_job<P: std::io::Read + std::io::Write>(
    link: &mut Link<P>,
    lines: &[ProgramLine],
    controls: &mpsc::Receiver<Command>,
    what: &str,
) -> Result<(), Failure> {
    let bar = if std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        let b = ProgressBar::new(lines.len() as u64);
        b.set_style(
            ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} lines {elapsed_precise}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        b.set_message(what.to_string());
        Some(b)
    } else {
        None
    };
    let result = link.stream(lines, controls, &mut |e| match e {
        Event::Acknowledged { .. } => {
            if let Some(b) = &bar {
                b.inc(1);
            }
        }
        Event::Status(s) => {
            if let Some(b) = &bar {
                b.set_message(format!("{what} {}", s.state.name()));
            }
        }
        Event::Message(m) => match &bar {
            Some(b) => b.println(format!("[{m}]")),
            None => crate::report!("[{m}]"),
        },
        _ => {}
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let summary = result.map_err(Failure::Job)?;
    let at = match link.last_position() {
        Some(p) => format!(", the machine at X{:.3} Y{:.3} Z{:.3}", p[0], p[1], p[2]),
        None => String::new(),
    };
    crate::report!(
        "kerf send: {} lines {what} in {:.1} s, at most {} bytes unanswered{at}",
        summary.lines,
        summary.elapsed.as_secs_f64(),
        summary.peak_in_flight_bytes
    );
    Ok(())
}

/// SIGINT and SIGTERM while a job streams: each one becomes
/// [`Command::Interrupt`] (the job stops with a feed hold, then a reset).
/// The previous handlers come back on drop.
struct Interrupts {
    previous: Vec<(libc::c_int, libc::sigaction)>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
}

static INTERRUPTS: AtomicU32 = AtomicU32::new(0);

extern "C" fn on_interrupt(_: libc::c_int) {
    // Only an atomic: async-signal-safe.
    INTERRUPTS.fetch_add(1, Ordering::Relaxed);
}

impl Interrupts {
    fn install(tx: mpsc::Sender<Command>) -> Self {
        let mut previous = Vec::new();
        for sig in [libc::SIGINT, libc::SIGTERM] {
            // SAFETY: a zeroed sigaction is valid; the handler only touches an
            // atomic; the old action is kept to be restored.
            unsafe {
                let mut act: libc::sigaction = std::mem::zeroed();
                act.sa_sigaction = on_interrupt as extern "C" fn(libc::c_int) as usize;
                libc::sigemptyset(&mut act.sa_mask);
                let mut old: libc::sigaction = std::mem::zeroed();
                if libc::sigaction(sig, &act, &mut old) == 0 {
                    previous.push((sig, old));
                }
            }
        }
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let done = stop.clone();
        let mut seen = INTERRUPTS.load(Ordering::Relaxed);
        std::thread::spawn(move || {
            while !done.load(Ordering::Relaxed) {
                let now = INTERRUPTS.load(Ordering::Relaxed);
                for _ in seen..now {
                    crate::report!(
                        "kerf: interrupted: feed hold, then a soft reset once at rest (again: reset now)"
                    );
                    if tx.send(Command::Interrupt).is_err() {
                        return;
                    }
                }
                seen = now;
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        Self { previous, stop }
    }
}

impl Drop for Interrupts {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for (sig, old) in &self.previous {
            // SAFETY: restoring the action sigaction gave back.
            unsafe {
                libc::sigaction(*sig, old, std::ptr::null_mut());
            }
        }
    }
}

/// Reads commands from a terminal's standard input, one per line.
fn spawn_stdin_controls(tx: mpsc::Sender<Command>) {
    if !std::io::IsTerminal::is_terminal(&std::io::stdin()) {
        return;
    }
    std::thread::spawn(move || {
        let mut line = String::new();
        loop {
            line.clear();
            match std::io::stdin().read_line(&mut line) {
                Ok(0) | Err(_) => return,
                Ok(_) => {}
            }
            let word = line.trim();
            let command = match word {
                "!" => Some(Realtime::FeedHold),
                "~" => Some(Realtime::CycleStart),
                "reset" | "^X" => Some(Realtime::SoftReset),
                other => Realtime::from_name(other),
            };
            match command {
                Some(c) => {
                    if tx.send(Command::Realtime(c)).is_err() {
                        return;
                    }
                }
                None => crate::report!(
                    "kerf send: unknown command {word:?} (! ~ reset feed+10 feed-10 rapid-50 ...)"
                ),
            }
        }
    });
}
