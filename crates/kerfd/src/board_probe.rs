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
