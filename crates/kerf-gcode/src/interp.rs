//! The modal interpreter: blocks in, canonical moves out (RS274NGC semantics).
//!
//! A state machine fed one [`Block`] at a time. A block is all or nothing: if
//! it fails, the modal state is as before it and nothing it would have emitted
//! is left in the output. Multi-block NURBS definitions are buffered inside the
//! interpreter until their last block; [`Interpreter::finish`] reports a curve
//! left open at the end of the program.
//!
//! Within a block, the order of execution is RS274NGC's: feed mode, F, S, T,
//! M6, spindle, coolant, dwell, plane, units, cutter compensation, tool length,
//! work offset, path control, distance mode, G92, motion, stop.

use std::collections::BTreeMap;

use kerf_geom::nurbs::MAX_DEGREE;
use kerf_geom::{Nurbs, NurbsError, Path as _, Point};

use crate::block::Block;
use crate::canonical::{
    ArcMove, Linear, Move, MoveKind, NurbsDialect, NurbsMove, PathControl, Plane, Position, Spindle,
};
use crate::error::{Error, ErrorKind, Warning, WarningKind};

const MM_PER_INCH: f64 = 25.4;

/// The interpreter's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Machine position when the program starts.
    pub initial_position: Position,
    /// Machine coordinates of the program origin of G54..G59 (mm, degrees).
    pub work_offsets: [Position; 6],
    /// Tool lengths (mm) by tool number, for G43 H.
    pub tool_lengths_mm: BTreeMap<u32, f64>,
    /// The block delete switch: when true, blocks starting with `/` are skipped.
    pub skip_deleted_blocks: bool,
    /// Largest difference between the start and end radius of a centre-format
    /// arc (LinuxCNC's CENTER_ARC_RADIUS_TOLERANCE_MM, 0.02·√2 mm).
    pub arc_radius_tolerance_mm: f64,
    /// A radius-format arc whose R is short of half the chord by at most this is
    /// taken as a half circle (LinuxCNC's RADIUS_TOLERANCE_MM, 0.00127 mm).
    pub arc_short_radius_tolerance_mm: f64,
    /// Largest distance between the first control point of a G06.2/G6.2 curve
    /// and the current position.
    pub nurbs_start_tolerance_mm: f64,
    /// Most control points one NURBS may have (keeps memory bounded).
    pub max_nurbs_points: usize,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            initial_position: Position::default(),
            work_offsets: [Position::default(); 6],
            tool_lengths_mm: BTreeMap::new(),
            skip_deleted_blocks: false,
            arc_radius_tolerance_mm: 0.02 * std::f64::consts::SQRT_2,
            arc_short_radius_tolerance_mm: 0.00005 * MM_PER_INCH,
            nurbs_start_tolerance_mm: 0.001,
            max_nurbs_points: 100_000,
        }
    }
}

/// The motion mode (modal group 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Motion {
    /// G80, or nothing programmed yet.
    None,
    Rapid,
    Linear,
    ArcCw,
    ArcCcw,
    /// G06.2 (Fanuc) or G6.2 (LinuxCNC), a curve being defined.
    NurbsG62,
    /// G5.2 (LinuxCNC), a curve being defined until G5.3.
    NurbsG52,
}

impl Motion {
    fn name(self) -> &'static str {
        match self {
            Motion::None => "G80 (none)",
            Motion::Rapid => "G0",
            Motion::Linear => "G1",
            Motion::ArcCw => "G2",
            Motion::ArcCcw => "G3",
            Motion::NurbsG62 => "G6.2",
            Motion::NurbsG52 => "G5.2",
        }
    }
}

/// The modal state after the last accepted block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalState {
    /// Machine position (mm, degrees) of X Y Z A B C.
    pub position: Position,
    pub motion: Motion,
    pub plane: Plane,
    /// G90 (true) or G91.
    pub absolute: bool,
    /// G90.1 (true) or G91.1 (the default): centre offsets I J K absolute.
    pub arc_absolute: bool,
    /// G20 (true) or G21.
    pub inches: bool,
    /// G93 (true) or G94.
    pub inverse_time: bool,
    /// F as programmed (units per minute, or 1/minutes in G93); None after a
    /// change of units or feed mode, and after every G93 move.
    pub feed: Option<f64>,
    /// S (rpm).
    pub speed_rpm: f64,
    pub spindle: Spindle,
    pub mist: bool,
    pub flood: bool,
    /// T: selected for the next M6.
    pub selected_tool: u32,
    /// The tool in the spindle.
    pub tool: u32,
    /// G54..G59 as 0..5.
    pub work_offset: usize,
    /// G92 offsets (mm, degrees), added to the work offset.
    pub g92_offset: [f64; 6],
    /// Active tool length (G43), added to Z.
    pub tool_length_mm: f64,
    pub path: PathControl,
    /// Set by M2, M30 or a closing `%`.
    pub ended: Option<&'static str>,
}

/// A NURBS being defined, block by block.
#[derive(Debug, Clone)]
struct NurbsBuild {
    dialect: NurbsDialect,
    start_line: u32,
    start_column: u32,
    /// Order (degree + 1): G06.2 P, G5.2 L.
    order: usize,
    points: Vec<Point<3>>,
    weights: Vec<f64>,
    knots: Vec<f64>,
    /// (line, column) of each point's block and each knot's K (G6.2).
    point_sites: Vec<(u32, u32)>,
    knot_sites: Vec<(u32, u32)>,
    knot_only_blocks: usize,
    /// G93: the F of the first block (1/minutes).
    feed_inverse_time: Option<f64>,
    feed_mm_s: f64,
    from: Position,
    path: PathControl,
}

/// Words of one block, sorted by what reads them.
struct Codes {
    /// Per G modal group: (code x 10, column).
    g: [Option<(u16, u32)>; G_GROUPS],
    /// Per M group: (code, column); coolant keeps M7 and M8 apart.
    m: [Option<(u16, u32)>; M_GROUPS],
    mist_on: Option<u32>,
    flood_on: Option<u32>,
    /// Value words by letter A..Z: (value, column).
    v: [Option<(f64, u32)>; 26],
}

const G_GROUPS: usize = 11;
const G_NONMODAL: usize = 0;
const G_MOTION: usize = 1;
const G_PLANE: usize = 2;
const G_DISTANCE: usize = 3;
const G_ARC_DISTANCE: usize = 4;
const G_FEED_MODE: usize = 5;
const G_UNITS: usize = 6;
const G_CUTTER: usize = 7;
const G_TOOL_LENGTH: usize = 8;
const G_WORK: usize = 9;
const G_PATH: usize = 10;
const G_GROUP_NAMES: [&str; G_GROUPS] = [
    "non-modal: G4 G53 G92 G92.1",
    "motion",
    "plane",
    "distance mode",
    "arc distance mode",
    "feed rate mode",
    "units",
    "cutter compensation",
    "tool length offset",
    "work offset",
    "path control",
];

const M_GROUPS: usize = 4;
const M_STOP: usize = 0;
const M_TOOL: usize = 1;
const M_SPINDLE: usize = 2;
const M_COOLANT: usize = 3;
const M_GROUP_NAMES: [&str; M_GROUPS] = ["stopping", "tool change", "spindle", "coolant"];

fn g_name(code: u16) -> String {
    if code.is_multiple_of(10) {
        format!("G{}", code / 10)
    } else {
        format!("G{}.{}", code / 10, code % 10)
    }
}

fn idx(letter: char) -> usize {
    (letter as u8 - b'A') as usize
}

/// The G code's modal group, or why it is refused.
fn g_group(code: u16) -> Result<usize, ErrorKind> {
    let unsupported = |what: &str| {
        Err(ErrorKind::Unsupported {
            what: format!("{} ({what})", g_name(code)),
        })
    };
    match code {
        0 | 10 | 20 | 30 | 52 | 53 | 62 | 800 => Ok(G_MOTION),
        40 | 530 | 920 | 921 => Ok(G_NONMODAL),
        170 | 180 | 190 => Ok(G_PLANE),
        900 | 910 => Ok(G_DISTANCE),
        901 | 911 => Ok(G_ARC_DISTANCE),
        930 | 940 => Ok(G_FEED_MODE),
        200 | 210 => Ok(G_UNITS),
        400 => Ok(G_CUTTER),
        430 | 490 => Ok(G_TOOL_LENGTH),
        540 | 550 | 560 | 570 | 580 | 590 => Ok(G_WORK),
        610 | 611 | 640 => Ok(G_PATH),
        410 | 420 | 411 | 421 => unsupported("cutter radius compensation"),
        50 | 51 => unsupported("cubic and quadratic splines; use G5.2 or G6.2"),
        61 | 63 => unsupported("only G6.2 of the G6 family"),
        70 | 80 => unsupported("lathe diameter mode"),
        100 => unsupported("setting offsets from the program"),
        280 | 281 | 300 | 301 => unsupported("reference positions"),
        330 | 331 | 760 => unsupported("spindle-synchronised motion"),
        382..=385 => unsupported("probing"),
        730 | 810..=890 => unsupported("canned cycles"),
        431 | 432 => unsupported("dynamic tool length"),
        591..=593 => unsupported("work offsets beyond G59"),
        922 | 923 => unsupported("saving and restoring G92 offsets"),
        950 | 960 | 970 | 980 | 990 => {
            unsupported("feed per revolution, constant surface speed and retract modes")
        }
        150 | 160 | 500 | 510 | 520 | 680 | 690 => unsupported("coordinate transformations"),
        _ => Err(ErrorKind::UnknownGCode {
            code: g_name(code).trim_start_matches('G').to_string(),
        }),
    }
}

fn m_group(code: u16) -> Result<usize, ErrorKind> {
    match code {
        0 | 1 | 2 | 30 => Ok(M_STOP),
        6 => Ok(M_TOOL),
        3..=5 => Ok(M_SPINDLE),
        7..=9 => Ok(M_COOLANT),
        48..=53 | 60 | 61 | 62..=68 | 70..=73 | 100..=199 => Err(ErrorKind::Unsupported {
            what: format!("M{code}"),
        }),
        _ => Err(ErrorKind::UnknownMCode {
            code: code.to_string(),
        }),
    }
}

/// Reads a block's words into [`Codes`], refusing repeats, unknown codes and
/// two codes of one modal group.
fn sort_words(block: &Block) -> Result<Codes, Error> {
    let line = block.line;
    let mut c = Codes {
        g: [None; G_GROUPS],
        m: [None; M_GROUPS],
        mist_on: None,
        flood_on: None,
        v: [None; 26],
    };
    for w in &block.words {
        let here = |kind| Error::new(line, w.column, kind);
        match w.letter {
            'G' => {
                let code = code_x10(w.value).ok_or_else(|| {
                    here(ErrorKind::UnknownGCode {
                        code: w.value.to_string(),
                    })
                })?;
                let group = g_group(code).map_err(here)?;
                if let Some((first, _)) = c.g[group] {
                    return Err(here(ErrorKind::ModalGroupConflict {
                        group: G_GROUP_NAMES[group],
                        first: g_name(first),
                        second: g_name(code),
                    }));
                }
                c.g[group] = Some((code, w.column));
            }
            'M' => {
                let code = match code_x10(w.value) {
                    Some(x) if x % 10 == 0 => x / 10,
                    _ => {
                        return Err(here(ErrorKind::UnknownMCode {
                            code: w.value.to_string(),
                        }));
                    }
                };
                let group = m_group(code).map_err(here)?;
                if group == M_COOLANT {
                    // M7 and M8 may share a block; M9 shares it with neither.
                    if let Some((prev, _)) = c.m[M_COOLANT] {
                        let clash = prev == 9
                            || code == 9
                            || (code == 7 && c.mist_on.is_some())
                            || (code == 8 && c.flood_on.is_some());
                        if clash {
                            return Err(here(ErrorKind::ModalGroupConflict {
                                group: "coolant",
                                first: format!("M{prev}"),
                                second: format!("M{code}"),
                            }));
                        }
                    }
                    match code {
                        7 => c.mist_on = Some(w.column),
                        8 => c.flood_on = Some(w.column),
                        _ => {}
                    }
                    c.m[M_COOLANT] = Some((code, w.column));
                    continue;
                }
                if let Some((first, _)) = c.m[group] {
                    return Err(here(ErrorKind::ModalGroupConflict {
                        group: M_GROUP_NAMES[group],
                        first: format!("M{first}"),
                        second: format!("M{code}"),
                    }));
                }
                c.m[group] = Some((code, w.column));
            }
            letter => {
                let i = idx(letter);
                if c.v[i].is_some() {
                    return Err(here(ErrorKind::RepeatedWord { letter }));
                }
                c.v[i] = Some((w.value, w.column));
            }
        }
    }
    Ok(c)
}

/// `value * 10` as an integer when `value` has at most one decimal.
fn code_x10(value: f64) -> Option<u16> {
    let x = value * 10.0;
    let r = x.round();
    ((x - r).abs() < 1e-6 && (0.0..=65535.0).contains(&r)).then_some(r as u16)
}

impl Codes {
    fn get(&self, letter: char) -> Option<(f64, u32)> {
        self.v[idx(letter)]
    }
    fn has(&self, letter: char) -> bool {
        self.v[idx(letter)].is_some()
    }
    fn g(&self, group: usize) -> Option<u16> {
        self.g[group].map(|(c, _)| c)
    }
    fn has_axis(&self) -> bool {
        ['X', 'Y', 'Z', 'A', 'B', 'C'].iter().any(|&l| self.has(l))
    }
    fn first_axis_column(&self) -> Option<u32> {
        ['X', 'Y', 'Z', 'A', 'B', 'C']
            .iter()
            .filter_map(|&l| self.get(l).map(|(_, c)| c))
            .min()
    }
}

/// The interpreter. See the module documentation.
#[derive(Debug, Clone)]
pub struct Interpreter {
    config: Config,
    state: ModalState,
    nurbs: Option<NurbsBuild>,
    warnings: Vec<Warning>,
    /// A `%` or a word block has been seen (a `%` after it closes the program).
    started: bool,
    warned_after_end: bool,
}

const AXES: [char; 6] = ['X', 'Y', 'Z', 'A', 'B', 'C'];

impl Default for Interpreter {
    fn default() -> Self {
        Self::new(Config::default())
    }
}

impl Interpreter {
    pub fn new(config: Config) -> Self {
        let state = ModalState {
            position: config.initial_position,
            motion: Motion::None,
            plane: Plane::XY,
            absolute: true,
            arc_absolute: false,
            inches: false,
            inverse_time: false,
            feed: None,
            speed_rpm: 0.0,
            spindle: Spindle::Off,
            mist: false,
            flood: false,
            selected_tool: 0,
            tool: 0,
            work_offset: 0,
            g92_offset: [0.0; 6],
            tool_length_mm: 0.0,
            path: PathControl::default(),
            ended: None,
        };
        Self {
            config,
            state,
            nurbs: None,
            warnings: Vec::new(),
            started: false,
            warned_after_end: false,
        }
    }

    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The modal state after the last accepted block.
    pub fn state(&self) -> &ModalState {
        &self.state
    }

    /// Machine position after the last accepted block (a NURBS being defined
    /// has not moved it yet).
    pub fn position(&self) -> Position {
        self.state.position
    }

    /// True while a NURBS definition is open.
    pub fn in_nurbs(&self) -> bool {
        self.nurbs.is_some()
    }

    /// Tells the interpreter the machine is now at `position` (after a jog,
    /// homing or a stop that did not reach the programmed end), keeping every
    /// other modal setting. An open NURBS definition is dropped: its start is
    /// no longer where the tool is.
    pub fn set_position(&mut self, position: Position) {
        self.state.position = position;
        if self.nurbs.take().is_some() {
            self.state.motion = Motion::None;
        }
    }

    /// Warnings of the blocks accepted since the last call.
    pub fn take_warnings(&mut self) -> std::vec::Drain<'_, Warning> {
        self.warnings.drain(..)
    }

    /// Interprets one block, pushing its moves onto `out` in execution order.
    /// On error nothing is pushed and the state is unchanged.
    pub fn block(&mut self, block: &Block, out: &mut Vec<Move>) -> Result<(), Error> {
        if block.block_delete && self.config.skip_deleted_blocks {
            return Ok(());
        }
        if block.percent {
            if self.started && self.state.ended.is_none() && self.nurbs.is_none() {
                self.state.ended = Some("%");
            }
            self.started = true;
            return Ok(());
        }
        if block.words.is_empty() {
            return Ok(());
        }
        if let Some(end) = self.state.ended {
            if !self.warned_after_end {
                self.warned_after_end = true;
                let column = block.words.first().map_or(1, |w| w.column);
                self.warnings.push(Warning {
                    line: block.line,
                    column,
                    kind: WarningKind::AfterProgramEnd { end },
                });
            }
            return Ok(());
        }
        self.started = true;
        let (moves, warnings) = (out.len(), self.warnings.len());
        let result = self.execute(block, out);
        if result.is_err() {
            out.truncate(moves);
            self.warnings.truncate(warnings);
        }
        result
    }

    /// Ends the program: an open NURBS definition is an error.
    pub fn finish(&mut self) -> Result<(), Error> {
        match self.nurbs.take() {
            Some(b) => {
                let missing = missing_text(&b);
                self.state.motion = Motion::None;
                Err(Error::new(
                    b.start_line,
                    b.start_column,
                    ErrorKind::NurbsUnterminated { missing },
                ))
            }
            None => Ok(()),
        }
    }

    fn execute(&mut self, block: &Block, out: &mut Vec<Move>) -> Result<(), Error> {
        let codes = sort_words(block)?;
        if self.nurbs.is_some() {
            return self.nurbs_continue(block, &codes, out);
        }
        let line = block.line;
        let at = |col: u32, kind: ErrorKind| Error::new(line, col, kind);
        let first_col = block.words.first().map_or(1, |w| w.column);
        let mut s = self.state;

        // Which code reads the axis words and the other value words.
        let nonmodal = codes.g(G_NONMODAL);
        let explicit_motion = codes.g(G_MOTION);
        let motion_after = match explicit_motion {
            Some(0) => Motion::Rapid,
            Some(10) => Motion::Linear,
            Some(20) => Motion::ArcCw,
            Some(30) => Motion::ArcCcw,
            Some(62) => Motion::NurbsG62,
            Some(52) => Motion::NurbsG52,
            Some(53) => {
                let col = codes.g[G_MOTION].map_or(first_col, |(_, c)| c);
                return Err(at(col, ErrorKind::NurbsG53WithoutG52));
            }
            Some(800) => Motion::None,
            _ => s.motion,
        };
        let g92 = nonmodal == Some(920);
        if g92 && explicit_motion.is_some() && codes.has_axis() {
            let col = codes.first_axis_column().unwrap_or(first_col);
            return Err(at(
                col,
                ErrorKind::WordClaimedTwice {
                    letter: 'X',
                    first: "G92",
                    second: "the motion",
                },
            ));
        }
        for letter in ['U', 'V', 'W'] {
            if let Some((_, col)) = codes.get(letter) {
                return Err(at(col, ErrorKind::UnsupportedAxis { letter }));
            }
        }
        let moves = !g92
            && (codes.has_axis()
                || matches!(explicit_motion, Some(20) | Some(30) | Some(62) | Some(52)));
        if codes.has_axis() && !g92 && motion_after == Motion::None {
            let col = codes.first_axis_column().unwrap_or(first_col);
            return Err(at(
                col,
                ErrorKind::AxisWordsWithoutMotion {
                    mode: Motion::None.name(),
                },
            ));
        }
        let arc = moves && matches!(motion_after, Motion::ArcCw | Motion::ArcCcw);
        let g62 = moves && motion_after == Motion::NurbsG62;
        let g52 = moves && motion_after == Motion::NurbsG52;
        let dwell = nonmodal == Some(40);
        let g64 = codes.g(G_PATH) == Some(640);

        // Every value word must have a reader; P may have only one.
        let mut p_readers: Vec<&'static str> = Vec::new();
        if dwell {
            p_readers.push("G4");
        }
        if arc {
            p_readers.push(motion_after.name());
        }
        if g64 {
            p_readers.push("G64");
        }
        if g62 {
            p_readers.push("G6.2");
        }
        if g52 {
            p_readers.push("G5.2");
        }
        if let Some((_, col)) = codes.get('P') {
            match p_readers.len() {
                0 => {
                    return Err(at(
                        col,
                        ErrorKind::UnusedWord {
                            letter: 'P',
                            hint: " (P is read by G4, G2/G3, G64, G06.2 and G5.2)",
                        },
                    ));
                }
                1 => {}
                _ => {
                    return Err(at(
                        col,
                        ErrorKind::WordClaimedTwice {
                            letter: 'P',
                            first: p_readers[0],
                            second: p_readers[1],
                        },
                    ));
                }
            }
        }
        let unused = |letter: char, hint: &'static str| -> Result<(), Error> {
            match codes.get(letter) {
                Some((_, col)) => Err(at(col, ErrorKind::UnusedWord { letter, hint })),
                None => Ok(()),
            }
        };
        if !arc {
            unused('I', " (I is a G2/G3 centre offset)")?;
            unused('J', " (J is a G2/G3 centre offset)")?;
            if !g62 {
                unused('K', " (K is a G2/G3 centre offset or a G06.2 knot)")?;
                unused('R', " (R is a G2/G3 radius or a G06.2 weight)")?;
            }
        }
        if !(g62 || g64) {
            unused('Q', " (Q is read by G6.2 and G64)")?;
        }
        if !g52 {
            unused('L', " (L is the G5.2 order)")?;
        }
        if codes.g(G_TOOL_LENGTH) != Some(430) {
            unused('H', " (H is read by G43)")?;
        }
        unused(
            'D',
            " (D is a cutter compensation number; cutter compensation is not supported)",
        )?;
        unused('E', "")?;

        // 1. feed mode
        if let Some(code) = codes.g(G_FEED_MODE) {
            let inverse = code == 930;
            if inverse != s.inverse_time {
                s.inverse_time = inverse;
                s.feed = None;
            }
        }
        // 2. F
        if let Some((f, col)) = codes.get('F') {
            if f < 0.0 {
                return Err(at(
                    col,
                    ErrorKind::NegativeValue {
                        letter: 'F',
                        value: f,
                    },
                ));
            }
            s.feed = Some(f);
        }
        // 3. S
        let mut speed_changed = false;
        if let Some((rpm, col)) = codes.get('S') {
            if rpm < 0.0 {
                return Err(at(
                    col,
                    ErrorKind::NegativeValue {
                        letter: 'S',
                        value: rpm,
                    },
                ));
            }
            speed_changed = rpm != s.speed_rpm;
            s.speed_rpm = rpm;
        }
        // 4. T
        if let Some((t, col)) = codes.get('T') {
            s.selected_tool = whole(t).ok_or_else(|| {
                at(
                    col,
                    ErrorKind::BadInteger {
                        letter: 'T',
                        expected: "a tool number (a whole number, 0 or more)",
                        value: t,
                    },
                )
            })?;
        }
        // 5. M6
        if codes.m[M_TOOL].is_some() {
            s.tool = s.selected_tool;
            out.push(Move {
                line,
                kind: MoveKind::ToolChange { tool: s.tool },
            });
        }
        // 6. spindle
        match codes.m[M_SPINDLE].map(|(c, _)| c) {
            Some(3) => s.spindle = Spindle::Clockwise { rpm: s.speed_rpm },
            Some(4) => s.spindle = Spindle::CounterClockwise { rpm: s.speed_rpm },
            Some(_) => s.spindle = Spindle::Off,
            None if speed_changed => {
                s.spindle = match s.spindle {
                    Spindle::Clockwise { .. } => Spindle::Clockwise { rpm: s.speed_rpm },
                    Spindle::CounterClockwise { .. } => {
                        Spindle::CounterClockwise { rpm: s.speed_rpm }
                    }
                    Spindle::Off => Spindle::Off,
                };
            }
            None => {}
        }
        if codes.m[M_SPINDLE].is_some() || (speed_changed && s.spindle != Spindle::Off) {
            out.push(Move {
                line,
                kind: MoveKind::Spindle(s.spindle),
            });
        }
        // 7. coolant
        if let Some((code, _)) = codes.m[M_COOLANT] {
            if code == 9 {
                s.mist = false;
                s.flood = false;
            }
            s.mist |= codes.mist_on.is_some();
            s.flood |= codes.flood_on.is_some();
            out.push(Move {
                line,
                kind: MoveKind::Coolant {
                    mist: s.mist,
                    flood: s.flood,
                },
            });
        }
        // 8. dwell
        if dwell {
            let col = codes.g[G_NONMODAL].map_or(first_col, |(_, c)| c);
            let (p, pcol) = codes
                .get('P')
                .ok_or_else(|| at(col, ErrorKind::DwellNoTime))?;
            if p < 0.0 {
                return Err(at(
                    pcol,
                    ErrorKind::NegativeValue {
                        letter: 'P',
                        value: p,
                    },
                ));
            }
            out.push(Move {
                line,
                kind: MoveKind::Dwell { seconds: p },
            });
        }
        // 9. plane
        if let Some(code) = codes.g(G_PLANE) {
            s.plane = match code {
                170 => Plane::XY,
                180 => Plane::ZX,
                _ => Plane::YZ,
            };
        }
        // 10. units
        if let Some(code) = codes.g(G_UNITS) {
            let inches = code == 200;
            if inches != s.inches && !codes.has('F') {
                s.feed = None;
            }
            s.inches = inches;
        }
        let unit = if s.inches { MM_PER_INCH } else { 1.0 };
        // 11. cutter compensation: G40 is the only mode (G41/G42 were refused).
        // 12. tool length
        match codes.g(G_TOOL_LENGTH) {
            Some(430) => {
                let h = match codes.get('H') {
                    Some((h, col)) => whole(h).ok_or_else(|| {
                        at(
                            col,
                            ErrorKind::BadInteger {
                                letter: 'H',
                                expected: "a tool number (a whole number, 0 or more)",
                                value: h,
                            },
                        )
                    })?,
                    None => s.tool,
                };
                let col = codes.get('H').map_or_else(
                    || codes.g[G_TOOL_LENGTH].map_or(first_col, |(_, c)| c),
                    |(_, c)| c,
                );
                s.tool_length_mm = if h == 0 {
                    0.0
                } else {
                    *self.config.tool_lengths_mm.get(&h).ok_or_else(|| {
                        at(
                            col,
                            ErrorKind::UnknownTool {
                                reason: format!("G43: tool {h} has no length in the tool table"),
                            },
                        )
                    })?
                };
            }
            Some(_) => s.tool_length_mm = 0.0,
            None => {}
        }
        // 13. work offset
        if let Some(code) = codes.g(G_WORK) {
            s.work_offset = usize::from((code - 540) / 10);
        }
        // 14. path control
        match codes.g(G_PATH) {
            Some(610) | Some(611) => s.path = PathControl::ExactStop,
            Some(_) => {
                let tolerance_mm = match codes.get('P') {
                    Some((p, col)) if p < 0.0 => {
                        return Err(at(
                            col,
                            ErrorKind::NegativeValue {
                                letter: 'P',
                                value: p,
                            },
                        ));
                    }
                    Some((p, _)) => Some(p * unit),
                    None => None,
                };
                s.path = PathControl::Blend { tolerance_mm };
                if let Some((q, col)) = codes.get('Q') {
                    self.warnings.push(Warning {
                        line,
                        column: col,
                        kind: WarningKind::G64QIgnored { value: q },
                    });
                }
            }
            None => {}
        }
        // 15. distance modes
        if let Some(code) = codes.g(G_DISTANCE) {
            s.absolute = code == 900;
        }
        if let Some(code) = codes.g(G_ARC_DISTANCE) {
            s.arc_absolute = code == 901;
        }
        // 16. G92
        match nonmodal {
            Some(920) => {
                if !codes.has_axis() {
                    let col = codes.g[G_NONMODAL].map_or(first_col, |(_, c)| c);
                    return Err(at(col, ErrorKind::G92NoAxes));
                }
                for (axis, &letter) in AXES.iter().enumerate() {
                    if let Some((v, _)) = codes.get(letter) {
                        let v = if axis < 3 { v * unit } else { v };
                        s.g92_offset[axis] = 0.0;
                        s.g92_offset[axis] = s.position.0[axis] - self.offset(&s, axis) - v;
                    }
                }
            }
            Some(921) => s.g92_offset = [0.0; 6],
            _ => {}
        }
        // 17. motion
        if explicit_motion.is_some() {
            s.motion = motion_after;
        }
        let g53 = nonmodal == Some(530);
        if g53 && !(moves && matches!(s.motion, Motion::Rapid | Motion::Linear)) {
            let col = codes.g[G_NONMODAL].map_or(first_col, |(_, c)| c);
            return Err(at(col, ErrorKind::G53WithoutLinear));
        }
        if moves {
            let motion_col = codes.g[G_MOTION].map_or(first_col, |(_, c)| c);
            match s.motion {
                Motion::Rapid | Motion::Linear => {
                    let to = self.target(&s, &codes, unit, g53);
                    let geometry = Linear {
                        from: s.position,
                        to,
                    };
                    if s.motion == Motion::Rapid {
                        out.push(Move {
                            line,
                            kind: MoveKind::Rapid(geometry),
                        });
                    } else {
                        let length = line_length(&s.position, &to);
                        let feed_mm_s =
                            self.feed(&mut s, &codes, unit, length, "G1", motion_col, line)?;
                        out.push(Move {
                            line,
                            kind: MoveKind::Line {
                                geometry,
                                feed_mm_s,
                                path: s.path,
                            },
                        });
                    }
                    s.position = to;
                }
                Motion::ArcCw | Motion::ArcCcw => {
                    let to = self.target(&s, &codes, unit, false);
                    let (geometry, length) = self.arc(&s, &codes, unit, to, line, motion_col)?;
                    let name = if s.motion == Motion::ArcCw {
                        "G2"
                    } else {
                        "G3"
                    };
                    let feed_mm_s =
                        self.feed(&mut s, &codes, unit, length, name, motion_col, line)?;
                    out.push(Move {
                        line,
                        kind: MoveKind::Arc {
                            geometry,
                            feed_mm_s,
                            path: s.path,
                        },
                    });
                    s.position = to;
                }
                Motion::NurbsG62 | Motion::NurbsG52 => {
                    self.nurbs_start(&mut s, block, &codes, unit, motion_col)?;
                }
                Motion::None => {}
            }
        }
        // 18. stop
        if let Some((code, _)) = codes.m[M_STOP] {
            match code {
                0 => out.push(Move {
                    line,
                    kind: MoveKind::Pause { optional: false },
                }),
                1 => out.push(Move {
                    line,
                    kind: MoveKind::Pause { optional: true },
                }),
                _ => {
                    out.push(Move {
                        line,
                        kind: MoveKind::End,
                    });
                    s.ended = Some(if code == 2 { "M2" } else { "M30" });
                }
            }
        }
        self.state = s;
        Ok(())
    }

    /// Program-to-machine offset of an axis: work offset, G92 and (Z) tool length.
    fn offset(&self, s: &ModalState, axis: usize) -> f64 {
        let work = self
            .config
            .work_offsets
            .get(s.work_offset)
            .map_or(0.0, |p| p.0[axis]);
        work + s.g92_offset[axis] + if axis == 2 { s.tool_length_mm } else { 0.0 }
    }

    /// The machine position the axis words of this block ask for.
    fn target(&self, s: &ModalState, codes: &Codes, unit: f64, machine: bool) -> Position {
        let mut to = s.position;
        for (axis, &letter) in AXES.iter().enumerate() {
            if let Some((v, _)) = codes.get(letter) {
                let v = if axis < 3 { v * unit } else { v };
                to.0[axis] = if machine {
                    v
                } else if s.absolute {
                    v + self.offset(s, axis)
                } else {
                    s.position.0[axis] + v
                };
            }
        }
        to
    }

    /// Feed (mm/s) of a feed move of `length` (mm, or degrees for a
    /// rotary-only move). In G93 the block's F gives the move's time.
    #[allow(clippy::too_many_arguments)]
    fn feed(
        &self,
        s: &mut ModalState,
        codes: &Codes,
        unit: f64,
        length: f64,
        motion: &'static str,
        col: u32,
        line: u32,
    ) -> Result<f64, Error> {
        if s.inverse_time {
            let (f, fcol) = codes
                .get('F')
                .ok_or_else(|| Error::new(line, col, ErrorKind::InverseTimeNoF))?;
            if f == 0.0 {
                return Err(Error::new(line, fcol, ErrorKind::ZeroFeedRate { motion }));
            }
            s.feed = None;
            return Ok(length * f / 60.0);
        }
        match s.feed {
            None => Err(Error::new(line, col, ErrorKind::NoFeedRate { motion })),
            Some(0.0) => {
                let col = codes.get('F').map_or(col, |(_, c)| c);
                Err(Error::new(line, col, ErrorKind::ZeroFeedRate { motion }))
            }
            Some(f) => Ok(f * unit / 60.0),
        }
    }

    /// A G2/G3 move to `to`, and its length (for G93).
    fn arc(
        &self,
        s: &ModalState,
        codes: &Codes,
        unit: f64,
        to: Position,
        line: u32,
        col: u32,
    ) -> Result<(ArcMove, f64), Error> {
        let at = |col: u32, kind: ErrorKind| Error::new(line, col, kind);
        let (a, b, n) = s.plane.axes();
        let clockwise = s.motion == Motion::ArcCw;
        let (plane, axes_text, offsets_text, oa, ob, wrong) = match s.plane {
            Plane::XY => ("XY", "X or Y", "I and J", 'I', 'J', 'K'),
            Plane::ZX => ("ZX", "Z or X", "K and I", 'K', 'I', 'J'),
            Plane::YZ => ("YZ", "Y or Z", "J and K", 'J', 'K', 'I'),
        };
        if !(codes.has(AXES[a]) || codes.has(AXES[b])) {
            return Err(at(
                col,
                ErrorKind::ArcNoEndPoint {
                    plane,
                    axes: axes_text,
                },
            ));
        }
        if let Some((_, wcol)) = codes.get(wrong) {
            return Err(at(
                wcol,
                ErrorKind::ArcWrongPlaneOffset {
                    letter: wrong,
                    plane,
                    offsets: offsets_text,
                },
            ));
        }
        let has_offsets = codes.has(oa) || codes.has(ob);
        let r_word = codes.get('R');
        if has_offsets && r_word.is_some() {
            return Err(at(
                r_word.map_or(col, |(_, c)| c),
                ErrorKind::ArcMixedFormat,
            ));
        }
        let extra_turns = match codes.get('P') {
            Some((p, pcol)) => match whole(p) {
                Some(t) if t >= 1 => t - 1,
                _ => {
                    return Err(at(
                        pcol,
                        ErrorKind::BadInteger {
                            letter: 'P',
                            expected: "a number of turns (1 or more)",
                            value: p,
                        },
                    ));
                }
            },
            None => 0,
        };
        let from = s.position;
        let (da, db) = (to.0[a] - from.0[a], to.0[b] - from.0[b]);
        let chord = da.hypot(db);
        let (ca, cb) = if has_offsets {
            let off = |l: char| codes.get(l).map(|(v, _)| v * unit);
            if s.arc_absolute {
                let (Some(ia), Some(ib)) = (off(oa), off(ob)) else {
                    return Err(at(
                        col,
                        ErrorKind::ArcNoCentre {
                            offsets: offsets_text,
                        },
                    ));
                };
                (ia + self.offset(s, a), ib + self.offset(s, b))
            } else {
                (
                    from.0[a] + off(oa).unwrap_or(0.0),
                    from.0[b] + off(ob).unwrap_or(0.0),
                )
            }
        } else if let Some((r, rcol)) = r_word {
            let r = r * unit;
            if chord < 1e-9 {
                return Err(at(
                    rcol,
                    ErrorKind::ArcBadRadius {
                        reason:
                            "a radius-format (R) arc cannot be a full circle; use centre offsets"
                                .into(),
                    },
                ));
            }
            if r == 0.0 {
                return Err(at(
                    rcol,
                    ErrorKind::ArcBadRadius {
                        reason: "arc radius R is zero".into(),
                    },
                ));
            }
            let half = chord / 2.0;
            let h2 = r * r - half * half;
            if h2 < 0.0 && half - r.abs() > self.config.arc_short_radius_tolerance_mm {
                return Err(at(
                    rcol,
                    ErrorKind::ArcBadRadius {
                        reason: format!(
                            "arc radius {:.4} mm is too small to reach the end point (at least {:.4} mm, half the chord)",
                            r.abs(),
                            half
                        ),
                    },
                ));
            }
            let h = h2.max(0.0).sqrt();
            let left = clockwise == (r < 0.0);
            let sign = if left { 1.0 } else { -1.0 };
            let (ma, mb) = (from.0[a] + da / 2.0, from.0[b] + db / 2.0);
            (ma - sign * h * db / chord, mb + sign * h * da / chord)
        } else {
            return Err(at(
                col,
                ErrorKind::ArcNoCentre {
                    offsets: offsets_text,
                },
            ));
        };
        let r1 = (from.0[a] - ca).hypot(from.0[b] - cb);
        let r2 = (to.0[a] - ca).hypot(to.0[b] - cb);
        if r1 < 1e-9 {
            return Err(at(
                col,
                ErrorKind::ArcBadRadius {
                    reason: "arc starts at its centre (zero radius)".into(),
                },
            ));
        }
        if (r1 - r2).abs() > self.config.arc_radius_tolerance_mm {
            return Err(at(
                col,
                ErrorKind::ArcRadiusMismatch {
                    start_mm: r1,
                    end_mm: r2,
                    tolerance_mm: self.config.arc_radius_tolerance_mm,
                },
            ));
        }
        let mut center = [0.0; 3];
        center[a] = ca;
        center[b] = cb;
        center[n] = from.0[n];
        let ts = (from.0[b] - cb).atan2(from.0[a] - ca);
        let te = (to.0[b] - cb).atan2(to.0[a] - ca);
        let tau = std::f64::consts::TAU;
        let mut sweep = if clockwise { ts - te } else { te - ts };
        if chord < 1e-9 && has_offsets {
            sweep = tau;
        } else {
            while sweep <= 0.0 {
                sweep += tau;
            }
        }
        let total = sweep + tau * f64::from(extra_turns);
        let length = (0.5 * (r1 + r2) * total).hypot(to.0[n] - from.0[n]);
        Ok((
            ArcMove {
                from,
                to,
                center,
                plane: s.plane,
                clockwise,
                extra_turns,
            },
            length,
        ))
    }

    /// The first block of a G06.2/G6.2 or G5.2 curve.
    fn nurbs_start(
        &mut self,
        s: &mut ModalState,
        block: &Block,
        codes: &Codes,
        unit: f64,
        col: u32,
    ) -> Result<(), Error> {
        let line = block.line;
        let at = |col: u32, kind: ErrorKind| Error::new(line, col, kind);
        let g52 = s.motion == Motion::NurbsG52;
        let dialect = if g52 {
            NurbsDialect::LinuxCncG52
        } else if codes.has('Q') {
            NurbsDialect::LinuxCncG62
        } else {
            NurbsDialect::FanucG062
        };
        self.check_nurbs_axes(s, codes, dialect, line)?;
        // In G93 the block's F gives the curve's time; its length is known once
        // the curve is complete.
        let feed_inverse_time = if s.inverse_time {
            let (f, fcol) = codes
                .get('F')
                .ok_or_else(|| at(col, ErrorKind::InverseTimeNoF))?;
            if f == 0.0 {
                return Err(at(fcol, ErrorKind::ZeroFeedRate { motion: "a NURBS" }));
            }
            s.feed = None;
            Some(f)
        } else {
            match s.feed {
                None => return Err(at(col, ErrorKind::NoFeedRate { motion: "a NURBS" })),
                Some(0.0) => {
                    return Err(at(col, ErrorKind::ZeroFeedRate { motion: "a NURBS" }));
                }
                Some(_) => None,
            }
        };
        let feed_mm_s = s.feed.map_or(0.0, |f| f * unit / 60.0);
        let current = Point::<3>::new(s.position.0[0], s.position.0[1], s.position.0[2]);
        let mut b = NurbsBuild {
            dialect,
            start_line: line,
            start_column: col,
            order: 3,
            points: Vec::new(),
            weights: Vec::new(),
            knots: Vec::new(),
            point_sites: Vec::new(),
            knot_sites: Vec::new(),
            knot_only_blocks: 0,
            feed_inverse_time,
            feed_mm_s,
            from: s.position,
            path: s.path,
        };
        if g52 {
            // LinuxCNC: the current position is the first control point; P on
            // a first block without coordinates is its weight.
            let has_point = Self::g52_has_point(s, codes);
            let w0 = match codes.get('P') {
                Some((p, _)) if !has_point => p,
                _ => 1.0,
            };
            if w0 <= 0.0 {
                let pcol = codes.get('P').map_or(col, |(_, c)| c);
                return Err(at(
                    pcol,
                    ErrorKind::NurbsWeightNotPositive {
                        letter: 'P',
                        value: w0,
                    },
                ));
            }
            b.points.push(current);
            b.weights.push(w0);
            b.point_sites.push((line, col));
            self.g52_order(&mut b, codes, line)?;
            if has_point {
                let w = match codes.get('P') {
                    Some((p, pcol)) if p <= 0.0 => {
                        return Err(at(
                            pcol,
                            ErrorKind::NurbsWeightNotPositive {
                                letter: 'P',
                                value: p,
                            },
                        ));
                    }
                    Some((p, _)) => p,
                    None => 1.0,
                };
                let p = self.nurbs_point(s, codes, unit, &b, current);
                b.points.push(p);
                b.weights.push(w);
                b.point_sites
                    .push((line, codes.first_axis_column().unwrap_or(col)));
            }
        } else {
            b.order = match codes.get('P') {
                Some((p, pcol)) => match whole(p) {
                    Some(r) if (2..=MAX_DEGREE as u32 + 1).contains(&r) => r as usize,
                    _ => {
                        return Err(at(
                            pcol,
                            ErrorKind::NurbsBadOrder {
                                letter: 'P',
                                what: "rank, degree + 1",
                                min: 2,
                                max: MAX_DEGREE + 1,
                                value: p,
                            },
                        ));
                    }
                },
                None => 4,
            };
            if let Some((q, qcol)) = codes.get('Q') {
                if !matches!(whole(q), Some(1..=3)) {
                    return Err(at(qcol, ErrorKind::NurbsBadQ { value: q }));
                }
                self.warnings.push(Warning {
                    line,
                    column: qcol,
                    kind: WarningKind::G62QIgnored { value: q },
                });
            }
            let (k, kcol) = codes
                .get('K')
                .ok_or_else(|| at(col, ErrorKind::NurbsMissingKnot))?;
            let w = g62_weight(codes, line)?;
            let p = if codes.has_axis() {
                self.nurbs_point(s, codes, unit, &b, current)
            } else {
                current
            };
            let distance = (p - current).norm();
            if distance > self.config.nurbs_start_tolerance_mm {
                let pcol = codes.first_axis_column().unwrap_or(col);
                return Err(at(
                    pcol,
                    ErrorKind::NurbsStartNotCurrent {
                        point: xyz_text(&p),
                        current: xyz_text(&current),
                    },
                ));
            }
            b.points.push(current);
            b.weights.push(w);
            b.knots.push(k);
            b.point_sites
                .push((line, codes.first_axis_column().unwrap_or(col)));
            b.knot_sites.push((line, kcol));
        }
        self.nurbs = Some(b);
        Ok(())
    }

    /// A block while a NURBS definition is open.
    fn nurbs_continue(
        &mut self,
        block: &Block,
        codes: &Codes,
        out: &mut Vec<Move>,
    ) -> Result<(), Error> {
        let line = block.line;
        let at = |col: u32, kind: ErrorKind| Error::new(line, col, kind);
        let first_col = block.words.first().map_or(1, |w| w.column);
        let Some(mut b) = self.nurbs.clone() else {
            return Ok(());
        };
        let s = self.state;
        let g52 = b.dialect == NurbsDialect::LinuxCncG52;
        let own_code: u16 = if g52 { 52 } else { 62 };
        let allowed = if g52 {
            "G5.2, G5.3 and X Y Z P L"
        } else {
            "G6.2 and X Y Z K R"
        };
        if let Some((code, col)) = codes.g[G_MOTION] {
            let ends = g52 && code == 53;
            if code != own_code && !ends {
                return Err(at(
                    col,
                    ErrorKind::NurbsInterrupted {
                        motion: g_name(code),
                        start_line: b.start_line,
                        missing: missing_text(&b),
                    },
                ));
            }
        }
        for (group, g) in codes.g.iter().enumerate() {
            if let Some((code, col)) = *g
                && group != G_MOTION
            {
                return Err(at(
                    col,
                    ErrorKind::NurbsWordNotAllowed {
                        what: g_name(code),
                        allowed,
                    },
                ));
            }
        }
        if let Some(m) = codes.m.iter().flatten().next() {
            return Err(at(
                m.1,
                ErrorKind::NurbsWordNotAllowed {
                    what: format!("M{}", m.0),
                    allowed,
                },
            ));
        }
        let permitted: &[char] = if g52 {
            &['X', 'Y', 'Z', 'A', 'B', 'C', 'P', 'L']
        } else {
            &['X', 'Y', 'Z', 'A', 'B', 'C', 'K', 'R']
        };
        for w in &block.words {
            if matches!(w.letter, 'G' | 'M') || permitted.contains(&w.letter) {
                continue;
            }
            let what = match w.letter {
                'P' => "P (the rank) after the first block".to_string(),
                'Q' => "Q after the first block".to_string(),
                'F' => "F after the first block".to_string(),
                l => format!("'{l}'"),
            };
            return Err(at(
                w.column,
                ErrorKind::NurbsWordNotAllowed { what, allowed },
            ));
        }
        let unit = if s.inches { MM_PER_INCH } else { 1.0 };
        self.check_nurbs_axes(&s, codes, b.dialect, line)?;
        let start = Point::<3>::new(b.from.0[0], b.from.0[1], b.from.0[2]);
        if g52 {
            if codes.g(G_MOTION) == Some(53) {
                if let Some(w) = block.words.iter().find(|w| w.letter != 'G') {
                    return Err(at(
                        w.column,
                        ErrorKind::NurbsWordNotAllowed {
                            what: format!("'{}' with G5.3", w.letter),
                            allowed: "G5.3 alone",
                        },
                    ));
                }
                return self.nurbs_complete(b, line, first_col, out);
            }
            let has_point = Self::g52_has_point(&s, codes);
            self.g52_order(&mut b, codes, line)?;
            if has_point {
                let w = match codes.get('P') {
                    None => return Err(at(first_col, ErrorKind::NurbsMissingWeight)),
                    Some((p, pcol)) if p <= 0.0 => {
                        return Err(at(
                            pcol,
                            ErrorKind::NurbsWeightNotPositive {
                                letter: 'P',
                                value: p,
                            },
                        ));
                    }
                    Some((p, _)) => p,
                };
                self.push_point_checked(&mut b, line, first_col)?;
                let p = self.nurbs_point(&s, codes, unit, &b, start);
                b.points.push(p);
                b.weights.push(w);
                b.point_sites
                    .push((line, codes.first_axis_column().unwrap_or(first_col)));
            } else if let Some((_, pcol)) = codes.get('P') {
                let (first, second, _) = s.plane.axes();
                return Err(at(
                    pcol,
                    ErrorKind::NurbsWeightWithoutPoint {
                        first: AXES[first],
                        second: AXES[second],
                    },
                ));
            }
            self.nurbs = Some(b);
            return Ok(());
        }
        // G06.2 / G6.2
        if codes.has_axis() {
            if b.knot_only_blocks > 0 {
                let col = codes.first_axis_column().unwrap_or(first_col);
                return Err(at(col, ErrorKind::NurbsPointAfterKnots { rank: b.order }));
            }
            let (k, kcol) = codes
                .get('K')
                .ok_or_else(|| at(first_col, ErrorKind::NurbsMissingKnot))?;
            let w = g62_weight(codes, line)?;
            self.push_point_checked(&mut b, line, first_col)?;
            let base = if b.dialect == NurbsDialect::LinuxCncG62 {
                start
            } else {
                *b.points.last().unwrap_or(&start)
            };
            let p = self.nurbs_point(&s, codes, unit, &b, base);
            b.points.push(p);
            b.weights.push(w);
            b.knots.push(k);
            b.point_sites
                .push((line, codes.first_axis_column().unwrap_or(first_col)));
            b.knot_sites.push((line, kcol));
            self.nurbs = Some(b);
            return Ok(());
        }
        let Some((k, kcol)) = codes.get('K') else {
            if codes.g(G_MOTION).is_some() && block.words.len() == 1 {
                // A bare G6.2 inside the definition: nothing to add.
                return Ok(());
            }
            return Err(at(first_col, ErrorKind::NurbsMissingKnot));
        };
        if let Some((_, rcol)) = codes.get('R') {
            return Err(at(
                rcol,
                ErrorKind::NurbsWordNotAllowed {
                    what: "R (a weight) on a knot-only block".into(),
                    allowed: "K",
                },
            ));
        }
        b.knots.push(k);
        b.knot_sites.push((line, kcol));
        b.knot_only_blocks += 1;
        if b.knot_only_blocks == b.order {
            return self.nurbs_complete(b, line, first_col, out);
        }
        self.nurbs = Some(b);
        Ok(())
    }

    fn push_point_checked(&self, b: &mut NurbsBuild, line: u32, col: u32) -> Result<(), Error> {
        if b.points.len() >= self.config.max_nurbs_points {
            return Err(Error::new(
                line,
                col,
                ErrorKind::NurbsTooLong {
                    max: self.config.max_nurbs_points,
                },
            ));
        }
        Ok(())
    }

    /// The control point a block's axis words give, from `base` (the previous
    /// point, or the curve's start for LinuxCNC) in incremental mode.
    fn nurbs_point(
        &self,
        s: &ModalState,
        codes: &Codes,
        unit: f64,
        b: &NurbsBuild,
        base: Point<3>,
    ) -> Point<3> {
        let previous = b.points.last().copied().unwrap_or(base);
        let mut p = previous;
        for axis in 0..3 {
            if let Some((v, _)) = codes.get(AXES[axis]) {
                p[axis] = if s.absolute {
                    v * unit + self.offset(s, axis)
                } else {
                    base[axis] + v * unit
                };
            }
        }
        p
    }

    /// Dialect rules on the axis words of a NURBS block: no rotary axes; the
    /// LinuxCNC dialects are planar (both plane axes or neither, no normal axis).
    fn check_nurbs_axes(
        &self,
        s: &ModalState,
        codes: &Codes,
        dialect: NurbsDialect,
        line: u32,
    ) -> Result<(), Error> {
        let name = match dialect {
            NurbsDialect::FanucG062 => "G06.2",
            NurbsDialect::LinuxCncG62 => "LinuxCNC G6.2",
            NurbsDialect::LinuxCncG52 => "G5.2",
        };
        for letter in ['A', 'B', 'C'] {
            if let Some((_, col)) = codes.get(letter) {
                return Err(Error::new(
                    line,
                    col,
                    ErrorKind::NurbsAxisNotAllowed {
                        letter,
                        dialect: name,
                        reason: "kerf's NURBS curves are over X Y Z",
                    },
                ));
            }
        }
        if dialect == NurbsDialect::FanucG062 {
            return Ok(());
        }
        let (a, b, n) = s.plane.axes();
        if let Some((_, col)) = codes.get(AXES[n]) {
            return Err(Error::new(
                line,
                col,
                ErrorKind::NurbsAxisNotAllowed {
                    letter: AXES[n],
                    dialect: name,
                    reason: "LinuxCNC curves lie in the selected plane (G17 XY, G18 ZX, G19 YZ)",
                },
            ));
        }
        match (codes.get(AXES[a]), codes.get(AXES[b])) {
            (Some((_, col)), None) => Err(Error::new(
                line,
                col,
                ErrorKind::NurbsPlaneAxes {
                    first: AXES[a],
                    second: AXES[b],
                    given: AXES[a],
                },
            )),
            (None, Some((_, col))) => Err(Error::new(
                line,
                col,
                ErrorKind::NurbsPlaneAxes {
                    first: AXES[a],
                    second: AXES[b],
                    given: AXES[b],
                },
            )),
            _ => Ok(()),
        }
    }

    fn g52_has_point(s: &ModalState, codes: &Codes) -> bool {
        codes.has(AXES[s.plane.axes().0])
    }

    /// LinuxCNC's order rule: 3, unless some block of the curve has L above 3.
    fn g52_order(&mut self, b: &mut NurbsBuild, codes: &Codes, line: u32) -> Result<(), Error> {
        if let Some((l, col)) = codes.get('L') {
            match whole(l) {
                Some(o) if o as usize > MAX_DEGREE + 1 => {
                    return Err(Error::new(
                        line,
                        col,
                        ErrorKind::NurbsBadOrder {
                            letter: 'L',
                            what: "order, degree + 1",
                            min: 3,
                            max: MAX_DEGREE + 1,
                            value: l,
                        },
                    ));
                }
                Some(o) if o > 3 => b.order = o as usize,
                Some(3) => {}
                Some(_) => self.warnings.push(Warning {
                    line,
                    column: col,
                    kind: WarningKind::G52LowOrderIgnored { value: l },
                }),
                None => {
                    return Err(Error::new(
                        line,
                        col,
                        ErrorKind::NurbsBadOrder {
                            letter: 'L',
                            what: "order, degree + 1",
                            min: 3,
                            max: MAX_DEGREE + 1,
                            value: l,
                        },
                    ));
                }
            }
        }
        Ok(())
    }

    /// Builds and emits the curve; the definition closes whether or not it is valid.
    fn nurbs_complete(
        &mut self,
        b: NurbsBuild,
        line: u32,
        col: u32,
        out: &mut Vec<Move>,
    ) -> Result<(), Error> {
        self.nurbs = None;
        self.state.motion = Motion::None;
        let degree = b.order - 1;
        let knots = if b.dialect == NurbsDialect::LinuxCncG52 {
            linuxcnc_g52_knots(b.points.len(), b.order)
        } else {
            b.knots.clone()
        };
        let curve =
            Nurbs::<3>::new(degree, b.points.clone(), b.weights.clone(), knots).map_err(|e| {
                let site = match &e {
                    NurbsError::KnotsDecreasing { index, .. }
                    | NurbsError::NotClampedStart { index, .. }
                    | NurbsError::NotClampedEnd { index, .. }
                    | NurbsError::KnotMultiplicity { index, .. } => {
                        b.knot_sites.get(*index).copied()
                    }
                    NurbsError::NonFinite {
                        what: "knot",
                        index,
                    } => b.knot_sites.get(*index).copied(),
                    NurbsError::WeightNotPositive { index, .. }
                    | NurbsError::NonFinite { index, .. } => b.point_sites.get(*index).copied(),
                    _ => None,
                };
                let (l, c) = site.unwrap_or((line, col));
                Error::new(l, c, ErrorKind::Nurbs(e))
            })?;
        let mut to = b.from;
        if let Some(last) = b.points.last() {
            to.0[0] = last[0];
            to.0[1] = last[1];
            to.0[2] = last[2];
        }
        let feed_mm_s = match b.feed_inverse_time {
            Some(f) => curve.length() * f / 60.0,
            None => b.feed_mm_s,
        };
        out.push(Move {
            line: b.start_line,
            kind: MoveKind::Nurbs {
                geometry: Box::new(NurbsMove {
                    from: b.from,
                    to,
                    curve,
                    dialect: b.dialect,
                }),
                feed_mm_s,
                path: b.path,
            },
        });
        self.state.position = to;
        Ok(())
    }
}

/// LinuxCNC's G5.2 knot vector (`nurbs_G5_knot_vector_creator` in
/// src/emc/rs274ngc/nurbs_additional_functions.cc): for n + 1 control points
/// and order k, knot i (0..=n+k) is 0 for i < k, i - k + 1 for k <= i <= n,
/// and n - k + 2 after: uniform and clamped.
pub fn linuxcnc_g52_knots(points: usize, order: usize) -> Vec<f64> {
    let (n, k) = (points as i64 - 1, order as i64);
    (0..=(n + k).max(-1))
        .map(|i| {
            if i < k {
                0.0
            } else if i <= n {
                (i - k + 1) as f64
            } else {
                (n - k + 2) as f64
            }
        })
        .collect()
}

fn g62_weight(codes: &Codes, line: u32) -> Result<f64, Error> {
    match codes.get('R') {
        Some((r, col)) if r <= 0.0 => Err(Error::new(
            line,
            col,
            ErrorKind::NurbsWeightNotPositive {
                letter: 'R',
                value: r,
            },
        )),
        Some((r, _)) => Ok(r),
        None => Ok(1.0),
    }
}

fn missing_text(b: &NurbsBuild) -> String {
    if b.dialect == NurbsDialect::LinuxCncG52 {
        "expected G5.3".into()
    } else {
        let left = b.order.saturating_sub(b.knot_only_blocks);
        format!(
            "expected {left} more K-only block{} of the {} ending the knot vector",
            if left == 1 { "" } else { "s" },
            b.order
        )
    }
}

fn xyz_text(p: &Point<3>) -> String {
    format!("X{} Y{} Z{}", round6(p[0]), round6(p[1]), round6(p[2]))
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6 + 0.0
}

/// A non-negative whole number that fits u32.
fn whole(v: f64) -> Option<u32> {
    (v >= 0.0 && v.fract() == 0.0 && v <= f64::from(u32::MAX)).then_some(v as u32)
}

/// Length of a straight move: XYZ distance, or the rotary distance (degrees)
/// when XYZ does not move.
fn line_length(from: &Position, to: &Position) -> f64 {
    let d =
        |r: std::ops::Range<usize>| r.map(|i| (to.0[i] - from.0[i]).powi(2)).sum::<f64>().sqrt();
    let xyz = d(0..3);
    if xyz > 0.0 { xyz } else { d(3..6) }
}
