//! kerf-gcode: G-code text in, canonical moves out. No IO.
//!
//! Modules:
//! - [`canonical`]: the canonical moves the interpreter emits, the spine of the
//!   whole pipeline (every later stage consumes these types).

pub mod canonical;
