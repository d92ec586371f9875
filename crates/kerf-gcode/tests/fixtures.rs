//! Data-driven tests: every `tests/fixtures/<dir>/<name>.ngc` (or `.nc`) runs
//! through the parser and the interpreter, and what comes out is compared with
//! `<name>.out` beside it. `BLESS=1 cargo test -p kerf-gcode --test fixtures`
//! rewrites the `.out` files (review the diff before committing).
//!
//! - `parse/`: the blocks as the parser reads them (words, comments, flags).
//! - `accept/`: the canonical moves (and warnings) of accepted constructs.
//! - `errors/`: one file per error code `E....`; the output must hold that code.
//! - the shipped programs in `programs/` must check clean; their moves are in
//!   `tests/fixtures/programs/<file>.out`.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use kerf_gcode::{
    Block, Collect, CommentKind, Config, Event, Interpreter, MemorySubroutines, Move, MoveKind,
    Options, Parameters, Position, Program, Tool, lines, parse_line_into,
};

fn fixtures(dir: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| matches!(p.extension().and_then(|x| x.to_str()), Some("ngc" | "nc")))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no fixtures in {}", root.display());
    files
}

/// Compares `actual` with the `.out` file next to `input` (or writes it).
fn check(input: &Path, expected_path: &Path, actual: &str) {
    if std::env::var_os("BLESS").is_some() {
        std::fs::write(expected_path, actual).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(expected_path).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (run with BLESS=1 to create it)",
            expected_path.display()
        )
    });
    if expected != actual {
        panic!(
            "{}: output differs from {}\n--- expected\n{expected}\n--- actual\n{actual}",
            input.display(),
            expected_path.display()
        );
    }
}

fn out_path(input: &Path) -> PathBuf {
    input.with_extension("out")
}

fn num(v: f64) -> String {
    let r = (v * 1e6).round() / 1e6 + 0.0;
    format!("{r}")
}

fn pos(p: &Position) -> String {
    let mut s = format!("X{} Y{} Z{}", num(p.0[0]), num(p.0[1]), num(p.0[2]));
    for (i, l) in ["A", "B", "C"].iter().enumerate() {
        if p.0[3 + i] != 0.0 {
            let _ = write!(s, " {l}{}", num(p.0[3 + i]));
        }
    }
    s
}

fn render_move(m: &Move) -> String {
    let body = match &m.kind {
        MoveKind::Rapid(g) => format!("rapid to {}", pos(&g.to)),
        MoveKind::Line {
            geometry,
            feed_mm_s,
            path,
        } => {
            format!(
                "line to {} feed {} mm/s {:?}",
                pos(&geometry.to),
                num(*feed_mm_s),
                path
            )
        }
        MoveKind::Arc {
            geometry: a,
            feed_mm_s,
            path,
        } => format!(
            "arc {} {:?} to {} centre {} {} {} turns +{} feed {} mm/s {:?}",
            if a.clockwise { "cw" } else { "ccw" },
            a.plane,
            pos(&a.to),
            num(a.center[0]),
            num(a.center[1]),
            num(a.center[2]),
            a.extra_turns,
            num(*feed_mm_s),
            path
        ),
        MoveKind::Nurbs {
            geometry: n,
            feed_mm_s,
            path,
        } => {
            let c = &n.curve;
            let mut s = format!(
                "nurbs {:?} degree {} from {} to {} feed {} mm/s {:?}\n    points",
                n.dialect,
                c.degree(),
                pos(&n.from),
                pos(&n.to),
                num(*feed_mm_s),
                path
            );
            for (p, w) in c.points().iter().zip(c.weights()) {
                let _ = write!(
                    s,
                    " ({} {} {} w{})",
                    num(p[0]),
                    num(p[1]),
                    num(p[2]),
                    num(*w)
                );
            }
            s.push_str("\n    knots");
            for k in c.knots() {
                let _ = write!(s, " {}", num(*k));
            }
            s
        }
        other => format!("{other:?}"),
    };
    format!("L{} {body}", m.line)
}

/// Settings from `;kerf-config ...` lines of a fixture:
/// `work N X.. Y.. Z..` (G54 is 1), `tool N LENGTH_MM`, `max_nurbs_points N`,
/// `skip_deleted_blocks`, `plain` (no language layer, see [`run`]),
/// `max_blocks N` ([`Options`]), `subroutine NAME LINE|LINE|...` (a
/// subroutine file).
fn config(text: &[u8]) -> Config {
    let mut c = Config::default();
    for (_, line) in lines(text) {
        let Some(rest) = std::str::from_utf8(line)
            .ok()
            .and_then(|l| l.strip_prefix(";kerf-config "))
        else {
            continue;
        };
        let w: Vec<&str> = rest.split_whitespace().collect();
        match w.as_slice() {
            ["work", n, axes @ ..] => {
                let i: usize = n.parse().unwrap();
                for a in axes {
                    let k = "XYZABC".find(&a[..1]).unwrap();
                    c.machine.coordinate_systems[i - 1].0[k] = a[1..].parse().unwrap();
                }
            }
            ["tool", n, len] => {
                let mut tool = Tool::default();
                tool.offset.0[2] = len.parse().unwrap();
                c.machine.tools.insert(n.parse().unwrap(), tool);
            }
            ["max_nurbs_points", n] => c.max_nurbs_points = n.parse().unwrap(),
            ["skip_deleted_blocks"] => c.skip_deleted_blocks = true,
            ["plain"] | ["max_blocks", _] | ["subroutine", ..] => {}
            other => panic!("unknown ;kerf-config {other:?}"),
        }
    }
    c
}

/// Runs a whole program and renders moves, messages, warnings and errors in
/// order: through the language layer ([`Program`]), or, with
/// `;kerf-config plain`, through the parser and the interpreter alone (as
/// kerfd's grbl jogs and startup blocks are read).
fn run(text: &[u8]) -> String {
    let plain = lines(text).any(|(_, l)| l == b";kerf-config plain");
    if plain {
        return run_plain(text);
    }
    let mut options = Options::default();
    let mut subs = MemorySubroutines::default();
    for (_, line) in lines(text) {
        let Some(rest) = std::str::from_utf8(line)
            .ok()
            .and_then(|l| l.strip_prefix(";kerf-config "))
        else {
            continue;
        };
        if let Some(n) = rest.strip_prefix("max_blocks ") {
            options.max_blocks = n.trim().parse().unwrap();
        } else if let Some(file) = rest.strip_prefix("subroutine ") {
            let (name, body) = file.split_once(' ').unwrap();
            subs.files.push((name.to_string(), body.replace('|', "\n")));
        }
    }
    let mut program = Program::new(Interpreter::new(config(text)), Parameters::new(), options);
    let mut sink = Collect::default();
    for (n, line) in lines(text) {
        program.line(n, line, &mut subs, &mut sink);
    }
    program.finish(&mut subs, &mut sink);
    let mut out = String::new();
    for e in &sink.events {
        match e {
            Event::Move(m) => {
                let _ = writeln!(out, "{}", render_move(m));
            }
            Event::Message(m) => {
                let _ = writeln!(out, "message {} at {}: {:?}", m.kind.name(), m.line, m.text);
            }
            Event::Warning(w) => {
                let _ = writeln!(
                    out,
                    "warning {} at {}:{}: {}",
                    w.kind.code(),
                    w.line,
                    w.column,
                    w.kind
                );
            }
            Event::Error(e) => {
                let _ = writeln!(
                    out,
                    "error {} at {}:{}: {}",
                    e.code(),
                    e.line,
                    e.column,
                    e.kind
                );
                if let Some(chain) = e.call_chain("program") {
                    let _ = writeln!(out, "    {chain}");
                }
            }
        }
    }
    out
}

fn run_plain(text: &[u8]) -> String {
    let mut interp = Interpreter::new(config(text));
    let mut out = String::new();
    let mut block = Block::default();
    let mut moves = Vec::new();
    for (n, line) in lines(text) {
        moves.clear();
        let r =
            parse_line_into(n, line, &mut block).and_then(|()| interp.block(&block, &mut moves));
        if let Err(e) = r {
            let _ = writeln!(
                out,
                "error {} at {}:{}: {}",
                e.code(),
                e.line,
                e.column,
                e.kind
            );
            continue;
        }
        for m in &moves {
            let _ = writeln!(out, "{}", render_move(m));
        }
        for w in interp.take_warnings() {
            let _ = writeln!(
                out,
                "warning {} at {}:{}: {}",
                w.kind.code(),
                w.line,
                w.column,
                w.kind
            );
        }
    }
    if let Err(e) = interp.finish() {
        let _ = writeln!(
            out,
            "error {} at {}:{}: {}",
            e.code(),
            e.line,
            e.column,
            e.kind
        );
    }
    out
}

fn render_block(b: &Block) -> String {
    let mut s = format!("L{}", b.line);
    if b.block_delete {
        s.push_str(" /");
    }
    if b.percent {
        s.push_str(" %");
    }
    if let Some(o) = b.program_number {
        let _ = write!(s, " O{o}");
    }
    if let Some(n) = b.line_number {
        let _ = write!(s, " N{n}");
    }
    for w in &b.words {
        let _ = write!(s, " {}{}@{}", w.letter, w.value, w.column);
    }
    for (c, text) in b.comments() {
        let k = if c.kind == CommentKind::Paren {
            "paren"
        } else {
            "semicolon"
        };
        let _ = write!(s, " {k}@{}={text:?}", c.column);
    }
    if let Some(sum) = b.checksum {
        let _ = write!(s, " *{sum}");
    }
    let _ = write!(s, " | {b}");
    s
}

#[test]
fn parser_fixtures_give_their_blocks() {
    for input in fixtures("parse") {
        let text = std::fs::read(&input).unwrap();
        let mut out = String::new();
        let mut block = Block::default();
        for (n, line) in lines(&text) {
            match parse_line_into(n, line, &mut block) {
                Ok(()) => {
                    let _ = writeln!(out, "{}", render_block(&block));
                }
                Err(e) => {
                    let _ = writeln!(
                        out,
                        "error {} at {}:{}: {}",
                        e.code(),
                        e.line,
                        e.column,
                        e.kind
                    );
                }
            }
        }
        check(&input, &out_path(&input), &out);
    }
}

#[test]
fn accepted_constructs_give_their_moves() {
    for input in fixtures("accept") {
        let out = run(&std::fs::read(&input).unwrap());
        assert!(
            !out.contains("error "),
            "{}: accepted construct gave an error:\n{out}",
            input.display()
        );
        check(&input, &out_path(&input), &out);
    }
}

#[test]
fn every_error_fixture_gives_its_code() {
    for input in fixtures("errors") {
        let out = run(&std::fs::read(&input).unwrap());
        let name = input.file_name().unwrap().to_string_lossy().into_owned();
        let code = &name[..5];
        assert!(
            out.contains(&format!("error {code} ")),
            "{}: expected {code}:\n{out}",
            input.display()
        );
        check(&input, &out_path(&input), &out);
    }
}

#[test]
fn every_error_code_has_a_fixture_and_a_doc_entry() {
    let names: Vec<String> = fixtures("errors")
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    let doc =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("../../docs/gcode.md"))
            .unwrap();
    for code in kerf_gcode::ERROR_CODES
        .iter()
        .chain(kerf_gcode::WARNING_CODES)
    {
        if code.starts_with('E') {
            assert!(
                names.iter().any(|n| n.starts_with(code)),
                "no fixture tests/fixtures/errors/{code}_*.ngc"
            );
        }
        assert!(
            doc.contains(&format!("### {code}")),
            "docs/gcode.md has no '### {code}' entry"
        );
    }
}

#[test]
fn shipped_programs_check_clean() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../programs");
    let mut files = Vec::new();
    let mut dirs = vec![root.clone()];
    while let Some(d) = dirs.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                dirs.push(p);
            } else if matches!(p.extension().and_then(|x| x.to_str()), Some("ngc" | "nc")) {
                files.push(p);
            }
        }
    }
    files.sort();
    assert!(
        files.len() >= 9,
        "expected the shared programs in programs/"
    );
    let expected_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/programs");
    for input in files {
        let out = run(&std::fs::read(&input).unwrap());
        assert!(
            !out.contains("error "),
            "{} does not check clean:\n{out}",
            input.display()
        );
        let name = input.file_name().unwrap().to_string_lossy().into_owned();
        check(&input, &expected_dir.join(format!("{name}.out")), &out);
    }
}
