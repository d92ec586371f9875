//! Segments: what the sampler walks. For issue 3 they come straight from the
//! interpreter's canonical moves (the planner will produce them later).

use std::any::Any;

use kerf_gcode::canonical::{Move, MoveKind, Position};
use kerf_geom::{Arc, Geometry, Line, Nurbs, Path, Point};

use crate::InterpError;

/// The longest dwell kerf holds, seconds (24 h): `G4 P1e14` is refused, not
/// waited for (and a run's pre-check, which counts every period, stays
/// bounded).
pub const MAX_DWELL_S: f64 = 86_400.0;

/// The farthest a coordinate may be from the origin, mm (1 km): beyond it no
/// machine travels, and a move of 1e14 mm would take a pre-check, or a dry
/// run, longer than anyone waits.
pub const MAX_COORDINATE_MM: f64 = 1e6;

/// A path to move along at a feed.
#[derive(Debug, Clone, PartialEq)]
pub struct Motion<const D: usize> {
    pub path: Geometry<D>,
    /// The programmed feed, mm/s; for a rapid, the fastest path speed the
    /// axes' velocity limits allow on this line.
    pub feed_mm_s: f64,
    /// G0.
    pub rapid: bool,
}

/// One piece of the program for the sampler.
// A dwell is rare and small, a motion common: boxing the motion would cost an
// allocation per segment to save a few hundred bytes per dwell.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum SegmentKind<const D: usize> {
    Motion(Motion<D>),
    /// Hold the position (G4).
    Dwell {
        seconds: f64,
    },
}

/// A segment with the source line it came from (1-based).
#[derive(Debug, Clone, PartialEq)]
pub struct Segment<const D: usize> {
    pub line: u32,
    pub kind: SegmentKind<D>,
}

/// A motion of positive (and not NaN) length: others take no sample.
pub fn has_length<const D: usize>(motion: &Motion<D>) -> bool {
    let length = motion.path.length();
    length > 0.0 && length.is_finite()
}

/// Turns canonical moves into segments over the machine's `D` configured axes.
#[derive(Debug, Clone, PartialEq)]
pub struct MoveConverter<const D: usize> {
    /// For each output axis, its index in kerf's X Y Z A B C order.
    axes: [usize; D],
    /// Each output axis' velocity limit, mm/s (deg/s for rotary axes).
    max_velocity_mm_s: [f64; D],
}

impl<const D: usize> MoveConverter<D> {
    /// `axes[k]` is the X Y Z A B C index of output axis `k`; the first three
    /// must be X, Y, Z (as the configuration requires).
    pub fn new(axes: [usize; D], max_velocity_mm_s: [f64; D]) -> Result<Self, InterpError> {
        if D < 3 || axes[..3] != [0, 1, 2] || axes.iter().any(|&a| a >= 6) {
            return Err(InterpError::Axes { found: D });
        }
        if max_velocity_mm_s
            .iter()
            .any(|v| !(v.is_finite() && *v > 0.0))
        {
            return Err(InterpError::Axes { found: D });
        }
        Ok(Self {
            axes,
            max_velocity_mm_s,
        })
    }

    /// From the machine configuration, which must have exactly `D` axes.
    pub fn from_config(config: &kerf_config::Config) -> Result<Self, InterpError> {
        if config.axes.len() != D {
            return Err(InterpError::Axes {
                found: config.axes.len(),
            });
        }
        let idx = config.axis_indices();
        let axes = std::array::from_fn(|k| idx[k]);
        let vmax = std::array::from_fn(|k| config.axes[k].max_velocity_mm_s);
        Self::new(axes, vmax)
    }

    fn point(&self, p: &Position) -> Point<D> {
        Point::<D>::from_fn(|k, _| p.0[self.axes[k]])
    }

    /// Every axis a move changes must be configured.
    fn check_axes(&self, line: u32, from: &Position, to: &Position) -> Result<(), InterpError> {
        for (i, letter) in "XYZABC".chars().enumerate() {
            if from.0[i] != to.0[i] && !self.axes.contains(&i) {
                return Err(InterpError::AxisMissing { line, axis: letter });
            }
        }
        Ok(())
    }

    fn feed(line: u32, feed_mm_s: f64) -> Result<f64, InterpError> {
        if !(feed_mm_s.is_finite() && feed_mm_s > 0.0) {
            Err(InterpError::Feed { line, feed_mm_s })
        } else if feed_mm_s < kerf_plan::MIN_FEED_MM_S {
            Err(InterpError::FeedTooLow { line, feed_mm_s })
        } else {
            Ok(feed_mm_s)
        }
    }

    /// Every coordinate of `points` within ±[`MAX_COORDINATE_MM`].
    fn check_extent<'a>(
        line: u32,
        points: impl IntoIterator<Item = &'a Position>,
    ) -> Result<(), InterpError> {
        for p in points {
            for (i, &value) in p.0.iter().enumerate() {
                if value.is_nan() || value.abs() > MAX_COORDINATE_MM {
                    let axis = "XYZABC".chars().nth(i).unwrap_or('?');
                    return Err(InterpError::Coordinate { line, axis, value });
                }
            }
        }
        Ok(())
    }

    /// The fastest path speed along `delta` with no axis above its limit.
    fn rapid_feed(&self, delta: &Point<D>) -> f64 {
        let length = delta.norm();
        let mut v = f64::INFINITY;
        for k in 0..D {
            let d = delta[k].abs();
            if d > 0.0 {
                v = v.min(self.max_velocity_mm_s[k] * length / d);
            }
        }
        v
    }

    /// The segment for one move; `None` for moves that neither move the
    /// machine nor take time in a dry run (spindle, coolant, tool change,
    /// pause, program end) and for motions of zero length.
    pub fn convert(&self, mv: &Move) -> Result<Option<Segment<D>>, InterpError> {
        self.convert_owned(mv.clone())
    }

    /// As [`convert`](Self::convert), taking the move (no copy of a NURBS).
    pub fn convert_owned(&self, mv: Move) -> Result<Option<Segment<D>>, InterpError> {
        let line = mv.line;
        let motion = match mv.kind {
            MoveKind::Rapid(g) => {
                self.check_axes(line, &g.from, &g.to)?;
                Self::check_extent(line, [&g.from, &g.to])?;
                let path = Line::new(self.point(&g.from), self.point(&g.to));
                let feed_mm_s = self.rapid_feed(path.delta());
                Motion {
                    path: path.into(),
                    feed_mm_s,
                    rapid: true,
                }
            }
            MoveKind::Line {
                geometry: g,
                feed_mm_s,
                ..
            }
            | MoveKind::Probe {
                geometry: g,
                feed_mm_s,
                ..
            }
            | MoveKind::Tap {
                geometry: g,
                feed_mm_s,
                ..
            } => {
                self.check_axes(line, &g.from, &g.to)?;
                Self::check_extent(line, [&g.from, &g.to])?;
                let path = Line::new(self.point(&g.from), self.point(&g.to));
                if path.length() == 0.0 {
                    return Ok(None);
                }
                Motion {
                    path: path.into(),
                    feed_mm_s: Self::feed(line, feed_mm_s)?,
                    rapid: false,
                }
            }
            MoveKind::Arc {
                geometry: g,
                feed_mm_s,
                ..
            } => {
                self.check_axes(line, &g.from, &g.to)?;
                let (first, second, _) = g.plane.axes();
                // X Y Z are output axes 0 1 2.
                let center = [g.center[first], g.center[second]];
                // The arc's farthest reach: its centre plus its radius.
                let mut far = g.from;
                let radius = (g.from.0[first] - center[0])
                    .hypot(g.from.0[second] - center[1])
                    .max((g.to.0[first] - center[0]).hypot(g.to.0[second] - center[1]));
                far.0[first] = center[0].abs() + radius;
                far.0[second] = center[1].abs() + radius;
                Self::check_extent(line, [&g.from, &g.to, &far])?;
                let arc = Arc::new(
                    self.point(&g.from),
                    self.point(&g.to),
                    [first, second],
                    center,
                    g.clockwise,
                    g.extra_turns,
                )
                .ok_or(InterpError::Arc { line })?;
                Motion {
                    path: arc.into(),
                    feed_mm_s: Self::feed(line, feed_mm_s)?,
                    rapid: false,
                }
            }
            MoveKind::Nurbs {
                geometry: g,
                feed_mm_s,
                ..
            } => {
                self.check_axes(line, &g.from, &g.to)?;
                Self::check_extent(line, [&g.from, &g.to])?;
                for p in g.curve.points() {
                    let mut at = g.from;
                    at.0[..3].copy_from_slice(p.as_slice());
                    Self::check_extent(line, [&at])?;
                }
                let g = *g;
                let curve = self.nurbs(line, g.curve, &g.from)?;
                Motion {
                    path: curve.into(),
                    feed_mm_s: Self::feed(line, feed_mm_s)?,
                    rapid: false,
                }
            }
            MoveKind::Dwell { seconds } => {
                if !(seconds.is_finite() && seconds >= 0.0) {
                    return Err(InterpError::Dwell { line, seconds });
                }
                if seconds > MAX_DWELL_S {
                    return Err(InterpError::DwellTooLong { line, seconds });
                }
                return Ok(Some(Segment {
                    line,
                    kind: SegmentKind::Dwell { seconds },
                }));
            }
            MoveKind::Spindle(_)
            | MoveKind::Coolant { .. }
            | MoveKind::ToolChange { .. }
            | MoveKind::Pause { .. }
            | MoveKind::Io(_)
            | MoveKind::End => return Ok(None),
        };
        if !has_length(&motion) {
            return Ok(None);
        }
        Ok(Some(Segment {
            line,
            kind: SegmentKind::Motion(motion),
        }))
    }

    /// The X Y Z curve over the `D` output axes: the other axes stay at the
    /// move's start values.
    fn nurbs(&self, line: u32, curve: Nurbs<3>, from: &Position) -> Result<Nurbs<D>, InterpError> {
        let boxed: Box<dyn Any> = Box::new(curve);
        match boxed.downcast::<Nurbs<D>>() {
            Ok(same) => Ok(*same),
            Err(boxed) => {
                let Ok(curve) = boxed.downcast::<Nurbs<3>>() else {
                    unreachable!("the box holds the Nurbs<3> put in above")
                };
                let points = curve
                    .points()
                    .iter()
                    .map(|p| {
                        Point::<D>::from_fn(|k, _| {
                            if self.axes[k] < 3 {
                                p[self.axes[k]]
                            } else {
                                from.0[self.axes[k]]
                            }
                        })
                    })
                    .collect();
                Nurbs::new(
                    curve.degree(),
                    points,
                    curve.weights().to_vec(),
                    curve.knots().to_vec(),
                )
                .map_err(|source| InterpError::Nurbs { line, source })
            }
        }
    }
}
