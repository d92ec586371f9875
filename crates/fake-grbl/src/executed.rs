//! Where a program run on a grbl board went: the path the board executed
//! (its polyline of planner-block ends, [`crate::FakeLog::path`] or
//! grbl-sim's block file) against the program's own path (kerf's reading of
//! it, arcs and NURBS exact), both ways, and where the board ended against
//! the program's end point.
//!
//! One check for everything that runs a program on a fake board: the tests
//! of `kerf run --backend grbl`, of kerfd in front of a grbl board, and
//! kerf-grbl's `executed_path` example.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use kerf_grbl::convert::{interpret, program_path};

/// A position, mm.
pub type P3 = [f64; 3];

/// The program's path is sampled at this spacing, mm.
const PROGRAM_STEP_MM: f64 = 0.005;

/// The part programs (`.nc`, `.ngc`) under `dir` and its subdirectories,
/// sorted.
pub fn part_programs(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut dirs = vec![dir.to_path_buf()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let p = entry.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "nc" || x == "ngc") {
                files.push(p);
            }
        }
    }
    files.sort();
    files
}

/// The program's path in the board's machine coordinates, sampled every
/// 5 um: the program is read from the board's machine position `start_mm`,
/// in the board's work coordinates (work offset `offset_mm`, G54...), as a
/// sender that takes the board's work position as its own.
pub fn program_path_mm(
    text: &str,
    file: &str,
    start_mm: P3,
    offset_mm: P3,
) -> kerf_grbl::Result<Vec<P3>> {
    let work: P3 = std::array::from_fn(|i| start_mm[i] - offset_mm[i]);
    let mut initial = kerf_gcode::Position::default();
    initial.0[..3].copy_from_slice(&work);
    let moves = interpret(
        text,
        file,
        kerf_gcode::Config {
            initial_position: initial,
            ..kerf_gcode::Config::default()
        },
    )?;
    Ok(program_path(&moves, work, PROGRAM_STEP_MM)
        .into_iter()
        .map(|p| std::array::from_fn(|i| p[i] + offset_mm[i]))
        .collect())
}

fn dist(a: P3, b: P3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn segment_dist(p: P3, a: P3, b: P3) -> f64 {
    let ab: P3 = std::array::from_fn(|i| b[i] - a[i]);
    let l2: f64 = ab.iter().map(|v| v * v).sum();
    let t = if l2 > 0.0 {
        ((0..3).map(|i| (p[i] - a[i]) * ab[i]).sum::<f64>() / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    dist(p, std::array::from_fn(|i| a[i] + ab[i] * t))
}

/// The largest distance from a point of the polyline `from` (subdivided to
/// 5 um) to the polyline `to`, mm, found on a grid of 0.25 mm cells searched
/// one cell around: a point with no segment of `to` that near reads as
/// infinitely far (so does every point when `to` has fewer than two); 0
/// when `from` is empty.
pub fn one_way(from: &[P3], to: &[P3]) -> f64 {
    const CELL: f64 = 0.25;
    let key = |p: &P3| p.map(|v| (v / CELL).floor() as i64);
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for i in 0..to.len().saturating_sub(1) {
        // Every cell a segment passes through.
        let n = ((dist(to[i], to[i + 1]) / CELL).ceil() as usize).max(1);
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
                        best = best.min(segment_dist(p, to[i], to[i + 1]));
                    }
                }
            }
        }
        worst = worst.max(best);
    };
    for w in from.windows(2) {
        let n = ((dist(w[0], w[1]) / PROGRAM_STEP_MM).ceil() as usize).max(1);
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

/// An executed path measured against its program ([`compare`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Comparison {
    /// Planner blocks the board executed (points of its path after the
    /// first).
    pub blocks: usize,
    /// Where the board ended, machine mm.
    pub board_end_mm: P3,
    /// Where the program ends, machine mm.
    pub program_end_mm: P3,
    /// The largest distance from the executed path to the program's, mm.
    pub executed_off_mm: f64,
    /// The largest distance from the program's path to the executed one, mm.
    pub program_off_mm: f64,
}

impl Comparison {
    /// How far the board ended from the program's end point, mm.
    pub fn end_off_mm(&self) -> f64 {
        dist(self.board_end_mm, self.program_end_mm)
    }

    /// The run is right: the board ended on the program's end point to half
    /// a step on every axis, and each path is within `tolerance_mm` plus a
    /// step of the other. The error says what is wrong.
    pub fn check(&self, tolerance_mm: f64, step_mm: f64) -> Result<(), String> {
        let (last, end) = (self.board_end_mm, self.program_end_mm);
        if (0..3).any(|i| (last[i] - end[i]).abs() > step_mm / 2.0 + 1e-9) {
            return Err(format!(
                "the board ended at {last:?}, the program at {end:?}"
            ));
        }
        let budget = tolerance_mm + step_mm + 1e-6;
        if self.executed_off_mm > budget || self.program_off_mm > budget {
            return Err(format!(
                "executed path {} mm from the program's, the program's {} mm from it (at most {budget} mm)",
                self.executed_off_mm, self.program_off_mm
            ));
        }
        Ok(())
    }
}

/// Measures the path a board executed (`executed`, machine mm, starting
/// where the program started) against the program `text`, read as
/// [`program_path_mm`] reads it. An error if the program does not convert
/// or the board's path is empty.
pub fn compare(
    text: &str,
    file: &str,
    executed: &[P3],
    start_mm: P3,
    offset_mm: P3,
) -> Result<Comparison, String> {
    let expected = program_path_mm(text, file, start_mm, offset_mm).map_err(|e| e.to_string())?;
    let board_end_mm = *executed.last().ok_or("the board's path is empty")?;
    // program_path starts with the start point: never empty.
    let program_end_mm = expected.last().copied().unwrap_or(start_mm);
    Ok(Comparison {
        blocks: executed.len().saturating_sub(1),
        board_end_mm,
        program_end_mm,
        executed_off_mm: one_way(executed, &expected),
        program_off_mm: one_way(&expected, executed),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_path_is_on_itself_and_a_shifted_one_is_off_by_the_shift() {
        let square = [
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [10.0, 10.0, 0.0],
            [0.0, 10.0, 0.0],
        ];
        assert!(one_way(&square, &square) < 1e-12);
        let shifted: Vec<P3> = square.iter().map(|p| [p[0], p[1], p[2] + 0.1]).collect();
        assert!((one_way(&shifted, &square) - 0.1).abs() < 1e-12);
        // A corner cut short is seen from the program's side only.
        let cut = [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]];
        assert!(one_way(&cut, &square) > 7.0);
        assert!(one_way(&square, &cut) > 7.0);
        let inside = [[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]];
        assert!(one_way(&inside, &square) < 1e-12);
        // Beyond the search radius reads as infinitely far.
        assert!(one_way(&square[..2], &inside) > 4.9);
    }

    #[test]
    fn a_square_run_exactly_passes_and_one_that_stops_short_fails() {
        let text = "G21 G90\nG0 X0 Y0 Z0\nG1 X10 F3000\nY10\nM2\n";
        let start = [5.0, 5.0, 2.0];
        let offset = [1.0, 1.0, 1.0];
        let ran = [start, [1.0, 1.0, 1.0], [11.0, 1.0, 1.0], [11.0, 11.0, 1.0]];
        let c = compare(text, "square.nc", &ran, start, offset).unwrap();
        assert_eq!(c.blocks, 3);
        assert_eq!(c.program_end_mm, [11.0, 11.0, 1.0]);
        assert!(c.end_off_mm() < 1e-12);
        c.check(0.005, 0.001).unwrap();
        let short = compare(text, "square.nc", &ran[..3], start, offset).unwrap();
        let e = short.check(0.005, 0.001).unwrap_err();
        assert!(e.contains("the board ended at"), "{e}");
        assert!(compare(text, "square.nc", &[], start, offset).is_err());
        let bad = compare("G1 X1 Q\n", "bad.nc", &ran, start, offset).unwrap_err();
        assert!(bad.contains("bad.nc"), "{bad}");
    }
}
