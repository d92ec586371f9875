//! kerf-interp: from segments and a feed to one position per sample period.
//!
//! Modules:
//! - [`interpolator`]: the [`Interpolator`] trait (u_{i+1} from u_i and a
//!   step length L = V·Ts) and its four implementations: [`FirstOrder`]
//!   (thesis eq. 8), [`SecondOrder`] (eq. 9), [`SpeedControlled`] (Yeh & Hsu,
//!   section 5.6, with the cross product under the root) and [`Exact`] (the
//!   chord equation solved to machine precision); [`AnyInterpolator`] picks
//!   one at run time.
//! - [`segment`]: [`Segment`]s (a path with its feed, or a dwell, with the
//!   source line) and [`MoveConverter`], which turns `kerf_gcode` canonical
//!   moves into them over the machine's configured axes.
//! - [`feed`]: the [`FeedSource`] interface that gives each step's length, and
//!   the constant profile [`ConstantFeed`].
//! - [`metrics`]: finite-difference peaks and chord error of a sample stream.
//! - [`planned`]: the planned profile: moves through the planner
//!   (`kerf-plan`), sampled by an interpolator with the arc length closed-loop.
//! - [`sim_world`]: the simulated machine's probe surface and inputs: G38.x
//!   and M66 resolved before the planner.
//! - [`sampler`]: the [`Sampler`] iterator: samples at t = k·Ts, each
//!   segment ending exactly on its end point, joints sampled once.
//! - [`verify`]: the sample stream's checker (per-axis velocity,
//!   acceleration and jerk of the samples, the chord error measured on the
//!   curve, the distance to the programmed path), run by the planned sampler
//!   on every sample in debug builds and with `kerf run --verify`.

pub mod feed;
pub mod interpolator;
pub mod metrics;
pub mod planned;
pub mod sampler;
pub mod segment;
pub mod sim_world;
pub mod verify;

pub use feed::{ConstantFeed, FeedSource, StepReport};
pub use interpolator::{
    Advance, AnyInterpolator, Exact, FirstOrder, Interpolator, SecondOrder, SpeedControlled, State,
    Stats,
};
pub use planned::{PlannedItem, PlannedSampler};
pub use sampler::{Sample, Sampler, arc_from_chord};
pub use segment::{Motion, MoveConverter, Segment, SegmentKind};

/// Why moves could not be turned into segments.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum InterpError {
    #[error("line {line}: feed {feed_mm_s} mm/s is not a positive number")]
    Feed { line: u32, feed_mm_s: f64 },
    #[error(
        "line {line}: feed {feed_mm_s} mm/s ({} mm/min) is below the slowest kerf plans, {} mm/s ({} mm/min)",
        feed_mm_s * 60.0,
        kerf_plan::MIN_FEED_MM_S,
        kerf_plan::MIN_FEED_MM_S * 60.0
    )]
    FeedTooLow { line: u32, feed_mm_s: f64 },
    #[error("line {line}: dwell of {seconds} s is not a non-negative number")]
    Dwell { line: u32, seconds: f64 },
    #[error(
        "line {line}: dwell of {seconds} s is longer than the longest kerf holds, {max} s (24 h)",
        max = segment::MAX_DWELL_S
    )]
    DwellTooLong { line: u32, seconds: f64 },
    #[error(
        "line {line}: the move reaches {value} mm on axis {axis}, beyond the ±{max} mm (1 km) kerf plans for",
        max = segment::MAX_COORDINATE_MM
    )]
    Coordinate { line: u32, axis: char, value: f64 },
    #[error("line {line}: the arc's start or end point lies on its centre")]
    Arc { line: u32 },
    #[error("line {line}: the move changes axis {axis}, which the machine does not have")]
    AxisMissing { line: u32, axis: char },
    #[error("line {line}: {source}")]
    Nurbs {
        line: u32,
        source: kerf_geom::NurbsError,
    },
    /// The planner refused the move (`source` says why, and names the line
    /// itself where it knows it).
    #[error("{}", plan_text(*.line, .source))]
    Plan {
        line: u32,
        #[source]
        source: kerf_plan::PlanError,
    },
    #[error(
        "the machine must have 3 to 6 axes, X Y Z first, with positive velocity limits ({found} axes given)"
    )]
    Axes { found: usize },
    #[error("the machine configuration: {0}")]
    Limits(#[from] kerf_plan::LimitsError),
    #[error(
        "the sample stream broke its contract, a bug in kerf (please report it with the program): {0}"
    )]
    Verify(Box<verify::Violation>),
}

/// A refused move's message, the line said once: the planner's own errors
/// name it, except an abort's.
fn plan_text(line: u32, e: &kerf_plan::PlanError) -> String {
    match e {
        kerf_plan::PlanError::Aborted => format!("line {line}: {e}"),
        _ => e.to_string(),
    }
}
