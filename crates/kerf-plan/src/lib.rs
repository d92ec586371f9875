//! kerf-plan: the feed planner.
//!
//! Moves come in one at a time; the planner turns them into a path of pieces
//! (lines, arcs, NURBS, corner blends) described along arc length by a window
//! of nodes, keeps the envelope of speeds it can still brake from, and
//! generates the jerk-limited tangential motion one sample period at a time.
//!
//! Modules:
//! - [`limits`]: the machine's limits and how each is shared between its uses.
//! - [`window`]: the look-ahead window of nodes and its envelope (backward pass).
//! - [`piece`]: pieces of path (a geometry over a parameter range) and their nodes.
//! - [`bezier`]: direct evaluation of the quintic blends, for their nodes.
//! - [`blend`]: corner blends (quintic Bézier within the corner tolerance).
//! - [`planner`]: moves in, one tangential state per period out; hold, override, abort.
//! - [`quintic`]: the exact final approach into a stop.
//! - [`speed`]: the speed limit at a point from the hard limits.
//! - [`generator`]: the per-period tangential motion generator.
//! - [`smooth`]: the path smoother: runs of short G1 moves become C2 curves
//!   within the path tolerance of the polyline, checked both ways.

pub mod bezier;
pub mod blend;
pub mod generator;
pub mod limits;
pub mod piece;
pub mod planner;
pub mod quintic;
pub mod smooth;
pub mod speed;
pub mod window;

pub use generator::{Generator, GeneratorStats};
pub use limits::{Limits, LimitsError, MIN_FEED_MM_S, Shares};
pub use piece::{Piece, PieceKind};
pub use planner::{Action, Output, PlanError, PlanMove, PlannedSample, Planner};
pub use quintic::Motion;
pub use smooth::{LineMap, LineMark, SmoothStats, Smoother, Smoothing};
pub use window::{Limit, Node, Window};
