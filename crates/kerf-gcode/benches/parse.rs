//! Throughput (MB/s) of kerf's parser, kerf's parser + interpreter, the same
//! through the language layer (`Program`, what `kerf check` runs), and the
//! `gcode` crate 0.7 (`gcode::core::parse`, its zero-allocation visitor path)
//! on the same generated ~10 MB CAM-style program, in the same run; and the
//! blocks per second of a parametric program (a loop computing its points).
//!
//! `cargo bench -p kerf-gcode --bench parse`

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gcode::core::{
    BlockVisitor, CommandVisitor, ControlFlow, HasDiagnostics, Noop, Number, ProgramVisitor, Span,
    Value,
};
use kerf_gcode::{
    Block, Interpreter, NoSubroutines, Options, Parameters, Program, lines, parse_line_into,
};

mod support;

use support::{CountSink, cam_program};

fn kerf_parse(text: &str) -> usize {
    let mut block = Block::default();
    let mut words = 0;
    for (n, line) in lines(text.as_bytes()) {
        parse_line_into(n, line, &mut block).expect("generated program parses");
        words += block.words.len();
    }
    words
}

fn kerf_parse_interpret(text: &str) -> usize {
    let mut block = Block::default();
    let mut interp = Interpreter::default();
    let mut moves = Vec::with_capacity(8);
    let mut count = 0;
    for (n, line) in lines(text.as_bytes()) {
        parse_line_into(n, line, &mut block).expect("generated program parses");
        moves.clear();
        interp
            .block(&block, &mut moves)
            .expect("generated program interprets");
        count += moves.len();
    }
    count
}

fn kerf_program(text: &str) -> CountSink {
    let mut program = Program::new(
        Interpreter::default(),
        Parameters::new(),
        Options::default(),
    );
    let mut sink = CountSink::default();
    for (n, line) in lines(text.as_bytes()) {
        program.line(n, line, &mut NoSubroutines, &mut sink);
    }
    program.finish(&mut NoSubroutines, &mut sink);
    assert_eq!(sink.errors, 0, "the program runs clean");
    sink
}

/// A parametric program: a loop of `n` passes, each a G1 to a point it
/// computes (a spiral), so every block is evaluated from expressions.
pub fn loop_program(n: u32) -> String {
    format!(
        "G21 G90 G94 F1200\n#1 = 0\no100 while [#1 LT {n}]\n  \
         G1 X[#1 * 0.001 * COS[#1 * 3]] Y[#1 * 0.001 * SIN[#1 * 3]] Z[-#1 MOD 5 / 10]\n  \
         #1 = [#1 + 1]\no100 endwhile\nM2\n"
    )
}

/// Counts words and sums values, so the peer does comparable work.
#[derive(Default)]
struct Count {
    words: usize,
    sum: f64,
    diag: Noop,
}

impl HasDiagnostics for Count {
    fn diagnostics(&mut self) -> &mut dyn gcode::core::Diagnostics {
        &mut self.diag
    }
}

impl ProgramVisitor for Count {
    fn start_block(&mut self) -> ControlFlow<impl BlockVisitor + '_> {
        ControlFlow::Continue(CountBlock(self))
    }
}

struct CountBlock<'a>(&'a mut Count);

impl HasDiagnostics for CountBlock<'_> {
    fn diagnostics(&mut self) -> &mut dyn gcode::core::Diagnostics {
        &mut self.0.diag
    }
}

impl BlockVisitor for CountBlock<'_> {
    fn start_general_code(&mut self, _: Number) -> ControlFlow<impl CommandVisitor + '_> {
        self.0.words += 1;
        ControlFlow::Continue(CountCommand(&mut *self.0))
    }
    fn start_miscellaneous_code(&mut self, _: Number) -> ControlFlow<impl CommandVisitor + '_> {
        self.0.words += 1;
        ControlFlow::Continue(CountCommand(&mut *self.0))
    }
    fn word_address(&mut self, _: char, value: Value<'_>, _: Span) {
        self.0.words += 1;
        if let Value::Literal(v) = value {
            self.0.sum += f64::from(v);
        }
    }
}

struct CountCommand<'a>(&'a mut Count);

impl HasDiagnostics for CountCommand<'_> {
    fn diagnostics(&mut self) -> &mut dyn gcode::core::Diagnostics {
        &mut self.0.diag
    }
}

impl CommandVisitor for CountCommand<'_> {
    fn argument(&mut self, _: char, value: Value<'_>, _: Span) {
        self.0.words += 1;
        if let Value::Literal(v) = value {
            self.0.sum += f64::from(v);
        }
    }
}

fn gcode_parse(text: &str) -> usize {
    let mut c = Count::default();
    gcode::core::parse(text, &mut c);
    black_box(c.sum);
    c.words
}

fn bench(c: &mut Criterion) {
    let text = cam_program(10 * 1024 * 1024);
    // Same work: every word of every line read (the peer counts G1 as a word too).
    assert_eq!(kerf_parse(&text), gcode_parse(&text));
    let mut g = c.benchmark_group("parse_10MB");
    g.throughput(Throughput::Bytes(text.len() as u64));
    g.sample_size(20);
    g.bench_function("kerf_parse", |b| b.iter(|| kerf_parse(black_box(&text))));
    g.bench_function("kerf_parse_interpret", |b| {
        b.iter(|| kerf_parse_interpret(black_box(&text)))
    });
    assert_eq!(kerf_program(&text).moves, kerf_parse_interpret(&text));
    g.bench_function("kerf_program", |b| {
        b.iter(|| kerf_program(black_box(&text)).moves)
    });
    g.bench_function("gcode_0_7_core_parse", |b| {
        b.iter(|| gcode_parse(black_box(&text)))
    });
    g.finish();

    // Blocks per second of a loop evaluated by the language layer: each pass
    // executes the G1 line and the #1 line, and tests the condition.
    let passes = 100_000;
    let looped = loop_program(passes);
    assert_eq!(kerf_program(&looped).moves, passes as usize + 1);
    let mut g = c.benchmark_group("loop_100k_passes");
    g.throughput(Throughput::Elements(u64::from(passes) * 3));
    g.sample_size(20);
    g.bench_function("kerf_program_loop", |b| {
        b.iter(|| kerf_program(black_box(&looped)).moves)
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
