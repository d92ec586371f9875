//! `kerf run --backend board` with the planned profile: the program as a
//! sequence of jobs on a kerf-link board, cut at every probe move (G38.x) and
//! input wait (M66), whose outcome the board gives (kerf-link version 2).
//!
//! The program thread interprets with `Inputs::Board`: after a line that
//! probes or waits it stops until told the outcome. The moves before it run
//! as one job (planned to rest at the probe's start); the probe move alone is
//! a job of its own with the board's probe armed from its first sample: the
//! board stops where its input trips (latching the sample, then stopping on
//! its own ramp) and says where. `#5061`-`#5070` and the position are set from
//! that, and the next job starts where the board came to rest. An M66 reads
//! the board's inputs (INPUT_REQ) until its condition or its Q timeout.
//! Nothing after a probe or a wait is interpreted, let alone streamed, before
//! its outcome is known.

use std::process::ExitCode;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use kerf_gcode::canonical::Position;
use kerf_gcode::{Input, IoCommand, Move, MoveKind, PathControl, WaitMode};
use kerf_link::{BoardBackend, ProbeMode, ProbeOutcome};
use kerf_rt::{Control, LoopConfig, MAX_AXES, Report};

use super::{Counted, STOPPED, summary};
use crate::run::{self, Failure, Outcome};

/// How often an M66 wait reads the board's inputs.
const INPUT_POLL: Duration = Duration::from_millis(10);

/// What ends a piece of the program, from the reader thread.
enum PieceEnd {
    /// The program ended (the machine state it left).
    End(Box<kerf_gcode::MachineState>),
    /// A probe move or an input wait: the machine resolves it.
    Resolve(Move),
    /// The program thread failed (the file changed since pass 1, IO).
    Error(String),
}

/// Everything the piece runner needs from `run_inner`.
pub(super) struct BoardRun<'a> {
    pub setup: &'a mut run::Setup,
    pub program: &'a str,
    pub port: String,
    pub start_mm: [f64; MAX_AXES],
    pub loop_cfg: LoopConfig,
    pub control: &'a Control,
    pub pulled: std::sync::Arc<std::sync::atomic::AtomicU64>,
    pub total_samples: u64,
    pub smoothing_line: String,
}

/// The configured axes' slots in a `Position` (sample order).
fn slots(config: &kerf_config::Config) -> Vec<usize> {
    config.axis_indices()
}

fn to_samples(p: &Position, slots: &[usize]) -> [f64; MAX_AXES] {
    let mut s = [0.0; MAX_AXES];
    for (slot, &i) in slots.iter().enumerate() {
        s[slot] = p.0[i];
    }
    s
}

fn from_samples(base: &Position, v: &[f64], slots: &[usize]) -> Position {
    let mut p = *base;
    for (slot, &i) in slots.iter().enumerate() {
        if let Some(x) = v.get(slot) {
            p.0[i] = *x;
        }
    }
    p
}

fn xyz(p: &Position) -> String {
    format!("X{:.4} Y{:.4} Z{:.4}", p.0[0], p.0[1], p.0[2])
}

pub(super) fn run(r: BoardRun<'_>) -> Result<ExitCode, Failure> {
    let config = r.setup.config.clone();
    let slots = slots(&config);
    let mut cfg = config.clone();
    cfg.period_s = r.setup.period_s;
    cfg.interpolator = r.setup.interp;
    let mut board = BoardBackend::open(&r.port, &cfg).map_err(|e| Failure::Usage(e.to_string()))?;

    let (mut moves, outcomes) = run::ProgramMoves::open_resolving(r.setup)?;
    let (feeder_tx, feeder_rx) = mpsc::channel::<kerf_rt::planned::Feeder>();
    let (piece_tx, piece_rx) = mpsc::channel::<PieceEnd>();
    std::thread::Builder::new()
        .name("kerf-reader".into())
        .spawn(move || {
            'pieces: while let Ok(feeder) = feeder_rx.recv() {
                loop {
                    let m = match moves.next() {
                        None => {
                            let _ = piece_tx.send(PieceEnd::End(Box::new(moves.machine().clone())));
                            feeder.finish();
                            return;
                        }
                        Some(Err(e)) => {
                            let _ = piece_tx.send(PieceEnd::Error(e));
                            feeder.finish();
                            return;
                        }
                        Some(Ok(m)) => m,
                    };
                    if matches!(
                        m.kind,
                        MoveKind::Probe { .. } | MoveKind::Io(IoCommand::Wait { .. })
                    ) {
                        feeder.finish();
                        if piece_tx.send(PieceEnd::Resolve(m)).is_err() {
                            return;
                        }
                        continue 'pieces;
                    }
                    if !feeder.push_waiting(m) {
                        return;
                    }
                }
            }
        })
        .map_err(|e| Failure::Usage(format!("cannot start the reader: {e}")))?;

    let ui = super::Ui::start(r.control, r.pulled.clone(), r.total_samples);
    let mut start = r.start_mm;
    let mut jobs = 0usize;
    let result: Result<(Report, Option<kerf_gcode::MachineState>, Option<String>), Failure> =
        (|| {
            loop {
                // The moves up to the next probe or wait (or the end).
                let report = plan_job(
                    &cfg,
                    r.setup.verify,
                    start,
                    None,
                    &feeder_tx,
                    &r,
                    &mut board,
                )?;
                jobs += 1;
                if !report.outcome.is_completed() {
                    return Ok((report, None, None));
                }
                if let Some(last) = report.last {
                    start = last.pos_mm;
                }
                let end = piece_rx
                    .recv()
                    .map_err(|_| Failure::Usage("the program reader ended".into()))?;
                let m = match end {
                    PieceEnd::End(machine) => return Ok((report, Some(*machine), None)),
                    PieceEnd::Error(e) => return Err(Failure::Usage(e)),
                    PieceEnd::Resolve(m) => m,
                };
                eprintln!(
                    "kerf run: {}: job {jobs} (to line {}): {}",
                    r.program,
                    m.line,
                    summary(&report).trim_end().replace('\n', "; ")
                );
                match m.kind {
                    MoveKind::Probe {
                        geometry,
                        feed_mm_s,
                        mode,
                    } => {
                        let name = match (mode.toward, mode.error_if_no_contact) {
                            (true, true) => "G38.2",
                            (true, false) => "G38.3",
                            (false, true) => "G38.4",
                            (false, false) => "G38.5",
                        };
                        let line = m.line;
                        let from = geometry.from;
                        let probe = Move {
                            line,
                            kind: MoveKind::Line {
                                geometry,
                                feed_mm_s,
                                path: PathControl::ExactStop,
                            },
                        };
                        start = to_samples(&from, &slots);
                        board.arm_probe_next(if mode.toward {
                            ProbeMode::Contact
                        } else {
                            ProbeMode::Loss
                        });
                        let report = plan_job(
                            &cfg,
                            r.setup.verify,
                            start,
                            Some(probe),
                            &feeder_tx,
                            &r,
                            &mut board,
                        )?;
                        jobs += 1;
                        if !report.outcome.is_completed() {
                            return Ok((report, None, None));
                        }
                        let p = board.probe_outcome().ok_or_else(|| {
                            Failure::Stopped(format!(
                                "{}:{line}: {name}: the board gave no probe outcome",
                                r.program
                            ))
                        })?;
                        let trip = from_samples(&from, p.trip.as_slice(), &slots);
                        let rest = from_samples(&from, p.rest.as_slice(), &slots);
                        start = to_samples(&rest, &slots);
                        let failed = |why: String| {
                            Some(format!(
                                "{}:{line}: {name} failed: {why}; the machine stopped at {} \
                                 (machine coordinates) and nothing after the probe ran",
                                r.program,
                                xyz(&rest)
                            ))
                        };
                        match p.outcome {
                            ProbeOutcome::Tripped => {
                                crate::report!(
                                    "kerf run: {}:{line}: {name}: the probe tripped at {} (machine \
                                     coordinates), the board stopped at {}; going on from there",
                                    r.program,
                                    xyz(&trip),
                                    xyz(&rest)
                                );
                                outcomes
                                    .send(Outcome::Probe {
                                        trip: Some(trip),
                                        rest,
                                    })
                                    .map_err(|_| {
                                        Failure::Usage("the program reader ended".into())
                                    })?;
                            }
                            ProbeOutcome::NotTripped if mode.error_if_no_contact => {
                                let m = failed(format!(
                                    "the move ended without the probe {}",
                                    if mode.toward {
                                        "touching"
                                    } else {
                                        "losing contact"
                                    }
                                ));
                                return Ok((report, None, m));
                            }
                            ProbeOutcome::NotTripped => {
                                crate::report!(
                                    "kerf run: {}:{line}: {name}: no contact (#5070 = 0); going on \
                                     from {}",
                                    r.program,
                                    xyz(&rest)
                                );
                                outcomes.send(Outcome::Probe { trip: None, rest }).map_err(
                                    |_| Failure::Usage("the program reader ended".into()),
                                )?;
                            }
                            ProbeOutcome::AlreadyTripped => {
                                let m = failed(if mode.toward {
                                    "the probe was already touching where the move starts".into()
                                } else {
                                    "the probe was not touching where the move starts".into()
                                });
                                return Ok((report, None, m));
                            }
                            o => {
                                let m = failed(format!("the board reported {o:?}"));
                                return Ok((report, None, m));
                            }
                        }
                    }
                    MoveKind::Io(IoCommand::Wait {
                        input,
                        mode,
                        timeout_s,
                    }) => {
                        let value = wait_input(&mut board, input, mode, timeout_s, r.control)
                            .map_err(|e| {
                                Failure::Stopped(format!("{}:{}: M66: {e}", r.program, m.line))
                            })?;
                        crate::report!(
                            "kerf run: {}:{}: M66: {} (#5399 = {value})",
                            r.program,
                            m.line,
                            if value == -1.0 && mode != WaitMode::Immediate {
                                "timed out".to_string()
                            } else {
                                "read the board's input".to_string()
                            }
                        );
                        outcomes
                            .send(Outcome::Input(value))
                            .map_err(|_| Failure::Usage("the program reader ended".into()))?;
                    }
                    _ => {}
                }
            }
        })();
    ui.stop();
    drop(feeder_tx);
    drop(outcomes);
    let (report, machine, failed) = result?;
    for w in &report.warnings {
        crate::report!("kerf run: warning: {w}");
    }
    let text = format!(
        "kerf run: {} on the kerf-link board (board), period {} s{}\n{}{}{}\n",
        r.program,
        r.setup.period_s,
        if jobs > 1 {
            format!(", {jobs} jobs (cut at the probes and input waits), the last:")
        } else {
            String::new()
        },
        summary(&report),
        r.smoothing_line,
        report.backend_summary,
    );
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        out.write_all(text.as_bytes())
            .and_then(|()| out.flush())
            .map_err(|e| Failure::Usage(format!("stdout: {e}")))?;
    }
    if let Some(m) = failed {
        crate::report!("kerf run: {m}");
        return Ok(ExitCode::from(1));
    }
    if report.outcome.is_completed() {
        if let Some(m) = machine {
            r.setup.save_state(&m)?;
        }
        Ok(ExitCode::SUCCESS)
    } else {
        Ok(ExitCode::from(STOPPED))
    }
}

/// Plans and runs one job from `start`: the reader's next piece, or the one
/// move given (a probe).
fn plan_job(
    cfg: &kerf_config::Config,
    verify: bool,
    start: [f64; MAX_AXES],
    only: Option<Move>,
    feeder_tx: &mpsc::Sender<kerf_rt::planned::Feeder>,
    r: &BoardRun<'_>,
    board: &mut BoardBackend,
) -> Result<Report, Failure> {
    let probing = only.is_some();
    let (feeder, mut planned) =
        kerf_rt::planned::channel(cfg, start).map_err(|e| Failure::Usage(e.to_string()))?;
    planned.set_verify(verify);
    match only {
        Some(m) => {
            feeder
                .try_push(m)
                .map_err(|_| Failure::Usage("the planner refused the probe move".into()))?;
            feeder.finish();
        }
        None => feeder_tx
            .send(feeder)
            .map_err(|_| Failure::Usage("the program reader ended".into()))?,
    }
    let source = Counted::new(planned, r.pulled.clone());
    let mut source: Box<dyn kerf_rt::MotionSource<Error = kerf_rt::BackendError>> = if probing {
        Box::new(kerf_link::UntilProbeDone {
            inner: source,
            board: board.control(),
        })
    } else {
        Box::new(source)
    };
    let rt_setup = kerf_rt::Setup {
        axes: r.setup.axes.clone(),
        period_s: r.setup.period_s,
        start_mm: start,
    };
    kerf_rt::run_job(&mut *source, board, &rt_setup, &r.loop_cfg, r.control)
        .map_err(|e| Failure::Usage(format!("{}: {e}", r.program)))
}

/// M66 on the board: reads its inputs (every 10 ms) until the mode's
/// condition holds or `timeout_s` has passed. The value for `#5399`: the
/// input's (0/1, or the analog value for L0), -1 on a timeout. Edges (L1, L2)
/// are seen between two reads 10 ms apart: a pulse shorter than that can be
/// missed.
fn wait_input(
    board: &mut BoardBackend,
    input: Input,
    mode: WaitMode,
    timeout_s: f64,
    control: &Control,
) -> Result<f64, String> {
    let read = |board: &mut BoardBackend| -> Result<f64, String> {
        let i = board.read_inputs().map_err(|e| e.to_string())?;
        match input {
            Input::Digital(n) => {
                if n >= u32::from(i.digital_count) {
                    return Err(format!(
                        "the board has {} digital inputs (P0 to P{}); P{n} is not one",
                        i.digital_count,
                        i.digital_count.saturating_sub(1)
                    ));
                }
                Ok(f64::from((i.digital >> n) & 1))
            }
            Input::Analog(n) => {
                if n >= u32::from(i.analog.n) {
                    return Err(format!(
                        "the board has {} analog inputs (E0 to E{}); E{n} is not one",
                        i.analog.n,
                        i.analog.n.saturating_sub(1)
                    ));
                }
                Ok(i.analog.v[n as usize])
            }
        }
    };
    let first = read(board)?;
    if mode == WaitMode::Immediate {
        return Ok(first);
    }
    if matches!(input, Input::Analog(_)) {
        return Err("an analog input (E) is read at once only (L0)".into());
    }
    let deadline = Instant::now() + Duration::from_secs_f64(timeout_s.clamp(0.0, 1e6));
    let mut prev = first;
    let mut now = first;
    loop {
        let met = match mode {
            WaitMode::High => now == 1.0,
            WaitMode::Low => now == 0.0,
            WaitMode::Rise => prev == 0.0 && now == 1.0,
            WaitMode::Fall => prev == 1.0 && now == 0.0,
            WaitMode::Immediate => true,
        };
        if met {
            return Ok(now);
        }
        if Instant::now() >= deadline {
            return Ok(-1.0);
        }
        let cmd = control.commands();
        if cmd.abort || cmd.emergency_stop {
            return Err("stopped by the operator while waiting for the input".into());
        }
        std::thread::sleep(INPUT_POLL.min(deadline.saturating_duration_since(Instant::now())));
        prev = now;
        now = read(board)?;
    }
}
