//! Sample streams and an in-memory link for tests and the bench.
//!
//! The streams stand in for the planner's output until it exists: a circle
//! with a trapezoidal speed profile, the thesis curve sampled by the
//! first-order interpolator (thesis eq. 8) at constant feed, and a bounded
//! random walk. [`SimLink`] joins a [`HostLink`] and a [`Board`] through two
//! [`Injector`]s on a simulated clock: deterministic, and much faster than
//! real time.

use kerf_geom::reference::{THESIS_WEIGHTS, thesis};
use kerf_geom::{Cursor, Nurbs, Path};
use kerf_rt::{MAX_AXES, Sample};

use crate::board::{Board, BoardSpec, Executed};
use crate::error::LinkError;
use crate::host::{HostLink, LinkOptions, Phase, StreamSetup};
use crate::inject::{Faults, Injector, Rng};

/// A circle of `radius_mm` about the origin in XY, starting and ending at rest
/// at (radius, 0, 0): the speed ramps at `accel_mm_s2` to `feed_mm_s`, holds for
/// `turns` turns in all, and ramps down. Z climbs 0.5 mm per turn (a helix) so
/// every axis moves.
pub fn circle(
    radius_mm: f64,
    feed_mm_s: f64,
    accel_mm_s2: f64,
    turns: f64,
    period_s: f64,
) -> Vec<Sample> {
    let length = turns * std::f64::consts::TAU * radius_mm;
    let t_ramp = feed_mm_s / accel_mm_s2;
    let d_ramp = 0.5 * feed_mm_s * t_ramp;
    let (t_ramp, v_peak) = if 2.0 * d_ramp > length {
        let t = (length / accel_mm_s2).sqrt();
        (t, accel_mm_s2 * t)
    } else {
        (t_ramp, feed_mm_s)
    };
    let cruise = (length - v_peak * t_ramp) / v_peak;
    let total = 2.0 * t_ramp + cruise.max(0.0);
    let s_at = |t: f64| {
        if t < t_ramp {
            0.5 * accel_mm_s2 * t * t
        } else if t < t_ramp + cruise {
            0.5 * v_peak * t_ramp + v_peak * (t - t_ramp)
        } else {
            let r = (total - t).max(0.0);
            length - 0.5 * accel_mm_s2 * r * r
        }
    };
    let n = (total / period_s).ceil() as usize;
    (0..=n)
        .map(|k| {
            let t = k as f64 * period_s;
            let theta = s_at(t.min(total)) / radius_mm;
            let z = 0.5 * theta / std::f64::consts::TAU;
            Sample::new(t, &[radius_mm * theta.cos(), radius_mm * theta.sin(), z])
        })
        .collect()
}

/// The thesis curve (`kerf_geom::reference::thesis`) at constant feed by the
/// first-order interpolator (u += F T / |C'(u)|), z = 0, ending exactly at
/// u = 1.
pub fn thesis_curve(feed_mm_s: f64, period_s: f64) -> Vec<Sample> {
    let curve: Nurbs<2> = thesis(THESIS_WEIGHTS);
    let mut cursor = Cursor::default();
    let mut out = Vec::new();
    let mut u = 0.0f64;
    let mut k = 0usize;
    loop {
        let [p, d1] = curve.derivs::<2>(u, &mut cursor);
        out.push(Sample::new(k as f64 * period_s, &[p[0], p[1], 0.0]));
        if u >= 1.0 {
            break;
        }
        u = (u + feed_mm_s * period_s / d1.norm().max(1e-6)).min(1.0);
        k += 1;
    }
    out
}

/// `n` samples of a random walk on `axes` axes with bounded velocity and
/// acceleration, inside +-`bound_mm`.
pub fn random_walk(
    n: usize,
    axes: usize,
    seed: u64,
    max_v_mm_s: f64,
    max_a_mm_s2: f64,
    bound_mm: f64,
    period_s: f64,
) -> Vec<Sample> {
    let mut rng = Rng::new(seed);
    let mut p = [0.0f64; MAX_AXES];
    let mut v = [0.0f64; MAX_AXES];
    (0..n)
        .map(|k| {
            if k > 0 {
                for a in 0..axes.min(MAX_AXES) {
                    let acc = (rng.unit() * 2.0 - 1.0) * max_a_mm_s2
                        - 0.5 * max_a_mm_s2 * p[a] / bound_mm;
                    v[a] = (v[a] + acc * period_s).clamp(-max_v_mm_s, max_v_mm_s);
                    p[a] = (p[a] + v[a] * period_s).clamp(-bound_mm, bound_mm);
                }
            }
            Sample::new(k as f64 * period_s, &p[..axes.min(MAX_AXES)])
        })
        .collect()
}

/// A stream setup for the first `axes` of x y z a b c at 800 steps/mm.
pub fn setup_for(samples: &[Sample], axes: usize, period_s: f64) -> StreamSetup {
    let names = ["x", "y", "z", "a", "b", "c"];
    StreamSetup {
        period_s,
        axis_names: names[..axes].iter().map(|s| s.to_string()).collect(),
        axis_ids: (0..axes as u8).collect(),
        steps_per_mm: vec![800.0; axes],
        start_mm: samples.first().map_or([0.0; MAX_AXES], |s| s.pos_mm),
    }
}

/// A host and a board joined by two faulty lines on a simulated clock.
pub struct SimLink {
    pub host: HostLink,
    pub board: Board,
    /// Host to board.
    pub fwd: Injector,
    /// Board to host.
    pub back: Injector,
    pub now_us: u64,
    /// Simulated time per step.
    pub step_us: u64,
    /// Every executed sample.
    pub executed: Vec<Executed>,
    /// Every tick's commanded position and rate, when `trace` is set.
    pub trace: Option<Vec<([f64; MAX_AXES], f64)>>,
    /// The host's output is lost (a host that went silent); it still hears the board.
    pub host_silent: bool,
    next_tick_us: u64,
    out: Vec<u8>,
    buf: Vec<u8>,
}

impl SimLink {
    pub fn new(spec: BoardSpec, opts: LinkOptions, fwd: Faults, back: Faults, seed: u64) -> Self {
        Self {
            host: HostLink::new(opts, "sim", seed as u32),
            board: Board::new(spec),
            fwd: Injector::new(fwd, seed ^ 0x1111),
            back: Injector::new(back, seed ^ 0x2222),
            now_us: 1,
            step_us: 50,
            executed: Vec::new(),
            trace: None,
            host_silent: false,
            next_tick_us: 0,
            out: Vec::new(),
            buf: Vec::new(),
        }
    }

    /// Advances the clock by one step: the host sends, the lines carry, the
    /// board receives and ticks on its period, the host receives.
    pub fn step(&mut self) {
        self.now_us += self.step_us;
        let now = self.now_us;
        self.host.flush_if_hungry();
        self.host.poll(now, &mut self.out);
        if !self.host_silent {
            self.fwd.push(&self.out, now);
        }
        self.out.clear();
        self.fwd.pop_ready(now, &mut self.buf);
        if !self.buf.is_empty() {
            self.board.receive(&self.buf, now);
            self.buf.clear();
        }
        let period_us = (self.board.period_s().unwrap_or(0.001) * 1e6) as u64;
        if self.board.streaming() {
            while self.next_tick_us <= now {
                let t = self.board.tick(now);
                if let Some(e) = t.passed {
                    self.executed.push(e);
                }
                if let (Some(tr), Some(c)) = (self.trace.as_mut(), t.commanded) {
                    tr.push((c, t.rate));
                }
                self.next_tick_us += period_us.max(1);
            }
        } else {
            self.next_tick_us = now;
            self.board.poll(now);
        }
        // The board's transmitter takes new bytes once the line has carried
        // the last ones (a UART's transmit buffer): acks due meanwhile go out
        // as one, current, ack.
        if self.back.is_empty() {
            let out = self.board.take_output();
            self.back.push(&out, now);
        }
        self.back.pop_ready(now, &mut self.buf);
        if !self.buf.is_empty() {
            self.host.receive(&self.buf, now);
            self.buf.clear();
        }
    }

    /// Steps until `done` or until `max_s` of simulated time passed; true if done.
    pub fn run_until(&mut self, max_s: f64, mut done: impl FnMut(&SimLink) -> bool) -> bool {
        let end = self.now_us + (max_s * 1e6) as u64;
        while self.now_us < end {
            if done(self) {
                return true;
            }
            self.step();
        }
        done(self)
    }

    fn wait_phase(&mut self, want: Phase) -> Result<(), LinkError> {
        self.run_until(60.0, |s| {
            matches!(s.host.phase(), Phase::Failed) || s.host.phase() == want
        });
        if self.host.phase() == want {
            return Ok(());
        }
        Err(self
            .host
            .take_failure()
            .unwrap_or_else(|| LinkError::Usage(format!("the link did not reach {want:?}"))))
    }

    /// HELLO, ABORT, CONFIG and START, as the backend does them.
    pub fn connect(&mut self, setup: &StreamSetup) -> Result<(), LinkError> {
        self.host.hello(self.now_us);
        self.wait_phase(Phase::Ready)?;
        self.host.reset_board(self.now_us);
        self.wait_phase(Phase::Ready)?;
        self.host.configure(setup, self.now_us)?;
        self.wait_phase(Phase::Ready)?;
        self.host.start(self.now_us)?;
        self.wait_phase(Phase::Streaming)
    }

    /// Pushes samples from `samples[*next..upto]` as far as the lead allows.
    pub fn feed(
        &mut self,
        samples: &[Sample],
        axes: usize,
        next: &mut usize,
        upto: usize,
    ) -> Result<(), LinkError> {
        let units = self.host.options().units;
        let mut room = self.host.room();
        while room > 0 && *next < upto.min(samples.len()) {
            let mut raw = [0i64; MAX_AXES];
            for a in 0..axes {
                let x = samples[*next].pos_mm[a];
                raw[a] = units.to_link(x).ok_or(LinkError::Position {
                    index: *next as u32,
                    axis: a.to_string(),
                    value_mm: x,
                    units: units.to_string(),
                })?;
            }
            self.host.push_sample(&raw)?;
            *next += 1;
            room -= 1;
        }
        Ok(())
    }

    /// Pushes `samples` as the lead allows, ends the stream and runs until the
    /// board finished it (or the link failed, or `max_s` passed).
    pub fn stream(&mut self, samples: &[Sample], axes: usize, max_s: f64) -> Result<(), LinkError> {
        let end = self.now_us + (max_s * 1e6) as u64;
        let mut next = 0usize;
        let mut ended = false;
        while self.now_us < end {
            match self.host.phase() {
                Phase::Done => return Ok(()),
                Phase::Failed => {
                    return Err(self
                        .host
                        .take_failure()
                        .unwrap_or_else(|| LinkError::Usage("failed".into())));
                }
                _ => {}
            }
            self.feed(samples, axes, &mut next, samples.len())?;
            if next == samples.len() && !ended {
                self.host.end()?;
                ended = true;
            }
            self.step();
        }
        Err(LinkError::Usage(format!(
            "the stream did not finish within {max_s} s of simulated time"
        )))
    }
}
