//! kerf's G-code errors as grbl's `error:N` numbers.
//!
//! grbl senders show the number with grbl's own wording, so each of kerf's
//! error kinds maps onto the grbl error that describes the same refusal;
//! where grbl has no such refusal (kerf's NURBS, checksums) the nearest one
//! is used. The table is in docs/protocol.md ("kerfd: G-code errors").

use kerf_gcode::ErrorKind as K;
use kerf_grbl::ErrorCode as E;

/// The `error:N` a line refused by kerf's parser or interpreter earns.
pub fn grbl_error(kind: &K) -> E {
    match kind {
        K::UnexpectedChar { .. } | K::UnclosedComment | K::NestedComment | K::CommentNotUtf8 => {
            E::ExpectedCommandLetter
        }
        K::ExpectedNumber { .. } | K::NumberOutOfRange { .. } => E::BadNumberFormat,
        K::ParametersUnsupported
        | K::ExpressionsUnsupported
        | K::OWordUnsupported
        | K::ChecksumMismatch { .. }
        | K::MalformedChecksum
        | K::PercentNotAlone
        | K::UnknownGCode { .. }
        | K::UnknownMCode { .. }
        | K::Unsupported { .. }
        | K::UnsupportedAxis { .. }
        | K::NurbsWordNotAllowed { .. }
        | K::NurbsInterrupted { .. }
        | K::NurbsG53WithoutG52
        | K::NurbsAxisNotAllowed { .. } => E::UnsupportedCommand,
        K::LineTooLong { .. } => E::Overflow,
        K::BadLineNumber => E::InvalidLineNumber,
        K::ModalGroupConflict { .. } => E::ModalGroupViolation,
        K::RepeatedWord { .. } => E::WordRepeated,
        K::UnusedWord { .. } | K::ArcWrongPlaneOffset { .. } => E::UnusedWords,
        K::AxisWordsWithoutMotion { .. } => E::AxisWordsExist,
        K::NoFeedRate { .. } | K::ZeroFeedRate { .. } | K::InverseTimeNoF => E::UndefinedFeedRate,
        K::NegativeValue { .. } | K::NurbsWeightNotPositive { .. } => E::NegativeValue,
        K::ArcNoCentre { .. } => E::NoOffsetsInPlane,
        K::ArcMixedFormat | K::ArcBadRadius { .. } => E::ArcRadiusError,
        K::ArcRadiusMismatch { .. } => E::InvalidTarget,
        K::ArcNoEndPoint { .. } => E::NoAxisWordsInPlane,
        K::DwellNoTime | K::NurbsMissingKnot | K::NurbsMissingWeight => E::ValueWordMissing,
        K::BadInteger { .. } | K::NurbsBadOrder { .. } => E::CommandValueNotInteger,
        K::UnknownTool { .. } | K::NurbsTooLong { .. } | K::NurbsBadQ { .. } => E::MaxValueExceeded,
        K::WordClaimedTwice { .. } => E::AxisCommandConflict,
        K::G53WithoutLinear => E::G53InvalidMotionMode,
        K::G92NoAxes | K::NurbsPlaneAxes { .. } | K::NurbsWeightWithoutPoint { .. } => {
            E::NoAxisWords
        }
        // The language: a value that does not read or compute is grbl's bad
        // number; the rest has no grbl counterpart (kerfd says what it is in
        // a [MSG:...] before the error).
        K::ExpressionSyntax { .. }
        | K::UnclosedExpression
        | K::UnknownOperator { .. }
        | K::UnknownFunction { .. }
        | K::ExpressionTooDeep { .. }
        | K::BadName { .. }
        | K::Arithmetic { .. }
        | K::UndefinedParameter { .. } => E::BadNumberFormat,
        K::BadParameterNumber { .. } | K::TooManyArguments { .. } | K::CallDepth { .. } => {
            E::MaxValueExceeded
        }
        K::BadOWordNumber { .. } => E::CommandValueNotInteger,
        K::OWordNotFirst
        | K::ReadOnlyParameter { .. }
        | K::MachineParameter { .. }
        | K::OWordSyntax { .. }
        | K::Structure { .. }
        | K::Unterminated { .. }
        | K::NotDefined { .. }
        | K::SubroutineFile { .. }
        | K::BlockLimit { .. }
        | K::Abort { .. }
        | K::Fanuc { .. }
        | K::NotExecuted { .. }
        | K::Redefined { .. }
        | K::SubroutineHasErrors { .. } => E::UnsupportedCommand,
        K::Nurbs(_)
        | K::NurbsUnterminated { .. }
        | K::NurbsPointAfterKnots { .. }
        | K::NurbsStartNotCurrent { .. } => E::InvalidTarget,
        K::G10 { .. } | K::Cycle { .. } | K::Io { .. } => E::ValueWordMissing,
        K::CutterComp { .. } | K::Probe { .. } | K::Offsets { .. } => E::InvalidTarget,
        K::SpindleNotReady { .. } | K::ModalState { .. } => E::UnsupportedCommand,
        K::ToolTable { .. } | K::StateFile { .. } => E::SettingReadFail,
        K::OutsideTravel { .. } => E::TravelExceeded,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(line: &str, expected: u8) {
        let mut interp = kerf_gcode::Interpreter::default();
        let mut moves = Vec::new();
        let err = match kerf_gcode::parse_line(1, line) {
            Err(e) => e,
            Ok(block) => interp.block(&block, &mut moves).unwrap_err(),
        };
        assert_eq!(grbl_error(&err.kind).number(), expected, "{line}: {err}");
    }

    #[test]
    fn kerf_errors_get_the_grbl_number_of_the_same_refusal() {
        check("G1 X1", 22);
        check("G1 G0 X1", 21);
        check("G1 X1 X2 F100", 25);
        check("G0 X", 2);
        check("G0 X1 @", 1);
        check("G99.9", 20);
        check("M123", 20);
        check("X1", 31);
        check("G4", 28);
        check("G53 G2 X1 I1 F100", 30);
        check("G1 X1 F-100", 4);
        check("G2 X1 F100", 35);
        check("#1=2", 20);
    }
}
