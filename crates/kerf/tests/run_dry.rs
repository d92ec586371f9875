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

/// Runs `kerf plot` into `name` (in the temporary directory) and checks the
/// file is a picture of some size; its bytes.
fn plot(name: &str, program: &Path, args: &[&str]) -> Vec<u8> {
    let out = temp(name, "");
    let mut all = vec!["plot", program.to_str().unwrap()];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--output", out.to_str().unwrap()]);
    let (code, _, err) = kerf(&all);
    assert_eq!(code, 0, "{err}");
    let bytes = std::fs::read(&out).unwrap();
    assert!(bytes.len() > 10_000, "{name}: {} bytes", bytes.len());
    if name.ends_with(".png") {
        assert_eq!(&bytes[..4], b"\x89PNG", "{name}");
    } else {
        assert!(bytes.starts_with(b"<svg"), "{name}");
    }
    bytes
}

/// The texts of an SVG picture, in drawing order.
fn svg_texts(svg: &[u8]) -> Vec<String> {
    let svg = std::str::from_utf8(svg).unwrap();
    svg.split("<text")
        .skip(1)
        .filter_map(|t| {
            let body = &t[t.find('>')? + 1..t.find("</text>")?];
            Some(
                body.trim()
                    .replace("&lt;", "<")
                    .replace("&gt;", ">")
                    .replace("&amp;", "&"),
            )
        })
        .collect()
}

/// The legend of a planned plot: every cause named with its share of the
/// cycle in percent ("<1" read as 0.5).
fn legend(texts: &[String]) -> Vec<(String, f64)> {
    texts
        .iter()
        .filter_map(|t| {
            let (name, share) = t.strip_suffix(" %")?.rsplit_once(' ')?;
            let share = if share == "<1" {
                0.5
            } else {
                share.parse().ok()?
            };
            Some((name.to_string(), share))
        })
        .collect()
}

#[test]
fn constant_plot_draws_the_thesis_figure_as_png_and_svg() {
    let p = repo("programs/thesis-nurbs.nc");
    let args = [
        "--period",
        "0.002",
        "--interp",
        "speed-controlled",
        "--profile",
        "constant",
    ];
    plot("thesis-constant.png", &p, &args);
    let texts = svg_texts(&plot("thesis-constant.svg", &p, &args));
    assert!(
        texts
            .iter()
            .any(|t| t.contains("max |v - F| = 3.28e-3 mm/s")),
        "the title names the figure: {texts:?}"
    );
    assert!(legend(&texts).is_empty(), "no limits in the thesis' mode");
    let (code, _, err) = kerf(&["plot", p.to_str().unwrap(), "--output", "x.jpg"]);
    assert_eq!(code, 2, "{err}");
}

#[test]
fn planned_plot_of_the_thesis_curve_names_its_limits_and_cycle_time() {
    let p = repo("programs/thesis-nurbs.nc");
    plot("thesis-planned.png", &p, &[]);
    let texts = svg_texts(&plot("thesis-planned.svg", &p, &[]));
    // The cycle time is the dry run's: its last sample's time.
    let (code, csv, err) = kerf(&["run", p.to_str().unwrap(), "--backend", "dry-run"]);
    assert_eq!(code, 0, "{err}");
    let last: f64 = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let title = format!(
        "thesis-nurbs.nc: exact interpolator, Ts = 1 ms, planned profile, F = 200 mm/s; cycle time {last:.3} s"
    );
    assert_eq!(texts.first(), Some(&title));
    let legend = legend(&texts);
    let names: Vec<&str> = legend.iter().map(|(n, _)| n.as_str()).collect();
    // At 200 mm/s the loops (radius 5.6 mm) need 7 100 mm/s² of centripetal
    // acceleration, the axes allow 2 000: the planner slows there, and it
    // brakes for the program's end.
    for name in ["commanded", "acceleration", "end"] {
        assert!(names.contains(&name), "{name} in {names:?}");
    }
    check_legend(&legend);
    assert!(texts.iter().any(|t| t == "commanded feed F (dashed)"));
}

/// Every legend entry is a limit (or the machine at rest), each at most
/// once, in the planner's order, with shares that add up to the whole cycle
/// (each rounded to a percent).
fn check_legend(legend: &[(String, f64)]) {
    let order = [
        "commanded",
        "velocity",
        "chord",
        "acceleration",
        "jerk",
        "corner",
        "end",
        "at rest",
    ];
    let mut at = 0;
    for (name, _) in legend {
        let k = order.iter().position(|o| o == name);
        assert!(
            k.is_some_and(|k| k >= at),
            "{name} out of place in {legend:?}"
        );
        at = k.unwrap() + 1;
    }
    let total: f64 = legend.iter().map(|(_, s)| s).sum();
    assert!(
        (total - 100.0).abs() <= 0.5 * legend.len() as f64,
        "{legend:?}"
    );
}

#[test]
fn planned_plot_legend_names_the_limits_that_occur_and_only_those() {
    // The built-in machine: X and Y allow 200 mm/s and 2 000 mm/s², the chord
    // tolerance is 1 um; this one allows 0.01 um.
    let config = std::fs::read_to_string(repo("config/kerf.toml")).unwrap();
    let line = "chord_tolerance_mm = 0.001\n";
    assert!(config.contains(line));
    let fine = temp(
        "fine-chords.toml",
        &config.replace(line, "chord_tolerance_mm = 0.00001\n"),
    );
    let fine = ["--config", fine.to_str().unwrap()];
    // (program, options, limits present, limits absent)
    type Case<'a> = (&'a str, &'a [&'a str], &'a [&'a str], &'a [&'a str]);
    let cases: [Case; 4] = [
        // 20 mm/s on a line: nothing curves, no axis is near its speed.
        (
            "G90 G21 G94\nG1 X50 F1200\nM30\n",
            &[],
            &["commanded", "end"],
            &["velocity", "chord", "corner", "at rest"],
        ),
        // 500 mm/s asked of the X axis.
        (
            "G90 G21 G94\nG1 X100 F30000\nM30\n",
            &[],
            &["velocity"],
            &["commanded", "chord", "corner", "at rest"],
        ),
        // A circle of 1 mm at 1 ms: 0.01 um of chord error allows 8.9 mm/s,
        // the centripetal acceleration 44.7 mm/s.
        (
            "G90 G21 G94\nG1 X1 F6000\nG2 X1 Y0 I-1 J0\nM30\n",
            &fine,
            &["chord"],
            &["velocity", "at rest"],
        ),
        // Half a second of dwell in a 3.5 s program.
        (
            "G90 G21 G94\nG1 X20 F1200\nG4 P0.5\nG1 X0\nM30\n",
            &[],
            &["commanded", "at rest"],
            &["velocity", "chord"],
        ),
    ];
    for (k, (program, options, present, absent)) in cases.iter().enumerate() {
        let p = temp(&format!("limits-{k}.nc"), program);
        let svg = plot(&format!("limits-{k}.svg"), &p, options);
        let texts = svg_texts(&svg);
        let legend = legend(&texts);
        check_legend(&legend);
        let names: Vec<&str> = legend.iter().map(|(n, _)| n.as_str()).collect();
        if let Some((_, share)) = legend.iter().find(|(n, _)| n == "at rest") {
            let cycle_s: f64 = texts[0]
                .split("cycle time ")
                .nth(1)
                .and_then(|t| t.strip_suffix(" s"))
                .and_then(|t| t.parse().ok())
                .unwrap();
            let dwell = 100.0 * 0.5 / cycle_s;
            assert!(
                (share - dwell).abs() <= 1.0,
                "{share} % at rest, {dwell} % dwell"
            );
        }
        for name in *present {
            assert!(names.contains(name), "{program}: {name} in {names:?}");
        }
        for name in *absent {
            assert!(!names.contains(name), "{program}: no {name} in {names:?}");
        }
    }
}

/// Issue 11: `kerf run --verify` checks every sample with the sample stream's
/// checker and says the worst of what it measured; the constant profile,
/// which keeps no limits by design, is refused with it.
#[test]
fn verify_checks_the_planned_stream_and_reports_its_worst() {
    let program = repo("programs/fanuc_g062_circle_r10.nc");
    let program = program.to_str().unwrap();
    let (code, out, err) = kerf(&[
        "run",
        "--backend",
        "dry-run",
        "--verify",
        "--period",
        "0.05",
        program,
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(!out.is_empty());
    assert!(
        err.contains("verified: velocity, acceleration, jerk at most"),
        "{err}"
    );
    let (code, _, err) = kerf(&[
        "run",
        "--backend",
        "dry-run",
        "--verify",
        "--profile",
        "constant",
        program,
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--verify checks the planned profile"), "{err}");
}
