//! `kerf run PROGRAM --backend dry-run`: one sample per period on the output.
//!
//! Two streaming passes over the file, so a program of any length runs in
//! bounded memory: the first parses, interprets and converts every block and
//! stops with the errors if there are any (a program that fails validation
//! produces no samples at all); the second does the same again and feeds the
//! moves, one at a time, to the sampler, whose samples are written through a
//! `BufWriter` as they come.
//!
//! Output: `t,x,y,z` (plus any further configured axes), one row per sample
//! from the start point at t = 0; `--format jsonl` gives one JSON object per
//! line with the same keys. Every number is printed with `ryu`: the shortest
//! decimal that parses back to the same f64 (what Rust's `{}` prints too, but
//! in exponent form for very small or large values and several times faster;
//! serde_json uses the same algorithm, so CSV and JSON lines show the same
//! digits).
//!
//! `--verify` checks every sample on its way out (`kerf_interp::verify`:
//! per-axis velocity, acceleration and jerk of the samples, the chord error
//! measured on the curve, the distance to the programmed path; always on in
//! debug builds): a breach stops the run with the line it happened at, as a
//! bug report. With `--verify` the closing line reports the worst of each.
//!
//! Exit status: 0 done, 1 the program failed validation, 2 a usage or IO
//! error, 3 stopped by a breach of the sample stream's contract.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::PathBuf;
use std::process::ExitCode;

use crate::lines::{Line, LineReader};
use kerf_config::{Config, Interpolator as InterpKind};
use kerf_gcode::canonical::Position;
use kerf_gcode::{Block, Interpreter, MAX_LINE_BYTES, Move, Parameters, Program};
use kerf_geom::Point;
use kerf_interp::sim_world::WorldInterpreter;
use kerf_interp::{
    AnyInterpolator, ConstantFeed, Interpolator as _, MoveConverter, PlannedItem, PlannedSampler,
    Sample, Sampler, Segment, Stats,
};

/// Options shared by `kerf run` and `kerf plot`: what to sample and how.
#[derive(Debug, Clone, clap::Args)]
pub struct SampleArgs {
    /// The part program.
    #[arg(value_name = "PROGRAM")]
    pub program: PathBuf,
    /// Sample period in seconds (default: the config's period_s, 0.001 if
    /// none).
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    pub period: Option<f64>,
    /// Interpolator: first-order, second-order, speed-controlled or exact
    /// (default: the config's interpolator).
    #[arg(long, value_name = "NAME")]
    pub interp: Option<InterpKind>,
    /// Feed profile along the path.
    #[arg(long, value_enum, default_value_t = Profile::Planned)]
    pub profile: Profile,
    /// Machine configuration (TOML); default: the built-in machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// How the feed varies along a move.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Profile {
    /// The planner's: jerk-limited along the path within every axis' limits,
    /// the chord and corner tolerances, with look-ahead; at rest at both ends.
    Planned,
    /// Each move at its programmed feed from its first sample to its last,
    /// no acceleration (rapids at the axes' velocity limits): the thesis'
    /// setting.
    Constant,
}

impl Profile {
    pub fn name(self) -> &'static str {
        match self {
            Profile::Planned => "planned",
            Profile::Constant => "constant",
        }
    }
}

/// Where the samples go.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BackendKind {
    /// Print the samples (CSV or JSON lines) as fast as they are computed.
    DryRun,
    /// The simulated machine, in real time (keys and signals: see machine.rs).
    Sim,
    /// Step and direction signals in real time; `--output FILE.vcd` traces them.
    Stepdir,
    /// A kerf-link motion board on `--port` (kerf-board plays one on a pty).
    Board,
    /// A grbl 1.1 board on `--port`, drip-fed G-code (NURBS converted to
    /// G1/G2/G3 within `[grbl] convert_tolerance_mm`).
    Grbl,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// Header `t,x,y,z[,a,...]`, one row per sample.
    Csv,
    /// One JSON object per sample: {"t":..,"x":..,...}.
    Jsonl,
}

#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub sample: SampleArgs,
    /// What executes the samples.
    #[arg(long, value_enum, default_value_t = BackendKind::Sim)]
    pub backend: BackendKind,
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    pub format: Format,
    /// Write the samples to FILE instead of standard output.
    #[arg(long, short, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Serial device of `--backend board` or `grbl` (default: the config's
    /// `[board] port` or `[grbl] port`).
    #[arg(long, value_name = "DEVICE")]
    pub port: Option<String>,
    /// Check every sample against the machine's limits, the chord tolerance
    /// and the programmed path before it goes out (always on in debug
    /// builds; planned profile): a breach stops the run, naming the line.
    #[arg(long)]
    pub verify: bool,
}

/// Why a command stopped.
#[derive(Debug)]
pub enum Failure {
    /// Bad options, an unreadable file: exit 2.
    Usage(String),
    /// The program failed validation (messages with file:line:col): exit 1.
    Invalid(Vec<String>),
    /// The reader of the output went away (`kerf run ... | head`): exit 0.
    BrokenPipe,
    /// The sample stream broke its contract (`--verify`): exit 3.
    Stopped(String),
}

impl Failure {
    pub fn report(self, command: &str) -> ExitCode {
        match self {
            Failure::Usage(m) => {
                crate::report!("kerf {command}: {m}");
                ExitCode::from(2)
            }
            Failure::Invalid(messages) => {
                for m in &messages {
                    crate::report!("{m}");
                }
                crate::report!("kerf {command}: the program has errors; nothing was run");
                ExitCode::from(1)
            }
            Failure::BrokenPipe => ExitCode::SUCCESS,
            Failure::Stopped(m) => {
                eprintln!("kerf {command}: {m}");
                eprintln!("kerf {command}: stopped; the run did not complete");
                ExitCode::from(3)
            }
        }
    }
}

fn io_failure(what: &str, e: io::Error) -> Failure {
    if e.kind() == io::ErrorKind::BrokenPipe {
        Failure::BrokenPipe
    } else {
        Failure::Usage(format!("{what}: {e}"))
    }
}

/// Everything a run needs, resolved from the options and the configuration.
#[derive(Debug, Clone)]
pub struct Setup {
    pub program: PathBuf,
    pub config: Config,
    /// The configuration file (None: the built-in machine), for the
    /// directories of `[gcode] subroutine_path`.
    pub config_file: Option<PathBuf>,
    pub period_s: f64,
    pub interp: InterpKind,
    pub profile: Profile,
    /// Axis names in output order ("x", "y", "z", ...).
    pub axes: Vec<String>,
    /// The machine's state file and tool table (none for the built-in one).
    pub files: crate::state::MachineFiles,
    /// Check every sample (`--verify`; always in debug builds).
    pub verify: bool,
    /// What gives probe moves and input waits their outcome: the simulated
    /// `[probe]` surface, unless the machine is a real board.
    pub inputs: kerf_interp::sim_world::Inputs,
}

impl Setup {
    pub fn new(args: &SampleArgs) -> Result<Self, Failure> {
        let config = match &args.config {
            None => Config::builtin(),
            Some(path) => {
                let text = std::fs::read_to_string(path)
                    .map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?;
                Config::parse(&text)
                    .map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?
            }
        };
        let period_s = args.period.unwrap_or(config.period_s);
        if !(period_s.is_finite() && (1e-5..=0.1).contains(&period_s)) {
            return Err(Failure::Usage(format!(
                "--period {period_s}: expected a period from 1e-5 to 0.1 seconds"
            )));
        }
        if !(3..=6).contains(&config.axes.len()) {
            return Err(Failure::Usage(format!(
                "the machine has {} axes; kerf runs 3 to 6",
                config.axes.len()
            )));
        }
        let axes = config.axes.iter().map(|a| a.name.clone()).collect();
        let inputs = kerf_interp::sim_world::Inputs::Sim(config.probe);
        let files = crate::state::MachineFiles::load(args.config.as_deref())
            .map_err(|e| Failure::Usage(e.to_string()))?;
        Ok(Self {
            files,
            program: args.program.clone(),
            interp: args.interp.unwrap_or(config.interpolator),
            profile: args.profile,
            period_s,
            config,
            config_file: args.config.clone(),
            axes,
            verify: cfg!(debug_assertions),
            inputs,
        })
    }

    /// The interpreter's settings: the machine's state and tools, its travel,
    /// the start position.
    pub fn interp_config(&self) -> kerf_gcode::Config {
        crate::state::interp_config(Some(&self.config), &self.files, self.start_position())
    }

    /// Writes the machine state the program left back to its files (when it
    /// changed it), saying so on standard error.
    pub fn save_state(&mut self, machine: &kerf_gcode::MachineState) -> Result<(), Failure> {
        for path in self
            .files
            .save(machine)
            .map_err(|e| Failure::Usage(e.to_string()))?
        {
            eprintln!("kerf: wrote {}", path.display());
        }
        Ok(())
    }

    /// The machine position before the first move: every axis at home.
    fn start_position(&self) -> Position {
        let mut p = Position::default();
        for (axis, index) in self.config.axes.iter().zip(self.config.axis_indices()) {
            if let Some(slot) = p.0.get_mut(index) {
                *slot = axis.home_mm;
            }
        }
        p
    }
}

/// The canonical moves of a program, streamed: the language layer and the
/// interpreter run on a thread of their own and hand moves over a bounded
/// channel, so a loop that makes a million moves is never held in memory.
/// Errors come out as items, with file:line:col.
struct Moves {
    path: String,
    rx: std::sync::mpsc::Receiver<Out>,
    warnings: Vec<String>,
    /// Print the program's MSG, DEBUG and PRINT messages (pass 2).
    print_messages: bool,
    /// The machine state the program left (its G10, G92, tool changes ...),
    /// as the program thread sends it at the end.
    machine: kerf_gcode::MachineState,
}

/// What the program thread sends.
enum Out {
    Move(Move),
    Error(String),
    Io(String),
    Warning(String),
    Message(String),
    /// The program ended: the machine state it left.
    Machine(Box<kerf_gcode::MachineState>),
}

/// Moves waiting in the channel: enough to keep the planner fed.
const MOVE_CHANNEL: usize = 1024;

/// The program thread's sink: everything into the channel; a closed channel
/// (the run stopped) stops the thread after the statement.
struct ChannelSink {
    tx: std::sync::mpsc::SyncSender<Out>,
    path: String,
    closed: bool,
    /// The line being read and its text (the caret of an error on it).
    line: u32,
    text: Vec<u8>,
}

impl ChannelSink {
    fn current(&self) -> crate::diag::Current<'_> {
        crate::diag::Current {
            line: self.line,
            text: &self.text,
        }
    }
}

impl ChannelSink {
    fn send(&mut self, out: Out) {
        if !self.closed && self.tx.send(out).is_err() {
            self.closed = true;
        }
    }
}

impl kerf_gcode::Sink for ChannelSink {
    fn block(&mut self, _: &Block, moves: &mut Vec<Move>) {
        for m in moves.drain(..) {
            self.send(Out::Move(m));
        }
    }
    fn message(&mut self, m: kerf_gcode::Message) {
        let text = crate::gcode::message_line(&self.path, &m);
        self.send(Out::Message(text));
    }
    fn warning(&mut self, w: kerf_gcode::Warning) {
        let text = crate::diag::warning(&w, &self.path, Some(&self.current()));
        self.send(Out::Warning(text.trim_end().to_string()));
    }
    fn error(&mut self, e: kerf_gcode::Error) {
        let text = crate::diag::error(&e, &self.path, Some(&self.current()));
        self.send(Out::Error(text.trim_end().to_string()));
    }
}

/// The outcome of a probe move or an input wait that the machine resolves
/// itself (`Inputs::Board`), for the program thread of
/// [`ProgramMoves::open_resolving`].
pub enum Outcome {
    /// Where the probe tripped (machine coordinates; None: it did not) and
    /// where the machine came to rest.
    Probe {
        trip: Option<Position>,
        rest: Position,
    },
    /// The value an M66 read (`#5399`; -1 on a timeout).
    Input(f64),
}

impl Moves {
    fn open(
        setup: &Setup,
        print_messages: bool,
        outcomes: Option<std::sync::mpsc::Receiver<Outcome>>,
    ) -> Result<Self, Failure> {
        let path = setup.program.clone();
        let file =
            File::open(&path).map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?;
        let config = setup.interp_config();
        let machine = config.machine.clone();
        let inputs = setup.inputs;
        let mut home = [None; 6];
        for (axis, index) in setup.config.axes.iter().zip(setup.config.axis_indices()) {
            if let Some(h) = home.get_mut(index) {
                *h = Some(axis.home_mm);
            }
        }
        let name = path.display().to_string();
        let options = crate::gcode::options(&setup.config, true);
        let mut subs = crate::gcode::dirs(&setup.config, setup.config_file.as_deref(), &path);
        let (tx, rx) = std::sync::mpsc::sync_channel(MOVE_CHANNEL);
        let mut sink = ChannelSink {
            tx,
            path: name.clone(),
            closed: false,
            line: 0,
            text: Vec::with_capacity(256),
        };
        std::thread::Builder::new()
            .name("kerf-program".into())
            .spawn(move || {
                let mut reader = LineReader::with_capacity(64 * 1024, file);
                let world = WorldInterpreter::new(Interpreter::new(config), inputs);
                let mut program = Program::new(world, Parameters::new(), options);
                let mut text = Vec::with_capacity(256);
                while !sink.closed {
                    let kind = match reader.next(&mut text) {
                        Ok(k) => k,
                        Err(e) => {
                            let m = format!("{}: line {}: {e}", sink.path, reader.line + 1);
                            sink.send(Out::Io(m));
                            return;
                        }
                    };
                    let line = reader.line;
                    sink.line = line;
                    sink.text.clear();
                    sink.text.extend_from_slice(&text);
                    match kind {
                        Line::Eof => break,
                        Line::TooLong => program.line_error(
                            kerf_gcode::Error::new(
                                line,
                                1,
                                kerf_gcode::ErrorKind::LineTooLong {
                                    max: MAX_LINE_BYTES,
                                },
                            ),
                            &mut subs,
                            &mut sink,
                        ),
                        Line::Text
                            if !program.is_reading()
                                && crate::system_line::is_system_line(&text) =>
                        {
                            crate::system_line::run_into(
                                &text,
                                line,
                                &mut program.machine_mut().interp,
                                &home,
                                &mut sink,
                            )
                        }
                        Line::Text => program.line(line, &text, &mut subs, &mut sink),
                    }
                    // A machine that resolves probes and waits itself: the
                    // program stops here until the outcome comes (without a
                    // channel, a validation pass, the assumption stands).
                    let world = program.machine();
                    if world.probe_pending().is_some() || world.wait_pending().is_some() {
                        match outcomes.as_ref().map(|rx| rx.recv()) {
                            None => program.machine_mut().assume_pending(),
                            Some(Ok(Outcome::Probe { trip, rest })) => {
                                program.machine_mut().probe_done(trip, rest)
                            }
                            Some(Ok(Outcome::Input(v))) => program.machine_mut().wait_done(v),
                            Some(Err(_)) => return,
                        }
                    }
                }
                if !sink.closed {
                    sink.line = 0;
                    program.finish(&mut subs, &mut sink);
                    let machine = program.machine().interp.machine().clone();
                    sink.send(Out::Machine(Box::new(machine)));
                }
            })
            .map_err(|e| Failure::Usage(format!("cannot start the program thread: {e}")))?;
        Ok(Self {
            path: name,
            rx,
            warnings: Vec::new(),
            print_messages,
            machine,
        })
    }

    /// Warnings of the blocks read so far, as messages.
    fn warnings(&mut self) -> Vec<String> {
        std::mem::take(&mut self.warnings)
    }
}

/// An item of [`Moves`]: a move, or a message (an error, or IO trouble).
enum Item {
    Move(Move),
    Error(String),
    Io(String),
}

impl Iterator for Moves {
    type Item = Item;

    fn next(&mut self) -> Option<Item> {
        loop {
            match self.rx.recv().ok()? {
                Out::Move(m) => return Some(Item::Move(m)),
                Out::Error(m) => return Some(Item::Error(m)),
                Out::Io(m) => return Some(Item::Io(m)),
                Out::Warning(w) => self.warnings.push(w),
                Out::Machine(m) => self.machine = *m,
                Out::Message(m) => {
                    if self.print_messages {
                        crate::report!("{m}");
                    }
                }
            }
        }
    }
}

/// The canonical moves of a program that has passed validation, streamed
/// again (for the real-time planned source): `Err` if the file changed.
pub struct ProgramMoves(Moves);

impl ProgramMoves {
    pub fn open(setup: &Setup) -> Result<Self, Failure> {
        Ok(Self(Moves::open(setup, true, None)?))
    }

    /// As [`ProgramMoves::open`], for a machine that resolves probe moves and
    /// input waits itself (`setup.inputs` = `Inputs::Board`): after a line
    /// that probes or waits, the program waits for its [`Outcome`] on the
    /// returned sender before it reads the next line.
    pub fn open_resolving(
        setup: &Setup,
    ) -> Result<(Self, std::sync::mpsc::Sender<Outcome>), Failure> {
        let (tx, rx) = std::sync::mpsc::channel();
        Ok((Self(Moves::open(setup, true, Some(rx))?), tx))
    }

    /// The machine state the program left (the state it started with until
    /// the iterator has ended).
    pub fn machine(&self) -> &kerf_gcode::MachineState {
        &self.0.machine
    }
}

impl Iterator for ProgramMoves {
    type Item = Result<Move, String>;
    fn next(&mut self) -> Option<Self::Item> {
        let item = self.0.next()?;
        let _ = self.0.warnings();
        Some(match item {
            Item::Move(m) => Ok(m),
            Item::Error(m) | Item::Io(m) => Err(m),
        })
    }
}

/// Most errors listed before the rest are only counted.
const MAX_ERRORS: usize = 100;

/// Pass 1: every block parses, interprets and converts. Warnings go to
/// standard error.
fn validate<const D: usize>(setup: &Setup, converter: &MoveConverter<D>) -> Result<(), Failure> {
    let mut moves = Moves::open(setup, false, None)?;
    let mut errors = Vec::new();
    let mut more = 0usize;
    while let Some(item) = moves.next() {
        let message = match item {
            Item::Move(m) => match converter.convert_owned(m) {
                Ok(_) => None,
                Err(e) => Some(format!("{}:{e}", moves.path)),
            },
            Item::Error(m) => Some(m),
            Item::Io(m) => return Err(Failure::Usage(m)),
        };
        if let Some(m) = message {
            if errors.len() < MAX_ERRORS {
                errors.push(m);
            } else {
                more += 1;
            }
        }
        for w in moves.warnings() {
            crate::report!("{w}");
        }
    }
    if more > 0 {
        errors.push(format!("{}: {more} more errors", moves.path));
    }
    if errors.is_empty() {
        Ok(())
    } else {
        Err(Failure::Invalid(errors))
    }
}

/// Pass 2: the program's segments, one at a time. The first error (the file
/// changed since pass 1, an IO error) ends the stream and is kept.
struct Segments<const D: usize> {
    moves: Moves,
    converter: MoveConverter<D>,
    error: Option<String>,
    /// Called with every segment before the sampler gets it (the plot keeps
    /// the NURBS control polygons).
    on_segment: Option<OnSegment<D>>,
}

type OnSegment<const D: usize> = Box<dyn FnMut(&Segment<D>)>;

impl<const D: usize> Segments<D> {
    /// The next canonical move itself (for the planner), with the segment hook
    /// called on its segment. `None` at the end or at the first error (kept).
    fn next_move(&mut self) -> Option<Move> {
        if self.error.is_some() {
            return None;
        }
        let item = self.moves.next()?;
        let _ = self.moves.warnings();
        match item {
            Item::Move(m) => {
                if let Some(f) = self.on_segment.as_mut() {
                    match self.converter.convert(&m) {
                        Ok(Some(segment)) => f(&segment),
                        Ok(None) => {}
                        Err(e) => {
                            self.error = Some(format!("{}:{e}", self.moves.path));
                            return None;
                        }
                    }
                }
                Some(m)
            }
            Item::Error(m) | Item::Io(m) => {
                self.error = Some(m);
                None
            }
        }
    }
}

impl<const D: usize> Iterator for Segments<D> {
    type Item = Segment<D>;

    fn next(&mut self) -> Option<Segment<D>> {
        if self.error.is_some() {
            return None;
        }
        loop {
            let item = self.moves.next()?;
            let _ = self.moves.warnings();
            match item {
                Item::Move(m) => match self.converter.convert_owned(m) {
                    Ok(Some(segment)) => {
                        if let Some(f) = self.on_segment.as_mut() {
                            f(&segment);
                        }
                        return Some(segment);
                    }
                    Ok(None) => continue,
                    Err(e) => self.error = Some(format!("{}:{e}", self.moves.path)),
                },
                Item::Error(m) | Item::Io(m) => self.error = Some(m),
            }
            return None;
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub samples: u64,
    pub duration_s: f64,
    pub stats: Stats,
    /// The machine state the program left (offsets, tools ...).
    pub machine: kerf_gcode::MachineState,
    /// With `--verify`: the worst the checker measured.
    pub verified: Option<Verified>,
    /// What the smoother did (the planned profile).
    pub smoothing: Option<kerf_plan::SmoothStats>,
}

/// The worst of what the sample stream's checker measured over a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verified {
    /// Largest velocity, acceleration, jerk of any axis over its limit.
    pub worst: [f64; 3],
    pub chord_mm: f64,
    pub deviation_mm: f64,
}

/// Receives samples: `t`, the source line, one position per configured axis.
pub trait SampleSink {
    fn sample(&mut self, t_s: f64, line: u32, position: &[f64]) -> io::Result<()>;
    /// With the planned profile, called before each sample (but the first)
    /// with the planner's speed there and what limits it (the plot draws it).
    fn plan(&mut self, _speed_mm_s: f64, _limit: kerf_plan::Limit) {}
}

/// Called with every segment (the plot keeps control polygons from it).
pub type SegmentHook = Box<dyn FnMut(&dyn SegmentView)>;

/// The parts of a segment the plot needs, without its dimension.
pub trait SegmentView {
    /// X Y of the NURBS control points, if the segment is a NURBS.
    fn control_polygon_xy(&self) -> Option<Vec<[f64; 2]>>;
    /// The commanded feed, mm/s (None for a dwell).
    fn feed_mm_s(&self) -> Option<f64>;
    /// A G0 move.
    fn is_rapid(&self) -> bool;
    /// The source line (1-based): the planned profile pushes moves ahead of
    /// the samples, so the plot matches feeds to samples by line.
    fn line(&self) -> u32;
    /// X Y of the start and end of a straight move (the programmed polyline
    /// the plot draws under the smoothed path).
    fn line_xy(&self) -> Option<([f64; 2], [f64; 2])>;
}

impl<const D: usize> SegmentView for Segment<D> {
    fn control_polygon_xy(&self) -> Option<Vec<[f64; 2]>> {
        match &self.kind {
            kerf_interp::SegmentKind::Motion(m) => match &m.path {
                kerf_geom::Geometry::Nurbs(c) => {
                    Some(c.points().iter().map(|p| [p[0], p[1]]).collect())
                }
                _ => None,
            },
            kerf_interp::SegmentKind::Dwell { .. } => None,
        }
    }
    fn feed_mm_s(&self) -> Option<f64> {
        match &self.kind {
            kerf_interp::SegmentKind::Motion(m) => Some(m.feed_mm_s),
            kerf_interp::SegmentKind::Dwell { .. } => None,
        }
    }
    fn is_rapid(&self) -> bool {
        matches!(&self.kind, kerf_interp::SegmentKind::Motion(m) if m.rapid)
    }
    fn line(&self) -> u32 {
        self.line
    }
    fn line_xy(&self) -> Option<([f64; 2], [f64; 2])> {
        match &self.kind {
            kerf_interp::SegmentKind::Motion(m) => match &m.path {
                kerf_geom::Geometry::Line(l) => {
                    let (a, b) = (kerf_geom::Path::start(l), kerf_geom::Path::end(l));
                    Some(([a[0], a[1]], [b[0], b[1]]))
                }
                _ => None,
            },
            kerf_interp::SegmentKind::Dwell { .. } => None,
        }
    }
}

/// Validates the program, then samples it into `sink`.
pub fn sample_program(
    setup: &Setup,
    sink: &mut dyn SampleSink,
    hook: Option<SegmentHook>,
) -> Result<Summary, Failure> {
    match setup.axes.len() {
        3 => sample_d::<3>(setup, sink, hook),
        4 => sample_d::<4>(setup, sink, hook),
        5 => sample_d::<5>(setup, sink, hook),
        6 => sample_d::<6>(setup, sink, hook),
        n => Err(Failure::Usage(format!(
            "the machine has {n} axes; kerf runs 3 to 6"
        ))),
    }
}

fn sample_d<const D: usize>(
    setup: &Setup,
    sink: &mut dyn SampleSink,
    hook: Option<SegmentHook>,
) -> Result<Summary, Failure> {
    let converter = MoveConverter::<D>::from_config(&setup.config)
        .map_err(|e| Failure::Usage(e.to_string()))?;
    validate(setup, &converter)?;
    let start = setup.start_position();
    let on_segment = hook.map(|mut h| Box::new(move |s: &Segment<D>| h(s)) as OnSegment<D>);
    let mut segments = Segments {
        moves: Moves::open(setup, true, None)?,
        converter: converter.clone(),
        error: None,
        on_segment,
    };
    let start_point = Point::<D>::from_fn(|k, _| start.0[setup.config.axis_indices()[k]]);
    if setup.profile == Profile::Planned {
        return sample_planned(setup, sink, &mut segments, start_point);
    }
    let feed = ConstantFeed::new(setup.period_s);
    let mut sampler = Sampler::new(
        start_point,
        &mut segments,
        AnyInterpolator::new(setup.interp),
        feed,
        setup.period_s,
    );
    let mut last: Option<Sample<D>> = None;
    for s in sampler.by_ref() {
        sink.sample(s.t_s, s.line, s.position.as_slice())
            .map_err(|e| io_failure("writing the samples", e))?;
        last = Some(s);
    }
    let stats = sampler.interpolator().stats();
    if let Some(e) = segments.error {
        return Err(Failure::Usage(format!(
            "{e} (the program changed while it ran?)"
        )));
    }
    Ok(Summary {
        samples: last.map_or(0, |s| s.index + 1),
        duration_s: last.map_or(0.0, |s| s.t_s),
        stats,
        machine: segments.moves.machine.clone(),
        verified: None,
        smoothing: None,
    })
}

/// The planned profile: the program's moves through the planner (keeping
/// `lookahead_moves` of them ahead), sampled by the interpolator. A pause
/// (M0, M1) does not wait in a run without an operator: it is passed.
fn sample_planned<const D: usize>(
    setup: &Setup,
    sink: &mut dyn SampleSink,
    segments: &mut Segments<D>,
    start: Point<D>,
) -> Result<Summary, Failure> {
    let mut sampler = PlannedSampler::new(&setup.config, start, AnyInterpolator::new(setup.interp))
        .and_then(|s| s.with_period(setup.period_s))
        .map_err(|e| Failure::Usage(e.to_string()))?
        .with_verify(setup.verify);
    let path = segments.moves.path.clone();
    let stopped = |e: kerf_interp::InterpError| Failure::Stopped(format!("{path}: {e}"));
    let lookahead = setup.config.lookahead_moves;
    let mut exhausted = false;
    let mut last: Option<Sample<D>> = None;
    loop {
        while !exhausted && sampler.planner().pieces_ahead() < lookahead {
            match segments.next_move() {
                Some(m) => sampler
                    .push(m)
                    .map_err(|e| Failure::Invalid(vec![format!("{}:{e}", segments.moves.path)]))?,
                None => {
                    exhausted = true;
                    sampler.flush();
                }
            }
        }
        match sampler.next_item().map_err(stopped)? {
            Some(PlannedItem::Sample(s)) => {
                if let Some(p) = sampler.last_plan()
                    && s.index > 0
                {
                    sink.plan(p.motion.v_mm_s, p.limit);
                }
                sink.sample(s.t_s, s.line, s.position.as_slice())
                    .map_err(|e| io_failure("writing the samples", e))?;
                last = Some(s);
            }
            Some(PlannedItem::Action {
                action: kerf_plan::Action::Pause { .. } | kerf_plan::Action::ToolChange { .. },
                ..
            }) => {
                sampler.planner_mut().resume();
            }
            Some(PlannedItem::Action { .. }) => {}
            None if exhausted => break,
            None => {}
        }
    }
    if let Some(e) = segments.error.take() {
        return Err(Failure::Usage(format!(
            "{e} (the program changed while it ran?)"
        )));
    }
    Ok(Summary {
        samples: last.map_or(0, |s| s.index + 1),
        duration_s: last.map_or(0.0, |s| s.t_s),
        stats: sampler.interpolator().stats(),
        machine: segments.moves.machine.clone(),
        verified: sampler.verifier().map(|v| {
            let p = v.peaks();
            Verified {
                worst: p.worst(),
                chord_mm: p.chord_mm,
                deviation_mm: p.deviation_mm,
            }
        }),
        smoothing: Some(sampler.planner().smoothing_stats()),
    })
}

pub fn run(args: &Args) -> ExitCode {
    match args.backend {
        BackendKind::DryRun => {}
        BackendKind::Sim => return crate::machine::run(args, crate::machine::Choice::Sim),
        BackendKind::Stepdir => return crate::machine::run(args, crate::machine::Choice::StepDir),
        BackendKind::Board => return crate::machine::run(args, crate::machine::Choice::Board),
        BackendKind::Grbl => {
            let setup = match Setup::new(&args.sample) {
                Ok(s) => s,
                Err(f) => return f.report("run"),
            };
            let Some(port) = args.port.clone().or_else(|| setup.config.grbl.port.clone()) else {
                return Failure::Usage(
                    "--backend grbl needs --port DEVICE (or [grbl] port)".into(),
                )
                .report("run");
            };
            return crate::send::run_backend(&setup.program, &setup.config, &port);
        }
    }
    match run_inner(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(f) => f.report("run"),
    }
}

fn run_inner(args: &Args) -> Result<(), Failure> {
    let mut setup = Setup::new(&args.sample)?;
    setup.verify |= args.verify;
    if args.verify && setup.profile != Profile::Planned {
        return Err(Failure::Usage(
            "--verify checks the planned profile's contract; the constant profile keeps no limits by design".into(),
        ));
    }
    let out: Box<dyn Write + Send> = match &args.output {
        None => Box::new(io::stdout()),
        Some(path) => Box::new(
            File::create(path).map_err(|e| Failure::Usage(format!("{}: {e}", path.display())))?,
        ),
    };
    let format = match args.format {
        Format::Csv => kerf_rt::dryrun::Format::Csv,
        Format::Jsonl => kerf_rt::dryrun::Format::Jsonl,
    };
    // The printing is kerf-rt's dry-run backend; it starts (the header) at the
    // first sample, once validation has passed.
    let mut sink = crate::machine::DrySink::new(
        Box::new(BufWriter::with_capacity(1 << 16, out)),
        format,
        &setup,
    );
    let summary = sample_program(&setup, &mut sink, None)?;
    sink.finish()
        .map_err(|e| io_failure("writing the samples", e))?;
    crate::report!("{}", describe(&setup, &summary));
    setup.save_state(&summary.machine)
}

/// One line for standard error: what ran and what the interpolator counted.
pub fn describe(setup: &Setup, summary: &Summary) -> String {
    let s = &summary.stats;
    let mut text = format!(
        "kerf: {} samples over {} s ({} interpolator, period {} s, {} profile)",
        summary.samples,
        summary.duration_s,
        setup.interp.name(),
        setup.period_s,
        setup.profile.name()
    );
    if setup.interp == InterpKind::SpeedControlled {
        text += &format!(
            "; {} steps with a negative discriminant (compensation set to 0)",
            s.negative_discriminants
        );
    }
    if s.unconverged > 0 || s.fallbacks > 0 {
        text += &format!(
            "; {} unconverged steps, {} Taylor fallbacks",
            s.unconverged, s.fallbacks
        );
    }
    if let Some(v) = summary.verified {
        text += &format!(
            "; verified: velocity, acceleration, jerk at most {:.4}, {:.4}, {:.4} of the limits, chord error {:.4} um, {:.6} mm from the programmed path",
            v.worst[0],
            v.worst[1],
            v.worst[2],
            v.chord_mm * 1e3,
            v.deviation_mm
        );
    }
    if let Some(st) = &summary.smoothing {
        text += &format!("; {}", smoothing_text(st));
    }
    text
}

/// "2513 G1 moves smoothed into 1 curve (19 pieces)", and what else the
/// smoother did, for `kerf run` and `kerf check`.
pub fn smoothing_text(st: &kerf_plan::SmoothStats) -> String {
    let plural = |n: u64, one: &str, many: &str| {
        if n == 1 {
            format!("{n} {one}")
        } else {
            format!("{n} {many}")
        }
    };
    let mut text = format!(
        "{} smoothed into {} ({})",
        plural(st.moves_smoothed, "G1 move", "G1 moves"),
        plural(st.curves, "curve", "curves"),
        plural(st.pieces, "piece", "pieces")
    );
    if st.merged_moves > 0 {
        text += &format!(
            ", {} merged into {} (G64 Q)",
            plural(st.merged_moves, "move", "moves"),
            plural(st.merged_lines, "line", "lines")
        );
    }
    if st.fallback_lines > 0 {
        text += &format!(
            ", {} where no curve fitted the tolerance",
            plural(st.fallback_lines, "line", "lines")
        );
    }
    text
}
