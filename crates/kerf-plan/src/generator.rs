//! The tangential motion generator: one step of arc length per sample period.
//!
//! The generator keeps the tangential state (arc length s, speed v,
//! acceleration a) and picks, every period, the largest constant jerk for the
//! period such that
//!
//! - every axis' acceleration T_i a + K_i v² and jerk T_i j + 3 K_i v a + K'_i v³
//!   stay within their limits at the next state (bounds evaluated at both nodes
//!   around it, the stricter wins);
//! - the speed stays under the envelope of the window (the backward-reachable
//!   speed), also after the acceleration is ramped down to zero and the braking
//!   ramped up with a conservative jerk: that look-ahead is what makes a
//!   jerk-limited follower able to stay under an envelope computed for
//!   acceleration alone;
//! - the speed never goes negative.
//!
//! Into a stop (the end of what the planner has seen, an exact stop, a hold) it
//! hands over to a quintic that lands exactly on the stop, at rest, on a sample.
//!
//! Realtime contract: `step` allocates nothing once its scratch buffer has grown
//! to the look-ahead it needs, takes no lock and does no IO.

use crate::limits::Limits;
use crate::quintic::{Motion, Quintic, shortest_free_stop, shortest_stop};
use crate::window::{Limit, SPEED_MARGIN, Window, accel_bounds, jerk_bounds_with};

/// A committed final approach to a stop.
#[derive(Debug, Clone, Copy)]
struct Approach {
    quintic: Quintic,
    periods: u32,
    done: u32,
    stop_s_mm: f64,
}

/// Counters of what the generator had to do, for reports and tests.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GeneratorStats {
    pub steps: u64,
    /// Steps where the state was already outside the per-axis acceleration
    /// bounds (should stay 0; more means the shares are too tight).
    pub excursions: u64,
    /// Steps where no jerk satisfied every bound and the least bad was taken.
    pub infeasible_jerk: u64,
    /// Stops entered through a quintic approach.
    pub stops: u64,
    /// A stop was passed with the machine still moving (should stay 0).
    pub overshoots: u64,
}

/// The generator. See the module comment.
#[derive(Debug, Clone)]
pub struct Generator<const D: usize> {
    m: Motion,
    /// Global index of the window node at or before `m.s_mm`.
    at: u64,
    approach: Option<Approach>,
    /// (window stops version, global index, arc length, whether the node is
    /// a stop rather than only the last node) of the next stop.
    stop_cache: Option<(u64, u64, f64, bool)>,
    /// The nodes ahead for the braking and chord tests: (arc length,
    /// envelope, least braking available from the current position up to the
    /// node, largest curvature from the current interval up to the node).
    scratch: Vec<(f64, f64, f64, f64)>,
    /// The fastest speed whose braking the scratch covers (see
    /// `fill_scratch`); a candidate faster than this cannot brake.
    scratch_v: f64,
    limit: Limit,
    stats: GeneratorStats,
    /// Feed hold: brake to rest within the limits and stay there.
    hold: bool,
    /// Arc length at the start of the sample period (the chord of the period
    /// runs from here; see [`step_s`]).
    period_start_mm: f64,
    /// Steps taken in the current sample period.
    step_in_period: u32,
}

/// Longest step the generator integrates over. A sample period longer than
/// this is generated in equal steps of at most this and sampled at its end:
/// jerk changes within the period, and the bounds are checked at every step,
/// so the look-ahead's continuous-time braking (ramps of a / J, shorter than
/// a long period) can be followed. Everything about the samples themselves
/// (the chord of a period, the finite differences) stays at the period.
pub const MAX_STEP_S: f64 = 1e-3;
const DBG: bool = false;

/// The generator's step for sample period `period_s`: the period itself up
/// to [`MAX_STEP_S`], else the period divided into equal steps no longer.
pub fn step_s(period_s: f64) -> f64 {
    period_s / steps_per_period(period_s) as f64
}

/// Generator steps per sample period (see [`step_s`]).
pub fn steps_per_period(period_s: f64) -> u32 {
    let n = (period_s / MAX_STEP_S * (1.0 - 1e-9)).ceil();
    if n.is_finite() && n >= 1.0 {
        n.min(1e6) as u32
    } else {
        1
    }
}

impl<const D: usize> Generator<D> {
    /// A generator at rest at arc length `s_mm`.
    pub fn at_rest(s_mm: f64) -> Self {
        Self {
            m: Motion {
                s_mm,
                ..Motion::default()
            },
            at: 0,
            approach: None,
            stop_cache: None,
            scratch: Vec::with_capacity(4096),
            scratch_v: f64::INFINITY,
            limit: Limit::End,
            stats: GeneratorStats::default(),
            hold: false,
            period_start_mm: s_mm,
            step_in_period: 0,
        }
    }

    /// Marks the start of a sample period: the next [`steps_per_period`]
    /// steps make one period (see [`step_s`]). Steps count periods by
    /// themselves; this only realigns them.
    pub fn begin_period(&mut self) {
        self.period_start_mm = self.m.s_mm;
        self.step_in_period = 0;
    }

    /// Starts (true) or ends (false) a feed hold.
    pub fn set_hold(&mut self, on: bool) {
        self.hold = on;
    }

    pub fn is_held(&self) -> bool {
        self.hold
    }

    pub fn motion(&self) -> Motion {
        self.m
    }

    /// What limited the last step.
    pub fn limit(&self) -> Limit {
        self.limit
    }

    pub fn stats(&self) -> GeneratorStats {
        self.stats
    }

    /// Global index of the node at or before the current arc length (nodes
    /// before it are no longer needed).
    pub fn node_index(&self) -> u64 {
        self.at
    }

    /// True when at rest and nothing lies ahead to move to.
    pub fn is_idle(&self, w: &Window<D>) -> bool {
        self.approach.is_none()
            && self.m.v_mm_s == 0.0
            && self.m.a_mm_s2 == 0.0
            && w.last().is_none_or(|n| n.s_mm <= self.m.s_mm)
    }

    /// True when at rest (a stop reached, or never started).
    pub fn is_at_rest(&self) -> bool {
        self.approach.is_none() && self.m.v_mm_s == 0.0 && self.m.a_mm_s2 == 0.0
    }

    /// Advances one period. Returns the new state.
    pub fn step(&mut self, w: &Window<D>, limits: &Limits<D>) -> Motion {
        if self.step_in_period == 0 {
            self.period_start_mm = self.m.s_mm;
        }
        self.step_in_period = (self.step_in_period + 1) % steps_per_period(limits.period_s);
        if w.is_empty() {
            return self.m;
        }
        self.stats.steps += 1;
        let ts = step_s(limits.period_s);
        let hint = w.local(self.at).unwrap_or(0);

        if self.approach.is_some() {
            return self.approach_step(w, hint, ts);
        }
        if self.hold {
            return self.hold_step(w, limits, hint);
        }

        let Some((stop_local, stop_s)) = self.next_stop(w, hint) else {
            // At or beyond the last node: stay at rest.
            self.m.j_mm_s3 = 0.0;
            self.limit = Limit::End;
            return self.m;
        };
        let normal = self.normal_step(w, limits, hint);

        let d = stop_s - self.m.s_mm;
        if d <= self.approach_check_distance(limits) {
            let (a_t, j_t) = self.approach_limits(w, limits, hint, stop_s);
            let v_cap = w.envelope_at(self.m.s_mm, hint).max(self.m.v_mm_s);
            if let Some((q, n)) = shortest_stop(self.m, d, ts, a_t, j_t, v_cap) {
                let later = normal.s_mm < stop_s
                    && shortest_stop(normal, stop_s - normal.s_mm, ts, a_t, j_t, v_cap).is_some();
                if !later && self.approach_fits_envelope(&q, n, w, hint, ts) {
                    self.stats.stops += 1;
                    self.approach = Some(Approach {
                        quintic: q,
                        periods: n,
                        done: 0,
                        stop_s_mm: stop_s,
                    });
                    return self.approach_step(w, hint, ts);
                }
            }
        }
        // Arrived: within a distance and a speed that landing in one period
        // turns into a thousandth of the jerk limit. (Braking into a stop
        // whose envelope falls to zero as a root may otherwise approach it
        // for ever, halving the distance each period.)
        let snap_mm = 1e-3 * limits.min_jerk() * ts * ts * ts;
        if stop_s - normal.s_mm <= snap_mm
            && normal.v_mm_s * ts <= snap_mm
            && normal.a_mm_s2.abs() * ts * ts <= snap_mm
        {
            let landed = Motion {
                s_mm: stop_s,
                v_mm_s: 0.0,
                a_mm_s2: 0.0,
                j_mm_s3: 0.0,
            };
            self.limit = Limit::End;
            return self.commit(landed, w, hint);
        }
        if normal.s_mm >= stop_s && w.node(stop_local).is_stop() {
            // Passing a stop while moving: land on it (a limit breach, counted).
            self.stats.overshoots += 1;
            let landed = Motion {
                s_mm: stop_s,
                v_mm_s: 0.0,
                a_mm_s2: 0.0,
                j_mm_s3: 0.0,
            };
            return self.commit(landed, w, hint);
        }
        if normal.s_mm >= stop_s && normal.v_mm_s > 0.0 {
            // The end of what the planner has seen, reached while moving.
            self.stats.overshoots += 1;
            let landed = Motion {
                s_mm: stop_s,
                v_mm_s: 0.0,
                a_mm_s2: 0.0,
                j_mm_s3: 0.0,
            };
            return self.commit(landed, w, hint);
        }
        self.commit(normal, w, hint)
    }

    /// One period of a feed hold: the hardest braking that keeps every axis
    /// within its limits and the speed from going negative once the braking is
    /// ramped out; near rest, a quintic lands the machine at rest.
    fn hold_step(&mut self, w: &Window<D>, limits: &Limits<D>, hint: usize) -> Motion {
        let ts = step_s(limits.period_s);
        if self.is_at_rest() {
            self.m.j_mm_s3 = 0.0;
            self.limit = Limit::End;
            return self.m;
        }
        let m = self.m;
        let j_pred = predicted_jerk(limits);
        let (a_t, j_t) = self.approach_limits(w, limits, hint, m.s_mm + 1.0);
        // Land when the remaining ramp-out is short.
        let slow = m.v_mm_s <= 2.0 || m.v_mm_s - m.a_mm_s2.min(0.0).powi(2) / j_pred <= 1.0;
        if slow && let Some((q, n)) = shortest_free_stop(m, ts, a_t, j_t) {
            self.stats.stops += 1;
            let stop = q.at(n as f64 * ts).s_mm;
            self.approach = Some(Approach {
                quintic: q,
                periods: n,
                done: 0,
                stop_s_mm: stop,
            });
            return self.approach_step(w, hint, ts);
        }
        let share_a = limits.shares.accel_generator;
        let (jlo, jhi) = self.jerk_interval(w, limits, hint, m, 0.0, true);
        let (jlo, jhi) = if jlo <= jhi {
            (jlo, jhi)
        } else {
            (0.5 * (jlo + jhi), 0.5 * (jlo + jhi))
        };
        let kin = |j: f64| Motion {
            s_mm: m.s_mm + ts * (m.v_mm_s + ts * (0.5 * m.a_mm_s2 + ts * j / 6.0)),
            v_mm_s: m.v_mm_s + ts * (m.a_mm_s2 + 0.5 * ts * j),
            a_mm_s2: m.a_mm_s2 + ts * j,
            j_mm_s3: j,
        };
        let ok = |me: &Self, n: &Motion| {
            if n.v_mm_s < 0.0 {
                return false;
            }
            // Twice the speed the ramp-out needs at j_pred: the landing quintic
            // then has room within its own jerk.
            if n.a_mm_s2 < 0.0 && n.v_mm_s < n.a_mm_s2 * n.a_mm_s2 / j_pred {
                return false;
            }
            let (lo, hi) = me.accel_interval(w, limits, hint, n.s_mm, n.v_mm_s, share_a);
            lo > hi || lo > 0.0 || n.a_mm_s2 >= lo
        };
        let j = if ok(self, &kin(jlo)) {
            jlo
        } else if !ok(self, &kin(jhi)) {
            jhi
        } else {
            let (mut a, mut b) = (jlo, jhi);
            for _ in 0..40 {
                let mid = 0.5 * (a + b);
                if ok(self, &kin(mid)) {
                    b = mid;
                } else {
                    a = mid;
                }
            }
            b
        };
        let mut next = kin(j);
        // Never faster than the normal step would go (a stop ahead may need more).
        let normal = self.normal_step(w, limits, hint);
        if normal.s_mm < next.s_mm {
            next = normal;
        }
        self.limit = Limit::End;
        self.commit(next, w, hint)
    }

    fn approach_step(&mut self, w: &Window<D>, hint: usize, ts: f64) -> Motion {
        let Some(ap) = self.approach.as_mut() else {
            return self.m;
        };
        ap.done += 1;
        let next = if ap.done >= ap.periods {
            let s = ap.stop_s_mm;
            self.approach = None;
            Motion {
                s_mm: s,
                v_mm_s: 0.0,
                a_mm_s2: 0.0,
                j_mm_s3: 0.0,
            }
        } else {
            ap.quintic.at(ap.done as f64 * ts)
        };
        self.limit = Limit::End;
        self.commit(next, w, hint)
    }

    /// Drops a committed approach whose stop is no longer a stop (the window
    /// grew past it, or a hold was cleared); the generator carries on from the
    /// approach's current state.
    pub fn revise(&mut self, w: &Window<D>) {
        if let Some(ap) = self.approach {
            let hint = w.local(self.at).unwrap_or(0);
            let still = w.next_stop_after(self.m.s_mm, hint).is_some_and(|(k, s)| {
                s == ap.stop_s_mm && (w.node(k).is_stop() || k + 1 == w.len())
            });
            if !still {
                self.approach = None;
            }
        }
    }

    /// Tangential acceleration and jerk for a final approach into the stop at
    /// `stop_s`: what every direction can take after the centripetal
    /// acceleration of the tightest node on the way at the current speed.
    fn approach_limits(
        &self,
        w: &Window<D>,
        limits: &Limits<D>,
        hint: usize,
        stop_s: f64,
    ) -> (f64, f64) {
        let sh = limits.shares;
        let v2 = self.m.v_mm_s * self.m.v_mm_s;
        let mut a_t = f64::INFINITY;
        let mut j_t = f64::INFINITY;
        // On a straight line (no curvature at any node on the way: the nodes
        // of lines are exact zeros) an axis' jerk is T_i times the path's,
        // with no curvature or coupling terms: the approach may take the
        // whole of it (less a margin for rounding), not the share the
        // look-ahead leaves. With the share only, braking that follows the
        // envelope at the look-ahead's own jerk could reach the stop on the
        // edge of what that jerk allows, where no quintic with it fits: the
        // stop was overshot and landed on (1.50x X's jerk limit at the end of
        // `G0 X30 Y10 Z-8` before a dwell, on the shipped machine).
        let mut j_straight = f64::INFINITY;
        let mut straight = true;
        let mut k = w.interval(self.m.s_mm, hint);
        while k < w.len() {
            let n = w.node(k);
            straight &=
                n.curvature.iter().all(|&c| c == 0.0) && n.curvature_rate.iter().all(|&c| c == 0.0);
            for i in 0..D {
                let t = n.tangent[i].abs().max(1e-12);
                let centripetal = n.curvature[i].abs() * v2;
                let a_axis = 0.9 * sh.accel_envelope * limits.accel_mm_s2[i];
                a_t = a_t.min((a_axis - centripetal).max(0.25 * a_axis) / t);
                j_t = j_t
                    .min((1.0 - sh.jerk_curvature - sh.jerk_coupling) * limits.jerk_mm_s3[i] / t);
                j_straight = j_straight.min(STRAIGHT_JERK_SHARE * limits.jerk_mm_s3[i] / t);
            }
            if n.s_mm > stop_s {
                break;
            }
            k += 1;
        }
        if straight && j_straight.is_finite() {
            j_t = j_t.max(j_straight);
        }
        (a_t, j_t)
    }

    fn commit(&mut self, next: Motion, w: &Window<D>, hint: usize) -> Motion {
        self.m = next;
        let k = w.interval(next.s_mm, hint);
        self.at = w.first_index() + k as u64;
        next
    }

    /// Distance to a stop within which the quintic approach is considered.
    fn approach_check_distance(&self, limits: &Limits<D>) -> f64 {
        let a_t = 0.25 * 0.9 * limits.shares.accel_envelope * limits.min_accel();
        let j_t = predicted_jerk(limits);
        let v = self.m.v_mm_s + self.m.a_mm_s2.max(0.0).powi(2) / (2.0 * j_t);
        2.0 * (v * v / a_t + v * (2.0 * a_t / j_t)) + 1.0
    }

    fn approach_fits_envelope(
        &self,
        q: &Quintic,
        n: u32,
        w: &Window<D>,
        hint: usize,
        ts: f64,
    ) -> bool {
        let mut k = hint;
        for i in 1..n {
            let m = q.at(i as f64 * ts);
            k = w.interval(m.s_mm, k);
            if m.v_mm_s > w.envelope_at(m.s_mm, k) * (1.0 + 1e-9) + 1e-9 {
                return false;
            }
        }
        true
    }

    /// The next stop ahead. Cached: appending nodes moves it only if it was
    /// the old last node (the scan then resumes there), dropping nodes behind
    /// never does; anything else (a hold, a corner found late) rescans. Each
    /// node is scanned about once as the machine passes it: linear in the
    /// path, whatever its length.
    fn next_stop(&mut self, w: &Window<D>, hint: usize) -> Option<(usize, f64)> {
        let here = self.m.s_mm;
        let mut from = None;
        if let Some((version, index, s, real)) = self.stop_cache
            && version == w.stops_version()
            && s > here
            && let Some(local) = w.local(index)
            && w.node(local).s_mm == s
        {
            if real || local + 1 == w.len() {
                return Some((local, s));
            }
            from = Some(local);
        }
        let found = match from {
            Some(k) => w.next_stop_from(here, k),
            None => w.next_stop_after(here, hint),
        };
        self.stop_cache = found.map(|(k, s)| {
            (
                w.stops_version(),
                w.first_index() + k as u64,
                s,
                w.node(k).is_stop(),
            )
        });
        found
    }

    /// The largest jerk for this period that keeps every constraint.
    fn normal_step(&mut self, w: &Window<D>, limits: &Limits<D>, hint: usize) -> Motion {
        let ts = step_s(limits.period_s);
        let m = self.m;
        let share_a = limits.shares.accel_generator;
        let kin = |j: f64| Motion {
            s_mm: m.s_mm + ts * (m.v_mm_s + ts * (0.5 * m.a_mm_s2 + ts * j / 6.0)),
            v_mm_s: m.v_mm_s + ts * (m.a_mm_s2 + 0.5 * ts * j),
            a_mm_s2: m.a_mm_s2 + ts * j,
            j_mm_s3: j,
        };
        // Jerk bounds hold at the start of the period and at its end (the
        // coupling terms change with speed and acceleration over the period).
        // At the end the acceleration is a + Ts j: the bounds there are linear
        // in j through it (the speed and position are taken at j = 0; the jerk
        // moves them by Ts²/2 j and Ts³/6 j only).
        let end = Motion {
            a_mm_s2: m.a_mm_s2,
            ..kin(0.0)
        };
        let both = |me: &Self, reserve: bool| {
            let (lo, hi) = me.jerk_interval(w, limits, hint, m, 0.0, reserve);
            let (lo2, hi2) = me.jerk_interval(w, limits, hint, end, ts, reserve);
            (lo.max(lo2), hi.min(hi2))
        };
        let (mut jlo, mut jhi) = both(self, true);
        if jlo > jhi {
            // The jerk a curvature step nearby will show leaves none for the
            // motion itself: the step's share goes first (a small excess in
            // one finite difference), never the braking that keeps the
            // machine under the envelope.
            (jlo, jhi) = both(self, false);
        }
        if DBG && jhi - jlo < 1.0 {
            let a = both(self, true);
            let b = both(self, false);
            let (l0, h0) = self.jerk_interval(w, limits, hint, m, 0.0, false);
            let (l1, h1) = self.jerk_interval(w, limits, hint, end, ts, false);
            eprintln!(
                "DBG s={} v={} a={} res={:?} nores={:?} start=({l0},{h0}) end=({l1},{h1}) k={} kend={} reserve={:?}",
                m.s_mm,
                m.v_mm_s,
                m.a_mm_s2,
                a,
                b,
                w.interval(m.s_mm, hint),
                w.interval(end.s_mm, hint),
                self.jump_reserve(w, limits, hint, m)
            );
        }
        let (jlo, jhi) = if jlo <= jhi {
            (jlo, jhi)
        } else {
            // No jerk keeps every axis within its bound: take the least bad
            // one, but never one that lets the acceleration grow. The coupling
            // terms 3 K_i v a grow with it, and following them would feed back
            // into an ever larger acceleration.
            self.stats.infeasible_jerk += 1;
            // Nor one beyond the jerk the look-ahead plans with: letting the
            // acceleration go in one period is a jerk spike of its own.
            let mid = 0.5 * (jlo + jhi);
            let j_pred = predicted_jerk(limits);
            let toward_zero = (-m.a_mm_s2 / ts).clamp(-j_pred, j_pred);
            let j = mid.clamp(toward_zero.min(0.0), toward_zero.max(0.0));
            (j, j)
        };
        let (lo_now, hi_now) = self.accel_interval(w, limits, hint, m.s_mm, m.v_mm_s, share_a);
        if lo_now > hi_now {
            self.stats.excursions += 1;
        }
        let j_pred = predicted_jerk(limits);
        // The nodes the braking test must see: up to where even the highest
        // candidate speed, braking at the least braking seen so far after the
        // longest ramp, has slowed to the envelope.
        let v_top = m.v_mm_s + m.a_mm_s2.abs() * ts + jhi.abs().max(jlo.abs()) * ts * ts;
        let a_top = m.a_mm_s2.abs() + jhi.abs().max(jlo.abs()) * ts;
        let vp_top = v_top + a_top * a_top / (2.0 * j_pred);
        let v_period = m.v_mm_s + m.a_mm_s2.abs() * ts;
        self.fill_scratch(w, hint, m.s_mm, vp_top, v_period, j_pred, limits.period_s);
        let kappa0 = w
            .node(w.interval(self.period_start_mm.min(m.s_mm), hint))
            .curvature
            .norm();
        // Above the envelope (the override or the feed just dropped): brake
        // towards it, but no harder than lets the braking ramp out at it.
        let recovering = m.v_mm_s > w.envelope_at(m.s_mm, hint) * (1.0 + 1e-9) + 1e-9;
        let lower_ok = |me: &Self, n: &Motion| {
            if n.v_mm_s < 0.0 {
                return false;
            }
            // Braking must ramp out (at the jerk the look-ahead assumes) before
            // the speed reaches zero, or below the envelope when recovering.
            if n.a_mm_s2 < 0.0 {
                let after = n.v_mm_s - n.a_mm_s2 * n.a_mm_s2 / (2.0 * j_pred);
                // Where the ramp-out ends (it lasts |a| / j, at most at speed
                // v): the envelope may itself be falling there.
                let floor = if recovering {
                    let ramp_mm = n.v_mm_s * (-n.a_mm_s2) / j_pred;
                    w.envelope_at(n.s_mm + ramp_mm, hint)
                } else {
                    0.0
                };
                if after < floor - 1e-12 {
                    return false;
                }
            }
            let (lo, hi) = me.accel_interval(w, limits, hint, n.s_mm, n.v_mm_s, share_a);
            lo > hi || lo > 0.0 || n.a_mm_s2 >= lo
        };
        let upper_ok = |me: &Self, n: &Motion| {
            // At the end of the step and half way: a speed falling while the
            // tangent turns into an axis peaks inside the step on that axis.
            let half = 0.5 * ts;
            let j = n.j_mm_s3;
            let mid = Motion {
                s_mm: m.s_mm + half * (m.v_mm_s + half * (0.5 * m.a_mm_s2 + half * j / 6.0)),
                v_mm_s: m.v_mm_s + half * (m.a_mm_s2 + 0.5 * half * j),
                a_mm_s2: m.a_mm_s2 + half * j,
                j_mm_s3: j,
            };
            if !axis_speeds_ok(w, limits, hint, n) || !axis_speeds_ok(w, limits, hint, &mid) {
                return false;
            }
            let (lo, hi) = me.accel_interval(w, limits, hint, n.s_mm, n.v_mm_s, share_a);
            if lo > hi {
                if n.a_mm_s2 > 0.0 {
                    return false;
                }
            } else if n.a_mm_s2 > hi {
                return false;
            }
            let (vp, sp) = if n.a_mm_s2 > 0.0 {
                let tr = n.a_mm_s2 / j_pred;
                (
                    n.v_mm_s + n.a_mm_s2 * n.a_mm_s2 / (2.0 * j_pred),
                    n.s_mm + tr * (n.v_mm_s + tr * (0.5 * n.a_mm_s2 - j_pred * tr / 6.0)),
                )
            } else {
                (n.v_mm_s, n.s_mm)
            };
            let e_sp = w.envelope_at(sp, hint);
            vp <= e_sp
                && me.chord_fits(me.period_start_mm.min(m.s_mm), n.s_mm, kappa0, limits)
                && me.passes_under(m.s_mm, n)
                && me.ramps_under(n, vp, sp)
                && me.can_brake(vp, sp, e_sp, (-n.a_mm_s2).max(0.0), j_pred)
        };

        // Smallest jerk that keeps the lower constraints (speed >= 0, braking
        // within the per-axis bounds).
        let mut j_low = jlo;
        if !lower_ok(self, &kin(j_low)) {
            if lower_ok(self, &kin(jhi)) {
                let (mut a, mut b) = (jlo, jhi);
                for _ in 0..40 {
                    let mid = 0.5 * (a + b);
                    if lower_ok(self, &kin(mid)) {
                        b = mid;
                    } else {
                        a = mid;
                    }
                }
                j_low = b;
            } else {
                j_low = jhi;
            }
        }
        let j = if upper_ok(self, &kin(jhi)) {
            jhi
        } else if !upper_ok(self, &kin(j_low)) {
            j_low
        } else {
            let (mut a, mut b) = (j_low, jhi);
            for _ in 0..40 {
                let mid = 0.5 * (a + b);
                if upper_ok(self, &kin(mid)) {
                    a = mid;
                } else {
                    b = mid;
                }
                if b - a <= 1e-9 * (jhi - j_low).abs() {
                    break;
                }
            }
            a
        };
        let next = kin(j);
        self.limit = self.classify(w, hint, &next, j, jhi);
        next
    }

    fn classify(&self, w: &Window<D>, hint: usize, next: &Motion, j: f64, jhi: f64) -> Limit {
        let k = w.interval(next.s_mm, hint);
        let node = w.node(k);
        let cap = node.v_limit_mm_s.min(node.feed_mm_s * w.feed_scale());
        if next.v_mm_s >= 0.999 * cap {
            if node.feed_mm_s * w.feed_scale() <= node.v_limit_mm_s {
                Limit::Commanded
            } else {
                node.limit
            }
        } else if j < jhi && next.a_mm_s2 < 0.0 {
            Limit::Acceleration
        } else if j >= jhi {
            Limit::Jerk
        } else {
            Limit::Acceleration
        }
    }

    /// Tangential jerk interval at state `m`, over both nodes of its interval.
    fn jerk_interval(
        &self,
        w: &Window<D>,
        limits: &Limits<D>,
        hint: usize,
        m: Motion,
        ahead_s: f64,
        reserve: bool,
    ) -> (f64, f64) {
        let k = w.interval(m.s_mm, hint);
        let share = limits.shares.accel_generator;
        let reserved = if reserve {
            self.jump_reserve(w, limits, hint, m)
        } else {
            [0.0; D]
        };
        let (mut lo, mut hi) = jerk_bounds_with(
            w.node(k),
            m.v_mm_s,
            m.a_mm_s2,
            limits,
            share,
            &reserved,
            ahead_s,
        );
        if k + 1 < w.len() {
            let (l, h) = jerk_bounds_with(
                w.node(k + 1),
                m.v_mm_s,
                m.a_mm_s2,
                limits,
                share,
                &reserved,
                ahead_s,
            );
            lo = lo.max(l);
            hi = hi.min(h);
        }
        // Nodes swept over since the current state (a short blend, a peak).
        let k0 = w.interval(self.m.s_mm, hint);
        let (v, a) = (
            m.v_mm_s.max(self.m.v_mm_s),
            if m.a_mm_s2.abs() > self.m.a_mm_s2.abs() {
                m.a_mm_s2
            } else {
                self.m.a_mm_s2
            },
        );
        for i in (k0 + 1)..k {
            let (l, h) = jerk_bounds_with(w.node(i), v, a, limits, share, &reserved, ahead_s);
            lo = lo.max(l);
            hi = hi.min(h);
        }
        (lo, hi)
    }

    /// Jerk each axis must keep in reserve near a curvature step: a step of
    /// centripetal acceleration Δa = v² |ΔK_i| between two samples shows in the
    /// third differences of the positions as up to 0.75 Δa / Ts on each of the
    /// three that straddle it, on top of the motion's own jerk. A third
    /// difference spans three periods, so steps within four periods' travel
    /// either side of the state count.
    ///
    /// The step costs jerk at the speed it is crossed at, not at the speed of
    /// the state: the machine crosses it under the envelope there (the
    /// generator never passes a node above its envelope), so the speed taken
    /// is the lower of the fastest the machine can be within the reach and the
    /// step's envelope (with the margin the envelope itself plans with). At a
    /// long period the reach is many millimetres: taking the state's speed
    /// would reserve the whole jerk for a step far ahead and leave none to
    /// brake for it.
    fn jump_reserve(&self, w: &Window<D>, limits: &Limits<D>, hint: usize, m: Motion) -> [f64; D] {
        let ts = limits.period_s;
        let v = m.v_mm_s.max(self.m.v_mm_s);
        let acc = m.a_mm_s2.abs().max(self.m.a_mm_s2.abs());
        let reach = jump_reach(v, acc, ts);
        let v_reach = v + 4.0 * acc * ts;
        // Above the envelope (recovering from an override or feed drop) the
        // state's own speed bounds the crossing.
        let above = self.m.v_mm_s > w.envelope_at(self.m.s_mm, hint) * (1.0 + 1e-9) + 1e-9;
        let mut out = [0.0f64; D];
        let mut k = w.interval((self.m.s_mm.min(m.s_mm) - reach).max(0.0), hint);
        let end = self.m.s_mm.max(m.s_mm) + reach;
        while k + 1 < w.len() && w.node(k).s_mm <= end {
            let (a, b) = (w.node(k), w.node(k + 1));
            if b.s_mm == a.s_mm {
                // The step of centripetal acceleration. The step of the
                // jerk's own terms 3 K_i v a + K'_i v³ across it needs
                // nothing kept: a third difference averages the jerk, and the
                // period crossing the step holds the jerk bounds of both its
                // nodes (`jerk_interval` takes every node swept).
                let v = if above {
                    v_reach
                } else {
                    // Within a generator step the speed moves by at most
                    // acc times the step.
                    let e = a.envelope_mm_s.max(b.envelope_mm_s);
                    v_reach.min(e * (1.0 + SPEED_MARGIN) + acc * step_s(ts))
                };
                for (i, r) in out.iter_mut().enumerate() {
                    let dk = (b.curvature[i] - a.curvature[i]).abs();
                    *r = f64::max(*r, 0.75 * v * v * dk / ts);
                }
            }
            k += 1;
        }
        // The step's speed limit holds it to its share of the jerk where it
        // is crossed (`speed::curvature_jump_speed`); more is an estimate
        // beyond what the envelope lets happen, and would leave no jerk to
        // brake for the step with.
        let share = limits.shares.curvature_jump * limits.shares.accel_generator;
        for (r, j) in out.iter_mut().zip(&limits.jerk_mm_s3) {
            *r = r.min(share * j);
        }
        out
    }

    /// Tangential acceleration interval at arc length `s` and speed `v`, over both
    /// nodes of the interval holding `s`, and over every node passed since the
    /// current state (at the higher of the current speed and `v`: a period may
    /// sweep over a short blend whose curvature peaks between its ends).
    fn accel_interval(
        &self,
        w: &Window<D>,
        limits: &Limits<D>,
        hint: usize,
        s: f64,
        v: f64,
        share: f64,
    ) -> (f64, f64) {
        let k = w.interval(s, hint);
        let (mut lo, mut hi) = accel_bounds(w.node(k), v, limits, share);
        if k + 1 < w.len() {
            let (l, h) = accel_bounds(w.node(k + 1), v, limits, share);
            lo = lo.max(l);
            hi = hi.min(h);
        }
        let k0 = w.interval(self.m.s_mm, hint);
        let v_passed = v.max(self.m.v_mm_s);
        for i in (k0 + 1)..k {
            let (l, h) = accel_bounds(w.node(i), v_passed, limits, share);
            lo = lo.max(l);
            hi = hi.min(h);
        }
        (lo, hi)
    }

    /// Collects the nodes ahead of `s` the braking test needs for speeds up to
    /// `v_top` (see [`Self::can_brake`]).
    #[allow(clippy::too_many_arguments)]
    fn fill_scratch(
        &mut self,
        w: &Window<D>,
        hint: usize,
        s: f64,
        v_top: f64,
        v_period: f64,
        j_pred: f64,
        ts: f64,
    ) {
        self.scratch.clear();
        self.scratch_v = f64::INFINITY;
        let mut k = w.interval(s, hint);
        let mut cap = w.node(k).braking_mm_s2;
        let mut cap_hi = cap;
        let mut kappa = w.node(k).curvature.norm();
        let mut e_seen = w.node(k).envelope_mm_s;
        k += 1;
        while k < w.len() && self.scratch.len() < 100_000 {
            let n = w.node(k);
            cap = cap.min(n.braking_mm_s2);
            cap_hi = cap_hi.max(n.braking_mm_s2);
            kappa = kappa.max(n.curvature.norm());
            e_seen = e_seen.max(n.envelope_mm_s);
            self.scratch.push((n.s_mm, n.envelope_mm_s, cap, kappa));
            // Beyond this even the fastest candidate has room to brake at the
            // least braking seen, after the longest ramp: the envelope's own
            // backward pass covers what lies further. The period itself (and
            // the next) lie within it whatever the period: the chord and
            // sweep tests look at the nodes the period covers.
            //
            // The fastest candidate is at most v_top, but one that passes the
            // upper test is under the envelope where its ramp ends: at most
            // the largest envelope seen, if its ramp ends among these nodes
            // (or the speed the period starts with). So the room is for that
            // speed, and the braking test refuses anything faster
            // (`scratch_v`). With a huge jerk interval (a jerk limit of 4e5
            // at Ts = 57 ms: v_top + 1 300 mm/s where the envelope is 0.1)
            // v_top alone took in every node ahead, 36 721 on a 0.1 mm
            // curve, for every candidate of every period.
            let d = n.s_mm - s;
            let v = v_top.min(v_period.max(e_seen));
            let room =
                v * v / (2.0 * cap.max(1e-6)) + v * cap_hi / (2.0 * j_pred) + v * (1e-3 + 2.0 * ts);
            if d > room {
                self.scratch_v = v;
                break;
            }
            k += 1;
        }
    }

    /// Arc length behind the state the window must keep: the curvature steps
    /// there still show in the finite differences (see `jump_reserve`).
    pub fn keep_behind_mm(&self, limits: &Limits<D>) -> f64 {
        jump_reach(self.m.v_mm_s, self.m.a_mm_s2, limits.period_s)
    }

    /// Whether the period's chord from `s0` to `s1` stays within the chord
    /// tolerance: its length (at most the arc length s1 - s0) at most the
    /// chord of the circle of the largest curvature on the way (the nodes of
    /// the intervals the period touches, from `kappa0` of the one holding
    /// `s0`). A curve within that curvature lies within that circle's
    /// sagitta (see `Window::chord_window`).
    fn chord_fits(&self, s0: f64, s1: f64, kappa0: f64, limits: &Limits<D>) -> bool {
        let tol = limits.chord_tolerance_mm;
        // Within 2 tol of travel any path is within tol of its chord.
        if tol.is_nan() || tol <= 0.0 || s1 - s0 <= 2.0 * tol {
            return true;
        }
        // The first node beyond s1 closes the last interval touched.
        let k = self.scratch.partition_point(|&(s, _, _, _)| s < s1);
        let kappa = match self.scratch.get(k).or(self.scratch.last()) {
            Some(&(_, _, _, kappa)) => kappa.max(kappa0),
            None => kappa0,
        };
        if kappa.is_nan() || kappa <= 0.0 {
            return true;
        }
        let l_max = limits.period_s * crate::speed::chord_speed(1.0 / kappa, tol, limits.period_s);
        s1 - s0 <= l_max * (1.0 - 1e-9)
    }

    /// Whether the period from `s0` to `n` stays under the envelope at every
    /// node it sweeps over (a curvature step or a short peak may lie wholly
    /// inside one period). The speed on the way is at most the larger of the
    /// two ends; the state at `s0` is under the envelope already.
    fn passes_under(&self, s0: f64, n: &Motion) -> bool {
        let start = self.scratch.partition_point(|&(s, _, _, _)| s <= s0);
        for &(s_k, e_k, _, _) in &self.scratch[start..] {
            if s_k > n.s_mm {
                break;
            }
            if n.v_mm_s > e_k * (1.0 + 1e-9) + 1e-9 {
                return false;
            }
        }
        true
    }

    /// Whether ramping the acceleration of `n` out (reaching `vp` at `sp`)
    /// stays under the envelope at the nodes on the way. With the acceleration
    /// falling from `a` over the ramp, the speed a distance `d` on is at most
    /// sqrt(v² + 2 a d), and never above `vp`.
    fn ramps_under(&self, n: &Motion, vp: f64, sp: f64) -> bool {
        if n.a_mm_s2 <= 0.0 {
            return true;
        }
        let start = self.scratch.partition_point(|&(s, _, _, _)| s <= n.s_mm);
        for &(s_k, e_k, _, _) in &self.scratch[start..] {
            if s_k > sp {
                break;
            }
            let d = s_k - n.s_mm;
            let v_k = vp.min((n.v_mm_s * n.v_mm_s + 2.0 * n.a_mm_s2 * d).sqrt());
            if v_k > e_k * (1.0 + 1e-9) + 1e-9 {
                return false;
            }
        }
        true
    }

    /// Whether, from speed `vp` at `sp` with braking `a0` already applied,
    /// jerk-limited braking (jerk `j`) can bring the speed under the envelope at
    /// every node ahead. Braking at `a_b` after ramping from `a0` reaches the
    /// envelope E_k of a node `d` ahead if
    /// d >= (vp² - E_k²) / (2 a_b) + vp (a_b - a0) / (2 j)
    /// (the ramp delays braking by at most half its duration at speed vp; the
    /// exact distance is shorter by (a_b - a0)³ / (24 j²)), plus the ramp-out
    /// at the end when the target is near rest. The braking `a_b`
    /// is at least what the envelope itself uses from `sp` to the node (which
    /// the backward pass found available), and up to the best trade between
    /// ramp and braking, sqrt((vp² - E_k²) j / vp), where the least braking
    /// available on the way allows it.
    fn can_brake(&self, vp: f64, sp: f64, e_sp: f64, a0: f64, j: f64) -> bool {
        if vp > self.scratch_v {
            return false;
        }
        let start = self.scratch.partition_point(|&(s, _, _, _)| s <= sp);
        for &(s_k, e_k, cap, _) in &self.scratch[start..] {
            let x = vp * vp - e_k * e_k;
            if x <= 0.0 {
                continue;
            }
            let d = s_k - sp;
            if d <= 0.0 {
                return false;
            }
            let a_env = (e_sp * e_sp - e_k * e_k) / (2.0 * d);
            let a_free = (x * j / vp.max(1e-12)).sqrt().min(cap).max(a0);
            // Braking into (nearly) rest must also ramp out: over its last
            // a_b / j the jerk-limited stop covers a_b³ / (6 j²) where the
            // parabola covers a_b³ / (8 j²). The harder braking the envelope
            // uses costs more ramp-out, so both are tried.
            let fits = |a_b: f64| {
                if a_b.is_nan() || a_b <= 0.0 {
                    return false;
                }
                let mut need = x / (2.0 * a_b) + vp * (a_b - a0).max(0.0) / (2.0 * j);
                if e_k < a_b * a_b / (2.0 * j) {
                    need += a_b * a_b * a_b / (24.0 * j * j);
                }
                d >= need
            };
            if !fits(a_free) && !fits(a_free.max(a_env)) {
                return false;
            }
        }
        true
    }
}

/// Whether every axis' speed at state `n` is within its share of the axis'
/// velocity limit, with the tangent between the two nodes around `n`
/// interpolated. The nodes' own limits hold at the nodes; between them the
/// envelope interpolates v², which over-estimates V / |T_i| where the
/// tangent turns into an axis (by half a percent at three degrees of turn).
fn axis_speeds_ok<const D: usize>(
    w: &Window<D>,
    limits: &Limits<D>,
    hint: usize,
    n: &Motion,
) -> bool {
    let k = w.interval(n.s_mm, hint);
    let a = w.node(k);
    let t = match w.get(w.first_index() + k as u64 + 1) {
        Some(b) if b.s_mm > a.s_mm => {
            let f = ((n.s_mm - a.s_mm) / (b.s_mm - a.s_mm)).clamp(0.0, 1.0);
            let t = a.tangent * (1.0 - f) + b.tangent * f;
            let norm = t.norm();
            if norm > 0.0 { t / norm } else { a.tangent }
        }
        _ => a.tangent,
    };
    let share = limits.shares.velocity;
    (0..D).all(|i| n.v_mm_s * t[i].abs() <= share * limits.vel_mm_s[i] * (1.0 + 1e-12))
}

/// Travel within which a curvature step still shows in the third differences
/// of the positions (they span three periods), with a period to spare.
fn jump_reach(v: f64, a: f64, ts: f64) -> f64 {
    4.0 * (v.abs() * ts + a.abs() * ts * ts) + 1e-9
}

/// Share of each axis' jerk a stop's quintic approach takes on a straight
/// line (see `approach_limits`).
const STRAIGHT_JERK_SHARE: f64 = 0.95;

/// The jerk the braking look-ahead assumes is available for ramping the
/// acceleration: the tangential share left after the curvature terms.
fn predicted_jerk<const D: usize>(limits: &Limits<D>) -> f64 {
    let s = limits.shares;
    (1.0 - s.jerk_curvature - s.jerk_coupling).max(0.1) * limits.min_jerk()
}
