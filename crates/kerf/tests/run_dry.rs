//! `kerf run --backend dry-run` end to end: the thesis program through the
//! G-code front end, the sampler and the CSV writer, graded by the
//! independent grader of kerf-interp's tests (the reference table); and the
//! command line's promises (no samples from a bad program, JSON lines, extra
//! axes, shortest round-trip numbers).

#[path = "../../kerf-interp/tests/grader/mod.rs"]
mod grader;

use std::path::{Path, PathBuf};
use std::process::Command;

use grader::{Curve, REFERENCE, check_row, grade};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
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

fn temp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kerf-dry-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// Parses `t,x,y,z` CSV (header checked).
fn samples(csv: &str) -> Vec<(f64, [f64; 3])> {
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("t,x,y,z"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            assert_eq!(v.len(), 4, "{l}");
            (v[0], [v[1], v[2], v[3]])
        })
        .collect()
}

fn run_thesis(
    program: &str,
    interp: &str,
    period: f64,
    feed_mm_min: Option<f64>,
) -> Vec<(f64, [f64; 3])> {
    let path = match feed_mm_min {
        None => repo(program),
        Some(f) => {
            let text = std::fs::read_to_string(repo(program))
                .unwrap()
                .replace("F12000.", &format!("F{f}"));
            temp(&format!("{interp}-{period}-{f}.nc"), &text)
        }
    };
    let period = period.to_string();
    let (code, out, err) = kerf(&[
        "run",
        path.to_str().unwrap(),
        "--backend",
        "dry-run",
        "--period",
        &period,
        "--interp",
        interp,
        "--profile",
        "constant",
    ]);
    assert_eq!(code, 0, "{err}");
    samples(&out)
}

#[test]
fn thesis_program_reproduces_the_reference_table() {
    let names = ["first-order", "second-order", "speed-controlled", "exact"];
    for (period_s, feed, uniform, reference) in REFERENCE {
        let program = if uniform {
            "programs/thesis-nurbs-uniform.nc"
        } else {
            "programs/thesis-nurbs.nc"
        };
        let curve = Curve::thesis(if uniform {
            [1.0; 7]
        } else {
            [1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0]
        });
        let feed_mm_min = if feed == 200.0 {
            None
        } else {
            Some(feed * 60.0)
        };
        for (which, interp) in names.iter().enumerate() {
            let s = run_thesis(program, interp, period_s, feed_mm_min);
            if period_s == 0.002 && feed == 200.0 && !uniform {
                assert_eq!(s.len(), 3162, "{interp}");
            }
            let report = grade(&s, &curve, feed);
            check_row(&report, period_s, feed, which, reference[which]);
            assert!((report.total_time - (s.len() - 1) as f64 * period_s).abs() < 1e-12);
        }
    }
}

#[test]
fn a_program_that_fails_validation_prints_no_sample() {
    // The error is on the last line: nothing may have been printed before it.
    let p = temp(
        "bad.nc",
        "G90 G21 G94\nG01 X10 F600\nG01 X20 Y5 F600\nG02 X30 Y5 R-\nM30\n",
    );
    let (code, out, err) = kerf(&["run", p.to_str().unwrap(), "--backend", "dry-run"]);
    assert_eq!(code, 1, "{err}");
    assert_eq!(out, "", "no header, no samples");
    assert!(err.contains("bad.nc:4:"), "{err}");
    let open = temp("open.nc", "G06.2 P3 K0 X0 Y0 R1 F600\nK0 X1 Y1 R1\n");
    let (code, out, err) = kerf(&["run", open.to_str().unwrap(), "--backend", "dry-run"]);
    assert_eq!((code, out.as_str()), (1, ""), "{err}");
}

#[test]
fn jsonl_carries_the_same_numbers_as_csv() {
    let p = repo("programs/thesis-nurbs.nc");
    let p = p.to_str().unwrap();
    let (_, csv, _) = kerf(&[
        "run",
        p,
        "--backend",
        "dry-run",
        "--period",
        "0.002",
        "--interp",
        "speed-controlled",
    ]);
    let out = temp("out.jsonl", "");
    let (code, stdout, err) = kerf(&[
        "run",
        p,
        "--backend",
        "dry-run",
        "--period",
        "0.002",
        "--interp",
        "speed-controlled",
        "--format",
        "jsonl",
        "--output",
        out.to_str().unwrap(),
    ]);
    assert_eq!((code, stdout.as_str()), (0, ""), "{err}");
    let jsonl = std::fs::read_to_string(&out).unwrap();
    let rows: Vec<&str> = csv.lines().skip(1).collect();
    let objects: Vec<&str> = jsonl.lines().collect();
    assert_eq!(rows.len(), objects.len());
    for (row, object) in rows.iter().zip(&objects).step_by(97) {
        let v: Vec<&str> = row.split(',').collect();
        assert_eq!(
            *object,
            format!(
                "{{\"t\":{},\"x\":{},\"y\":{},\"z\":{}}}",
                v[0], v[1], v[2], v[3]
            )
        );
    }
    assert!(
        err.contains("0 steps with a negative discriminant"),
        "{err}"
    );
}

#[test]
fn numbers_are_shortest_round_trip() {
    let p = repo("programs/thesis-nurbs.nc");
    let (_, csv, _) = kerf(&[
        "run",
        p.to_str().unwrap(),
        "--backend",
        "dry-run",
        "--period",
        "0.002",
    ]);
    for line in csv.lines().skip(1).take(500) {
        for field in line.split(',') {
            let v: f64 = field.parse().unwrap();
            // ryu's text is the shortest that parses back to the same double.
            assert_eq!(ryu::Buffer::new().format(v), field);
            if field.len() > 3 {
                let shorter = &field[..field.len() - 1];
                assert!(
                    shorter
                        .parse::<f64>()
                        .map_or(true, |s| s != v || shorter.ends_with('.')),
                    "{field}"
                );
            }
        }
    }
}

#[test]
fn further_configured_axes_join_the_header() {
    let config = std::fs::read_to_string(repo("config/kerf.toml")).unwrap();
    let extra = "\n[[axis]]\nname = \"a\"\ntravel_mm = [-360.0, 360.0]\nmax_velocity_mm_s = 90.0\nmax_accel_mm_s2 = 900.0\nmax_jerk_mm_s3 = 9000.0\nsteps_per_mm = 100.0\n";
    // The axis tables must stay together: put A after the last [[axis]].
    let at = config.find("[realtime]").unwrap();
    let text = format!("{}{extra}\n{}", &config[..at], &config[at..]);
    let cfg = temp("four-axes.toml", &text);
    let prog = temp("rotary.nc", "G90 G21 G94\nG01 X10 A90 F600\nM30\n");
    let (code, out, err) = kerf(&[
        "run",
        prog.to_str().unwrap(),
        "--backend",
        "dry-run",
        "--config",
        cfg.to_str().unwrap(),
        "--period",
        "0.1",
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines[0], "t,x,y,z,a");
    assert_eq!(lines[1], "0.0,0.0,0.0,0.0,0.0");
    let t = (lines.len() - 2) as f64 * 0.1;
    assert_eq!(
        *lines.last().unwrap(),
        format!("{},10.0,0.0,0.0,90.0", ryu::Buffer::new().format(t))
    );
}

#[test]
fn bad_options_are_usage_errors() {
    let p = repo("programs/thesis-nurbs.nc");
    let p = p.to_str().unwrap();
    let (code, out, err) = kerf(&["run", p, "--period", "0"]);
    assert_eq!((code, out.as_str()), (2, ""), "{err}");
    assert!(err.contains("--period"), "{err}");
    let (code, _, err) = kerf(&["run", p, "--interp", "fourth-order"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown interpolator"), "{err}");
    let (code, _, _) = kerf(&["run", p, "--profile", "planned-someday"]);
    assert_eq!(code, 2);
    let (code, _, err) = kerf(&["run", "no-such-file.nc"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn plot_draws_png_and_svg() {
    let p = repo("programs/thesis-nurbs.nc");
    for ext in ["png", "svg"] {
        let out = temp(&format!("thesis.{ext}"), "");
        let (code, _, err) = kerf(&[
            "plot",
            p.to_str().unwrap(),
            "--period",
            "0.002",
            "--interp",
            "speed-controlled",
            "--profile",
            "constant",
            "--output",
            out.to_str().unwrap(),
        ]);
        assert_eq!(code, 0, "{err}");
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.len() > 10_000, "{ext}: {} bytes", bytes.len());
        if ext == "png" {
            assert_eq!(&bytes[..4], b"\x89PNG");
        } else {
            let text = String::from_utf8(bytes).unwrap();
            assert!(
                text.contains("<svg") && text.contains("max |v - F| = 3.28e-3 mm/s"),
                "the title names the figure"
            );
        }
    }
    let (code, _, err) = kerf(&["plot", p.to_str().unwrap(), "--output", "x.jpg"]);
    assert_eq!(code, 2, "{err}");
}
