//! The machine limits the planner works to, and the shares of each limit it
//! hands to each use.

use kerf_config::Config;

/// Per-axis limits and tolerances for `D` axes.
#[derive(Debug, Clone, PartialEq)]
pub struct Limits<const D: usize> {
    pub period_s: f64,
    pub vel_mm_s: [f64; D],
    pub accel_mm_s2: [f64; D],
    pub jerk_mm_s3: [f64; D],
    /// Largest sagitta of one period's chord on the programmed curve, mm.
    pub chord_tolerance_mm: f64,
    /// Largest distance a blended corner may leave the programmed path, mm.
    pub corner_tolerance_mm: f64,
    pub shares: Shares,
}

/// How each limit is shared between its uses. A limit is never exceeded by the
/// sum of its shares; the numbers trade cycle time against robustness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shares {
    /// Fraction of each axis' acceleration the look-ahead envelope plans with.
    /// The generator may use up to `accel_generator`; the difference is what lets
    /// it recover when it rounds a corner of the envelope with finite jerk.
    pub accel_envelope: f64,
    /// Fraction of each axis' acceleration the generator ever commands.
    pub accel_generator: f64,
    /// Fraction of each axis' acceleration that centripetal acceleration may take
    /// at the velocity limit, so tangential acceleration always has some room.
    pub centripetal: f64,
    /// Fraction of each axis' jerk taken by the change of curvature, |dK/ds| v^3.
    pub jerk_curvature: f64,
    /// Fraction of each axis' jerk taken by the coupling term 3 |K| v |a|.
    pub jerk_coupling: f64,
    /// Fraction of each axis' jerk budget of one period allowed for a step in
    /// centripetal acceleration where the curvature jumps (a tangent but not
    /// curvature-continuous junction, or a knot of a degree-2 curve).
    pub curvature_jump: f64,
    /// Fraction of each axis' velocity the planner commands.
    pub velocity: f64,
}

impl Default for Shares {
    fn default() -> Self {
        Self {
            accel_envelope: 0.97,
            accel_generator: 0.995,
            centripetal: 0.95,
            jerk_curvature: 0.3,
            jerk_coupling: 0.3,
            curvature_jump: 0.5,
            velocity: 0.999,
        }
    }
}

/// Why limits could not be built from a configuration.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LimitsError {
    #[error("the planner is built for {expected} axes, the configuration has {found}")]
    AxisCount { expected: usize, found: usize },
    #[error("{what} is {value}; the planner plans for {min} to {max}")]
    Range {
        what: String,
        value: f64,
        min: f64,
        max: f64,
    },
}

/// The physical range the planner plans for, per quantity: (min, max). Beyond
/// them a value is refused rather than planned: a limit of 1e-300 would make
/// every move take longer than the universe is old (the loops are bounded by
/// the motion's length over its slowest speed), and 1e300 overflows the
/// arithmetic of the envelope. The configuration's own ranges
/// (`kerf-config`) should be these or narrower.
pub mod range {
    /// `period_s`, seconds (10 us to 100 ms).
    pub const PERIOD_S: (f64, f64) = (1e-5, 0.1);
    /// `max_velocity_mm_s` of an axis (the slowest feed, to 100 m/s).
    pub const VELOCITY_MM_S: (f64, f64) = (super::MIN_FEED_MM_S, 1e5);
    /// `max_accel_mm_s2` of an axis (1 mm/s² to about 1000 g).
    pub const ACCEL_MM_S2: (f64, f64) = (1.0, 1e7);
    /// `max_jerk_mm_s3` of an axis.
    pub const JERK_MM_S3: (f64, f64) = (1.0, 1e10);
    /// `chord_tolerance_mm` (1 nm to 10 mm).
    pub const CHORD_TOLERANCE_MM: (f64, f64) = (1e-6, 10.0);
    /// `corner_tolerance_mm` (0: exact stops at every corner).
    pub const CORNER_TOLERANCE_MM: (f64, f64) = (0.0, 10.0);
}

/// The slowest programmed feed the planner plans, mm/s (0.06 mm/min): a
/// slower one is refused (`F0.000001` would take 19 years for 10 mm).
pub const MIN_FEED_MM_S: f64 = 1e-3;

impl<const D: usize> Limits<D> {
    pub fn from_config(config: &Config) -> Result<Self, LimitsError> {
        if config.axes.len() != D {
            return Err(LimitsError::AxisCount {
                expected: D,
                found: config.axes.len(),
            });
        }
        let pick = |f: fn(&kerf_config::AxisConfig) -> f64| -> [f64; D] {
            std::array::from_fn(|i| f(&config.axes[i]))
        };
        let limits = Self {
            period_s: config.period_s,
            vel_mm_s: pick(|a| a.max_velocity_mm_s),
            accel_mm_s2: pick(|a| a.max_accel_mm_s2),
            jerk_mm_s3: pick(|a| a.max_jerk_mm_s3),
            chord_tolerance_mm: config.chord_tolerance_mm,
            corner_tolerance_mm: config.corner_tolerance_mm,
            shares: Shares::default(),
        };
        let names: Vec<&str> = config.axes.iter().map(|a| a.name.as_str()).collect();
        limits.validate(&names)?;
        Ok(limits)
    }

    /// Every value within the range the planner plans for ([`range`]);
    /// `names` name the axes in the error.
    pub fn validate(&self, names: &[&str]) -> Result<(), LimitsError> {
        let check = |what: String, value: f64, (min, max): (f64, f64)| {
            if value >= min && value <= max {
                Ok(())
            } else {
                Err(LimitsError::Range {
                    what,
                    value,
                    min,
                    max,
                })
            }
        };
        check("period_s".into(), self.period_s, range::PERIOD_S)?;
        for i in 0..D {
            let axis = names.get(i).copied().unwrap_or("?");
            check(
                format!("axis {axis} max_velocity_mm_s"),
                self.vel_mm_s[i],
                range::VELOCITY_MM_S,
            )?;
            check(
                format!("axis {axis} max_accel_mm_s2"),
                self.accel_mm_s2[i],
                range::ACCEL_MM_S2,
            )?;
            check(
                format!("axis {axis} max_jerk_mm_s3"),
                self.jerk_mm_s3[i],
                range::JERK_MM_S3,
            )?;
        }
        check(
            "chord_tolerance_mm".into(),
            self.chord_tolerance_mm,
            range::CHORD_TOLERANCE_MM,
        )?;
        check(
            "corner_tolerance_mm".into(),
            self.corner_tolerance_mm,
            range::CORNER_TOLERANCE_MM,
        )
    }

    /// The same limits on every axis (tests and benchmarks).
    pub fn uniform(period_s: f64, vel: f64, accel: f64, jerk: f64) -> Self {
        Self {
            period_s,
            vel_mm_s: [vel; D],
            accel_mm_s2: [accel; D],
            jerk_mm_s3: [jerk; D],
            chord_tolerance_mm: 0.001,
            corner_tolerance_mm: 0.01,
            shares: Shares::default(),
        }
    }

    /// The smallest acceleration of any axis: a tangential acceleration every
    /// direction can take.
    pub fn min_accel(&self) -> f64 {
        self.accel_mm_s2
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }

    pub fn min_jerk(&self) -> f64 {
        self.jerk_mm_s3
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}
