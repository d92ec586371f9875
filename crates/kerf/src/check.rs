//! `kerf check PROGRAM...`: validate part programs.
//!
//! Each file is streamed line by line through the language layer and the
//! interpreter (`kerf_gcode::Program`), so a straight-line program of any size
//! is checked in bounded memory. Exit status: 0 when every file checks clean,
//! 1 when any has an error, 2 on a usage or IO error.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use kerf_gcode::{
    Block, Interpreter, MAX_LINE_BYTES, Message, Move, MoveKind, Parameters, Program, Sink, Warning,
};
use serde::Serialize;

use crate::lines::{Line, LineReader};

/// Errors reported per file before the rest are only counted.
const MAX_ERRORS_PER_FILE: usize = 100;

/// Messages (MSG, DEBUG, PRINT) shown per file before the rest are counted.
const MAX_MESSAGES_PER_FILE: usize = 1000;

/// File name endings `kerf check DIR` picks up.
const EXTENSIONS: &[&str] = &["nc", "ngc", "gcode", "tap", "cnc"];

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Part programs, or directories searched (recursively) for .nc .ngc
    /// .gcode .tap .cnc files.
    #[arg(required = true, value_name = "PROGRAM")]
    pub programs: Vec<PathBuf>,
    /// Print the result as one JSON document on standard output.
    #[arg(long)]
    pub json: bool,
    /// Check against this machine: its travel (E0233), its state file and
    /// tool table (tools it lacks are errors, E0219), its `[gcode]`
    /// subroutine path and executed-block limit. Without it, tools are
    /// unknown and taken as zero (warning W0005), travel is not checked, and
    /// the built-in machine's `[gcode]` settings apply.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// What the smoother would make of the program's G1 moves (the machine's
/// `[smoothing]` settings, the program's G64 P Q).
#[derive(Debug, Default, Serialize)]
struct SmoothingReport {
    moves_smoothed: u64,
    curves: u64,
    pieces: u64,
    merged_moves: u64,
    merged_lines: u64,
    fallback_lines: u64,
}

/// Feeds the smoother as the planner would (G1 moves, every other move ends
/// the run), keeping only its counts: bounded memory, no planning.
struct SmoothCount {
    smoother: kerf_plan::Smoother<3>,
    settings: kerf_config::Smoothing,
    out: Vec<kerf_plan::smooth::Output<3>>,
    seq: u64,
}

impl SmoothCount {
    fn new(config: &kerf_config::Config) -> Self {
        Self {
            smoother: kerf_plan::Smoother::new(kerf_interp::planned::smoothing_window(
                config.lookahead_moves,
            )),
            settings: config.smoothing.clone(),
            out: Vec::new(),
            seq: 0,
        }
    }

    fn see(&mut self, m: &Move) {
        self.seq += 1;
        let smoothing = kerf_interp::planned::smoothing_for(m, &self.settings);
        match &m.kind {
            MoveKind::Line {
                geometry,
                feed_mm_s,
                ..
            } => {
                let p = |q: &kerf_gcode::Position| kerf_geom::Point::<3>::from(q.xyz());
                let line = kerf_geom::Geometry::Line(kerf_geom::Line::new(
                    p(&geometry.from),
                    p(&geometry.to),
                ));
                self.smoother.route(
                    m.line,
                    self.seq,
                    &line,
                    *feed_mm_s,
                    None,
                    smoothing.as_ref(),
                    &mut self.out,
                );
            }
            _ => self.smoother.finish(&mut self.out),
        }
        self.out.clear();
    }

    fn finish(mut self) -> Option<SmoothingReport> {
        self.smoother.finish(&mut self.out);
        let st = self.smoother.stats();
        (st.moves_smoothed > 0 || st.merged_moves > 0).then_some(SmoothingReport {
            moves_smoothed: st.moves_smoothed,
            curves: st.curves,
            pieces: st.pieces,
            merged_moves: st.merged_moves,
            merged_lines: st.merged_lines,
            fallback_lines: st.fallback_lines,
        })
    }
}

#[derive(Debug, Default, Serialize)]
struct MoveCounts {
    rapid: u64,
    line: u64,
    arc: u64,
    nurbs: u64,
    dwell: u64,
    spindle: u64,
    coolant: u64,
    tool_change: u64,
    pause: u64,
    end: u64,
    io: u64,
}

#[derive(Debug, Serialize)]
struct Diagnostic {
    severity: &'static str,
    code: &'static str,
    line: u32,
    /// 1-based character column.
    column: u32,
    message: String,
    /// The source line, when it could be read back.
    source: Option<String>,
    /// The subroutine file the line is in (absent: the program itself).
    #[serde(skip_serializing_if = "Option::is_none")]
    file: Option<String>,
    /// The calls that led there, innermost first (`o<name> called at file:line:col`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    calls: Vec<String>,
    #[serde(skip)]
    byte_column: u32,
}

#[derive(Debug, Serialize)]
struct MessageReport {
    kind: &'static str,
    line: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    file: Option<String>,
    text: String,
}

#[derive(Debug, Serialize)]
struct BoundingBox {
    min_mm: [f64; 3],
    max_mm: [f64; 3],
}

#[derive(Debug, Default, Serialize)]
struct FileReport {
    path: String,
    ok: bool,
    /// Blocks holding at least one word.
    blocks: u64,
    lines: u64,
    moves: MoveCounts,
    nurbs_curves: u64,
    nurbs_control_points: u64,
    bounding_box: Option<BoundingBox>,
    /// What the smoother would make of the G1 moves (none smoothed: absent).
    smoothing: Option<SmoothingReport>,
    errors: Vec<Diagnostic>,
    warnings: Vec<Diagnostic>,
    /// MSG, DEBUG and PRINT messages of the program, in order.
    messages: Vec<MessageReport>,
    /// Messages beyond the first MAX_MESSAGES_PER_FILE, counted only.
    messages_not_shown: u64,
    /// Errors beyond the first MAX_ERRORS_PER_FILE, counted only.
    errors_not_shown: u64,
    /// An IO error that stopped the check of this file.
    io_error: Option<String>,
}

#[derive(Debug, Serialize)]
struct Report {
    ok: bool,
    files: Vec<FileReport>,
}

pub fn run(args: &Args) -> ExitCode {
    let config = match crate::convert::load_config(args.config.as_ref()) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("kerf check: {e}");
            return ExitCode::from(2);
        }
    };
    let mut files = Vec::new();
    let mut usage_error = false;
    let mut reports = Vec::new();
    for p in &args.programs {
        match collect(p, &mut files) {
            Ok(0) if p.is_dir() => {
                usage_error = true;
                reports.push(FileReport {
                    path: p.display().to_string(),
                    io_error: Some(format!(
                        "no G-code files ({}) in this directory",
                        EXTENSIONS.join(" ")
                    )),
                    ..FileReport::default()
                });
            }
            Ok(_) => {}
            Err(e) => {
                usage_error = true;
                reports.push(FileReport {
                    path: p.display().to_string(),
                    io_error: Some(e.to_string()),
                    ..FileReport::default()
                });
            }
        }
    }
    let machine = match load_machine(
        args.config.as_deref(),
        args.config.is_some().then_some(&config),
    ) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("kerf check: {e}");
            return ExitCode::from(2);
        }
    };
    for f in &files {
        let report = check_file(f, &machine, &config, args.config.as_deref());
        if report.io_error.is_some() {
            usage_error = true;
        }
        if !args.json
            && let Err(e) = print_report(&report)
        {
            return output_failed(&e);
        }
        reports.push(report);
    }
    let ok = reports.iter().all(|r| r.ok);
    if args.json {
        let report = Report { ok, files: reports };
        let mut out = io::stdout().lock();
        let written = serde_json::to_writer_pretty(&mut out, &report)
            .map_err(io::Error::from)
            .and_then(|()| writeln!(out))
            .and_then(|()| out.flush());
        if let Err(e) = written {
            return output_failed(&e);
        }
    } else {
        for r in reports
            .iter()
            .filter(|r| r.io_error.is_some() && r.lines == 0)
        {
            if let Err(e) = print_report(r) {
                return output_failed(&e);
            }
        }
    }
    if usage_error {
        ExitCode::from(2)
    } else if ok {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// Adds `path` (a file) or the G-code files under it (a directory, sorted).
fn collect(path: &Path, files: &mut Vec<PathBuf>) -> io::Result<usize> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_dir() {
        files.push(path.to_path_buf());
        return Ok(1);
    }
    let mut entries: Vec<PathBuf> = std::fs::read_dir(path)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .collect();
    entries.sort();
    let mut n = 0;
    for e in entries {
        if e.is_dir() {
            n += collect(&e, files)?;
        } else if e
            .extension()
            .and_then(|x| x.to_str())
            .is_some_and(|x| EXTENSIONS.iter().any(|k| k.eq_ignore_ascii_case(x)))
        {
            files.push(e);
            n += 1;
        }
    }
    Ok(n)
}

/// What `kerf check` knows of the machine.
struct Machine {
    config: kerf_gcode::Config,
    /// Each axis' home (`$H`), X Y Z A B C.
    home: [Option<f64>; 6],
}

/// The interpreter's settings for `--config FILE` (`machine`, read from it),
/// or none.
fn load_machine(
    config: Option<&Path>,
    machine: Option<&kerf_config::Config>,
) -> Result<Machine, String> {
    let files = crate::state::MachineFiles::load(config).map_err(|e| e.to_string())?;
    let mut start = kerf_gcode::Position::default();
    let mut home = [Some(0.0); 6];
    if let Some(m) = machine {
        home = [None; 6];
        for (axis, index) in m.axes.iter().zip(m.axis_indices()) {
            if let Some(slot) = start.0.get_mut(index) {
                *slot = axis.home_mm;
            }
            if let Some(h) = home.get_mut(index) {
                *h = Some(axis.home_mm);
            }
        }
    }
    Ok(Machine {
        config: crate::state::interp_config(machine, &files, start),
        home,
    })
}

/// What the program produces, into the report as it runs.
struct CheckSink<'a> {
    report: &'a mut FileReport,
    extent: &'a mut Extent,
    smoothing: &'a mut SmoothCount,
    /// The line being read and its text.
    line: u32,
    text: &'a [u8],
}

impl CheckSink<'_> {
    /// The text of `line` of the program if it is the line being read.
    fn current(&self, line: u32) -> Option<String> {
        (line == self.line).then(|| String::from_utf8_lossy(self.text).into_owned())
    }
}

impl Sink for CheckSink<'_> {
    fn block(&mut self, _: &Block, moves: &mut Vec<Move>) {
        self.report.blocks += 1;
        for m in moves.iter() {
            count(self.report, self.extent, m);
            self.smoothing.see(m);
        }
        moves.clear();
    }

    fn message(&mut self, m: Message) {
        if self.report.messages.len() >= MAX_MESSAGES_PER_FILE {
            self.report.messages_not_shown += 1;
            return;
        }
        self.report.messages.push(MessageReport {
            kind: m.kind.name(),
            line: m.line,
            file: m.file,
            text: m.text,
        });
    }

    fn warning(&mut self, w: Warning) {
        let source = self.current(w.line);
        self.report.warnings.push(diagnostic(
            "warning",
            w.kind.code(),
            w.line,
            w.column,
            w.kind.to_string(),
            source,
        ));
    }

    fn error(&mut self, e: kerf_gcode::Error) {
        let source = match e.source() {
            Some(s) => Some(s.to_string()),
            None if e.file().is_none() => self.current(e.line),
            None => None,
        };
        push_error(self.report, &e, source);
    }
}

fn check_file(
    path: &Path,
    machine: &Machine,
    config: &kerf_config::Config,
    config_file: Option<&Path>,
) -> FileReport {
    let mut report = FileReport {
        path: path.display().to_string(),
        ..FileReport::default()
    };
    let file = match File::open(path) {
        Ok(f) => f,
        Err(e) => {
            report.io_error = Some(e.to_string());
            return report;
        }
    };
    let mut reader = LineReader::with_capacity(64 * 1024, file);
    let home = machine.home;
    let mut subs = crate::gcode::dirs(config, config_file, path);
    // Checked, not run: #<_task> is 0 as in LinuxCNC's preview.
    let mut program = Program::new(
        Interpreter::new(machine.config.clone()),
        Parameters::new(),
        crate::gcode::options(config, false),
    );
    let mut text = Vec::with_capacity(256);
    let mut extent = Extent::default();
    let mut smoothing = SmoothCount::new(config);
    loop {
        let kind = match reader.next(&mut text) {
            Ok(k) => k,
            Err(e) => {
                report.io_error = Some(format!("line {}: {e}", reader.line + 1));
                break;
            }
        };
        let line = reader.line;
        report.lines = u64::from(line);
        let mut sink = CheckSink {
            report: &mut report,
            extent: &mut extent,
            smoothing: &mut smoothing,
            line,
            text: &text,
        };
        match kind {
            Line::Eof => break,
            Line::TooLong => program.line_error(
                kerf_gcode::Error::new(
                    line,
                    1,
                    kerf_gcode::ErrorKind::LineTooLong {
                        max: MAX_LINE_BYTES,
                    },
                ),
                &mut subs,
                &mut sink,
            ),
            Line::Text if !program.is_reading() && crate::system_line::is_system_line(&text) => {
                crate::system_line::run_into(&text, line, program.machine_mut(), &home, &mut sink)
            }
            Line::Text => program.line(line, &text, &mut subs, &mut sink),
        }
    }
    if report.io_error.is_none() {
        let mut sink = CheckSink {
            report: &mut report,
            extent: &mut extent,
            smoothing: &mut smoothing,
            line: 0,
            text: &[],
        };
        program.finish(&mut subs, &mut sink);
    }
    fill_sources(path, &mut report);
    report.bounding_box = extent.finish();
    report.smoothing = smoothing.finish();
    report.ok =
        report.errors.is_empty() && report.errors_not_shown == 0 && report.io_error.is_none();
    report
}

fn push_error(report: &mut FileReport, e: &kerf_gcode::Error, source: Option<String>) {
    if report.errors.len() >= MAX_ERRORS_PER_FILE {
        report.errors_not_shown += 1;
        return;
    }
    let mut d = diagnostic(
        "error",
        e.code(),
        e.line,
        e.column,
        e.kind.to_string(),
        source,
    );
    d.file = e.file().map(str::to_string);
    d.calls = e.call_frames(&report.path);
    report.errors.push(d);
}

fn diagnostic(
    severity: &'static str,
    code: &'static str,
    line: u32,
    byte_column: u32,
    message: String,
    source: Option<String>,
) -> Diagnostic {
    let mut d = Diagnostic {
        severity,
        code,
        line,
        column: byte_column,
        message,
        source: None,
        file: None,
        calls: Vec::new(),
        byte_column,
    };
    set_source(&mut d, source);
    d
}

fn set_source(d: &mut Diagnostic, source: Option<String>) {
    if source.is_some() {
        d.column = kerf_gcode::diagnostic::char_column(source.as_deref(), d.byte_column);
    }
    d.source = source;
}

/// Reads back the source lines of diagnostics about earlier lines (a NURBS
/// error names the block that started the curve), in one more streaming pass.
fn fill_sources(path: &Path, report: &mut FileReport) {
    let mut wanted: Vec<u32> = report
        .errors
        .iter()
        .chain(&report.warnings)
        .filter(|d| d.source.is_none() && d.file.is_none() && d.line > 0)
        .map(|d| d.line)
        .collect();
    if wanted.is_empty() {
        return;
    }
    wanted.sort_unstable();
    wanted.dedup();
    let Ok(file) = File::open(path) else { return };
    let mut reader = LineReader::new(file);
    let mut text = Vec::new();
    let mut found = Vec::new();
    let last = wanted.last().copied().unwrap_or(0);
    while let Ok(Line::Text | Line::TooLong) = reader.next(&mut text) {
        if wanted.binary_search(&reader.line).is_ok() {
            found.push((reader.line, String::from_utf8_lossy(&text).into_owned()));
        }
        if reader.line >= last {
            break;
        }
    }
    for d in report.errors.iter_mut().chain(report.warnings.iter_mut()) {
        if d.source.is_none()
            && d.file.is_none()
            && let Ok(k) = found.binary_search_by_key(&d.line, |(l, _)| *l)
        {
            let s = found[k].1.clone();
            set_source(d, Some(s));
        }
    }
}

fn count(report: &mut FileReport, extent: &mut Extent, m: &Move) {
    let c = &mut report.moves;
    match &m.kind {
        MoveKind::Rapid(g)
        | MoveKind::Line { geometry: g, .. }
        | MoveKind::Probe { geometry: g, .. }
        | MoveKind::Tap { geometry: g, .. } => {
            if matches!(m.kind, MoveKind::Rapid(_)) {
                c.rapid += 1;
            } else {
                c.line += 1;
            }
            extent.include(g.from.xyz());
            extent.include(g.to.xyz());
        }
        MoveKind::Io(_) => c.io += 1,
        MoveKind::Arc { geometry, .. } => {
            c.arc += 1;
            extent.include_arc(geometry);
        }
        MoveKind::Nurbs { geometry, .. } => {
            c.nurbs += 1;
            report.nurbs_curves += 1;
            report.nurbs_control_points += geometry.curve.points().len() as u64;
            let b = geometry.curve.bounding_box();
            extent.include([b.min[0], b.min[1], b.min[2]]);
            extent.include([b.max[0], b.max[1], b.max[2]]);
        }
        MoveKind::Dwell { .. } => c.dwell += 1,
        MoveKind::Spindle(_) => c.spindle += 1,
        MoveKind::Coolant { .. } => c.coolant += 1,
        MoveKind::ToolChange { .. } => c.tool_change += 1,
        MoveKind::Pause { .. } => c.pause += 1,
        MoveKind::End => c.end += 1,
    }
}

/// The box around every motion's path (X Y Z).
#[derive(Default)]
struct Extent {
    min: [f64; 3],
    max: [f64; 3],
    any: bool,
}

impl Extent {
    fn include(&mut self, p: [f64; 3]) {
        if !self.any {
            self.min = p;
            self.max = p;
            self.any = true;
            return;
        }
        for (i, v) in p.into_iter().enumerate() {
            self.min[i] = self.min[i].min(v);
            self.max[i] = self.max[i].max(v);
        }
    }

    /// End points, and each point where the arc crosses a plane axis direction.
    fn include_arc(&mut self, arc: &kerf_gcode::ArcMove) {
        self.include(arc.from.xyz());
        self.include(arc.to.xyz());
        let (a, b, _) = arc.plane.axes();
        let c = arc.center;
        let radius = |p: &kerf_gcode::Position| (p.0[a] - c[a]).hypot(p.0[b] - c[b]);
        let r = radius(&arc.from).max(radius(&arc.to));
        let angle = |p: &kerf_gcode::Position| (p.0[b] - c[b]).atan2(p.0[a] - c[a]);
        let tau = std::f64::consts::TAU;
        let (ts, te) = (angle(&arc.from), angle(&arc.to));
        // Counter-clockwise sweep from `lo` of length `sweep` covers the arc.
        let (lo, mut sweep) = if arc.clockwise {
            (te, ts - te)
        } else {
            (ts, te - ts)
        };
        while sweep <= 0.0 {
            sweep += tau;
        }
        let full =
            arc.extra_turns > 0 || (arc.from.0[a] == arc.to.0[a] && arc.from.0[b] == arc.to.0[b]);
        for k in 0..4 {
            let theta = f64::from(k) * tau / 4.0;
            let mut d = (theta - lo) % tau;
            if d < 0.0 {
                d += tau;
            }
            if full || d <= sweep {
                let mut p = arc.from.xyz();
                p[a] = c[a] + r * theta.cos();
                p[b] = c[b] + r * theta.sin();
                let normal = 3 - a - b;
                p[normal] = arc.from.0[normal];
                self.include(p);
            }
        }
    }

    fn finish(&self) -> Option<BoundingBox> {
        self.any.then_some(BoundingBox {
            min_mm: self.min,
            max_mm: self.max,
        })
    }
}

/// Standard output failed (a closed pipe, a full disk): said on standard
/// error, exit status 2, never a panic.
fn output_failed(e: &io::Error) -> ExitCode {
    crate::report!("kerf check: writing to standard output: {e}");
    ExitCode::from(2)
}

fn print_report(r: &FileReport) -> io::Result<()> {
    let mut err = io::stderr().lock();
    for m in &r.messages {
        let _ = writeln!(
            err,
            "{}:{}: {}: {}",
            m.file.as_deref().unwrap_or(&r.path),
            m.line,
            m.kind,
            m.text.trim_start()
        );
    }
    if r.messages_not_shown > 0 {
        let _ = writeln!(
            err,
            "{}: {} more messages not shown",
            r.path, r.messages_not_shown
        );
    }
    for d in r.errors.iter().chain(&r.warnings) {
        let _ = err.write_all(render(&r.path, d).as_bytes());
    }
    if r.errors_not_shown > 0 {
        let _ = writeln!(
            err,
            "{}: {} more errors not shown",
            r.path, r.errors_not_shown
        );
    }
    if let Some(e) = &r.io_error {
        let _ = writeln!(err, "{}: error: {e}", r.path);
    }
    drop(err);
    let mut out = io::stdout().lock();
    if r.ok {
        writeln!(out, "{}", summary(r))?;
    } else if r.io_error.is_none() {
        let n = r.errors.len() as u64 + r.errors_not_shown;
        writeln!(
            out,
            "{}: FAILED: {n} error{}",
            r.path,
            if n == 1 { "" } else { "s" }
        )?;
    }
    out.flush()
}

/// `file:line:col: error[E....]: message`, the line, a caret under the
/// column: kerf_gcode's one renderer.
fn render(path: &str, d: &Diagnostic) -> String {
    kerf_gcode::diagnostic::Diagnostic {
        severity: if d.severity == "error" {
            kerf_gcode::diagnostic::Severity::Error
        } else {
            kerf_gcode::diagnostic::Severity::Warning
        },
        code: d.code,
        file: d.file.clone(),
        line: d.line,
        byte_column: d.byte_column,
        message: d.message.clone(),
        source: d.source.clone(),
        calls: d.calls.clone(),
    }
    .render(path)
}

fn fmt_mm(v: f64) -> String {
    let r = (v * 1e4).round() / 1e4 + 0.0;
    format!("{r}")
}

fn summary(r: &FileReport) -> String {
    let m = &r.moves;
    let other = m.dwell + m.spindle + m.coolant + m.tool_change + m.pause + m.end + m.io;
    let total = m.rapid + m.line + m.arc + m.nurbs + other;
    let mut s = format!(
        "{}: ok: {} blocks, {} moves (rapid {}, line {}, arc {}, nurbs {}, other {}), {} NURBS curve{} ({} control points)",
        r.path,
        r.blocks,
        total,
        m.rapid,
        m.line,
        m.arc,
        m.nurbs,
        other,
        r.nurbs_curves,
        if r.nurbs_curves == 1 { "" } else { "s" },
        r.nurbs_control_points
    );
    match &r.bounding_box {
        Some(b) => {
            let _ = write!(
                s,
                ", bounding box X {}..{} Y {}..{} Z {}..{} mm",
                fmt_mm(b.min_mm[0]),
                fmt_mm(b.max_mm[0]),
                fmt_mm(b.min_mm[1]),
                fmt_mm(b.max_mm[1]),
                fmt_mm(b.min_mm[2]),
                fmt_mm(b.max_mm[2])
            );
        }
        None => s.push_str(", no motion"),
    }
    if let Some(sm) = &r.smoothing {
        let st = kerf_plan::SmoothStats {
            moves_smoothed: sm.moves_smoothed,
            curves: sm.curves,
            pieces: sm.pieces,
            fallback_lines: sm.fallback_lines,
            merged_moves: sm.merged_moves,
            merged_lines: sm.merged_lines,
        };
        let _ = write!(s, ", {}", crate::run::smoothing_text(&st));
    }
    if !r.warnings.is_empty() {
        let _ = write!(
            s,
            ", {} warning{}",
            r.warnings.len(),
            if r.warnings.len() == 1 { "" } else { "s" }
        );
    }
    s
}
