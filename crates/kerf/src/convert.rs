//! `kerf convert --to grbl PROGRAM [--output FILE] [--tolerance MM]`: write a
//! program as G-code a grbl 1.1 board takes (NURBS as checked biarcs).
//!
//! Exit status: 0 converted, 1 the program has errors (nothing is written),
//! 2 a usage or IO error.

use std::path::PathBuf;
use std::process::ExitCode;

use kerf_config::Config;
use kerf_grbl::convert::{ConvertOptions, convert_program};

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
    /// Largest deviation of an emitted block from the curve, mm (default:
    /// the config's grbl.convert_tolerance_mm).
    #[arg(long, value_name = "MM")]
    pub tolerance: Option<f64>,
    /// Machine configuration (TOML); default: the built-in machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Emit M7 (mist coolant): only boards built with ENABLE_M7 take it.
    #[arg(long)]
    pub allow_m7: bool,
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
    let options = ConvertOptions {
        tolerance_mm,
        allow_m7: args.allow_m7,
        ..ConvertOptions::default()
    };
    // The machine's offsets, tools and travel: a converted program stays in
    // the travel too.
    let files = match crate::state::MachineFiles::load(args.config.as_deref()) {
        Ok(f) => f,
        Err(e) => return usage(&e),
    };
    let interp = crate::state::interp_config(
        args.config.is_some().then_some(&config),
        &files,
        kerf_gcode::Position::default(),
    );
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
    crate::report!(
        "kerf convert: {} blocks; {} NURBS as {} G2/G3 + {} G1, largest checked deviation {:.3} um (tolerance {:.3} um)",
        converted.lines.len(),
        s.nurbs_curves,
        s.nurbs_arcs,
        s.nurbs_lines,
        s.max_deviation_mm * 1e3,
        tolerance_mm * 1e3
    );
    ExitCode::SUCCESS
}

fn usage(message: &str) -> ExitCode {
    crate::report!("kerf convert: {message}");
    ExitCode::from(2)
}
