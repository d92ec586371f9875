//! The language layer against LinuxCNC itself: every
//! `tests/fixtures/lang/<name>.ngc` runs through kerf's [`Program`] and the
//! interpreter, and its moves and messages are compared with
//! `<name>.linuxcnc`, the canonical calls LinuxCNC's own interpreter (`rs274`)
//! printed for the same file (`tests/fixtures/lang/oracle.sh` writes them;
//! CI does not need LinuxCNC).
//!
//! Compared, in order: every rapid, feed and arc end point in machine
//! coordinates (LinuxCNC prints program coordinates and the offsets apart;
//! they are added up here), arc centres and directions, dwells, MSG and
//! DEBUG messages, PRINT output. Positions agree to 1e-3 mm (LinuxCNC prints
//! 4 decimals).

use std::path::{Path, PathBuf};

use kerf_gcode::{
    Collect, Config, Event, Interpreter, MessageKind, MoveKind, Options, Parameters, Program,
    SubroutineFile, Subroutines, Tool, lines,
};

#[derive(Debug, Clone, PartialEq)]
enum Ev {
    Rapid([f64; 6]),
    Feed([f64; 6]),
    /// End point, centre (in-plane), clockwise.
    Arc([f64; 6], [f64; 2], bool),
    Dwell(f64),
    Message(String),
    Print(String),
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

fn same(a: &Ev, b: &Ev) -> bool {
    let tol = 1e-3;
    match (a, b) {
        (Ev::Rapid(p), Ev::Rapid(q)) | (Ev::Feed(p), Ev::Feed(q)) => close(p, q, tol),
        (Ev::Arc(p, c, cw), Ev::Arc(q, d, dw)) => close(p, q, tol) && close(c, d, tol) && cw == dw,
        (Ev::Dwell(s), Ev::Dwell(t)) => (s - t).abs() <= tol,
        (Ev::Message(s), Ev::Message(t)) | (Ev::Print(s), Ev::Print(t)) => s == t,
        _ => false,
    }
}

fn numbers(args: &str) -> Vec<f64> {
    args.split([',', ' '])
        .filter(|s| !s.is_empty())
        .filter_map(|s| s.parse().ok())
        .collect()
}

/// LinuxCNC's canonical calls as events in machine coordinates (mm).
fn linuxcnc_events(text: &str) -> Vec<Ev> {
    let mut out = Vec::new();
    let mut units = 1.0;
    let mut g5x = [0.0; 6];
    let mut g92 = [0.0; 6];
    let mut tool = [0.0; 6];
    let machine = |p: &[f64], g5x: &[f64; 6], g92: &[f64; 6], tool: &[f64; 6], units: f64| {
        let mut m = [0.0; 6];
        for i in 0..6 {
            let v = p[i] + g5x[i] + g92[i] + tool[i];
            m[i] = if i < 3 { v * units } else { v };
        }
        m
    };
    for line in text.lines() {
        let t = line.trim_start();
        let call = t
            .split_once(" N..... ")
            .filter(|(n, _)| n.chars().all(|c| c.is_ascii_digit()))
            .map(|(_, c)| c);
        let Some(call) = call else {
            if line != "executing" {
                out.push(Ev::Print(line.to_string()));
            }
            continue;
        };
        let (name, args) = call.split_once('(').unwrap_or((call, ""));
        let args = args.strip_suffix(')').unwrap_or(args);
        let n = numbers(args);
        match name {
            "USE_LENGTH_UNITS" => units = if args.contains("INCHES") { 25.4 } else { 1.0 },
            "SET_G5X_OFFSET" => g5x.copy_from_slice(&n[1..7]),
            "SET_G92_OFFSET" => g92.copy_from_slice(&n[0..6]),
            "USE_TOOL_LENGTH_OFFSET" => tool.copy_from_slice(&n[0..6]),
            "STRAIGHT_TRAVERSE" => out.push(Ev::Rapid(machine(&n, &g5x, &g92, &tool, units))),
            "STRAIGHT_FEED" => out.push(Ev::Feed(machine(&n, &g5x, &g92, &tool, units))),
            "ARC_FEED" => {
                // XY plane: first_end second_end first_axis second_axis
                // rotation axis_end a b c
                let p = [n[0], n[1], n[5], n[6], n[7], n[8]];
                let end = machine(&p, &g5x, &g92, &tool, units);
                let centre = [
                    (n[2] + g5x[0] + g92[0] + tool[0]) * units,
                    (n[3] + g5x[1] + g92[1] + tool[1]) * units,
                ];
                out.push(Ev::Arc(end, centre, n[4] < 0.0));
            }
            "DWELL" => out.push(Ev::Dwell(n[0])),
            "MESSAGE" => {
                let text = args.strip_prefix('"').and_then(|a| a.strip_suffix('"'));
                out.push(Ev::Message(text.unwrap_or(args).to_string()));
            }
            _ => {}
        }
    }
    out
}

struct Dir(PathBuf);

impl Subroutines for Dir {
    fn find(&mut self, name: &str) -> Option<Result<SubroutineFile, String>> {
        let path = self.0.join(format!("{name}.ngc"));
        let text = std::fs::read(&path).ok()?;
        Some(Ok(SubroutineFile {
            path: format!("subs/{name}.ngc"),
            text,
        }))
    }
}

/// The tool table oracle.sh gives LinuxCNC (inches there, mm here).
fn config() -> Config {
    let mut c = Config::default();
    for (t, inch, dia) in [(1, 0.5, 0.125), (2, 1.0, 0.25), (3, 0.25, 0.0625)] {
        let mut tool = Tool {
            pocket: t,
            diameter_mm: dia * 25.4,
            ..Tool::default()
        };
        tool.offset.0[2] = inch * 25.4;
        c.machine.tools.insert(t, tool);
    }
    c
}

fn kerf_events(path: &Path, sink: &mut Collect) -> Vec<Ev> {
    let text = std::fs::read(path).unwrap();
    let mut subs = Dir(path.parent().unwrap().join("subs"));
    let options = Options {
        task: false,
        ..Options::default()
    };
    let mut program = Program::new(Interpreter::new(config()), Parameters::new(), options);
    for (n, line) in lines(&text) {
        program.line(n, line, &mut subs, sink);
    }
    program.finish(&mut subs, sink);
    let mut out = Vec::new();
    for e in &sink.events {
        match e {
            Event::Move(m) => match &m.kind {
                MoveKind::Rapid(l) => out.push(Ev::Rapid(l.to.0)),
                MoveKind::Line { geometry, .. } => out.push(Ev::Feed(geometry.to.0)),
                MoveKind::Arc { geometry: a, .. } => {
                    out.push(Ev::Arc(a.to.0, [a.center[0], a.center[1]], a.clockwise))
                }
                MoveKind::Dwell { seconds } => out.push(Ev::Dwell(*seconds)),
                _ => {}
            },
            Event::Message(m) => out.push(match m.kind {
                MessageKind::Print => Ev::Print(m.text.clone()),
                MessageKind::Msg | MessageKind::Debug => Ev::Message(m.text.clone()),
            }),
            Event::Warning(_) | Event::Error(_) => {}
        }
    }
    out
}

fn fixtures() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/lang");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().and_then(|x| x.to_str()) == Some("ngc"))
        .collect();
    files.sort();
    assert!(files.len() >= 5, "no fixtures in {}", root.display());
    files
}

#[test]
fn programs_do_what_linuxcnc_does() {
    let mut failures = Vec::new();
    for path in fixtures() {
        let oracle = path.with_extension("linuxcnc");
        let expected = linuxcnc_events(&std::fs::read_to_string(&oracle).unwrap_or_else(|e| {
            panic!(
                "{}: {e} (run tests/fixtures/lang/oracle.sh)",
                oracle.display()
            )
        }));
        let mut sink = Collect::default();
        let actual = kerf_events(&path, &mut sink);
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        if !sink.errors.is_empty() {
            failures.push(format!("{name}: kerf reported errors: {:?}", sink.errors));
            continue;
        }
        let n = expected.len().max(actual.len());
        for k in 0..n {
            match (expected.get(k), actual.get(k)) {
                (Some(e), Some(a)) if same(e, a) => {}
                (e, a) => {
                    failures.push(format!(
                        "{name}: event {k} differs\n  LinuxCNC: {e:?}\n  kerf:     {a:?}"
                    ));
                    break;
                }
            }
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
