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
//! It also gives the braking tail ([`MotionSource::braking_tail`]): the hold
//! from the current σ, read ahead along the stream, exactly what `next` would
//! yield under HOLD, so a constant-feed run brakes on underrun too.
//!
//! This is a stand-in until the planner obeys the commands itself (it knows the
//! limits along the path; this only knows the limits on σ that the caller
//! chose), and the source the tests and the benchmark use.

use std::collections::VecDeque;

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
pub struct Retimed<I, E = std::convert::Infallible> {
    inner: I,
    period_s: f64,
    limits: RetimeLimits,
    /// Stream samples `base` and `base + 1` (once fetched).
    a: Option<Sample>,
    b: Option<Sample>,
    base: u64,
    inner_done: bool,
    /// Items read ahead of `b` for a braking tail, yielded before `inner`'s.
    ahead: VecDeque<Result<Item, E>>,
    /// `inner` returned `None` (`ahead` may still hold items).
    inner_exhausted: bool,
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

impl<I, E> Retimed<I, E>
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
            ahead: VecDeque::new(),
            inner_exhausted: false,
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
        (self.sigma, self.rate) = steer(&self.limits, self.period_s, self.sigma, self.rate, goal);
        before
    }

    fn out(&mut self, pos_mm: [f64; crate::MAX_AXES]) -> Item {
        let t_s = self.t0_s + self.k as f64 * self.period_s;
        self.k += 1;
        Item::Sample(Sample { t_s, pos_mm })
    }

    fn pull(&mut self) -> Option<Result<Item, E>> {
        if let Some(r) = self.ahead.pop_front() {
            return Some(r);
        }
        let r = if self.inner_exhausted {
            None
        } else {
            self.inner.next()
        };
        if r.is_none() {
            self.inner_exhausted = true;
            self.inner_done = true;
        }
        r
    }

    /// Stream sample `base + j` (j = 0 is `a`, 1 is `b`), reading ahead as
    /// far as needed; `None` past the stream's end or an error.
    fn stream_sample(&mut self, j: u64) -> Option<Sample> {
        match j {
            0 => return self.a,
            1 if self.b.is_some() => return self.b,
            1 if self.inner_done => return None,
            _ => {}
        }
        // Samples in `ahead` are stream samples `base + 2`, ... (`base + 1`
        // when `b` is not fetched yet).
        let first = if self.b.is_some() { 2 } else { 1 };
        let want = (j - first) as usize;
        let mut seen = 0usize;
        for it in &self.ahead {
            match it {
                Ok(Item::Sample(s)) => {
                    if seen == want {
                        return Some(*s);
                    }
                    seen += 1;
                }
                Ok(_) => {}
                Err(_) => return None,
            }
        }
        while !self.inner_exhausted {
            match self.inner.next() {
                None => self.inner_exhausted = true,
                Some(r) => {
                    let sample = match &r {
                        Ok(Item::Sample(s)) => Some(*s),
                        Ok(_) => None,
                        Err(_) => {
                            self.ahead.push_back(r);
                            return None;
                        }
                    };
                    self.ahead.push_back(r);
                    if let Some(s) = sample {
                        if seen == want {
                            return Some(s);
                        }
                        seen += 1;
                    }
                }
            }
        }
        None
    }

    /// The index of the stream's last sample, once `inner` is exhausted.
    fn last_index(&self) -> u64 {
        let ahead = self
            .ahead
            .iter()
            .filter(|r| matches!(r, Ok(Item::Sample(_))))
            .count() as u64;
        self.base + u64::from(self.b.is_some()) + ahead
    }

    /// The position at stream index `t` (`t >= base`), the stream's last
    /// sample past its end.
    fn position_at(&mut self, t: f64) -> Option<[f64; crate::MAX_AXES]> {
        let j = (t - self.base as f64).max(0.0);
        let lo = j.floor() as u64;
        let f = j - lo as f64;
        let a = self.stream_sample(lo);
        let Some(a) = a else {
            // Past the end: the last sample there is.
            let mut k = lo;
            while k > 0 {
                k -= 1;
                if let Some(s) = self.stream_sample(k) {
                    return Some(s.pos_mm);
                }
            }
            return None;
        };
        if f == 0.0 {
            return Some(a.pos_mm);
        }
        Some(match self.stream_sample(lo + 1) {
            Some(b) => std::array::from_fn(|i| a.pos_mm[i] + f * (b.pos_mm[i] - a.pos_mm[i])),
            None => a.pos_mm,
        })
    }
}

/// σ and σ' one period later, steered towards `goal` within `limits`.
fn steer(limits: &RetimeLimits, dt: f64, sigma0: f64, rate0: f64, goal: f64) -> (f64, f64) {
    let q = limits.rate_change_per_s2;
    let dq = q * dt;
    let e = goal - sigma0;
    // Approach on a braking curve that needs half the allowed σ'' to stop.
    let want = (q * e.abs())
        .sqrt()
        .copysign(e)
        .clamp(-limits.rate_per_s, limits.rate_per_s);
    let rate = rate0 + (want - rate0).clamp(-dq, dq);
    let sigma = sigma0 + 0.5 * (rate0 + rate) * dt;
    if (goal - sigma).abs() <= dq * dt && rate.abs() <= dq {
        (goal, 0.0)
    } else if sigma <= 0.0 {
        (0.0, 0.0)
    } else {
        (sigma, rate)
    }
}

impl<I, E> MotionSource for Retimed<I, E>
where
    I: Iterator<Item = Result<Item, E>> + Send,
    E: Into<crate::BackendError> + Send,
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

    /// The hold the operator's HOLD would make from here: σ steered to 0
    /// within the limits, along the stream (read ahead as far as the stop
    /// needs; what `next` yields does not change). A stream that ends before
    /// σ reaches 0 ends the tail at its last sample, as the stream itself
    /// would (a constant-feed stream ends at speed by design).
    fn braking_tail(&mut self, max: usize, tail: &mut Vec<Sample>) -> bool {
        tail.clear();
        if self.finished || self.a.is_none() {
            return true;
        }
        let (mut sigma, mut rate, mut idx) = (self.sigma, self.rate, self.idx);
        let mut k = self.k;
        // A step already taken (its sample not yet yielded) comes first.
        let mut pending = self.target;
        loop {
            let t = match pending.take() {
                Some(t) => t,
                None => {
                    if sigma == 0.0 && rate == 0.0 {
                        return true;
                    }
                    let before = sigma;
                    (sigma, rate) = steer(&self.limits, self.period_s, sigma, rate, 0.0);
                    idx + 0.5 * (before + sigma)
                }
            };
            if tail.len() >= max {
                tail.clear();
                return false;
            }
            let Some(pos_mm) = self.position_at(t) else {
                return true;
            };
            let end = self.inner_exhausted && t >= self.last_index() as f64;
            tail.push(Sample {
                t_s: self.t0_s + k as f64 * self.period_s,
                pos_mm,
            });
            k += 1;
            idx = t;
            if end {
                return true;
            }
        }
    }
}
