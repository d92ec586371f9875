//! NURBS definitions over several blocks: Fanuc G06.2, LinuxCNC G6.2 and
//! G5.2/G5.3 (see docs/gcode.md, "NURBS dialects").

use kerf_geom::nurbs::MAX_DEGREE;
use kerf_geom::{Nurbs, NurbsError, Path as _, Point};

use super::codes::*;
use super::machine::MachineState;
use super::{Config, Exec, FeedMode, Interpreter, MM_PER_INCH, ModalState, Motion, whole};
use crate::block::Block;
use crate::canonical::{Move, MoveKind, NurbsDialect, NurbsMove, PathControl, Position};
use crate::error::{Error, ErrorKind, Warning, WarningKind};

/// A NURBS being defined, block by block.
#[derive(Debug, Clone)]
pub(crate) struct NurbsBuild {
    dialect: NurbsDialect,
    pub(super) start_line: u32,
    pub(super) start_column: u32,
    /// Order (degree + 1): G06.2 P, G5.2 L.
    order: usize,
    points: Vec<Point<3>>,
    weights: Vec<f64>,
    knots: Vec<f64>,
    /// (line, column) of each point's block and each knot's K (G6.2).
    point_sites: Vec<(u32, u32)>,
    knot_sites: Vec<(u32, u32)>,
    knot_only_blocks: usize,
    /// G93: the F of the first block (1/minutes).
    feed_inverse_time: Option<f64>,
    feed_mm_s: f64,
    from: Position,
    path: PathControl,
}

impl Exec<'_> {
    /// The first block of a G06.2/G6.2 or G5.2 curve.
    pub(super) fn nurbs_start(&mut self, col: u32) -> Result<(), Error> {
        let (codes, unit, line) = (self.codes, self.unit, self.line);
        let m: &MachineState = &self.m;
        let config = self.config;
        let s = &mut self.s;
        let at = |col: u32, kind: ErrorKind| Error::new(line, col, kind);
        let g52 = s.motion == Motion::NurbsG52;
        let dialect = if g52 {
            NurbsDialect::LinuxCncG52
        } else if codes.has('Q') {
            NurbsDialect::LinuxCncG62
        } else {
            NurbsDialect::FanucG062
        };
        check_nurbs_axes(s, codes, dialect, line)?;
        // In G93 the block's F gives the curve's time; its length is known once
        // the curve is complete.
        let feed_inverse_time = if s.feed_mode == FeedMode::InverseTime {
            let (f, fcol) = codes
                .get('F')
                .ok_or_else(|| at(col, ErrorKind::InverseTimeNoF))?;
            if f == 0.0 {
                return Err(at(fcol, ErrorKind::ZeroFeedRate { motion: "a NURBS" }));
            }
            s.feed = None;
            Some(f)
        } else {
            match s.feed {
                None => return Err(at(col, ErrorKind::NoFeedRate { motion: "a NURBS" })),
                Some(0.0) => {
                    return Err(at(col, ErrorKind::ZeroFeedRate { motion: "a NURBS" }));
                }
                Some(_) => None,
            }
        };
        let feed_mm_s = s.feed.map_or(0.0, |f| f * unit / 60.0);
        let current = Point::<3>::new(s.position.0[0], s.position.0[1], s.position.0[2]);
        let mut b = NurbsBuild {
            dialect,
            start_line: line,
            start_column: col,
            order: 3,
            points: Vec::new(),
            weights: Vec::new(),
            knots: Vec::new(),
            point_sites: Vec::new(),
            knot_sites: Vec::new(),
            knot_only_blocks: 0,
            feed_inverse_time,
            feed_mm_s,
            from: s.position,
            path: s.path,
        };
        if g52 {
            // LinuxCNC: the current position is the first control point; P on
            // a first block without coordinates is its weight.
            let has_point = g52_has_point(s, codes);
            let w0 = match codes.get('P') {
                Some((p, _)) if !has_point => p,
                _ => 1.0,
            };
            if w0 <= 0.0 {
                let pcol = codes.get('P').map_or(col, |(_, c)| c);
                return Err(at(
                    pcol,
                    ErrorKind::NurbsWeightNotPositive {
                        letter: 'P',
                        value: w0,
                    },
                ));
            }
            b.points.push(current);
            b.weights.push(w0);
            b.point_sites.push((line, col));
            g52_order(self.warnings, &mut b, codes, line)?;
            if has_point {
                let w = match codes.get('P') {
                    Some((p, pcol)) if p <= 0.0 => {
                        return Err(at(
                            pcol,
                            ErrorKind::NurbsWeightNotPositive {
                                letter: 'P',
                                value: p,
                            },
                        ));
                    }
                    Some((p, _)) => p,
                    None => 1.0,
                };
                let p = nurbs_point(s, m, codes, unit, &b, current);
                b.points.push(p);
                b.weights.push(w);
                b.point_sites
                    .push((line, codes.first_axis_column().unwrap_or(col)));
            }
        } else {
            b.order = match codes.get('P') {
                Some((p, pcol)) => match whole(p) {
                    Some(r) if (2..=MAX_DEGREE as u32 + 1).contains(&r) => r as usize,
                    _ => {
                        return Err(at(
                            pcol,
                            ErrorKind::NurbsBadOrder {
                                letter: 'P',
                                what: "rank, degree + 1",
                                min: 2,
                                max: MAX_DEGREE + 1,
                                value: p,
                            },
                        ));
                    }
                },
                None => 4,
            };
            if let Some((q, qcol)) = codes.get('Q') {
                if !matches!(whole(q), Some(1..=3)) {
                    return Err(at(qcol, ErrorKind::NurbsBadQ { value: q }));
                }
                self.warnings.push(Warning {
                    line,
                    column: qcol,
                    kind: WarningKind::G62QIgnored { value: q },
                });
            }
            let (k, kcol) = codes
                .get('K')
                .ok_or_else(|| at(col, ErrorKind::NurbsMissingKnot))?;
            let w = g62_weight(codes, line)?;
            let p = if codes.has_axis() {
                nurbs_point(s, m, codes, unit, &b, current)
            } else {
                current
            };
            let distance = (p - current).norm();
            if distance > config.nurbs_start_tolerance_mm {
                let pcol = codes.first_axis_column().unwrap_or(col);
                return Err(at(
                    pcol,
                    ErrorKind::NurbsStartNotCurrent {
                        point: xyz_text(&p),
                        current: xyz_text(&current),
                    },
                ));
            }
            b.points.push(current);
            b.weights.push(w);
            b.knots.push(k);
            b.point_sites
                .push((line, codes.first_axis_column().unwrap_or(col)));
            b.knot_sites.push((line, kcol));
        }
        self.nurbs = Some(Box::new(b));
        Ok(())
    }
}

impl Interpreter {
    /// A block while a NURBS definition is open. All or nothing: a block in
    /// error leaves the definition as it was. The definition is taken out and
    /// put back (a copy per block made a curve of n points cost n²: 101 s to
    /// check 100 000 points).
    #[inline(never)]
    pub(super) fn nurbs_continue(
        &mut self,
        block: &Block,
        codes: &Codes,
        out: &mut Vec<Move>,
    ) -> Result<(), Error> {
        let Some(mut b) = self.nurbs.take() else {
            return Ok(());
        };
        let before = (
            b.order,
            b.points.len(),
            b.weights.len(),
            b.knots.len(),
            b.point_sites.len(),
            b.knot_sites.len(),
            b.knot_only_blocks,
        );
        match self.nurbs_block(&mut b, block, codes) {
            Ok(false) => {
                self.nurbs = Some(b);
                Ok(())
            }
            Ok(true) => {
                let first_col = block.words.first().map_or(1, |w| w.column);
                self.nurbs_complete(b, block.line, first_col, out)
            }
            Err(e) => {
                b.order = before.0;
                b.points.truncate(before.1);
                b.weights.truncate(before.2);
                b.knots.truncate(before.3);
                b.point_sites.truncate(before.4);
                b.knot_sites.truncate(before.5);
                b.knot_only_blocks = before.6;
                self.nurbs = Some(b);
                Err(e)
            }
        }
    }

    /// One block of an open definition into `b`: true when it completes the
    /// curve. On an error `b` may be part-changed (the caller restores it).
    fn nurbs_block(
        &mut self,
        b: &mut NurbsBuild,
        block: &Block,
        codes: &Codes,
    ) -> Result<bool, Error> {
        let line = block.line;
        let at = |col: u32, kind: ErrorKind| Error::new(line, col, kind);
        let first_col = block.words.first().map_or(1, |w| w.column);
        let s = self.state;
        let g52 = b.dialect == NurbsDialect::LinuxCncG52;
        let own_code = if g52 { G_5_2 } else { G_6_2 };
        let allowed = if g52 {
            "G5.2, G5.3 and X Y Z P L"
        } else {
            "G6.2 and X Y Z K R"
        };
        if let Some((code, col)) = codes.g[group::MOTION] {
            let ends = g52 && code == G_5_3;
            if code != own_code && !ends {
                return Err(at(
                    col,
                    ErrorKind::NurbsInterrupted {
                        motion: code.to_string(),
                        start_line: b.start_line,
                        missing: b.missing_text(),
                    },
                ));
            }
        }
        for (group, g) in codes.g.iter().enumerate() {
            if let Some((code, col)) = *g
                && group != group::MOTION
            {
                return Err(at(
                    col,
                    ErrorKind::NurbsWordNotAllowed {
                        what: code.to_string(),
                        allowed,
                    },
                ));
            }
        }
        if let Some(m) = codes.m.iter().flatten().next() {
            return Err(at(
                m.1,
                ErrorKind::NurbsWordNotAllowed {
                    what: m.0.to_string(),
                    allowed,
                },
            ));
        }
        let permitted: &[char] = if g52 {
            &['X', 'Y', 'Z', 'A', 'B', 'C', 'P', 'L']
        } else {
            &['X', 'Y', 'Z', 'A', 'B', 'C', 'K', 'R']
        };
        for w in &block.words {
            if matches!(w.letter, 'G' | 'M') || permitted.contains(&w.letter) {
                continue;
            }
            let what = match w.letter {
                'P' => "P (the rank) after the first block".to_string(),
                'Q' => "Q after the first block".to_string(),
                'F' => "F after the first block".to_string(),
                l => format!("'{l}'"),
            };
            return Err(at(
                w.column,
                ErrorKind::NurbsWordNotAllowed { what, allowed },
            ));
        }
        let unit = if s.inches { MM_PER_INCH } else { 1.0 };
        check_nurbs_axes(&s, codes, b.dialect, line)?;
        let start = Point::<3>::new(b.from.0[0], b.from.0[1], b.from.0[2]);
        if g52 {
            if codes.g(group::MOTION) == Some(G_5_3) {
                if let Some(w) = block.words.iter().find(|w| w.letter != 'G') {
                    return Err(at(
                        w.column,
                        ErrorKind::NurbsWordNotAllowed {
                            what: format!("'{}' with G5.3", w.letter),
                            allowed: "G5.3 alone",
                        },
                    ));
                }
                return Ok(true);
            }
            let has_point = g52_has_point(&s, codes);
            g52_order(&mut self.warnings, b, codes, line)?;
            if has_point {
                let w = match codes.get('P') {
                    None => return Err(at(first_col, ErrorKind::NurbsMissingWeight)),
                    Some((p, pcol)) if p <= 0.0 => {
                        return Err(at(
                            pcol,
                            ErrorKind::NurbsWeightNotPositive {
                                letter: 'P',
                                value: p,
                            },
                        ));
                    }
                    Some((p, _)) => p,
                };
                push_point_checked(&self.config, b, line, first_col)?;
                let p = nurbs_point(&s, &self.machine, codes, unit, b, start);
                b.points.push(p);
                b.weights.push(w);
                b.point_sites
                    .push((line, codes.first_axis_column().unwrap_or(first_col)));
            } else if let Some((_, pcol)) = codes.get('P') {
                let (first, second, _) = s.plane.axes();
                return Err(at(
                    pcol,
                    ErrorKind::NurbsWeightWithoutPoint {
                        first: AXES[first],
                        second: AXES[second],
                    },
                ));
            }
            return Ok(false);
        }
        // G06.2 / G6.2
        if codes.has_axis() {
            if b.knot_only_blocks > 0 {
                let col = codes.first_axis_column().unwrap_or(first_col);
                return Err(at(col, ErrorKind::NurbsPointAfterKnots { rank: b.order }));
            }
            let (k, kcol) = codes
                .get('K')
                .ok_or_else(|| at(first_col, ErrorKind::NurbsMissingKnot))?;
            let w = g62_weight(codes, line)?;
            push_point_checked(&self.config, b, line, first_col)?;
            let base = if b.dialect == NurbsDialect::LinuxCncG62 {
                start
            } else {
                *b.points.last().unwrap_or(&start)
            };
            let p = nurbs_point(&s, &self.machine, codes, unit, b, base);
            b.points.push(p);
            b.weights.push(w);
            b.knots.push(k);
            b.point_sites
                .push((line, codes.first_axis_column().unwrap_or(first_col)));
            b.knot_sites.push((line, kcol));
            return Ok(false);
        }
        let Some((k, kcol)) = codes.get('K') else {
            if codes.g(group::MOTION).is_some() && block.words.len() == 1 {
                // A bare G6.2 inside the definition: nothing to add.
                return Ok(false);
            }
            return Err(at(first_col, ErrorKind::NurbsMissingKnot));
        };
        if let Some((_, rcol)) = codes.get('R') {
            return Err(at(
                rcol,
                ErrorKind::NurbsWordNotAllowed {
                    what: "R (a weight) on a knot-only block".into(),
                    allowed: "K",
                },
            ));
        }
        b.knots.push(k);
        b.knot_sites.push((line, kcol));
        b.knot_only_blocks += 1;
        Ok(b.knot_only_blocks == b.order)
    }

    /// Builds and emits the curve; the definition closes whether or not it is valid.
    fn nurbs_complete(
        &mut self,
        b: NurbsBuild,
        line: u32,
        col: u32,
        out: &mut Vec<Move>,
    ) -> Result<(), Error> {
        self.nurbs = None;
        self.state.motion = Motion::None;
        let degree = b.order - 1;
        let knots = if b.dialect == NurbsDialect::LinuxCncG52 {
            linuxcnc_g52_knots(b.points.len(), b.order)
        } else {
            b.knots.clone()
        };
        let curve =
            Nurbs::<3>::new(degree, b.points.clone(), b.weights.clone(), knots).map_err(|e| {
                let site = match &e {
                    NurbsError::KnotsDecreasing { index, .. }
                    | NurbsError::NotClampedStart { index, .. }
                    | NurbsError::NotClampedEnd { index, .. }
                    | NurbsError::KnotMultiplicity { index, .. } => {
                        b.knot_sites.get(*index).copied()
                    }
                    NurbsError::NonFinite {
                        what: "knot",
                        index,
                    } => b.knot_sites.get(*index).copied(),
                    NurbsError::WeightNotPositive { index, .. }
                    | NurbsError::WeightRatio { index, .. }
                    | NurbsError::NonFinite { index, .. } => b.point_sites.get(*index).copied(),
                    _ => None,
                };
                let (l, c) = site.unwrap_or((line, col));
                Error::new(l, c, ErrorKind::Nurbs(e))
            })?;
        let mut to = b.from;
        if let Some(last) = b.points.last() {
            to.0[0] = last[0];
            to.0[1] = last[1];
            to.0[2] = last[2];
        }
        let feed_mm_s = match b.feed_inverse_time {
            Some(f) => curve.length() * f / 60.0,
            None => b.feed_mm_s,
        };
        out.push(Move {
            line: b.start_line,
            kind: MoveKind::Nurbs {
                geometry: Box::new(NurbsMove {
                    from: b.from,
                    to,
                    curve,
                    dialect: b.dialect,
                }),
                feed_mm_s,
                path: b.path,
            },
        });
        self.state.position = to;
        Ok(())
    }
}

/// The control point a block's axis words give, from `base` (the previous
/// point, or the curve's start for LinuxCNC) in incremental mode.
fn nurbs_point(
    s: &ModalState,
    m: &MachineState,
    codes: &Codes,
    unit: f64,
    b: &NurbsBuild,
    base: Point<3>,
) -> Point<3> {
    let previous = b.points.last().copied().unwrap_or(base);
    let mut p = previous;
    for axis in 0..3 {
        if let Some((v, _)) = codes.get(AXES[axis]) {
            p[axis] = if s.absolute {
                v * unit + m.offset(axis)
            } else {
                base[axis] + v * unit
            };
        }
    }
    p
}

/// Dialect rules on the axis words of a NURBS block: no rotary axes; the
/// LinuxCNC dialects are planar (both plane axes or neither, no normal axis).
fn check_nurbs_axes(
    s: &ModalState,
    codes: &Codes,
    dialect: NurbsDialect,
    line: u32,
) -> Result<(), Error> {
    let name = match dialect {
        NurbsDialect::FanucG062 => "G06.2",
        NurbsDialect::LinuxCncG62 => "LinuxCNC G6.2",
        NurbsDialect::LinuxCncG52 => "G5.2",
    };
    for letter in ['A', 'B', 'C'] {
        if let Some((_, col)) = codes.get(letter) {
            return Err(Error::new(
                line,
                col,
                ErrorKind::NurbsAxisNotAllowed {
                    letter,
                    dialect: name,
                    reason: "kerf's NURBS curves are over X Y Z",
                },
            ));
        }
    }
    if dialect == NurbsDialect::FanucG062 {
        return Ok(());
    }
    let (a, b, n) = s.plane.axes();
    if let Some((_, col)) = codes.get(AXES[n]) {
        return Err(Error::new(
            line,
            col,
            ErrorKind::NurbsAxisNotAllowed {
                letter: AXES[n],
                dialect: name,
                reason: "LinuxCNC curves lie in the selected plane (G17 XY, G18 ZX, G19 YZ)",
            },
        ));
    }
    match (codes.get(AXES[a]), codes.get(AXES[b])) {
        (Some((_, col)), None) => Err(Error::new(
            line,
            col,
            ErrorKind::NurbsPlaneAxes {
                first: AXES[a],
                second: AXES[b],
                given: AXES[a],
            },
        )),
        (None, Some((_, col))) => Err(Error::new(
            line,
            col,
            ErrorKind::NurbsPlaneAxes {
                first: AXES[a],
                second: AXES[b],
                given: AXES[b],
            },
        )),
        _ => Ok(()),
    }
}

fn g52_has_point(s: &ModalState, codes: &Codes) -> bool {
    codes.has(AXES[s.plane.axes().0])
}

/// LinuxCNC's order rule: 3, unless some block of the curve has L above 3.
fn g52_order(
    warnings: &mut Vec<Warning>,
    b: &mut NurbsBuild,
    codes: &Codes,
    line: u32,
) -> Result<(), Error> {
    if let Some((l, col)) = codes.get('L') {
        match whole(l) {
            Some(o) if o as usize > MAX_DEGREE + 1 => {
                return Err(Error::new(
                    line,
                    col,
                    ErrorKind::NurbsBadOrder {
                        letter: 'L',
                        what: "order, degree + 1",
                        min: 3,
                        max: MAX_DEGREE + 1,
                        value: l,
                    },
                ));
            }
            Some(o) if o > 3 => b.order = o as usize,
            Some(3) => {}
            Some(_) => warnings.push(Warning {
                line,
                column: col,
                kind: WarningKind::G52LowOrderIgnored { value: l },
            }),
            None => {
                return Err(Error::new(
                    line,
                    col,
                    ErrorKind::NurbsBadOrder {
                        letter: 'L',
                        what: "order, degree + 1",
                        min: 3,
                        max: MAX_DEGREE + 1,
                        value: l,
                    },
                ));
            }
        }
    }
    Ok(())
}

/// LinuxCNC's G5.2 knot vector (`nurbs_G5_knot_vector_creator` in
/// src/emc/rs274ngc/nurbs_additional_functions.cc): for n + 1 control points
/// and order k, knot i (0..=n+k) is 0 for i < k, i - k + 1 for k <= i <= n,
/// and n - k + 2 after: uniform and clamped.
pub fn linuxcnc_g52_knots(points: usize, order: usize) -> Vec<f64> {
    let (n, k) = (points as i64 - 1, order as i64);
    (0..=(n + k).max(-1))
        .map(|i| {
            if i < k {
                0.0
            } else if i <= n {
                (i - k + 1) as f64
            } else {
                (n - k + 2) as f64
            }
        })
        .collect()
}

fn g62_weight(codes: &Codes, line: u32) -> Result<f64, Error> {
    match codes.get('R') {
        Some((r, col)) if r <= 0.0 => Err(Error::new(
            line,
            col,
            ErrorKind::NurbsWeightNotPositive {
                letter: 'R',
                value: r,
            },
        )),
        Some((r, _)) => Ok(r),
        None => Ok(1.0),
    }
}

fn push_point_checked(config: &Config, b: &NurbsBuild, line: u32, col: u32) -> Result<(), Error> {
    if b.points.len() >= config.max_nurbs_points {
        return Err(Error::new(
            line,
            col,
            ErrorKind::NurbsTooLong {
                max: config.max_nurbs_points,
            },
        ));
    }
    Ok(())
}

impl NurbsBuild {
    pub(super) fn missing_text(&self) -> String {
        let b = self;
        if b.dialect == NurbsDialect::LinuxCncG52 {
            "expected G5.3".into()
        } else {
            let left = b.order.saturating_sub(b.knot_only_blocks);
            format!(
                "expected {left} more K-only block{} of the {} ending the knot vector",
                if left == 1 { "" } else { "s" },
                b.order
            )
        }
    }
}

fn xyz_text(p: &Point<3>) -> String {
    format!("X{} Y{} Z{}", round6(p[0]), round6(p[1]), round6(p[2]))
}

fn round6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6 + 0.0
}
