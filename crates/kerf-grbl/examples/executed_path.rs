//! How far a path a grbl board executed is from the program it was sent:
//! the two-sided distance between the program's path (kerf's reading of
//! it, arcs and NURBS exact) and the board's polyline of planner-block ends,
//! and where the board ended against the program's end point.
//!
//! `cargo run --release -p kerf-grbl --example executed_path -- PROGRAM PATHFILE
//! [--steps-per-mm N] [--start X,Y,Z] [--offset X,Y,Z]`
//!
//! PATHFILE has one position per line, `x,y,z` or `x, y, z, ...` (extra
//! fields ignored, `#` lines skipped): the fake grbl's `--path` file (mm),
//! or grbl-sim's block file (`-b`: steps, give `--steps-per-mm`; its
//! positions count from where the board powered up, given by `--start`).
//! `--start` is the board's machine position when the program started (the
//! program is read from there), `--offset` its work offset (G54...): the
//! program's coordinates are the board's work coordinates.

use fake_grbl::executed::{P3, compare};

fn xyz(text: &str) -> Result<P3, String> {
    let v: Vec<f64> = text
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|e| format!("{text:?}: {e}"))
        })
        .collect::<Result<_, _>>()?;
    if v.len() < 3 {
        return Err(format!("{text:?}: expected x,y,z"));
    }
    Ok([v[0], v[1], v[2]])
}

fn main() -> Result<(), String> {
    let mut args = std::env::args().skip(1);
    let program = args
        .next()
        .ok_or("usage: PROGRAM PATHFILE [--steps-per-mm N] [--start X,Y,Z] [--offset X,Y,Z]")?;
    let path_file = args.next().ok_or("a PATHFILE")?;
    let (mut spm, mut start, mut offset) = (None, [0.0; 3], [0.0; 3]);
    while let Some(flag) = args.next() {
        let v = args.next().ok_or(format!("{flag} needs a value"))?;
        match flag.as_str() {
            "--steps-per-mm" => spm = Some(v.parse::<f64>().map_err(|e| e.to_string())?),
            "--start" => start = xyz(&v)?,
            "--offset" => offset = xyz(&v)?,
            other => return Err(format!("unknown flag {other}")),
        }
    }
    let text = std::fs::read_to_string(&program).map_err(|e| format!("{program}: {e}"))?;
    let file = std::fs::read_to_string(&path_file).map_err(|e| format!("{path_file}: {e}"))?;
    let mut path = Vec::new();
    if spm.is_some() {
        // grbl-sim's block positions count from power-up.
        path.push(start);
    }
    for line in file
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
    {
        let p = xyz(line)?;
        path.push(match spm {
            Some(s) => std::array::from_fn(|i| start[i] + p[i] / s),
            None => p,
        });
    }
    let c = compare(&text, &program, &path, start, offset)?;
    let (last, end) = (c.board_end_mm, c.program_end_mm);
    println!(
        "{program}: {} blocks; ended at {:.4},{:.4},{:.4}, the program at {:.4},{:.4},{:.4} (off by {:.4} mm); executed path {:.2} um from the program's, the program's {:.2} um from it",
        c.blocks,
        last[0],
        last[1],
        last[2],
        end[0],
        end[1],
        end[2],
        c.end_off_mm(),
        c.executed_off_mm * 1e3,
        c.program_off_mm * 1e3
    );
    Ok(())
}
