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
    /// Well-formed but not a machine kerf can run: a value outside its range
    /// (`docs/config.md`), or values that contradict each other.
    #[error("{}{key} = {message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Invalid {
        /// The key's path: `realtime.lead_s`, `axis[2].max_accel_mm_s2`.
        key: String,
        /// Its line in the document (None for a key left at its default).
        line: Option<usize>,
        message: String,
    },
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
    /// The surface the simulated machine's probe touches (G38.x); none: the
    /// probe never trips.
    #[serde(default)]
    pub probe: Option<ProbeSurface>,
    #[serde(default)]
    pub gcode: Gcode,
    #[serde(default)]
    pub smoothing: Smoothing,
}

/// What the simulated probe touches, in machine coordinates of the tool tip
/// (the tool offset in effect taken off): the material below a plane, or a
/// box. Exactly one of the two.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSurface {
    /// Material wherever Z is at or below this height, mm.
    #[serde(default)]
    pub plane_z_mm: Option<f64>,
    /// Material inside this box: [[x, y, z] min, [x, y, z] max], mm.
    #[serde(default)]
    pub box_mm: Option<[[f64; 3]; 2]>,
}

impl ProbeSurface {
    /// The point is in the material (or on its surface).
    pub fn inside(&self, p: [f64; 3]) -> bool {
        if let Some(z) = self.plane_z_mm {
            return p[2] <= z;
        }
        if let Some([lo, hi]) = self.box_mm {
            return (0..3).all(|k| lo[k] <= p[k] && p[k] <= hi[k]);
        }
        false
    }

    /// Where along the straight move from `from` to `to` (0 .. 1) the probe
    /// input changes: it enters the material (`toward`, G38.2/G38.3) or
    /// leaves it (G38.4/G38.5). None if it does not before `to`.
    pub fn contact(&self, from: [f64; 3], to: [f64; 3], toward: bool) -> Option<f64> {
        let at = |t: f64| std::array::from_fn(|k| from[k] + t * (to[k] - from[k]));
        let changed = |t: f64| self.inside(at(t)) == toward;
        // Only a box may be crossed through (an entry on the way out again).
        if !changed(1.0) && toward && self.box_mm.is_none() {
            return None;
        }
        // The first change, by the exact crossings of the surfaces involved.
        let mut candidates: Vec<f64> = Vec::new();
        if let Some(z) = self.plane_z_mm {
            let d = to[2] - from[2];
            if d != 0.0 {
                candidates.push((z - from[2]) / d);
            }
        }
        if let Some([lo, hi]) = self.box_mm {
            for k in 0..3 {
                let d = to[k] - from[k];
                if d != 0.0 {
                    candidates.push((lo[k] - from[k]) / d);
                    candidates.push((hi[k] - from[k]) / d);
                }
            }
        }
        candidates.retain(|t| (0.0..=1.0).contains(t));
        candidates.sort_by(f64::total_cmp);
        for t in candidates {
            // Leaving: just past the boundary is outside.
            let probe = if toward { t } else { (t + 1e-9).min(1.0) };
            if changed(probe) {
                return Some(t);
            }
        }
        None
    }
}

/// The path smoother: runs of short G1 moves become one curvature-continuous
/// curve within a path tolerance of the programmed polyline.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Smoothing {
    /// Path tolerance of `G64` without P, mm (`G64 P` sets it in the
    /// program); 0 plans every move as programmed.
    pub tolerance_mm: f64,
    /// A vertex turning by more than this, degrees, is a real corner: the
    /// curve ends there and the planner blends the corner.
    pub corner_deg: f64,
    /// Longest G1 move that is smoothed, mm; a longer one stays a line.
    pub max_segment_mm: f64,
}

impl Default for Smoothing {
    fn default() -> Self {
        Self {
            tolerance_mm: 0.01,
            corner_deg: 30.0,
            max_segment_mm: 25.0,
        }
    }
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
    /// Backend the daemon drives: `"sim"` (default), `"board"` or `"grbl"`.
    pub backend: DaemonBackend,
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
            backend: DaemonBackend::Sim,
            client_timeout_s: 30.0,
        }
    }
}

/// The machine kerfd drives (`daemon.backend`); a name outside these is
/// refused when the configuration is read, with its line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DaemonBackend {
    /// The simulated machine in the daemon's process.
    Sim,
    /// A kerf-link motion board on `[board] port`.
    Board,
    /// A grbl 1.1 board on `[grbl] port`, drip-fed G-code.
    Grbl,
}

impl DaemonBackend {
    /// The name as the configuration writes it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Sim => "sim",
            Self::Board => "board",
            Self::Grbl => "grbl",
        }
    }
}

/// How a kerf-link board's positions travel (`board.positions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Positions {
    /// Integers of 2^-quantum_bits mm.
    Quantised,
    /// Every bit of the f64.
    Exact,
}

/// A kerf-link motion board.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Board {
    pub port: Option<String>,
    pub baud: u32,
    /// Seconds of motion the host keeps buffered on the board.
    pub lead_s: f64,
    /// How positions travel: `"quantised"` (integers of 2^-quantum_bits mm,
    /// fits a 115200-baud UART at 1 ms) or `"exact"` (every f64 bit: USB
    /// boards, ptys).
    pub positions: Positions,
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
            positions: Positions::Quantised,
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
        config.validate(text)?;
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

    /// Every value in its range (the table in `docs/config.md`), and the
    /// relations between values. `text` is the document the configuration
    /// came from, for the line of a refused key.
    fn validate(&self, text: &str) -> Result<(), ConfigError> {
        let c = Checker::new(text);
        c.range(&["period_s"], self.period_s, 1e-5, 0.1)?;
        c.range(&["chord_tolerance_mm"], self.chord_tolerance_mm, 1e-6, 10.0)?;
        c.range(
            &["corner_tolerance_mm"],
            self.corner_tolerance_mm,
            1e-6,
            10.0,
        )?;
        c.range(&["lookahead_moves"], self.lookahead_moves, 2, 100_000)?;
        if let Some(p) = &self.probe {
            match (p.plane_z_mm, p.box_mm) {
                (Some(z), None) if z.is_finite() && z.abs() <= 1e6 => {}
                (None, Some([lo, hi]))
                    if (0..3).all(|k| lo[k].is_finite() && hi[k].is_finite() && lo[k] <= hi[k]) => {
                }
                (Some(_), Some(_)) | (None, None) => {
                    return Err(c.invalid(&["probe"], "give plane_z_mm or box_mm (one of them)"));
                }
                _ => {
                    return Err(c.invalid(
                        &["probe"],
                        "plane_z_mm must be a number within 1e6, box_mm [[min x y z], [max x y z]] with min <= max",
                    ));
                }
            }
        }
        if self.axes.is_empty() {
            return Err(c.invalid(&["axis"], "no [[axis]] configured"));
        }
        for (i, a) in self.axes.iter().enumerate() {
            let at = |key: &'static str| [Key::Name("axis"), Key::Index(i), Key::Name(key)];
            let Some(pos) = AXIS_NAMES.iter().position(|n| *n == a.name) else {
                return Err(c.invalid_at(
                    &at("name"),
                    format!("'{}' is not one of x y z a b c", a.name),
                ));
            };
            if self.axes[..i].iter().any(|b| b.name == a.name) {
                return Err(c.invalid_at(
                    &at("name"),
                    format!("axis '{}' is configured twice", a.name),
                ));
            }
            if pos != i && i < 3 {
                return Err(c.invalid_at(
                    &at("name"),
                    format!(
                        "the first three axes must be x, y, z in that order; axis {} is '{}'",
                        i + 1,
                        a.name
                    ),
                ));
            }
            c.range_at(&at("max_velocity_mm_s"), a.max_velocity_mm_s, 1e-3, 1e5)?;
            c.range_at(&at("max_accel_mm_s2"), a.max_accel_mm_s2, 1e-2, 1e7)?;
            c.range_at(&at("max_jerk_mm_s3"), a.max_jerk_mm_s3, 1e-1, 1e10)?;
            c.range_at(&at("steps_per_mm"), a.steps_per_mm, 1e-3, 1e6)?;
            c.range_at(&at("max_step_rate_hz"), a.max_step_rate_hz, 1.0, 1e8)?;
            let [lo, hi] = a.travel_mm;
            for v in [lo, hi] {
                if !(v.is_finite() && v.abs() <= TRAVEL_LIMIT_MM) {
                    return Err(c.invalid_at(
                        &at("travel_mm"),
                        format!(
                            "[{lo}, {hi}]: each end must be within \u{b1}{TRAVEL_LIMIT_MM:e} mm"
                        ),
                    ));
                }
            }
            if lo >= hi {
                return Err(c.invalid_at(
                    &at("travel_mm"),
                    format!("[{lo}, {hi}] must be [min, max] with min < max"),
                ));
            }
            c.range_at(&at("home_mm"), a.home_mm, lo, hi)?;
        }
        if self.axes.len() < 3 {
            return Err(c.invalid(&["axis"], "kerf needs at least the x, y and z axes"));
        }
        let r = &self.realtime;
        c.range(&["realtime", "lead_s"], r.lead_s, 1e-3, 2.0)?;
        c.range(&["realtime", "fifo_priority"], r.fifo_priority, 0, 99)?;
        let s = &self.stepdir;
        c.range(&["stepdir", "min_pulse_s"], s.min_pulse_s, 1e-8, 1e-3)?;
        c.range(&["stepdir", "dir_setup_s"], s.dir_setup_s, 0.0, 1e-3)?;
        let d = &self.daemon;
        c.range(&["daemon", "max_connections"], d.max_connections, 1, 4096)?;
        c.range(
            &["daemon", "client_timeout_s"],
            d.client_timeout_s,
            1.0,
            86_400.0,
        )?;
        let b = &self.board;
        c.range(&["board", "baud"], b.baud, 300, 12_000_000)?;
        c.range(&["board", "lead_s"], b.lead_s, 0.01, 5.0)?;
        c.range(&["board", "quantum_bits"], b.quantum_bits, 0, 30)?;
        c.range(&["board", "watchdog_s"], b.watchdog_s, 0.01, 10.0)?;
        c.range(&["board", "timeout_s"], b.timeout_s, 0.05, 60.0)?;
        if b.timeout_s <= b.watchdog_s {
            return Err(c.invalid(
                &["board", "timeout_s"],
                format!(
                    "{} must exceed board.watchdog_s = {} (the board holds before the host gives it up)",
                    b.timeout_s, b.watchdog_s
                ),
            ));
        }
        let g = &self.grbl;
        c.range(&["grbl", "baud"], g.baud, 300, 12_000_000)?;
        c.range(&["grbl", "rx_buffer_bytes"], g.rx_buffer_bytes, 16, 65_536)?;
        c.range(
            &["grbl", "convert_tolerance_mm"],
            g.convert_tolerance_mm,
            1e-5,
            1.0,
        )?;
        c.range(
            &["gcode", "max_blocks"],
            self.gcode.max_blocks,
            *MAX_BLOCKS_RANGE.start(),
            *MAX_BLOCKS_RANGE.end(),
        )?;
        if let Some(d) = self
            .gcode
            .subroutine_path
            .iter()
            .find(|d| d.trim().is_empty())
        {
            return Err(c.invalid(
                &["gcode", "subroutine_path"],
                format!("holds an empty directory name {d:?}"),
            ));
        }
        let sm = &self.smoothing;
        c.range(&["smoothing", "tolerance_mm"], sm.tolerance_mm, 0.0, 1.0)?;
        c.range(&["smoothing", "corner_deg"], sm.corner_deg, 0.1, 179.0)?;
        c.range(
            &["smoothing", "max_segment_mm"],
            sm.max_segment_mm,
            1e-3,
            1000.0,
        )?;
        Ok(())
    }
}

/// Largest |travel| of an axis, mm (a kilometre).
pub const TRAVEL_LIMIT_MM: f64 = 1e6;

/// One step of a key's path in the document: a table key or an array index
/// (`[[axis]]` tables).
#[derive(Debug, Clone, Copy)]
enum Key<'a> {
    Name(&'a str),
    Index(usize),
}

/// Checks values against their ranges and names a refused key with its line.
///
/// To give a new key a range, add one line to [`Config::validate`]:
/// `c.range(&["table", "key"], self.table.key, MIN, MAX)?;` (both ends
/// included; NaN is never in range), and the range to `docs/config.md`.
struct Checker<'a> {
    text: &'a str,
    /// The document with spans (None if it does not parse again, which
    /// cannot happen after serde read it).
    doc: Option<toml::Spanned<toml::de::DeTable<'a>>>,
}

impl<'a> Checker<'a> {
    fn new(text: &'a str) -> Self {
        Self {
            text,
            doc: toml::de::DeTable::parse(text).ok(),
        }
    }

    fn range<T>(&self, key: &[&str], value: T, min: T, max: T) -> Result<(), ConfigError>
    where
        T: PartialOrd + std::fmt::Display + Copy,
    {
        let path: Vec<Key<'_>> = key.iter().map(|k| Key::Name(k)).collect();
        self.range_at(&path, value, min, max)
    }

    fn range_at<T>(&self, key: &[Key<'_>], value: T, min: T, max: T) -> Result<(), ConfigError>
    where
        T: PartialOrd + std::fmt::Display + Copy,
    {
        if min <= value && value <= max {
            return Ok(());
        }
        Err(self.invalid_at(key, format!("{value} is outside {min} ..= {max}")))
    }

    fn invalid(&self, key: &[&str], message: impl Into<String>) -> ConfigError {
        let path: Vec<Key<'_>> = key.iter().map(|k| Key::Name(k)).collect();
        self.invalid_at(&path, message.into())
    }

    fn invalid_at(&self, key: &[Key<'_>], message: String) -> ConfigError {
        ConfigError::Invalid {
            key: self.describe(key),
            line: self.line_of(key),
            message,
        }
    }

    /// `realtime.lead_s`, `axis[2].max_accel_mm_s2` (the second `[[axis]]`).
    fn describe(&self, key: &[Key<'_>]) -> String {
        let mut out = String::new();
        for k in key {
            match k {
                Key::Name(n) => {
                    if !out.is_empty() {
                        out.push('.');
                    }
                    out.push_str(n);
                }
                Key::Index(i) => out.push_str(&format!("[{}]", i + 1)),
            }
        }
        out
    }

    /// The line (from 1) of the key, or of the deepest table of its path
    /// that the document has (a key left at its default has none of its own).
    fn line_of(&self, key: &[Key<'_>]) -> Option<usize> {
        let doc = self.doc.as_ref()?;
        let mut span = None;
        let mut table = Some(doc.get_ref());
        let mut array: Option<&toml::de::DeArray<'_>> = None;
        for k in key {
            let value = match (k, table, array) {
                (Key::Name(n), Some(t), _) => match t.get_key_value(*n) {
                    Some((name, v)) => {
                        span = Some(name.span());
                        v
                    }
                    None => break,
                },
                (Key::Index(i), _, Some(a)) => match a.get(*i) {
                    Some(v) => {
                        span = Some(v.span());
                        v
                    }
                    None => break,
                },
                _ => break,
            };
            table = value.get_ref().as_table();
            array = value.get_ref().as_array();
        }
        let start = span?.start.min(self.text.len());
        Some(
            1 + self.text.as_bytes()[..start]
                .iter()
                .filter(|&&b| b == b'\n')
                .count(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probe_touches_the_plane_and_the_box() {
        let plane = ProbeSurface {
            plane_z_mm: Some(-5.0),
            box_mm: None,
        };
        assert_eq!(
            plane.contact([0.0, 0.0, 10.0], [0.0, 0.0, -10.0], true),
            Some(0.75)
        );
        assert_eq!(plane.contact([0.0, 0.0, 10.0], [0.0, 0.0, 0.0], true), None);
        // Away: from inside the material up.
        assert_eq!(
            plane.contact([0.0, 0.0, -6.0], [0.0, 0.0, 4.0], false),
            Some(0.1)
        );
        let b = ProbeSurface {
            plane_z_mm: None,
            box_mm: Some([[0.0, 0.0, -10.0], [10.0, 10.0, 0.0]]),
        };
        // Across the box: entering its side.
        let t = b
            .contact([-10.0, 5.0, -5.0], [20.0, 5.0, -5.0], true)
            .unwrap();
        assert!((t - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(
            b.contact([-10.0, 20.0, -5.0], [20.0, 20.0, -5.0], true),
            None
        );
        let toml = "[[axis]]\nname = \"x\"\ntravel_mm = [0, 1]\nmax_velocity_mm_s = 1\nmax_accel_mm_s2 = 1\nmax_jerk_mm_s3 = 1\n[probe]\nplane_z_mm = -1\nbox_mm = [[0,0,0],[1,1,1]]\n";
        assert!(Config::parse(toml).is_err());
    }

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

    /// Each value out of range is refused with the key's path and its line.
    #[test]
    fn values_out_of_range_name_the_key_and_its_line() {
        let shipped = include_str!("../../../config/kerf.toml");
        let line_of =
            |text: &str, needle: &str| 1 + text[..text.find(needle).unwrap()].matches('\n').count();
        let cases: &[(&str, &str, &str)] = &[
            ("lead_s = 0.05", "lead_s = 1e9", "realtime.lead_s"),
            (
                "lookahead_moves = 2000",
                "lookahead_moves = 9223372036854775807",
                "lookahead_moves",
            ),
            (
                "lookahead_moves = 2000",
                "lookahead_moves = 1",
                "lookahead_moves",
            ),
            (
                "fifo_priority = 80",
                "fifo_priority = 200",
                "realtime.fifo_priority",
            ),
            (
                "fifo_priority = 80",
                "fifo_priority = -1",
                "realtime.fifo_priority",
            ),
            (
                "max_connections = 32",
                "max_connections = 0",
                "daemon.max_connections",
            ),
            (
                "client_timeout_s = 30.0",
                "client_timeout_s = 0",
                "daemon.client_timeout_s",
            ),
            (
                "client_timeout_s = 30.0",
                "client_timeout_s = nan",
                "daemon.client_timeout_s",
            ),
            ("period_s = 0.001", "period_s = 0.5", "period_s"),
            (
                "max_accel_mm_s2 = 1000.0",
                "max_accel_mm_s2 = -1.0",
                "axis[3].max_accel_mm_s2",
            ),
            (
                "max_jerk_mm_s3 = 50000.0",
                "max_jerk_mm_s3 = inf",
                "axis[1].max_jerk_mm_s3",
            ),
            ("home_mm = 0.0", "home_mm = 500.0", "axis[1].home_mm"),
            (
                "quantum_bits = 16",
                "quantum_bits = 31",
                "board.quantum_bits",
            ),
            ("timeout_s = 1.0", "timeout_s = 0.2", "board.timeout_s"),
            (
                "rx_buffer_bytes = 128",
                "rx_buffer_bytes = 0",
                "grbl.rx_buffer_bytes",
            ),
        ];
        for (from, to, key) in cases {
            let text = shipped.replacen(from, to, 1);
            assert_ne!(text, shipped, "{from} is in the shipped config");
            let err = Config::parse(&text).expect_err(to);
            let line = line_of(&text, to);
            match &err {
                ConfigError::Invalid {
                    key: k, line: l, ..
                } => {
                    assert_eq!(k, key, "{to}: {err}");
                    assert_eq!(*l, Some(line), "{to}: {err}");
                }
                ConfigError::Toml(_) => panic!("{to}: refused by TOML, not by range: {err}"),
            }
            let text = err.to_string();
            assert!(
                text.starts_with(&format!("line {line}: {key} = ")),
                "{text}"
            );
        }
    }

    #[test]
    fn a_name_outside_its_enum_is_refused_at_its_line_with_the_names_allowed() {
        let shipped = include_str!("../../../config/kerf.toml");
        for (from, to, allowed) in [
            (
                "backend = \"sim\"",
                "backend = \"simulator\"",
                "`sim`, `board`",
            ),
            (
                "positions = \"quantised\"",
                "positions = \"exactly\"",
                "`quantised`",
            ),
        ] {
            let text = shipped.replacen(from, to, 1);
            assert_ne!(text, shipped, "{from} is in the shipped config");
            let line = text.lines().position(|l| l.contains(to)).unwrap() + 1;
            let err = Config::parse(&text).expect_err(to).to_string();
            assert!(err.contains(&format!("line {line}")), "{to}: {err}");
            assert!(err.contains(allowed), "{to}: {err}");
        }
        let c = Config::builtin();
        assert_eq!(c.daemon.backend, DaemonBackend::Sim);
        assert_eq!(c.board.positions, Positions::Quantised);
    }

    #[test]
    fn a_default_out_of_its_relation_names_the_table() {
        // watchdog_s left at its default 0.25; timeout_s below it.
        let text = format!("{}\n", include_str!("../../../config/kerf.toml"))
            .replacen("timeout_s = 1.0", "", 1)
            .replacen("watchdog_s = 0.25", "watchdog_s = 2.0", 1);
        let err = Config::parse(&text).unwrap_err().to_string();
        assert!(err.contains("board.timeout_s"), "{err}");
    }

    #[test]
    fn smoothing_keys_are_checked() {
        let c = Config::builtin();
        assert_eq!(c.smoothing, Smoothing::default());
        let base = include_str!("../../../config/kerf.toml");
        for (from, to) in [
            ("\ntolerance_mm = 0.01", "\ntolerance_mm = -1"),
            ("\ntolerance_mm = 0.01", "\ntolerance_mm = 2.0"),
            ("corner_deg = 30.0", "corner_deg = 180.0"),
            ("corner_deg = 30.0", "corner_deg = 0.0"),
            ("max_segment_mm = 25.0", "max_segment_mm = 0.0"),
        ] {
            assert!(base.contains(from), "{from}");
            let text = base.replace(from, to);
            let err = Config::parse(&text).unwrap_err().to_string();
            assert!(err.contains("smoothing."), "{err}");
        }
        let off = base.replace("\ntolerance_mm = 0.01", "\ntolerance_mm = 0");
        assert_eq!(Config::parse(&off).unwrap().smoothing.tolerance_mm, 0.0);
    }

    #[test]
    fn axes_must_start_x_y_z() {
        let text =
            include_str!("../../../config/kerf.toml").replacen("name = \"x\"", "name = \"b\"", 1);
        assert!(Config::parse(&text).is_err());
    }
}
