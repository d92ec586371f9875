//! The `dry-run` backend: every sample printed, as fast as possible.
//!
//! CSV: a header `t,x,y,z` (the configured axes), then one row per sample;
//! JSON lines: one object per sample, `{"t":..,"x":..,..}`. Every number is in
//! shortest round-trip form (ryu), so reading the text back gives the same
//! f64s. The writer is the caller's (stdout, a file): the backend does no IO of
//! its own choosing. Non-finite coordinates are refused (they have no CSV or
//! JSON form that reads back).

use std::io::Write;

use crate::backend::{Backend, BackendError, Event, Pacing, Sample, Setup};

/// Output format of the dry run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Format {
    #[default]
    Csv,
    Jsonl,
}

/// Writes samples as CSV or JSON lines.
pub struct DryRun {
    out: Box<dyn Write + Send>,
    format: Format,
    axes: Vec<String>,
    /// One row, reused.
    row: String,
    samples: u64,
}

impl DryRun {
    /// `out` should be buffered (a `BufWriter`) if it is a file or stdout.
    pub fn new(out: Box<dyn Write + Send>, format: Format) -> Self {
        Self {
            out,
            format,
            axes: Vec::new(),
            row: String::with_capacity(256),
            samples: 0,
        }
    }

    pub fn samples(&self) -> u64 {
        self.samples
    }
}

fn push_f64(row: &mut String, v: f64) {
    let mut b = ryu::Buffer::new();
    row.push_str(b.format_finite(v));
}

impl Backend for DryRun {
    fn name(&self) -> &'static str {
        "dry-run"
    }

    fn pacing(&self) -> Pacing {
        Pacing::AsFastAsPossible
    }

    fn start(&mut self, setup: &Setup) -> Result<(), BackendError> {
        self.axes = setup.axes.clone();
        self.samples = 0;
        if self.format == Format::Csv {
            let mut header = String::from("t");
            for a in &self.axes {
                header.push(',');
                header.push_str(a);
            }
            header.push('\n');
            self.out.write_all(header.as_bytes())?;
        }
        Ok(())
    }

    fn execute(&mut self, s: &Sample) -> Result<(), BackendError> {
        let n = self.axes.len().min(s.pos_mm.len());
        if !s.t_s.is_finite() || s.pos_mm[..n].iter().any(|p| !p.is_finite()) {
            return Err(BackendError::Sample {
                backend: "dry-run",
                t_s: s.t_s,
                problem: crate::SampleProblem::NonFinite,
            });
        }
        self.row.clear();
        match self.format {
            Format::Csv => {
                push_f64(&mut self.row, s.t_s);
                for p in &s.pos_mm[..n] {
                    self.row.push(',');
                    push_f64(&mut self.row, *p);
                }
            }
            Format::Jsonl => {
                self.row.push_str("{\"t\":");
                push_f64(&mut self.row, s.t_s);
                for (a, p) in self.axes.iter().zip(&s.pos_mm[..n]) {
                    self.row.push_str(",\"");
                    self.row.push_str(a);
                    self.row.push_str("\":");
                    push_f64(&mut self.row, *p);
                }
                self.row.push('}');
            }
        }
        self.row.push('\n');
        self.out.write_all(self.row.as_bytes())?;
        self.samples += 1;
        Ok(())
    }

    fn event(&mut self, _event: &Event) -> Result<(), BackendError> {
        Ok(())
    }

    fn finish(&mut self) -> Result<String, BackendError> {
        self.out.flush()?;
        Ok(format!("dry-run: {} samples", self.samples))
    }
}
