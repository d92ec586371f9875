//! `kerf check PROGRAM...`: validate part programs.
//!
//! Each file is streamed line by line through the parser and the interpreter,
//! so a program of any size is checked in bounded memory. Exit status: 0 when
//! every file checks clean, 1 when any has an error, 2 on a usage or IO error.

use std::fmt::Write as _;
use std::fs::File;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use kerf_gcode::{Block, Config, Interpreter, MAX_LINE_BYTES, Move, MoveKind, parse_line_into};
use serde::Serialize;

use crate::lines::{Line, LineReader};

/// Errors reported per file before the rest are only counted.
const MAX_ERRORS_PER_FILE: usize = 100;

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
    /// tool table (tools it lacks are errors, E0219). Without it, tools are
    /// unknown and taken as zero (warning W0005) and travel is not checked.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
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
    #[serde(skip)]
    byte_column: u32,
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
    errors: Vec<Diagnostic>,
    warnings: Vec<Diagnostic>,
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
    let machine = match load_machine(args.config.as_deref()) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("kerf check: {e}");
            return ExitCode::from(2);
        }
    };
    for f in &files {
        let report = check_file(f, &machine);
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
    config: Config,
    /// Each axis' home (`$H`), X Y Z A B C.
    home: [Option<f64>; 6],
}

/// The interpreter's settings for `--config FILE` (or none).
fn load_machine(config: Option<&Path>) -> Result<Machine, String> {
    let files = crate::state::MachineFiles::load(config)?;
    let machine = match config {
        None => None,
        Some(path) => {
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            Some(
                kerf_config::Config::parse(&text)
                    .map_err(|e| format!("{}: {e}", path.display()))?,
            )
        }
    };
    let mut start = kerf_gcode::Position::default();
    let mut home = [Some(0.0); 6];
    if let Some(m) = &machine {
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
        config: crate::state::interp_config(machine.as_ref(), &files, start),
        home,
    })
}

fn check_file(path: &Path, machine: &Machine) -> FileReport {
    let config = &machine.config;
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
    let mut interp = Interpreter::new(config.clone());
    let home = machine.home;
    let mut block = Block::default();
    let mut moves: Vec<Move> = Vec::new();
    let mut text = Vec::with_capacity(256);
    let mut extent = Extent::default();
    loop {
        let kind = match reader.next(&mut text) {
            Ok(k) => k,
            Err(e) => {
                report.io_error = Some(format!("line {}: {e}", reader.line + 1));
                break;
            }
        };
        let line = reader.line;
        let result = match kind {
            Line::Eof => break,
            Line::TooLong => Err(kerf_gcode::Error::new(
                line,
                1,
                kerf_gcode::ErrorKind::LineTooLong {
                    max: MAX_LINE_BYTES,
                },
            )),
            Line::Text if crate::system_line::is_system_line(&text) => {
                moves.clear();
                report.blocks += 1;
                crate::system_line::system_line(&text, line, &mut interp, &home).map(
                    |(m, warning)| {
                        moves = m;
                        if let Some(w) = warning {
                            report.warnings.push(diagnostic(
                                "warning",
                                w.kind.code(),
                                w.line,
                                w.column,
                                w.kind.to_string(),
                                Some(String::from_utf8_lossy(&text).into_owned()),
                            ));
                        }
                    },
                )
            }
            Line::Text => parse_line_into(line, &text, &mut block).and_then(|()| {
                if !block.words.is_empty() {
                    report.blocks += 1;
                }
                moves.clear();
                interp.block(&block, &mut moves)
            }),
        };
        report.lines = u64::from(line);
        if let Err(e) = result {
            let source =
                matches!(kind, Line::Text).then(|| String::from_utf8_lossy(&text).into_owned());
            let source = if e.line == line { source } else { None };
            push_error(&mut report, &e, source);
            continue;
        }
        for m in &moves {
            count(&mut report, &mut extent, m);
        }
        for w in interp.take_warnings() {
            let source = (w.line == line).then(|| String::from_utf8_lossy(&text).into_owned());
            report.warnings.push(diagnostic(
                "warning",
                w.kind.code(),
                w.line,
                w.column,
                w.kind.to_string(),
                source,
            ));
        }
    }
    if report.io_error.is_none()
        && let Err(e) = interp.finish()
    {
        push_error(&mut report, &e, None);
    }
    fill_sources(path, &mut report);
    report.bounding_box = extent.finish();
    report.ok =
        report.errors.is_empty() && report.errors_not_shown == 0 && report.io_error.is_none();
    report
}

fn push_error(report: &mut FileReport, e: &kerf_gcode::Error, source: Option<String>) {
    if report.errors.len() >= MAX_ERRORS_PER_FILE {
        report.errors_not_shown += 1;
        return;
    }
    report.errors.push(diagnostic(
        "error",
        e.code(),
        e.line,
        e.column,
        e.kind.to_string(),
        source,
    ));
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
        byte_column,
    };
    set_source(&mut d, source);
    d
}

fn set_source(d: &mut Diagnostic, source: Option<String>) {
    if let Some(s) = &source {
        let upto = (d.byte_column as usize).saturating_sub(1).min(s.len());
        let prefix = String::from_utf8_lossy(&s.as_bytes()[..upto]);
        d.column = prefix.chars().count() as u32 + 1;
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
        .filter(|d| d.source.is_none() && d.line > 0)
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

/// `file:line:col: error[E....]: message`, the line, a caret under the column.
fn render(path: &str, d: &Diagnostic) -> String {
    let mut s = format!(
        "{path}:{}:{}: {}[{}]: {}\n",
        d.line, d.column, d.severity, d.code, d.message
    );
    if let Some(src) = &d.source {
        let num = d.line.to_string();
        let pad = " ".repeat(num.len());
        let upto = (d.byte_column as usize).saturating_sub(1).min(src.len());
        let under: String = String::from_utf8_lossy(&src.as_bytes()[..upto])
            .chars()
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        let _ = write!(s, "{pad} |\n{num} | {src}\n{pad} | {under}^\n");
    }
    s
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
