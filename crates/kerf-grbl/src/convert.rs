//! Converting kerf programs into grbl G-code: what grbl lacks (NURBS, arc
//! turns, M6) becomes G0/G1/G2/G3 and M codes grbl knows.
//!
//! A NURBS that lies in a principal plane becomes biarcs, as LinuxCNC turns
//! G5.2 into arcs, but fitted to the tolerance and with as few blocks as
//! possible: from the start of each run, the longest span whose best biarc
//! (tangent to the curve at both ends, so the path stays tangent-continuous)
//! stays within the tolerance is found by bisection, and consecutive arcs on
//! one circle are merged. A curve that leaves every principal plane becomes
//! chords (G1).
//!
//! The tolerance holds for the path grbl *executes*, not only for the text:
//! grbl cuts every G2/G3 into chords of its arc tolerance `$12` with the
//! segment count rounded down (`mc_arc`, up to about 4 x `$12` from the
//! circle), so every arc is budgeted with the error of its chords
//! ([`GrblArcs`]), programmed arcs are split (or become lines) where grbl's
//! chords would leave the tolerance, and every emitted block is checked, not
//! assumed: after rounding to the printed decimals, each block is rebuilt as
//! grbl executes it (centre = start + IJK, then `mc_arc`'s chords) and its
//! distance from the curve is measured both ways on a dense sampling; a block
//! over the tolerance makes the curve be fitted again, tighter. What is left
//! is grbl's rounding of every target to whole steps (at most one step).
//!
//! Nothing is assumed about where the board starts: the first motion names
//! every axis (an arc or a curve is preceded by a G0 to its start), unless
//! the start is known ([`ConvertOptions::start_mm`], read from the board).
//! A motion word (G0-G3) is written only when the motion mode changes.

use kerf_gcode::{ArcMove, Interpreter, Move, MoveKind, Plane, Position, Spindle};
use kerf_geom::{Cursor, Nurbs, Path};

use crate::error::{Error, Result};
use crate::link::ProgramLine;

/// How a program is converted.
#[derive(Debug, Clone, PartialEq)]
pub struct ConvertOptions {
    /// Largest distance, mm, between the path grbl executes (its arc chords
    /// included, its rounding to steps excluded) and the true path.
    pub tolerance_mm: f64,
    /// Decimals of the printed coordinates (4: 0.1 um).
    pub decimals: u8,
    /// Emit M7 (mist); grbl accepts it only when built with ENABLE_M7.
    pub allow_m7: bool,
    /// How the board cuts arcs (its `$12`).
    pub arcs: GrblArcs,
    /// Where the board stands when the program starts, in the emitted
    /// coordinates; None: unknown, so the first motion names every axis.
    pub start_mm: Option<[f64; 3]>,
    /// Subtracted from every coordinate written (kerfd: the board's work
    /// coordinate offset, so that kerf's machine coordinates are the
    /// board's). Rounded to the printed decimals.
    pub offset_mm: [f64; 3],
    /// A tool change (grbl has no M6) pauses the program (`T<n>` then `M0`)
    /// for the operator; off, only `T<n>` is written (kerfd, which pauses
    /// for nothing on any machine).
    pub tool_change_pause: bool,
}

impl Default for ConvertOptions {
    fn default() -> Self {
        Self {
            tolerance_mm: 0.005,
            decimals: 4,
            allow_m7: false,
            arcs: GrblArcs::default(),
            start_mm: None,
            offset_mm: [0.0; 3],
            tool_change_pause: true,
        }
    }
}

/// What the conversion did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ConvertStats {
    pub nurbs_curves: usize,
    /// Blocks emitted for NURBS curves.
    pub nurbs_arcs: usize,
    pub nurbs_lines: usize,
    /// The largest checked deviation of any emitted NURBS block, as grbl
    /// executes it, mm.
    pub max_deviation_mm: f64,
    /// Programmed arcs split into shorter arcs, or written as lines,
    /// because grbl's chords of the whole arc would leave the tolerance.
    pub arcs_split: usize,
    pub arcs_as_lines: usize,
}

/// A converted program.
#[derive(Debug, Clone, PartialEq)]
pub struct Converted {
    pub lines: Vec<ProgramLine>,
    pub stats: ConvertStats,
}

impl Converted {
    /// The program as text, one block per line.
    pub fn text(&self) -> String {
        let mut s = String::new();
        for l in &self.lines {
            s.push_str(&l.text);
            s.push('\n');
        }
        s
    }
}

/// Reads, validates and interprets a whole program with kerf's front end,
/// then converts it. Nothing is converted unless every line is valid.
pub fn convert_program(
    text: &str,
    file: &str,
    interp: kerf_gcode::Config,
    options: &ConvertOptions,
) -> Result<Converted> {
    let moves = interpret(text, file, interp)?;
    convert_moves(&moves, file, options)
}

/// A language-layer sink that keeps the moves in order and the first error
/// (for a whole program here, for a program streamed in pieces by `kerf send`).
#[derive(Debug, Default)]
pub struct CollectMoves {
    pub moves: Vec<Move>,
    pub error: Option<kerf_gcode::Error>,
}

impl kerf_gcode::Sink for CollectMoves {
    fn block(&mut self, _: &kerf_gcode::Block, moves: &mut Vec<Move>) {
        self.moves.append(moves);
    }
    fn message(&mut self, _: kerf_gcode::Message) {}
    fn warning(&mut self, _: kerf_gcode::Warning) {}
    fn error(&mut self, e: kerf_gcode::Error) {
        self.error.get_or_insert(e);
    }
}

/// The canonical moves of a whole program (every line validated), through
/// kerf's language layer (parameters, expressions, O-words; subroutine
/// files are not looked up here).
pub fn interpret(text: &str, file: &str, interp: kerf_gcode::Config) -> Result<Vec<Move>> {
    let bad = |e: kerf_gcode::Error| Error::Convert {
        file: file.into(),
        line: e.line,
        message: e.to_string(),
    };
    let mut program = kerf_gcode::Program::new(
        Interpreter::new(interp),
        kerf_gcode::Parameters::new(),
        kerf_gcode::Options::default(),
    );
    let mut sink = CollectMoves::default();
    let mut subs = kerf_gcode::NoSubroutines;
    for (n, bytes) in kerf_gcode::lines(text.as_bytes()) {
        program.line(n, bytes, &mut subs, &mut sink);
        if let Some(e) = sink.error.take() {
            return Err(bad(e));
        }
    }
    program.finish(&mut subs, &mut sink);
    match sink.error {
        Some(e) => Err(bad(e)),
        None => Ok(sink.moves),
    }
}

/// Converts canonical moves (machine coordinates, emitted as the board's
/// work coordinates).
pub fn convert_moves(moves: &[Move], file: &str, options: &ConvertOptions) -> Result<Converted> {
    let mut w = Writer::new(options, file)?;
    let mut lines = Vec::new();
    for m in moves {
        w.push(m, &mut lines)?;
    }
    Ok(Converted {
        lines,
        stats: w.stats().clone(),
    })
}

/// The converter one move at a time (kerfd streams through it): keeps what
/// the board will have (position, feed, plane, motion mode) between moves.
#[derive(Debug)]
pub struct Writer {
    options: ConvertOptions,
    file: String,
    emitter: Emitter,
    stats: ConvertStats,
    started: bool,
}

impl Writer {
    /// Refuses a tolerance under 0.01 um or too fine for the decimals.
    pub fn new(options: &ConvertOptions, file: &str) -> Result<Self> {
        let bad = |message: String| Error::Convert {
            file: file.into(),
            line: 0,
            message,
        };
        if !(options.tolerance_mm.is_finite() && options.tolerance_mm >= 1e-5) {
            return Err(bad(format!(
                "tolerance {} mm: expected at least 0.00001 mm",
                options.tolerance_mm
            )));
        }
        let margin = rounding_margin(options.decimals);
        if options.tolerance_mm <= 2.0 * margin {
            return Err(bad(format!(
                "tolerance {} mm is too fine for {} printed decimals (rounding alone moves a block {margin} mm)",
                options.tolerance_mm, options.decimals
            )));
        }
        let a = options.arcs.arc_tolerance_mm;
        if !(a.is_finite() && a >= 0.0) {
            return Err(bad(format!(
                "the board's arc tolerance ($12) {a} mm: expected a number of mm, like 0.002"
            )));
        }
        let mut emitter = Emitter::new(options.decimals);
        emitter.offset = options.offset_mm.map(|v| round(v, options.decimals));
        if let Some(s) = options.start_mm {
            // `at` is in kerf's coordinates: the start is given in the emitted
            // ones, so the offset comes back on.
            for (i, a) in emitter.at.iter_mut().enumerate() {
                *a = Some(round(s[i] + emitter.offset[i], options.decimals));
            }
        }
        Ok(Self {
            options: options.clone(),
            file: file.into(),
            emitter,
            stats: ConvertStats::default(),
            started: false,
        })
    }

    pub fn stats(&self) -> &ConvertStats {
        &self.stats
    }

    /// Where the board will be after the lines written so far (kerf's
    /// coordinates, as printed), per axis when known.
    pub fn position(&self) -> [Option<f64>; 3] {
        self.emitter.at
    }

    /// The blocks of one move, appended to `out` (the preamble before the
    /// first).
    pub fn push(&mut self, m: &Move, out: &mut Vec<ProgramLine>) -> Result<()> {
        let e = &mut self.emitter;
        if !self.started {
            self.started = true;
            e.push(0, "G21 G90 G94 G17".into());
        }
        let line = m.line;
        let file = &self.file;
        let fail = |message: String| Error::Convert {
            file: file.clone(),
            line,
            message,
        };
        let check_abc = |p: &Position| {
            if p.0[3..].iter().any(|v| *v != 0.0) {
                Err(fail(
                    "grbl drives X, Y and Z only; this move uses A, B or C".into(),
                ))
            } else {
                Ok(())
            }
        };
        let options = &self.options;
        let budget = options.tolerance_mm - rounding_margin(options.decimals);
        match &m.kind {
            MoveKind::Rapid(l) => {
                check_abc(&l.to)?;
                e.motion(line, "G0", l.to.xyz(), None, &[]);
            }
            MoveKind::Line {
                geometry,
                feed_mm_s,
                ..
            } => {
                check_abc(&geometry.to)?;
                e.motion(line, "G1", geometry.to.xyz(), Some(feed_mm_s * 60.0), &[]);
            }
            MoveKind::Arc {
                geometry,
                feed_mm_s,
                ..
            } => {
                check_abc(&geometry.to)?;
                e.reach_start(line, geometry.from.xyz());
                let how = e.arc_move(line, geometry, feed_mm_s * 60.0, &options.arcs, budget);
                match how {
                    ArcWritten::Whole => {}
                    ArcWritten::Split => self.stats.arcs_split += 1,
                    ArcWritten::Lines => self.stats.arcs_as_lines += 1,
                }
            }
            MoveKind::Nurbs {
                geometry,
                feed_mm_s,
                ..
            } => {
                check_abc(&geometry.to)?;
                let pieces = fit_nurbs(
                    &geometry.curve,
                    options.tolerance_mm,
                    options.decimals,
                    &options.arcs,
                )
                .map_err(|m| fail(format!("NURBS: {m}")))?;
                let s = &mut self.stats;
                s.nurbs_curves += 1;
                s.max_deviation_mm = s.max_deviation_mm.max(pieces.max_deviation_mm);
                e.reach_start(line, pieces.start);
                e.plane(line, pieces.plane);
                for p in &pieces.blocks {
                    match p {
                        Block::Line { to } => {
                            s.nurbs_lines += 1;
                            e.motion(line, "G1", *to, Some(feed_mm_s * 60.0), &[]);
                        }
                        Block::Arc { to, offsets, ccw } => {
                            s.nurbs_arcs += 1;
                            let (a, b, _) = pieces.plane.axes();
                            let words = [(a, offsets[0]), (b, offsets[1])];
                            e.motion(
                                line,
                                if *ccw { "G3" } else { "G2" },
                                *to,
                                Some(feed_mm_s * 60.0),
                                &words,
                            );
                        }
                    }
                }
            }
            MoveKind::Dwell { seconds } => e.push(line, format!("G4 P{}", num(*seconds, 3))),
            MoveKind::Spindle(s) => e.push(
                line,
                match s {
                    Spindle::Off => "M5".into(),
                    Spindle::Clockwise { rpm } => format!("M3 S{}", num(*rpm, 1)),
                    Spindle::CounterClockwise { rpm } => format!("M4 S{}", num(*rpm, 1)),
                },
            ),
            MoveKind::Coolant { mist, flood } => {
                if *mist && !options.allow_m7 {
                    return Err(fail(
                        "mist coolant (M7): grbl accepts M7 only when built with ENABLE_M7; allow it to emit M7".into(),
                    ));
                }
                match (*mist, *flood) {
                    (false, false) => e.push(line, "M9".into()),
                    (mist, flood) => {
                        if !mist || !flood {
                            e.push(line, "M9".into());
                        }
                        if mist {
                            e.push(line, "M7".into());
                        }
                        if flood {
                            e.push(line, "M8".into());
                        }
                    }
                }
            }
            MoveKind::ToolChange { tool } => {
                // grbl has no M6: select the tool and pause for the operator.
                e.push(line, format!("T{tool}"));
                if options.tool_change_pause {
                    e.push(line, "M0".into());
                }
            }
            MoveKind::Pause { optional } => {
                e.push(line, if *optional { "M1".into() } else { "M0".into() })
            }
            MoveKind::End => {
                e.push(line, "M2".into());
                // grbl's program end restores G1, G17, G90, G94, G54 (gcode.c):
                // name the motion and the plane again after it.
                e.motion_mode = None;
                e.plane = Plane::XY;
            }
            MoveKind::Probe {
                geometry,
                feed_mm_s,
                mode,
            } => {
                check_abc(&geometry.to)?;
                let code = match (mode.toward, mode.error_if_no_contact) {
                    (true, true) => "G38.2",
                    (true, false) => "G38.3",
                    (false, true) => "G38.4",
                    (false, false) => "G38.5",
                };
                e.motion(line, code, geometry.to.xyz(), Some(feed_mm_s * 60.0), &[]);
                // The board stops where the probe trips, not at the end:
                // every axis is written again after it.
                e.at = [None; 3];
            }
            MoveKind::Tap {
                geometry,
                feed_mm_s,
                ..
            } => {
                // grbl has no spindle-synchronised feed: the tap feeds at F
                // (a floating tap holder takes up the difference).
                check_abc(&geometry.to)?;
                e.motion(line, "G1", geometry.to.xyz(), Some(feed_mm_s * 60.0), &[]);
            }
            MoveKind::Io(_) => {
                return Err(fail(
                    "grbl has no digital or analog outputs or inputs (M62-M68)".into(),
                ));
            }
        }
        out.append(&mut e.lines);
        Ok(())
    }
}

/// A number as printed in G-code: rounded to `decimals`, trailing zeros
/// dropped, never `-0`.
pub fn num(v: f64, decimals: u8) -> String {
    let s = format!("{:.*}", usize::from(decimals), v);
    let s = if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    };
    if s == "-0" { "0".into() } else { s }
}

fn round(v: f64, decimals: u8) -> f64 {
    let f = 10f64.powi(i32::from(decimals));
    (v * f).round() / f
}

/// What rounding to `decimals` may cost a block: four half-quanta (its two
/// ends, and the centre's offsets).
fn rounding_margin(decimals: u8) -> f64 {
    4.0 * 0.5 * 10f64.powi(-i32::from(decimals))
}

/// Writes blocks, leaving out words whose value the board already has.
#[derive(Debug)]
struct Emitter {
    decimals: u8,
    lines: Vec<ProgramLine>,
    /// The position the board will be at, as printed (rounded), in kerf's
    /// coordinates; None while unknown.
    at: [Option<f64>; 3],
    feed: Option<f64>,
    plane: Plane,
    /// The motion word in force (G0-G3), None until one is written.
    motion_mode: Option<&'static str>,
    /// Subtracted from every coordinate printed.
    offset: [f64; 3],
}

/// How a programmed arc went out.
enum ArcWritten {
    Whole,
    Split,
    Lines,
}

impl Emitter {
    fn new(decimals: u8) -> Self {
        Self {
            decimals,
            lines: Vec::new(),
            at: [None; 3],
            feed: None,
            plane: Plane::XY,
            motion_mode: None,
            offset: [0.0; 3],
        }
    }

    fn offset_of(&self, axis: usize, v: f64) -> f64 {
        v - self.offset[axis]
    }

    fn push(&mut self, source_line: u32, text: String) {
        self.lines.push(ProgramLine { text, source_line });
    }

    fn plane(&mut self, line: u32, plane: Plane) {
        if plane != self.plane {
            self.plane = plane;
            let g = match plane {
                Plane::XY => "G17",
                Plane::ZX => "G18",
                Plane::YZ => "G19",
            };
            self.push(line, g.into());
        }
    }

    /// Before an arc or a curve: where the board's position is not known,
    /// a rapid to the start the program assumed, every axis named.
    fn reach_start(&mut self, line: u32, start: [f64; 3]) {
        if self.at.iter().any(Option::is_none) {
            self.motion(line, "G0", start, None, &[]);
        }
    }

    /// A motion block to `to` with arc offsets `words` (axis index, offset
    /// from the rounded start). Nothing is written for a line to where the
    /// board already is.
    fn motion(
        &mut self,
        line: u32,
        g: &'static str,
        to: [f64; 3],
        feed_mm_min: Option<f64>,
        words: &[(usize, f64)],
    ) {
        let d = self.decimals;
        let to = to.map(|v| round(v, d));
        let arc = !words.is_empty();
        let mut axes = String::new();
        for (i, letter) in ['X', 'Y', 'Z'].iter().enumerate() {
            if self.at[i] != Some(to[i]) || words.iter().any(|(a, _)| *a == i) {
                axes.push_str(&format!(" {letter}{}", num(self.offset_of(i, to[i]), d)));
            }
        }
        if axes.is_empty() && !arc {
            return;
        }
        let mut text = String::new();
        if self.motion_mode != Some(g) {
            text.push_str(g);
            self.motion_mode = Some(g);
        }
        text.push_str(&axes);
        for (axis, off) in words {
            let letter = ['I', 'J', 'K'][*axis];
            text.push_str(&format!(" {letter}{}", num(*off, d)));
        }
        if let Some(f) = feed_mm_min {
            let f = round(f, 3);
            if self.feed != Some(f) {
                text.push_str(&format!(" F{}", num(f, 3)));
                self.feed = Some(f);
            }
        }
        self.at = to.map(Some);
        let text = text.trim_start().to_string();
        self.push(line, text);
    }

    /// A programmed arc: whole when grbl's chords of it stay within
    /// `budget_mm` of it, else in equal pieces that do (as lines where each
    /// piece would be a single chord anyway). Extra turns (grbl has no P)
    /// are pieces of their own.
    fn arc_move(
        &mut self,
        line: u32,
        a: &ArcMove,
        feed_mm_min: f64,
        arcs: &GrblArcs,
        budget_mm: f64,
    ) -> ArcWritten {
        self.plane(line, a.plane);
        let (i0, i1, n) = a.plane.axes();
        let g = if a.clockwise { "G2" } else { "G3" };
        let from = a.from.xyz();
        let to = a.to.xyz();
        let turn = if a.clockwise {
            -std::f64::consts::TAU
        } else {
            std::f64::consts::TAU
        };
        let total = arc_sweep(a) + turn * f64::from(a.extra_turns);
        let radius = (from[i0] - a.center[i0]).hypot(from[i1] - a.center[i1]);
        let magnitude = from
            .iter()
            .chain(to.iter())
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let fits = |pieces: u32| {
            arcs.executed_error(radius, total / f64::from(pieces), magnitude) <= budget_mm
        };
        // Each piece under one turn, so that its end says which arc it is.
        let least = a.extra_turns + 1;
        let pieces = (least..least + 4096).find(|&p| fits(p));
        let start_angle = (from[i1] - a.center[i1]).atan2(from[i0] - a.center[i0]);
        let point = |k: u32, of: u32| -> [f64; 3] {
            if k == of {
                return to;
            }
            let f = f64::from(k) / f64::from(of);
            let ang = start_angle + total * f;
            let mut p = from;
            p[i0] = a.center[i0] + radius * ang.cos();
            p[i1] = a.center[i1] + radius * ang.sin();
            p[n] = from[n] + (to[n] - from[n]) * f;
            p
        };
        match pieces {
            Some(p) if arcs.segments(radius, total / f64::from(p)) > 0 || p == least => {
                for k in 1..=p {
                    let start = self.at.map(|v| v.unwrap_or(0.0));
                    let off = [
                        round(a.center[i0] - start[i0], self.decimals),
                        round(a.center[i1] - start[i1], self.decimals),
                    ];
                    self.motion(
                        line,
                        g,
                        point(k, p),
                        Some(feed_mm_min),
                        &[(i0, off[0]), (i1, off[1])],
                    );
                }
                if p == 1 {
                    ArcWritten::Whole
                } else {
                    ArcWritten::Split
                }
            }
            _ => {
                // grbl would trace each piece as one chord, or no piece fits:
                // the chords, written as lines.
                let half = (1.0 - budget_mm / radius.max(budget_mm))
                    .clamp(-1.0, 1.0)
                    .acos();
                let chords = ((total.abs() / (2.0 * half)).ceil() as u32).clamp(1, 1_000_000);
                for k in 1..=chords {
                    self.motion(line, "G1", point(k, chords), Some(feed_mm_min), &[]);
                }
                ArcWritten::Lines
            }
        }
    }
}

/// Sweep of a canonical arc in its plane (one turn at most), radians.
fn arc_sweep(a: &ArcMove) -> f64 {
    let (i0, i1, _) = a.plane.axes();
    let s = [a.from.0[i0] - a.center[i0], a.from.0[i1] - a.center[i1]];
    let e = [a.to.0[i0] - a.center[i0], a.to.0[i1] - a.center[i1]];
    let mut ang = (s[0] * e[1] - s[1] * e[0]).atan2(s[0] * e[0] + s[1] * e[1]);
    if a.clockwise {
        if ang >= -1e-12 {
            ang -= std::f64::consts::TAU;
        }
    } else if ang <= 1e-12 {
        ang += std::f64::consts::TAU;
    }
    ang
}

/// How grbl executes a G2/G3 (`mc_arc`, motion_control.c): `floor(|sweep| r
/// / 2 / sqrt($12 (2 r - $12)))` chords with their ends on the circle (none:
/// one chord from start to end), the ends found by a small-angle rotation
/// (cos t = 1 - t^2/2, sin t = t - t^3/6) corrected exactly every 12
/// segments, everything in single precision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GrblArcs {
    /// `$12`, mm; 0: the arcs are taken as executed exactly (a check of the
    /// text alone).
    pub arc_tolerance_mm: f64,
}

impl Default for GrblArcs {
    /// grbl 1.1h's default `$12` (0.002 mm).
    fn default() -> Self {
        Self {
            arc_tolerance_mm: 0.002,
        }
    }
}

/// grbl's N_ARC_CORRECTION (config.h).
const N_ARC_CORRECTION: u32 = 12;

impl GrblArcs {
    pub fn new(arc_tolerance_mm: f64) -> Self {
        Self { arc_tolerance_mm }
    }

    /// `mc_arc`'s segment count for an arc of `radius` and `sweep` radians;
    /// counted low where grbl's float could round either way (the lower
    /// count has the longer chords).
    pub fn segments(&self, radius: f64, sweep: f64) -> u32 {
        let t = self.arc_tolerance_mm;
        if t <= 0.0 {
            return u32::MAX;
        }
        let x = (0.5 * sweep * radius).abs() / (t * (2.0 * radius - t)).max(1e-300).sqrt();
        let x = x * (1.0 - 1e-5);
        if x.is_finite() {
            x.floor().clamp(0.0, 65_535.0) as u32
        } else {
            0
        }
    }

    /// The largest distance between the path grbl executes for an arc and
    /// the arc, mm: its chords' bulge, the inward drift of the small-angle
    /// rotation between corrections (r k t^4 / 24 after k steps), and
    /// single-precision rounding of coordinates of `magnitude_mm`.
    pub fn executed_error(&self, radius: f64, sweep: f64, magnitude_mm: f64) -> f64 {
        if self.arc_tolerance_mm <= 0.0 {
            return 0.0;
        }
        let n = self.segments(radius, sweep);
        let theta = sweep.abs() / f64::from(n.max(1));
        // The approximate rotation turns a little further than t (t^5 / 30).
        let span = theta * (1.0 + theta.powi(4) / 30.0);
        let bulge = radius * (1.0 - (0.5 * span).cos());
        let drift = if n > 1 {
            radius * f64::from((n - 1).min(N_ARC_CORRECTION)) * theta.powi(4) / 24.0
        } else {
            0.0
        };
        bulge + drift + f32_slack(magnitude_mm + radius)
    }

    /// The targets of `mc_arc`'s segments for the block from `start` to
    /// `end` with centre offsets `offsets` (in the plane's two axes), the end
    /// last: grbl's arithmetic, in double precision.
    pub fn chords(
        &self,
        start: [f64; 3],
        offsets: [f64; 2],
        end: [f64; 3],
        ccw: bool,
        plane: Plane,
    ) -> Vec<[f64; 3]> {
        let (a, b, n) = plane.axes();
        let center = [start[a] + offsets[0], start[b] + offsets[1]];
        let (mut r0, mut r1) = (-offsets[0], -offsets[1]);
        let (t0, t1) = (end[a] - center[0], end[b] - center[1]);
        let mut travel = (r0 * t1 - r1 * t0).atan2(r0 * t0 + r1 * t1);
        const EPS: f64 = 5e-7;
        if !ccw {
            if travel >= -EPS {
                travel -= std::f64::consts::TAU;
            }
        } else if travel <= EPS {
            travel += std::f64::consts::TAU;
        }
        let radius = offsets[0].hypot(offsets[1]);
        let segments = self.segments(radius, travel).min(200_000);
        let mut out = Vec::with_capacity(segments as usize + 1);
        if segments > 0 {
            let theta = travel / f64::from(segments);
            let linear = (end[n] - start[n]) / f64::from(segments);
            let cos_t = 1.0 - 0.5 * theta * theta;
            let sin_t = theta - theta.powi(3) / 6.0;
            let mut p = start;
            let mut count = 0;
            for i in 1..segments {
                if count < N_ARC_CORRECTION {
                    let ri = r0 * sin_t + r1 * cos_t;
                    r0 = r0 * cos_t - r1 * sin_t;
                    r1 = ri;
                    count += 1;
                } else {
                    let (s, c) = (f64::from(i) * theta).sin_cos();
                    r0 = -offsets[0] * c + offsets[1] * s;
                    r1 = -offsets[0] * s - offsets[1] * c;
                    count = 0;
                }
                p[a] = center[0] + r0;
                p[b] = center[1] + r1;
                p[n] += linear;
                out.push(p);
            }
        }
        out.push(end);
        out
    }
}

/// What single precision may cost a coordinate of `magnitude` through a
/// few operations: four ulps.
fn f32_slack(magnitude: f64) -> f64 {
    4.0 * magnitude.abs() * f64::from(f32::EPSILON)
}

/// One emitted block of a converted curve, in machine coordinates (rounded).
#[derive(Debug, Clone, PartialEq)]
pub enum Block {
    Line {
        to: [f64; 3],
    },
    /// `offsets` are the IJK words in the plane's two axes, from the start.
    Arc {
        to: [f64; 3],
        offsets: [f64; 2],
        ccw: bool,
    },
}

/// A fitted curve.
#[derive(Debug, Clone, PartialEq)]
pub struct FittedCurve {
    pub plane: Plane,
    pub start: [f64; 3],
    pub blocks: Vec<Block>,
    pub max_deviation_mm: f64,
}

impl FittedCurve {
    pub fn arcs(&self) -> usize {
        self.blocks
            .iter()
            .filter(|b| matches!(b, Block::Arc { .. }))
            .count()
    }
    pub fn lines(&self) -> usize {
        self.blocks.len() - self.arcs()
    }
}

/// The curve restricted to a plane: 2D points in the plane's (first, second)
/// axes.
struct Planar<'a> {
    curve: &'a Nurbs<3>,
    a: usize,
    b: usize,
}

type V2 = [f64; 2];

fn sub(p: V2, q: V2) -> V2 {
    [p[0] - q[0], p[1] - q[1]]
}
fn dot(p: V2, q: V2) -> f64 {
    p[0] * q[0] + p[1] * q[1]
}
fn cross(p: V2, q: V2) -> f64 {
    p[0] * q[1] - p[1] * q[0]
}
fn norm(p: V2) -> f64 {
    p[0].hypot(p[1])
}
fn unit(p: V2) -> V2 {
    let n = norm(p);
    [p[0] / n, p[1] / n]
}

impl Planar<'_> {
    fn point(&self, u: f64, c: &mut Cursor) -> V2 {
        let p = self.curve.point(u, c);
        [p[self.a], p[self.b]]
    }

    /// Unit tangent; `side` > 0 looks forward, < 0 backward where C' vanishes.
    fn tangent(&self, u: f64, side: f64, c: &mut Cursor) -> V2 {
        let [_, d] = self.curve.derivs::<2>(u, c);
        let d = [d[self.a], d[self.b]];
        if norm(d) > 1e-9 {
            return unit(d);
        }
        let (u0, u1) = self.curve.domain();
        let h = (u1 - u0) * 1e-7 * side.signum();
        let q = self.point((u + h).clamp(u0, u1), c);
        let p = self.point(u, c);
        let v = if side > 0.0 { sub(q, p) } else { sub(p, q) };
        unit(v)
    }
}

/// A primitive of the 2D fit.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Prim {
    Line {
        from: V2,
        to: V2,
    },
    /// Centre, radius, start angle, signed sweep (ccw positive).
    Arc {
        from: V2,
        to: V2,
        center: V2,
        radius: f64,
        start_angle: f64,
        sweep: f64,
    },
}

impl Prim {
    /// The arc from `from` with unit tangent `t` through `to`.
    fn tangent_arc(from: V2, t: V2, to: V2) -> Prim {
        let v = sub(to, from);
        let len = norm(v);
        let half = cross(t, v).atan2(dot(t, v));
        if len < 1e-12 || half.abs() < 1e-9 {
            return Prim::Line { from, to };
        }
        let radius = len / (2.0 * half.sin().abs());
        let n = if half > 0.0 {
            [-t[1], t[0]]
        } else {
            [t[1], -t[0]]
        };
        let center = [from[0] + n[0] * radius, from[1] + n[1] * radius];
        Prim::arc(from, to, center, 2.0 * half)
    }

    fn arc(from: V2, to: V2, center: V2, sweep: f64) -> Prim {
        let r = sub(from, center);
        Prim::Arc {
            from,
            to,
            center,
            radius: norm(r),
            start_angle: r[1].atan2(r[0]),
            sweep,
        }
    }

    fn end_tangent(&self) -> V2 {
        match *self {
            Prim::Line { from, to } => unit(sub(to, from)),
            Prim::Arc {
                start_angle, sweep, ..
            } => {
                let a = start_angle + sweep;
                let s = sweep.signum();
                [-a.sin() * s, a.cos() * s]
            }
        }
    }

    fn distance(&self, p: V2) -> f64 {
        match *self {
            Prim::Line { from, to } => segment_distance(p, from, to),
            Prim::Arc {
                from,
                to,
                center,
                radius,
                start_angle,
                sweep,
            } => {
                let d = sub(p, center);
                let mut rel = d[1].atan2(d[0]) - start_angle;
                if sweep >= 0.0 {
                    rel = rel.rem_euclid(std::f64::consts::TAU);
                    if rel <= sweep {
                        return (norm(d) - radius).abs();
                    }
                } else {
                    rel = -(-rel).rem_euclid(std::f64::consts::TAU);
                    if rel >= sweep {
                        return (norm(d) - radius).abs();
                    }
                }
                norm(sub(p, from)).min(norm(sub(p, to)))
            }
        }
    }

    fn sample(&self, t: f64) -> V2 {
        match *self {
            Prim::Line { from, to } => [
                from[0] + (to[0] - from[0]) * t,
                from[1] + (to[1] - from[1]) * t,
            ],
            Prim::Arc {
                center,
                radius,
                start_angle,
                sweep,
                ..
            } => {
                let a = start_angle + sweep * t;
                [center[0] + radius * a.cos(), center[1] + radius * a.sin()]
            }
        }
    }
}

fn segment_distance(p: V2, a: V2, b: V2) -> f64 {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    norm(sub(p, [a[0] + ab[0] * t, a[1] + ab[1] * t]))
}

/// An arc grbl can take as it is, or its chord: a very flat arc would need a
/// centre far away, where grbl's float32 arithmetic is too coarse, an arc of
/// almost no sweep reads in grbl as a full circle, and an arc too short for
/// one of grbl's segments is executed as its chord anyway.
fn emittable(p: Prim, tol: f64, arcs: &GrblArcs) -> Prim {
    match p {
        Prim::Arc {
            from,
            to,
            radius,
            sweep,
            ..
        } if radius > max_radius(tol)
            || sweep.abs() < 1e-4
            || arcs.segments(radius, sweep) == 0 =>
        {
            Prim::Line { from, to }
        }
        p => p,
    }
}

/// Largest arc radius emitted: grbl's float32 centre must be good to a tenth
/// of the tolerance (float32 has 24 bits: ulp(R) = R / 2^23).
fn max_radius(tol: f64) -> f64 {
    (tol * 0.1 * 8_388_608.0).min(10_000.0)
}

/// The biarc from (p0, t0) to (p1, t1) with tangent-length ratio `ratio`.
fn biarc(p0: V2, t0: V2, p1: V2, t1: V2, ratio: f64) -> Option<[Prim; 2]> {
    let v = sub(p1, p0);
    let r = ratio;
    let w = [r * t0[0] + t1[0], r * t0[1] + t1[1]];
    let a = 2.0 * r * (dot(t0, t1) - 1.0);
    let b = -2.0 * dot(v, w);
    let c = dot(v, v);
    let d2 = if a.abs() < 1e-12 {
        if b.abs() < 1e-15 {
            return None;
        }
        -c / b
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return None;
        }
        (-b - disc.sqrt()) / (2.0 * a)
    };
    let d1 = r * d2;
    if !(d1.is_finite() && d2.is_finite() && d1 > 0.0 && d2 > 0.0) {
        return None;
    }
    let q0 = [p0[0] + d1 * t0[0], p0[1] + d1 * t0[1]];
    let q1 = [p1[0] - d2 * t1[0], p1[1] - d2 * t1[1]];
    let f = d1 / (d1 + d2);
    let j = [q0[0] + (q1[0] - q0[0]) * f, q0[1] + (q1[1] - q0[1]) * f];
    let first = Prim::tangent_arc(p0, t0, j);
    let second = Prim::tangent_arc(j, first.end_tangent(), p1);
    Some([first, second])
}

/// Dense samples of the curve on [u0, u1], spaced at most about `ds` apart.
fn samples(c: &Planar, u0: f64, u1: f64, ds: f64, cursor: &mut Cursor) -> Vec<V2> {
    const COARSE: usize = 32;
    let mut coarse = Vec::with_capacity(COARSE + 1);
    for k in 0..=COARSE {
        coarse.push(c.point(u0 + (u1 - u0) * k as f64 / COARSE as f64, cursor));
    }
    let longest = coarse
        .windows(2)
        .map(|w| norm(sub(w[1], w[0])))
        .fold(0.0, f64::max);
    let per = ((longest / ds).ceil() as usize).clamp(1, 4096);
    let n = COARSE * per;
    let mut out = Vec::with_capacity(n + 1);
    for k in 0..=n {
        out.push(c.point(u0 + (u1 - u0) * k as f64 / n as f64, cursor));
    }
    out
}

/// Whether primitives that run along curve samples stay within `tol` of
/// them: every sample within `tol` of a primitive (exact distances, stopping
/// at the first miss), and a few points of each primitive within `tol` of
/// the sample polyline (so no arc bulges away between samples). The full
/// two-sided check of the emitted blocks comes after the fit
/// ([`check_blocks`]).
fn within(curve: &[V2], prims: &[Prim], tol: f64, arcs: &GrblArcs, magnitude: f64) -> bool {
    // What grbl adds to each primitive when it executes it.
    let extra: Vec<f64> = prims
        .iter()
        .map(|q| match *q {
            Prim::Line { .. } => 0.0,
            Prim::Arc { radius, sweep, .. } => arcs.executed_error(radius, sweep, magnitude),
        })
        .collect();
    if extra.iter().any(|e| *e >= tol) {
        return false;
    }
    for p in curve {
        if prims
            .iter()
            .zip(&extra)
            .all(|(q, e)| q.distance(*p) + e > tol)
        {
            return false;
        }
    }
    let last = curve.len().saturating_sub(1);
    for (q, e) in prims.iter().zip(&extra) {
        for k in 1..16 {
            let p = q.sample(k as f64 / 16.0);
            let near = (0..last).any(|i| segment_distance(p, curve[i], curve[i + 1]) + e <= tol);
            if !near {
                return false;
            }
        }
    }
    true
}

/// The sampling step of the checks for a tolerance.
fn check_step(tol: f64) -> f64 {
    (tol * 40.0).clamp(0.01, 0.1)
}

/// Largest fitting end parameter from `ua` by bisection; `fits` builds and
/// checks a candidate. Returns the end and the candidate (None only if not
/// even the smallest span tried fits, which a valid curve never does).
fn reach<T>(ua: f64, ub: f64, mut fits: impl FnMut(f64) -> Option<T>) -> (f64, Option<T>) {
    if let Some(t) = fits(ub) {
        return (ub, Some(t));
    }
    let mut lo = ua;
    let mut hi = ub;
    let mut best = None;
    for _ in 0..48 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        match fits(mid) {
            Some(t) => {
                lo = mid;
                best = Some(t);
            }
            None => hi = mid,
        }
        if (hi - lo) <= (ub - ua) * 1e-9 {
            break;
        }
    }
    if best.is_some() {
        (lo, best)
    } else {
        (hi, None)
    }
}

/// Parameters where the curve's tangent turns abruptly (interior knots of
/// full multiplicity with a real corner), plus the ends.
fn corners(curve: &Nurbs<3>) -> Vec<f64> {
    let (u0, u1) = curve.domain();
    let mut out = vec![u0];
    let knots = curve.knots();
    let p = curve.degree();
    let mut c = Cursor::new();
    let mut i = p + 1;
    while i < knots.len().saturating_sub(p + 1) {
        let k = knots[i];
        let mult = knots.iter().filter(|&&x| x == k).count();
        if mult >= p && k > u0 && k < u1 {
            let h = (u1 - u0) * 1e-9;
            let [_, dl] = curve.derivs::<2>(k - h, &mut c);
            let [_, dr] = curve.derivs::<2>(k + h, &mut c);
            let angle = (dl.normalize().dot(&dr.normalize()))
                .clamp(-1.0, 1.0)
                .acos();
            if !angle.is_finite() || angle > 1e-6 {
                out.push(k);
            }
        }
        i += mult.max(1);
    }
    out.push(u1);
    out.dedup();
    out
}

/// Which principal plane a curve lies in, if any.
fn plane_of(curve: &Nurbs<3>) -> Option<Plane> {
    let pts = curve.points();
    let flat = |axis: usize| {
        let lo = pts.iter().map(|p| p[axis]).fold(f64::INFINITY, f64::min);
        let hi = pts
            .iter()
            .map(|p| p[axis])
            .fold(f64::NEG_INFINITY, f64::max);
        hi - lo <= 1e-9
    };
    if flat(2) {
        Some(Plane::XY)
    } else if flat(1) {
        Some(Plane::ZX)
    } else if flat(0) {
        Some(Plane::YZ)
    } else {
        None
    }
}

/// Fits a NURBS with G2/G3 (planar curves) or G1 (others) blocks whose
/// path, as grbl executes it with `arcs`, stays within `tolerance_mm`; every
/// block is checked after rounding to `decimals`.
pub fn fit_nurbs(
    curve: &Nurbs<3>,
    tolerance_mm: f64,
    decimals: u8,
    arcs: &GrblArcs,
) -> std::result::Result<FittedCurve, String> {
    let margin = rounding_margin(decimals);
    if tolerance_mm <= 2.0 * margin {
        return Err(format!(
            "tolerance {tolerance_mm} mm is too fine for {decimals} printed decimals (rounding alone moves a block {margin} mm)"
        ));
    }
    let mut fit_tol = tolerance_mm - margin;
    for _ in 0..8 {
        let fitted = match plane_of(curve) {
            Some(plane) => fit_planar(curve, plane, fit_tol, decimals, arcs),
            None => fit_chords(curve, fit_tol, decimals),
        };
        let dev = check_blocks(curve, &fitted, arcs);
        if dev <= tolerance_mm {
            return Ok(FittedCurve {
                max_deviation_mm: dev,
                ..fitted
            });
        }
        fit_tol *= 0.7;
    }
    Err(format!("no fit within {tolerance_mm} mm was found"))
}

/// The number of G1 chords a greedy chord approximation needs (each chord
/// the longest one within the tolerance): the comparison figure for the
/// biarc fit.
pub fn chord_blocks(curve: &Nurbs<3>, tolerance_mm: f64) -> usize {
    fit_chords(curve, tolerance_mm, 9).blocks.len()
}

fn fit_planar(
    curve: &Nurbs<3>,
    plane: Plane,
    tol: f64,
    decimals: u8,
    arcs: &GrblArcs,
) -> FittedCurve {
    let (a, b, n) = plane.axes();
    let c = Planar { curve, a, b };
    let mut cursor = Cursor::new();
    let start3 = curve.point(curve.domain().0, &mut cursor);
    let bbox = curve.bounding_box();
    let magnitude = (0..3)
        .map(|i| bbox.min[i].abs().max(bbox.max[i].abs()))
        .fold(0.0, f64::max);
    let normal = start3[n];
    let ds = check_step(tol);
    let mut prims: Vec<Prim> = Vec::new();
    let cuts = corners(curve);
    for w in cuts.windows(2) {
        let (run0, run1) = (w[0], w[1]);
        let mut ua = run0;
        while ua < run1 {
            let p0 = c.point(ua, &mut cursor);
            let t0 = c.tangent(ua, 1.0, &mut cursor);
            let (ub, pieces) = reach(ua, run1, |ub| {
                let mut cur = Cursor::new();
                let p1 = c.point(ub, &mut cur);
                let t1 = c.tangent(ub, -1.0, &mut cur);
                let pts = samples(&c, ua, ub, ds, &mut cur);
                // A straight chord first, then biarcs over a few tangent ratios.
                let chord = [Prim::Line { from: p0, to: p1 }];
                if within(&pts, &chord, tol, arcs, magnitude) {
                    return Some(vec![chord[0]]);
                }
                [1.0, 0.6, 1.6, 0.35, 2.8]
                    .into_iter()
                    .filter_map(|ratio| biarc(p0, t0, p1, t1, ratio))
                    .map(|pair| pair.map(|a| emittable(a, tol, arcs)))
                    .find(|pair| within(&pts, pair, tol, arcs, magnitude))
                    .map(|pair| pair.to_vec())
            });
            match pieces {
                Some(p) => prims.extend(p),
                None => prims.push(Prim::Line {
                    from: p0,
                    to: c.point(ub, &mut cursor),
                }),
            }
            if ub <= ua {
                break;
            }
            ua = ub;
        }
    }
    let prims = merge(prims);
    let mut blocks = Vec::with_capacity(prims.len());
    let mut at = round3([start3[0], start3[1], start3[2]], decimals);
    let lift = |p: V2| {
        let mut q = [0.0; 3];
        q[a] = p[0];
        q[b] = p[1];
        q[n] = normal;
        round3(q, decimals)
    };
    for p in &prims {
        match *p {
            Prim::Line { to, .. } => {
                let to = lift(to);
                if to != at {
                    blocks.push(Block::Line { to });
                }
                at = to;
            }
            Prim::Arc {
                to,
                center,
                sweep,
                radius,
                ..
            } => {
                let to3 = lift(to);
                if to3 == at {
                    // A piece shorter than the printed resolution.
                    continue;
                }
                if radius > max_radius(tol) || sweep.abs() < 1e-4 {
                    blocks.push(Block::Line { to: to3 });
                } else {
                    let offsets = [
                        round(center[0] - at[a], decimals),
                        round(center[1] - at[b], decimals),
                    ];
                    blocks.push(Block::Arc {
                        to: to3,
                        offsets,
                        ccw: sweep > 0.0,
                    });
                }
                at = to3;
            }
        }
    }
    FittedCurve {
        plane,
        start: round3([start3[0], start3[1], start3[2]], decimals),
        blocks,
        max_deviation_mm: 0.0,
    }
}

fn round3(p: [f64; 3], decimals: u8) -> [f64; 3] {
    p.map(|v| round(v, decimals))
}

/// Joins consecutive arcs on the same circle and collinear lines.
fn merge(prims: Vec<Prim>) -> Vec<Prim> {
    let mut out: Vec<Prim> = Vec::with_capacity(prims.len());
    for p in prims {
        if let Some(last) = out.last_mut() {
            match (*last, p) {
                (
                    Prim::Arc {
                        from,
                        center: c0,
                        radius: r0,
                        sweep: s0,
                        ..
                    },
                    Prim::Arc {
                        to,
                        center: c1,
                        radius: r1,
                        sweep: s1,
                        ..
                    },
                ) if norm(sub(c0, c1)) < 1e-9 * r0.max(1.0)
                    && (r0 - r1).abs() < 1e-9 * r0.max(1.0)
                    && s0.signum() == s1.signum()
                    && (s0 + s1).abs() < 1.9 * std::f64::consts::PI =>
                {
                    *last = Prim::arc(from, to, c0, s0 + s1);
                    continue;
                }
                (Prim::Line { from, to: mid }, Prim::Line { to, .. })
                    if cross(unit(sub(mid, from)), unit(sub(to, mid))).abs() < 1e-12 =>
                {
                    *last = Prim::Line { from, to };
                    continue;
                }
                _ => {}
            }
        }
        out.push(p);
    }
    out
}

/// Greedy longest chords within `tol` (3D).
fn fit_chords(curve: &Nurbs<3>, tol: f64, decimals: u8) -> FittedCurve {
    let mut cursor = Cursor::new();
    let (u0, u1) = curve.domain();
    let start = curve.point(u0, &mut cursor);
    let ds = check_step(tol);
    let mut blocks = Vec::new();
    let mut ua = u0;
    while ua < u1 {
        let pa = curve.point(ua, &mut cursor);
        let (ub, to) = reach(ua, u1, |ub| {
            let mut cur = Cursor::new();
            let pb = curve.point(ub, &mut cur);
            let n = {
                let coarse: f64 = (0..16)
                    .map(|k| {
                        let s = ua + (ub - ua) * k as f64 / 16.0;
                        let e = ua + (ub - ua) * (k + 1) as f64 / 16.0;
                        (curve.point(e, &mut cur) - curve.point(s, &mut cur)).norm()
                    })
                    .fold(0.0, f64::max);
                16 * ((coarse / ds).ceil() as usize).clamp(1, 4096)
            };
            let ab = pb - pa;
            let l2 = ab.norm_squared();
            for k in 1..n {
                let p = curve.point(ua + (ub - ua) * k as f64 / n as f64, &mut cur);
                let t = if l2 > 0.0 {
                    ((p - pa).dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                if (p - (pa + ab * t)).norm() > tol {
                    return None;
                }
            }
            Some([pb[0], pb[1], pb[2]])
        });
        let to = to.unwrap_or_else(|| {
            let p = curve.point(ub, &mut cursor);
            [p[0], p[1], p[2]]
        });
        let to = round3(to, decimals);
        let at = match blocks.last() {
            Some(Block::Line { to } | Block::Arc { to, .. }) => *to,
            None => round3([start[0], start[1], start[2]], decimals),
        };
        if to != at {
            blocks.push(Block::Line { to });
        }
        if ub <= ua {
            break;
        }
        ua = ub;
    }
    FittedCurve {
        plane: Plane::XY,
        start: round3([start[0], start[1], start[2]], decimals),
        blocks,
        max_deviation_mm: 0.0,
    }
}

/// Rebuilds the blocks as grbl executes them (its arc chords included) and
/// measures their two-sided deviation from the curve (3D, dense sampling),
/// single-precision rounding included.
pub fn check_blocks(curve: &Nurbs<3>, fitted: &FittedCurve, arcs: &GrblArcs) -> f64 {
    let polyline = blocks_polyline(fitted, 0.005, arcs);
    let pts = dense_curve(curve, 0.005);
    let magnitude = polyline
        .iter()
        .flat_map(|p| p.iter())
        .fold(0.0f64, |m, v| m.max(v.abs()));
    let slack = if arcs.arc_tolerance_mm > 0.0 && fitted.arcs() > 0 {
        f32_slack(magnitude)
    } else {
        0.0
    };
    hausdorff_ordered(&pts, &polyline) + slack
}

/// The curve as points about `step_mm` apart along its length (the
/// parameter speed of a NURBS varies, so the spacing in u does too).
pub fn dense_curve(curve: &Nurbs<3>, step_mm: f64) -> Vec<[f64; 3]> {
    const COARSE: usize = 4096;
    let mut cursor = Cursor::new();
    let (u0, u1) = curve.domain();
    let at = |k: usize| u0 + (u1 - u0) * k as f64 / COARSE as f64;
    let mut pts = Vec::new();
    let mut prev = curve.point(u0, &mut cursor);
    pts.push([prev[0], prev[1], prev[2]]);
    for k in 0..COARSE {
        let next = curve.point(at(k + 1), &mut cursor);
        let n = (((next - prev).norm() / step_mm).ceil() as usize).clamp(1, 100_000);
        for i in 1..=n {
            let u = at(k) + (at(k + 1) - at(k)) * i as f64 / n as f64;
            let p = curve.point(u, &mut cursor);
            pts.push([p[0], p[1], p[2]]);
        }
        prev = next;
    }
    pts
}

/// The emitted path as a fine polyline, as grbl executes it: arcs as
/// `mc_arc`'s chords ([`GrblArcs::chords`]), or with `arcs` of tolerance 0
/// as the true arcs (centre = start + offsets, radius = |offsets|, then the
/// exact end point).
pub fn blocks_polyline(fitted: &FittedCurve, step_mm: f64, arcs: &GrblArcs) -> Vec<[f64; 3]> {
    let (a, b, n) = fitted.plane.axes();
    let mut out = vec![fitted.start];
    let mut at = fitted.start;
    let line = |out: &mut Vec<[f64; 3]>, at: [f64; 3], to: [f64; 3]| {
        let k = ((d3(at, to) / step_mm).ceil() as usize).clamp(1, 1_000_000);
        for i in 1..=k {
            let f = i as f64 / k as f64;
            out.push(std::array::from_fn(|j| at[j] + (to[j] - at[j]) * f));
        }
    };
    for blk in &fitted.blocks {
        match *blk {
            Block::Line { to } => {
                line(&mut out, at, to);
                at = to;
            }
            Block::Arc { to, offsets, ccw } if arcs.arc_tolerance_mm > 0.0 => {
                let mut from = at;
                for p in arcs.chords(at, offsets, to, ccw, fitted.plane) {
                    line(&mut out, from, p);
                    from = p;
                }
                at = to;
            }
            Block::Arc { to, offsets, ccw } => {
                let c = [at[a] + offsets[0], at[b] + offsets[1]];
                let r = offsets[0].hypot(offsets[1]);
                let s = [-offsets[0], -offsets[1]];
                let e = [to[a] - c[0], to[b] - c[1]];
                let mut sweep = cross(s, e).atan2(dot(s, e));
                if ccw && sweep <= 5e-7 {
                    sweep += std::f64::consts::TAU;
                } else if !ccw && sweep >= -5e-7 {
                    sweep -= std::f64::consts::TAU;
                }
                let a0 = s[1].atan2(s[0]);
                let k = ((r * sweep.abs() / step_mm).ceil() as usize).clamp(2, 200_000);
                for i in 1..k {
                    let ang = a0 + sweep * i as f64 / k as f64;
                    let mut p = at;
                    p[a] = c[0] + r * ang.cos();
                    p[b] = c[1] + r * ang.sin();
                    p[n] = at[n] + (to[n] - at[n]) * i as f64 / k as f64;
                    out.push(p);
                }
                out.push(to);
                at = to;
            }
        }
    }
    out
}

fn d3(p: [f64; 3], q: [f64; 3]) -> f64 {
    ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
}

fn seg3(p: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let t = if l2 > 0.0 {
        ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    d3(p, [a[0] + ab[0] * t, a[1] + ab[1] * t, a[2] + ab[2] * t])
}

/// Two-sided distance between two polylines that run the same way, each
/// point matched against a window of the other that advances with it.
pub fn hausdorff_ordered(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    one_way(a, b).max(one_way(b, a))
}

fn one_way(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    if b.len() < 2 {
        return a
            .iter()
            .map(|p| b.first().map_or(0.0, |q| d3(*p, *q)))
            .fold(0.0, f64::max);
    }
    let mut j = 0usize;
    let mut worst = 0.0f64;
    let last = b.len() - 1;
    let ratio = (b.len() as f64 / a.len().max(1) as f64).max(1.0);
    let window = (ratio * 8.0) as usize + 64;
    for p in a {
        let lo = j.saturating_sub(window);
        let hi = (j + window).min(last);
        let mut best = f64::INFINITY;
        let mut best_i = j;
        for i in lo..hi {
            let d = seg3(*p, b[i], b[i + 1]);
            if d < best {
                best = d;
                best_i = i;
            }
        }
        j = best_i;
        worst = worst.max(best);
    }
    worst
}

/// The path a program's moves ask for, as a polyline with points at most
/// about `step_mm` apart, from `start` (where the machine stands) through
/// every motion move (rapids and lines straight, arcs with their turns,
/// NURBS densely sampled): what a converted program's executed path is
/// measured against.
pub fn program_path(moves: &[Move], start: [f64; 3], step_mm: f64) -> Vec<[f64; 3]> {
    let mut out = vec![start];
    let line_to = |out: &mut Vec<[f64; 3]>, to: [f64; 3]| {
        let at = out.last().copied().unwrap_or(to);
        let n = ((d3(at, to) / step_mm).ceil() as usize).clamp(1, 10_000_000);
        for i in 1..=n {
            let f = i as f64 / n as f64;
            out.push(std::array::from_fn(|j| at[j] + (to[j] - at[j]) * f));
        }
    };
    for m in moves {
        match &m.kind {
            MoveKind::Rapid(l) | MoveKind::Line { geometry: l, .. } => {
                line_to(&mut out, l.to.xyz())
            }
            MoveKind::Arc { geometry: a, .. } => {
                line_to(&mut out, a.from.xyz());
                let (i0, i1, n) = a.plane.axes();
                let (from, to) = (a.from.xyz(), a.to.xyz());
                let turn = if a.clockwise {
                    -std::f64::consts::TAU
                } else {
                    std::f64::consts::TAU
                };
                let sweep = arc_sweep(a) + turn * f64::from(a.extra_turns);
                let r = (from[i0] - a.center[i0]).hypot(from[i1] - a.center[i1]);
                let a0 = (from[i1] - a.center[i1]).atan2(from[i0] - a.center[i0]);
                let k = ((r * sweep.abs() / step_mm).ceil() as usize).clamp(2, 10_000_000);
                for i in 1..k {
                    let f = i as f64 / k as f64;
                    let mut p = from;
                    p[i0] = a.center[i0] + r * (a0 + sweep * f).cos();
                    p[i1] = a.center[i1] + r * (a0 + sweep * f).sin();
                    p[n] = from[n] + (to[n] - from[n]) * f;
                    out.push(p);
                }
                out.push(to);
            }
            MoveKind::Nurbs { geometry, .. } => {
                line_to(&mut out, geometry.from.xyz());
                out.extend(dense_curve(&geometry.curve, step_mm));
            }
            _ => {}
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn convert(text: &str, options: &ConvertOptions) -> Vec<String> {
        convert_program(text, "t.nc", kerf_gcode::Config::default(), options)
            .unwrap()
            .lines
            .into_iter()
            .map(|l| l.text)
            .collect()
    }

    #[test]
    fn mc_arc_counts_its_segments_rounded_down() {
        let a = GrblArcs::new(0.01);
        // A half circle of radius 5: floor(7.854 / 0.31607) = 24.
        assert_eq!(a.segments(5.0, std::f64::consts::PI), 24);
        // Under one segment: grbl draws the chord.
        assert_eq!(a.segments(5.0, 0.05), 0);
        // The bulge of the rounded-down count: above $12, at most ~4x.
        let e = a.executed_error(5.0, std::f64::consts::PI, 0.0);
        assert!(e > 0.0107 && e < 0.0115, "{e}");
        let worst = (1..200)
            .map(|k| a.executed_error(5.0, k as f64 * 0.01, 0.0))
            .fold(0.0, f64::max);
        assert!(worst > 0.03 && worst < 0.045, "{worst}");
        assert_eq!(GrblArcs::new(0.0).executed_error(5.0, 1.0, 100.0), 0.0);
        // The chords end on the circle (up to the rotation's drift) and
        // at the target.
        let pts = a.chords(
            [0.0, 0.0, 0.0],
            [5.0, 0.0],
            [10.0, 0.0, 1.0],
            false,
            Plane::XY,
        );
        assert_eq!(pts.len(), 24);
        assert_eq!(*pts.last().unwrap(), [10.0, 0.0, 1.0]);
        for p in &pts {
            assert!(((p[0] - 5.0).hypot(p[1]) - 5.0).abs() < 1e-3, "{p:?}");
        }
    }

    #[test]
    fn the_first_motion_names_every_axis_unless_the_start_is_known() {
        let text = "G21 G90\nG0 X0 Y0 Z0\nG1 X10 F600\nG1 Y5\nG1 X0\nM2\n";
        let lines = convert(text, &ConvertOptions::default());
        assert_eq!(
            lines,
            [
                "G21 G90 G94 G17",
                "G0 X0 Y0 Z0",
                "G1 X10 F600",
                "Y5",
                "X0",
                "M2"
            ]
        );
        // At a known start equal to the target, nothing needs saying.
        let known = ConvertOptions {
            start_mm: Some([0.0; 3]),
            ..ConvertOptions::default()
        };
        assert_eq!(convert(text, &known)[1], "G1 X10 F600");
        // An arc first from an unknown start: a rapid to its start first.
        let lines = convert(
            "G17 G90\nG2 X10 Y0 I5 J0 F600\n",
            &ConvertOptions::default(),
        );
        assert_eq!(lines[1], "G0 X0 Y0 Z0");
        assert!(lines[2].starts_with("G2 X10 Y0 I5 J0"), "{lines:?}");
    }

    #[test]
    fn the_offset_turns_kerfs_coordinates_into_the_boards_work_coordinates() {
        let o = ConvertOptions {
            offset_mm: [2.0, 1.0, 10.0],
            start_mm: Some([5.0, -4.0, 2.0]),
            ..ConvertOptions::default()
        };
        let mut init = kerf_gcode::Config::default();
        init.initial_position.0[..3].copy_from_slice(&[7.0, -3.0, 12.0]);
        let c = convert_program("G1 X12 F600\nG2 X22 Y-3 I5 J0\n", "t", init, &o).unwrap();
        let lines: Vec<&str> = c.lines.iter().map(|l| l.text.as_str()).collect();
        assert_eq!(lines[1], "G1 X10 F600");
        assert!(lines[2].starts_with("G2 X20 Y-4 I5 J0"), "{lines:?}");
    }

    #[test]
    fn programmed_arcs_are_split_where_grbls_chords_would_leave_the_tolerance() {
        // A radius-2 quarter: at $12 = 0.004 grbl's 12 chords bulge 4.3 um,
        // within the 4.8 um budget; at $12 = 0.006 its 10 chords bulge
        // 6.2 um: pieces.
        let text = "G0 X2 Y0 Z0\nG3 X0 Y2 I-2 J0 F600\n";
        let fits = ConvertOptions {
            arcs: GrblArcs::new(0.004),
            ..ConvertOptions::default()
        };
        let c = convert_program(text, "t", kerf_gcode::Config::default(), &fits).unwrap();
        assert_eq!(c.stats.arcs_split + c.stats.arcs_as_lines, 0);
        let coarse = ConvertOptions {
            arcs: GrblArcs::new(0.006),
            ..ConvertOptions::default()
        };
        let c = convert_program(text, "t", kerf_gcode::Config::default(), &coarse).unwrap();
        assert_eq!(c.stats.arcs_split + c.stats.arcs_as_lines, 1, "{c:?}");
        // Each piece, as grbl executes it, within the budget.
        let arcs: Vec<&str> = c
            .lines
            .iter()
            .map(|l| l.text.as_str())
            .filter(|t| t.contains('I'))
            .collect();
        let budget = coarse.tolerance_mm - rounding_margin(4);
        if c.stats.arcs_split == 1 {
            let pieces = arcs.len() as f64;
            let sweep = std::f64::consts::FRAC_PI_2 / pieces;
            assert!(coarse.arcs.executed_error(2.0, sweep, 2.0) <= budget);
        }
        // A full circle with two extra turns: pieces under a turn each.
        let c = convert_program(
            "G0 X10 Y0 Z0\nG2 X10 Y0 Z-3 I-10 J0 P3 F600\n",
            "t",
            kerf_gcode::Config::default(),
            &ConvertOptions::default(),
        )
        .unwrap();
        let g2: Vec<&str> = c.lines.iter().map(|l| l.text.as_str()).skip(2).collect();
        assert_eq!(g2.len(), 3, "{g2:?}");
        assert!(g2[2].contains("Z-3"), "{g2:?}");
    }

    #[test]
    fn program_end_names_the_motion_word_again() {
        let mut moves = interpret(
            "G0 X0 Y0 Z0\nG1 X1 F100\nM2\n",
            "t",
            kerf_gcode::Config::default(),
        )
        .unwrap();
        // A stream that goes on after a program end (kerfd's programs
        // follow one another).
        let more = interpret("G1 X2 F100\n", "t", kerf_gcode::Config::default()).unwrap();
        moves.extend(more);
        let c = convert_moves(&moves, "t", &ConvertOptions::default()).unwrap();
        let lines: Vec<&str> = c.lines.iter().map(|l| l.text.as_str()).collect();
        assert_eq!(lines[3..], ["M2", "G1 X2"]);
    }
}
