//! Hold, resume, override and abort on a finished sample stream, by time scaling.
//!
//! [`Retimed`] wraps a stream of items at the machine's period (samples and
//! events, as the sampler yields them) and plays it at a speed factor σ
//! (sigma): each output period advances the stream by σ periods, the position
//! interpolated linearly between its samples. σ follows the operator: 0 on hold
//! and abort, `override / 100` (capped by [`RetimeLimits::max_scale`]) otherwise,
//! and it never changes faster than the limits on dσ/dt and d²σ/dt² allow, so
//! the path is the stream's path and the motion along it stays smooth: with the
//! stream's velocity v, acceleration a and jerk j, the output has σ v,
//! σ² a + σ' v and σ³ j + 3 σ σ' a + σ'' v.
//!
//! Untouched (σ = 1 throughout), the output is the stream's samples exactly. A
//! hold stops on the path, emits [`Item::Held`], and resumes from that exact
//! point; the stream's last sample is always the last output.
//!
//! This is a stand-in until the planner obeys the commands itself (it knows the
//! limits along the path; this only knows the limits on σ that the caller
//! chose), and the source the tests and the benchmark use.

use crate::backend::Sample;
use crate::control::Commands;
use crate::source::{Item, MotionSource};

/// Bounds on the speed factor σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RetimeLimits {
    /// Largest |dσ/dt|, 1/s: a hold from σ = 1 takes at least 1 / this.
    pub rate_per_s: f64,
    /// Largest |d²σ/dt²|, 1/s².
    pub rate_change_per_s2: f64,
    /// Largest σ an override may reach (1 = as programmed, at most 2).
    pub max_scale: f64,
}

impl RetimeLimits {
    /// Limits that keep the added acceleration σ' v and jerk σ'' v within half
    /// of every axis' limit for a stream moving at up to `peak_vel_mm_s` per
    /// axis, and σ v within the velocity limit.
    pub fn for_axes(
        peak_vel_mm_s: &[f64],
        max_vel_mm_s: &[f64],
        max_accel_mm_s2: &[f64],
        max_jerk_mm_s3: &[f64],
    ) -> Self {
        let mut l = Self {
            rate_per_s: 100.0,
            rate_change_per_s2: 10_000.0,
            max_scale: 2.0,
        };
        for i in 0..peak_vel_mm_s
            .len()
            .min(max_vel_mm_s.len())
            .min(max_accel_mm_s2.len())
            .min(max_jerk_mm_s3.len())
        {
            let v = peak_vel_mm_s[i].abs();
            if v > 0.0 {
                l.rate_per_s = l.rate_per_s.min(0.5 * max_accel_mm_s2[i] / v);
                l.rate_change_per_s2 = l.rate_change_per_s2.min(0.5 * max_jerk_mm_s3[i] / v);
                l.max_scale = l.max_scale.min(max_vel_mm_s[i] / v);
            }
        }
        l.max_scale = l.max_scale.clamp(0.1, 2.0);
        l
    }
}

/// A time-scaled stream: see the module documentation.
pub struct Retimed<I> {
    inner: I,
    period_s: f64,
    limits: RetimeLimits,
    /// Stream samples `base` and `base + 1` (once fetched).
    a: Option<Sample>,
    b: Option<Sample>,
    base: u64,
    inner_done: bool,
    /// Output position, in stream samples.
    idx: f64,
    /// The next output's position, computed but not yet reached by the fetch.
    target: Option<f64>,
    sigma: f64,
    rate: f64,
    /// Output samples so far.
    k: u64,
    t0_s: f64,
    held_sent: bool,
    finished: bool,
}

impl<I, E> Retimed<I>
where
    I: Iterator<Item = Result<Item, E>>,
{
    /// Plays `inner` (samples `period_s` apart) under the operator's commands.
    pub fn new(inner: I, period_s: f64, limits: RetimeLimits) -> Self {
        Self {
            inner,
            period_s,
            limits,
            a: None,
            b: None,
            base: 0,
            inner_done: false,
            idx: 0.0,
            target: None,
            sigma: 1.0,
            rate: 0.0,
            k: 0,
            t0_s: 0.0,
            held_sent: false,
            finished: false,
        }
    }

    /// The speed factor now.
    pub fn scale(&self) -> f64 {
        self.sigma
    }

    /// Moves σ one period towards `goal` within the limits; returns σ before.
    fn steer(&mut self, goal: f64) -> f64 {
        let before = self.sigma;
        let dt = self.period_s;
        let q = self.limits.rate_change_per_s2;
        let dq = q * dt;
        let e = goal - self.sigma;
        // Approach on a braking curve that needs half the allowed σ'' to stop.
        let want = (q * e.abs())
            .sqrt()
            .copysign(e)
            .clamp(-self.limits.rate_per_s, self.limits.rate_per_s);
        let rate = self.rate + (want - self.rate).clamp(-dq, dq);
        let sigma = self.sigma + 0.5 * (self.rate + rate) * dt;
        if (goal - sigma).abs() <= dq * dt && rate.abs() <= dq {
            self.sigma = goal;
            self.rate = 0.0;
        } else if sigma <= 0.0 {
            self.sigma = 0.0;
            self.rate = 0.0;
        } else {
            self.sigma = sigma;
            self.rate = rate;
        }
        before
    }

    fn out(&mut self, pos_mm: [f64; crate::MAX_AXES]) -> Item {
        let t_s = self.t0_s + self.k as f64 * self.period_s;
        self.k += 1;
        Item::Sample(Sample { t_s, pos_mm })
    }

    fn pull(&mut self) -> Option<Result<Item, E>> {
        let r = self.inner.next();
        if r.is_none() {
            self.inner_done = true;
        }
        r
    }
}

impl<I, E> MotionSource for Retimed<I>
where
    I: Iterator<Item = Result<Item, E>> + Send,
    E: std::fmt::Display,
{
    type Error = E;

    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, E> {
        if self.finished || cmd.emergency_stop {
            self.finished = true;
            return Ok(None);
        }
        // The first sample passes as it is.
        if self.a.is_none() {
            loop {
                match self.pull() {
                    Some(Ok(Item::Sample(s))) => {
                        self.a = Some(s);
                        self.t0_s = s.t_s;
                        self.sigma = cmd.feed_scale().min(self.limits.max_scale);
                        return Ok(Some(self.out(s.pos_mm)));
                    }
                    Some(Ok(Item::Held)) => {}
                    Some(Ok(other)) => return Ok(Some(other)),
                    Some(Err(e)) => return Err(e),
                    None => {
                        self.finished = true;
                        return Ok(None);
                    }
                }
            }
        }
        let target = match self.target {
            Some(t) => t,
            None => {
                let at_rest = self.sigma == 0.0 && self.rate == 0.0;
                if cmd.abort && at_rest {
                    self.finished = true;
                    return Ok(None);
                }
                if cmd.hold && at_rest && !self.held_sent {
                    self.held_sent = true;
                    return Ok(Some(Item::Held));
                }
                if !cmd.hold {
                    self.held_sent = false;
                }
                let goal = if cmd.hold || cmd.abort {
                    0.0
                } else {
                    cmd.feed_scale().min(self.limits.max_scale)
                };
                let before = self.steer(goal);
                let t = self.idx + 0.5 * (before + self.sigma);
                self.target = Some(t);
                t
            }
        };
        // Fetch until stream samples `base` and `base + 1` bracket the target.
        while !(self.inner_done || self.b.is_some() && (self.base + 1) as f64 >= target) {
            if let Some(b) = self.b.take() {
                self.a = Some(b);
                self.base += 1;
            }
            match self.pull() {
                Some(Ok(Item::Sample(s))) => self.b = Some(s),
                Some(Ok(Item::Held)) | None => {}
                Some(Ok(other)) => return Ok(Some(other)),
                Some(Err(e)) => return Err(e),
            }
        }
        self.target = None;
        let (Some(a), b) = (self.a, self.b) else {
            return Ok(None);
        };
        let pos = match b {
            Some(b) if target > self.base as f64 => {
                let f = (target - self.base as f64).min(1.0);
                if f == 1.0 {
                    b.pos_mm
                } else {
                    std::array::from_fn(|i| a.pos_mm[i] + f * (b.pos_mm[i] - a.pos_mm[i]))
                }
            }
            Some(_) => a.pos_mm,
            None => {
                // The stream ended on `a`: it is the last output, unless it already was.
                self.finished = true;
                if self.idx >= self.base as f64 {
                    return Ok(None);
                }
                a.pos_mm
            }
        };
        self.idx = target;
        Ok(Some(self.out(pos)))
    }
}
