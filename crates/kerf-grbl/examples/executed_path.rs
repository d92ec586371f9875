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

use kerf_grbl::convert::{interpret, program_path};

type P3 = [f64; 3];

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

fn d3(a: P3, b: P3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn seg(p: P3, a: P3, b: P3) -> f64 {
    let ab: P3 = std::array::from_fn(|i| b[i] - a[i]);
    let l2: f64 = ab.iter().map(|v| v * v).sum();
    let t = if l2 > 0.0 {
        ((0..3).map(|i| (p[i] - a[i]) * ab[i]).sum::<f64>() / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    d3(p, std::array::from_fn(|i| a[i] + ab[i] * t))
}

/// Largest distance from `from` (subdivided to 5 um) to the polyline `to`.
fn one_way(from: &[P3], to: &[P3]) -> f64 {
    use std::collections::HashMap;
    const CELL: f64 = 0.25;
    let key = |p: &P3| p.map(|v| (v / CELL).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for i in 0..to.len().saturating_sub(1) {
        let n = ((d3(to[i], to[i + 1]) / CELL).ceil() as usize).max(1);
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let p: P3 = std::array::from_fn(|j| to[i][j] + (to[i + 1][j] - to[i][j]) * f);
            let v = grid.entry(key(&p)).or_default();
            if v.last() != Some(&i) {
                v.push(i);
            }
        }
    }
    let mut worst = 0.0f64;
    let mut check = |p: P3| {
        let k = key(&p);
        let mut best = f64::INFINITY;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    for &i in grid
                        .get(&[k[0] + dx, k[1] + dy, k[2] + dz])
                        .into_iter()
                        .flatten()
                    {
                        best = best.min(seg(p, to[i], to[i + 1]));
                    }
                }
            }
        }
        worst = worst.max(best);
    };
    for w in from.windows(2) {
        let n = ((d3(w[0], w[1]) / 0.005).ceil() as usize).max(1);
        for k in 0..n {
            let f = k as f64 / n as f64;
            check(std::array::from_fn(|j| w[0][j] + (w[1][j] - w[0][j]) * f));
        }
    }
    if let Some(p) = from.last() {
        check(*p);
    }
    worst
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
    let work: P3 = std::array::from_fn(|i| start[i] - offset[i]);
    let mut initial = kerf_gcode::Position::default();
    initial.0[..3].copy_from_slice(&work);
    let moves = interpret(
        &text,
        &program,
        kerf_gcode::Config {
            initial_position: initial,
            ..kerf_gcode::Config::default()
        },
    )
    .map_err(|e| e.to_string())?;
    let expected: Vec<P3> = program_path(&moves, work, 0.005)
        .into_iter()
        .map(|p| std::array::from_fn(|i| p[i] + offset[i]))
        .collect();
    let end = *expected.last().ok_or("no motion")?;
    let last = *path.last().ok_or("an empty path")?;
    println!(
        "{program}: {} blocks; ended at {:.4},{:.4},{:.4}, the program at {:.4},{:.4},{:.4} (off by {:.4} mm); executed path {:.2} um from the program's, the program's {:.2} um from it",
        path.len().saturating_sub(1),
        last[0],
        last[1],
        last[2],
        end[0],
        end[1],
        end[2],
        d3(last, end),
        one_way(&path, &expected) * 1e3,
        one_way(&expected, &path) * 1e3
    );
    Ok(())
}
