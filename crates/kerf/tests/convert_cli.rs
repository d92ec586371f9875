//! `kerf convert --to grbl`: the written program, the summary, the exit codes.

use std::process::Command;

fn kerf(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kerf"))
        .args(args)
        .output()
        .expect("kerf runs")
}

fn program(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("kerf-convert-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn a_fanuc_nurbs_becomes_arcs_grbl_takes() {
    let path = program(
        "quarter.nc",
        "G90 G17 G21 G94\nG00 X10. Y0.\nG01 Z-1. F300.\nG06.2 P3 K0. X10. Y0. R1. F600.\nK0. X10. Y10. R0.70710678\nK0. X0. Y10. R1.\nK1.\nK1.\nK1.\nM30\n",
    );
    let out = kerf(&[
        "convert",
        "--to",
        "grbl",
        path.to_str().unwrap(),
        "--tolerance",
        "0.001",
        // A board whose own arc chords (0.2 um) leave room within 1 um; at
        // grbl's default 2 um every arc would leave the tolerance.
        "--arc-tolerance",
        "0.0002",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.starts_with("G21 G90 G94 G17\nG0 X10 Y0 Z0\nG1 Z-1 F300\n"),
        "{text}"
    );
    assert!(
        text.contains("G3 "),
        "a counter-clockwise quarter circle: {text}"
    );
    assert!(!text.contains("G6"), "no NURBS left: {text}");
    assert!(text.ends_with("M2\n"), "{text}");
    let summary = String::from_utf8(out.stderr).unwrap();
    assert!(summary.contains("1 NURBS as"), "{summary}");
}

#[test]
fn an_invalid_program_writes_nothing_and_exits_1() {
    let path = program("bad.nc", "G1 X10 F100\nG1 X20 Q\n");
    let output =
        std::env::temp_dir().join(format!("kerf-convert-cli-out-{}.gcode", std::process::id()));
    let out = kerf(&[
        "convert",
        "--to",
        "grbl",
        path.to_str().unwrap(),
        "-o",
        output.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(
        err.contains("bad.nc:2"),
        "the error names file and line: {err}"
    );
    assert!(!output.exists());
}

#[test]
fn a_bad_tolerance_is_a_usage_error() {
    let path = program("ok.nc", "G0 X1\n");
    let out = kerf(&[
        "convert",
        "--to",
        "grbl",
        path.to_str().unwrap(),
        "--tolerance",
        "-1",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn nothing_is_assumed_about_where_the_board_starts() {
    // Issue 14: from a board at X5 Y5 Z2, a square meant to be cut at Z0
    // from the origin was cut at Z2 from X5 Y5: the converter had dropped
    // the axis words equal to the zero it assumed.
    let path = program(
        "square.nc",
        "G21 G90\nG1 X10 F300\nG1 Y10\nG1 X0\nG1 Y0\nM2\n",
    );
    let out = kerf(&["convert", "--to", "grbl", path.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        text, "G21 G90 G94 G17\nG1 X10 Y0 Z0 F300\nY10\nX0\nY0\nM2\n",
        "the first motion names every axis; G1 is not repeated"
    );
    // With the board's position given, the program is read from there, as
    // grbl reads it: the axes it does not name stay where the board is.
    let out = kerf(&[
        "convert",
        "--to",
        "grbl",
        path.to_str().unwrap(),
        "--start",
        "5,5,2",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(text, "G21 G90 G94 G17\nG1 X10 F300\nY10\nX0\nY0\nM2\n");
    let out = kerf(&[
        "convert",
        "--to",
        "grbl",
        path.to_str().unwrap(),
        "--start",
        "5,5",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn arcs_grbl_would_cut_too_coarsely_are_split() {
    // A 2 mm radius quarter arc on a board with $12 = 0.01: grbl makes
    // floor(0.5 * pi/2 * 2 / sqrt(0.01 * 3.99)) = 7 chords bulging 13 um;
    // at a 5 um tolerance no piece of it works as an arc, so kerf writes
    // chords of its own within the tolerance.
    let path = program("arc.nc", "G21 G90\nG0 X2 Y0 Z0\nG3 X0 Y2 I-2 J0 F600\nM2\n");
    let out = kerf(&[
        "convert",
        "--to",
        "grbl",
        path.to_str().unwrap(),
        "--arc-tolerance",
        "0.01",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    let summary = String::from_utf8(out.stderr).unwrap();
    assert!(
        text.lines()
            .filter(|l| l.starts_with("G1") || l.starts_with('X'))
            .count()
            > 1
            || text.matches('I').count() > 1,
        "{text}"
    );
    assert!(summary.contains("programmed arcs split"), "{summary}");
    // At grbl's default $12 = 0.002 its 17 chords bulge 2.2 um: the arc goes
    // out whole.
    let out = kerf(&["convert", "--to", "grbl", path.to_str().unwrap()]);
    let text = String::from_utf8(out.stdout).unwrap();
    assert_eq!(
        text,
        "G21 G90 G94 G17\nG0 X2 Y0 Z0\nG3 X0 Y2 I-2 J0 F600\nM2\n"
    );
}
