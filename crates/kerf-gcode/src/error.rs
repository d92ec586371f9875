//! The crate's one error type and its warnings, each with a stable code.
//!
//! Codes are grouped by stage: `E01xx` lexical (reading a line into a
//! [`Block`](crate::Block)), `E02xx` modal interpretation, `E03xx` NURBS,
//! `E05xx` the language (parameters, expressions, O-words). Warnings
//! are `W0xxx`. A code never changes meaning once released; docs/gcode.md has an
//! entry and an example for each.

use kerf_geom::NurbsError;

/// An error at a place in the program: 1-based source line and byte column.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{line}:{column}: error[{}]: {kind}", kind.code())]
pub struct Error {
    pub line: u32,
    /// 1-based byte column in the line (the CLI turns it into a character column).
    pub column: u32,
    pub kind: ErrorKind,
    /// Where the line is when it is not simply the line just read: a
    /// subroutine file, a line kept in a structure, the calls that led there.
    pub context: Option<Box<Context>>,
}

/// The place of an error raised on a line the language layer kept: inside
/// a structure, a subroutine, a subroutine file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Context {
    /// The subroutine file the line is in; None for the program itself.
    pub file: Option<String>,
    /// The source line, for the caret.
    pub source: Option<String>,
    /// The calls that led to the line, outermost first.
    pub calls: Vec<CallSite>,
}

/// A subroutine call on the way to an error.
#[derive(Debug, Clone, PartialEq)]
pub struct CallSite {
    /// `o<name>`, `o100` or `O100` (Fanuc).
    pub name: String,
    /// The file of the calling line (None: the program).
    pub file: Option<String>,
    pub line: u32,
    pub column: u32,
}

impl Error {
    pub fn new(line: u32, column: u32, kind: ErrorKind) -> Self {
        Self {
            line,
            column,
            kind,
            context: None,
        }
    }
    pub fn code(&self) -> &'static str {
        self.kind.code()
    }
    /// The subroutine file of the error (None: the program itself).
    pub fn file(&self) -> Option<&str> {
        self.context.as_ref().and_then(|c| c.file.as_deref())
    }
    /// The source line, when the error carries it.
    pub fn source(&self) -> Option<&str> {
        self.context.as_ref().and_then(|c| c.source.as_deref())
    }
    /// The calls that led to the error, outermost first.
    pub fn calls(&self) -> &[CallSite] {
        self.context.as_ref().map_or(&[], |c| c.calls.as_slice())
    }
    /// The calls that led to the error, innermost first, one text each:
    /// `in o<inner> called at prog.ngc:12:1`; a recursion is one frame and a
    /// count. `program` names the program's own file.
    pub fn call_frames(&self, program: &str) -> Vec<String> {
        let mut out = Vec::new();
        let mut frames = self.calls().iter().rev().peekable();
        while let Some(c) = frames.next() {
            let mut times = 1;
            while frames.peek().is_some_and(|n| *n == c) {
                frames.next();
                times += 1;
            }
            let file = c.file.as_deref().unwrap_or(program);
            let mut s = format!("in {} called at {file}:{}:{}", c.name, c.line, c.column);
            if times > 1 {
                s.push_str(&format!(" ({times} times)"));
            }
            out.push(s);
        }
        out
    }

    /// [`call_frames`](Self::call_frames) on one line, or None outside
    /// subroutines.
    pub fn call_chain(&self, program: &str) -> Option<String> {
        let frames = self.call_frames(program);
        (!frames.is_empty()).then(|| frames.join(", "))
    }
}

/// What went wrong. The message names what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ErrorKind {
    // --- E01xx: lexical -------------------------------------------------
    #[error(
        "unexpected character {found:?}; expected a word (letter and number), a comment, or the end of the line"
    )]
    UnexpectedChar { found: char },
    #[error("expected a number after '{letter}'")]
    ExpectedNumber { letter: char },
    #[error("the number after '{letter}' is out of range (magnitude must be below 1e15)")]
    NumberOutOfRange { letter: char },
    #[error("comment is not closed: expected ')' before the end of the line")]
    UnclosedComment,
    #[error("'(' inside a comment: comments do not nest")]
    NestedComment,
    #[error("comment is not valid UTF-8")]
    CommentNotUtf8,
    #[error("parameters ('#') are not supported")]
    ParametersUnsupported,
    #[error("expressions ('[...]') are not supported")]
    ExpressionsUnsupported,
    #[error(
        "O-word subroutines and control flow are not supported; a program number 'O' must stand alone on its line"
    )]
    OWordUnsupported,
    #[error("checksum mismatch: the line says *{given}, its bytes before '*' give *{computed}")]
    ChecksumMismatch { given: u32, computed: u8 },
    #[error(
        "malformed checksum: expected '*' followed by a number 0 to 255 at the end of the line"
    )]
    MalformedChecksum,
    #[error("line is longer than {max} bytes")]
    LineTooLong { max: usize },
    #[error(
        "line number 'N' must be a whole number from 0 to 4294967295 and come first in the block"
    )]
    BadLineNumber,
    #[error("'%' (program delimiter) must stand alone on its line")]
    PercentNotAlone,
    #[error("an O-word must come first on its line (after N)")]
    OWordNotFirst,

    // --- E02xx: modal interpretation ------------------------------------
    #[error(
        "{first} and {second} are in the same modal group ({group}); a block may hold only one"
    )]
    ModalGroupConflict {
        group: &'static str,
        first: String,
        second: String,
    },
    #[error("word '{letter}' appears twice in the block")]
    RepeatedWord { letter: char },
    #[error("unknown G code G{code}")]
    UnknownGCode { code: String },
    #[error("unknown M code M{code}")]
    UnknownMCode { code: String },
    #[error("{what} is not supported")]
    Unsupported { what: String },
    #[error("word '{letter}' is not used by any code in this block{hint}")]
    UnusedWord { letter: char, hint: &'static str },
    #[error(
        "axis words need a motion mode: program G0, G1, G2, G3, G06.2 or G5.2 (the active mode is {mode})"
    )]
    AxisWordsWithoutMotion { mode: &'static str },
    #[error("{motion} needs a feed rate: program F (a positive number) first")]
    NoFeedRate { motion: &'static str },
    #[error("{motion} with zero feed rate")]
    ZeroFeedRate { motion: &'static str },
    #[error("'{letter}' must not be negative (found {value})")]
    NegativeValue { letter: char, value: f64 },
    #[error("arc needs a centre: program {offsets} (centre offsets) or R (radius)")]
    ArcNoCentre { offsets: &'static str },
    #[error("arc has both R and centre offsets; program one or the other")]
    ArcMixedFormat,
    #[error(
        "arc radius differs at start ({start_mm:.4} mm) and end ({end_mm:.4} mm) by more than {tolerance_mm:.4} mm"
    )]
    ArcRadiusMismatch {
        start_mm: f64,
        end_mm: f64,
        tolerance_mm: f64,
    },
    #[error("{reason}")]
    ArcBadRadius { reason: String },
    #[error("arc needs an end point in the {plane} plane: program {axes}")]
    ArcNoEndPoint {
        plane: &'static str,
        axes: &'static str,
    },
    #[error("'{letter}' is not a centre offset in the {plane} plane (use {offsets})")]
    ArcWrongPlaneOffset {
        letter: char,
        plane: &'static str,
        offsets: &'static str,
    },
    #[error("G4 (dwell) needs P, the time in seconds")]
    DwellNoTime,
    #[error("'{letter}' must be {expected} (found {value})")]
    BadInteger {
        letter: char,
        expected: &'static str,
        value: f64,
    },
    #[error("{reason}")]
    UnknownTool { reason: String },
    #[error("{first} and {second} both use '{letter}'; put them in separate blocks")]
    WordClaimedTwice {
        letter: char,
        first: &'static str,
        second: &'static str,
    },
    #[error("G53 (machine coordinates) needs G0 or G1 as the motion")]
    G53WithoutLinear,
    #[error("G92 needs at least one axis word")]
    G92NoAxes,
    #[error("axis '{letter}' does not exist on a kerf machine (axes are X Y Z A B C)")]
    UnsupportedAxis { letter: char },
    #[error("inverse time (G93) needs F on every feed move")]
    InverseTimeNoF,
    #[error("G10: {reason}")]
    G10 { reason: String },
    #[error("{code}: {reason}")]
    Cycle { code: String, reason: String },
    #[error("cutter compensation: {reason}")]
    CutterComp { reason: String },
    #[error("{code} (probe): {reason}")]
    Probe { code: String, reason: String },
    #[error("{code}: {reason}")]
    Io { code: String, reason: String },
    #[error("{reason}")]
    SpindleNotReady { reason: String },
    #[error("{code}: {reason}")]
    ModalState { code: String, reason: String },
    #[error("{code}: {reason}")]
    Offsets { code: String, reason: String },
    #[error(
        "this move takes {axis} to {value:.3} {unit}, outside the machine's travel {min} .. {max} {unit}"
    )]
    OutsideTravel {
        axis: char,
        value: f64,
        min: f64,
        max: f64,
        unit: &'static str,
    },

    // --- E05xx: the language (parameters, expressions, O-words) ----------
    #[error("expected {expected}, found {found}")]
    ExpressionSyntax {
        expected: &'static str,
        found: String,
    },
    #[error("'[' is not closed: expected ']' before the end of the line")]
    UnclosedExpression,
    #[error(
        "unknown operator {found}: expected + - * / ** MOD EQ NE GT GE LT LE AND OR XOR, or ']'"
    )]
    UnknownOperator { found: String },
    #[error(
        "unknown function {name}: expected ABS ACOS ASIN ATAN COS EXP EXISTS FIX FUP LN ROUND SIN SQRT or TAN"
    )]
    UnknownFunction { name: String },
    #[error("expression nested more than {max} deep")]
    ExpressionTooDeep { max: u32 },
    #[error("{reason}")]
    BadName { reason: &'static str },
    #[error("{reason}")]
    Arithmetic { reason: String },
    #[error("a parameter number must be a whole number from 1 to 5601 (found {value})")]
    BadParameterNumber { value: f64 },
    #[error("named parameter #<{name}> is not defined (set it first, or test EXISTS[#<{name}>])")]
    UndefinedParameter { name: String },
    #[error("parameter {name} is read-only")]
    ReadOnlyParameter { name: String },
    #[error("{reason}")]
    MachineParameter { reason: String },
    #[error("{reason}")]
    OWordSyntax { reason: String },
    #[error("an O-word number must be a whole number, 0 or more (found {value})")]
    BadOWordNumber { value: f64 },
    #[error("{reason}")]
    Structure { reason: String },
    #[error("{what} is not closed by {end} before the end of the program")]
    Unterminated { what: String, end: String },
    #[error(
        "subroutine o{name} is not defined (define it in the program, or put {file} on [gcode] subroutine_path)"
    )]
    NotDefined { name: String, file: String },
    #[error("{reason}")]
    SubroutineFile { reason: String },
    #[error("subroutine calls nest more than {max} deep (LinuxCNC's limit)")]
    CallDepth { max: usize },
    #[error("more than {max} arguments in a call (#1 to #{max})")]
    TooManyArguments { max: usize },
    #[error(
        "more than {max} blocks executed by one statement: {what} does not end (the limit is [gcode] max_blocks)"
    )]
    BlockLimit { max: u64, what: String },
    #[error("program aborted: {}", message.trim())]
    Abort { message: String },
    #[error("{reason}")]
    Fanuc { reason: String },
    #[error("{what} was not executed: it has an error at line {line}")]
    NotExecuted { what: String, line: u32 },
    #[error("subroutine o{name} is already defined at line {line}{}", file.as_ref().map(|f| format!(" of {f}")).unwrap_or_default())]
    Redefined {
        name: String,
        line: u32,
        file: Option<String>,
    },
    #[error("subroutine o{name} has an error at line {line}{}, so it cannot be called", file.as_ref().map(|f| format!(" of {f}")).unwrap_or_default())]
    SubroutineHasErrors {
        name: String,
        line: u32,
        file: Option<String>,
    },

    // --- E03xx: NURBS ---------------------------------------------------
    #[error("invalid NURBS: {0}")]
    Nurbs(NurbsError),
    #[error("NURBS curve started here is not finished at the end of the program ({missing})")]
    NurbsUnterminated { missing: String },
    #[error(
        "control point after knot-only blocks: the curve ends with {rank} K-only blocks, then G00/G01/G02/G03"
    )]
    NurbsPointAfterKnots { rank: usize },
    #[error("every control point block needs a knot K")]
    NurbsMissingKnot,
    #[error(
        "the first control point ({point}) is not the current position ({current}); a NURBS must start where the tool is"
    )]
    NurbsStartNotCurrent { point: String, current: String },
    #[error("{letter} (NURBS {what}) must be a whole number from {min} to {max} (found {value})")]
    NurbsBadOrder {
        letter: char,
        what: &'static str,
        min: usize,
        max: usize,
        value: f64,
    },
    #[error("{what} is not allowed inside a NURBS definition (allowed: {allowed})")]
    NurbsWordNotAllowed { what: String, allowed: &'static str },
    #[error("{motion} before the NURBS curve started at line {start_line} is complete ({missing})")]
    NurbsInterrupted {
        motion: String,
        start_line: u32,
        missing: String,
    },
    #[error("G5.3 without a G5.2 curve to end")]
    NurbsG53WithoutG52,
    #[error("a control point needs both {first} and {second} (only {given} given)")]
    NurbsPlaneAxes {
        first: char,
        second: char,
        given: char,
    },
    #[error("G5.2 control point needs a positive weight P (only the first block may leave it out)")]
    NurbsMissingWeight,
    #[error("NURBS weight {letter}{value} must be positive")]
    NurbsWeightNotPositive { letter: char, value: f64 },
    #[error("'{letter}' is not allowed in a {dialect} curve: {reason}")]
    NurbsAxisNotAllowed {
        letter: char,
        dialect: &'static str,
        reason: &'static str,
    },
    #[error("NURBS curve has more than {max} control points")]
    NurbsTooLong { max: usize },
    #[error("Q (LinuxCNC G6.2 conversion method) must be 1, 2 or 3 (found {value})")]
    NurbsBadQ { value: f64 },
    #[error(
        "P (G5.2 weight) without {first} {second} is allowed only on the first block of the curve"
    )]
    NurbsWeightWithoutPoint { first: char, second: char },

    // --- E04xx: the machine's files (tool table, state file) --------------
    #[error("tool table: {reason}")]
    ToolTable { reason: String },
    #[error("state file: {reason}")]
    StateFile { reason: String },
}

impl ErrorKind {
    /// The stable code, e.g. `E0101`.
    pub fn code(&self) -> &'static str {
        use ErrorKind::*;
        match self {
            UnexpectedChar { .. } => "E0101",
            ExpectedNumber { .. } => "E0102",
            NumberOutOfRange { .. } => "E0103",
            UnclosedComment => "E0104",
            NestedComment => "E0105",
            CommentNotUtf8 => "E0106",
            ParametersUnsupported => "E0107",
            ExpressionsUnsupported => "E0108",
            OWordUnsupported => "E0109",
            ChecksumMismatch { .. } => "E0110",
            MalformedChecksum => "E0111",
            LineTooLong { .. } => "E0112",
            BadLineNumber => "E0113",
            PercentNotAlone => "E0114",
            OWordNotFirst => "E0526",
            ModalGroupConflict { .. } => "E0201",
            RepeatedWord { .. } => "E0202",
            UnknownGCode { .. } => "E0203",
            UnknownMCode { .. } => "E0204",
            Unsupported { .. } => "E0205",
            UnusedWord { .. } => "E0206",
            AxisWordsWithoutMotion { .. } => "E0207",
            NoFeedRate { .. } => "E0208",
            ZeroFeedRate { .. } => "E0209",
            NegativeValue { .. } => "E0210",
            ArcNoCentre { .. } => "E0211",
            ArcMixedFormat => "E0212",
            ArcRadiusMismatch { .. } => "E0213",
            ArcBadRadius { .. } => "E0214",
            ArcNoEndPoint { .. } => "E0215",
            ArcWrongPlaneOffset { .. } => "E0216",
            DwellNoTime => "E0217",
            BadInteger { .. } => "E0218",
            UnknownTool { .. } => "E0219",
            WordClaimedTwice { .. } => "E0220",
            G53WithoutLinear => "E0221",
            G92NoAxes => "E0222",
            UnsupportedAxis { .. } => "E0223",
            InverseTimeNoF => "E0224",
            G10 { .. } => "E0225",
            Cycle { .. } => "E0226",
            CutterComp { .. } => "E0227",
            Probe { .. } => "E0228",
            Io { .. } => "E0229",
            SpindleNotReady { .. } => "E0230",
            ModalState { .. } => "E0231",
            Offsets { .. } => "E0232",
            OutsideTravel { .. } => "E0233",
            ToolTable { .. } => "E0401",
            StateFile { .. } => "E0402",
            ExpressionSyntax { .. } => "E0501",
            UnclosedExpression => "E0502",
            UnknownOperator { .. } => "E0503",
            UnknownFunction { .. } => "E0504",
            ExpressionTooDeep { .. } => "E0505",
            BadName { .. } => "E0506",
            Arithmetic { .. } => "E0507",
            BadParameterNumber { .. } => "E0508",
            UndefinedParameter { .. } => "E0509",
            ReadOnlyParameter { .. } => "E0510",
            MachineParameter { .. } => "E0511",
            OWordSyntax { .. } => "E0512",
            BadOWordNumber { .. } => "E0513",
            Structure { .. } => "E0514",
            Unterminated { .. } => "E0515",
            NotDefined { .. } => "E0516",
            SubroutineFile { .. } => "E0517",
            CallDepth { .. } => "E0518",
            TooManyArguments { .. } => "E0519",
            BlockLimit { .. } => "E0520",
            Abort { .. } => "E0521",
            Fanuc { .. } => "E0522",
            NotExecuted { .. } => "E0523",
            Redefined { .. } => "E0524",
            SubroutineHasErrors { .. } => "E0525",
            Nurbs(_) => "E0301",
            NurbsUnterminated { .. } => "E0302",
            NurbsPointAfterKnots { .. } => "E0303",
            NurbsMissingKnot => "E0304",
            NurbsStartNotCurrent { .. } => "E0305",
            NurbsBadOrder { .. } => "E0306",
            NurbsWordNotAllowed { .. } => "E0307",
            NurbsInterrupted { .. } => "E0308",
            NurbsG53WithoutG52 => "E0309",
            NurbsPlaneAxes { .. } => "E0310",
            NurbsMissingWeight => "E0311",
            NurbsWeightNotPositive { .. } => "E0312",
            NurbsAxisNotAllowed { .. } => "E0313",
            NurbsTooLong { .. } => "E0314",
            NurbsBadQ { .. } => "E0315",
            NurbsWeightWithoutPoint { .. } => "E0316",
        }
    }
}

/// Every error code, in order (docs and fixtures are checked against this list).
/// E0104 (unclosed comment) is retired: a `(` comment runs to the end of the
/// line, as grbl reads it.
pub const ERROR_CODES: &[&str] = &[
    "E0101", "E0102", "E0103", "E0105", "E0106", "E0107", "E0108", "E0109", "E0110", "E0111",
    "E0112", "E0113", "E0114", "E0201", "E0202", "E0203", "E0204", "E0205", "E0206", "E0207",
    "E0208", "E0209", "E0210", "E0211", "E0212", "E0213", "E0214", "E0215", "E0216", "E0217",
    "E0218", "E0219", "E0220", "E0221", "E0222", "E0223", "E0224", "E0225", "E0226", "E0227",
    "E0228", "E0229", "E0230", "E0231", "E0232", "E0233", "E0301", "E0302", "E0303", "E0304",
    "E0305", "E0306", "E0307", "E0308", "E0309", "E0310", "E0311", "E0312", "E0313", "E0314",
    "E0315", "E0316", "E0401", "E0402", "E0501", "E0502", "E0503", "E0504", "E0505", "E0506",
    "E0507", "E0508", "E0509", "E0510", "E0511", "E0512", "E0513", "E0514", "E0515", "E0516",
    "E0517", "E0518", "E0519", "E0520", "E0521", "E0522", "E0523", "E0524", "E0525", "E0526",
];

/// Something accepted but worth telling: the program runs, perhaps not as its
/// author's controller would have run it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{line}:{column}: warning[{}]: {kind}", kind.code())]
pub struct Warning {
    pub line: u32,
    pub column: u32,
    pub kind: WarningKind,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WarningKind {
    #[error(
        "Q{value} (LinuxCNC's G6.2 conversion method) is ignored: kerf interpolates the NURBS itself"
    )]
    G62QIgnored { value: f64 },
    #[error("L{value} is ignored: LinuxCNC's G5.2 uses order 3 unless L is above 3")]
    G52LowOrderIgnored { value: f64 },
    #[error("blocks after the end of the program ({end}) are not executed")]
    AfterProgramEnd { end: &'static str },
    #[error(
        "tool {tool} is not in the tool table: its offsets and diameter are taken as 0 (no tool table was given)"
    )]
    ToolNotInTable { tool: u32 },
    #[error(
        "G96 (constant surface speed): kerf sets {rpm:.0} rpm for X {radius_mm:.3} mm where the spindle speed is set, and does not follow X while it moves"
    )]
    ConstantSurfaceSpeed { rpm: f64, radius_mm: f64 },
    #[error(
        "M73 at the top level: there is no subroutine return to restore at; the state is saved anyway"
    )]
    M73TopLevel,
    #[error("the grbl setting {text:?} is ignored: kerf's settings are its config")]
    GrblLineIgnored { text: String },
    #[error(
        "({what},...) comments are ignored: kerf writes no log or probe files and runs no Python (reported once)"
    )]
    ActiveCommentIgnored { what: String },
}

impl WarningKind {
    pub fn code(&self) -> &'static str {
        match self {
            WarningKind::G62QIgnored { .. } => "W0001",
            WarningKind::G52LowOrderIgnored { .. } => "W0002",
            WarningKind::AfterProgramEnd { .. } => "W0003",
            WarningKind::ToolNotInTable { .. } => "W0005",
            WarningKind::ConstantSurfaceSpeed { .. } => "W0006",
            WarningKind::M73TopLevel => "W0007",
            WarningKind::GrblLineIgnored { .. } => "W0008",
            WarningKind::ActiveCommentIgnored { .. } => "W0101",
        }
    }
}

/// Every warning code, in order.
pub const WARNING_CODES: &[&str] = &[
    "W0001", "W0002", "W0003", "W0005", "W0006", "W0007", "W0008", "W0101",
];
