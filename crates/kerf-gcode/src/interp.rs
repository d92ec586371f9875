//! The modal interpreter: blocks in, canonical moves out (RS274NGC semantics).
//!
//! A state machine fed one [`Block`] at a time. A block is all or nothing: if
//! it fails, the modal and machine state are as before it and nothing it would
//! have emitted is left in the output. Multi-block NURBS definitions are
//! buffered inside the interpreter until their last block;
//! [`Interpreter::finish`] reports a curve left open at the end of the program.
//!
//! The shape is LinuxCNC's (`src/emc/rs274ngc/interp_execute.cc` and
//! `interp_convert.cc`): G and M codes are named constants ([`codes`]), and a
//! block runs as the RS274NGC standard's order of execution, one function per
//! step ([`Exec::run`]): feed mode, F, S, T, M6, spindle, coolant, dwell,
//! plane, units, cutter compensation, tool length, work offset, path control,
//! distance mode, G92, motion, stop.
//!
//! What outlives a program (work offsets, G92, G28/G30, tools, probe) is the
//! [`MachineState`]; the rest of the modal state is [`ModalState`].

pub mod codes;
pub mod machine;
mod nurbs;

use std::borrow::Cow;

use crate::block::Block;
use crate::canonical::{ArcMove, Linear, Move, MoveKind, PathControl, Plane, Position, Spindle};
use crate::error::{Error, ErrorKind, Warning, WarningKind};

use codes::*;
use machine::MachineState;
use nurbs::NurbsBuild;
pub use nurbs::linuxcnc_g52_knots;

const MM_PER_INCH: f64 = 25.4;

/// The interpreter's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// Machine position when the program starts.
    pub initial_position: Position,
    /// The machine state when the program starts: work offsets, G92, stored
    /// positions, tool table, tool in the spindle (from the state file).
    pub machine: MachineState,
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
            machine: MachineState::default(),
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

    /// The G code of the mode.
    pub fn code(self) -> GCode {
        match self {
            Motion::None => G_80,
            Motion::Rapid => G_0,
            Motion::Linear => G_1,
            Motion::ArcCw => G_2,
            Motion::ArcCcw => G_3,
            Motion::NurbsG62 => G_6_2,
            Motion::NurbsG52 => G_5_2,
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
    pub path: PathControl,
    /// Set by M2, M30 or a closing `%`.
    pub ended: Option<&'static str>,
}

/// The interpreter. See the module documentation.
#[derive(Debug, Clone)]
pub struct Interpreter {
    config: Config,
    state: ModalState,
    machine: MachineState,
    nurbs: Option<NurbsBuild>,
    warnings: Vec<Warning>,
    /// A `%` or a word block has been seen (a `%` after it closes the program).
    started: bool,
    warned_after_end: bool,
}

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
            path: PathControl::default(),
            ended: None,
        };
        Self {
            machine: config.machine.clone(),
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

    /// The machine state after the last accepted block: work offsets, G92,
    /// stored positions, tools, probe result. Compare it with what was loaded
    /// to know whether the state file needs writing.
    pub fn machine(&self) -> &MachineState {
        &self.machine
    }

    /// The machine state, to change from outside the program (a sender's
    /// settings, a parameter assignment). Takes effect from the next block.
    pub fn machine_mut(&mut self) -> &mut MachineState {
        &mut self.machine
    }

    /// A numbered parameter (LinuxCNC's numbers) that the interpreter holds:
    /// the machine state's ([`MachineState::parameter`]) and `#5420`-`#5428`,
    /// the current position in the work coordinates and the program's units.
    pub fn parameter(&self, number: u32) -> Option<f64> {
        match number {
            5420..=5428 => {
                let k = (number - 5420) as usize;
                if k >= 6 {
                    return Some(0.0);
                }
                let v = self.state.position.0[k] - self.machine.offset(k);
                Some(if k < 3 && self.state.inches {
                    v / MM_PER_INCH
                } else {
                    v
                })
            }
            _ => self.machine.parameter(number),
        }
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
                let missing = b.missing_text();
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

    /// One block: its words sorted, then the steps of [`Exec::run`] on a copy
    /// of the state, committed only if every step succeeds.
    fn execute(&mut self, block: &Block, out: &mut Vec<Move>) -> Result<(), Error> {
        let codes = sort_words(block)?;
        if self.nurbs.is_some() {
            return self.nurbs_continue(block, &codes, out);
        }
        let mut x = Exec {
            config: &self.config,
            codes: &codes,
            line: block.line,
            first_col: block.words.first().map_or(1, |w| w.column),
            s: self.state,
            m: Cow::Borrowed(&self.machine),
            out,
            warnings: &mut self.warnings,
            nurbs: None,
            motion_after: Motion::None,
            moves: false,
            unit: 1.0,
            speed_changed: false,
        };
        x.run()?;
        let Exec { s, m, nurbs, .. } = x;
        let machine = match m {
            Cow::Owned(m) => Some(m),
            Cow::Borrowed(_) => None,
        };
        self.state = s;
        if let Some(m) = machine {
            self.machine = m;
        }
        if nurbs.is_some() {
            self.nurbs = nurbs;
        }
        Ok(())
    }
}

/// One block being executed: the working copies of the state, and what the
/// block asks for. Each step of the order of execution is one method.
pub(crate) struct Exec<'a> {
    config: &'a Config,
    codes: &'a Codes,
    line: u32,
    /// Column of the block's first word (for errors of the block as a whole).
    first_col: u32,
    /// The modal state as this block leaves it.
    s: ModalState,
    /// The machine state, copied on the first change.
    m: Cow<'a, MachineState>,
    out: &'a mut Vec<Move>,
    warnings: &'a mut Vec<Warning>,
    /// A NURBS definition this block starts.
    nurbs: Option<NurbsBuild>,
    /// The motion mode after this block's motion code.
    motion_after: Motion,
    /// The block moves the machine (axis words, or an arc/NURBS code).
    moves: bool,
    /// mm per program unit, after the units step.
    unit: f64,
    /// S changed the speed.
    speed_changed: bool,
}

impl Exec<'_> {
    fn at(&self, col: u32, kind: ErrorKind) -> Error {
        Error::new(self.line, col, kind)
    }

    /// The order of execution (RS274NGC 3, section 3.8; LinuxCNC's
    /// `execute_block`, `convert_m` and `convert_g`).
    fn run(&mut self) -> Result<(), Error> {
        self.check_words()?;
        self.feed_mode();
        self.feed_rate()?;
        self.spindle_speed()?;
        self.tool_select()?;
        self.tool_change();
        self.spindle();
        self.coolant();
        self.dwell()?;
        self.set_plane();
        self.length_units();
        self.cutter_compensation();
        self.tool_length_offset()?;
        self.coordinate_system();
        self.control_mode()?;
        self.distance_mode();
        self.modal_0()?;
        self.motion()?;
        self.stop();
        Ok(())
    }

    /// Before any step: which code reads the axis words and each value word.
    /// Every value word must have a reader, P only one.
    fn check_words(&mut self) -> Result<(), Error> {
        let codes = self.codes;
        let first_col = self.first_col;
        let nonmodal = codes.g(group::MODAL_0);
        let explicit_motion = codes.g(group::MOTION);
        self.motion_after = match explicit_motion {
            Some(G_0) => Motion::Rapid,
            Some(G_1) => Motion::Linear,
            Some(G_2) => Motion::ArcCw,
            Some(G_3) => Motion::ArcCcw,
            Some(G_6_2) => Motion::NurbsG62,
            Some(G_5_2) => Motion::NurbsG52,
            Some(G_5_3) => {
                let col = codes.g_column(group::MOTION, first_col);
                return Err(self.at(col, ErrorKind::NurbsG53WithoutG52));
            }
            Some(G_80) => Motion::None,
            _ => self.s.motion,
        };
        let motion_after = self.motion_after;
        let g92 = nonmodal == Some(G_92);
        if g92 && explicit_motion.is_some() && codes.has_axis() {
            let col = codes.first_axis_column().unwrap_or(first_col);
            return Err(self.at(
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
                return Err(self.at(col, ErrorKind::UnsupportedAxis { letter }));
            }
        }
        self.moves = !g92
            && (codes.has_axis()
                || matches!(
                    explicit_motion,
                    Some(G_2) | Some(G_3) | Some(G_6_2) | Some(G_5_2)
                ));
        if codes.has_axis() && !g92 && motion_after == Motion::None {
            let col = codes.first_axis_column().unwrap_or(first_col);
            return Err(self.at(
                col,
                ErrorKind::AxisWordsWithoutMotion {
                    mode: Motion::None.name(),
                },
            ));
        }
        let moves = self.moves;
        let arc = moves && matches!(motion_after, Motion::ArcCw | Motion::ArcCcw);
        let g62 = moves && motion_after == Motion::NurbsG62;
        let g52 = moves && motion_after == Motion::NurbsG52;
        let dwell = nonmodal == Some(G_4);
        let g64 = codes.g(group::CONTROL_MODE) == Some(G_64);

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
                    return Err(self.at(
                        col,
                        ErrorKind::UnusedWord {
                            letter: 'P',
                            hint: " (P is read by G4, G2/G3, G64, G06.2 and G5.2)",
                        },
                    ));
                }
                1 => {}
                _ => {
                    return Err(self.at(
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
                Some((_, col)) => Err(self.at(col, ErrorKind::UnusedWord { letter, hint })),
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
        if codes.g(group::TOOL_LENGTH) != Some(G_43) {
            unused('H', " (H is read by G43)")?;
        }
        unused(
            'D',
            " (D is a cutter compensation number; cutter compensation is not supported)",
        )?;
        unused('E', "")?;
        Ok(())
    }

    /// Step: feed rate mode (G93, G94). A change clears F.
    fn feed_mode(&mut self) {
        if let Some(code) = self.codes.g(group::FEED_MODE) {
            let inverse = code == G_93;
            if inverse != self.s.inverse_time {
                self.s.inverse_time = inverse;
                self.s.feed = None;
            }
        }
    }

    /// Step: set feed rate (F).
    fn feed_rate(&mut self) -> Result<(), Error> {
        if let Some((f, col)) = self.codes.get('F') {
            if f < 0.0 {
                return Err(self.at(
                    col,
                    ErrorKind::NegativeValue {
                        letter: 'F',
                        value: f,
                    },
                ));
            }
            self.s.feed = Some(f);
        }
        Ok(())
    }

    /// Step: set spindle speed (S).
    fn spindle_speed(&mut self) -> Result<(), Error> {
        if let Some((rpm, col)) = self.codes.get('S') {
            if rpm < 0.0 {
                return Err(self.at(
                    col,
                    ErrorKind::NegativeValue {
                        letter: 'S',
                        value: rpm,
                    },
                ));
            }
            self.speed_changed = rpm != self.s.speed_rpm;
            self.s.speed_rpm = rpm;
        }
        Ok(())
    }

    /// Step: select tool (T).
    fn tool_select(&mut self) -> Result<(), Error> {
        if let Some((t, col)) = self.codes.get('T') {
            let tool = whole(t).ok_or_else(|| {
                self.at(
                    col,
                    ErrorKind::BadInteger {
                        letter: 'T',
                        expected: "a tool number (a whole number, 0 or more)",
                        value: t,
                    },
                )
            })?;
            self.m.to_mut().selected_tool = tool;
        }
        Ok(())
    }

    /// Step: change tool (M6): the selected tool goes in the spindle.
    fn tool_change(&mut self) {
        if self.codes.m(m_group::TOOL_CHANGE) == Some(M_6) {
            let m = self.m.to_mut();
            m.tool_in_spindle = m.selected_tool;
            let tool = m.tool_in_spindle;
            self.out.push(Move {
                line: self.line,
                kind: MoveKind::ToolChange { tool },
            });
        }
    }

    /// Step: spindle on or off (M3, M4, M5); a new S while it turns emits the
    /// new speed.
    fn spindle(&mut self) {
        let s = &mut self.s;
        let code = self.codes.m(m_group::SPINDLE);
        match code {
            Some(M_3) => s.spindle = Spindle::Clockwise { rpm: s.speed_rpm },
            Some(M_4) => s.spindle = Spindle::CounterClockwise { rpm: s.speed_rpm },
            Some(_) => s.spindle = Spindle::Off,
            None if self.speed_changed => {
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
        if code.is_some() || (self.speed_changed && s.spindle != Spindle::Off) {
            self.out.push(Move {
                line: self.line,
                kind: MoveKind::Spindle(s.spindle),
            });
        }
    }

    /// Step: coolant (M7, M8, M9).
    fn coolant(&mut self) {
        if let Some(code) = self.codes.m(m_group::COOLANT) {
            let s = &mut self.s;
            if code == M_9 {
                s.mist = false;
                s.flood = false;
            }
            s.mist |= self.codes.mist_on.is_some();
            s.flood |= self.codes.flood_on.is_some();
            self.out.push(Move {
                line: self.line,
                kind: MoveKind::Coolant {
                    mist: s.mist,
                    flood: s.flood,
                },
            });
        }
    }

    /// Step: dwell (G4 P seconds).
    fn dwell(&mut self) -> Result<(), Error> {
        if self.codes.g(group::MODAL_0) != Some(G_4) {
            return Ok(());
        }
        let col = self.codes.g_column(group::MODAL_0, self.first_col);
        let (p, pcol) = self
            .codes
            .get('P')
            .ok_or_else(|| self.at(col, ErrorKind::DwellNoTime))?;
        if p < 0.0 {
            return Err(self.at(
                pcol,
                ErrorKind::NegativeValue {
                    letter: 'P',
                    value: p,
                },
            ));
        }
        self.out.push(Move {
            line: self.line,
            kind: MoveKind::Dwell { seconds: p },
        });
        Ok(())
    }

    /// Step: set active plane (G17, G18, G19).
    fn set_plane(&mut self) {
        if let Some(code) = self.codes.g(group::PLANE) {
            self.s.plane = match code {
                G_17 => Plane::XY,
                G_18 => Plane::ZX,
                _ => Plane::YZ,
            };
        }
    }

    /// Step: length units (G20, G21). A change of units clears F unless the
    /// block sets it.
    fn length_units(&mut self) {
        if let Some(code) = self.codes.g(group::UNITS) {
            let inches = code == G_20;
            if inches != self.s.inches && !self.codes.has('F') {
                self.s.feed = None;
            }
            self.s.inches = inches;
        }
        self.unit = if self.s.inches { MM_PER_INCH } else { 1.0 };
    }

    /// Step: cutter radius compensation (G40 is the only mode; G41/G42 were
    /// refused when the words were sorted).
    fn cutter_compensation(&mut self) {}

    /// Step: tool length offset (G43 [H], G49).
    fn tool_length_offset(&mut self) -> Result<(), Error> {
        match self.codes.g(group::TOOL_LENGTH) {
            Some(G_43) => {
                let h = match self.codes.get('H') {
                    Some((h, col)) => whole(h).ok_or_else(|| {
                        self.at(
                            col,
                            ErrorKind::BadInteger {
                                letter: 'H',
                                expected: "a tool number (a whole number, 0 or more)",
                                value: h,
                            },
                        )
                    })?,
                    None => self.m.tool_in_spindle,
                };
                let col = self.codes.get('H').map_or_else(
                    || self.codes.g_column(group::TOOL_LENGTH, self.first_col),
                    |(_, c)| c,
                );
                let length = if h == 0 {
                    0.0
                } else {
                    self.m.tools.length_mm(h).ok_or_else(|| {
                        self.at(
                            col,
                            ErrorKind::UnknownTool {
                                reason: format!("G43: tool {h} has no length in the tool table"),
                            },
                        )
                    })?
                };
                let m = self.m.to_mut();
                m.tool_offset = Position::default();
                m.tool_offset.0[2] = length;
            }
            Some(_) if self.m.tool_offset != Position::default() => {
                self.m.to_mut().tool_offset = Position::default();
            }
            _ => {}
        }
        Ok(())
    }

    /// Step: coordinate system selection (G54 ... G59).
    fn coordinate_system(&mut self) {
        if let Some(code) = self.codes.g(group::COORD_SYSTEM) {
            let system = usize::from((code.x10() - G_54.x10()) / 10);
            if system != self.m.coordinate_system {
                self.m.to_mut().coordinate_system = system;
            }
        }
    }

    /// Step: path control mode (G61, G61.1, G64 [P] [Q]).
    fn control_mode(&mut self) -> Result<(), Error> {
        match self.codes.g(group::CONTROL_MODE) {
            Some(G_61) | Some(G_61_1) => self.s.path = PathControl::ExactStop,
            Some(_) => {
                let tolerance_mm = match self.codes.get('P') {
                    Some((p, col)) if p < 0.0 => {
                        return Err(self.at(
                            col,
                            ErrorKind::NegativeValue {
                                letter: 'P',
                                value: p,
                            },
                        ));
                    }
                    Some((p, _)) => Some(p * self.unit),
                    None => None,
                };
                self.s.path = PathControl::Blend { tolerance_mm };
                if let Some((q, col)) = self.codes.get('Q') {
                    self.warnings.push(Warning {
                        line: self.line,
                        column: col,
                        kind: WarningKind::G64QIgnored { value: q },
                    });
                }
            }
            None => {}
        }
        Ok(())
    }

    /// Step: distance modes (G90, G91; G90.1, G91.1).
    fn distance_mode(&mut self) {
        if let Some(code) = self.codes.g(group::DISTANCE) {
            self.s.absolute = code == G_90;
        }
        if let Some(code) = self.codes.g(group::ARC_DISTANCE) {
            self.s.arc_absolute = code == G_90_1;
        }
    }

    /// Step: the non-modal codes that change offsets (G92, G92.1).
    fn modal_0(&mut self) -> Result<(), Error> {
        match self.codes.g(group::MODAL_0) {
            Some(G_92) => self.set_axis_offsets(),
            Some(G_92_1) => {
                let m = self.m.to_mut();
                m.g92_offset = Position::default();
                m.g92_applied = false;
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// G92: offsets so that the current point has the axis words' coordinates.
    fn set_axis_offsets(&mut self) -> Result<(), Error> {
        if !self.codes.has_axis() {
            let col = self.codes.g_column(group::MODAL_0, self.first_col);
            return Err(self.at(col, ErrorKind::G92NoAxes));
        }
        let (unit, position, codes) = (self.unit, self.s.position, self.codes);
        let m = self.m.to_mut();
        let mut g92 = m.g92_in_effect();
        let work = m.coordinate_systems[m.coordinate_system];
        for (axis, &letter) in AXES.iter().enumerate() {
            if let Some((v, _)) = codes.get(letter) {
                let v = if axis < 3 { v * unit } else { v };
                g92.0[axis] = position.0[axis] - work.0[axis] - m.tool_offset.0[axis] - v;
            }
        }
        m.g92_offset = g92;
        m.g92_applied = true;
        Ok(())
    }

    /// Step: motion (G0 G1 G2 G3, the NURBS codes), as modified by G53.
    fn motion(&mut self) -> Result<(), Error> {
        if self.codes.g(group::MOTION).is_some() {
            self.s.motion = self.motion_after;
        }
        let g53 = self.codes.g(group::MODAL_0) == Some(G_53);
        if g53 && !(self.moves && matches!(self.s.motion, Motion::Rapid | Motion::Linear)) {
            let col = self.codes.g_column(group::MODAL_0, self.first_col);
            return Err(self.at(col, ErrorKind::G53WithoutLinear));
        }
        if !self.moves {
            return Ok(());
        }
        let motion_col = self.codes.g_column(group::MOTION, self.first_col);
        match self.s.motion {
            Motion::Rapid | Motion::Linear => self.straight(g53, motion_col),
            Motion::ArcCw | Motion::ArcCcw => self.arc_move(motion_col),
            Motion::NurbsG62 | Motion::NurbsG52 => self.nurbs_start(motion_col),
            Motion::None => Ok(()),
        }
    }

    /// G0 / G1 to the axis words' point (machine coordinates with G53).
    fn straight(&mut self, g53: bool, motion_col: u32) -> Result<(), Error> {
        let from = self.s.position;
        let to = self.target(g53);
        let geometry = Linear { from, to };
        let kind = if self.s.motion == Motion::Rapid {
            MoveKind::Rapid(geometry)
        } else {
            let length = line_length(&from, &to);
            let feed_mm_s = self.feed(length, "G1", motion_col)?;
            MoveKind::Line {
                geometry,
                feed_mm_s,
                path: self.s.path,
            }
        };
        self.out.push(Move {
            line: self.line,
            kind,
        });
        self.s.position = to;
        Ok(())
    }

    /// G2 / G3.
    fn arc_move(&mut self, motion_col: u32) -> Result<(), Error> {
        let to = self.target(false);
        let (geometry, length) = self.arc(to, motion_col)?;
        let name = if self.s.motion == Motion::ArcCw {
            "G2"
        } else {
            "G3"
        };
        let feed_mm_s = self.feed(length, name, motion_col)?;
        self.out.push(Move {
            line: self.line,
            kind: MoveKind::Arc {
                geometry,
                feed_mm_s,
                path: self.s.path,
            },
        });
        self.s.position = to;
        Ok(())
    }

    /// Step: stop (M0, M1, M2, M30).
    fn stop(&mut self) {
        let Some(code) = self.codes.m(m_group::STOP) else {
            return;
        };
        let kind = match code {
            M_0 => MoveKind::Pause { optional: false },
            M_1 => MoveKind::Pause { optional: true },
            _ => {
                self.s.ended = Some(if code == M_2 { "M2" } else { "M30" });
                MoveKind::End
            }
        };
        self.out.push(Move {
            line: self.line,
            kind,
        });
    }

    /// The machine position the axis words of this block ask for.
    fn target(&self, machine: bool) -> Position {
        let s = &self.s;
        let mut to = s.position;
        for (axis, &letter) in AXES.iter().enumerate() {
            if let Some((v, _)) = self.codes.get(letter) {
                let v = if axis < 3 { v * self.unit } else { v };
                to.0[axis] = if machine {
                    v
                } else if s.absolute {
                    v + self.m.offset(axis)
                } else {
                    s.position.0[axis] + v
                };
            }
        }
        to
    }

    /// Feed (mm/s) of a feed move of `length` (mm, or degrees for a
    /// rotary-only move). In G93 the block's F gives the move's time.
    fn feed(&mut self, length: f64, motion: &'static str, col: u32) -> Result<f64, Error> {
        if self.s.inverse_time {
            let (f, fcol) = self
                .codes
                .get('F')
                .ok_or_else(|| self.at(col, ErrorKind::InverseTimeNoF))?;
            if f == 0.0 {
                return Err(self.at(fcol, ErrorKind::ZeroFeedRate { motion }));
            }
            self.s.feed = None;
            return Ok(length * f / 60.0);
        }
        match self.s.feed {
            None => Err(self.at(col, ErrorKind::NoFeedRate { motion })),
            Some(0.0) => {
                let col = self.codes.get('F').map_or(col, |(_, c)| c);
                Err(self.at(col, ErrorKind::ZeroFeedRate { motion }))
            }
            Some(f) => Ok(f * self.unit / 60.0),
        }
    }

    /// A G2/G3 move to `to`, and its length (for G93).
    fn arc(&self, to: Position, col: u32) -> Result<(ArcMove, f64), Error> {
        let (s, codes, unit) = (&self.s, self.codes, self.unit);
        let at = |col: u32, kind: ErrorKind| self.at(col, kind);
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
                (ia + self.m.offset(a), ib + self.m.offset(b))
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
