//! kerf-rt: the end of the pipeline. Samples in, motion out.
//!
//! Modules:
//! - [`backend`]: the `Backend` trait every executor of samples implements, the
//!   `Sample` and `Event` types that travel to it.

pub mod backend;

pub use backend::{Backend, BackendError, Event, Pacing, Sample, Setup, MAX_AXES};
