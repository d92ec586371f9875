//! Runs a program through the language layer and the interpreter and prints
//! what it does, one event a line (the form the LinuxCNC fixtures compare).
//!
//! `cargo run -p kerf-gcode --example lang_events -- PROGRAM [SUBROUTINE_DIR]`

use kerf_gcode::{
    Collect, Config, Event, Interpreter, MessageKind, MoveKind, Options, Parameters, Program,
    SubroutineFile, Subroutines, Tool, lines,
};

struct Dir(Option<std::path::PathBuf>);

impl Subroutines for Dir {
    fn find(&mut self, name: &str) -> Option<Result<SubroutineFile, String>> {
        let path = self.0.as_ref()?.join(format!("{name}.ngc"));
        if !path.exists() {
            return None;
        }
        Some(
            std::fs::read(&path)
                .map(|text| SubroutineFile {
                    path: path.display().to_string(),
                    text,
                })
                .map_err(|e| e.to_string()),
        )
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(file) = args.next() else {
        eprintln!("usage: lang_events PROGRAM [SUBROUTINE_DIR]");
        std::process::exit(2);
    };
    let mut dir = Dir(args.next().map(Into::into));
    let text = std::fs::read(&file).expect("readable program");
    // The tool table of the LinuxCNC fixtures (tests/fixtures/lang/oracle.sh).
    let mut config = Config::default();
    for (t, inch) in [(1, 0.5), (2, 1.0), (3, 0.25)] {
        let mut tool = Tool {
            pocket: t,
            ..Tool::default()
        };
        tool.offset.0[2] = inch * 25.4;
        config.machine.tools.insert(t, tool);
    }
    let options = Options {
        task: false,
        ..Options::default()
    };
    let mut program = Program::new(Interpreter::new(config), Parameters::new(), options);
    let mut sink = Collect::default();
    for (n, line) in lines(&text) {
        program.line(n, line, &mut dir, &mut sink);
    }
    program.finish(&mut dir, &mut sink);
    let p = |v: &[f64; 6]| {
        v.iter()
            .map(|x| format!("{x:.4}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    for e in &sink.events {
        match e {
            Event::Move(m) => match &m.kind {
                MoveKind::Rapid(l) => println!("rapid {}", p(&l.to.0)),
                MoveKind::Line { geometry, .. } => println!("feed {}", p(&geometry.to.0)),
                MoveKind::Arc { geometry: a, .. } => println!(
                    "arc {} {:.4} {:.4} {}",
                    p(&a.to.0),
                    a.center[0],
                    a.center[1],
                    if a.clockwise { "cw" } else { "ccw" }
                ),
                MoveKind::Dwell { seconds } => println!("dwell {seconds:.4}"),
                MoveKind::Nurbs { geometry: n, .. } => println!("nurbs {}", p(&n.to.0)),
                _ => {}
            },
            Event::Message(m) => match m.kind {
                MessageKind::Print => println!("print {}", m.text),
                _ => println!("message {}", m.text),
            },
            Event::Warning(w) => println!("warning {w}"),
            Event::Error(e) => println!(
                "error {e}{}{}",
                e.file().map(|f| format!(" [{f}]")).unwrap_or_default(),
                e.call_chain(&file)
                    .map(|c| format!(" ({c})"))
                    .unwrap_or_default()
            ),
        }
    }
}
