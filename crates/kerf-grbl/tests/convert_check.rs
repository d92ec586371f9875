//! The grbl conversion checked independently of its own checks: the emitted
//! G-code text is read back here, every G1/G2/G3 rebuilt as grbl traces it
//! (centre = start + IJK, radius = |IJK|), or run on the fake grbl board
//! (grbl's `mc_arc` in single precision, targets rounded to steps), and its
//! two-sided distance from a dense sampling of the true curve (kerf-geom's
//! evaluation) measured with a spatial grid (`fake_grbl::executed::one_way`).

use std::path::Path as FsPath;

use fake_grbl::executed::one_way;
use fake_grbl::{FakeGrbl, FakeOptions};
use kerf_gcode::MoveKind;
use kerf_geom::{Cursor, Nurbs, Path, Point};
use kerf_grbl::convert::{
    ConvertOptions, GrblArcs, chord_blocks, convert_moves, convert_program, fit_nurbs, interpret,
};
use kerf_grbl::{BoardMessage, LineReader, MachineState, Streamer};

type P3 = [f64; 3];

fn thesis_curve() -> Nurbs<3> {
    kerf_geom::reference::thesis(kerf_geom::reference::THESIS_WEIGHTS)
}

/// Points of the true curve no more than `step` apart.
fn sample_curve(curve: &Nurbs<3>, step: f64) -> Vec<P3> {
    let (u0, u1) = curve.domain();
    let mut c = Cursor::new();
    let n0 = 20_000;
    let mut out = Vec::new();
    for k in 0..n0 {
        let a = u0 + (u1 - u0) * k as f64 / n0 as f64;
        let b = u0 + (u1 - u0) * (k + 1) as f64 / n0 as f64;
        let pa = curve.point(a, &mut c);
        let pb = curve.point(b, &mut c);
        let m = (((pb - pa).norm() / step).ceil() as usize).max(1);
        for i in 0..m {
            let p = curve.point(a + (b - a) * i as f64 / m as f64, &mut c);
            out.push([p[0], p[1], p[2]]);
        }
    }
    let p = curve.point(u1, &mut c);
    out.push([p[0], p[1], p[2]]);
    out
}

/// Reads G0-G3 and G17-G19 back from the text; returns the traced path as
/// points `step` apart, starting at `start`.
fn trace(blocks: &[&str], start: P3, step: f64) -> (Vec<P3>, usize, usize) {
    let mut at = start;
    let mut plane = (0usize, 1usize, 2usize);
    let mut out = vec![start];
    let (mut arcs, mut lines) = (0, 0);
    // The motion mode is modal: a block of axis words alone repeats it.
    let mut motion = None;
    for text in blocks {
        let mut g = None;
        let mut axes = false;
        let mut to = at;
        let mut off = [0.0f64; 3];
        for w in text.split_whitespace() {
            let (l, v) = w.split_at(1);
            let v: f64 = v
                .parse()
                .unwrap_or_else(|_| panic!("number in {w:?} of {text:?}"));
            match l {
                "G" => match v as i64 {
                    17 => plane = (0, 1, 2),
                    18 => plane = (2, 0, 1),
                    19 => plane = (1, 2, 0),
                    n @ 0..=3 => motion = Some(n),
                    n => g = Some(n),
                },
                "X" => (to[0], axes) = (v, true),
                "Y" => (to[1], axes) = (v, true),
                "Z" => (to[2], axes) = (v, true),
                "I" => off[0] = v,
                "J" => off[1] = v,
                "K" => off[2] = v,
                "F" => {}
                other => panic!("unexpected word {other} in {text:?}"),
            }
        }
        if axes && g.is_none() {
            g = motion;
        }
        match g {
            Some(0 | 1) => {
                lines += 1;
                let n = ((dist(at, to) / step).ceil() as usize).max(1);
                for i in 1..=n {
                    out.push(lerp(at, to, i as f64 / n as f64));
                }
            }
            Some(dir @ (2 | 3)) => {
                arcs += 1;
                let (a, b, nrm) = plane;
                let (oa, ob) = (off[a], off[b]);
                let c = [at[a] + oa, at[b] + ob];
                let r = oa.hypot(ob);
                let s = [-oa, -ob];
                let e = [to[a] - c[0], to[b] - c[1]];
                // grbl's mc_arc: the end point must be on the circle within 0.005 mm.
                let end_r = e[0].hypot(e[1]);
                assert!(
                    (end_r - r).abs() <= 0.005,
                    "{text}: end radius {end_r} vs {r}"
                );
                let mut sweep = (s[0] * e[1] - s[1] * e[0]).atan2(s[0] * e[0] + s[1] * e[1]);
                if dir == 2 && sweep >= -5e-7 {
                    sweep -= std::f64::consts::TAU;
                }
                if dir == 3 && sweep <= 5e-7 {
                    sweep += std::f64::consts::TAU;
                }
                let a0 = s[1].atan2(s[0]);
                let n = ((r * sweep.abs() / step).ceil() as usize).max(2);
                for i in 1..n {
                    let t = i as f64 / n as f64;
                    let ang = a0 + sweep * t;
                    let mut p = at;
                    p[a] = c[0] + r * ang.cos();
                    p[b] = c[1] + r * ang.sin();
                    p[nrm] = at[nrm] + (to[nrm] - at[nrm]) * t;
                    out.push(p);
                }
                out.push(to);
            }
            _ => {}
        }
        at = to;
    }
    (out, arcs, lines)
}

fn dist(a: P3, b: P3) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn lerp(a: P3, b: P3, t: f64) -> P3 {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

/// The program's own path as a dense polyline, from where the board
/// started to the first move's end, then every motion move.
fn intended_path(moves: &[kerf_gcode::Move], start: P3) -> Vec<P3> {
    let mut out = vec![start];
    let line_to = |out: &mut Vec<P3>, to: P3| {
        let at = *out.last().unwrap();
        let n = ((dist(at, to) / 0.005).ceil() as usize).max(1);
        for i in 1..=n {
            out.push(lerp(at, to, i as f64 / n as f64));
        }
    };
    for m in moves {
        match &m.kind {
            MoveKind::Rapid(l) | MoveKind::Line { geometry: l, .. } => {
                line_to(&mut out, l.to.xyz())
            }
            MoveKind::Arc { geometry: a, .. } => {
                let (i0, i1, n) = a.plane.axes();
                let from = a.from.xyz();
                let to = a.to.xyz();
                let r = (from[i0] - a.center[i0]).hypot(from[i1] - a.center[i1]);
                let a0 = (from[i1] - a.center[i1]).atan2(from[i0] - a.center[i0]);
                let a1 = (to[i1] - a.center[i1]).atan2(to[i0] - a.center[i0]);
                let tau = std::f64::consts::TAU;
                let mut sweep = a1 - a0;
                if a.clockwise {
                    while sweep >= -1e-12 {
                        sweep -= tau;
                    }
                } else {
                    while sweep <= 1e-12 {
                        sweep += tau;
                    }
                }
                sweep += f64::from(a.extra_turns) * if a.clockwise { -tau } else { tau };
                let k = ((r * sweep.abs() / 0.005).ceil() as usize).max(2);
                for i in 1..=k {
                    let f = i as f64 / k as f64;
                    let mut p = from;
                    p[i0] = a.center[i0] + r * (a0 + sweep * f).cos();
                    p[i1] = a.center[i1] + r * (a0 + sweep * f).sin();
                    p[n] = from[n] + (to[n] - from[n]) * f;
                    out.push(p);
                }
            }
            MoveKind::Nurbs { geometry, .. } => {
                out.extend(sample_curve(&geometry.curve, 0.005));
            }
            _ => {}
        }
    }
    out
}

fn two_sided(a: &[P3], b: &[P3]) -> f64 {
    one_way(a, b).max(one_way(b, a))
}

/// Streams `lines` into a fake grbl board with `settings`, starting at
/// `start` (machine = work coordinates), with character counting, and runs
/// it until it is idle; returns the executed path (every planner block's
/// end, on whole steps).
fn execute(lines: &[String], settings: &[(u16, f64)], start: P3) -> Vec<P3> {
    let mut board = FakeGrbl::new(FakeOptions {
        settings: settings.to_vec(),
        start_mm: start,
        ..FakeOptions::default()
    });
    let mut streamer: Streamer<usize> = Streamer::new(128);
    for (i, l) in lines.iter().enumerate() {
        streamer.push(l, i);
    }
    let mut reader = LineReader::default();
    let mut t = 0.0;
    let mut idle_polls = 0;
    for _ in 0..20_000_000 {
        while let Some(bytes) = streamer.next_to_send().unwrap() {
            let bytes = bytes.to_vec();
            board.receive(&bytes);
            streamer.sent();
        }
        t += 0.002;
        board.poll(t);
        let mut out = Vec::new();
        reader.feed(&board.take_output(), &mut out);
        for line in out {
            let msg = BoardMessage::parse(&line);
            if let BoardMessage::Error(n) = msg {
                panic!("the board refused a line: error:{n}");
            }
            streamer.on_message(&msg).unwrap();
        }
        if streamer.is_done() && board.state() == MachineState::Idle {
            idle_polls += 1;
            if idle_polls > 2 {
                return board.log().path.clone();
            }
        }
    }
    panic!("the fake board did not finish");
}

/// The fitted blocks as G-code text, every axis named.
fn block_text(fit: &kerf_grbl::convert::FittedCurve) -> Vec<String> {
    fit.blocks
        .iter()
        .map(|b| match b {
            kerf_grbl::convert::Block::Line { to } => {
                format!("G1 X{} Y{} Z{}", to[0], to[1], to[2])
            }
            kerf_grbl::convert::Block::Arc { to, offsets, ccw } => {
                let (a, b, _) = fit.plane.axes();
                let l = ["I", "J", "K"];
                format!(
                    "{} X{} Y{} Z{} {}{} {}{}",
                    if *ccw { "G3" } else { "G2" },
                    to[0],
                    to[1],
                    to[2],
                    l[a],
                    offsets[0],
                    l[b],
                    offsets[1]
                )
            }
        })
        .collect()
}

/// The thesis curve fitted for a board with `$12 = arc_tol`, run on the
/// fake board with that `$12`: the executed path's deviation from the curve.
fn executed_deviation(tolerance_mm: f64, model: GrblArcs, arc_tol: f64) -> f64 {
    let curve = thesis_curve();
    let fit = fit_nurbs(&curve, tolerance_mm, 4, &model).unwrap();
    let mut lines = vec!["G21 G90 G94 G17 F6000".to_string()];
    lines.extend(block_text(&fit));
    // 100 000 steps/mm: the rounding to steps (0.01 um) is not what is measured.
    let settings = [
        (12, arc_tol),
        (100, 100_000.0),
        (101, 100_000.0),
        (102, 100_000.0),
        (110, 600_000.0),
        (111, 600_000.0),
    ];
    let path = execute(&lines, &settings, fit.start);
    let truth = sample_curve(&curve, 0.005);
    let mut fine = vec![path[0]];
    for w in path.windows(2) {
        let n = ((dist(w[0], w[1]) / 0.005).ceil() as usize).max(1);
        for i in 1..=n {
            fine.push(lerp(w[0], w[1], i as f64 / n as f64));
        }
    }
    two_sided(&truth, &fine)
}

#[test]
fn grbls_own_arc_chords_are_in_the_budget() {
    // What issue 14 measured on a real grbl: fitted for exact arcs, the
    // thesis curve at 5 um ran 8.2 um from the curve once grbl cut the arcs
    // into $12 = 0.002 chords. The fake board shows it too ...
    let naive = executed_deviation(0.005, GrblArcs::new(0.0), 0.002);
    eprintln!("fitted for exact arcs, executed at $12 = 0.002: {naive} mm");
    assert!(naive > 0.006, "fitted for exact arcs: {naive} mm");
    // ... and the fit that budgets for the chords stays within 5 um, at
    // grbl's default $12 and at a $12 coarser than the tolerance itself.
    for arc_tol in [0.002, 0.01] {
        let dev = executed_deviation(0.005, GrblArcs::new(arc_tol), arc_tol);
        eprintln!("fitted for $12 = {arc_tol}, executed: {dev} mm");
        assert!(
            dev <= 0.005 + 2e-5,
            "$12 = {arc_tol}: executed path {dev} mm from the curve"
        );
    }
}

fn check_curve(curve: &Nurbs<3>, tolerance_mm: f64) -> (usize, usize, f64) {
    // The arcs as written (exact): the text alone.
    let fit = fit_nurbs(curve, tolerance_mm, 4, &GrblArcs::new(0.0)).unwrap();
    // Emit through the program converter's text form to check what is written.
    let text: Vec<String> = fit
        .blocks
        .iter()
        .map(|b| match b {
            kerf_grbl::convert::Block::Line { to } => {
                format!("G1 X{} Y{} Z{}", to[0], to[1], to[2])
            }
            kerf_grbl::convert::Block::Arc { to, offsets, ccw } => {
                let (a, b, _) = fit.plane.axes();
                let l = ["I", "J", "K"];
                format!(
                    "{} X{} Y{} Z{} {}{} {}{}",
                    if *ccw { "G3" } else { "G2" },
                    to[0],
                    to[1],
                    to[2],
                    l[a],
                    offsets[0],
                    l[b],
                    offsets[1]
                )
            }
        })
        .collect();
    let blocks: Vec<&str> = text.iter().map(String::as_str).collect();
    let (path, arcs, lines) = trace(&blocks, fit.start, 0.005);
    let truth = sample_curve(curve, 0.005);
    (arcs, lines, two_sided(&truth, &path))
}

#[test]
fn thesis_curve_at_5_um_stays_within_5_um_and_beats_chords() {
    let curve = thesis_curve();
    let (arcs, lines, dev) = check_curve(&curve, 0.005);
    // Sampling of both paths at 5 um adds at most ~0.01 um of chord error.
    assert!(
        dev <= 0.005 + 1e-5,
        "independently measured deviation {dev} mm"
    );
    assert!(arcs > 0);
    let chords = chord_blocks(&curve, 0.005);
    assert!(
        arcs + lines < chords / 2,
        "{arcs} arcs + {lines} lines vs {chords} chords"
    );
}

#[test]
fn a_full_circle_nurbs_becomes_few_arcs_on_its_radius() {
    let w = std::f64::consts::FRAC_1_SQRT_2;
    let pts = [
        (10.0, 0.0),
        (10.0, 10.0),
        (0.0, 10.0),
        (-10.0, 10.0),
        (-10.0, 0.0),
        (-10.0, -10.0),
        (0.0, -10.0),
        (10.0, -10.0),
        (10.0, 0.0),
    ]
    .map(|(x, y)| Point::<3>::new(x, y, -1.0))
    .to_vec();
    let curve = Nurbs::new(
        2,
        pts,
        vec![1.0, w, 1.0, w, 1.0, w, 1.0, w, 1.0],
        vec![0.0, 0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0, 4.0],
    )
    .unwrap();
    let (arcs, lines, dev) = check_curve(&curve, 0.001);
    assert!(dev <= 0.001 + 1e-5, "{dev}");
    assert_eq!(lines, 0);
    assert!(arcs <= 8, "an exact circle needs few arcs, got {arcs}");
}

#[test]
fn a_curve_out_of_every_plane_becomes_checked_chords() {
    let pts = [
        (0.0, 0.0, 0.0),
        (10.0, 0.0, 5.0),
        (10.0, 10.0, -5.0),
        (0.0, 10.0, 2.0),
    ]
    .map(|(x, y, z)| Point::<3>::new(x, y, z))
    .to_vec();
    let curve = Nurbs::new(
        3,
        pts,
        vec![1.0; 4],
        vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0],
    )
    .unwrap();
    let (arcs, lines, dev) = check_curve(&curve, 0.005);
    assert_eq!(arcs, 0);
    assert!(lines > 10);
    assert!(dev <= 0.005 + 1e-5, "{dev}");
}

#[test]
fn shared_programs_convert_within_the_tolerance() {
    // The programs shipped in programs/ (KERF_PROGRAMS may point elsewhere).
    let root = std::env::var_os("KERF_PROGRAMS")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| FsPath::new(env!("CARGO_MANIFEST_DIR")).join("../../programs"));
    // Programs in the folder and its subfolders (programs/linuxcnc-gpl-2.0/).
    let mut files = Vec::new();
    let mut dirs = vec![root.clone()];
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
    // curva_delfino is left out: kerf-gcode computes its length with
    // kerf-geom's quadrature, which does not finish on that curve (reported).
    files.retain(|f| !f.to_string_lossy().contains("delfino"));
    files.sort();
    assert!(
        files.len() >= 8,
        "expected the shared NURBS programs in programs/, found {}",
        files.len()
    );
    let options = ConvertOptions::default();
    let mut curves = 0;
    for file in &files {
        let text = std::fs::read_to_string(file).unwrap();
        let name = file.display().to_string();
        let moves = interpret(&text, &name, kerf_gcode::Config::default()).unwrap();
        let converted = convert_moves(&moves, &name, &options).unwrap();
        assert_eq!(
            converted,
            convert_program(&text, &name, kerf_gcode::Config::default(), &options).unwrap()
        );
        for line in &converted.lines {
            assert!(
                line.text.len() < 80,
                "{name}: grbl takes 79 characters: {:?}",
                line.text
            );
        }
        // The whole program on a fake board with grbl's default $12 and a
        // fine step (1 um), from a start away from the origin: the program's
        // first motion names every axis, so where the board stood does not
        // matter.
        let lines: Vec<String> = converted.lines.iter().map(|l| l.text.clone()).collect();
        let settings = [(12, 0.002), (100, 1000.0), (101, 1000.0), (102, 1000.0)];
        let path = execute(&lines, &settings, [7.0, -3.0, 2.0]);
        let step = 0.001;
        let end = moves
            .iter()
            .rev()
            .find_map(|m| match &m.kind {
                MoveKind::Rapid(l) | MoveKind::Line { geometry: l, .. } => Some(l.to.xyz()),
                MoveKind::Arc { geometry, .. } => Some(geometry.to.xyz()),
                MoveKind::Nurbs { geometry, .. } => Some(geometry.to.xyz()),
                _ => None,
            })
            .unwrap();
        let last = *path.last().unwrap();
        for i in 0..3 {
            assert!(
                (last[i] - end[i]).abs() <= step / 2.0 + 1e-9,
                "{name}: ends at {last:?}, the program at {end:?}"
            );
        }
        let mut fine = vec![path[0]];
        for w in path.windows(2) {
            let n = ((dist(w[0], w[1]) / 0.005).ceil() as usize).max(1);
            for i in 1..=n {
                fine.push(lerp(w[0], w[1], i as f64 / n as f64));
            }
        }
        for m in &moves {
            let MoveKind::Nurbs { geometry, .. } = &m.kind else {
                continue;
            };
            curves += 1;
            // Every point of the curve near the executed path (one step for
            // grbl's rounding to steps) ...
            let truth = sample_curve(&geometry.curve, 0.005);
            let dev = one_way(&truth, &fine);
            assert!(
                dev <= options.tolerance_mm + step + 1e-5,
                "{name}:{}: the curve is {dev} mm from the executed path",
                m.line
            );
        }
        // ... and every executed point near the program's path.
        let intended = intended_path(&moves, [7.0, -3.0, 2.0]);
        let back = one_way(&fine, &intended);
        assert!(
            back <= options.tolerance_mm + step + 1e-5,
            "{name}: the executed path is {back} mm from the program's path"
        );
    }
    assert!(curves >= 8, "{curves} curves checked");
}
