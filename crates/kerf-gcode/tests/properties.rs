//! Properties: the printer and the parser agree, and no input panics the
//! parser or the interpreter.

use kerf_gcode::{Block, CommentKind, Interpreter, lines, parse_line, parse_line_into};
use proptest::prelude::*;

/// A block as the parser could produce it.
fn block() -> impl Strategy<Value = Block> {
    let letter = prop::sample::select("ABCDEFGHIJKLMPQRSTUVWXYZ".chars().collect::<Vec<_>>());
    let value = prop_oneof![
        (-100_000i64..100_000).prop_map(|v| v as f64 / 1000.0),
        (-1e14f64..1e14),
        (0u32..1000).prop_map(f64::from),
        Just(-0.0),
    ];
    let word = (letter, value);
    let text = "[a-zA-Z0-9 .,:;=+*/'\"é-]{0,20}";
    (
        any::<bool>(),
        prop::option::of(0u32..100_000),
        prop::collection::vec(word, 0..8),
        prop::collection::vec(text, 0..3),
        prop::option::of("[a-zA-Z0-9 ()()]{0,20}"),
        any::<bool>(),
    )
        .prop_map(|(delete, n, words, parens, semicolon, checksum)| {
            let mut b = Block::new(1);
            b.block_delete = delete;
            b.line_number = n;
            for (l, v) in words {
                b.push_word(l, v, 0);
            }
            for t in parens {
                b.push_comment(CommentKind::Paren, &t.replace(['(', ')'], ""), 0);
            }
            if let Some(t) = semicolon {
                b.push_comment(CommentKind::Semicolon, &t, 0);
            }
            if checksum {
                b.checksum = Some(0);
            }
            b
        })
}

proptest! {
    #[test]
    fn printed_blocks_parse_back_to_the_same_block(b in block()) {
        let text = b.to_string();
        let back = parse_line(1, &text).map_err(|e| TestCaseError::fail(format!("{text:?}: {e}")))?;
        prop_assert!(b.same_content(&back), "{text:?}\n{b:?}\n{back:?}");
    }

    #[test]
    fn print_parse_is_a_fixed_point_on_gcode_like_text(s in "[GXYZIJKFRPNM0-9 .+-]{0,40}") {
        if let Ok(b) = parse_line(1, &s) {
            let text = b.to_string();
            let back = parse_line(1, &text).map_err(|e| TestCaseError::fail(format!("{text:?}: {e}")))?;
            prop_assert!(b.same_content(&back), "{s:?} -> {text:?}");
        }
    }

    #[test]
    fn no_string_panics_the_parser_or_the_interpreter(s in "(?s).{0,400}") {
        run(s.as_bytes());
    }

    #[test]
    fn no_gcode_like_program_panics_the_interpreter(
        lines_ in prop::collection::vec("(G0?[0-9](\\.[0-9])? |M[0-9]{1,2} |[XYZABCIJKRPQLFSTH]-?[0-9]{0,3}(\\.[0-9]{0,3})? ){0,6}", 0..40)
    ) {
        run(lines_.join("\n").as_bytes());
    }
}

fn run(text: &[u8]) {
    let mut interp = Interpreter::default();
    let mut block = Block::default();
    let mut moves = Vec::new();
    for (n, line) in lines(text) {
        if parse_line_into(n, line, &mut block).is_ok() {
            let _ = interp.block(&block, &mut moves);
        }
        moves.clear();
    }
    let _ = interp.finish();
}

#[test]
fn numbers_are_correctly_rounded() {
    // Values whose shortest decimal forms are the inputs, and ones beyond the fast path.
    for s in [
        "0.1",
        "0.30000000000000004",
        "123456.789",
        "900719925474.0993",
        "12345678901234.5678901",
        "0.000000000000000000000000123",
        "1.7976931348623157",
    ] {
        let b = parse_line(1, &format!("X{s}")).unwrap();
        assert_eq!(b.words[0].value, s.parse::<f64>().unwrap(), "{s}");
    }
}
