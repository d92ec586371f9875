//! The smoother's figures for docs/performance.md and docs/planner.md: CAM
//! programs of short G1 moves on the shipped machine (config/kerf.toml, jerk
//! 50 000 mm/s³), planned with and without smoothing, against their peers
//! (the same circle as one G3, the thesis curve as its NURBS, a grbl-style
//! junction-deviation planner), every figure measured on the samples:
//! program time, per-axis velocity, acceleration and jerk by finite
//! differences against the limits, the largest distance of a sample from
//! the programmed polyline, and the end point.
//!
//! cargo run --release -p kerf-interp --example smooth_figures [-- DIR]
//!
//! With DIR, the generated programs are written there too (for `kerf run`
//! and the graders in shared/tools). Programs given after `--extra` are run
//! as well (e.g. LinuxCNC's trajectory-planner tests), against the grbl peer.

mod grbl_peer;

use std::time::Instant;

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, MoveKind, parse_line_into};
use kerf_geom::{Cursor, Path, Point, reference};
use kerf_interp::{AnyInterpolator, PlannedItem, PlannedSampler, metrics};

type P3 = Point<3>;

fn moves(text: &str) -> Vec<Move> {
    let mut interp = Interpreter::new(Default::default());
    let mut block = Block::default();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if parse_line_into((i + 1) as u32, line.as_bytes(), &mut block).is_err() {
            continue;
        }
        let _ = interp.block(&block, &mut out);
    }
    out
}

struct Run {
    points: Vec<P3>,
    smoothed: kerf_plan::SmoothStats,
    wall_s: f64,
}

fn run(config: &Config, program: &[Move]) -> Run {
    let t = Instant::now();
    let mut s = PlannedSampler::<3, _>::new(
        config,
        P3::zeros(),
        AnyInterpolator::new(config.interpolator),
    )
    .expect("config");
    let mut points = Vec::new();
    for m in program {
        s.push(m.clone()).expect("plans");
        while s.planner().pieces_ahead() > config.lookahead_moves {
            if let Some(PlannedItem::Sample(x)) =
                s.next_item().expect("the samples keep every limit")
            {
                points.push(x.position);
            }
        }
    }
    s.flush();
    while let Some(item) = s.next_item().expect("the samples keep every limit") {
        if let PlannedItem::Sample(x) = item {
            points.push(x.position);
        }
    }
    Run {
        points,
        smoothed: s.planner().smoothing_stats(),
        wall_s: t.elapsed().as_secs_f64(),
    }
}

/// The programmed path: the straight moves' points, and arcs and NURBS
/// sampled densely (for the distance of the samples from it).
fn programmed(program: &[Move]) -> Vec<P3> {
    let conv = kerf_interp::MoveConverter::<3>::from_config(&Config::builtin()).expect("config");
    let mut out = vec![P3::zeros()];
    let mut c = Cursor::default();
    for m in program {
        if let Ok(Some(seg)) = conv.convert(m)
            && let kerf_interp::SegmentKind::Motion(mo) = seg.kind
        {
            match &mo.path {
                kerf_geom::Geometry::Line(l) => out.push(l.end()),
                g => {
                    let (u0, u1) = g.domain();
                    let n = (g.length() / 0.005).ceil().max(1.0) as usize;
                    for i in 1..=n {
                        out.push(g.point(u0 + (u1 - u0) * i as f64 / n as f64, &mut c));
                    }
                }
            }
        }
    }
    out
}

fn point_segment(p: &P3, a: &P3, b: &P3) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Largest distance of a sample from the polyline (searching forward from
/// where the previous sample was, as the tool goes along the path).
fn deviation(line: &[P3], samples: &[P3]) -> f64 {
    let mut at = 0usize;
    let mut worst = 0.0f64;
    for p in samples {
        let lo = at.saturating_sub(200);
        let hi = (at + 2000).min(line.len() - 1);
        let (mut best, mut best_k) = (f64::INFINITY, at);
        for k in lo..hi.max(lo + 1) {
            let d = point_segment(p, &line[k], &line[(k + 1).min(line.len() - 1)]);
            if d < best {
                best = d;
                best_k = k;
            }
        }
        at = best_k;
        worst = worst.max(best);
    }
    worst
}

struct Figures {
    time_s: f64,
    /// Largest v, a, j over the axes as a fraction of the axis' limit.
    peaks: [f64; 3],
    deviation_mm: f64,
    end_exact: bool,
}

fn measure(config: &Config, program: &[Move], r: &Run) -> Figures {
    let p = &r.points;
    let mut peaks = [0.0f64; 3];
    for ((peak, _), axis) in metrics::fd_peaks(p, config.period_s)
        .iter()
        .zip(&config.axes)
    {
        let lim = [
            axis.max_velocity_mm_s,
            axis.max_accel_mm_s2,
            axis.max_jerk_mm_s3,
        ];
        for q in 0..3 {
            peaks[q] = peaks[q].max(peak[q] / lim[q]);
        }
    }
    for ((peak, at), axis) in metrics::fd_peaks(p, config.period_s)
        .iter()
        .zip(&config.axes)
    {
        if peak[2] > 1.002 * axis.max_jerk_mm_s3 || peak[1] > 1.002 * axis.max_accel_mm_s2 {
            let k = at[2];
            eprintln!(
                "axis {}: a {} j {} at sample {k} {:?} (a at {})",
                axis.name,
                peak[1],
                peak[2],
                &p[k.saturating_sub(2)..(k + 3).min(p.len())],
                at[1]
            );
        }
    }
    let line = programmed(program);
    Figures {
        time_s: (p.len() - 1) as f64 * config.period_s,
        peaks,
        deviation_mm: deviation(&line, p),
        end_exact: p.last() == line.last(),
    }
}

/// The polyline of a program's straight moves as grbl blocks.
fn grbl_time(config: &Config, program: &[Move]) -> f64 {
    let mut blocks = Vec::new();
    for m in program {
        match &m.kind {
            MoveKind::Line {
                geometry,
                feed_mm_s,
                ..
            } => blocks.push(grbl_peer::Block {
                to: P3::from_column_slice(&geometry.to.0[..3]),
                feed_mm_s: *feed_mm_s,
            }),
            MoveKind::Rapid(l) => blocks.push(grbl_peer::Block {
                to: P3::from_column_slice(&l.to.0[..3]),
                feed_mm_s: f64::INFINITY,
            }),
            _ => {}
        }
    }
    let v = std::array::from_fn(|i| config.axes[i].max_velocity_mm_s);
    let a = std::array::from_fn(|i| config.axes[i].max_accel_mm_s2);
    grbl_peer::time(P3::zeros(), &blocks, v, a, 0.01)
}

/// Debug: the smoother alone over a program's G1 moves (SMOOTH_OUTPUTS=1).
fn inspect(config: &Config, program: &[Move]) {
    use kerf_plan::smooth::{Input, Smoother, Smoothing};
    let mut sm = Smoother::<3>::new(256);
    let mut out = Vec::new();
    let mut at = P3::zeros();
    for (i, m) in program.iter().enumerate() {
        match &m.kind {
            MoveKind::Line {
                geometry,
                feed_mm_s,
                path,
            } => {
                let to = P3::from_column_slice(&geometry.to.0[..3]);
                let q = match path {
                    kerf_gcode::PathControl::Blend { naive_cam_mm, .. } => *naive_cam_mm,
                    _ => None,
                };
                let s = Smoothing::from_config(&config.smoothing, 0.01, q);
                sm.push(
                    &Input {
                        line: m.line,
                        seq: i as u64,
                        from: at,
                        to,
                        feed_mm_s: *feed_mm_s,
                        blend_tolerance_mm: Some(0.01),
                    },
                    &s,
                    &mut out,
                );
                at = to;
            }
            MoveKind::Rapid(l) => {
                sm.finish(&mut out);
                at = P3::from_column_slice(&l.to.0[..3]);
            }
            _ => sm.finish(&mut out),
        }
    }
    sm.finish(&mut out);
    let mut c = Cursor::default();
    let mut prev_t: Option<P3> = None;
    for (k, o) in out.iter().enumerate() {
        let g = &o.geometry;
        let (u0, u1) = g.domain();
        let t0 = g.geometric(u0, &mut c).tangent;
        let t1 = g.geometric(u1, &mut c).tangent;
        let turn = prev_t.map_or(0.0, |p| p.dot(&t0).clamp(-1.0, 1.0).acos().to_degrees());
        let mut kmax = 0.0f64;
        let mut smin = f64::INFINITY;
        for i in 0..=400 {
            let u = u0 + (u1 - u0) * i as f64 / 400.0;
            let gg = g.geometric(u, &mut c);
            kmax = kmax.max(gg.curvature.norm());
            smin = smin.min(gg.speed);
        }
        println!(
            "{k} {:?} len {:.5} turn-in {:.2} deg kmax {:.1} min-speed {:.3e} line {} from {:?}",
            o.kind,
            g.length(),
            turn,
            kmax,
            smin,
            o.lines.marks()[0].line,
            g.start().as_slice()
        );
        prev_t = Some(t1);
    }
    println!("{:?}", sm.stats());
}

fn main() {
    grbl_peer::self_check();
    if let Ok(f) = std::env::var("SMOOTH_TRACE") {
        let text = std::fs::read_to_string(&f).expect("program");
        let config = Config::builtin();
        let mut s = PlannedSampler::<3, _>::new(
            &config,
            P3::zeros(),
            AnyInterpolator::new(config.interpolator),
        )
        .expect("config");
        for m in moves(&text) {
            s.push(m).expect("plans");
        }
        s.flush();
        let mut k = 0;
        let mut last_piece = u64::MAX;
        while let Some(item) = s.next_item().expect("the samples keep every limit") {
            if let PlannedItem::Sample(x) = item {
                if let Some(ps) = s.last_plan() {
                    if ps.piece != last_piece {
                        if let Some(p) = s.planner().piece(ps.piece) {
                            println!(
                                "  piece {} {:?} s0 {:.6} len {:.6} u {:.6}..{:.6} {:?}",
                                ps.piece,
                                p.kind,
                                p.s0_mm,
                                p.length_mm,
                                p.u0,
                                p.u1,
                                match &p.geometry {
                                    kerf_geom::Geometry::Line(_) => "line",
                                    kerf_geom::Geometry::Nurbs(_) => "nurbs",
                                    _ => "arc",
                                }
                            );
                        }
                        last_piece = ps.piece;
                    }
                    println!(
                        "{k} s {:.6} v {:.4} a {:.2} {:?} line {} pos {:?}",
                        ps.motion.s_mm,
                        ps.motion.v_mm_s,
                        ps.motion.a_mm_s2,
                        ps.limit,
                        x.line,
                        x.position.as_slice()
                    );
                }
                k += 1;
            }
        }
        return;
    }
    if let Ok(f) = std::env::var("SMOOTH_OUTPUTS") {
        let text = std::fs::read_to_string(&f).expect("program");
        inspect(&Config::builtin(), &moves(&text));
        return;
    }
    let mut args = std::env::args().skip(1);
    let mut dir = None;
    let mut extra = Vec::new();
    while let Some(a) = args.next() {
        if a == "--extra" {
            extra.extend(args.by_ref());
        } else {
            dir = Some(a);
        }
    }
    let mut config = Config::builtin();
    if let Ok(v) = std::env::var("SMOOTH_MAX_SEG") {
        config.smoothing.max_segment_mm = v.parse().expect("number");
    }
    let mut off = config.clone();
    off.smoothing.tolerance_mm = 0.0;

    let circle = reference::circle_chords(20.0, 0.05);
    let circle_g1 = reference::g1_program(&circle, 3000.0, 4);
    let circle_g3 = "G21 G90 G17 G94 G64\nG0 X20 Y0 Z0\nG3 X20 Y0 I-20 J0 F3000\nM2\n".to_string();
    let thesis_nc = include_str!("../../../../programs/thesis-nurbs.nc").to_string();
    let curve = moves(&thesis_nc)
        .into_iter()
        .find_map(|m| match m.kind {
            MoveKind::Nurbs { geometry, .. } => Some(geometry.curve),
            _ => None,
        })
        .expect("the thesis program has a NURBS");
    let mut c = Cursor::default();
    let chords: Vec<P3> = kerf_geom::chords::chord_params(&curve, 1e-3)
        .iter()
        .map(|&u| curve.point(u, &mut c))
        .collect();
    let thesis_g1 = reference::g1_program(&chords, 12000.0, 6);
    let raster = reference::g1_program(&reference::sine_raster(), 3000.0, 4);

    if let Some(d) = &dir {
        std::fs::create_dir_all(d).expect("output directory");
        for (name, text) in [
            ("circle-r20-g1.nc", &circle_g1),
            ("circle-r20-g3.nc", &circle_g3),
            ("thesis-g1.nc", &thesis_g1),
            ("sine-raster.nc", &raster),
        ] {
            std::fs::write(format!("{d}/{name}"), text).expect("write");
        }
    }

    println!(
        "| program | moves | smoothed into | time, smoothing | time, no smoothing | peer | time / peer | peak v, a, j / limit | distance to polyline | ends exactly | planning wall time |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    let cases: Vec<(String, String, Peer)> = vec![
        (
            "R20 circle, 2513 G1 of 0.05 mm, F3000".into(),
            circle_g1,
            Peer::Program("one G3".into(), circle_g3),
        ),
        (
            "thesis curve, 673 G1 chords (1 um), F12000".into(),
            thesis_g1,
            Peer::Program("the NURBS".into(), thesis_nc.clone()),
        ),
        (
            "sine raster 40 x 40, 16 800 G1 of 0.1 mm, F3000".into(),
            raster,
            Peer::Grbl,
        ),
    ]
    .into_iter()
    .chain(extra.iter().map(|f| {
        let text = std::fs::read_to_string(f).expect("readable program");
        let name = std::path::Path::new(f)
            .file_name()
            .map_or(f.clone(), |n| n.to_string_lossy().into_owned());
        (name, text, Peer::Grbl)
    }))
    .collect();
    for (name, text, peer) in cases {
        let program = moves(&text);
        let lines = program
            .iter()
            .filter(|m| matches!(m.kind, MoveKind::Line { .. }))
            .count();
        let on = run(&config, &program);
        if let Ok(d) = std::env::var("SMOOTH_DUMP") {
            let mut csv = String::from("t,x,y,z\n");
            for (i, q) in on.points.iter().enumerate() {
                csv += &format!(
                    "{},{},{},{}\n",
                    i as f64 * config.period_s,
                    q[0],
                    q[1],
                    q[2]
                );
            }
            let file: String = name
                .chars()
                .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
                .collect();
            std::fs::write(format!("{d}/{file}.csv"), csv).expect("dump");
        }
        let f = measure(&config, &program, &on);
        let no = run(&off, &program);
        let f_off = measure(&off, &program, &no);
        if f_off.peaks.iter().any(|&r| r > 1.002) {
            eprintln!("{name}: without smoothing too, peaks {:?}", f_off.peaks);
        }
        let (peer_name, peer_s) = match &peer {
            Peer::Program(n, t) => {
                let pm = moves(t);
                let r = run(&config, &pm);
                (n.clone(), measure(&config, &pm, &r).time_s)
            }
            Peer::Grbl => ("grbl-style, 0.01 mm".into(), grbl_time(&config, &program)),
        };
        println!(
            "| {name} | {lines} | {} curves ({} pieces, {} fallback lines) | {:.3} s | {:.3} s | {peer_name}: {:.3} s | {:.3} | {:.4}, {:.4}, {:.4} | {:.4} mm | {} | {:.3} s |",
            on.smoothed.curves,
            on.smoothed.pieces,
            on.smoothed.fallback_lines,
            f.time_s,
            f_off.time_s,
            peer_s,
            f.time_s / peer_s,
            f.peaks[0],
            f.peaks[1],
            f.peaks[2],
            f.deviation_mm,
            if f.end_exact { "yes" } else { "NO" },
            on.wall_s,
        );
    }
}

enum Peer {
    Program(String, String),
    Grbl,
}
