//! kerf-geom: the geometry of a tool path, over every programmed axis.
//!
//! A path is a map from a parameter `u` in [`Path::domain`] to a point in `D`
//! dimensions (the machine's axes, X Y Z first). Every path gives its position
//! and first three derivatives with respect to `u`, its arc length and its
//! curvature. This crate does no IO and never panics on a value that passed its
//! validated constructors.
//!
//! Modules:
//! - [`nurbs`]: rational B-splines of any degree (Piegl & Tiller), the validated
//!   constructor and its errors.

pub mod nurbs;

pub use nurbs::{Nurbs, NurbsError};

/// A point or vector over `D` machine axes, in mm (degrees for rotary axes).
pub type Point<const D: usize> = nalgebra::SVector<f64, D>;
