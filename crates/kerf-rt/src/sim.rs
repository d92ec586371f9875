//! The simulated machine: the built-in default backend.
//!
//! [`Sim`] runs in real time (it is a [`Pacing::WallClock`] backend unless told
//! otherwise) and keeps what a machine has: a position and a velocity per axis,
//! the spindle, the coolant, the tool, an alarm. It enforces the travel: a
//! sample outside `travel_mm` is not executed; the backend raises
//! [`BackendError::Travel`] and the job stops in alarm at the last position
//! inside. It also keeps the peak velocity, acceleration and jerk per axis
//! (finite differences of the samples), reported by `finish`.
//!
//! A whole program is checked before it moves with [`check_travel`] over its
//! [`Bounds`]: the caller (the CLI, the daemon) adds every move's bounding box
//! with its line.

use std::fmt::Write as _;

use crate::backend::{Backend, BackendError, Event, MAX_AXES, Pacing, Sample, Setup};

/// Positions within this distance outside the travel still count as inside
/// (rounding of samples that end exactly on a limit).
pub const TRAVEL_SLACK_MM: f64 = 1e-9;

/// One axis of the simulated machine.
#[derive(Debug, Clone, PartialEq)]
pub struct SimAxis {
    pub name: String,
    pub travel_mm: [f64; 2],
}

/// How many analog outputs the simulated machine carries.
pub const SIM_ANALOG_OUTPUTS: usize = 8;

/// The simulated machine's state, as `Sim::state` reports it.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SimState {
    pub pos_mm: [f64; MAX_AXES],
    pub vel_mm_s: [f64; MAX_AXES],
    pub spindle_rpm: f64,
    pub mist: bool,
    pub flood: bool,
    pub tool: u32,
    /// Digital outputs 0 to 63 (M62-M65), bit per output.
    pub digital_outputs: u64,
    /// Analog outputs 0 to 7 (M67, M68).
    pub analog_outputs: [f64; SIM_ANALOG_OUTPUTS],
    /// Output commands for outputs beyond those (counted, not carried).
    pub outputs_out_of_range: u64,
    /// Set once a sample would have left the travel.
    pub alarm: bool,
    pub samples: u64,
    /// Largest |velocity|, |acceleration|, |jerk| per axis over the run.
    pub peak_vel_mm_s: [f64; MAX_AXES],
    pub peak_accel_mm_s2: [f64; MAX_AXES],
    pub peak_jerk_mm_s3: [f64; MAX_AXES],
}

/// The simulated machine backend.
#[derive(Debug, Clone)]
pub struct Sim {
    axes: Vec<SimAxis>,
    pacing: Pacing,
    state: SimState,
    acc: [f64; MAX_AXES],
    last_t_s: f64,
    /// Samples seen since start (differences need two or three).
    seen: u64,
}

impl Sim {
    /// The machine of `config`: its axes and travel.
    pub fn new(config: &kerf_config::Config) -> Self {
        Self::with_axes(machine_axes(config))
    }

    pub fn with_axes(axes: Vec<SimAxis>) -> Self {
        Self {
            axes,
            pacing: Pacing::WallClock,
            state: SimState::default(),
            acc: [0.0; MAX_AXES],
            last_t_s: 0.0,
            seen: 0,
        }
    }

    /// Runs as fast as possible instead of in real time (tests, checks).
    pub fn as_fast_as_possible(mut self) -> Self {
        self.pacing = Pacing::AsFastAsPossible;
        self
    }

    pub fn state(&self) -> &SimState {
        &self.state
    }

    fn n(&self) -> usize {
        self.axes.len().min(MAX_AXES)
    }
}

impl Backend for Sim {
    fn name(&self) -> &'static str {
        "sim"
    }

    fn pacing(&self) -> Pacing {
        self.pacing
    }

    fn start(&mut self, setup: &Setup) -> Result<(), BackendError> {
        if setup.axes.len() != self.axes.len()
            || setup.axes.iter().zip(&self.axes).any(|(a, b)| *a != b.name)
        {
            return Err(BackendError::Axes {
                backend: "sim",
                job: setup.axes.iter().map(|a| a.to_string()).collect(),
                machine: self.axes.iter().map(|a| a.name.to_string()).collect(),
            });
        }
        let keep = SimState {
            spindle_rpm: self.state.spindle_rpm,
            mist: self.state.mist,
            flood: self.state.flood,
            tool: self.state.tool,
            digital_outputs: self.state.digital_outputs,
            analog_outputs: self.state.analog_outputs,
            ..SimState::default()
        };
        self.state = SimState {
            pos_mm: setup.start_mm,
            ..keep
        };
        self.acc = [0.0; MAX_AXES];
        self.seen = 0;
        self.check(&setup.start_mm)
    }

    fn execute(&mut self, s: &Sample) -> Result<(), BackendError> {
        self.check(&s.pos_mm)?;
        let dt = s.t_s - self.last_t_s;
        let n = self.n();
        if self.seen > 0 && dt > 0.0 {
            let st = &mut self.state;
            for i in 0..n {
                let v = (s.pos_mm[i] - st.pos_mm[i]) / dt;
                let a = (v - st.vel_mm_s[i]) / dt;
                st.peak_vel_mm_s[i] = st.peak_vel_mm_s[i].max(v.abs());
                if self.seen > 1 {
                    st.peak_accel_mm_s2[i] = st.peak_accel_mm_s2[i].max(a.abs());
                }
                if self.seen > 2 {
                    st.peak_jerk_mm_s3[i] =
                        st.peak_jerk_mm_s3[i].max(((a - self.acc[i]) / dt).abs());
                }
                st.vel_mm_s[i] = v;
                self.acc[i] = a;
            }
        }
        self.state.pos_mm = s.pos_mm;
        self.last_t_s = s.t_s;
        self.seen += 1;
        self.state.samples += 1;
        Ok(())
    }

    fn event(&mut self, e: &Event) -> Result<(), BackendError> {
        match *e {
            Event::Spindle { rpm } => self.state.spindle_rpm = rpm,
            Event::Coolant { mist, flood } => {
                self.state.mist = mist;
                self.state.flood = flood;
            }
            Event::ToolChange { tool } => self.state.tool = tool,
            Event::Output {
                index,
                value,
                analog: false,
            } if index < 64 => {
                if value != 0.0 {
                    self.state.digital_outputs |= 1 << index;
                } else {
                    self.state.digital_outputs &= !(1 << index);
                }
            }
            Event::Output {
                index,
                value,
                analog: true,
            } if (index as usize) < SIM_ANALOG_OUTPUTS => {
                self.state.analog_outputs[index as usize] = value;
            }
            Event::Output { .. } => self.state.outputs_out_of_range += 1,
            Event::Line(_) => {}
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<String, BackendError> {
        let st = &self.state;
        let mut out = format!("sim: {} samples, end", st.samples);
        for (i, a) in self.axes.iter().enumerate().take(MAX_AXES) {
            let _ = write!(out, " {}={}", a.name, st.pos_mm[i]);
        }
        if st.alarm {
            out.push_str(", ALARM (travel)");
        }
        if st.digital_outputs != 0 {
            let on: Vec<String> = (0..64)
                .filter(|i| st.digital_outputs & (1u64 << i) != 0)
                .map(|i| i.to_string())
                .collect();
            let _ = write!(out, ", outputs on: {}", on.join(" "));
        }
        for (i, a) in self.axes.iter().enumerate().take(MAX_AXES) {
            let _ = write!(
                out,
                "\n  {}: peak {:.3} mm/s, {:.1} mm/s^2, {:.0} mm/s^3",
                a.name, st.peak_vel_mm_s[i], st.peak_accel_mm_s2[i], st.peak_jerk_mm_s3[i]
            );
        }
        Ok(out)
    }
}

impl Sim {
    fn check(&mut self, pos: &[f64; MAX_AXES]) -> Result<(), BackendError> {
        for (i, a) in self.axes.iter().enumerate().take(MAX_AXES) {
            let [lo, hi] = a.travel_mm;
            let p = pos[i];
            if p.is_nan() || p < lo - TRAVEL_SLACK_MM || p > hi + TRAVEL_SLACK_MM {
                self.state.alarm = true;
                return Err(BackendError::Travel {
                    axis: a.name.clone(),
                    pos_mm: p,
                    min_mm: lo,
                    max_mm: hi,
                });
            }
        }
        Ok(())
    }
}

/// The extent of one axis over a program, with the lines that reach it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisExtent {
    pub min_mm: f64,
    pub min_line: u32,
    pub max_mm: f64,
    pub max_line: u32,
}

/// A program's bounding box per axis (in sample order), built move by move.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Bounds {
    extents: [Option<AxisExtent>; MAX_AXES],
}

impl Bounds {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a point reached on `line` (only the leading axes given are used).
    pub fn include_point(&mut self, line: u32, pos_mm: &[f64]) {
        self.include_box(line, pos_mm, pos_mm);
    }

    /// Adds a box [lo, hi] per axis that a move of `line` stays within.
    pub fn include_box(&mut self, line: u32, lo_mm: &[f64], hi_mm: &[f64]) {
        for (i, (lo, hi)) in lo_mm.iter().zip(hi_mm).enumerate().take(MAX_AXES) {
            let e = self.extents[i].get_or_insert(AxisExtent {
                min_mm: *lo,
                min_line: line,
                max_mm: *hi,
                max_line: line,
            });
            // NaN compares false both ways: make it the extent so the check refuses it.
            if *lo < e.min_mm || lo.is_nan() {
                e.min_mm = *lo;
                e.min_line = line;
            }
            if *hi > e.max_mm || hi.is_nan() {
                e.max_mm = *hi;
                e.max_line = line;
            }
        }
    }

    pub fn axis(&self, i: usize) -> Option<AxisExtent> {
        self.extents.get(i).copied().flatten()
    }
}

/// Refuses a program whose bounds leave the travel of `axes` (in sample order).
/// The error names the line that reaches furthest out on an offending axis (the
/// earliest such line when several axes are out).
pub fn check_travel(bounds: &Bounds, axes: &[SimAxis]) -> Result<(), BackendError> {
    let mut worst: Option<BackendError> = None;
    let mut worst_line = u32::MAX;
    for (i, a) in axes.iter().enumerate().take(MAX_AXES) {
        let Some(e) = bounds.axis(i) else { continue };
        let [lo, hi] = a.travel_mm;
        let mut refuse = |line: u32, pos_mm: f64| {
            if line < worst_line {
                worst_line = line;
                worst = Some(BackendError::TravelRefused {
                    line,
                    axis: a.name.clone(),
                    pos_mm,
                    min_mm: lo,
                    max_mm: hi,
                });
            }
        };
        if e.min_mm.is_nan() || e.min_mm < lo - TRAVEL_SLACK_MM {
            refuse(e.min_line, e.min_mm);
        }
        if e.max_mm.is_nan() || e.max_mm > hi + TRAVEL_SLACK_MM {
            refuse(e.max_line, e.max_mm);
        }
    }
    worst.map_or(Ok(()), Err)
}

/// The travel of every configured axis, in sample order.
pub fn machine_axes(config: &kerf_config::Config) -> Vec<SimAxis> {
    config
        .axes
        .iter()
        .map(|a| SimAxis {
            name: a.name.clone(),
            travel_mm: a.travel_mm,
        })
        .collect()
}
