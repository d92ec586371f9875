//! Canned cycles G73, G74, G81 ... G86, G88, G89 with G98/G99 and L repeats,
//! as LinuxCNC's `convert_cycle`, `convert_cycle_xy` (and its `_zx`, `_yz`
//! twins) and the `convert_cycle_gNN` functions in
//! `src/emc/rs274ngc/interp_cycles.cc` expand them, in every plane. The
//! moves are ordinary canonical moves in exact stop (LinuxCNC switches to
//! CANON_EXACT_PATH for the cycle); tapping feeds are [`MoveKind::Tap`].

use super::codes::*;
use super::{Exec, Motion, RetractMode, spindle_rpm};
use crate::canonical::{Linear, MoveKind, PathControl, Position, Spindle};
use crate::error::{Error, ErrorKind};

impl Exec<'_> {
    fn cycle_error(&self, code: GCode, col: u32, reason: impl Into<String>) -> Error {
        self.at(
            col,
            ErrorKind::Cycle {
                code: code.to_string(),
                reason: reason.into(),
            },
        )
    }

    /// A cycle point: `aa`, `bb` in the plane and `cc` along its normal, the
    /// other axes where they are.
    fn cycle_point(&self, aa: f64, bb: f64, cc: f64) -> Position {
        let (a, b, n) = self.s.plane.axes();
        let mut p = self.s.position;
        p.0[a] = aa;
        p.0[b] = bb;
        p.0[n] = cc;
        p
    }

    fn cycle_traverse(&mut self, to: Position) -> Result<(), Error> {
        let from = self.s.position;
        self.emit(MoveKind::Rapid(Linear { from, to }));
        self.s.position = to;
        Ok(())
    }

    fn cycle_feed(&mut self, to: Position, col: u32) -> Result<(), Error> {
        let from = self.s.position;
        let feed_mm_s = self.feed(super::line_length(&from, &to), "the canned cycle", col)?;
        self.emit(MoveKind::Line {
            geometry: Linear { from, to },
            feed_mm_s,
            path: PathControl::ExactStop,
        });
        self.s.position = to;
        Ok(())
    }

    fn cycle_tap(&mut self, to: Position, col: u32) -> Result<(), Error> {
        let from = self.s.position;
        let feed_mm_s = self.feed(super::line_length(&from, &to), "tapping", col)?;
        let rpm = spindle_rpm(self.s.spindle);
        let mm_per_rev = if rpm > 0.0 {
            feed_mm_s * 60.0 / rpm
        } else {
            0.0
        };
        self.emit(MoveKind::Tap {
            geometry: Linear { from, to },
            feed_mm_s,
            mm_per_rev,
        });
        self.s.position = to;
        Ok(())
    }

    fn cycle_dwell(&mut self, seconds: f64) {
        self.emit(MoveKind::Dwell { seconds });
    }

    fn set_spindle(&mut self, spindle: Spindle) {
        self.s.spindle = spindle;
        self.emit(MoveKind::Spindle(spindle));
    }

    /// A canned cycle block; `previous` is the motion mode before it (the
    /// cycle's first block must give what later ones may leave out).
    pub(super) fn cycle(&mut self, code: GCode, previous: Motion, col: u32) -> Result<(), Error> {
        let first = previous != Motion::Cycle(code);
        if self.s.feed.is_none() && !self.inverse_time() {
            return Err(self.at(
                col,
                ErrorKind::NoFeedRate {
                    motion: "a canned cycle",
                },
            ));
        }
        if self.inverse_time() {
            return Err(self.cycle_error(code, col, "not allowed in inverse time feed (G93)"));
        }
        if self.comp_on() {
            return Err(self.cycle_error(
                code,
                col,
                "not allowed with cutter compensation on; program G40 first",
            ));
        }
        if code == G_87 {
            return Err(self.at(
                col,
                ErrorKind::Unsupported {
                    what: "G87 (back boring: it needs spindle orientation, M19, which kerf does not have)".into(),
                },
            ));
        }
        for letter in ['A', 'B', 'C'] {
            if let Some((_, c)) = self.codes.get(letter) {
                return Err(self.cycle_error(
                    code,
                    c,
                    format!("{letter} is not allowed in a canned cycle"),
                ));
            }
        }
        let (a, b, n) = self.s.plane.axes();
        let unit = self.unit;
        let r_word = match self.codes.get('R') {
            Some((r, _)) => r,
            None if !first => self.cycle_memory().r,
            None => {
                return Err(self.cycle_error(
                    code,
                    col,
                    "needs R, the retract plane, on its first block",
                ));
            }
        };
        let repeats = match self.codes.get('L') {
            None => 1,
            Some((l, lcol)) => match super::whole(l) {
                Some(0) => return Err(self.cycle_error(code, lcol, "L0: zero repeats of a cycle")),
                Some(l) => l,
                None => {
                    return Err(self.cycle_error(
                        code,
                        lcol,
                        format!("L (repeats) must be a whole number, 1 or more (found {l})"),
                    ));
                }
            },
        };
        let normal = AXES[n];
        let z_word = match self.codes.get(normal) {
            Some((z, _)) => z,
            None if !first => self.cycle_memory().z,
            None => {
                return Err(self.cycle_error(
                    code,
                    col,
                    format!("needs {normal}, the bottom of the hole, on its first block"),
                ));
            }
        };
        let current_cc0 = self.s.position.0[n];
        let old_cc0 = *self
            .cycle_memory_mut()
            .initial_mm
            .get_or_insert(current_cc0);
        let (mut aa, mut bb, aa_inc, bb_inc, r, cc);
        if self.s.absolute {
            r = r_word * unit + self.m.offset(n);
            cc = z_word * unit + self.m.offset(n);
            aa = match self.codes.get(AXES[a]) {
                Some((v, _)) => v * unit + self.m.offset(a),
                None => self.s.position.0[a],
            };
            bb = match self.codes.get(AXES[b]) {
                Some((v, _)) => v * unit + self.m.offset(b),
                None => self.s.position.0[b],
            };
            aa_inc = 0.0;
            bb_inc = 0.0;
        } else {
            aa_inc = self.codes.get(AXES[a]).map_or(0.0, |(v, _)| v * unit);
            bb_inc = self.codes.get(AXES[b]).map_or(0.0, |(v, _)| v * unit);
            r = r_word * unit + old_cc0;
            cc = r + z_word * unit;
            aa = self.s.position.0[a];
            bb = self.s.position.0[b];
        }
        if r < cc {
            return Err(self.cycle_error(
                code,
                col,
                format!(
                    "the retract plane R is below the bottom {normal} ({:.4} < {:.4} mm)",
                    r, cc
                ),
            ));
        }
        // What each cycle needs on its first block, else remembers.
        let dwell = if matches!(code, G_82 | G_86 | G_88 | G_89 | G_74 | G_84) {
            match self.codes.get('P') {
                Some((p, pcol)) if p < 0.0 => {
                    return Err(self.at(
                        pcol,
                        ErrorKind::NegativeValue {
                            letter: 'P',
                            value: p,
                        },
                    ));
                }
                Some((p, _)) => p,
                None if !first || matches!(code, G_74 | G_84) => self.cycle_memory().p,
                None => {
                    return Err(self.cycle_error(
                        code,
                        col,
                        "needs P, the dwell time, on its first block",
                    ));
                }
            }
        } else {
            0.0
        };
        let (peck, clearance) = if matches!(code, G_73 | G_83) {
            let q = match self.codes.get('Q') {
                Some((q, _)) => q,
                None if !first => self.cycle_memory().q,
                None => {
                    return Err(self.cycle_error(
                        code,
                        col,
                        "needs Q, the peck depth, on its first block",
                    ));
                }
            };
            if q <= 0.0 {
                let qcol = self.codes.get('Q').map_or(col, |(_, c)| c);
                return Err(self.cycle_error(
                    code,
                    qcol,
                    format!("Q (peck depth) must be above 0 (found {q})"),
                ));
            }
            let clearance = self
                .codes
                .get('D')
                .map_or(self.config.peck_clearance_mm, |(d, _)| d * unit);
            (q * unit, clearance)
        } else {
            (0.0, 0.0)
        };
        let direction = self.s.spindle;
        match code {
            G_84 if !matches!(direction, Spindle::Clockwise { .. }) => {
                return Err(self.at(
                    col,
                    ErrorKind::SpindleNotReady {
                        reason: "G84 (tapping) needs the spindle turning clockwise (M3)".into(),
                    },
                ));
            }
            G_74 if !matches!(direction, Spindle::CounterClockwise { .. }) => {
                return Err(self.at(col, ErrorKind::SpindleNotReady {
                    reason: "G74 (left-hand tapping) needs the spindle turning counter-clockwise (M4)".into(),
                }));
            }
            G_86 | G_88 if direction == Spindle::Off => {
                return Err(self.at(
                    col,
                    ErrorKind::SpindleNotReady {
                        reason: format!("{code} needs the spindle turning"),
                    },
                ));
            }
            _ => {}
        }

        // First motion (maybe): below the R plane, rapid straight up to it.
        let mut old_cc = old_cc0;
        let mut current_cc = current_cc0;
        if old_cc < r {
            let up = {
                let mut p = self.s.position;
                p.0[n] = r;
                p
            };
            self.cycle_traverse(up)?;
            old_cc = r;
            current_cc = r;
        }
        let clear = if self.s.retract == RetractMode::RPlane {
            r
        } else {
            old_cc
        };
        for repeat in 0..repeats {
            aa += aa_inc;
            bb += bb_inc;
            if repeat == 0 && current_cc > r {
                self.cycle_traverse(self.cycle_point(aa, bb, current_cc))?;
                self.cycle_traverse(self.cycle_point(aa, bb, r))?;
            } else {
                self.cycle_traverse(self.cycle_point(aa, bb, clear))?;
                if clear > r {
                    self.cycle_traverse(self.cycle_point(aa, bb, r))?;
                }
            }
            let bottom = self.cycle_point(aa, bb, cc);
            let up = self.cycle_point(aa, bb, clear);
            match code {
                G_81 => {
                    self.cycle_feed(bottom, col)?;
                    self.cycle_traverse(up)?;
                }
                G_82 => {
                    self.cycle_feed(bottom, col)?;
                    self.cycle_dwell(dwell);
                    self.cycle_traverse(up)?;
                }
                G_73 | G_83 => {
                    let mut depth = r - peck;
                    while depth > cc {
                        self.cycle_feed(self.cycle_point(aa, bb, depth), col)?;
                        if code == G_83 {
                            self.cycle_traverse(self.cycle_point(aa, bb, r))?;
                        }
                        self.cycle_traverse(self.cycle_point(aa, bb, depth + clearance))?;
                        self.check_expansion(col)?;
                        depth -= peck;
                    }
                    self.cycle_feed(bottom, col)?;
                    self.cycle_traverse(up)?;
                }
                G_74 | G_84 => {
                    let rpm = spindle_rpm(direction);
                    let (reverse, forward) = if code == G_84 {
                        (
                            Spindle::CounterClockwise { rpm },
                            Spindle::Clockwise { rpm },
                        )
                    } else {
                        (
                            Spindle::Clockwise { rpm },
                            Spindle::CounterClockwise { rpm },
                        )
                    };
                    self.cycle_tap(bottom, col)?;
                    self.set_spindle(Spindle::Off);
                    self.set_spindle(reverse);
                    self.cycle_dwell(dwell);
                    self.cycle_tap(up, col)?;
                    self.set_spindle(Spindle::Off);
                    self.set_spindle(forward);
                }
                G_85 => {
                    self.cycle_feed(bottom, col)?;
                    self.cycle_feed(self.cycle_point(aa, bb, r), col)?;
                    self.cycle_traverse(up)?;
                }
                G_86 => {
                    self.cycle_feed(bottom, col)?;
                    self.cycle_dwell(dwell);
                    self.set_spindle(Spindle::Off);
                    self.cycle_traverse(up)?;
                    self.set_spindle(direction);
                }
                G_88 => {
                    self.cycle_feed(bottom, col)?;
                    self.cycle_dwell(dwell);
                    self.set_spindle(Spindle::Off);
                    // The operator retracts by hand; kerf continues from where
                    // the tool is (LinuxCNC re-reads the position).
                    self.emit(MoveKind::Pause { optional: false });
                    self.set_spindle(direction);
                }
                _ => {
                    // G89
                    self.cycle_feed(bottom, col)?;
                    self.cycle_dwell(dwell);
                    self.cycle_feed(up, col)?;
                }
            }
            self.check_expansion(col)?;
        }
        let c = self.cycle_memory_mut();
        c.r = r_word;
        c.z = z_word;
        if matches!(code, G_82 | G_86 | G_88 | G_89 | G_74 | G_84) {
            c.p = dwell;
        }
        if matches!(code, G_73 | G_83) {
            c.q = peck / unit;
        }
        Ok(())
    }
}
