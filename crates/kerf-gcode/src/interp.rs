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
//! step ([`Exec::run`]): spindle speed mode, feed mode, F, S, T, I/O (M62-M68),
//! M6, spindle, modal state (M70-M73), coolant, dwell, plane, units, cutter
//! compensation, tool length, work offset, path control, distance mode, retract
//! mode, the non-modal codes (G10, G28, G30, G52, G92), motion, stop.
//!
//! What outlives a program (work offsets, G92, G28/G30, tools, probe) is the
//! [`MachineState`]; the rest of the modal state is [`ModalState`]. Canned
//! cycles are in [`cycles`], cutter radius compensation in [`comp`] (it holds
//! back the last move until the next one shows how the corner joins, as
//! LinuxCNC's does), the non-modal offset codes in [`offsets`].

pub mod codes;
mod comp;
mod cycles;
pub mod machine;
mod nurbs;
mod offsets;
pub mod state_file;

use std::ops::Deref;

use crate::block::Block;
use crate::canonical::{
    ArcMove, Input, IoCommand, Linear, Move, MoveKind, PathControl, Plane, Position, ProbeMode,
    Spindle, WaitMode,
};
use crate::error::{Error, ErrorKind, Warning, WarningKind};

use codes::*;
use comp::CompQueue;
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
    /// Tools missing from the tool table are taken as zero length and
    /// diameter, with warning W0005, instead of error E0219. For `kerf check`
    /// without a machine: it cannot know the tools; a run must.
    pub lenient_tools: bool,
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
    /// Most moves one block may expand to (canned cycles with L repeats and
    /// small pecks; keeps memory bounded).
    pub max_block_moves: usize,
    /// The spindle's top speed, rpm: G96 never asks more (LinuxCNC clamps by
    /// the spindle's MAX_FORWARD_VELOCITY), so G96 at X0 without D turns at it.
    pub max_spindle_rpm: f64,
    /// The machine's travel per axis (X Y Z mm, A B C degrees; None: no
    /// limit): every move must stay inside (E0233), arcs and NURBS along their
    /// whole path. Set from the machine's config by the CLI and the daemon.
    pub travel: [Option<[f64; 2]>; 6],
    /// G73 and G83 retract after each peck (LinuxCNC's G73_PECK_CLEARANCE
    /// and G83_PECK_CLEARANCE, documented default 0.010 inch = 0.254 mm), in
    /// mm; a block's D overrides it (LinuxCNC 2.10).
    pub peck_clearance_mm: f64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            initial_position: Position::default(),
            machine: MachineState::default(),
            lenient_tools: false,
            skip_deleted_blocks: false,
            arc_radius_tolerance_mm: 0.02 * std::f64::consts::SQRT_2,
            arc_short_radius_tolerance_mm: 0.00005 * MM_PER_INCH,
            nurbs_start_tolerance_mm: 0.001,
            max_nurbs_points: 100_000,
            max_block_moves: 1_000_000,
            travel: [None; 6],
            max_spindle_rpm: 24_000.0,
            peck_clearance_mm: 0.010 * MM_PER_INCH,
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
    /// G38.2 ... G38.5.
    Probe(GCode),
    /// A canned cycle: G73, G74, G81 ... G89.
    Cycle(GCode),
}

impl Motion {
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
            Motion::Probe(c) | Motion::Cycle(c) => c,
        }
    }

    fn of(code: GCode) -> Option<Motion> {
        Some(match code {
            G_0 => Motion::Rapid,
            G_1 => Motion::Linear,
            G_2 => Motion::ArcCw,
            G_3 => Motion::ArcCcw,
            G_6_2 => Motion::NurbsG62,
            G_5_2 => Motion::NurbsG52,
            G_80 => Motion::None,
            G_38_2 | G_38_3 | G_38_4 | G_38_5 => Motion::Probe(code),
            G_73 | G_74 | G_81 | G_82 | G_83 | G_84 | G_85 | G_86 | G_87 | G_88 | G_89 => {
                Motion::Cycle(code)
            }
            _ => return None,
        })
    }
}

/// Feed rate mode (modal group 5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FeedMode {
    /// G94: F in units per minute.
    #[default]
    UnitsPerMinute,
    /// G93: F is 1/minutes, on every feed move.
    InverseTime,
    /// G95: F in units per spindle revolution.
    UnitsPerRevolution,
}

/// Spindle speed mode (modal group 14).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum SpindleMode {
    /// G97: S is rpm.
    #[default]
    Rpm,
    /// G96: S is the surface speed (m/min in G21, ft/min in G20), at most
    /// `max_rpm` (G96 D; infinite without).
    SurfaceSpeed { max_rpm: f64 },
}

/// Where a canned cycle retracts to (modal group 10).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RetractMode {
    /// G98: to the height before the cycle, if above R.
    OldZ,
    /// G99: to the R plane (LinuxCNC's interpreter starts in G99).
    #[default]
    RPlane,
}

/// Which side of the path the tool runs on (G41, G42), or G40.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CompSide {
    #[default]
    Off,
    Left,
    Right,
}

/// What canned cycles remember between blocks (LinuxCNC's `cycle_*`), as
/// programmed (program units; in G91, R and Z are increments).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct CycleMemory {
    r: f64,
    z: f64,
    p: f64,
    q: f64,
    i: f64,
    j: f64,
    k: f64,
    /// The normal axis' machine coordinate when the cycles began (G98's
    /// return height); None after any other motion.
    initial_mm: Option<f64>,
}

/// Cutter compensation between blocks (LinuxCNC's `cutter_comp_*` and
/// `program_x` ...).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct CompState {
    pub(crate) side: CompSide,
    /// Tool radius (mm), positive.
    pub(crate) radius_mm: f64,
    /// The next move enters compensation.
    pub(crate) first_move: bool,
    /// The programmed (uncompensated) point, machine coordinates.
    pub(crate) programmed: Position,
    /// The move after G40 must be straight.
    pub(crate) arc_not_allowed: bool,
    /// After G40: axes the next move leaves out stay at the programmed point.
    pub(crate) exiting: bool,
}

/// The modal state after the last accepted block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalState {
    /// Machine position (mm, degrees) of X Y Z A B C: where the tool is after
    /// the last move (with cutter compensation, the compensated point of the
    /// last move generated, which the next block may still move).
    pub position: Position,
    pub motion: Motion,
    pub plane: Plane,
    /// G90 (true) or G91.
    pub absolute: bool,
    /// G90.1 (true) or G91.1 (the default): centre offsets I J K absolute.
    pub arc_absolute: bool,
    /// G20 (true) or G21.
    pub inches: bool,
    pub feed_mode: FeedMode,
    /// F in the program's units (per minute, per revolution, or 1/minutes in
    /// G93); None until programmed, after G93's moves and after G94/G95.
    /// A change of units converts it (the feed itself is kept).
    pub feed: Option<f64>,
    /// S: rpm (G97) or surface speed (G96).
    pub speed_rpm: f64,
    pub spindle_mode: SpindleMode,
    pub spindle: Spindle,
    pub mist: bool,
    pub flood: bool,
    pub path: PathControl,
    pub retract: RetractMode,
    /// The last tool length code: G43, G43.1, G43.2 or G49.
    pub tool_length: GCode,
    /// Cutter compensation side (G40 G41 G42).
    pub comp_side: CompSide,
    /// Set by M2, M30 or a closing `%`.
    pub ended: Option<&'static str>,
}

/// What canned cycles and cutter compensation carry between blocks: kept
/// apart from [`ModalState`] (and copied only by the blocks that change it)
/// so a plain move copies less.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Extra {
    pub(crate) cycle: CycleMemory,
    pub(crate) comp: CompState,
}

impl ModalState {
    /// The feed in mm per minute (or 1/minute in G93), if programmed.
    pub fn feed_mm_min(&self) -> Option<f64> {
        let unit = if self.inches { MM_PER_INCH } else { 1.0 };
        match self.feed_mode {
            FeedMode::InverseTime => self.feed,
            _ => self.feed.map(|f| f * unit),
        }
    }
}

/// A modal state saved by M70 or M73 (LinuxCNC's `sub_context`).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SavedContext {
    level: usize,
    state: ModalState,
    coordinate_system: usize,
    g92_applied: bool,
    /// M73: restored when the subroutine returns.
    auto_restore: bool,
}

/// The interpreter. See the module documentation.
#[derive(Debug, Clone)]
pub struct Interpreter {
    config: Config,
    state: ModalState,
    extra: Extra,
    machine: MachineState,
    nurbs: Option<NurbsBuild>,
    comp: CompQueue,
    contexts: Vec<SavedContext>,
    call_level: usize,
    warnings: Vec<Warning>,
    /// The words of the block being executed, in a buffer kept between
    /// blocks (taken out while a block runs; see [`Codes`]).
    codes: Option<Box<Codes>>,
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
            feed_mode: FeedMode::UnitsPerMinute,
            feed: None,
            speed_rpm: 0.0,
            spindle_mode: SpindleMode::Rpm,
            spindle: Spindle::Off,
            mist: false,
            flood: false,
            path: PathControl::default(),
            retract: RetractMode::RPlane,
            tool_length: if config.machine.tool_offset == Position::default() {
                G_49
            } else {
                G_43
            },
            comp_side: CompSide::Off,
            ended: None,
        };
        let extra = Extra {
            cycle: CycleMemory::default(),
            comp: CompState {
                first_move: true,
                ..CompState::default()
            },
        };
        Self {
            machine: config.machine.clone(),
            config,
            state,
            extra,
            nurbs: None,
            comp: CompQueue::default(),
            contexts: Vec::new(),
            call_level: 0,
            warnings: Vec::new(),
            codes: None,
            started: false,
            warned_after_end: false,
        }
    }

    #[inline]
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// The modal state after the last accepted block.
    #[inline]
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

    /// Moves held back by cutter compensation (the last compensated move
    /// waits for the next one, which decides its end point). They come out
    /// with a later block, with G40, M2/M30 or `%`.
    pub fn held_moves(&self) -> usize {
        self.comp.len()
    }

    /// Tells the interpreter the machine is now at `position` (after a jog,
    /// homing or a stop that did not reach the programmed end), keeping every
    /// other modal setting. An open NURBS definition is dropped: its start is
    /// no longer where the tool is.
    pub fn set_position(&mut self, position: Position) {
        self.state.position = position;
        self.extra.comp.programmed = position;
        if self.nurbs.take().is_some() {
            self.state.motion = Motion::None;
        }
    }

    /// Where the last probe move (G38.x) ended: `trip` is the machine position
    /// where the probe input changed (None: it did not), `rest` where the
    /// machine came to rest. Sets `#5061`-`#5070` (in the work coordinates and
    /// units of now, as LinuxCNC does) and the position. Without this call
    /// the interpreter assumes the probe tripped at the end point.
    pub fn probe_result(&mut self, trip: Option<Position>, rest: Position) {
        let at = trip.unwrap_or(rest);
        let unit = if self.state.inches { MM_PER_INCH } else { 1.0 };
        let program = Position(std::array::from_fn(|i| {
            let v = at.0[i] - self.machine.offset(i);
            if i < 3 { v / unit } else { v }
        }));
        self.machine.probe = machine::ProbeResult {
            machine: at,
            program,
            tripped: trip.is_some(),
        };
        self.set_position(rest);
    }

    /// The value an M66 read (`#5399`; -1 on a timeout).
    pub fn input_result(&mut self, value: f64) {
        self.machine.input_value = value;
    }

    /// A subroutine call begins (for the O-word layer): M73 contexts saved
    /// from now on are restored when it returns.
    pub fn enter_subroutine(&mut self) {
        self.call_level += 1;
    }

    /// The subroutine returns: an M73 context saved at its level is restored
    /// (its spindle and coolant moves go to `out`), an M70 context dropped.
    pub fn leave_subroutine(&mut self, line: u32, out: &mut Vec<Move>) {
        let level = self.call_level;
        if let Some(i) = self.contexts.iter().rposition(|c| c.level == level) {
            let saved = self.contexts.remove(i);
            if saved.auto_restore {
                let mut s = self.state;
                let mut m = Staged::new(&self.machine);
                restore_context(&saved, &mut s, &mut m, line, out);
                let m = m.changed();
                self.state = s;
                if let Some(m) = m {
                    self.machine = *m;
                }
            }
        }
        self.contexts.retain(|c| c.level < level);
        self.call_level = level.saturating_sub(1);
    }

    /// Warnings of the blocks accepted since the last call.
    pub fn take_warnings(&mut self) -> std::vec::Drain<'_, Warning> {
        self.warnings.drain(..)
    }

    /// True when [`take_warnings`](Self::take_warnings) has something (a
    /// check cheaper than draining nothing, once per block).
    #[inline]
    pub fn has_warnings(&self) -> bool {
        !self.warnings.is_empty()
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
                self.comp.flush_into(out);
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

    /// Ends the program: an open NURBS definition is an error, and so are
    /// moves still held by cutter compensation (the program must turn it off
    /// with G40, or end with M2, M30 or `%`).
    pub fn finish(&mut self) -> Result<(), Error> {
        if let Some(b) = self.nurbs.take() {
            let missing = b.missing_text();
            self.state.motion = Motion::None;
            return Err(Error::new(
                b.start_line,
                b.start_column,
                ErrorKind::NurbsUnterminated { missing },
            ));
        }
        if let Some(line) = self.comp.first_line() {
            self.comp = CompQueue::default();
            return Err(Error::new(
                line,
                1,
                ErrorKind::CutterComp {
                    reason: "still on at the end of the program: the move of this line is held until the next one; program G40 (or end with M2/M30)".into(),
                },
            ));
        }
        Ok(())
    }

    /// One block: its words sorted, then the steps of [`Exec::run`] on a copy
    /// of the state, committed only if every step succeeds.
    fn execute(&mut self, block: &Block, out: &mut Vec<Move>) -> Result<(), Error> {
        let mut codes = self.codes.take().unwrap_or_default();
        let result = self.execute_sorted(block, &mut codes, out);
        self.codes = Some(codes);
        result
    }

    #[inline]
    fn execute_sorted(
        &mut self,
        block: &Block,
        codes: &mut Codes,
        out: &mut Vec<Move>,
    ) -> Result<(), Error> {
        sort_words(block, codes)?;
        if self.nurbs.is_some() {
            return self.nurbs_continue(block, codes, out);
        }
        if self.plain_straight(block, codes, out) {
            return Ok(());
        }
        self.execute_steps(block, codes, out)
    }

    /// The common block of CAM output, `G1 X.. Y.. Z.. F..` (or G0, or the
    /// axis words alone in G0/G1): the same result as [`Exec::run`] with less
    /// work. False (nothing done) for anything else, errors included.
    #[inline(never)]
    fn plain_straight(&mut self, block: &Block, codes: &Codes, out: &mut Vec<Move>) -> bool {
        const PLAIN: u32 = letter_bits(b"XYZABCF");
        let s = &self.state;
        if codes.has_g_besides(group::MOTION) {
            return false;
        }
        let motion = codes.g[group::MOTION];
        let rapid = match motion.map(|(c, _)| c) {
            Some(G_0) => true,
            Some(G_1) => false,
            None if s.motion == Motion::Rapid => true,
            None if s.motion == Motion::Linear => false,
            _ => return false,
        };
        if codes.has_m()
            || !codes.has_axis()
            || codes.has_any(!PLAIN)
            || s.feed_mode != FeedMode::UnitsPerMinute
            || s.comp_side != CompSide::Off
            || self.extra.comp.exiting
            || self.extra.cycle.initial_mm.is_some()
            || !self.comp.is_empty()
            || self.config.travel.iter().any(Option::is_some)
        {
            return false;
        }
        let feed = match codes.get('F') {
            Some((f, _)) if f < 0.0 => return false,
            Some((f, _)) => Some(f),
            None => s.feed,
        };
        if !rapid && !feed.is_some_and(|f| f > 0.0) {
            return false;
        }
        let unit = if s.inches { MM_PER_INCH } else { 1.0 };
        let from = s.position;
        let mut to = from;
        for (axis, &letter) in AXES.iter().enumerate() {
            if let Some((v, _)) = codes.get(letter) {
                let v = if axis < 3 { v * unit } else { v };
                to.0[axis] = if s.absolute {
                    v + self.machine.offset(axis)
                } else {
                    from.0[axis] + v
                };
            }
        }
        let geometry = Linear { from, to };
        let kind = if rapid {
            MoveKind::Rapid(geometry)
        } else {
            MoveKind::Line {
                geometry,
                feed_mm_s: feed.unwrap_or(0.0) * unit / 60.0,
                path: s.path,
            }
        };
        push_in_place(
            out,
            Move {
                line: block.line,
                kind,
            },
        );
        let s = &mut self.state;
        s.feed = feed;
        s.position = to;
        s.motion = if rapid { Motion::Rapid } else { Motion::Linear };
        true
    }

    /// A block through every step of the order of execution.
    fn execute_steps(
        &mut self,
        block: &Block,
        codes: &Codes,
        out: &mut Vec<Move>,
    ) -> Result<(), Error> {
        let saved = self.state;
        let mut x = Exec {
            config: &self.config,
            codes,
            line: block.line,
            first_col: block.words.first().map_or(1, |w| w.column),
            s: &mut self.state,
            x: Staged::new(&self.extra),
            m: Staged::new(&self.machine),
            q: Staged::new(&self.comp),
            contexts: Staged::new(&self.contexts),
            call_level: self.call_level,
            out,
            warnings: &mut self.warnings,
            nurbs: None,
            motion_after: Motion::None,
            moves: false,
            unit: 1.0,
            speed_changed: false,
            start_moves: 0,
        };
        x.start_moves = x.out.len();
        let start = x.start_moves;
        if let Err(e) = x.run() {
            self.state = saved;
            return Err(e);
        }
        let Exec {
            x: extra,
            m,
            q,
            contexts,
            nurbs,
            ..
        } = x;
        let (extra, machine, queue, contexts) = (
            extra.changed(),
            m.changed(),
            q.changed(),
            contexts.changed(),
        );
        if self.config.travel.iter().any(Option::is_some) {
            for mv in &out[start..] {
                if let Err(e) = check_travel(
                    &self.config.travel,
                    mv,
                    block.words.first().map_or(1, |w| w.column),
                ) {
                    self.state = saved;
                    return Err(e);
                }
            }
        }
        if let Some(e) = extra {
            self.extra = *e;
        }
        if let Some(m) = machine {
            self.machine = *m;
        }
        if let Some(q) = queue {
            self.comp = *q;
        }
        if let Some(c) = contexts {
            self.contexts = *c;
        }
        if nurbs.is_some() {
            self.nurbs = nurbs.map(|b| *b);
        }
        Ok(())
    }
}

/// `out.push(mv)`, with the move written straight into the vector's spare
/// capacity: `Vec::push` is not inlined here, so the move, built on the
/// stack, was copied into place by `memcpy` (176 bytes, read back in wider
/// pieces than it was written: a store-forwarding stall on every block of
/// the straight-line path; docs/performance.md).
#[inline(always)]
fn push_in_place(out: &mut Vec<Move>, mv: Move) {
    out.reserve(1);
    let len = out.len();
    out.spare_capacity_mut()[0].write(mv);
    // SAFETY: `reserve` made room for one more, and the slot at `len` (the
    // first of the spare capacity) has just been initialised.
    unsafe { out.set_len(len + 1) };
}

/// Restores a saved modal context (M72, or M73 on return), emitting the
/// spindle and coolant moves that change (LinuxCNC's `restore_settings`:
/// units first, then F, S, plane, distance modes, feed mode, coordinate
/// system, tool length code, retract mode, spindle mode, G92 applied, path
/// control, spindle and coolant; never the motion mode).
fn restore_context(
    saved: &SavedContext,
    s: &mut ModalState,
    m: &mut Staged<'_, MachineState>,
    line: u32,
    out: &mut Vec<Move>,
) {
    let old = *s;
    *s = saved.state;
    s.position = old.position;
    s.motion = old.motion;
    s.comp_side = old.comp_side;
    s.ended = old.ended;
    if m.coordinate_system != saved.coordinate_system || m.g92_applied != saved.g92_applied {
        let m = m.to_mut();
        m.coordinate_system = saved.coordinate_system;
        m.g92_applied = saved.g92_applied;
    }
    if s.tool_length != old.tool_length {
        match s.tool_length {
            G_49 => m.to_mut().tool_offset = Position::default(),
            // G43 restored applies the tool in the spindle, as LinuxCNC's
            // regenerated "G43" does.
            G_43 => {
                let offset = m.spindle_tool().map(|t| t.offset).unwrap_or_default();
                m.to_mut().tool_offset = offset;
            }
            _ => {}
        }
    }
    if s.spindle != old.spindle {
        out.push(Move {
            line,
            kind: MoveKind::Spindle(s.spindle),
        });
    }
    if s.mist != old.mist || s.flood != old.flood {
        out.push(Move {
            line,
            kind: MoveKind::Coolant {
                mist: s.mist,
                flood: s.flood,
            },
        });
    }
}

/// Copy on write, boxed: the base until the first change, then an owned copy
/// (a `Cow` of the machine state would move its whole size around with every
/// block).
pub(crate) struct Staged<'a, T: Clone> {
    base: &'a T,
    owned: Option<Box<T>>,
}

impl<'a, T: Clone> Staged<'a, T> {
    fn new(base: &'a T) -> Self {
        Self { base, owned: None }
    }

    fn to_mut(&mut self) -> &mut T {
        let base = self.base;
        self.owned.get_or_insert_with(|| Box::new(base.clone()))
    }

    /// The changed value, if it was changed.
    fn changed(self) -> Option<Box<T>> {
        self.owned
    }
}

impl<T: Clone> Deref for Staged<'_, T> {
    type Target = T;
    #[inline]
    fn deref(&self) -> &T {
        self.owned.as_deref().unwrap_or(self.base)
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
    /// The modal state, changed in place (the caller keeps a copy to undo a
    /// failed block).
    s: &'a mut ModalState,
    /// Cycle memory and cutter compensation, copied on the first change.
    x: Staged<'a, Extra>,
    /// The machine state, copied on the first change.
    m: Staged<'a, MachineState>,
    /// Moves held by cutter compensation, copied on the first change.
    q: Staged<'a, CompQueue>,
    /// M70/M73 contexts, copied on the first change.
    contexts: Staged<'a, Vec<SavedContext>>,
    call_level: usize,
    out: &'a mut Vec<Move>,
    warnings: &'a mut Vec<Warning>,
    /// A NURBS definition this block starts.
    nurbs: Option<Box<NurbsBuild>>,
    /// The motion mode after this block's motion code.
    motion_after: Motion,
    /// The block moves the machine (axis words, or a code that moves).
    moves: bool,
    /// mm per program unit, after the units step.
    unit: f64,
    /// S changed the speed.
    speed_changed: bool,
    /// `out.len()` before the block (bounds a block's expansion).
    start_moves: usize,
}

/// Which group-0 or tool-length code reads the block's axis words.
fn axis_reader(codes: &Codes) -> Option<&'static str> {
    match codes.g(group::MODAL_0) {
        Some(G_10) => return Some("G10"),
        Some(G_28) => return Some("G28"),
        Some(G_30) => return Some("G30"),
        Some(G_52) => return Some("G52"),
        Some(G_92) => return Some("G92"),
        _ => {}
    }
    match codes.g(group::TOOL_LENGTH) {
        Some(G_43_1) => Some("G43.1"),
        Some(G_43_2) => Some("G43.2"),
        _ => None,
    }
}

impl Exec<'_> {
    fn at(&self, col: u32, kind: ErrorKind) -> Error {
        Error::new(self.line, col, kind)
    }

    /// Cutter compensation between blocks.
    #[inline]
    fn comp(&self) -> &CompState {
        &self.x.comp
    }

    #[inline]
    fn comp_mut(&mut self) -> &mut CompState {
        &mut self.x.to_mut().comp
    }

    /// Canned cycle memory.
    #[inline]
    fn cycle_memory(&self) -> &CycleMemory {
        &self.x.cycle
    }

    #[inline]
    fn cycle_memory_mut(&mut self) -> &mut CycleMemory {
        &mut self.x.to_mut().cycle
    }

    /// A move ended at `to`: the programmed point follows while compensation
    /// is on, and the exit after G40 is over.
    #[inline]
    fn moved_to_programmed(&mut self, to: Position) {
        if self.comp_on() || self.comp().exiting {
            let c = self.comp_mut();
            c.programmed = to;
            c.exiting = false;
            c.arc_not_allowed = false;
        }
    }

    /// The order of execution (RS274NGC 3, section 3.8; LinuxCNC's
    /// `execute_block`, `convert_m` and `convert_g`).
    fn run(&mut self) -> Result<(), Error> {
        self.check_words()?;
        // Each step runs when the block has its words (LinuxCNC's
        // `if (block->g_modes[...] != -1) convert_...`): a plain G1 block
        // skips all but units and motion.
        let c = self.codes;
        let g = |group: usize| c.has_g(group);
        let any_m = c.has_m();
        if g(group::SPINDLE_MODE) {
            self.spindle_mode()?;
        }
        if g(group::FEED_MODE) {
            self.feed_mode();
        }
        if c.has('F') {
            self.feed_rate()?;
        }
        if c.has('S') {
            self.spindle_speed()?;
        }
        if c.has('T') {
            self.tool_select()?;
        }
        if any_m {
            self.io()?;
            self.tool_change()?;
        }
        if any_m || self.speed_changed {
            self.spindle()?;
        }
        if any_m {
            self.modal_context()?;
            self.coolant();
        }
        let modal_0 = g(group::MODAL_0);
        if modal_0 {
            self.dwell()?;
        }
        if g(group::PLANE) {
            self.set_plane()?;
        }
        self.length_units();
        if g(group::CUTTER_COMP) {
            self.cutter_compensation()?;
        }
        if g(group::TOOL_LENGTH) {
            self.tool_length_offset()?;
        }
        if g(group::COORD_SYSTEM) {
            self.coordinate_system()?;
        }
        if g(group::CONTROL_MODE) {
            self.control_mode()?;
        }
        if g(group::DISTANCE) || g(group::ARC_DISTANCE) {
            self.distance_mode();
        }
        if g(group::RETRACT_MODE) {
            self.retract_mode();
        }
        if modal_0 {
            self.modal_0()?;
        }
        self.motion()?;
        if any_m {
            self.stop();
        }
        Ok(())
    }

    /// Pushes a move, or queues it behind moves held by cutter compensation
    /// (so the order is kept).
    #[inline]
    fn emit(&mut self, kind: MoveKind) {
        let mv = Move {
            line: self.line,
            kind,
        };
        if self.q.is_empty() {
            self.out.push(mv);
        } else {
            self.q.to_mut().push_other(mv);
        }
    }

    /// A block may not expand beyond `Config::max_block_moves`.
    fn check_expansion(&self, col: u32) -> Result<(), Error> {
        if self.out.len() - self.start_moves > self.config.max_block_moves {
            return Err(self.at(
                col,
                ErrorKind::Cycle {
                    code: self.s.motion.code().to_string(),
                    reason: format!(
                        "the block expands to more than {} moves (L repeats and peck depth)",
                        self.config.max_block_moves
                    ),
                },
            ));
        }
        Ok(())
    }

    /// A tool's table entry; missing: error E0219, or zero with W0005 when
    /// `Config::lenient_tools`.
    fn tool(&mut self, number: u32, what: &str, col: u32) -> Result<machine::Tool, Error> {
        if number == 0 {
            return Ok(machine::Tool::default());
        }
        match self.m.tools.get(number) {
            Some(t) => Ok(t.clone()),
            None if self.config.lenient_tools => {
                self.warnings.push(Warning {
                    line: self.line,
                    column: col,
                    kind: WarningKind::ToolNotInTable { tool: number },
                });
                Ok(machine::Tool::default())
            }
            None => Err(self.at(
                col,
                ErrorKind::UnknownTool {
                    reason: format!("{what}: tool {number} is not in the tool table"),
                },
            )),
        }
    }

    #[inline]
    fn comp_on(&self) -> bool {
        self.s.comp_side != CompSide::Off
    }

    /// Refuses `what` while cutter compensation is on (LinuxCNC's rule for
    /// tool changes, offsets, probing, cycles and I/O).
    fn refuse_in_comp(&self, what: &str, col: u32) -> Result<(), Error> {
        if self.comp_on() {
            return Err(self.at(
                col,
                ErrorKind::CutterComp {
                    reason: format!("{what} is not allowed while it is on; program G40 first"),
                },
            ));
        }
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
            Some(G_5_3) => {
                let col = codes.g_column(group::MOTION, first_col);
                return Err(self.at(col, ErrorKind::NurbsG53WithoutG52));
            }
            Some(code) => Motion::of(code).unwrap_or(Motion::None),
            None => self.s.motion,
        };
        let motion_after = self.motion_after;
        let reader = axis_reader(codes);
        if let (Some(reader), Some(_)) = (reader, explicit_motion)
            && codes.has_axis()
        {
            let col = codes.first_axis_column().unwrap_or(first_col);
            return Err(self.at(
                col,
                ErrorKind::WordClaimedTwice {
                    letter: 'X',
                    first: reader,
                    second: "the motion",
                },
            ));
        }
        if let (Some(first), Some(second)) = (
            match nonmodal {
                Some(G_10 | G_28 | G_30 | G_52 | G_92) => axis_reader(codes),
                _ => None,
            },
            match codes.g(group::TOOL_LENGTH) {
                Some(G_43_1) => Some("G43.1"),
                Some(G_43_2) => Some("G43.2"),
                _ => None,
            },
        ) && codes.has_axis()
        {
            let col = codes.first_axis_column().unwrap_or(first_col);
            return Err(self.at(
                col,
                ErrorKind::WordClaimedTwice {
                    letter: 'X',
                    first,
                    second,
                },
            ));
        }
        for letter in ['U', 'V', 'W'] {
            if let Some((_, col)) = codes.get(letter) {
                return Err(self.at(col, ErrorKind::UnsupportedAxis { letter }));
            }
        }
        let cycle = matches!(motion_after, Motion::Cycle(_));
        self.moves = reader.is_none()
            && (codes.has_axis()
                || matches!(
                    explicit_motion,
                    Some(G_2 | G_3 | G_6_2 | G_5_2 | G_38_2 | G_38_3 | G_38_4 | G_38_5)
                )
                || (cycle && explicit_motion.is_some()));
        if codes.has_axis() && reader.is_none() && motion_after == Motion::None {
            let col = codes.first_axis_column().unwrap_or(first_col);
            return Err(self.at(
                col,
                ErrorKind::AxisWordsWithoutMotion { mode: "G80 (none)" },
            ));
        }
        // Most blocks (G0/G1 with axis words and F) have none of the words
        // read by a particular code: nothing more to check.
        if !codes.has_any(letter_bits(b"PQRLHDEIJK")) {
            return Ok(());
        }
        let moves = self.moves;
        let arc = moves && matches!(motion_after, Motion::ArcCw | Motion::ArcCcw);
        let g62 = moves && motion_after == Motion::NurbsG62;
        let g52 = moves && motion_after == Motion::NurbsG52;
        let cyc = |codes: &[GCode]| match motion_after {
            Motion::Cycle(c) => moves && codes.contains(&c),
            _ => false,
        };
        let dwell = nonmodal == Some(G_4);
        let g10 = nonmodal == Some(G_10);
        let g64 = codes.g(group::CONTROL_MODE) == Some(G_64);
        let io = codes.m(m_group::IO);
        let m6x = |list: &[MCode]| io.is_some_and(|c| list.contains(&c));
        let comp_code = codes.g(group::CUTTER_COMP);
        let comp_on = matches!(comp_code, Some(G_41 | G_42 | G_41_1 | G_42_1));

        let mut p_readers: Vec<&'static str> = Vec::new();
        if dwell {
            p_readers.push("G4");
        }
        if g10 {
            p_readers.push("G10");
        }
        if arc {
            p_readers.push(if motion_after == Motion::ArcCw {
                "G2"
            } else {
                "G3"
            });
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
        if cyc(&[G_82, G_86, G_88, G_89, G_74, G_84]) {
            p_readers.push("the canned cycle");
        }
        if m6x(&[M_62, M_63, M_64, M_65, M_66]) {
            p_readers.push("M62-M66");
        }
        if let Some((_, col)) = codes.get('P') {
            match p_readers.len() {
                0 => {
                    return Err(self.at(
                        col,
                        ErrorKind::UnusedWord {
                            letter: 'P',
                            hint: " (P is read by G4, G10, G2/G3, G64, G82/G84/G86/G88/G89, G06.2, G5.2 and M62-M66)",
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
        let g87 = cyc(&[G_87]);
        if !(arc || g10 || g87) {
            unused('I', " (I is read by G2/G3, G10 and G87)")?;
            unused('J', " (J is read by G2/G3, G10 and G87)")?;
        }
        if !(arc || g62 || g87) {
            unused('K', " (K is read by G2/G3, G6.2 and G87)")?;
        }
        if !(arc || g62 || g10 || cycle && moves) {
            unused(
                'R',
                " (R is read by G2/G3, G6.2, G10 and the canned cycles)",
            )?;
        }
        if !(g62 || g64 || g10 || cyc(&[G_73, G_83]) || m6x(&[M_66, M_67, M_68]))
            && codes.m(m_group::TOOL_CHANGE) != Some(M_61)
        {
            unused(
                'Q',
                " (Q is read by G6.2, G10, G64, G73, G83, M61 and M66-M68)",
            )?;
        }
        if !(g52
            || g10
            || cycle && moves
            || m6x(&[M_66])
            || matches!(comp_code, Some(G_41_1 | G_42_1)))
        {
            unused(
                'L',
                " (L is read by G10, the canned cycles, G5.2, G41.1/G42.1 and M66)",
            )?;
        }
        if !matches!(codes.g(group::TOOL_LENGTH), Some(G_43 | G_43_2)) {
            unused('H', " (H is read by G43 and G43.2)")?;
        }
        if !(comp_on || cyc(&[G_73, G_83]) || codes.g(group::SPINDLE_MODE) == Some(G_96)) {
            unused(
                'D',
                " (D is read by G41/G42, G41.1/G42.1, G73, G83 and G96)",
            )?;
        }
        if !m6x(&[M_66, M_67, M_68]) {
            unused('E', " (E is read by M66, M67 and M68)")?;
        }
        Ok(())
    }

    /// Step: spindle speed mode (G96 S D, G97).
    #[inline]
    fn spindle_mode(&mut self) -> Result<(), Error> {
        match self.codes.g(group::SPINDLE_MODE) {
            Some(G_96) => {
                let col = self.codes.g_column(group::SPINDLE_MODE, self.first_col);
                if !self.codes.has('S') {
                    return Err(self.at(
                        col,
                        ErrorKind::SpindleNotReady {
                            reason: "G96 (constant surface speed) needs S, the surface speed"
                                .into(),
                        },
                    ));
                }
                let max_rpm = self.codes.get('D').map_or(f64::INFINITY, |(d, _)| d.abs());
                self.s.spindle_mode = SpindleMode::SurfaceSpeed { max_rpm };
            }
            Some(_) => self.s.spindle_mode = SpindleMode::Rpm,
            None => {}
        }
        Ok(())
    }

    /// Step: feed rate mode (G93, G94, G95). G94 and G95 clear F (LinuxCNC);
    /// a change to or from G93 too.
    #[inline]
    fn feed_mode(&mut self) {
        if let Some(code) = self.codes.g(group::FEED_MODE) {
            self.s.feed_mode = match code {
                G_93 => {
                    if self.s.feed_mode != FeedMode::InverseTime {
                        self.s.feed = None;
                    }
                    FeedMode::InverseTime
                }
                G_94 => {
                    self.s.feed = None;
                    FeedMode::UnitsPerMinute
                }
                _ => {
                    self.s.feed = None;
                    FeedMode::UnitsPerRevolution
                }
            };
        }
    }

    /// Step: set feed rate (F).
    #[inline]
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
    #[inline]
    fn spindle_speed(&mut self) -> Result<(), Error> {
        if let Some((speed, col)) = self.codes.get('S') {
            if speed < 0.0 {
                return Err(self.at(
                    col,
                    ErrorKind::NegativeValue {
                        letter: 'S',
                        value: speed,
                    },
                ));
            }
            self.speed_changed =
                speed != self.s.speed_rpm || self.codes.g(group::SPINDLE_MODE).is_some();
            self.s.speed_rpm = speed;
        }
        Ok(())
    }

    /// Step: select tool (T). The tool must be in the table (LinuxCNC).
    #[inline]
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
            self.tool(tool, "T", col)?;
            if self.m.selected_tool != tool {
                self.m.to_mut().selected_tool = tool;
            }
        }
        Ok(())
    }

    /// Step: I/O (M62 ... M68).
    #[inline]
    fn io(&mut self) -> Result<(), Error> {
        let Some((code, col)) = self.codes.m[m_group::IO] else {
            return Ok(());
        };
        self.refuse_in_comp(&format!("{code} (I/O)"), col)?;
        let name = code.to_string();
        let err = |reason: String| {
            Error::new(
                self.line,
                col,
                ErrorKind::Io {
                    code: name.clone(),
                    reason,
                },
            )
        };
        let index = |letter: char| -> Result<Option<u32>, Error> {
            match self.codes.get(letter) {
                None => Ok(None),
                Some((v, c)) => match whole(v.round()) {
                    Some(i) if (v - v.round()).abs() < 1e-4 => Ok(Some(i)),
                    _ => Err(Error::new(
                        self.line,
                        c,
                        ErrorKind::Io {
                            code: name.clone(),
                            reason: format!(
                                "{letter} must be a channel number, a whole number 0 or more (found {v})"
                            ),
                        },
                    )),
                },
            }
        };
        let command = match code {
            M_62 | M_63 | M_64 | M_65 => {
                let index =
                    index('P')?.ok_or_else(|| err("needs P, the digital output number".into()))?;
                IoCommand::Digital {
                    index,
                    on: matches!(code, M_62 | M_64),
                    synced: matches!(code, M_62 | M_63),
                }
            }
            M_67 | M_68 => {
                let index =
                    index('E')?.ok_or_else(|| err("needs E, the analog output number".into()))?;
                let (value, _) = self
                    .codes
                    .get('Q')
                    .ok_or_else(|| err("needs Q, the value to set".into()))?;
                IoCommand::Analog {
                    index,
                    value,
                    synced: code == M_67,
                }
            }
            _ => {
                // M66
                let (p, e) = (index('P')?, index('E')?);
                let input = match (p, e) {
                    (Some(_), Some(_)) => {
                        return Err(err(
                            "P (digital input) and E (analog input) together; give one".into(),
                        ));
                    }
                    (Some(p), None) => Input::Digital(p),
                    (None, Some(e)) => Input::Analog(e),
                    (None, None) => {
                        return Err(err("needs P (digital input) or E (analog input)".into()));
                    }
                };
                let mode = match self.codes.get('L') {
                    None => WaitMode::Immediate,
                    Some((l, _)) => match l.round() as i64 {
                        0 => WaitMode::Immediate,
                        1 => WaitMode::Rise,
                        2 => WaitMode::Fall,
                        3 => WaitMode::High,
                        4 => WaitMode::Low,
                        _ => {
                            return Err(err(format!(
                                "L (wait type) must be 0 (immediate), 1 (rise), 2 (fall), 3 (high) or 4 (low) (found {l})"
                            )));
                        }
                    },
                };
                let q = self.codes.get('Q').map(|(q, _)| q);
                if mode != WaitMode::Immediate && q.is_none_or(|q| q <= 0.0) {
                    return Err(err(
                        "a wait that is not immediate (L1-L4) needs a timeout Q above 0 seconds"
                            .into(),
                    ));
                }
                if matches!(input, Input::Analog(_)) && mode != WaitMode::Immediate {
                    return Err(err(
                        "an analog input (E) can only be read at once (L0)".into()
                    ));
                }
                IoCommand::Wait {
                    input,
                    mode,
                    timeout_s: q.filter(|q| *q > 0.0).unwrap_or(0.0),
                }
            }
        };
        self.emit(MoveKind::Io(command));
        Ok(())
    }

    /// Step: change tool (M6: a manual change, the spindle stopped first;
    /// M61 Q: set the tool in the spindle without a change).
    #[inline]
    fn tool_change(&mut self) -> Result<(), Error> {
        let Some((code, col)) = self.codes.m[m_group::TOOL_CHANGE] else {
            return Ok(());
        };
        if code == M_61 {
            let (q, qcol) = self.codes.get('Q').ok_or_else(|| {
                self.at(
                    col,
                    ErrorKind::UnknownTool {
                        reason: "M61 needs Q, the tool now in the spindle".into(),
                    },
                )
            })?;
            let tool = whole(q).ok_or_else(|| {
                self.at(
                    qcol,
                    ErrorKind::BadInteger {
                        letter: 'Q',
                        expected: "a tool number (a whole number, 0 or more)",
                        value: q,
                    },
                )
            })?;
            self.tool(tool, "M61", qcol)?;
            self.m.to_mut().tool_in_spindle = tool;
            return Ok(());
        }
        self.refuse_in_comp("a tool change (M6)", col)?;
        if self.s.spindle != Spindle::Off {
            self.s.spindle = Spindle::Off;
            self.emit(MoveKind::Spindle(Spindle::Off));
        }
        let m = self.m.to_mut();
        m.tool_in_spindle = m.selected_tool;
        let tool = m.tool_in_spindle;
        self.emit(MoveKind::ToolChange { tool });
        Ok(())
    }

    /// The rpm the spindle turns at for S in the current mode (G96: at the
    /// current X, clamped by D).
    fn rpm(&mut self, col: u32) -> Result<f64, Error> {
        match self.s.spindle_mode {
            SpindleMode::Rpm => Ok(self.s.speed_rpm),
            SpindleMode::SurfaceSpeed { max_rpm } => {
                let x_mm = (self.s.position.0[0] - self.m.offset(0)).abs();
                // S is m/min (G21) or ft/min (G20).
                let surface_mm_min = if self.s.inches {
                    self.s.speed_rpm * 12.0 * MM_PER_INCH
                } else {
                    self.s.speed_rpm * 1000.0
                };
                let max_rpm = max_rpm.min(self.config.max_spindle_rpm);
                let rpm = if x_mm > 0.0 {
                    (surface_mm_min / (std::f64::consts::TAU * x_mm)).min(max_rpm)
                } else {
                    max_rpm
                };
                if !rpm.is_finite() {
                    return Err(self.at(
                        col,
                        ErrorKind::SpindleNotReady {
                            reason: "G96 at X0 would turn the spindle infinitely fast: give its maximum rpm with D".into(),
                        },
                    ));
                }
                self.warnings.push(Warning {
                    line: self.line,
                    column: col,
                    kind: WarningKind::ConstantSurfaceSpeed {
                        rpm,
                        radius_mm: x_mm,
                    },
                });
                Ok(rpm)
            }
        }
    }

    /// Step: spindle on or off (M3, M4, M5); a new S while it turns emits the
    /// new speed.
    #[inline]
    fn spindle(&mut self) -> Result<(), Error> {
        let (code, col) = match self.codes.m[m_group::SPINDLE] {
            Some((c, col)) if matches!(c, M_3 | M_4 | M_5) => (Some(c), col),
            _ => (None, self.codes.get('S').map_or(self.first_col, |(_, c)| c)),
        };
        let turning = match code {
            Some(M_3) | Some(M_4) => true,
            Some(_) => false,
            None => self.speed_changed && self.s.spindle != Spindle::Off,
        };
        let rpm = if turning { self.rpm(col)? } else { 0.0 };
        let s = &mut self.s;
        match code {
            Some(M_3) => s.spindle = Spindle::Clockwise { rpm },
            Some(M_4) => s.spindle = Spindle::CounterClockwise { rpm },
            Some(_) => s.spindle = Spindle::Off,
            None if turning => {
                s.spindle = match s.spindle {
                    Spindle::Clockwise { .. } => Spindle::Clockwise { rpm },
                    Spindle::CounterClockwise { .. } => Spindle::CounterClockwise { rpm },
                    Spindle::Off => Spindle::Off,
                };
            }
            None => {}
        }
        if code.is_some() || turning {
            let spindle = self.s.spindle;
            self.emit(MoveKind::Spindle(spindle));
        }
        Ok(())
    }

    /// Step: save and restore the modal state (M70 save, M71 invalidate, M72
    /// restore, M73 save and restore on return; LinuxCNC's contexts, one per
    /// call level).
    #[inline]
    fn modal_context(&mut self) -> Result<(), Error> {
        let Some((code, col)) = self.codes.m[m_group::SPINDLE] else {
            return Ok(());
        };
        let level = self.call_level;
        match code {
            M_70 | M_73 => {
                if code == M_73 && level == 0 {
                    self.warnings.push(Warning {
                        line: self.line,
                        column: col,
                        kind: WarningKind::M73TopLevel,
                    });
                }
                let saved = SavedContext {
                    level,
                    state: *self.s,
                    coordinate_system: self.m.coordinate_system,
                    g92_applied: self.m.g92_applied,
                    auto_restore: code == M_73 && level > 0,
                };
                let contexts = self.contexts.to_mut();
                contexts.retain(|c| c.level != level);
                contexts.push(saved);
            }
            M_71 if self.contexts.iter().any(|c| c.level == level) => {
                self.contexts.to_mut().retain(|c| c.level != level);
            }
            M_72 => {
                let Some(saved) = self.contexts.iter().find(|c| c.level == level).cloned() else {
                    return Err(self.at(
                        col,
                        ErrorKind::ModalState {
                            code: "M72".into(),
                            reason:
                                "no state saved at this level to restore (program M70 or M73 first)"
                                    .into(),
                        },
                    ));
                };
                let mut moves = Vec::new();
                restore_context(&saved, self.s, &mut self.m, self.line, &mut moves);
                for mv in moves {
                    self.emit(mv.kind);
                }
            }
            _ => {}
        }
        Ok(())
    }

    /// Step: coolant (M7, M8, M9).
    #[inline]
    fn coolant(&mut self) {
        if let Some(code) = self.codes.m(m_group::COOLANT) {
            let s = &mut self.s;
            if code == M_9 {
                s.mist = false;
                s.flood = false;
            }
            s.mist |= self.codes.mist_on.is_some();
            s.flood |= self.codes.flood_on.is_some();
            let (mist, flood) = (s.mist, s.flood);
            self.emit(MoveKind::Coolant { mist, flood });
        }
    }

    /// Step: dwell (G4 P seconds).
    #[inline]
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
        self.emit(MoveKind::Dwell { seconds: p });
        Ok(())
    }

    /// Step: set active plane (G17, G18, G19).
    #[inline]
    fn set_plane(&mut self) -> Result<(), Error> {
        if let Some(code) = self.codes.g(group::PLANE) {
            let plane = match code {
                G_17 => Plane::XY,
                G_18 => Plane::ZX,
                _ => Plane::YZ,
            };
            if plane != self.s.plane {
                let col = self.codes.g_column(group::PLANE, self.first_col);
                self.refuse_in_comp("changing the plane", col)?;
            }
            self.s.plane = plane;
        }
        Ok(())
    }

    /// Step: length units (G20, G21). F keeps its physical feed (LinuxCNC
    /// and grbl): it is converted to the new units.
    #[inline]
    fn length_units(&mut self) {
        if let Some(code) = self.codes.g(group::UNITS) {
            let inches = code == G_20;
            if inches != self.s.inches
                && !self.codes.has('F')
                && self.s.feed_mode != FeedMode::InverseTime
            {
                self.s.feed = self.s.feed.map(|f| {
                    if inches {
                        f / MM_PER_INCH
                    } else {
                        f * MM_PER_INCH
                    }
                });
            }
            self.s.inches = inches;
        }
        self.unit = if self.s.inches { MM_PER_INCH } else { 1.0 };
    }

    /// Step: cutter radius compensation (G40, G41 [D], G42 [D], G41.1 D [L],
    /// G42.1 D [L]).
    #[inline]
    fn cutter_compensation(&mut self) -> Result<(), Error> {
        let Some((code, col)) = self.codes.g[group::CUTTER_COMP] else {
            return Ok(());
        };
        if code == G_40 {
            self.comp_off();
            return Ok(());
        }
        if !matches!(self.s.plane, Plane::XY | Plane::ZX) {
            return Err(self.at(
                col,
                ErrorKind::CutterComp {
                    reason: "only in the XY (G17) and ZX (G18) planes".into(),
                },
            ));
        }
        if self.comp_on() {
            return Err(self.at(
                col,
                ErrorKind::CutterComp {
                    reason: format!("{code} while it is already on; program G40 first"),
                },
            ));
        }
        let mut side = if matches!(code, G_41 | G_41_1) {
            CompSide::Left
        } else {
            CompSide::Right
        };
        let mut radius = if matches!(code, G_41_1 | G_42_1) {
            let (d, _) = self.codes.get('D').ok_or_else(|| {
                self.at(
                    col,
                    ErrorKind::CutterComp {
                        reason: format!("{code} needs D, the tool diameter"),
                    },
                )
            })?;
            if let Some((_, lcol)) = self.codes.get('L')
                && self.s.plane != Plane::ZX
            {
                return Err(self.at(
                    lcol,
                    ErrorKind::CutterComp {
                        reason: format!("{code} with L (lathe orientation) needs the G18 plane"),
                    },
                ));
            }
            d * self.unit / 2.0
        } else {
            let tool = match self.codes.get('D') {
                None => self.m.tool_in_spindle,
                Some((d, dcol)) => whole(d).ok_or_else(|| {
                    self.at(
                        dcol,
                        ErrorKind::BadInteger {
                            letter: 'D',
                            expected: "a tool number (a whole number, 0 or more)",
                            value: d,
                        },
                    )
                })?,
            };
            let dcol = self.codes.get('D').map_or(col, |(_, c)| c);
            let t = self.tool(tool, &code.to_string(), dcol)?;
            if self.s.plane != Plane::ZX && !matches!(t.orientation, 0 | 9) {
                return Err(self.at(
                    dcol,
                    ErrorKind::CutterComp {
                        reason: format!(
                            "{code} with a lathe tool (orientation {}) needs the G18 plane",
                            t.orientation
                        ),
                    },
                ));
            }
            t.diameter_mm / 2.0
        };
        if radius < 0.0 {
            radius = -radius;
            side = if side == CompSide::Left {
                CompSide::Right
            } else {
                CompSide::Left
            };
        }
        self.s.comp_side = side;
        let position = self.s.position;
        let c = self.comp_mut();
        c.side = side;
        c.radius_mm = radius;
        c.first_move = true;
        c.programmed = position;
        Ok(())
    }

    /// Step: tool length offset (G43 [H], G43.1 axes, G43.2 H or axes, G49).
    #[inline]
    fn tool_length_offset(&mut self) -> Result<(), Error> {
        let Some((code, col)) = self.codes.g[group::TOOL_LENGTH] else {
            return Ok(());
        };
        self.refuse_in_comp("changing the tool length offset", col)?;
        let h = match self.codes.get('H') {
            Some((h, hcol)) => Some((
                whole(h).ok_or_else(|| {
                    self.at(
                        hcol,
                        ErrorKind::BadInteger {
                            letter: 'H',
                            expected: "a tool number (a whole number, 0 or more)",
                            value: h,
                        },
                    )
                })?,
                hcol,
            )),
            None => None,
        };
        let axes_value = |offset: &mut Position, add: bool, codes: &Codes, unit: f64| {
            for (axis, &letter) in AXES.iter().enumerate() {
                if let Some((v, _)) = codes.get(letter) {
                    let v = if axis < 3 { v * unit } else { v };
                    offset.0[axis] = if add { offset.0[axis] + v } else { v };
                }
            }
        };
        let offset = match code {
            G_49 => Position::default(),
            G_43 => {
                let (tool, tcol) = match h {
                    // H0 is the tool in the spindle (LinuxCNC's index 0).
                    Some((0, hcol)) => (self.m.tool_in_spindle, hcol),
                    Some((n, hcol)) => (n, hcol),
                    None => (self.m.tool_in_spindle, col),
                };
                self.tool(tool, "G43", tcol)?.offset
            }
            G_43_1 => {
                let mut offset = self.m.tool_offset;
                axes_value(&mut offset, false, self.codes, self.unit);
                offset
            }
            _ => {
                let mut offset = self.m.tool_offset;
                match h {
                    Some((_, hcol)) if self.codes.has_axis() => {
                        return Err(self.at(
                            hcol,
                            ErrorKind::UnknownTool {
                                reason: "G43.2 takes H or axis words, not both".into(),
                            },
                        ));
                    }
                    Some((n, hcol)) => {
                        let t = self.tool(n, "G43.2", hcol)?;
                        for i in 0..6 {
                            offset.0[i] += t.offset.0[i];
                        }
                    }
                    None if self.codes.has_axis() => {
                        axes_value(&mut offset, true, self.codes, self.unit)
                    }
                    None => {
                        return Err(self.at(
                            col,
                            ErrorKind::UnknownTool {
                                reason: "G43.2 needs H (a tool to add) or axis words".into(),
                            },
                        ));
                    }
                }
                offset
            }
        };
        self.s.tool_length = code;
        if self.m.tool_offset != offset {
            self.m.to_mut().tool_offset = offset;
        }
        Ok(())
    }

    /// Step: coordinate system selection (G54 ... G59.3).
    #[inline]
    fn coordinate_system(&mut self) -> Result<(), Error> {
        if let Some((code, col)) = self.codes.g[group::COORD_SYSTEM] {
            let system = match code {
                G_59_1 => 6,
                G_59_2 => 7,
                G_59_3 => 8,
                _ => usize::from((code.x10() - G_54.x10()) / 10),
            };
            if system != self.m.coordinate_system {
                self.refuse_in_comp("changing the coordinate system", col)?;
                self.m.to_mut().coordinate_system = system;
            }
        }
        Ok(())
    }

    /// Step: path control mode (G61, G61.1, G64 [P] [Q]).
    #[inline]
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
                let naive_cam_mm = match self.codes.get('Q') {
                    Some((q, col)) if q < 0.0 => {
                        return Err(self.at(
                            col,
                            ErrorKind::NegativeValue {
                                letter: 'Q',
                                value: q,
                            },
                        ));
                    }
                    Some((q, _)) => Some(q * self.unit),
                    None => None,
                };
                self.s.path = PathControl::Blend {
                    tolerance_mm,
                    naive_cam_mm,
                };
            }
            None => {}
        }
        Ok(())
    }

    /// Step: distance modes (G90, G91; G90.1, G91.1).
    #[inline]
    fn distance_mode(&mut self) {
        if let Some(code) = self.codes.g(group::DISTANCE) {
            self.s.absolute = code == G_90;
        }
        if let Some(code) = self.codes.g(group::ARC_DISTANCE) {
            self.s.arc_absolute = code == G_90_1;
        }
    }

    /// Step: canned cycle return mode (G98, G99).
    #[inline]
    fn retract_mode(&mut self) {
        if let Some(code) = self.codes.g(group::RETRACT_MODE) {
            self.s.retract = if code == G_98 {
                RetractMode::OldZ
            } else {
                RetractMode::RPlane
            };
        }
    }

    /// Step: the non-modal codes that change offsets or go home (G10, G28,
    /// G28.1, G30, G30.1, G52, G92, G92.1, G92.2, G92.3): [`offsets`].
    #[inline]
    fn modal_0(&mut self) -> Result<(), Error> {
        let Some((code, col)) = self.codes.g[group::MODAL_0] else {
            return Ok(());
        };
        match code {
            G_10 => self.g10(col),
            G_28 | G_30 => self.go_home(code, col),
            G_28_1 | G_30_1 => self.save_home(code, col),
            G_52 | G_92 | G_92_1 | G_92_2 | G_92_3 => self.axis_offsets(code, col),
            _ => Ok(()),
        }
    }

    /// Step: motion (G0 G1 G2 G3, G38.x, the canned cycles, the NURBS codes),
    /// as modified by G53.
    fn motion(&mut self) -> Result<(), Error> {
        let explicit = self.codes.g(group::MOTION).is_some();
        let previous = self.s.motion;
        if explicit {
            self.s.motion = self.motion_after;
        }
        let g53 = self.codes.g(group::MODAL_0) == Some(G_53);
        if g53 && !matches!(self.s.motion, Motion::Rapid | Motion::Linear) {
            let col = self.codes.g_column(group::MODAL_0, self.first_col);
            return Err(self.at(col, ErrorKind::G53WithoutLinear));
        }
        // Any other motion (G80 included) ends a series of cycles.
        if (explicit || self.moves)
            && !matches!(self.s.motion, Motion::Cycle(_))
            && self.cycle_memory().initial_mm.is_some()
        {
            self.cycle_memory_mut().initial_mm = None;
        }
        if !self.moves {
            return Ok(());
        }
        let motion_col = self.codes.g_column(group::MOTION, self.first_col);
        match self.s.motion {
            Motion::Rapid | Motion::Linear => self.straight(g53, motion_col),
            Motion::ArcCw | Motion::ArcCcw => self.arc_move(motion_col),
            Motion::NurbsG62 | Motion::NurbsG52 => {
                if self.comp_on() {
                    return Err(self.at(
                        motion_col,
                        ErrorKind::CutterComp {
                            reason: "NURBS curves are not compensated; program G40 first".into(),
                        },
                    ));
                }
                self.nurbs_start(motion_col)
            }
            Motion::Probe(code) => self.probe(code, motion_col),
            Motion::Cycle(code) => self.cycle(code, previous, motion_col),
            Motion::None => Ok(()),
        }
    }

    /// The point the block's coordinates are relative to: the programmed
    /// point while cutter compensation is on (and for the move after G40),
    /// else where the tool is.
    #[inline]
    fn base(&self) -> Position {
        let c = self.comp();
        if (self.comp_on() && !c.first_move) || c.exiting {
            c.programmed
        } else {
            self.s.position
        }
    }

    /// The machine position the axis words of this block ask for, from the
    /// programmed point (G53: machine coordinates).
    #[inline]
    fn target(&self, machine: bool) -> Position {
        let base = self.base();
        let mut to = base;
        let (absolute, unit, m) = (self.s.absolute, self.unit, &*self.m);
        for (axis, &letter) in AXES.iter().enumerate() {
            if let Some((v, _)) = self.codes.get(letter) {
                let v = if axis < 3 { v * unit } else { v };
                to.0[axis] = if machine {
                    v
                } else if absolute {
                    v + m.offset(axis)
                } else {
                    base.0[axis] + v
                };
            }
        }
        to
    }

    /// G0 / G1 to the axis words' point (machine coordinates with G53).
    fn straight(&mut self, g53: bool, motion_col: u32) -> Result<(), Error> {
        let to = self.target(g53);
        let rapid = self.s.motion == Motion::Rapid;
        if self.comp_on() {
            return self.straight_comp(rapid, to, motion_col);
        }
        let from = self.s.position;
        let kind = self.straight_kind(rapid, from, to, motion_col)?;
        self.emit(kind);
        self.s.position = to;
        self.moved_to_programmed(to);
        Ok(())
    }

    /// The canonical move of a straight line (feed checked).
    fn straight_kind(
        &mut self,
        rapid: bool,
        from: Position,
        to: Position,
        motion_col: u32,
    ) -> Result<MoveKind, Error> {
        let geometry = Linear { from, to };
        if rapid {
            return Ok(MoveKind::Rapid(geometry));
        }
        let length = line_length(&from, &to);
        let feed_mm_s = self.feed(length, "G1", motion_col)?;
        Ok(MoveKind::Line {
            geometry,
            feed_mm_s,
            path: self.s.path,
        })
    }

    fn arc_clockwise(&self) -> bool {
        self.s.motion == Motion::ArcCw
    }

    /// G2 / G3.
    fn arc_move(&mut self, motion_col: u32) -> Result<(), Error> {
        if self.comp().arc_not_allowed {
            return Err(self.at(
                motion_col,
                ErrorKind::CutterComp {
                    reason: "the move after G40 must be straight, not an arc".into(),
                },
            ));
        }
        let to = self.target(false);
        if self.comp_on() {
            return self.arc_comp(to, motion_col);
        }
        let (geometry, length) = self.arc(self.s.position, to, motion_col)?;
        let name = if self.s.motion == Motion::ArcCw {
            "G2"
        } else {
            "G3"
        };
        let feed_mm_s = self.feed(length, name, motion_col)?;
        let path = self.s.path;
        self.emit(MoveKind::Arc {
            geometry,
            feed_mm_s,
            path,
        });
        self.s.position = to;
        Ok(())
    }

    /// G38.2 ... G38.5: a straight probe move to the axis words' point.
    fn probe(&mut self, code: GCode, col: u32) -> Result<(), Error> {
        let name = code.to_string();
        let err = |reason: &str| {
            Error::new(
                self.line,
                col,
                ErrorKind::Probe {
                    code: name.clone(),
                    reason: reason.into(),
                },
            )
        };
        if self.comp_on() {
            return Err(err(
                "not allowed with cutter compensation on; program G40 first",
            ));
        }
        if self.s.feed_mode == FeedMode::UnitsPerRevolution {
            return Err(err("not allowed in feed per revolution (G95)"));
        }
        let error_if_no_contact = matches!(code, G_38_2 | G_38_4);
        let from = self.s.position;
        let to = self.target(false);
        if error_if_no_contact && from == to {
            return Err(err(
                "the end point is the current point: the probe would not move",
            ));
        }
        let length = line_length(&from, &to);
        let feed_mm_s = if from == to {
            // G38.3 / G38.5 to where the tool already is: nothing moves.
            self.feed(1.0, "G38", col)?
        } else {
            self.feed(length, "G38", col)?
        };
        self.emit(MoveKind::Probe {
            geometry: Linear { from, to },
            feed_mm_s,
            mode: ProbeMode {
                toward: matches!(code, G_38_2 | G_38_3),
                error_if_no_contact,
            },
        });
        // Until told otherwise (Interpreter::probe_result), the probe is taken
        // to trip at the end point.
        let unit = self.unit;
        let program = Position(std::array::from_fn(|i| {
            let v = to.0[i] - self.m.offset(i);
            if i < 3 { v / unit } else { v }
        }));
        self.m.to_mut().probe = machine::ProbeResult {
            machine: to,
            program,
            tripped: true,
        };
        self.s.position = to;
        self.moved_to_programmed(to);
        Ok(())
    }

    /// Step: stop (M0, M1, M60 pause; M2, M30 end and reset as LinuxCNC
    /// does: coordinate system G54, spindle and coolant off, cutter
    /// compensation off). Moves held by cutter compensation come out first.
    #[inline]
    fn stop(&mut self) {
        let Some(code) = self.codes.m(m_group::STOP) else {
            return;
        };
        if self.comp_on() && !self.q.is_empty() {
            let at = self.s.position;
            self.flush_comp_at(at);
        }
        let kind = match code {
            M_0 | M_60 => MoveKind::Pause { optional: false },
            M_1 => MoveKind::Pause { optional: true },
            _ => {
                self.s.ended = Some(if code == M_2 { "M2" } else { "M30" });
                if self.s.spindle != Spindle::Off {
                    self.s.spindle = Spindle::Off;
                    self.emit(MoveKind::Spindle(Spindle::Off));
                }
                if self.s.mist || self.s.flood {
                    self.s.mist = false;
                    self.s.flood = false;
                    self.emit(MoveKind::Coolant {
                        mist: false,
                        flood: false,
                    });
                }
                if self.m.coordinate_system != 0 {
                    self.m.to_mut().coordinate_system = 0;
                }
                if self.comp_on() {
                    self.s.comp_side = CompSide::Off;
                    let c = self.comp_mut();
                    c.side = CompSide::Off;
                    c.first_move = true;
                }
                MoveKind::End
            }
        };
        self.emit(kind);
    }

    /// Feed (mm/s) of a feed move of `length` (mm, or degrees for a
    /// rotary-only move). In G93 the block's F gives the move's time; in G95
    /// F is per revolution of the spindle.
    fn feed(&mut self, length: f64, motion: &'static str, col: u32) -> Result<f64, Error> {
        match self.s.feed_mode {
            FeedMode::InverseTime => {
                let (f, fcol) = self
                    .codes
                    .get('F')
                    .ok_or_else(|| self.at(col, ErrorKind::InverseTimeNoF))?;
                if f == 0.0 {
                    return Err(self.at(fcol, ErrorKind::ZeroFeedRate { motion }));
                }
                self.s.feed = None;
                Ok(length * f / 60.0)
            }
            mode => match self.s.feed {
                None => Err(self.at(col, ErrorKind::NoFeedRate { motion })),
                Some(0.0) => {
                    let col = self.codes.get('F').map_or(col, |(_, c)| c);
                    Err(self.at(col, ErrorKind::ZeroFeedRate { motion }))
                }
                Some(f) if mode == FeedMode::UnitsPerRevolution => {
                    let rpm = spindle_rpm(self.s.spindle);
                    if rpm == 0.0 {
                        return Err(self.at(
                            col,
                            ErrorKind::SpindleNotReady {
                                reason: format!(
                                    "{motion} in feed per revolution (G95) needs the spindle turning"
                                ),
                            },
                        ));
                    }
                    Ok(f * self.unit * rpm / 60.0)
                }
                Some(f) => Ok(f * self.unit / 60.0),
            },
        }
    }

    fn arc(&self, from: Position, to: Position, col: u32) -> Result<(ArcMove, f64), Error> {
        let (s, codes, unit) = (&self.s, self.codes, self.unit);
        let at = |col: u32, kind: ErrorKind| self.at(col, kind);
        let (a, b, n) = s.plane.axes();
        let clockwise = self.arc_clockwise();
        let (plane, axes_text, offsets_text, oa, ob, wrong) = match s.plane {
            Plane::XY => ("XY", "X or Y", "I and J", 'I', 'J', 'K'),
            Plane::ZX => ("ZX", "Z or X", "K and I", 'K', 'I', 'J'),
            Plane::YZ => ("YZ", "Y or Z", "J and K", 'J', 'K', 'I'),
        };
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
        // A centre-format arc without an end point is a full circle
        // (LinuxCNC); the radius format needs one.
        if !(has_offsets || codes.has(AXES[a]) || codes.has(AXES[b])) && r_word.is_some() {
            return Err(at(
                col,
                ErrorKind::ArcNoEndPoint {
                    plane,
                    axes: axes_text,
                },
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

/// A move stays inside the travel: its end for straight moves (the start was
/// the previous end), the whole path of arcs and NURBS.
fn check_travel(travel: &[Option<[f64; 2]>; 6], mv: &Move, col: u32) -> Result<(), Error> {
    use kerf_geom::{Arc, Path as _, Point};
    let point = |p: &Position| Point::<6>::from_fn(|i, _| p.0[i]);
    let (lo, hi): ([f64; 6], [f64; 6]) = match &mv.kind {
        MoveKind::Rapid(g)
        | MoveKind::Line { geometry: g, .. }
        | MoveKind::Probe { geometry: g, .. }
        | MoveKind::Tap { geometry: g, .. } => (g.to.0, g.to.0),
        MoveKind::Arc { geometry: a, .. } => {
            let (i, j, _) = a.plane.axes();
            match Arc::new(
                point(&a.from),
                point(&a.to),
                [i, j],
                [a.center[i], a.center[j]],
                a.clockwise,
                a.extra_turns,
            ) {
                Some(arc) => {
                    let b = arc.bounding_box();
                    (
                        std::array::from_fn(|k| b.min[k]),
                        std::array::from_fn(|k| b.max[k]),
                    )
                }
                None => (a.to.0, a.to.0),
            }
        }
        MoveKind::Nurbs { geometry, .. } => {
            let b = geometry.curve.bounding_box();
            let mut lo = geometry.from.0;
            let mut hi = geometry.from.0;
            for k in 0..3 {
                lo[k] = b.min[k];
                hi[k] = b.max[k];
            }
            (lo, hi)
        }
        _ => return Ok(()),
    };
    for (k, limit) in travel.iter().enumerate() {
        let Some([min, max]) = *limit else { continue };
        let value = if lo[k] < min - 1e-9 {
            lo[k]
        } else if hi[k] > max + 1e-9 {
            hi[k]
        } else {
            continue;
        };
        return Err(Error::new(
            mv.line,
            col,
            ErrorKind::OutsideTravel {
                axis: codes::AXES[k],
                value,
                min,
                max,
                unit: if k < 3 { "mm" } else { "degrees" },
            },
        ));
    }
    Ok(())
}

/// The rpm of a spindle state (0 when off).
fn spindle_rpm(spindle: Spindle) -> f64 {
    match spindle {
        Spindle::Off => 0.0,
        Spindle::Clockwise { rpm } | Spindle::CounterClockwise { rpm } => rpm,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::parse_line;

    /// The plain-straight shortcut gives what the full order of execution
    /// gives, in every state it is taken in.
    #[test]
    fn the_plain_straight_shortcut_agrees_with_the_full_steps() {
        let setups = [
            "G21 G90",
            "G20 G90",
            "G21 G91",
            "G21 G90 G10 L2 P1 X10 Y-5 Z3 G55",
            "G21 G90 G0 X5 Y5;G92 X0 Y0",
        ];
        let blocks = [
            "G1 X1 Y2 Z-0.5 F300",
            "G0 X4 Y-3",
            "X7.5 A30",
            "G1 Z-1",
            "G01 X-2.25 Y0.5 Z0.125 F1200",
            "Y3 F0",
            "G1 X1 F-5",
            "G0 Z10 F100",
        ];
        let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
        let mut shortcuts = 0;
        for setup in setups {
            for _ in 0..40 {
                let mut a = Interpreter::default();
                let mut out = Vec::new();
                for part in setup.split(';') {
                    a.block(&parse_line(1, part).unwrap(), &mut out).unwrap();
                }
                let mut b = a.clone();
                for n in 0..12 {
                    seed ^= seed << 13;
                    seed ^= seed >> 7;
                    seed ^= seed << 17;
                    let text = blocks[(seed % blocks.len() as u64) as usize];
                    let block = parse_line(n + 2, text).unwrap();
                    let mut codes = Codes::default();
                    sort_words(&block, &mut codes).unwrap();
                    let (mut oa, mut ob) = (Vec::new(), Vec::new());
                    let ra = if a.plain_straight(&block, &codes, &mut oa) {
                        shortcuts += 1;
                        Ok(())
                    } else {
                        a.execute_steps(&block, &codes, &mut oa)
                    };
                    let rb = b.execute_steps(&block, &codes, &mut ob);
                    assert_eq!(ra.is_ok(), rb.is_ok(), "{setup} / {text}");
                    if rb.is_err() {
                        // execute_steps leaves the state as it was on error.
                        a = b.clone();
                        continue;
                    }
                    assert_eq!(oa, ob, "{setup} / {text}");
                    assert_eq!(a.state, b.state, "{setup} / {text}");
                    assert_eq!(a.machine, b.machine, "{setup} / {text}");
                }
            }
        }
        assert!(shortcuts > 500, "the shortcut was taken {shortcuts} times");
    }
}
