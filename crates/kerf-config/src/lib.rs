//! kerf-config: the machine configuration.
//!
//! One TOML document describes the machine: its axes and their limits, the
//! sample period, the tolerances, the interpolator, the look-ahead, and the
//! settings of the realtime loop, the daemon and the serial boards. Unknown keys
//! are refused with the key's name and position. This crate parses text; reading
//! the file is the caller's business (only binaries do IO).
//!
//! `config/kerf.toml` is the shipped default, `docs/config.md` the reference.

use serde::{Deserialize, Serialize};

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// TOML syntax, an unknown key, or a value of the wrong type; the message
    /// names the key and the line and column.
    #[error("{0}")]
    Toml(#[from] toml::de::Error),
    /// Well-formed but not a machine kerf can run.
    #[error("{0}")]
    Invalid(String),
}

/// The whole machine configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// The sample period of the realtime loop and the interpolators, in seconds.
    #[serde(default = "defaults::period_s")]
    pub period_s: f64,
    /// The interpolator used by `kerf run` unless `--interp` says otherwise.
    #[serde(default)]
    pub interpolator: Interpolator,
    /// Largest distance, in mm, between the straight chord of one period and the
    /// programmed curve; the planner lowers the feed where the curve is tight.
    #[serde(default = "defaults::chord_tolerance_mm")]
    pub chord_tolerance_mm: f64,
    /// Largest distance, in mm, the path may leave the programmed corner when it
    /// blends two moves (G64 P in the program overrides it).
    #[serde(default = "defaults::corner_tolerance_mm")]
    pub corner_tolerance_mm: f64,
    /// How many moves the planner looks ahead.
    #[serde(default = "defaults::lookahead_moves")]
    pub lookahead_moves: usize,
    /// The machine's axes, in output order (X Y Z first).
    #[serde(rename = "axis")]
    pub axes: Vec<AxisConfig>,
    #[serde(default)]
    pub realtime: Realtime,
    #[serde(default)]
    pub stepdir: StepDir,
    #[serde(default)]
    pub daemon: Daemon,
    #[serde(default)]
    pub board: Board,
    #[serde(default)]
    pub grbl: Grbl,
    #[serde(default)]
    pub gcode: Gcode,
}

/// The interpolator: how the next curve parameter is found for a step length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Interpolator {
    FirstOrder,
    SecondOrder,
    SpeedControlled,
    #[default]
    Exact,
}

impl Interpolator {
    pub const ALL: [Interpolator; 4] = [
        Interpolator::FirstOrder,
        Interpolator::SecondOrder,
        Interpolator::SpeedControlled,
        Interpolator::Exact,
    ];
    pub fn name(self) -> &'static str {
        match self {
            Interpolator::FirstOrder => "first-order",
            Interpolator::SecondOrder => "second-order",
            Interpolator::SpeedControlled => "speed-controlled",
            Interpolator::Exact => "exact",
        }
    }
}

impl std::str::FromStr for Interpolator {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Interpolator::ALL.into_iter().find(|i| i.name() == s).ok_or_else(|| {
            format!("unknown interpolator '{s}' (first-order, second-order, speed-controlled, exact)")
        })
    }
}

/// One axis of the machine.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisConfig {
    /// x, y, z, a, b or c.
    pub name: String,
    /// Soft travel limits [min, max] in machine coordinates, mm.
    pub travel_mm: [f64; 2],
    pub max_velocity_mm_s: f64,
    pub max_accel_mm_s2: f64,
    pub max_jerk_mm_s3: f64,
    pub steps_per_mm: f64,
    /// Highest step rate the drive takes, steps per second.
    #[serde(default = "defaults::max_step_rate_hz")]
    pub max_step_rate_hz: f64,
    /// Where `$H` (homing on the simulated machine) puts the axis, mm.
    #[serde(default)]
    pub home_mm: f64,
}

/// The realtime loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Realtime {
    /// How far, in seconds of motion, the planner runs ahead of the loop.
    pub lead_s: f64,
    /// Ask for SCHED_FIFO at this priority (1-99); 0 leaves the scheduler alone.
    pub fifo_priority: i32,
    /// Lock the process's memory (mlockall) so a page fault never stalls the loop.
    pub lock_memory: bool,
}

impl Default for Realtime {
    fn default() -> Self {
        Self {
            lead_s: 0.05,
            fifo_priority: 80,
            lock_memory: true,
        }
    }
}

/// Step/dir generation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StepDir {
    /// Shortest step pulse (high time, and low time between pulses), seconds.
    pub min_pulse_s: f64,
    /// Setup time from a direction change to the next step edge, seconds.
    pub dir_setup_s: f64,
}

impl Default for StepDir {
    fn default() -> Self {
        Self {
            min_pulse_s: 2e-6,
            dir_setup_s: 1e-6,
        }
    }
}

/// kerfd.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Daemon {
    /// Where kerfd listens (grbl 1.1 over TCP).
    pub listen: String,
    /// A non-loopback `listen` address is refused unless this is true: the grbl
    /// protocol has no authentication.
    pub allow_remote: bool,
    pub max_connections: usize,
    /// Also serve the protocol on a pseudo-terminal, linked at this path.
    pub pty_link: Option<String>,
    /// Backend the daemon drives: "sim" (default), "board" or "grbl".
    pub backend: String,
    /// Seconds without a byte from the streaming client before kerfd holds the
    /// machine (TCP keepalive catches a dead peer too).
    pub client_timeout_s: f64,
}

impl Default for Daemon {
    fn default() -> Self {
        Self {
            listen: "127.0.0.1:2323".into(),
            allow_remote: false,
            max_connections: 32,
            pty_link: None,
            backend: "sim".into(),
            client_timeout_s: 30.0,
        }
    }
}

/// A kerf-link motion board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Board {
    pub port: Option<String>,
    pub baud: u32,
    /// Seconds of motion the host keeps buffered on the board.
    pub lead_s: f64,
    /// How positions travel: "quantised" (integers of 2^-quantum_bits mm, fits
    /// a 115200-baud UART at 1 ms) or "exact" (every f64 bit: USB boards, ptys).
    pub positions: String,
    /// Quantised positions are multiples of 2^-quantum_bits mm (0..=30).
    pub quantum_bits: u8,
    /// The board holds on the path after this long without a frame from the host.
    pub watchdog_s: f64,
    /// The host gives the board up (job on hold) after this long without a frame.
    pub timeout_s: f64,
}

impl Default for Board {
    fn default() -> Self {
        Self {
            port: None,
            baud: 115_200,
            lead_s: 0.2,
            positions: "quantised".into(),
            quantum_bits: 16,
            watchdog_s: 0.25,
            timeout_s: 1.0,
        }
    }
}

/// A grbl 1.1 board driven by drip-feeding G-code.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Grbl {
    pub port: Option<String>,
    pub baud: u32,
    /// The board's serial receive buffer, bytes (grbl: 128).
    pub rx_buffer_bytes: usize,
    /// Largest deviation, mm, of the G1/G2/G3 blocks kerf emits for a curve grbl
    /// does not know (NURBS).
    pub convert_tolerance_mm: f64,
}

impl Default for Grbl {
    fn default() -> Self {
        Self {
            port: None,
            baud: 115_200,
            rx_buffer_bytes: 128,
            convert_tolerance_mm: 0.005,
        }
    }
}

/// The G-code language: subroutine files and the executed-block limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gcode {
    /// Most blocks one top-level statement of a program may execute inside
    /// its loops and subroutine calls; past it the statement stops with an
    /// error at the loop (an endless loop).
    #[serde(default = "defaults::max_blocks")]
    pub max_blocks: u64,
    /// Directories searched, in order, for the file of a subroutine called by
    /// `o<name> call` (`name.ngc`, `123.ngc` for `o123`); a relative one is
    /// relative to the configuration file's directory. The program's own
    /// directory is searched after them.
    #[serde(default)]
    pub subroutine_path: Vec<String>,
}

impl Default for Gcode {
    fn default() -> Self {
        Self {
            max_blocks: defaults::max_blocks(),
            subroutine_path: Vec::new(),
        }
    }
}

/// Range of `gcode.max_blocks`.
pub const MAX_BLOCKS_RANGE: std::ops::RangeInclusive<u64> = 1..=1_000_000_000_000;

mod defaults {
    pub fn max_blocks() -> u64 {
        10_000_000
    }
    pub fn period_s() -> f64 {
        0.001
    }
    pub fn chord_tolerance_mm() -> f64 {
        0.001
    }
    pub fn corner_tolerance_mm() -> f64 {
        0.01
    }
    pub fn lookahead_moves() -> usize {
        2000
    }
    pub fn max_step_rate_hz() -> f64 {
        250_000.0
    }
}

const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "a", "b", "c"];

impl Config {
    /// Parses and validates a configuration document.
    pub fn parse(text: &str) -> Result<Self, ConfigError> {
        let config: Config = toml::from_str(text)?;
        config.validate()?;
        Ok(config)
    }

    /// The built-in machine: `config/kerf.toml` as shipped.
    pub fn builtin() -> Self {
        Self::parse(include_str!("../../../config/kerf.toml")).expect("the shipped config is valid")
    }

    /// Index into kerf's X Y Z A B C order of each configured axis.
    pub fn axis_indices(&self) -> Vec<usize> {
        self.axes
            .iter()
            .map(|a| {
                AXIS_NAMES
                    .iter()
                    .position(|n| *n == a.name)
                    .unwrap_or(usize::MAX)
            })
            .collect()
    }

    fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: String| Err(ConfigError::Invalid(m));
        if !(self.period_s.is_finite() && self.period_s >= 1e-5 && self.period_s <= 0.1) {
            return bad(format!(
                "period_s = {} is outside 1e-5 .. 0.1 s",
                self.period_s
            ));
        }
        for (key, v) in [
            ("chord_tolerance_mm", self.chord_tolerance_mm),
            ("corner_tolerance_mm", self.corner_tolerance_mm),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(format!("{key} = {v} must be a positive number"));
            }
        }
        if self.lookahead_moves < 2 {
            return bad(format!(
                "lookahead_moves = {} must be at least 2",
                self.lookahead_moves
            ));
        }
        if self.axes.is_empty() {
            return bad("no [[axis]] configured".into());
        }
        for (i, a) in self.axes.iter().enumerate() {
            let Some(pos) = AXIS_NAMES.iter().position(|n| *n == a.name) else {
                return bad(format!(
                    "axis {}: name '{}' is not one of x y z a b c",
                    i + 1,
                    a.name
                ));
            };
            if self.axes[..i].iter().any(|b| b.name == a.name) {
                return bad(format!("axis '{}' is configured twice", a.name));
            }
            if pos != i && i < 3 {
                return bad(format!(
                    "the first three axes must be x, y, z in that order; axis {} is '{}'",
                    i + 1,
                    a.name
                ));
            }
            for (key, v) in [
                ("max_velocity_mm_s", a.max_velocity_mm_s),
                ("max_accel_mm_s2", a.max_accel_mm_s2),
                ("max_jerk_mm_s3", a.max_jerk_mm_s3),
                ("steps_per_mm", a.steps_per_mm),
                ("max_step_rate_hz", a.max_step_rate_hz),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return bad(format!(
                        "axis '{}': {key} = {v} must be a positive number",
                        a.name
                    ));
                }
            }
            let [lo, hi] = a.travel_mm;
            if !(lo.is_finite() && hi.is_finite() && lo < hi) {
                return bad(format!(
                    "axis '{}': travel_mm = [{lo}, {hi}] must be [min, max] with min < max",
                    a.name
                ));
            }
        }
        if self.axes.len() < 3 {
            return bad("kerf needs at least the x, y and z axes".into());
        }
        if !MAX_BLOCKS_RANGE.contains(&self.gcode.max_blocks) {
            return bad(format!(
                "gcode.max_blocks = {} is outside {} .. {}",
                self.gcode.max_blocks,
                MAX_BLOCKS_RANGE.start(),
                MAX_BLOCKS_RANGE.end()
            ));
        }
        if let Some(d) = self
            .gcode
            .subroutine_path
            .iter()
            .find(|d| d.trim().is_empty())
        {
            return bad(format!(
                "gcode.subroutine_path holds an empty directory name {d:?}"
            ));
        }
        if !(self.realtime.lead_s.is_finite() && self.realtime.lead_s > 0.0) {
            return bad(format!(
                "realtime.lead_s = {} must be positive",
                self.realtime.lead_s
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shipped_config_parses() {
        let c = Config::builtin();
        assert_eq!(c.axes.len(), 3);
        assert_eq!(c.axis_indices(), vec![0, 1, 2]);
    }

    #[test]
    fn unknown_key_is_named_with_its_position() {
        let text = include_str!("../../../config/kerf.toml").replace("period_s", "periood_s");
        let err = Config::parse(&text).unwrap_err().to_string();
        assert!(err.contains("periood_s"), "{err}");
        assert!(err.contains("line"), "{err}");
    }

    #[test]
    fn axes_must_start_x_y_z() {
        let text =
            include_str!("../../../config/kerf.toml").replacen("name = \"x\"", "name = \"b\"", 1);
        assert!(Config::parse(&text).is_err());
    }
}
