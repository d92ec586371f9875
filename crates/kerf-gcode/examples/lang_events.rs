//! Runs a program through the language layer and the interpreter and prints
//! what it does, one event a line (the form the LinuxCNC fixtures compare).
//!
//! `cargo run -p kerf-gcode --example lang_events -- PROGRAM [SUBROUTINE_DIR]`

use kerf_gcode::{
    Collect, Event, Interpreter, MoveKind, Options, Parameters, Program, SubroutineFile,
    Subroutines, lines,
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
    let mut program = Program::new(
        Interpreter::default(),
        Parameters::new(),
        Options::default(),
    );
    let mut sink = Collect::default();
    for (n, line) in lines(&text) {
        program.line(n, line, &mut dir, &mut sink);
    }
    program.finish(&mut dir, &mut sink);
    for e in &sink.events {
        match e {
            Event::Move(m) => match &m.kind {
                MoveKind::Rapid(l) => println!("{} rapid {:?}", m.line, l.to.0),
                MoveKind::Line { geometry, .. } => println!("{} line {:?}", m.line, geometry.to.0),
                MoveKind::Arc { geometry, .. } => println!(
                    "{} arc {:?} centre {:?} cw {}",
                    m.line, geometry.to.0, geometry.center, geometry.clockwise
                ),
                other => println!("{} {other:?}", m.line),
            },
            Event::Message(msg) => println!("{} {:?} {:?}", msg.line, msg.kind, msg.text),
            Event::Warning(w) => println!("{w}"),
            Event::Error(e) => println!(
                "{e}{}{}",
                e.file().map(|f| format!(" [{f}]")).unwrap_or_default(),
                e.call_chain(&file)
                    .map(|c| format!(" ({c})"))
                    .unwrap_or_default()
            ),
        }
    }
}
