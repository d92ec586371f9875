//! Cutter radius compensation (G40, G41, G42, G41.1, G42.1) in the XY and ZX
//! planes, as LinuxCNC does it (`convert_straight_comp1/2`,
//! `convert_arc_comp1/2`, `convert_cutter_compensation_off` in
//! `interp_convert.cc`, the queue of `interp_queue.cc`): the last compensated
//! move is held until the next one shows how the corner joins; a convex
//! corner gets an arc around the programmed corner point, a concave one moves
//! the held move's end back to where the two offset paths meet, and a move
//! that would then run backwards is a gouge (an error naming the line).
//!
//! Coordinates are machine coordinates; `(a, b)` are the plane's axes (X Y in
//! G17, Z X in G18, as LinuxCNC's comp planes), LinuxCNC's `x`/`y` here.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use super::{CompSide, Exec, Motion};
use crate::canonical::{ArcMove, Move, MoveKind, Position};
use crate::error::{Error, ErrorKind};

/// LinuxCNC's TOLERANCE_CONCAVE_CORNER (radians).
const SMALL: f64 = 0.05;
/// LinuxCNC's TOLERANCE_EQUAL.
const TOLERANCE_EQUAL: f64 = 1e-6;

/// What a held move is, for the corner rules.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Held {
    /// A straight move and the direction it was programmed in.
    Straight { dir: [f64; 2] },
    /// An arc: its sweep when it was queued (0: a corner arc, never checked)
    /// and LinuxCNC's `turn` (signed turns, + counter-clockwise).
    Arc { original_turns: f64, turn: i32 },
    /// Anything else (spindle, coolant, dwell ...), kept in order.
    Other,
}

/// The moves held by cutter compensation.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct CompQueue {
    items: Vec<(Move, Held)>,
    /// LinuxCNC's `endpoint`: where the held motion starts in the plane, when
    /// known (checks for gouges need it).
    endpoint: Option<[f64; 2]>,
}

impl CompQueue {
    pub(crate) fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
    pub(crate) fn len(&self) -> usize {
        self.items.len()
    }
    pub(crate) fn first_line(&self) -> Option<u32> {
        self.items.first().map(|(m, _)| m.line)
    }
    pub(crate) fn push_other(&mut self, mv: Move) {
        self.items.push((mv, Held::Other));
    }
    /// Every held move, in order (LinuxCNC's `dequeue_canons`).
    pub(crate) fn flush_into(&mut self, out: &mut Vec<Move>) {
        out.extend(self.items.drain(..).map(|(m, _)| m));
        self.endpoint = None;
    }
    fn front(&self) -> Option<Held> {
        self.items.first().map(|(_, h)| *h)
    }
    fn front_arc(&self) -> Option<&ArcMove> {
        match self.items.first() {
            Some((
                Move {
                    kind: MoveKind::Arc { geometry, .. },
                    ..
                },
                Held::Arc { .. },
            )) => Some(geometry),
            _ => None,
        }
    }
}

/// LinuxCNC's `find_turn`: the signed sweep (radians) from (x1, y1) to (x2,
/// y2) around the centre, `turn` turns (+ counter-clockwise).
fn find_turn(x1: f64, y1: f64, cx: f64, cy: f64, turn: i32, x2: f64, y2: f64) -> f64 {
    if turn == 0 {
        return 0.0;
    }
    let mut alpha = (y1 - cy).atan2(x1 - cx);
    let mut beta = (y2 - cy).atan2(x2 - cx);
    if turn > 0 {
        if beta <= alpha {
            beta += TAU;
        }
        (beta - alpha) + f64::from(turn - 1) * TAU
    } else {
        if alpha <= beta {
            alpha += TAU;
        }
        (beta - alpha) + f64::from(turn + 1) * TAU
    }
}

/// The tool is inside the arc (LinuxCNC's TOOL_INSIDE_ARC).
fn tool_inside_arc(side: CompSide, turn: i32) -> bool {
    (side == CompSide::Left && turn > 0) || (side == CompSide::Right && turn < 0)
}

impl Exec<'_> {
    fn comp_error(&self, col: u32, reason: impl Into<String>) -> Error {
        self.at(
            col,
            ErrorKind::CutterComp {
                reason: reason.into(),
            },
        )
    }

    fn plane_ab(&self) -> (usize, usize, usize) {
        self.s.plane.axes()
    }

    /// G40: the held move keeps its end; the next move (straight) leaves from
    /// the compensated point to a programmed one.
    pub(super) fn comp_off(&mut self) {
        if self.s.comp_side != CompSide::Off
            && self.comp().radius_mm > 0.0
            && !self.comp().first_move
        {
            let at = self.s.position;
            self.flush_comp_at(at);
            let c = self.comp_mut();
            c.exiting = true;
            c.arc_not_allowed = true;
        }
        if self.s.comp_side != CompSide::Off {
            self.s.comp_side = CompSide::Off;
            let c = self.comp_mut();
            c.side = CompSide::Off;
            c.first_move = true;
        }
    }

    /// Moves the held moves' end to `at` (no gouge check needed: it is their
    /// own end) and emits them.
    pub(super) fn flush_comp_at(&mut self, at: Position) {
        let (a, b, _) = self.plane_ab();
        // Moving to its own end cannot gouge: the checks cannot fail.
        let _ = self.move_endpoint_and_flush(at.0[a], at.0[b], self.first_col);
        let q = self.q.to_mut();
        q.flush_into(self.out);
    }

    fn dequeue(&mut self) {
        if !self.q.is_empty() || self.q.endpoint.is_some() {
            self.q.to_mut().flush_into(self.out);
        }
    }

    fn set_endpoint(&mut self, x: f64, y: f64) {
        self.q.to_mut().endpoint = Some([x, y]);
    }

    /// LinuxCNC's `move_endpoint_and_flush`: every held motion now ends at
    /// (x, y); one that would run backwards, or an arc that would sweep more
    /// than it did, gouges.
    fn move_endpoint_and_flush(&mut self, x: f64, y: f64, col: u32) -> Result<(), Error> {
        if self.q.is_empty() {
            return Ok(());
        }
        let (a, b, _) = self.plane_ab();
        let endpoint = self.q.endpoint;
        let unit = self.unit;
        let arc_slack = if self.s.inches { 0.001 } else { 0.0254 };
        let mut items = self.q.items.clone();
        let mut last_to: Option<Position> = None;
        for (mv, held) in items.iter_mut() {
            let line = mv.line;
            match (&mut mv.kind, *held) {
                (
                    MoveKind::Arc { geometry, .. },
                    Held::Arc {
                        original_turns,
                        turn,
                    },
                ) => {
                    let (ca, cb) = (geometry.center[a], geometry.center[b]);
                    let r1 = (geometry.to.0[a] - ca).hypot(geometry.to.0[b] - cb);
                    let r2 = (x - ca).hypot(y - cb);
                    if let Some(from) = last_to {
                        geometry.from = from;
                    }
                    let start = endpoint.unwrap_or([geometry.from.0[a], geometry.from.0[b]]);
                    let l2 = find_turn(start[0], start[1], ca, cb, turn, x, y);
                    if (r1 - r2).abs() > 0.01 * unit {
                        return Err(Error::new(
                            line,
                            col,
                            ErrorKind::CutterComp {
                                reason: format!(
                                    "an arc it generated would have radii {r1:.4} and {r2:.4} mm (an inconsistent corner)"
                                ),
                            },
                        ));
                    }
                    if original_turns != 0.0
                        && endpoint.is_some()
                        && l2.abs() > original_turns.abs() + arc_slack
                    {
                        return Err(self.comp_error(
                            col,
                            format!("the arc of line {line} in the concave corner cannot be reached by the tool without gouging"),
                        ));
                    }
                    geometry.to.0[a] = x;
                    geometry.to.0[b] = y;
                    last_to = Some(geometry.to);
                }
                (MoveKind::Rapid(g), Held::Straight { dir })
                | (MoveKind::Line { geometry: g, .. }, Held::Straight { dir }) => {
                    if let Some(from) = last_to {
                        g.from = from;
                    }
                    if let Some([ex, ey]) = endpoint {
                        let dot = dir[0] * (x - ex) + dir[1] * (y - ey);
                        if dot < 0.0 {
                            return Err(self.comp_error(
                                col,
                                format!("the straight move of line {line} in the concave corner cannot be reached by the tool without gouging"),
                            ));
                        }
                    }
                    g.to.0[a] = x;
                    g.to.0[b] = y;
                    last_to = Some(g.to);
                }
                _ => {}
            }
        }
        let q = self.q.to_mut();
        q.items = items;
        q.flush_into(self.out);
        q.endpoint = Some([x, y]);
        self.s.position.0[a] = x;
        self.s.position.0[b] = y;
        Ok(())
    }

    /// Holds a straight move from the current (compensated) point to `to`.
    fn enqueue_straight(
        &mut self,
        rapid: bool,
        to: Position,
        dir: [f64; 2],
        col: u32,
    ) -> Result<(), Error> {
        let from = self.s.position;
        let kind = self.straight_kind(rapid, from, to, col)?;
        self.q.to_mut().items.push((
            Move {
                line: self.line,
                kind,
            },
            Held::Straight { dir },
        ));
        self.s.position = to;
        Ok(())
    }

    /// Holds an arc from the current point to `to` around `center` (plane
    /// coordinates), `turn` signed turns.
    #[allow(clippy::too_many_arguments)]
    fn enqueue_arc(
        &mut self,
        to: Position,
        center: [f64; 2],
        turn: i32,
        original_turns: f64,
        col: u32,
    ) -> Result<(), Error> {
        let (a, b, n) = self.plane_ab();
        let from = self.s.position;
        let mut c = [0.0; 3];
        c[a] = center[0];
        c[b] = center[1];
        c[n] = from.0[n];
        let sweep = find_turn(
            from.0[a], from.0[b], center[0], center[1], turn, to.0[a], to.0[b],
        );
        let radius = (from.0[a] - center[0]).hypot(from.0[b] - center[1]);
        let length = (radius * sweep.abs()).hypot(to.0[n] - from.0[n]);
        let name = if turn < 0 { "G2" } else { "G3" };
        let feed_mm_s = self.feed(length.max(1e-12), name, col)?;
        let geometry = ArcMove {
            from,
            to,
            center: c,
            plane: self.s.plane,
            clockwise: turn < 0,
            extra_turns: turn.unsigned_abs().saturating_sub(1),
        };
        let path = self.s.path;
        self.q.to_mut().items.push((
            Move {
                line: self.line,
                kind: MoveKind::Arc {
                    geometry,
                    feed_mm_s,
                    path,
                },
            },
            Held::Arc {
                original_turns,
                turn,
            },
        ));
        self.s.position = to;
        Ok(())
    }

    /// A straight move with compensation on (G0 / G1).
    pub(super) fn straight_comp(
        &mut self,
        rapid: bool,
        to: Position,
        col: u32,
    ) -> Result<(), Error> {
        if self.comp().radius_mm <= 0.0 {
            let from = self.s.position;
            let kind = self.straight_kind(rapid, from, to, col)?;
            self.emit(kind);
            self.s.position = to;
            self.comp_mut().programmed = to;
            return Ok(());
        }
        if self.comp().first_move {
            self.straight_comp1(rapid, to, col)
        } else {
            self.straight_comp2(rapid, to, col)
        }
    }

    /// The entry move: its end is a tool radius to the side of the
    /// programmed end, square to the move.
    fn straight_comp1(&mut self, rapid: bool, to: Position, col: u32) -> Result<(), Error> {
        let (a, b, _) = self.plane_ab();
        let radius = self.comp().radius_mm;
        let (cx, cy) = (self.s.position.0[a], self.s.position.0[b]);
        let (px, py) = (to.0[a], to.0[b]);
        let distance = (px - cx).hypot(py - cy);
        if distance <= radius {
            return Err(self.comp_error(
                col,
                format!(
                    "the entry move ({distance:.4} mm in the plane) must be longer than the tool radius ({radius:.4} mm)"
                ),
            ));
        }
        let side = if self.s.comp_side == CompSide::Left {
            FRAC_PI_2
        } else {
            -FRAC_PI_2
        };
        let alpha = (py - cy).atan2(px - cx) + side;
        let mut end = to;
        end.0[a] = px + radius * alpha.cos();
        end.0[b] = py + radius * alpha.sin();
        self.set_endpoint(cx, cy);
        self.enqueue_straight(rapid, end, [alpha.cos(), alpha.sin()], col)?;
        self.comp_mut().first_move = false;
        self.comp_mut().programmed = to;
        Ok(())
    }

    /// A straight move after the entry: the corner with the held move.
    fn straight_comp2(&mut self, rapid: bool, to: Position, col: u32) -> Result<(), Error> {
        let (a, b, n) = self.plane_ab();
        let radius = self.comp().radius_mm;
        let side = self.s.comp_side;
        let (cx, cy) = (self.s.position.0[a], self.s.position.0[b]);
        let cz = self.s.position.0[n];
        let programmed = self.comp().programmed;
        let (opx, opy) = (programmed.0[a], programmed.0[b]);
        let (px, py) = (to.0[a], to.0[b]);
        if px == opx && py == opy {
            // No motion in the plane.
            let mut end = to;
            end.0[a] = cx;
            end.0[b] = cy;
            self.enqueue_straight(rapid, end, [0.0, 0.0], col)?;
            self.comp_mut().programmed = to;
            return Ok(());
        }
        let mut theta = (cy - opy).atan2(cx - opx);
        let mut alpha = (py - opy).atan2(px - opx);
        let (beta, gamma) = if side == CompSide::Left {
            if theta < alpha {
                theta += TAU;
            }
            (theta - alpha - FRAC_PI_2, FRAC_PI_2)
        } else {
            if alpha < theta {
                alpha += TAU;
            }
            (alpha - theta - FRAC_PI_2, -FRAC_PI_2)
        };
        let end_x = px + radius * (alpha + gamma).cos();
        let end_y = py + radius * (alpha + gamma).sin();
        let mut mid_x = opx + radius * (alpha + gamma).cos();
        let mut mid_y = opy + radius * (alpha + gamma).sin();
        let front_arc_turn = match self.q.front() {
            Some(Held::Arc { turn, .. }) => Some(turn),
            _ => None,
        };
        let concave = if !(-SMALL..=PI + SMALL).contains(&beta) {
            true
        } else {
            beta > PI - SMALL
                && front_arc_turn.is_some_and(|turn| {
                    (side == CompSide::Right && turn > 0) || (side == CompSide::Left && turn < 0)
                })
        };
        if !concave && beta > SMALL {
            // Convex corner: an arc around the programmed corner.
            self.move_endpoint_and_flush(cx, cy, col)?;
            let mut mid = self.s.position;
            mid.0[a] = mid_x;
            mid.0[b] = mid_y;
            for i in 0..6 {
                if i != a && i != b && i != n {
                    mid.0[i] = to.0[i];
                }
            }
            mid.0[n] = cz;
            if rapid {
                // No arc traverse: a straight rapid to the corner's far end.
                self.enqueue_straight(true, mid, [0.0, 0.0], col)?;
            } else {
                let turn = if side == CompSide::Left { -1 } else { 1 };
                self.enqueue_arc(mid, [opx, opy], turn, 0.0, col)?;
            }
            self.dequeue();
            self.set_endpoint(mid_x, mid_y);
        } else if concave {
            if let Some(prev) = self.q.front_arc().cloned() {
                // Arc -> line; the held arc is the compensated one.
                let turn = front_arc_turn.unwrap_or(1);
                let (pca, pcb) = (prev.center[a], prev.center[b]);
                let oldrad = (pca - prev.to.0[a]).hypot(pcb - prev.to.0[b]);
                let base_dir = (py - opy).atan2(px - opx);
                let theta = if turn > 0 {
                    base_dir + FRAC_PI_2
                } else {
                    base_dir - FRAC_PI_2
                };
                let phi = (pcb - opy).atan2(pca - opx);
                let inside = tool_inside_arc(side, turn);
                let oldrad_uncomp = if inside {
                    oldrad + radius
                } else {
                    oldrad - radius
                };
                let d = oldrad_uncomp * (theta - phi).cos();
                let l = if inside { d - radius } else { d + radius } / oldrad;
                if !(-1.0..=1.0).contains(&l) {
                    return Err(self.comp_error(
                        col,
                        "the arc to straight corner is too tight: the compensated tool cannot fit in it without gouging",
                    ));
                }
                let angle = match (inside, turn > 0) {
                    (true, true) | (false, false) => -l.acos() + theta + PI,
                    _ => l.acos() + theta + PI,
                };
                mid_x = pca + oldrad * angle.cos();
                mid_y = pcb + oldrad * angle.sin();
                self.move_endpoint_and_flush(mid_x, mid_y, col)?;
            } else {
                // Line -> line: back along the held move to where the two
                // offset lines meet.
                let halfcorner = (beta + PI) / 2.0;
                if halfcorner == 0.0 {
                    return Err(
                        self.comp_error(col, "a zero degree inside corner cannot be compensated")
                    );
                }
                let retreat = radius / halfcorner.tan();
                mid_x = cx + retreat * (theta + gamma).cos();
                mid_y = cy + retreat * (theta + gamma).sin();
                self.move_endpoint_and_flush(mid_x, mid_y, col)?;
            }
        } else {
            // No arc needed, not concave (in line, or tangent arc -> line).
            self.dequeue();
            self.set_endpoint(cx, cy);
        }
        let mut end = to;
        end.0[a] = end_x;
        end.0[b] = end_y;
        self.enqueue_straight(rapid, end, [px - opx, py - opy], col)?;
        self.comp_mut().programmed = to;
        Ok(())
    }

    /// The programmed arc's centre and signed turns, from `from` to `to`.
    fn program_arc(
        &self,
        from: Position,
        to: Position,
        col: u32,
    ) -> Result<([f64; 2], i32), Error> {
        let (a, b, _) = self.plane_ab();
        let (arc, _) = self.arc(from, to, col)?;
        let turns = arc.extra_turns as i32 + 1;
        Ok((
            [arc.center[a], arc.center[b]],
            if arc.clockwise { -turns } else { turns },
        ))
    }

    /// An arc with compensation on (G2 / G3).
    pub(super) fn arc_comp(&mut self, to: Position, col: u32) -> Result<(), Error> {
        if self.comp().radius_mm <= 0.0 {
            let (geometry, length) = self.arc(self.s.position, to, col)?;
            let name = if self.s.motion == Motion::ArcCw {
                "G2"
            } else {
                "G3"
            };
            let feed_mm_s = self.feed(length, name, col)?;
            let path = self.s.path;
            self.emit(MoveKind::Arc {
                geometry,
                feed_mm_s,
                path,
            });
            self.s.position = to;
            self.comp_mut().programmed = to;
            return Ok(());
        }
        if self.comp().first_move {
            self.arc_comp1(to, col)
        } else {
            self.arc_comp2(to, col)
        }
    }

    fn check_tool_fits(&self, arc_radius: f64, turn: i32, col: u32) -> Result<(), Error> {
        let radius = self.comp().radius_mm;
        if arc_radius <= radius && tool_inside_arc(self.s.comp_side, turn) {
            return Err(self.comp_error(
                col,
                format!("the tool radius ({radius:.4} mm) is not less than the arc's ({arc_radius:.4} mm): the tool cannot cut inside it"),
            ));
        }
        Ok(())
    }

    /// The entry arc.
    fn arc_comp1(&mut self, to: Position, col: u32) -> Result<(), Error> {
        let (a, b, _) = self.plane_ab();
        let radius = self.comp().radius_mm;
        let side = self.s.comp_side;
        let (cx, cy) = (self.s.position.0[a], self.s.position.0[b]);
        let (mut end_x, mut end_y) = (to.0[a], to.0[b]);
        if (end_x - cx).hypot(end_y - cy) <= radius {
            return Err(self.comp_error(col, "the entry arc must be longer than the tool radius"));
        }
        let ([center_x, center_y], turn) = self.program_arc(self.s.position, to, col)?;
        self.check_tool_fits((center_x - cx).hypot(center_y - cy), turn, col)?;
        let gamma = if tool_inside_arc(side, turn) {
            (center_y - end_y).atan2(center_x - end_x)
        } else {
            (end_y - center_y).atan2(end_x - center_x)
        };
        self.comp_mut().first_move = false;
        self.comp_mut().programmed = to;
        end_x += radius * gamma.cos();
        end_y += radius * gamma.sin();
        // The compensated arc runs from the current point to the moved end;
        // its centre is on the line from the end to the programmed centre.
        let b_len = (cy - end_y).hypot(cx - end_x) / 2.0;
        let ab_ang = (center_y - end_y).atan2(center_x - end_x);
        let a_ang = (cy - end_y).atan2(cx - end_x) - ab_ang;
        if a_ang.cos().abs() < TOLERANCE_EQUAL {
            return Err(self.comp_error(col, "the tool radius is not less than the arc radius"));
        }
        let c_len = b_len / a_ang.cos();
        let ncx = end_x + c_len * ab_ang.cos();
        let ncy = end_y + c_len * ab_ang.sin();
        let r_end = (ncx - end_x).hypot(ncy - end_y);
        let r_start = (ncx - cx).hypot(ncy - cy);
        if (r_end - r_start).abs() > self.config.arc_radius_tolerance_mm {
            return Err(self.comp_error(col, "the compensated entry arc has unequal radii"));
        }
        let mut end = to;
        end.0[a] = end_x;
        end.0[b] = end_y;
        let original = find_turn(cx, cy, ncx, ncy, turn, end_x, end_y);
        self.enqueue_arc(end, [ncx, ncy], turn, original, col)
    }

    /// An arc after the entry: the corner with the held move.
    fn arc_comp2(&mut self, to: Position, col: u32) -> Result<(), Error> {
        let (a, b, n) = self.plane_ab();
        let radius = self.comp().radius_mm;
        let side = self.s.comp_side;
        let programmed = self.comp().programmed;
        let (opx, opy) = (programmed.0[a], programmed.0[b]);
        let (cx, cy) = (self.s.position.0[a], self.s.position.0[b]);
        let cz = self.s.position.0[n];
        let (end_x, end_y) = (to.0[a], to.0[b]);
        let ([centerx, centery], turn) = self.program_arc(programmed, to, col)?;
        let g3 = turn > 0;
        let arc_radius = (centerx - end_x).hypot(centery - end_y);
        let mut theta = (cy - opy).atan2(cx - opx);
        theta = if side == CompSide::Left {
            theta - FRAC_PI_2
        } else {
            theta + FRAC_PI_2
        };
        let mut delta = (centery - opy).atan2(centerx - opx);
        let alpha = if g3 {
            delta - FRAC_PI_2
        } else {
            delta + FRAC_PI_2
        };
        let mut beta = if side == CompSide::Left {
            theta - alpha
        } else {
            alpha - theta
        };
        if beta > 1.5 * PI {
            beta -= TAU;
        } else if beta < -FRAC_PI_2 {
            beta += TAU;
        }
        let inside = (side == CompSide::Left && g3) || (side == CompSide::Right && !g3);
        let gamma = if inside {
            self.check_tool_fits(arc_radius, turn, col)?;
            (centery - end_y).atan2(centerx - end_x)
        } else {
            delta += PI;
            (end_y - centery).atan2(end_x - centerx)
        };
        let new_end_x = end_x + radius * gamma.cos();
        let new_end_y = end_y + radius * gamma.sin();
        let mut end = to;
        end.0[a] = new_end_x;
        end.0[b] = new_end_y;
        let original = find_turn(opx, opy, centerx, centery, turn, end_x, end_y);
        let concave = !(-SMALL..=PI + SMALL).contains(&beta)
            || ((beta - PI).abs() < SMALL && !tool_inside_arc(side, turn));
        if concave {
            let (midx, midy) = if let Some(prev) = self.q.front_arc().cloned() {
                // Arc -> arc.
                let prev_turn = match self.q.front() {
                    Some(Held::Arc { turn, .. }) => turn,
                    _ => 1,
                };
                let (pca, pcb) = (prev.center[a], prev.center[b]);
                let oldrad = (pcb - prev.to.0[b]).hypot(pca - prev.to.0[a]);
                let newrad = if tool_inside_arc(side, turn) {
                    arc_radius - radius
                } else {
                    arc_radius + radius
                };
                let arc_cc = (pcb - centery).hypot(pca - centerx);
                if oldrad == 0.0 || arc_cc == 0.0 {
                    return Err(self.comp_error(col, "the two arcs have the same centre"));
                }
                let cosine =
                    (oldrad * oldrad + arc_cc * arc_cc - newrad * newrad) / (2.0 * oldrad * arc_cc);
                if !(-1.0..=1.0).contains(&cosine) {
                    return Err(self.comp_error(
                        col,
                        "the arc to arc corner is too tight: the compensated tool cannot fit in it without gouging",
                    ));
                }
                let pullback = cosine.acos();
                let cc_dir = (centery - pcb).atan2(centerx - pca);
                let dir = if tool_inside_arc(side, prev_turn) == (turn > 0) {
                    cc_dir + pullback
                } else {
                    cc_dir - pullback
                };
                (pca + oldrad * dir.cos(), pcb + oldrad * dir.sin())
            } else {
                // Line -> arc.
                let cy_ = arc_radius * (beta - FRAC_PI_2).sin();
                let (dist_from_center, toward_nominal) = if tool_inside_arc(side, turn) {
                    (arc_radius - radius, cy_ + radius)
                } else {
                    (arc_radius + radius, cy_ - radius)
                };
                let l = toward_nominal / dist_from_center;
                if !(-1.0..=1.0).contains(&l) {
                    return Err(self.comp_error(
                        col,
                        "the arc in the concave corner cannot be reached by the tool without gouging",
                    ));
                }
                let angle = if tool_inside_arc(side, turn) {
                    if turn > 0 {
                        theta + l.asin()
                    } else {
                        theta - l.asin()
                    }
                } else if turn > 0 {
                    theta + PI - l.asin()
                } else {
                    theta + PI + l.asin()
                };
                (
                    centerx + dist_from_center * angle.cos(),
                    centery + dist_from_center * angle.sin(),
                )
            };
            self.move_endpoint_and_flush(midx, midy, col)?;
            self.enqueue_arc(end, [centerx, centery], turn, original, col)?;
        } else if beta > SMALL {
            // Convex: a corner arc, then the arc.
            let midx = opx + radius * delta.cos();
            let midy = opy + radius * delta.sin();
            self.dequeue();
            let mut mid = self.s.position;
            mid.0[a] = midx;
            mid.0[b] = midy;
            mid.0[n] = cz;
            for i in 0..6 {
                if i != a && i != b && i != n {
                    mid.0[i] = to.0[i];
                }
            }
            let corner_turn = if side == CompSide::Left { -1 } else { 1 };
            self.enqueue_arc(mid, [opx, opy], corner_turn, 0.0, col)?;
            self.dequeue();
            self.set_endpoint(midx, midy);
            self.enqueue_arc(end, [centerx, centery], turn, original, col)?;
        } else {
            // Convex, tangent: the arc alone.
            self.dequeue();
            self.set_endpoint(cx, cy);
            self.enqueue_arc(end, [centerx, centery], turn, original, col)?;
        }
        self.comp_mut().programmed = to;
        Ok(())
    }
}
