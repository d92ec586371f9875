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
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.starts_with("G21 G90 G94 G17\nG0 X10\nG1 Z-1 F300\n"),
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
