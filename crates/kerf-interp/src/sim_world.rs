//! The simulated machine's world: what a probe touches and what the inputs
//! read, so that a program with G38.x or M66 runs the same in `kerf run`'s
//! passes and in kerfd, without IO.
//!
//! [`resolve`] takes one block's canonical moves and rewrites, in place, the
//! ones whose outcome depends on the machine: a probe move becomes the straight
//! feed to its contact with [`ProbeSurface`] (the config's `[probe]`), and the
//! interpreter is told where it stopped (`#5061`-`#5070`); an M66 wait becomes
//! the dwell it lasts (the simulated machine's inputs are all off: a wait for a
//! level or an edge times out, `#5399` = -1; a read, or a wait for low, is
//! immediate, `#5399` = 0).

use kerf_config::ProbeSurface;
use kerf_gcode::{
    Error, ErrorKind, Interpreter, IoCommand, Linear, Move, MoveKind, PathControl, Position,
    WaitMode,
};

/// Rewrites the moves of the block just interpreted (see the module
/// documentation). A G38.2 or G38.4 that ends without contact is an error at
/// its line, as on a machine (LinuxCNC's "probe move finished without
/// tripping"), and so is a probe move that starts already in the state it
/// moves towards.
pub fn resolve(
    moves: &mut Vec<Move>,
    interp: &mut Interpreter,
    probe: Option<&ProbeSurface>,
) -> Result<(), Error> {
    let mut i = 0;
    while i < moves.len() {
        let line = moves[i].line;
        match moves[i].kind.clone() {
            MoveKind::Probe {
                geometry,
                feed_mm_s,
                mode,
            } => {
                let tool = interp.machine().tool_offset;
                let tip =
                    |p: &Position| [p.0[0] - tool.0[0], p.0[1] - tool.0[1], p.0[2] - tool.0[2]];
                let (from, to) = (tip(&geometry.from), tip(&geometry.to));
                let name = match (mode.toward, mode.error_if_no_contact) {
                    (true, true) => "G38.2",
                    (true, false) => "G38.3",
                    (false, true) => "G38.4",
                    (false, false) => "G38.5",
                };
                let err = |reason: String| {
                    Error::new(
                        line,
                        1,
                        ErrorKind::Probe {
                            code: name.into(),
                            reason,
                        },
                    )
                };
                let touching = probe.is_some_and(|s| s.inside(from));
                if touching == mode.toward {
                    return Err(err(if mode.toward {
                        "the probe is already touching where the move starts".into()
                    } else {
                        "the probe is not touching where the move starts".into()
                    }));
                }
                let t = probe.and_then(|s| s.contact(from, to, mode.toward));
                let end = match t {
                    Some(t) => {
                        let mut p = geometry.from;
                        for k in 0..6 {
                            p.0[k] += t * (geometry.to.0[k] - geometry.from.0[k]);
                        }
                        p
                    }
                    None if mode.error_if_no_contact => {
                        return Err(err(format!(
                            "the move ended without the probe {} (no contact with the config's [probe] surface)",
                            if mode.toward {
                                "touching"
                            } else {
                                "losing contact"
                            }
                        )));
                    }
                    None => geometry.to,
                };
                moves[i].kind = MoveKind::Line {
                    geometry: Linear {
                        from: geometry.from,
                        to: end,
                    },
                    feed_mm_s,
                    path: PathControl::ExactStop,
                };
                interp.probe_result(t.map(|_| end), end);
                // Moves after it in the block start where it stopped.
                for m in moves.iter_mut().skip(i + 1) {
                    if let MoveKind::Rapid(g) | MoveKind::Line { geometry: g, .. } = &mut m.kind {
                        g.from = end;
                        break;
                    }
                }
            }
            MoveKind::Io(IoCommand::Wait {
                mode, timeout_s, ..
            }) => {
                let met = matches!(mode, WaitMode::Immediate | WaitMode::Low);
                interp.input_result(if met { 0.0 } else { -1.0 });
                if met {
                    moves.remove(i);
                    continue;
                }
                moves[i].kind = MoveKind::Dwell { seconds: timeout_s };
            }
            _ => {}
        }
        i += 1;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use kerf_gcode::parse_line;

    fn run(lines: &[&str], probe: Option<&ProbeSurface>) -> (Vec<Move>, Interpreter) {
        let mut interp = Interpreter::default();
        let mut all = Vec::new();
        for (n, l) in lines.iter().enumerate() {
            let mut moves = Vec::new();
            interp
                .block(&parse_line(n as u32 + 1, l).unwrap(), &mut moves)
                .unwrap();
            resolve(&mut moves, &mut interp, probe).unwrap();
            all.extend(moves);
        }
        (all, interp)
    }

    #[test]
    fn a_probe_stops_on_the_plane_and_sets_the_parameters() {
        let plane = ProbeSurface {
            plane_z_mm: Some(-3.0),
            box_mm: None,
        };
        let (moves, interp) = run(
            &[
                "G21 G90 G0 X0 Y0 Z10",
                "G10 L2 P1 Z-1",
                "G38.2 Z-20 F100",
                "G0 Z5",
            ],
            Some(&plane),
        );
        let MoveKind::Line { geometry, .. } = &moves[1].kind else {
            panic!("{moves:?}")
        };
        assert_eq!(geometry.to.0[2], -3.0);
        assert_eq!(interp.parameter(5063), Some(-2.0)); // work Z
        assert_eq!(interp.parameter(5070), Some(1.0));
        let MoveKind::Rapid(g) = &moves[2].kind else {
            panic!()
        };
        assert_eq!((g.from.0[2], g.to.0[2]), (-3.0, 4.0));
    }

    #[test]
    fn no_contact_is_an_error_for_g38_2_only() {
        let mut interp = Interpreter::default();
        let mut moves = Vec::new();
        interp
            .block(&parse_line(1, "G38.2 Z-1 F100").unwrap(), &mut moves)
            .unwrap();
        assert_eq!(
            resolve(&mut moves, &mut interp, None).unwrap_err().code(),
            "E0228"
        );
        let (moves, interp) = run(&["G38.3 Z-1 F100"], None);
        assert_eq!(moves.len(), 1);
        assert_eq!(interp.parameter(5070), Some(0.0));
    }

    #[test]
    fn an_external_probe_waits_for_its_outcome_before_the_next_block() {
        use kerf_gcode::Machine;
        let mut w = WorldInterpreter::new(Interpreter::default(), Inputs::External);
        let mut out = Vec::new();
        let block = |n: u32, text: &str| parse_line(n, text).unwrap();
        w.execute(&block(1, "G21 G90 G10 L2 P1 Z-1"), &mut out)
            .unwrap();
        w.execute(&block(2, "G38.2 Z-20 F100"), &mut out).unwrap();
        assert!(matches!(
            out.last().map(|m| &m.kind),
            Some(MoveKind::Probe { .. })
        ));
        assert_eq!(w.probe_pending(), Some(2));
        let e = w.execute(&block(3, "G0 Z5"), &mut out).unwrap_err();
        assert_eq!((e.line, e.code()), (3, "E0205"), "{e}");
        let mut trip = Position::default();
        trip.0[2] = -3.0;
        let mut rest = trip;
        rest.0[2] = -3.2;
        w.probe_done(Some(trip), rest);
        assert_eq!(w.probe_pending(), None);
        assert_eq!(w.parameter(5063), Some(-2.0));
        assert_eq!(w.parameter(5070), Some(1.0));
        out.clear();
        w.execute(&block(3, "G91 G0 Z1"), &mut out).unwrap();
        let MoveKind::Rapid(g) = &out[0].kind else {
            panic!("{out:?}")
        };
        assert!((g.from.0[2] + 3.2).abs() < 1e-12 && (g.to.0[2] + 2.2).abs() < 1e-12);
        let e = w.execute(&block(4, "M66 P0 L3 Q1"), &mut out).unwrap_err();
        assert!(e.to_string().contains("grbl has no inputs"), "{e}");
        // A probe that will not report: the position is given, the
        // parameters stay.
        w.execute(&block(5, "G90 G38.3 Z-30 F100"), &mut out)
            .unwrap();
        w.probe_forgotten(rest);
        assert_eq!(w.probe_pending(), None);
        assert_eq!(w.parameter(5063), Some(-2.0));
    }

    #[test]
    fn a_board_resolves_probes_and_waits_before_the_next_block() {
        use kerf_gcode::Machine;
        let block = |n: u32, text: &str| parse_line(n, text).unwrap();
        let mut w = WorldInterpreter::new(Interpreter::default(), Inputs::Board { waits: true });
        let mut out = Vec::new();
        w.execute(&block(1, "M66 P1 L3 Q2"), &mut out).unwrap();
        assert!(matches!(
            out.last().map(|m| &m.kind),
            Some(MoveKind::Io(IoCommand::Wait { .. }))
        ));
        assert_eq!(w.wait_pending(), Some(1));
        let e = w.execute(&block(2, "G0 X1"), &mut out).unwrap_err();
        assert_eq!((e.line, e.code()), (2, "E0205"), "{e}");
        w.wait_done(1.0);
        assert_eq!(w.parameter(5399), Some(1.0));
        w.execute(&block(2, "G38.3 Z-5 F100"), &mut out).unwrap();
        assert_eq!(w.probe_pending(), Some(2));
        // A validation pass: the interpreter's assumption stands.
        w.assume_pending();
        w.execute(&block(3, "G0 X1"), &mut out).unwrap();
        // Probes without waits.
        let mut w = WorldInterpreter::new(Interpreter::default(), Inputs::Board { waits: false });
        let e = w.execute(&block(1, "M66 P0 L3 Q1"), &mut out).unwrap_err();
        assert!(e.to_string().contains("its inputs are not read"), "{e}");
        w.execute(&block(2, "G38.2 Z-5 F100"), &mut out).unwrap();
        assert_eq!(w.probe_pending(), Some(2));
    }

    #[test]
    fn waits_time_out_on_the_simulated_inputs() {
        let (moves, interp) = run(&["M66 P0 L3 Q2.5"], None);
        assert_eq!(moves[0].kind, MoveKind::Dwell { seconds: 2.5 });
        assert_eq!(interp.parameter(5399), Some(-1.0));
        let (moves, interp) = run(&["M66 P0 L4 Q2.5", "M66 E1"], None);
        assert!(moves.is_empty());
        assert_eq!(interp.parameter(5399), Some(0.0));
    }
}

/// What gives a program's probe moves and input waits their outcome.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Inputs {
    /// The simulated machine: its `[probe]` surface (none: the probe never
    /// trips), its inputs all off ([`resolve`]).
    Sim(Option<ProbeSurface>),
    /// A machine that does not report inputs (a kerf-link board driven by
    /// kerfd, or by the constant profile): G38.x and M66 waits are refused
    /// at their line.
    Unavailable,
    /// A machine that probes by itself (a grbl board runs G38.x and reports
    /// where it tripped): a probe move is left as it is, and its outcome is
    /// given with [`WorldInterpreter::probe_done`] before another block runs
    /// (a block that comes first, in the same line or call, is refused). It
    /// has no inputs for M66: a wait is refused at its line.
    External,
    /// A machine that probes by itself and may read its inputs (a kerf-link
    /// board of protocol version 2): probe moves as for `External`; with
    /// `waits`, an M66 wait is left as it is too, its value given with
    /// [`WorldInterpreter::wait_done`] before another block runs (without,
    /// it is refused at its line).
    Board { waits: bool },
}

/// The interpreter as the language layer's [`kerf_gcode::Machine`], with the
/// machine's inputs: each block's probe moves and M66 waits are resolved (or
/// refused) as the block executes, so the parameters they set (`#5061`-`#5070`,
/// `#5399`) are there for the program's next line.
#[derive(Debug, Clone)]
pub struct WorldInterpreter {
    pub interp: Interpreter,
    pub inputs: Inputs,
    /// [`Inputs::External`]: the line of the probe move whose outcome is
    /// not known yet, and the last probe's trip point and whether it
    /// tripped before it (the interpreter assumes a trip at the end point).
    probe_pending: Option<(u32, Position, bool)>,
    /// [`Inputs::Board`]: the line of the M66 wait whose value is not known yet.
    wait_pending: Option<u32>,
}

impl WorldInterpreter {
    pub fn new(interp: Interpreter, inputs: Inputs) -> Self {
        Self {
            interp,
            inputs,
            probe_pending: None,
            wait_pending: None,
        }
    }

    /// The line of an M66 wait executed whose value has not been given
    /// ([`Inputs::Board`]).
    pub fn wait_pending(&self) -> Option<u32> {
        self.wait_pending
    }

    /// The value of the pending wait (`#5399`: the input's value, -1 on a
    /// timeout).
    pub fn wait_done(&mut self, value: f64) {
        self.interp.input_result(value);
        self.wait_pending = None;
    }

    /// Goes on without the outcomes of the pending probe and wait (a
    /// validation pass, before the machine runs): the interpreter's own
    /// assumption stands (the probe trips at its end point, the wait leaves
    /// `#5399` as it was).
    pub fn assume_pending(&mut self) {
        self.probe_pending = None;
        self.wait_pending = None;
    }

    /// The line of a probe move executed whose outcome has not been given
    /// ([`Inputs::External`]).
    pub fn probe_pending(&self) -> Option<u32> {
        self.probe_pending.map(|(line, ..)| line)
    }

    /// The outcome of the pending probe move: where the input changed
    /// (machine coordinates; None: it did not) and where the machine came to
    /// rest. Sets `#5061`-`#5070` and the position
    /// ([`Interpreter::probe_result`]).
    pub fn probe_done(&mut self, trip: Option<Position>, rest: Position) {
        self.interp.probe_result(trip, rest);
        self.probe_pending = None;
    }

    /// The pending probe will not report (its line was dropped, the machine
    /// reset): the interpreter goes on from `position`, the probe
    /// parameters back at the last probe's.
    pub fn probe_forgotten(&mut self, position: Position) {
        if let Some((_, at, tripped)) = self.probe_pending.take() {
            self.interp.probe_result(tripped.then_some(at), at);
            self.interp.set_position(position);
        }
    }
}

impl kerf_gcode::Machine for WorldInterpreter {
    fn execute(&mut self, block: &kerf_gcode::Block, out: &mut Vec<Move>) -> Result<(), Error> {
        if let Some(probe) = self.probe_pending.map(|p| p.0).or(self.wait_pending) {
            return Err(Error::new(
                block.line,
                1,
                ErrorKind::Unsupported {
                    what: format!(
                        "a block run before the probe or input wait at line {probe} has \
                         reported (on this machine its outcome is known once the board stops: \
                         give G38.x and M66 a line of their own, outside subroutines and loops)"
                    ),
                },
            ));
        }
        let first = out.len();
        let last_probe = self.interp.machine().probe;
        self.interp.block(block, out)?;
        let mut moves = out.split_off(first);
        let r = match self.inputs {
            Inputs::External => {
                if let Some(m) = moves
                    .iter()
                    .find(|m| matches!(m.kind, MoveKind::Io(IoCommand::Wait { .. })))
                {
                    Err(Error::new(
                        m.line,
                        1,
                        ErrorKind::Unsupported {
                            what: "input waits (M66) on a grbl board: grbl has no inputs kerf \
                                   can read"
                                .into(),
                        },
                    ))
                } else {
                    self.probe_pending = moves
                        .iter()
                        .find(|m| matches!(m.kind, MoveKind::Probe { .. }))
                        .map(|m| (m.line, last_probe.machine, last_probe.tripped));
                    Ok(())
                }
            }
            Inputs::Board { waits: false }
                if let Some(m) = moves
                    .iter()
                    .find(|m| matches!(m.kind, MoveKind::Io(IoCommand::Wait { .. }))) =>
            {
                Err(Error::new(
                    m.line,
                    1,
                    ErrorKind::Unsupported {
                        what: "input waits (M66) on this machine: its inputs are not read".into(),
                    },
                ))
            }
            Inputs::Board { .. } => {
                self.probe_pending = moves
                    .iter()
                    .find(|m| matches!(m.kind, MoveKind::Probe { .. }))
                    .map(|m| (m.line, last_probe.machine, last_probe.tripped));
                self.wait_pending = moves
                    .iter()
                    .find(|m| matches!(m.kind, MoveKind::Io(IoCommand::Wait { .. })))
                    .map(|m| m.line);
                Ok(())
            }
            Inputs::Sim(probe) => resolve(&mut moves, &mut self.interp, probe.as_ref()),
            Inputs::Unavailable => match moves.iter().find(|m| {
                matches!(
                    m.kind,
                    MoveKind::Probe { .. } | MoveKind::Io(IoCommand::Wait { .. })
                )
            }) {
                Some(m) => Err(Error::new(
                    m.line,
                    1,
                    ErrorKind::Unsupported {
                        what: "probing (G38.x) and input waits (M66) on this machine: \
                               it reports no inputs (on a kerf-link board, kerf run probes \
                               with the planned profile, the default)"
                            .into(),
                    },
                )),
                None => Ok(()),
            },
        };
        out.append(&mut moves);
        r
    }

    fn take_warnings(&mut self, out: &mut Vec<kerf_gcode::Warning>) {
        kerf_gcode::Machine::take_warnings(&mut self.interp, out)
    }

    fn parameter(&self, number: usize) -> Option<f64> {
        kerf_gcode::Machine::parameter(&self.interp, number)
    }

    fn set_parameter(&mut self, number: usize, value: f64) -> Result<bool, ErrorKind> {
        kerf_gcode::Machine::set_parameter(&mut self.interp, number, value)
    }

    fn named_parameter(&self, name: &str) -> Option<f64> {
        kerf_gcode::Machine::named_parameter(&self.interp, name)
    }

    fn ended(&self) -> bool {
        kerf_gcode::Machine::ended(&self.interp)
    }

    fn skip_deleted(&self) -> bool {
        kerf_gcode::Machine::skip_deleted(&self.interp)
    }

    fn finish(&mut self) -> Result<(), Error> {
        kerf_gcode::Machine::finish(&mut self.interp)
    }

    fn skipped_after_end(&mut self, line: u32, column: u32) {
        kerf_gcode::Machine::skipped_after_end(&mut self.interp, line, column)
    }

    fn enter_call(&mut self) {
        kerf_gcode::Machine::enter_call(&mut self.interp)
    }

    fn leave_call(&mut self, line: u32, out: &mut Vec<Move>) -> Result<(), ErrorKind> {
        kerf_gcode::Machine::leave_call(&mut self.interp, line, out)
    }
}
