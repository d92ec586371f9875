//! `kerf send PROGRAM --to HOST:PORT` (kerfd) or `--port DEVICE` (a grbl
//! board): stream a program with grbl's character counting.
//!
//! The whole program is validated by kerf's front end first; nothing is sent
//! if any line is wrong. To kerfd the program's own lines go out (kerfd plans
//! NURBS natively); to a grbl board the converted program goes out (NURBS as
//! checked biarcs, see `kerf convert`). A progress bar runs on a terminal.
//! While streaming, standard input (a terminal) takes realtime commands, one
//! per line: `!` hold, `~` resume, `reset`, `feed+10`, `feed-10`, `feed+1`,
//! `feed-1`, `feed-100`, `rapid-50`, ... (the names of
//! `kerf_grbl::Realtime::name`). Exit status: 0 the job completed, 1 it did
//! not (an error:N, an alarm, a reset), 2 a usage, connection or IO error.

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::mpsc;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle};
use kerf_config::Config;
use kerf_grbl::convert::{ConvertOptions, convert_program, interpret};
use kerf_grbl::link::{Event, Link, LinkOptions, ProgramLine, open_serial};
use kerf_grbl::{Error, Realtime};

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
    #[arg(long)]
    pub baud: Option<u32>,
    /// The receiver's receive buffer, bytes (default: the config's
    /// grbl.rx_buffer_bytes, 128).
    #[arg(long, value_name = "BYTES")]
    pub rx_buffer: Option<usize>,
    /// Run the whole program through check mode ($C) first; stream it for
    /// real only if every line is accepted.
    #[arg(long)]
    pub check: bool,
    /// Conversion tolerance for a grbl board, mm (default: the config's).
    #[arg(long, value_name = "MM")]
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
            crate::report!("kerf send: {e}");
            ExitCode::from(match e {
                Error::Io(_)
                | Error::Port { .. }
                | Error::NoBanner { .. }
                | Error::Silent { .. } => 2,
                _ => 1,
            })
        }
    }
}

fn send(args: &Args) -> Result<(), Failure> {
    let config = crate::convert::load_config(args.config.as_ref()).map_err(Failure::Usage)?;
    let name = args.program.display().to_string();
    let text = read_program(&args.program)?;
    let rx = args.rx_buffer.unwrap_or(config.grbl.rx_buffer_bytes);
    if let Some(addr) = &args.to {
        interpret(&text, &name, kerf_gcode::Config::default())
            .map_err(|e| Failure::Invalid(e.to_string()))?;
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

/// The grbl backend: validate, convert, stream to the board on `port`.
/// `kerf run PROGRAM --backend grbl --port DEVICE` is this.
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
    let options = ConvertOptions {
        tolerance_mm: tolerance.unwrap_or(config.grbl.convert_tolerance_mm),
        ..ConvertOptions::default()
    };
    let converted = convert_program(text, name, kerf_gcode::Config::default(), &options)
        .map_err(|e| Failure::Invalid(e.to_string()))?;
    let device = open_serial(port, baud.unwrap_or(config.grbl.baud)).map_err(Failure::Job)?;
    let link_options = LinkOptions {
        rx_buffer_bytes: rx.unwrap_or(config.grbl.rx_buffer_bytes),
        ..LinkOptions::default()
    };
    stream_lines(Link::new(device, link_options), &converted.lines, check)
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
        Err(Failure::Job(e)) => {
            crate::report!("kerf run: {e}");
            ExitCode::from(1)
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
    let (tx, controls) = mpsc::channel::<Realtime>();
    spawn_stdin_controls(tx);
    if check {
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
        let checked = run_job(&mut link, lines, &controls, "checking");
        let _ = link.command("$C", Duration::from_secs(5));
        let _ = link.wait_for_banner();
        checked?;
        crate::report!("kerf send: check mode accepted all {} lines", lines.len());
    }
    run_job(&mut link, lines, &controls, "sending")
}

fn run_job<P: std::io::Read + std::io::Write>(
    link: &mut Link<P>,
    lines: &[ProgramLine],
    controls: &mpsc::Receiver<Realtime>,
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
    crate::report!(
        "kerf send: {} lines {what} in {:.1} s, at most {} bytes unanswered",
        summary.lines,
        summary.elapsed.as_secs_f64(),
        summary.peak_in_flight_bytes
    );
    Ok(())
}

/// Reads realtime commands from a terminal's standard input, one per line.
fn spawn_stdin_controls(tx: mpsc::Sender<Realtime>) {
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
                    if tx.send(c).is_err() {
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
