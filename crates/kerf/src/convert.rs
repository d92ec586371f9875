//! `kerf convert --to grbl PROGRAM [--output FILE] [--tolerance MM]
//! [--arc-tolerance MM] [--start X,Y,Z]`: write a program as G-code a grbl
//! 1.1 board takes (NURBS as checked biarcs), within the tolerance as the
//! board executes it (its `$12` chords included).
//!
//! Exit status: 0 converted, 1 the program has errors (nothing is written),
//! 2 a usage or IO error.

use std::path::PathBuf;
use std::process::ExitCode;

use kerf_config::Config;
use kerf_grbl::convert::{ConvertOptions, GrblArcs, convert_program};

/// What to convert to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Target {
    /// grbl 1.1: G0-G3 with IJK offsets, no NURBS, no M6.
    Grbl,
}

#[derive(Debug, clap::Args)]
pub struct Args {
    /// The dialect to write.
    #[arg(long, value_enum)]
    pub to: Target,
    /// The part program.
    #[arg(value_name = "PROGRAM")]
    pub program: PathBuf,
    /// Write to FILE instead of standard output.
    #[arg(long, short, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Largest deviation of the path the board executes from the program's,
    /// mm (default: the config's grbl.convert_tolerance_mm).
    #[arg(long, value_name = "MM", allow_negative_numbers = true)]
    pub tolerance: Option<f64>,
    /// The board's arc tolerance, its `$12` (grbl cuts every G2/G3 into
    /// chords this far from the circle, up to about four times as far when
    /// it rounds their count down; kerf budgets for them).
    #[arg(
        long,
        value_name = "MM",
        default_value_t = 0.002,
        allow_negative_numbers = true
    )]
    pub arc_tolerance: f64,
    /// Where the board will stand when the program starts (its work
    /// position). Without it nothing is assumed: the first motion names
    /// every axis, and the program is read as starting at X0 Y0 Z0.
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_xyz, allow_hyphen_values = true)]
    pub start: Option<[f64; 3]>,
    /// Machine configuration (TOML); default: the built-in machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Emit M7 (mist coolant): only boards built with ENABLE_M7 take it.
    #[arg(long)]
    pub allow_m7: bool,
}

/// `X,Y,Z` in mm.
pub fn parse_xyz(text: &str) -> Result<[f64; 3], String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| format!("expected X,Y,Z in mm, like 5,5,2, not {text:?}"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([*x, *y, *z]),
        _ => Err(format!(
            "expected three numbers X,Y,Z, like 5,5,2, not {text:?}"
        )),
    }
}

/// Loads `--config FILE` or the built-in machine.
pub fn load_config(path: Option<&PathBuf>) -> Result<Config, String> {
    match path {
        None => Ok(Config::builtin()),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            Config::parse(&text).map_err(|e| format!("{}: {e}", p.display()))
        }
    }
}

pub fn run(args: &Args) -> ExitCode {
    let config = match load_config(args.config.as_ref()) {
        Ok(c) => c,
        Err(e) => return usage(&e),
    };
    let tolerance_mm = args.tolerance.unwrap_or(config.grbl.convert_tolerance_mm);
    if !(tolerance_mm.is_finite() && tolerance_mm > 0.0) {
        return usage(&format!(
            "--tolerance {tolerance_mm}: expected a positive number of mm, like 0.005"
        ));
    }
    let name = args.program.display().to_string();
    let text = match std::fs::read(&args.program) {
        Ok(bytes) => String::from_utf8_lossy(&bytes).into_owned(),
        Err(e) => return usage(&format!("{name}: {e}")),
    };
    if !(args.arc_tolerance.is_finite() && args.arc_tolerance > 0.0) {
        return usage(&format!(
            "--arc-tolerance {}: expected the board's $12, a positive number of mm like 0.002",
            args.arc_tolerance
        ));
    }
    let options = ConvertOptions {
        tolerance_mm,
        allow_m7: args.allow_m7,
        arcs: GrblArcs::new(args.arc_tolerance),
        start_mm: args.start,
        ..ConvertOptions::default()
    };
    // The machine's offsets, tools and travel: a converted program stays in
    // the travel too.
    let files = match crate::state::MachineFiles::load(args.config.as_deref()) {
        Ok(f) => f,
        Err(e) => return usage(&e.to_string()),
    };
    let interp = crate::state::interp_config(
        args.config.is_some().then_some(&config),
        &files,
        kerf_gcode::Position::default(),
    );
    let mut interp = interp;
    if let Some(s) = args.start {
        interp.initial_position.0[..3].copy_from_slice(&s);
    }
    // Every error with its caret, as `kerf check` prints it; then what the
    // board cannot take of grbl's `$` lines.
    let checked = crate::diag::validate_text(&text, &name, interp.clone(), &[Some(0.0); 6])
        .and_then(|()| crate::diag::for_grbl_board(&text, &name));
    let text = match checked {
        Ok(t) => t,
        Err(e) => {
            crate::report!("{e}");
            crate::report!("kerf convert: the program has errors; nothing was written");
            return ExitCode::from(1);
        }
    };
    let converted = match convert_program(&text, &name, interp, &options) {
        Ok(c) => c,
        Err(e) => {
            crate::report!("{e}");
            crate::report!("kerf convert: the program has errors; nothing was written");
            return ExitCode::from(1);
        }
    };
    let out = converted.text();
    let written = match &args.output {
        Some(path) => std::fs::write(path, &out).map_err(|e| format!("{}: {e}", path.display())),
        None => {
            use std::io::Write;
            let mut stdout = std::io::stdout().lock();
            match stdout
                .write_all(out.as_bytes())
                .and_then(|()| stdout.flush())
            {
                Ok(()) => Ok(()),
                Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
                Err(e) => Err(format!("standard output: {e}")),
            }
        }
    };
    if let Err(e) = written {
        return usage(&e);
    }
    let s = &converted.stats;
    let mut split = String::new();
    if s.arcs_split + s.arcs_as_lines > 0 {
        split = format!(
            "; {} programmed arcs split and {} written as lines so that grbl's chords stay within the tolerance",
            s.arcs_split, s.arcs_as_lines
        );
    }
    crate::report!(
        "kerf convert: {} blocks; {} NURBS as {} G2/G3 + {} G1, largest checked deviation {:.3} um as executed with $12={} (tolerance {:.3} um){split}",
        converted.lines.len(),
        s.nurbs_curves,
        s.nurbs_arcs,
        s.nurbs_lines,
        s.max_deviation_mm * 1e3,
        args.arc_tolerance,
        tolerance_mm * 1e3
    );
    ExitCode::SUCCESS
}

fn usage(message: &str) -> ExitCode {
    crate::report!("kerf convert: {message}");
    ExitCode::from(2)
}
