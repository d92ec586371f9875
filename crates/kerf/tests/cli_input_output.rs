//! The command line against hostile surroundings: line ends of every kind,
//! standard output closed or full, configuration values out of range.

use std::os::fd::FromRawFd;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

fn temp(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kerf-cli-io-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

/// Runs kerf; (exit code, stdout, stderr).
fn kerf(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_kerf"))
        .args(args)
        .output()
        .expect("kerf runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The samples of a dry run, as JSON lines.
fn dry_run_lines(program: &Path) -> Vec<String> {
    let (code, out, err) = kerf(&[
        "run",
        program.to_str().unwrap(),
        "--backend",
        "dry-run",
        "--format",
        "jsonl",
    ]);
    assert_eq!(code, 0, "{err}");
    out.lines().map(str::to_string).collect()
}

#[test]
fn cr_lf_and_crlf_end_lines_in_check_and_run() {
    // A bare CR ends a line: the spindle starts after the move, not before.
    let cr = temp("cr.nc", b"G21 G90\rG0 X10\rM3 S1000\rG1 X20 F600\rM5\rM2\r");
    let lf = temp("lf.nc", b"G21 G90\nG0 X10\nM3 S1000\nG1 X20 F600\nM5\nM2\n");
    let crlf = temp(
        "crlf.nc",
        b"G21 G90\r\nG0 X10\r\nM3 S1000\r\nG1 X20 F600\r\nM5\r\nM2\r\n",
    );
    let (code, out, err) = kerf(&["check", cr.to_str().unwrap()]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.contains(": ok: 6 blocks"), "{out}");
    let reference = dry_run_lines(&lf);
    assert_eq!(dry_run_lines(&cr), reference);
    assert_eq!(dry_run_lines(&crlf), reference);
    // An error on a CR-ended line names its own line.
    let bad = temp("bad-cr.nc", b"G0 X1\rG0 Q\rG0 X2\r");
    let (code, _, err) = kerf(&["check", bad.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("bad-cr.nc:2:"), "{err}");
}

/// `kerf check` into a full device and into a closed pipe: an error on
/// standard error and exit status 2, never a panic (101).
#[test]
fn check_with_standard_output_full_or_closed_fails_cleanly() {
    let program = repo("programs/thesis-nurbs.nc");
    for json in [false, true] {
        let mut args = vec!["check", program.to_str().unwrap()];
        if json {
            args.push("--json");
        }
        let full = std::fs::OpenOptions::new()
            .write(true)
            .open("/dev/full")
            .expect("/dev/full");
        let out = Command::new(env!("CARGO_BIN_EXE_kerf"))
            .args(&args)
            .stdout(full)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "json {json}: {err}");
        assert!(!err.contains("panicked"), "{err}");
        assert!(err.contains("standard output"), "{err}");

        // A pipe whose reader has gone (closed before the child starts, so
        // no other child of this test process can hold it open).
        let mut fds = [0; 2];
        // SAFETY: pipe writes two new descriptors into `fds`.
        assert_eq!(unsafe { libc::pipe(fds.as_mut_ptr()) }, 0);
        // SAFETY: both descriptors are ours, each wrapped or closed once.
        let writer = unsafe {
            libc::close(fds[0]);
            std::os::fd::OwnedFd::from_raw_fd(fds[1])
        };
        let out = Command::new(env!("CARGO_BIN_EXE_kerf"))
            .args(&args)
            .stdout(Stdio::from(writer))
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "json {json}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

/// Every subcommand that prints survives a full standard output and
/// standard error.
#[test]
fn other_subcommands_with_output_full_do_not_panic() {
    let program = repo("programs/thesis-nurbs.nc");
    let p = program.to_str().unwrap();
    let bad = temp("bad.nc", b"G0 Q\n");
    let cases: &[&[&str]] = &[
        &["check", bad.to_str().unwrap()],
        &["run", p, "--backend", "dry-run"],
        &["convert", p, "--to", "grbl"],
        &["run", bad.to_str().unwrap(), "--backend", "dry-run"],
        &["status", "--to", "127.0.0.1:1"],
    ];
    for args in cases {
        let full = || {
            std::fs::OpenOptions::new()
                .write(true)
                .open("/dev/full")
                .unwrap()
        };
        let out = Command::new(env!("CARGO_BIN_EXE_kerf"))
            .args(*args)
            .stdout(full())
            .stderr(full())
            .output()
            .unwrap();
        let code = out.status.code();
        assert!(
            matches!(code, Some(1 | 2)),
            "{args:?}: exit {code:?} (101 is a panic)"
        );
    }
}

#[test]
fn a_config_value_out_of_range_is_refused_with_its_key_and_line() {
    let shipped = std::fs::read_to_string(repo("config/kerf.toml")).unwrap();
    let text = shipped.replacen("lead_s = 0.05", "lead_s = 1e9", 1);
    let line = 1 + text[..text.find("lead_s = 1e9").unwrap()]
        .matches('\n')
        .count();
    let config = temp("big-lead.toml", text.as_bytes());
    let program = repo("programs/thesis-nurbs.nc");
    for backend in ["sim", "dry-run"] {
        let (code, _, err) = kerf(&[
            "run",
            program.to_str().unwrap(),
            "--backend",
            backend,
            "--config",
            config.to_str().unwrap(),
        ]);
        assert_eq!(code, 2, "{err}");
        assert!(
            err.contains(&format!("line {line}: realtime.lead_s = 1000000000")),
            "{err}"
        );
    }
}

/// Issue 15: one error, one rendering: check, run, send, convert and plot
/// print a program's error alike, rustc's way, with the line and a caret.
#[test]
fn every_command_prints_a_program_error_the_same_way() {
    let bad = temp("one-way.nc", b"G21 G90\nG0 \xc3\xa9Q1\n");
    let bad = bad.to_str().unwrap();
    let (_, _, check) = kerf(&["check", bad]);
    let block = check
        .split_once(": FAILED")
        .map_or(check.as_str(), |(b, _)| b)
        .to_string();
    let expected_head = format!("{bad}:2:4: error[E0101]: ");
    assert!(check.starts_with(&expected_head), "{check}");
    assert!(check.contains("\n  |\n2 | G0 éQ1\n  |    ^\n"), "{check}");
    let png = std::env::temp_dir().join(format!("kerf-one-way-{}.png", std::process::id()));
    for args in [
        vec!["run", bad, "--backend", "dry-run"],
        vec!["run", bad],
        vec!["plot", bad, "--output", png.to_str().unwrap()],
        vec!["convert", "--to", "grbl", bad],
        vec!["send", bad, "--to", "127.0.0.1:1"],
        vec!["send", bad, "--port", "/dev/kerf-no-such-port"],
    ] {
        let (code, _, err) = kerf(&args);
        assert_eq!(code, 1, "{args:?}: {err}");
        let caret = "\n  |\n2 | G0 éQ1\n  |    ^\n";
        assert!(
            err.starts_with(&expected_head) && err.contains(caret),
            "{args:?} prints it otherwise:\n{err}\ncheck:\n{block}"
        );
    }
}

/// Issue 15: a negative number after an option is its value, so the
/// option's own check speaks (not clap's `-- -1` tip).
#[test]
fn negative_values_reach_the_options_own_check() {
    let program = repo("programs/fanuc_g062_quarter_r10.nc");
    let program = program.to_str().unwrap();
    let (code, _, err) = kerf(&["run", program, "--backend", "dry-run", "--period", "-1"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--period -1: expected a period from 1e-5 to 0.1 seconds"),
        "{err}"
    );
    assert!(!err.contains("tip"), "{err}");
    let (code, _, err) = kerf(&["convert", "--to", "grbl", program, "--tolerance", "-0.1"]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--tolerance -0.1: expected a positive number"),
        "{err}"
    );
    let (code, out, err) = kerf(&["convert", "--to", "grbl", program, "--start", "-5,5,2"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.contains("G1") || out.contains("G2") || out.contains("G3"),
        "{out}"
    );
}

/// Issue 15: a picture that cannot be written names its path and the
/// system's reason, before anything is sampled; no Debug dump.
#[test]
fn plot_into_a_missing_directory_says_why() {
    let program = repo("programs/fanuc_g062_quarter_r10.nc");
    let (code, _, err) = kerf(&[
        "plot",
        program.to_str().unwrap(),
        "--output",
        "/nonexistent/x.png",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("/nonexistent/x.png") && err.contains("No such file or directory"),
        "{err}"
    );
    assert!(!err.contains("Os {") && !err.contains("IoError"), "{err}");
}

/// Issue 15: grbl's `$X` in a program is no error for the converter (it
/// does nothing to the motion); `$H` is refused with its place.
#[test]
fn convert_takes_dollar_x_and_refuses_dollar_h_with_a_caret() {
    let unlock = temp("unlock.nc", b"G21 G90\n$X\nG1 X1 F100\n");
    let (code, out, err) = kerf(&["convert", "--to", "grbl", unlock.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("G1 X1") && !out.contains('$'), "{out}");
    let home = temp("home.nc", b"G21 G90\n$H\nG1 X1 F100\n");
    let home = home.to_str().unwrap();
    let (code, _, err) = kerf(&["convert", "--to", "grbl", home]);
    assert_eq!(code, 1, "{err}");
    assert!(
        err.starts_with(&format!("{home}:2:1: error[E0205]: \"$H\""))
            && err.contains("2 | $H\n  | ^\n"),
        "{err}"
    );
}
