//! `kerf-board`: the kerf-link reference board.
//!
//! Plays a motion board on a serial device or a pseudo-terminal: speaks
//! kerf-link, buffers and executes samples on its own clock, records what it
//! executed as CSV (the dry run's columns), and injects faults on request.
//! `kerf-board bench` measures the link's throughput.

mod bench;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use clap::{Parser, Subcommand};
use kerf_link::board::{Board, BoardSpec, MAX_REORDER};
use kerf_link::inject::Faults;
use kerf_link::serve::{CsvRecorder, Pty, Recorder as _, ScheduledFault, ServeOptions, serve};

#[derive(Parser, Debug)]
#[command(
    name = "kerf-board",
    version,
    about = "The kerf-link reference board: executes streamed samples on its own clock."
)]
struct Args {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    /// Serve on this serial device (a USB-serial adapter, one end of a null-modem pair).
    #[arg(long, conflicts_with = "pty")]
    port: Option<String>,
    /// Create a pseudo-terminal and link its host side here (the default, at /tmp/kerf-board).
    #[arg(long)]
    pty: Option<PathBuf>,
    /// Baud rate of --port.
    #[arg(long, default_value_t = 115_200)]
    baud: u32,
    /// Machine configuration for the board's axes, travel, limits and probe surface ([probe]; default: the built-in machine).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Write the executed samples here as CSV (t,x,y,z); '-' for stdout.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Write every tick here: board time, commanded position, playback rate.
    #[arg(long)]
    trace: Option<PathBuf>,
    /// Write the applied events (spindle, coolant, tool) here.
    #[arg(long)]
    events: Option<PathBuf>,
    /// Sample periods per period of wall time: 1 is real time; 0 executes as fast as samples arrive.
    #[arg(long, default_value_t = 1.0)]
    speed: f64,
    /// Samples the board buffers.
    #[arg(long, default_value_t = 1024)]
    buffer: u16,
    /// Frames past a gap the board keeps (0 = go-back-N).
    #[arg(long, default_value_t = 31)]
    reorder: u8,
    /// Faults on what the board receives: corrupt=P,drop=P,drop-frame=P,delay=P,delay-ms=MS,baud=B.
    #[arg(long, default_value = "")]
    rx_faults: String,
    /// Faults on what the board sends (same keys).
    #[arg(long, default_value = "")]
    tx_faults: String,
    /// Seed of the fault injection.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Raise a hard fault at a sample: KIND[:AXIS]@SAMPLE with KIND limit, driver or estop (repeatable).
    #[arg(long = "fault")]
    faults: Vec<String>,
    /// Exit once a stream ended and the host went quiet.
    #[arg(long)]
    once: bool,
    /// Exit as if unplugged after this many samples of a stream.
    #[arg(long)]
    vanish_after: Option<u32>,
    /// Set digital input N (0..=3) to 0 or 1: N=LEVEL (repeatable; M66 P reads them).
    #[arg(long = "input")]
    inputs: Vec<String>,
    /// Set analog input N (0..=1) to a value: N=VALUE (repeatable; M66 E reads them).
    #[arg(long = "analog")]
    analog: Vec<String>,
    /// The newest kerf-link version the board speaks (1: no probe input nor input query, as an old firmware).
    #[arg(long, default_value_t = kerf_link::wire::VERSION)]
    protocol: u8,
}

/// `N=VALUE` of --input and --analog.
fn parse_input(flag: &str, text: &str) -> Result<(u8, f64), String> {
    let (n, v) = text
        .split_once('=')
        .ok_or_else(|| format!("{flag} {text}: expected N=VALUE"))?;
    let n: u8 = n
        .trim()
        .parse()
        .map_err(|_| format!("{flag} {text}: the input number is not 0..=255"))?;
    let v: f64 = v
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .ok_or_else(|| format!("{flag} {text}: the value is not a number"))?;
    Ok((n, v))
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Measure link throughput (samples/s, bytes/sample) over a pty at full speed
    /// and at 115200 baud, with and without faults.
    Bench(bench::BenchArgs),
}

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::Release);
}

fn open_out(path: &PathBuf) -> Result<Box<dyn Write + Send>, Box<dyn std::error::Error>> {
    if path.as_os_str() == "-" {
        return Ok(Box::new(BufWriter::new(std::io::stdout())));
    }
    let f = File::create(path).map_err(|e| format!("cannot create {}: {e}", path.display()))?;
    Ok(Box::new(BufWriter::new(f)))
}

fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    if let Some(Cmd::Bench(b)) = args.cmd {
        return bench::run(&b);
    }
    let config = match &args.config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .map_err(|e| format!("cannot read {}: {e}", p.display()))?;
            kerf_config::Config::parse(&text).map_err(|e| format!("{}: {e}", p.display()))?
        }
        None => kerf_config::Config::builtin(),
    };
    if !(args.speed.is_finite() && args.speed >= 0.0) {
        return Err(format!("--speed {}: expected a number >= 0", args.speed).into());
    }
    if args.reorder > MAX_REORDER {
        return Err(format!("--reorder {}: at most {MAX_REORDER}", args.reorder).into());
    }
    if args.buffer < 16 {
        return Err(format!("--buffer {}: at least 16 samples", args.buffer).into());
    }
    let mut spec = BoardSpec::from_config(&config);
    spec.buffer_samples = args.buffer;
    spec.reorder_frames = args.reorder;
    if !(kerf_link::wire::VERSION_MIN..=kerf_link::wire::VERSION).contains(&args.protocol) {
        return Err(format!(
            "--protocol {}: this board speaks versions {} to {}",
            args.protocol,
            kerf_link::wire::VERSION_MIN,
            kerf_link::wire::VERSION
        )
        .into());
    }
    spec.version = args.protocol;
    let mut digital = Vec::new();
    for t in &args.inputs {
        let (n, v) = parse_input("--input", t)?;
        if n >= spec.digital_inputs || !(v == 0.0 || v == 1.0) {
            return Err(format!(
                "--input {t}: the board has digital inputs 0 to {} and levels 0 or 1",
                spec.digital_inputs - 1
            )
            .into());
        }
        digital.push((n, v == 1.0));
    }
    let mut analog = Vec::new();
    for t in &args.analog {
        let (n, v) = parse_input("--analog", t)?;
        if n >= spec.analog_inputs {
            return Err(format!(
                "--analog {t}: the board has analog inputs 0 to {}",
                spec.analog_inputs - 1
            )
            .into());
        }
        analog.push((n, v));
    }
    let opts = ServeOptions {
        speed: args.speed,
        rx: Faults::parse(&args.rx_faults).map_err(|e| format!("--rx-faults: {e}"))?,
        tx: Faults::parse(&args.tx_faults).map_err(|e| format!("--tx-faults: {e}"))?,
        seed: args.seed,
        scheduled: args
            .faults
            .iter()
            .map(|f| ScheduledFault::parse(f))
            .collect::<Result<_, _>>()?,
        once: args.once,
        vanish_after: args.vanish_after,
    };
    let csv = args.csv.as_ref().map(open_out).transpose()?;
    let trace = args.trace.as_ref().map(open_out).transpose()?;
    let events = args.events.as_ref().map(open_out).transpose()?;
    let mut rec = CsvRecorder::new(csv, trace, events);

    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
    let mut board = Board::new(spec);
    for (n, level) in digital {
        board.set_digital_input(n, level);
    }
    for (n, v) in analog {
        board.set_analog_input(n, v);
    }
    let report = match &args.port {
        Some(path) => {
            let mut port = serialport::new(path, args.baud)
                .open()
                .map_err(|e| format!("cannot open serial port {path}: {e}"))?;
            eprintln!("kerf-board: serving on {path} at {} baud", args.baud);
            serve(&mut *port, &mut board, &opts, &mut rec, &STOP)?
        }
        None => {
            let link = args
                .pty
                .clone()
                .unwrap_or_else(|| PathBuf::from("/tmp/kerf-board"));
            let mut pty = Pty::open()?;
            pty.link_at(&link)?;
            eprintln!(
                "kerf-board: serving on {} (linked at {}); run: kerf run PROGRAM --backend board --port {}",
                pty.path,
                link.display(),
                link.display()
            );
            let r = serve(&mut pty.master, &mut board, &opts, &mut rec, &STOP);
            let _ = std::fs::remove_file(&link);
            r?
        }
    };
    rec.flush();
    if let Some(e) = rec.error.take() {
        eprintln!("kerf-board: recording stopped: {e}");
    }
    eprintln!(
        "kerf-board: {} stream(s), {} samples executed; {} frames in, {} damaged, {} NAKs sent; injected: \
         {} bytes corrupted, {} dropped, {} frames dropped in; {} bytes corrupted, {} frames dropped out{}",
        report.streams,
        report.executed,
        report.counters.frames,
        report.counters.bad_frames,
        report.counters.naks_sent,
        report.rx.corrupted,
        report.rx.dropped,
        report.rx.frames_dropped,
        report.tx.corrupted,
        report.tx.frames_dropped,
        if report.vanished {
            "; vanished as asked"
        } else {
            ""
        },
    );
    Ok(())
}

fn main() {
    if let Err(e) = run(Args::parse()) {
        eprintln!("kerf-board: {e}");
        std::process::exit(1);
    }
}
