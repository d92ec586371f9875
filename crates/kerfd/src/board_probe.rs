//! Probing on a kerf-link board (`daemon.backend = "board"`, kerf-link
//! version 2): a probe move is a job of its own, the board's probe armed
//! from its first sample. The board stops where its input trips (latching
//! that sample, then stopping on its own ramp) and reports both; the job
//! ends there, kerfd's position becomes where the board stopped, and the
//! machine sets `#5061`-`#5070` from the report before the line is answered
//! and the next one read (`machine.rs`, `Action::BoardProbe`).

use std::sync::{Arc, Mutex};

use kerf_config::Config;
use kerf_gcode::ProbeMode;
use kerf_link::wire::ProbeMsg;
use kerf_rt::{BackendError, Control, LoopConfig, MAX_AXES, Report, Setup, run_job};

/// The probe of a job on a kerf-link board, and where its outcome lands.
#[derive(Debug, Clone)]
pub(crate) struct BoardProbe {
    pub line: u32,
    pub code: &'static str,
    pub mode: ProbeMode,
    /// The board's PROBE report, once the job ended (None: it gave none).
    pub outcome: Arc<Mutex<Option<ProbeMsg>>>,
}

impl BoardProbe {
    pub fn new(line: u32, mode: ProbeMode) -> Self {
        Self {
            line,
            code: match (mode.toward, mode.error_if_no_contact) {
                (true, true) => "G38.2",
                (true, false) => "G38.3",
                (false, true) => "G38.4",
                (false, false) => "G38.5",
            },
            mode,
            outcome: Arc::new(Mutex::new(None)),
        }
    }

    pub fn outcome(&self) -> Option<ProbeMsg> {
        self.outcome.lock().ok().and_then(|o| *o)
    }
}

/// A job on the kerf-link board at `port` (opened for each job: a board
/// that went away is found again once it is back). With `probe`, the board's
/// probe is armed for the whole job, the job ends at the board's outcome and
/// the position where the board stopped is published.
pub(crate) fn run_board_job(
    port: &str,
    config: &Config,
    mut source: crate::motion::Source,
    setup: &Setup,
    loop_config: &LoopConfig,
    control: &Control,
    probe: Option<&BoardProbe>,
) -> Result<Report, BackendError> {
    let mut board = kerf_link::BoardBackend::open(port, config)
        .map_err(|e| BackendError::Other(format!("board {port}: {e}")))?;
    let Some(probe) = probe else {
        return run_job(&mut source, &mut board, setup, loop_config, control);
    };
    board.arm_probe_next(if probe.mode.toward {
        kerf_link::ProbeMode::Contact
    } else {
        kerf_link::ProbeMode::Loss
    });
    let mut source = kerf_link::UntilProbeDone {
        inner: source,
        board: board.control(),
    };
    let report = run_job(&mut source, &mut board, setup, loop_config, control)?;
    let outcome = board.probe_outcome();
    if let Ok(mut slot) = probe.outcome.lock() {
        *slot = outcome;
    }
    if let Some(p) = outcome {
        // The loop's last sample is where the host stopped sending; the
        // board stopped at its trip (and its ramp).
        let st = control.status();
        let mut pos_mm = st.pos_mm;
        pos_mm[..usize::from(p.rest.n).min(MAX_AXES)].copy_from_slice(p.rest.as_slice());
        control.publish_idle(&kerf_rt::Snapshot {
            t_s: st.t_s,
            pos_mm,
            vel_mm_s: [0.0; MAX_AXES],
            feed_mm_s: 0.0,
            line: st.line,
            spindle_rpm: st.spindle_rpm,
            mist: st.mist,
            flood: st.flood,
            tool: st.tool,
            digital_outputs: st.digital_outputs,
        });
    }
    Ok(report)
}

/// An M66 wait on a kerf-link board, polled by the machine (`Action::WaitInput`)
/// once the moves before it have run: the board's inputs are read (INPUT_REQ,
/// kerf-link version 2) every 10 ms until the condition holds or Q has passed.
pub(crate) struct InputWait {
    pub line: u32,
    input: kerf_gcode::Input,
    mode: kerf_gcode::WaitMode,
    timeout_s: f64,
    deadline: Option<std::time::Instant>,
    last_read: Option<std::time::Instant>,
    prev: Option<f64>,
    board: Option<kerf_link::BoardBackend>,
}

/// What a poll of an [`InputWait`] found.
pub(crate) enum WaitPoll {
    Pending,
    /// The value for `#5399` (-1: timed out).
    Done(f64),
    Failed(String),
}

/// How often a wait reads the board's inputs.
const INPUT_POLL: std::time::Duration = std::time::Duration::from_millis(10);

impl InputWait {
    pub fn new(
        line: u32,
        input: kerf_gcode::Input,
        mode: kerf_gcode::WaitMode,
        timeout_s: f64,
    ) -> Self {
        Self {
            line,
            input,
            mode,
            timeout_s,
            deadline: None,
            last_read: None,
            prev: None,
            board: None,
        }
    }

    /// Reads the input when due; bounded by the link's request timeouts.
    pub fn poll(&mut self, config: &Config) -> WaitPoll {
        use kerf_gcode::{Input, WaitMode};
        use std::time::{Duration, Instant};
        let now = Instant::now();
        if self.last_read.is_some_and(|t| now - t < INPUT_POLL) {
            return WaitPoll::Pending;
        }
        let deadline = *self
            .deadline
            .get_or_insert_with(|| now + Duration::from_secs_f64(self.timeout_s.clamp(0.0, 1e6)));
        if self.board.is_none() {
            let Some(port) = &config.board.port else {
                return WaitPoll::Failed("no [board] port".into());
            };
            match kerf_link::BoardBackend::open(port, config) {
                Ok(b) => self.board = Some(b),
                Err(e) => return WaitPoll::Failed(format!("board {port}: {e}")),
            }
        }
        let Some(board) = self.board.as_mut() else {
            return WaitPoll::Pending;
        };
        let inputs = match board.read_inputs() {
            Ok(i) => i,
            Err(e) => return WaitPoll::Failed(e.to_string()),
        };
        self.last_read = Some(Instant::now());
        let now_value = match self.input {
            Input::Digital(n) if n < u32::from(inputs.digital_count) => {
                f64::from((inputs.digital >> n) & 1)
            }
            Input::Analog(n) if n < u32::from(inputs.analog.n) => inputs.analog.v[n as usize],
            Input::Digital(n) => {
                return WaitPoll::Failed(format!(
                    "the board has {} digital inputs; P{n} is not one",
                    inputs.digital_count
                ));
            }
            Input::Analog(n) => {
                return WaitPoll::Failed(format!(
                    "the board has {} analog inputs; E{n} is not one",
                    inputs.analog.n
                ));
            }
        };
        if self.mode == WaitMode::Immediate {
            return WaitPoll::Done(now_value);
        }
        if matches!(self.input, Input::Analog(_)) {
            return WaitPoll::Failed("an analog input (E) is read at once only (L0)".into());
        }
        let prev = self.prev.replace(now_value);
        let met = match self.mode {
            WaitMode::High => now_value == 1.0,
            WaitMode::Low => now_value == 0.0,
            WaitMode::Rise => prev == Some(0.0) && now_value == 1.0,
            WaitMode::Fall => prev == Some(1.0) && now_value == 0.0,
            WaitMode::Immediate => true,
        };
        if met {
            WaitPoll::Done(now_value)
        } else if Instant::now() >= deadline {
            WaitPoll::Done(-1.0)
        } else {
            WaitPoll::Pending
        }
    }
}
