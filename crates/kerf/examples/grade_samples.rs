//! Grades a dry run's samples against the thesis curve, as
//! `docs/accuracy.md` does:
//!
//! ```sh
//! cargo run --release -p kerf --example grade_samples -- first-order.csv --feed 200
//! ```
//!
//! The grader is the independent one of the tests
//! (`crates/kerf-interp/tests/grader/`: its own Cox-de Boor evaluation, no
//! kerf-geom code), the measurements of the reference's `check_samples.py`:
//! every sample projected onto the true curve (Newton, seeded by
//! continuity), the speed of every interval but the last, partial one, the
//! chord error between consecutive samples, the distances of the first and
//! last samples to the curve's ends.
//!
//! Input: `kerf run --backend dry-run` CSV (`t,x,y,z` header, one sample per
//! row). `--curve thesis` (default) is the section 6.2 curve
//! (`programs/thesis-nurbs.nc`), `thesis-uniform` the same with all weights
//! 1 (`programs/thesis-nurbs-uniform.nc`). `--ts SECONDS` takes speeds with
//! the nominal period instead of the printed `t` column. Exit status: 0 the
//! report was printed (whatever the figures are), 2 bad input.

#[path = "../../kerf-interp/tests/grader/mod.rs"]
mod grader;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum CurveName {
    /// Section 6.2: weights 1 25 25 1 25 25 1.
    Thesis,
    /// The same control points and knots, all weights 1.
    ThesisUniform,
}

#[derive(Debug, Parser)]
#[command(about = "Grade dry-run samples (t,x,y,z CSV) against the thesis curve")]
struct Args {
    /// The samples: `kerf run ... --backend dry-run --output FILE.csv`.
    samples: PathBuf,
    /// The curve the samples should lie on.
    #[arg(long, value_enum, default_value_t = CurveName::Thesis)]
    curve: CurveName,
    /// The commanded feed, mm/s (F12000 in the program is 200 mm/s).
    #[arg(long, value_name = "MM_S", default_value_t = 200.0)]
    feed: f64,
    /// Take speeds with this nominal period (t = i * TS) instead of the
    /// printed t column.
    #[arg(long, value_name = "SECONDS")]
    ts: Option<f64>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    match grade(&args) {
        Ok(text) => {
            print!("{text}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("grade_samples: {e}");
            ExitCode::from(2)
        }
    }
}

fn grade(args: &Args) -> Result<String, String> {
    let name = args.samples.display();
    let text = std::fs::read_to_string(&args.samples).map_err(|e| format!("{name}: {e}"))?;
    let mut samples = read_csv(&text).map_err(|e| format!("{name}: {e}"))?;
    if samples.len() < 3 {
        return Err(format!(
            "{name}: {} samples; at least 3 are needed to grade",
            samples.len()
        ));
    }
    if !(args.feed.is_finite() && args.feed > 0.0) {
        return Err(format!("--feed {}: expected a speed in mm/s", args.feed));
    }
    // With --ts the grader's clock counts periods (t = i, differences
    // exactly 1) and speeds are in mm per period, scaled back after: the
    // divisor is the nominal period itself, not a difference of rounded
    // times, as the reference's --ts.
    let scale = match args.ts {
        Some(ts) if !(ts.is_finite() && ts > 0.0) => {
            return Err(format!("--ts {ts}: expected a period in seconds"));
        }
        Some(ts) => {
            for (i, s) in samples.iter_mut().enumerate() {
                s.0 = i as f64;
            }
            ts
        }
        None => 1.0,
    };
    let curve = match args.curve {
        CurveName::Thesis => grader::Curve::thesis([1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0]),
        CurveName::ThesisUniform => grader::Curve::thesis([1.0; 7]),
    };
    let mut r = grader::grade(&samples, &curve, args.feed * scale);
    r.max_speed_dev /= scale;
    r.speed_min /= scale;
    r.speed_max /= scale;
    r.total_time *= scale;
    Ok(format!(
        "{name}: {} samples over {} s\n\
         speed: max |v - F| {:.4e} mm/s at F = {} mm/s, v {:.6} .. {:.6} mm/s (the last, partial step left out)\n\
         chord error {:.4} um\n\
         farthest sample from the curve {:.2e} mm\n\
         first sample {:.2e} mm from the start, last {:.2e} mm from the end; foot points u {} .. {}, {} steps backwards\n",
        r.samples,
        r.total_time,
        r.max_speed_dev,
        args.feed,
        r.speed_min,
        r.speed_max,
        r.chord_max * 1e3,
        r.radial_max,
        r.first_to_start,
        r.last_to_end,
        r.u_first,
        r.u_last,
        r.backward_steps
    ))
}

/// `t,x,y,z` rows after a header naming t, x, y and z (other columns are
/// ignored; a missing z is 0).
fn read_csv(text: &str) -> Result<Vec<(f64, [f64; 3])>, String> {
    let mut lines = text.lines().enumerate();
    let header: Vec<&str> = match lines.next() {
        Some((_, h)) => h.split(',').map(str::trim).collect(),
        None => return Err("empty file; expected a t,x,y,z header".into()),
    };
    let col = |name: &str| header.iter().position(|h| h.eq_ignore_ascii_case(name));
    let (Some(t), Some(x), Some(y)) = (col("t"), col("x"), col("y")) else {
        return Err(format!(
            "line 1: header {:?}; expected t,x,y[,z] (kerf run --backend dry-run)",
            header.join(",")
        ));
    };
    let z = col("z");
    let mut out = Vec::new();
    for (i, line) in lines {
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |k: usize| -> Result<f64, String> {
            let f = fields
                .get(k)
                .ok_or_else(|| format!("line {}: expected {} columns", i + 1, header.len()))?;
            f.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| format!("line {}: {f:?} is not a number", i + 1))
        };
        let zv = match z {
            Some(k) => num(k)?,
            None => 0.0,
        };
        out.push((num(t)?, [num(x)?, num(y)?, zv]));
    }
    Ok(out)
}
