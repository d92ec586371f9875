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
//! - `tests/linuxcnc/`: programs whose moves must be LinuxCNC's: kerf's moves,
//!   normalised, against `<name>.expected`, which `tests/linuxcnc/oracle.py`
//!   writes from LinuxCNC's own interpreter (`rs274`); `<name>.tbl` is the tool
//!   table. Never blessed: rerun the oracle instead.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use kerf_gcode::{
    Block, Collect, CommentKind, Config, Event, Interpreter, IoCommand, MemorySubroutines, Move,
    MoveKind, Options, Parameters, Plane, Position, Program, Spindle, Tool, ToolTable, lines,
    parse_line_into,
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
/// `work N X.. Y.. Z..` (G54 is 1), `tool N LENGTH_MM`, `tooltable <a tool
/// table line>`, `lenient_tools`, `max_nurbs_points N`, `skip_deleted_blocks`,
/// `state <a state file line>` (the lines make a state file; its machine
/// state is the start), `plain` (no language layer, see [`run`]),
/// `max_blocks N` ([`Options`]), `subroutine NAME LINE|LINE|...` (a
/// subroutine file).
fn config(text: &[u8]) -> Result<Config, kerf_gcode::Error> {
    let mut c = Config::default();
    let mut tool_table = String::new();
    let mut state = String::new();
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
            ["tooltable", ..] => {
                let entry = rest.trim_start_matches("tooltable").trim();
                tool_table.push_str(entry);
                tool_table.push('\n');
            }
            ["lenient_tools"] => c.lenient_tools = true,
            ["travel", axis, min, max] => {
                let k = "XYZABC".find(*axis).unwrap();
                c.travel[k] = Some([min.parse().unwrap(), max.parse().unwrap()]);
            }
            ["state", ..] => {
                state.push_str(rest.trim_start_matches("state").trim());
                state.push('\n');
            }
            ["max_nurbs_points", n] => c.max_nurbs_points = n.parse().unwrap(),
            ["skip_deleted_blocks"] => c.skip_deleted_blocks = true,
            ["plain"] | ["max_blocks", _] | ["subroutine", ..] => {}
            other => panic!("unknown ;kerf-config {other:?}"),
        }
    }
    if !state.is_empty() {
        c.machine = kerf_gcode::StateFile::parse(&state)?.machine;
    }
    if !tool_table.is_empty() {
        c.machine.tools = ToolTable::parse(&tool_table)?;
    }
    Ok(c)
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
    let config = match config(text) {
        Ok(c) => c,
        Err(e) => return config_error(&e),
    };
    let mut program = Program::new(Interpreter::new(config), Parameters::new(), options);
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

/// A fixture whose `;kerf-config` lines do not make a machine state.
fn config_error(e: &kerf_gcode::Error) -> String {
    format!(
        "error {} at {}:{}: {} (in the ;kerf-config lines)\n",
        e.code(),
        e.line,
        e.column,
        e.kind
    )
}

fn run_plain(text: &[u8]) -> String {
    let mut out = String::new();
    let config = match config(text) {
        Ok(c) => c,
        Err(e) => return config_error(&e),
    };
    let mut interp = Interpreter::new(config);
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

/// kerf's moves in the normalised form `oracle.py` writes LinuxCNC's in.
struct Normalised {
    lines: Vec<String>,
    spindle: Spindle,
    coolant: (bool, bool),
    last_pos: String,
}

fn n4(v: f64) -> String {
    let r = (v * 1e4).round() / 1e4 + 0.0;
    format!("{r}")
}

fn npos(p: &Position) -> String {
    format!(
        "X{} Y{} Z{} A{} B{} C{}",
        n4(p.0[0]),
        n4(p.0[1]),
        n4(p.0[2]),
        n4(p.0[3]),
        n4(p.0[4]),
        n4(p.0[5])
    )
}

impl Normalised {
    fn push(&mut self, m: &Move) {
        let line = match &m.kind {
            MoveKind::Rapid(g) => format!("rapid {}", npos(&g.to)),
            MoveKind::Line {
                geometry,
                feed_mm_s,
                ..
            }
            | MoveKind::Tap {
                geometry,
                feed_mm_s,
                ..
            } => format!("feed {} F{}", npos(&geometry.to), n4(feed_mm_s * 60.0)),
            MoveKind::Probe {
                geometry,
                feed_mm_s,
                ..
            } => format!("probe {} F{}", npos(&geometry.to), n4(feed_mm_s * 60.0)),
            MoveKind::Arc {
                geometry: a,
                feed_mm_s,
                ..
            } => {
                let (i, j, _) = a.plane.axes();
                let turns = a.extra_turns as i64 + 1;
                format!(
                    "arc {} {} {} centre {} {} F{}",
                    match a.plane {
                        Plane::XY => "XY",
                        Plane::ZX => "ZX",
                        Plane::YZ => "YZ",
                    },
                    if a.clockwise { -turns } else { turns },
                    npos(&a.to),
                    n4(a.center[i]),
                    n4(a.center[j]),
                    n4(feed_mm_s * 60.0)
                )
            }
            MoveKind::Dwell { seconds } => format!("dwell {}", n4(*seconds)),
            MoveKind::Spindle(sp) => {
                if *sp == self.spindle {
                    return;
                }
                self.spindle = *sp;
                match sp {
                    Spindle::Off => "spindle off".into(),
                    Spindle::Clockwise { rpm } => format!("spindle cw {}", n4(*rpm)),
                    Spindle::CounterClockwise { rpm } => format!("spindle ccw {}", n4(*rpm)),
                }
            }
            MoveKind::Coolant { mist, flood } => {
                if (*mist, *flood) == self.coolant {
                    return;
                }
                self.coolant = (*mist, *flood);
                format!("coolant {} {}", u8::from(*mist), u8::from(*flood))
            }
            MoveKind::ToolChange { tool } => format!("tool {tool}"),
            MoveKind::Pause { optional: false } => "stop".into(),
            MoveKind::Pause { optional: true } => "optional stop".into(),
            MoveKind::End => "end".into(),
            MoveKind::Io(IoCommand::Digital { index, on, synced }) => format!(
                "dout {index} {} {}",
                u8::from(*on),
                if *synced { "motion" } else { "aux" }
            ),
            MoveKind::Io(IoCommand::Analog {
                index,
                value,
                synced,
            }) => format!(
                "aout {index} {} {}",
                n4(*value),
                if *synced { "motion" } else { "aux" }
            ),
            // LinuxCNC's standalone canon prints nothing for M66.
            MoveKind::Io(IoCommand::Wait { .. }) => return,
            MoveKind::Nurbs { .. } => "nurbs".into(),
        };
        if line.starts_with("coolant")
            && self.lines.last().is_some_and(|l| l.starts_with("coolant"))
        {
            *self.lines.last_mut().unwrap() = line;
            return;
        }
        // A move to where the tool is does nothing (as oracle.py drops them).
        let words: Vec<&str> = line.split_whitespace().collect();
        let k = if line.starts_with("arc ") { 3 } else { 1 };
        if ["rapid", "feed", "probe", "arc"].contains(&words[0]) {
            let pos = words[k..k + 6].join(" ");
            if matches!(words[0], "rapid" | "feed") && pos == self.last_pos {
                return;
            }
            self.last_pos = pos;
        }
        self.lines.push(line);
    }
}

/// Runs a LinuxCNC-compared fixture: kerf's normalised moves, then `error
/// at: <block>` if a block fails (LinuxCNC stops at its first error). The
/// probe trips at the end point and the machine backs off 0.254 mm towards
/// the start, as LinuxCNC's standalone canon (saicanon.cc) models it.
fn run_normalised(text: &str, tools: ToolTable) -> Vec<String> {
    let mut config = Config::default();
    config.machine.tools = tools;
    let mut interp = Interpreter::new(config);
    let mut n = Normalised {
        lines: Vec::new(),
        spindle: Spindle::Off,
        coolant: (false, false),
        last_pos: "X0 Y0 Z0 A0 B0 C0".into(),
    };
    let mut block = Block::default();
    let mut moves = Vec::new();
    for (line_no, line) in lines(text.as_bytes()) {
        moves.clear();
        let r = parse_line_into(line_no, line, &mut block)
            .and_then(|()| interp.block(&block, &mut moves));
        if let Err(e) = r {
            for m in &moves {
                n.push(m);
            }
            let source = String::from_utf8_lossy(line).trim().to_string();
            n.lines.push(format!("error at: {source}"));
            let _ = e;
            return n.lines;
        }
        for m in &moves {
            n.push(m);
            if let MoveKind::Probe { geometry, .. } = &m.kind {
                let (from, to) = (geometry.from, geometry.to);
                let d: f64 = (0..3)
                    .map(|i| (to.0[i] - from.0[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                let mut rest = to;
                if d > 0.0 {
                    for i in 0..3 {
                        rest.0[i] += 0.254 * (from.0[i] - to.0[i]) / d;
                    }
                }
                interp.probe_result(Some(to), rest);
            }
        }
        let _ = interp.take_warnings().count();
    }
    if interp.finish().is_err() {
        n.lines.push("error at end".into());
    }
    n.lines
}

/// Two normalised lines agree: same words, numbers within 0.003 (mm; rs274
/// prints 4 decimals of the program's unit, 0.0001 inch is 0.00254 mm) or, for
/// feeds, 0.05 %.
fn same_line(kerf: &str, linuxcnc: &str) -> bool {
    let (a, b): (Vec<&str>, Vec<&str>) = (
        kerf.split_whitespace().collect(),
        linuxcnc.split_whitespace().collect(),
    );
    if a.len() != b.len() || kerf.starts_with("error") != linuxcnc.starts_with("error") {
        return false;
    }
    if kerf.starts_with("error") {
        return kerf == linuxcnc;
    }
    a.iter().zip(&b).all(|(x, y)| {
        if x == y {
            return true;
        }
        let split = |w: &str| {
            let k = w
                .find(|c: char| c.is_ascii_digit() || c == '-' || c == '.')
                .unwrap_or(w.len());
            (w[..k].to_string(), w[k..].parse::<f64>().ok())
        };
        match (split(x), split(y)) {
            ((lx, Some(vx)), (ly, Some(vy))) if lx == ly => {
                let tol = if lx == "F" {
                    5e-4 * vy.abs().max(1.0)
                } else {
                    0.003
                };
                (vx - vy).abs() <= tol
            }
            _ => false,
        }
    })
}

#[test]
fn linuxcnc_fixtures_match_linuxcnc() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/linuxcnc");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|x| x.to_str()) == Some("ngc"))
        .collect();
    names.sort();
    assert!(
        names.len() >= 4,
        "no LinuxCNC fixtures in {}",
        root.display()
    );
    let mut failures = String::new();
    for input in names {
        let text = std::fs::read_to_string(&input).unwrap();
        let tbl = input.with_extension("tbl");
        let tools = match std::fs::read_to_string(&tbl) {
            Ok(t) => ToolTable::parse(&t).unwrap_or_else(|e| panic!("{}: {e}", tbl.display())),
            Err(_) => ToolTable::new(),
        };
        let kerf = run_normalised(&text, tools);
        let expected_path = input.with_extension("expected");
        let expected = std::fs::read_to_string(&expected_path).unwrap_or_else(|e| {
            panic!(
                "{}: {e} (run tests/linuxcnc/oracle.py with LinuxCNC installed)",
                expected_path.display()
            )
        });
        let expected: Vec<&str> = expected
            .lines()
            .filter(|l| !l.starts_with(';') && !l.trim().is_empty())
            .collect();
        let differs = kerf.len() != expected.len()
            || kerf.iter().zip(&expected).any(|(k, e)| !same_line(k, e));
        if differs {
            let _ = writeln!(failures, "{}: kerf | LinuxCNC", input.display());
            for i in 0..kerf.len().max(expected.len()) {
                let k = kerf.get(i).map_or("", |s| s.as_str());
                let e = expected.get(i).copied().unwrap_or("");
                let mark = if same_line(k, e) { "  " } else { "!!" };
                let _ = writeln!(failures, "{mark} {k:<60} | {e}");
            }
        }
    }
    assert!(
        failures.is_empty(),
        "moves differ from LinuxCNC's:\n{failures}"
    );
}
