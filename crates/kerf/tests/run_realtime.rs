//! `kerf run --backend sim|stepdir`: the real-time faces, run as a user runs
//! them (stdout is a pipe here, so no progress bar and no raw keys).

use std::path::PathBuf;
use std::process::{Command, Output};

fn kerf(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_kerf"))
        .args(args)
        .output()
        .expect("kerf runs")
}

/// A program file in a fresh temporary directory.
fn program(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kerf-rt-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Runs and returns (exit code, stdout, stderr).
fn check(args: &[&str]) -> (i32, String, String) {
    let out = kerf(args);
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Half a second of motion: a short quarter-circle NURBS and a line back.
const SHORT: &str = "G90 G17 G21 G94\nG00 X5 Y0\nG06.2 P3 K0 X5 Y0 R1 F1800\nK0 X5 Y5 R0.70710678\nK0 X0 Y5 R1\nK1\nK1\nK1\nG01 X0 Y0 F1800\nM30\n";

#[test]
fn sim_runs_in_real_time_and_summarises() {
    let p = program("short.nc", SHORT);
    let (code, out, err) = check(&["run", p.to_str().unwrap(), "--backend", "sim"]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("on the simulated machine (sim)"), "{out}");
    assert!(out.contains("\ncompleted\n"), "{out}");
    for field in [
        "program time",
        "wall time",
        "samples",
        "deadline misses",
        "worst lateness",
        "underruns",
    ] {
        assert!(out.contains(field), "{field} missing: {out}");
    }
    assert!(
        out.contains("sim: ") && out.contains("end x=0 y=0 z=0"),
        "{out}"
    );
    assert!(
        !out.contains('\u{1b}'),
        "no terminal escapes when stdout is a pipe: {out:?}"
    );
}

#[test]
fn sim_at_250_us() {
    let p = program("short250.nc", SHORT);
    let (code, out, err) = check(&[
        "run",
        p.to_str().unwrap(),
        "--backend",
        "sim",
        "--period",
        "0.00025",
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("period 0.00025 s"), "{out}");
}

#[test]
fn a_program_outside_the_travel_is_refused_with_its_line_and_nothing_moves() {
    let p = program("outside.nc", "G90 G21\nG1 X10 F600\nG1 Y-250\nM30\n");
    let (code, out, err) = check(&["run", p.to_str().unwrap(), "--backend", "sim"]);
    assert_eq!(code, 1, "{out}\n{err}");
    assert!(
        err.contains("outside.nc:3:1: error[E0233]: this move takes Y to -250.000 mm, outside the machine's travel")
            && err.contains("3 | G1 Y-250\n  | ^\n"),
        "{err}"
    );
    assert!(err.contains("nothing was run"), "{err}");
    assert!(out.is_empty(), "{out}");
}

#[test]
fn stepdir_writes_a_vcd_trace_and_a_step_summary() {
    let p = program("steps.nc", SHORT);
    let vcd = p.with_extension("vcd");
    let (code, out, err) = check(&[
        "run",
        p.to_str().unwrap(),
        "--backend",
        "stepdir",
        "--output",
        vcd.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{out}\n{err}");
    assert!(out.contains("highest step rate"), "{out}");
    assert!(
        out.contains("x: 8000 steps (count +0)"),
        "5 mm out and back at 800 steps/mm: {out}"
    );
    let trace = std::fs::read_to_string(&vcd).unwrap();
    assert!(
        trace.starts_with("$version kerf stepdir $end\n$timescale 1ns $end\n"),
        "{}",
        &trace[..80]
    );
    assert!(trace.contains("$var wire 1 ! x_step $end"));
    assert_eq!(
        trace.lines().filter(|l| *l == "1!").count(),
        8000,
        "one rising edge per x step"
    );
}

#[test]
fn stepdir_refuses_a_program_faster_than_the_step_rate() {
    // The constant profile runs line 3 at its 500 mm/s, past the 250 000
    // steps/s of 800 steps/mm (the planned profile would cap it at the axis'
    // 200 mm/s).
    let p = program("fast.nc", "G90 G21\nG1 X50 F3000\nG1 X100 F30000\nM30\n");
    let (code, _out, err) = check(&[
        "run",
        p.to_str().unwrap(),
        "--backend",
        "stepdir",
        "--profile",
        "constant",
    ]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("line 3: axis x needs"), "{err}");
}

#[test]
fn sim_stops_on_sigint_within_the_limits_and_says_where() {
    let p = program("long.nc", "G90 G21\nG1 X100 F1200\nM30\n");
    let child = Command::new(env!("CARGO_BIN_EXE_kerf"))
        .args(["run", p.to_str().unwrap(), "--backend", "sim"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(1500));
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(3), "{stdout}");
    assert!(
        stdout.contains("aborted at line 2, stopped at x="),
        "{stdout}"
    );
}
