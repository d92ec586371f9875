//! The look-ahead window: the path ahead as a table of nodes along arc length,
//! each with the local geometry, the speed the hard limits allow there, and the
//! envelope: the highest speed from which the machine can still meet every later
//! node's limit and come to rest at the end of what it has seen.

use std::collections::VecDeque;

use kerf_geom::Point;

use crate::limits::Limits;

/// What limits the speed at a node (or, for a sample, the generator right now).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Limit {
    /// The programmed feed (times the override).
    Commanded,
    /// An axis' velocity limit.
    Velocity,
    /// The chord tolerance at the sample period.
    Chord,
    /// An axis' acceleration limit (centripetal, or braking for what is ahead).
    Acceleration,
    /// An axis' jerk limit (change of curvature, or rounding an acceleration change).
    Jerk,
    /// A corner: an exact stop, a blend, or a step in curvature.
    Corner,
    /// The end of the known path (program end, or the end of the look-ahead).
    End,
}

impl Limit {
    pub fn name(self) -> &'static str {
        match self {
            Limit::Commanded => "commanded",
            Limit::Velocity => "velocity",
            Limit::Chord => "chord",
            Limit::Acceleration => "acceleration",
            Limit::Jerk => "jerk",
            Limit::Corner => "corner",
            Limit::End => "end",
        }
    }
}

/// One point of the path ahead.
#[derive(Debug, Clone, PartialEq)]
pub struct Node<const D: usize> {
    /// Arc length from the start of the program, mm.
    pub s_mm: f64,
    /// Unit tangent dC/ds.
    pub tangent: Point<D>,
    /// Curvature vector d²C/ds², 1/mm.
    pub curvature: Point<D>,
    /// d³C/ds³, 1/mm².
    pub curvature_rate: Point<D>,
    /// Highest speed the hard limits allow here, mm/s (0: stop here).
    pub v_limit_mm_s: f64,
    /// Which hard limit set `v_limit_mm_s`.
    pub limit: Limit,
    /// The programmed feed here, mm/s (before override).
    pub feed_mm_s: f64,
    /// The envelope, mm/s: see the module comment.
    pub envelope_mm_s: f64,
    /// Braking the envelope assumes from this node to the next, mm/s²: between
    /// two nodes the envelope is min(cap, braking parabola back from the next).
    pub braking_mm_s2: f64,
    /// A stop the operator asked for (feed hold, abort), not part of the program.
    pub hold: bool,
}

impl<const D: usize> Node<D> {
    /// A node on a straight line (no curvature).
    pub fn straight(s_mm: f64, tangent: Point<D>, feed_mm_s: f64) -> Self {
        Self {
            s_mm,
            tangent,
            curvature: Point::zeros(),
            curvature_rate: Point::zeros(),
            v_limit_mm_s: f64::INFINITY,
            limit: Limit::Commanded,
            feed_mm_s,
            envelope_mm_s: 0.0,
            braking_mm_s2: 0.0,
            hold: false,
        }
    }

    /// Whether the machine must be at rest here.
    pub fn is_stop(&self) -> bool {
        self.v_limit_mm_s <= 0.0
    }
}

/// Per-axis bounds on tangential acceleration at a node for speed `v`, with
/// `share` of each axis' acceleration limit: the interval of `a` for which every
/// axis satisfies |T_i a + K_i v²| <= share A_i and the coupling jerk term
/// 3 |K_i| v |a| stays within its share of J_i. Empty (lo > hi) when the
/// centripetal part alone exceeds the limit.
pub fn accel_bounds<const D: usize>(
    node: &Node<D>,
    v: f64,
    limits: &Limits<D>,
    share: f64,
) -> (f64, f64) {
    let x = v * v;
    // Finite even where the tangent is degenerate (see `jerk_bounds_with`).
    let cap = share * limits.accel_mm_s2.iter().map(|a| a * a).sum::<f64>().sqrt();
    let mut lo = -cap;
    let mut hi = cap;
    for i in 0..D {
        let a_max = share * limits.accel_mm_s2[i];
        let t = node.tangent[i];
        let c = node.curvature[i] * x;
        if t.abs() < 1e-12 {
            if c.abs() > a_max {
                return (f64::INFINITY, f64::NEG_INFINITY);
            }
        } else {
            let (mut l, mut h) = ((-a_max - c) / t, (a_max - c) / t);
            if t < 0.0 {
                std::mem::swap(&mut l, &mut h);
            }
            lo = lo.max(l);
            hi = hi.min(h);
        }
        let k = node.curvature[i].abs() * v;
        if k > 0.0 {
            let b = limits.shares.jerk_coupling * limits.jerk_mm_s3[i] / (3.0 * k);
            lo = lo.max(-b);
            hi = hi.min(b);
        }
    }
    (lo, hi)
}

/// Per-axis bounds on tangential jerk at a node for speed `v` and tangential
/// acceleration `a`: every axis' jerk T_i j + 3 K_i v a + K'_i v³ within ±J_i.
pub fn jerk_bounds<const D: usize>(
    node: &Node<D>,
    v: f64,
    a: f64,
    limits: &Limits<D>,
    share: f64,
) -> (f64, f64) {
    jerk_bounds_with(node, v, a, limits, share, &[0.0; D], 0.0)
}

/// As [`jerk_bounds`], with `reserved[i]` of each axis' jerk taken already (a
/// curvature step nearby shows in the finite differences as jerk).
pub fn jerk_bounds_with<const D: usize>(
    node: &Node<D>,
    v: f64,
    a: f64,
    limits: &Limits<D>,
    share: f64,
    reserved: &[f64; D],
    ahead_s: f64,
) -> (f64, f64) {
    // Along a unit tangent some axis carries at least 1/sqrt(D) of the path's
    // jerk, so the path jerk never needs more than the norm of the axis limits:
    // the interval stays finite even at a node whose tangent is degenerate.
    let cap = share * limits.jerk_mm_s3.iter().map(|j| j * j).sum::<f64>().sqrt();
    let mut lo = -cap;
    let mut hi = cap;
    for (i, r) in reserved.iter().enumerate() {
        let j_max = (share * limits.jerk_mm_s3[i] - r).max(0.0);
        // The acceleration `ahead_s` later is a + ahead_s j: its coupling term
        // moves with the jerk chosen, so it joins the jerk's coefficient.
        let t = node.tangent[i] + 3.0 * node.curvature[i] * v * ahead_s;
        let c = 3.0 * node.curvature[i] * v * a + node.curvature_rate[i] * v * v * v;
        if t.abs() < 1e-12 {
            continue;
        }
        let (mut l, mut h) = ((-j_max - c) / t, (j_max - c) / t);
        if t < 0.0 {
            std::mem::swap(&mut l, &mut h);
        }
        lo = lo.max(l);
        hi = hi.min(h);
    }
    (lo, hi)
}

/// The nodes ahead, oldest first, with the envelope kept up to date as nodes
/// arrive. The last node is always treated as a stop: the planner never commits
/// to a speed it could not brake from within what it has seen.
#[derive(Debug, Clone)]
pub struct Window<const D: usize> {
    nodes: VecDeque<Node<D>>,
    /// Global index of `nodes[0]` (nodes are numbered from the program start).
    first: u64,
    /// Feed override as a fraction (1.0 = 100%).
    feed_scale: f64,
    /// Bumped on every change of nodes or envelope, so readers can keep caches.
    version: u64,
    /// Bumped when a stop may have appeared, moved or gone anywhere but at
    /// the end (a hold inserted or cleared, the last node made a stop): a
    /// cached next stop stays valid across appends and drops otherwise.
    stops_version: u64,
    /// Nodes were added by [`Window::extend_lazy`] after the node with this
    /// global index (the old last one): the envelope is stale until
    /// [`Window::refresh`].
    stale_after: Option<u64>,
    /// Nodes the backward pass has visited, in all (for benchmarks).
    visited: u64,
}

impl<const D: usize> Default for Window<D> {
    fn default() -> Self {
        Self {
            nodes: VecDeque::new(),
            first: 0,
            feed_scale: 1.0,
            version: 0,
            stops_version: 0,
            stale_after: None,
            visited: 0,
        }
    }
}

impl<const D: usize> Window<D> {
    pub fn new() -> Self {
        Self::default()
    }

    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Global index of the first node held.
    pub fn first_index(&self) -> u64 {
        self.first
    }

    /// The node with global index `index`, if held.
    pub fn get(&self, index: u64) -> Option<&Node<D>> {
        index
            .checked_sub(self.first)
            .and_then(|i| self.nodes.get(i as usize))
    }

    pub fn last(&self) -> Option<&Node<D>> {
        self.nodes.back()
    }

    /// Global index of the last node.
    pub fn last_index(&self) -> Option<u64> {
        (!self.nodes.is_empty()).then(|| self.first + self.nodes.len() as u64 - 1)
    }

    /// Arc length of the last node: how far the planner can see.
    pub fn horizon_mm(&self) -> f64 {
        self.nodes.back().map_or(0.0, |n| n.s_mm)
    }

    pub fn feed_scale(&self) -> f64 {
        self.feed_scale
    }

    /// Changes whenever nodes are added, removed or their envelope recomputed.
    pub fn version(&self) -> u64 {
        self.version
    }

    /// Changes when stops may have changed other than by nodes appended at
    /// the end or dropped at the front (see [`Window::next_stop_from`]).
    pub fn stops_version(&self) -> u64 {
        self.stops_version
    }

    /// Appends nodes (arc length non-decreasing) and updates the envelope.
    pub fn extend(&mut self, nodes: impl IntoIterator<Item = Node<D>>, limits: &Limits<D>) {
        self.extend_lazy(nodes);
        self.refresh(limits);
    }

    /// Appends nodes (arc length non-decreasing) without updating the
    /// envelope: many moves arrive between two periods, one backward pass serves
    /// them all. Call [`Window::refresh`] before reading the envelope.
    pub fn extend_lazy(&mut self, nodes: impl IntoIterator<Item = Node<D>>) {
        let old_last = self.last_index();
        let before = self.nodes.len();
        for n in nodes {
            debug_assert!(self.nodes.back().is_none_or(|b| n.s_mm >= b.s_mm));
            self.nodes.push_back(n);
        }
        if self.nodes.len() == before {
            return;
        }
        self.version += 1;
        let mark = old_last.unwrap_or(self.first);
        self.stale_after = Some(self.stale_after.map_or(mark, |s| s.min(mark)));
    }

    /// Brings the envelope up to date after [`Window::extend_lazy`].
    pub fn refresh(&mut self, limits: &Limits<D>) {
        self.refresh_after(limits, f64::NEG_INFINITY);
    }

    /// As [`Window::refresh`], for a machine at arc length `s_now`: nodes the
    /// chord's cones need (see [`Window::chord_window`]) are inserted only
    /// after it, so the global index of every node at or before the machine
    /// stays.
    pub fn refresh_after(&mut self, limits: &Limits<D>, s_now: f64) {
        if let Some(after) = self.stale_after.take()
            && !self.nodes.is_empty()
        {
            let mut unchanged = after.checked_sub(self.first).map(|i| i as usize);
            let changed = self.chord_window(unchanged.unwrap_or(0), limits, s_now);
            if let Some(c) = changed {
                unchanged = Some(unchanged.map_or(c, |u| u.min(c)));
            }
            self.backward_pass(unchanged, limits);
        }
    }

    /// Limits the speed at the nodes whose period's chord may reach node
    /// `from` or beyond to what the chord tolerance allows over the stretch
    /// one period covers; returns the first local index changed.
    ///
    /// A node's own curvature is no bound: a chord running into a tighter
    /// spot has the sagitta of the tightest point on it. A curve whose
    /// curvature is at most κ along a chord of length L lies within the
    /// sagitta of the circle of radius 1/κ over L (curves of bounded
    /// curvature), so the limit at a node is the largest v whose chord speed
    /// at the largest curvature within v Ts of the node is at least v. The
    /// curvature between two nodes is at most that of the two (every peak is
    /// a node): a node's curvature counts from where the stretch reaches into
    /// the interval before it. The speed is at most the node's other limits
    /// and twice its feed (the highest override).
    ///
    /// At a long period this makes a cone around a tight spot: one period
    /// before it the machine must already be slow enough to cross it, the
    /// limit grows as d / Ts with the distance d. Where the limit between
    /// two nodes changes more than twofold over more than a period's travel,
    /// nodes are inserted (geometry interpolated, as for a hold) at distances
    /// doubling from the slower one, so the envelope follows the cone rather
    /// than the straight interpolation of v² between the two.
    fn chord_window(&mut self, from: usize, limits: &Limits<D>, s_now: f64) -> Option<usize> {
        let n = self.nodes.len();
        if n == 0 || limits.chord_tolerance_mm <= 0.0 {
            return None;
        }
        let ts = limits.period_s;
        // The fastest any node can be: the path speed within every axis' limit.
        let v_max = limits.vel_mm_s.iter().map(|v| v * v).sum::<f64>().sqrt();
        let from = from.min(n - 1);
        let mut start = from;
        while start > 0 && self.nodes[from].s_mm - self.nodes[start - 1].s_mm <= 2.0 * v_max * ts {
            start -= 1;
        }
        let mut changed = self.chord_caps(start, limits);
        if self.insert_cones(start, limits, s_now) {
            self.stops_version += 1;
            self.version += 1;
            let again = self.chord_caps(start, limits);
            changed = match (changed, again) {
                (Some(a), Some(b)) => Some(a.min(b)),
                (a, b) => a.or(b),
            };
            // Every node from `start` on may have moved: recompute them all.
            changed = Some(changed.map_or(start, |c| c.min(start)));
        }
        changed
    }

    /// The chord's limit at every node from `start` (see
    /// [`Window::chord_window`]).
    fn chord_caps(&mut self, start: usize, limits: &Limits<D>) -> Option<usize> {
        let n = self.nodes.len();
        let ts = limits.period_s;
        let tol = limits.chord_tolerance_mm;
        let chord = |kappa: f64| {
            if kappa > 0.0 {
                // Infinite curvature (a vanishing parametric speed) leaves
                // the bound of any path: 2 tol / Ts.
                crate::speed::chord_speed(1.0 / kappa, tol, ts)
            } else if kappa == 0.0 {
                f64::INFINITY
            } else {
                0.0
            }
        };
        let mut changed = None;
        // Range maxima of the curvature, built the first time a stretch
        // covers more nodes than a short walk: dense nodes (a sharp spot
        // refined deep) would make the walk quadratic.
        let mut table: Option<RangeMax> = None;
        for i in start..n {
            let node = &self.nodes[i];
            let v_cap = node.v_limit_mm_s.min(2.0 * node.feed_mm_s);
            // A point limit (a stop, a corner, a curvature step) holds at its
            // node only; the nodes beside it carry the chord's limit there.
            if v_cap.is_nan() || v_cap <= 0.0 || node.limit == Limit::Corner {
                continue;
            }
            let s_i = node.s_mm;
            let kappa_of = |k: usize| self.nodes[k].curvature.norm();
            // The intervals either side count from the start.
            let mut kappa = kappa_of(i);
            if i > 0 {
                kappa = kappa.max(kappa_of(i - 1));
            }
            if i + 1 < n {
                kappa = kappa.max(kappa_of(i + 1));
            }
            let (mut l, mut r) = (i.saturating_sub(1), (i + 1).min(n - 1));
            let mut steps = 0usize;
            let v = loop {
                let c = v_cap.min(chord(kappa));
                // Where the stretch next reaches into a new interval.
                let dl = if l > 0 {
                    s_i - self.nodes[l].s_mm
                } else {
                    f64::INFINITY
                };
                let dr = if r + 1 < n {
                    self.nodes[r].s_mm - s_i
                } else {
                    f64::INFINITY
                };
                let d = dl.min(dr);
                if c * ts <= d {
                    break c;
                }
                steps += 1;
                if steps > WALK_MAX {
                    // The rest by bisection on the stretch's half-width,
                    // between what the walk has shown feasible (d) and the
                    // cap, with the curvature's range maxima.
                    let t = table.get_or_insert_with(|| {
                        RangeMax::new(self.nodes.iter().map(|n| n.curvature.norm()))
                    });
                    let kappa_within = |w: f64| {
                        let a = self.nodes.partition_point(|n| n.s_mm < s_i - w);
                        let b = self.nodes.partition_point(|n| n.s_mm <= s_i + w);
                        t.max(a.saturating_sub(1), b.min(n - 1))
                    };
                    let feasible = |w: f64| v_cap.min(chord(kappa_within(w))) * ts >= w;
                    let (mut lo, mut hi) = (d, v_cap * ts);
                    if feasible(hi) {
                        break v_cap;
                    }
                    for _ in 0..60 {
                        let mid = 0.5 * (lo + hi);
                        if feasible(mid) {
                            lo = mid;
                        } else {
                            hi = mid;
                        }
                        if hi - lo <= 1e-12 * hi {
                            break;
                        }
                    }
                    break lo / ts;
                }
                let k = if dl <= dr {
                    l -= 1;
                    l
                } else {
                    r += 1;
                    r
                };
                let wider = kappa.max(kappa_of(k));
                let c2 = v_cap.min(chord(wider));
                if c2 * ts < d {
                    break c2.max(d / ts * (1.0 - 1e-12));
                }
                kappa = wider;
            };
            let node = &mut self.nodes[i];
            if v < node.v_limit_mm_s {
                node.v_limit_mm_s = v;
                node.limit = Limit::Chord;
                changed.get_or_insert(i);
            }
        }
        changed
    }

    /// Inserts the nodes of the chord's cones between `start` and the end,
    /// after `s_now` only; true if any were.
    fn insert_cones(&mut self, start: usize, limits: &Limits<D>, s_now: f64) -> bool {
        let ts = limits.period_s;
        let n = self.nodes.len();
        let cap = |node: &Node<D>| node.v_limit_mm_s.min(2.0 * node.feed_mm_s).max(0.0);
        let needs = |a: &Node<D>, b: &Node<D>| {
            let ds = b.s_mm - a.s_mm;
            let (va, vb) = (cap(a), cap(b));
            let (lo, hi, chord) = if va < vb {
                (va, vb, a.limit == Limit::Chord)
            } else {
                (vb, va, b.limit == Limit::Chord)
            };
            chord && hi > 2.0 * lo && ds > 2.0 * lo * ts && b.s_mm > s_now
        };
        if !(start..n.saturating_sub(1)).any(|k| needs(&self.nodes[k], &self.nodes[k + 1])) {
            return false;
        }
        let tail: Vec<Node<D>> = self.nodes.drain(start..).collect();
        let mut out = Vec::with_capacity(tail.len() + 64);
        for k in 0..tail.len() {
            let a = &tail[k];
            out.push(a.clone());
            let Some(b) = tail.get(k + 1) else { break };
            if !needs(a, b) {
                continue;
            }
            let ds = b.s_mm - a.s_mm;
            let (va, vb) = (cap(a), cap(b));
            let forward = va < vb;
            let (lo, hi) = if forward { (va, vb) } else { (vb, va) };
            // Distances from the slower end, doubling, while the cone is
            // below the faster end's limit.
            let mut marks = Vec::new();
            let mut d = 2.0 * lo.max(1e-9) * ts;
            while d < ds && d / ts < hi && marks.len() < 64 {
                marks.push(d);
                d *= 2.0;
            }
            if !forward {
                marks.reverse();
            }
            for d in marks {
                let at = if forward { a.s_mm + d } else { b.s_mm - d };
                if at <= s_now || at <= a.s_mm || at >= b.s_mm {
                    continue;
                }
                let f = (at - a.s_mm) / ds;
                let mut node = a.clone();
                node.s_mm = at;
                let t = a.tangent * (1.0 - f) + b.tangent * f;
                node.tangent = if t.norm() > 0.0 {
                    t.normalize()
                } else {
                    a.tangent
                };
                node.curvature = a.curvature * (1.0 - f) + b.curvature * f;
                node.curvature_rate = a.curvature_rate * (1.0 - f) + b.curvature_rate * f;
                // The hard limits of the geometry there (but no faster than
                // the faster end); the cone (`chord_caps`) lowers it.
                let (v, limit) = crate::speed::speed_limit(
                    &node.tangent,
                    &node.curvature,
                    &node.curvature_rate,
                    limits,
                );
                node.v_limit_mm_s = v.min(va.max(vb));
                node.limit = limit;
                node.feed_mm_s = if f < 0.5 { a.feed_mm_s } else { b.feed_mm_s };
                node.hold = false;
                out.push(node);
            }
        }
        self.nodes.extend(out);
        true
    }

    /// Nodes the backward pass has visited so far.
    pub fn visited(&self) -> u64 {
        self.visited
    }

    /// Whether the envelope needs [`Window::refresh`].
    pub fn is_stale(&self) -> bool {
        self.stale_after.is_some()
    }

    /// Makes the last node a stop (a corner found after it was committed).
    pub fn stop_at_last(&mut self, limits: &Limits<D>) {
        if let Some(last) = self.nodes.back_mut()
            && !last.is_stop()
        {
            last.v_limit_mm_s = 0.0;
            last.limit = Limit::Corner;
            self.stops_version += 1;
            self.backward_pass(None, limits);
        }
    }

    /// Changes the feed override and recomputes the whole envelope.
    pub fn set_feed_scale(&mut self, scale: f64, limits: &Limits<D>) {
        self.feed_scale = scale;
        self.backward_pass(None, limits);
    }

    /// Drops the nodes before global index `keep_from`.
    pub fn drop_before(&mut self, keep_from: u64) {
        while self.first < keep_from && self.nodes.len() > 1 {
            self.nodes.pop_front();
            self.first += 1;
            self.version += 1;
        }
    }

    /// Recomputes the envelope backwards from the last node. `unchanged_until`:
    /// nodes up to this local index existed before and only the end condition
    /// changed, so the pass stops where the envelope no longer rises.
    fn backward_pass(&mut self, unchanged_until: Option<usize>, limits: &Limits<D>) {
        self.version += 1;
        self.stale_after = None;
        let n = self.nodes.len();
        let share = limits.shares.accel_envelope;
        let last = n - 1;
        self.nodes[last].envelope_mm_s = 0.0;
        let end = &self.nodes[last];
        let (lo, _) = accel_bounds(end, 0.0, limits, share);
        self.nodes[last].braking_mm_s2 = if lo.is_finite() { (-lo).max(0.0) } else { 0.0 };
        for k in (0..last).rev() {
            self.visited += 1;
            let x_next = self.nodes[k + 1].envelope_mm_s.powi(2);
            let node = &self.nodes[k];
            let next = &self.nodes[k + 1];
            let ds = next.s_mm - node.s_mm;
            let v_cap = node
                .v_limit_mm_s
                .min(node.feed_mm_s * self.feed_scale)
                .max(0.0);
            let (x, braking) = max_feasible_x(node, next, v_cap * v_cap, x_next, ds, limits, share);
            let env = x.sqrt();
            let old = self.nodes[k].envelope_mm_s;
            self.nodes[k].envelope_mm_s = env;
            self.nodes[k].braking_mm_s2 = braking;
            if let Some(u) = unchanged_until
                && k < u
                && env == old
            {
                break;
            }
        }
    }

    /// Envelope at arc length `s`, starting the search at local index `hint`.
    /// Between two nodes it is the lowest of the speed caps (x = v²
    /// interpolated linearly), the braking parabola back from the next node,
    /// and the higher of the two node envelopes.
    pub fn envelope_at(&self, s: f64, hint: usize) -> f64 {
        let k = self.interval(s, hint);
        let a = &self.nodes[k];
        match self.nodes.get(k + 1) {
            Some(b) if b.s_mm > a.s_mm => {
                let f = ((s - a.s_mm) / (b.s_mm - a.s_mm)).clamp(0.0, 1.0);
                let cap = |n: &Node<D>| {
                    n.v_limit_mm_s
                        .min(n.feed_mm_s * self.feed_scale)
                        .max(0.0)
                        .powi(2)
                };
                // A point limit (a stop, a corner, a curvature step) holds at
                // its node only: inside the interval the other end's cap does.
                let (ca, cb) = match (a.limit == Limit::Corner, b.limit == Limit::Corner) {
                    (false, true) => (cap(a), cap(a)),
                    (true, false) => (cap(b), cap(b)),
                    _ => (cap(a), cap(b)),
                };
                let x_cap = ca * (1.0 - f) + cb * f;
                let x_brake =
                    b.envelope_mm_s.powi(2) + 2.0 * a.braking_mm_s2 * (b.s_mm - s).max(0.0);
                // Never above both node envelopes: a node's envelope may be
                // lower than braking alone allows, where the interval's bounds
                // held only up to a lower speed, and that speed holds for the
                // whole interval.
                let x_env = a.envelope_mm_s.max(b.envelope_mm_s).powi(2);
                x_cap.min(x_brake).min(x_env).max(0.0).sqrt()
            }
            Some(b) => a.envelope_mm_s.min(b.envelope_mm_s),
            None => a.envelope_mm_s,
        }
    }

    /// Local index k of the interval [nodes[k], nodes[k+1]] holding `s` (the last
    /// node if `s` is beyond it), searching forward from `hint`.
    pub fn interval(&self, s: f64, hint: usize) -> usize {
        let n = self.nodes.len();
        let mut k = hint.min(n.saturating_sub(1));
        while k > 0 && self.nodes[k].s_mm > s {
            k -= 1;
        }
        while k + 1 < n && self.nodes[k + 1].s_mm <= s {
            k += 1;
        }
        // At a node repeated at the same s, stay on the first of them: both are
        // checked as the interval's ends.
        k
    }

    /// Inserts an operator stop (feed hold) at arc length `s` (between the
    /// nodes around it, with their geometry interpolated) and recomputes the
    /// envelope. Returns false if `s` is beyond the last node.
    pub fn insert_hold(&mut self, s: f64, hint: usize, limits: &Limits<D>) -> bool {
        let Some(last) = self.nodes.back() else {
            return false;
        };
        if s >= last.s_mm {
            return false;
        }
        let k = self.interval(s, hint);
        let a = &self.nodes[k];
        let b = &self.nodes[k + 1];
        let f = if b.s_mm > a.s_mm {
            ((s - a.s_mm) / (b.s_mm - a.s_mm)).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mut node = a.clone();
        node.s_mm = s;
        node.tangent = (a.tangent * (1.0 - f) + b.tangent * f).normalize();
        node.curvature = a.curvature * (1.0 - f) + b.curvature * f;
        node.curvature_rate = a.curvature_rate * (1.0 - f) + b.curvature_rate * f;
        node.v_limit_mm_s = 0.0;
        node.limit = Limit::End;
        node.hold = true;
        self.nodes.insert(k + 1, node);
        self.stops_version += 1;
        self.backward_pass(None, limits);
        true
    }

    /// Removes every operator stop and recomputes the envelope.
    pub fn clear_holds(&mut self, limits: &Limits<D>) {
        let before = self.nodes.len();
        self.nodes.retain(|n| !n.hold);
        if self.nodes.len() != before && !self.nodes.is_empty() {
            self.stops_version += 1;
            self.backward_pass(None, limits);
        }
    }

    /// Arc length of the first stop strictly after `s` (the last node if none).
    pub fn next_stop_after(&self, s: f64, hint: usize) -> Option<(usize, f64)> {
        self.next_stop_from(s, self.interval(s, hint))
    }

    /// As [`Window::next_stop_after`], scanning from local index `k` (at or
    /// before the first node after `s`).
    pub fn next_stop_from(&self, s: f64, mut k: usize) -> Option<(usize, f64)> {
        while k < self.nodes.len() {
            let n = &self.nodes[k];
            if n.s_mm > s && (n.is_stop() || k + 1 == self.nodes.len()) {
                return Some((k, n.s_mm));
            }
            k += 1;
        }
        None
    }

    /// The node at local index `k`.
    pub fn node(&self, k: usize) -> &Node<D> {
        &self.nodes[k]
    }

    /// Local index from a global one.
    pub fn local(&self, index: u64) -> Option<usize> {
        index
            .checked_sub(self.first)
            .map(|i| i as usize)
            .filter(|&i| i < self.nodes.len())
    }

    pub fn iter(&self) -> impl Iterator<Item = &Node<D>> {
        self.nodes.iter()
    }
}

/// Nodes a chord's stretch is walked over before the range maxima take over.
const WALK_MAX: usize = 48;

/// Range maxima over a sequence (a sparse table: O(n log n) to build, O(1)
/// per query).
struct RangeMax {
    levels: Vec<Vec<f64>>,
}

impl RangeMax {
    fn new(values: impl Iterator<Item = f64>) -> Self {
        let base: Vec<f64> = values.collect();
        let mut levels = vec![base];
        let mut width = 1;
        while 2 * width <= levels[0].len() {
            let prev = &levels[levels.len() - 1];
            let next: Vec<f64> = (0..prev.len() - width)
                .map(|i| prev[i].max(prev[i + width]))
                .collect();
            levels.push(next);
            width *= 2;
        }
        Self { levels }
    }

    /// The largest value at indices `a..=b`.
    fn max(&self, a: usize, b: usize) -> f64 {
        let (a, b) = (a.min(b), a.max(b));
        let len = b - a + 1;
        let k = (usize::BITS - 1 - len.leading_zeros()) as usize;
        let row = &self.levels[k];
        row[a].max(row[b + 1 - (1 << k)])
    }
}

/// The largest x with every per-axis lower acceleration bound at both nodes,
/// -A_i/|T_i| - (K_i/T_i) x, at most (x_next - x) / (2 ds): linear in x.
fn linear_braking_limit<const D: usize>(
    a: &Node<D>,
    b: &Node<D>,
    x_next: f64,
    ds: f64,
    limits: &Limits<D>,
    share: f64,
) -> f64 {
    let inv = 1.0 / (2.0 * ds);
    let mut x_max = f64::INFINITY;
    for n in [a, b] {
        for i in 0..D {
            let t = n.tangent[i];
            if t.abs() < 1e-12 {
                continue;
            }
            let l = -share * limits.accel_mm_s2[i] / t.abs();
            // The bounds are taken at the speed times 1 + SPEED_MARGIN.
            let m = -n.curvature[i] * MARGIN2 / t;
            let den = m + inv;
            let rhs = x_next * inv - l;
            if den > 0.0 {
                x_max = x_max.min(rhs / den);
            } else if rhs < 0.0 {
                return 0.0;
            }
            // And at the next node's speed, which the interval ends at:
            // l - (K_i / T_i) x_next <= (x_next - x) / (2 ds).
            let l_next = l - n.curvature[i] / t * x_next;
            x_max = x_max.min(x_next - 2.0 * ds * l_next);
        }
    }
    x_max.max(0.0)
}

/// `x_max` lowered, if needed, to the largest x with
/// (x_next - x) / (2 ds) >= -b / sqrt(x) for the smallest coupling-jerk bound b
/// of both nodes (unchanged where neither is curved or the bound holds there).
fn coupling_braking_limit<const D: usize>(
    a: &Node<D>,
    c: &Node<D>,
    x_max: f64,
    x_next: f64,
    ds: f64,
    limits: &Limits<D>,
) -> f64 {
    let mut b = f64::INFINITY;
    for n in [a, c] {
        for i in 0..D {
            let k = n.curvature[i].abs();
            if k > 0.0 {
                b = b.min(limits.shares.jerk_coupling * limits.jerk_mm_s3[i] / (3.0 * k));
            }
        }
    }
    // At the speed times 1 + SPEED_MARGIN.
    let b = b / (1.0 + SPEED_MARGIN);
    if !b.is_finite() || x_max <= 0.0 {
        return x_max;
    }
    inv_sqrt_root(x_next, 2.0 * ds * b).min(x_max)
}

/// The largest x with x <= c0 + c1 / sqrt(x) (c0 >= 0, c1 >= 0), slightly
/// inside so the full check accepts it. g(x) = c0 + c1 / sqrt(x) - x is
/// decreasing and convex: Newton from the left converges monotonically; the
/// root is at least c0 and at least c1^(2/3).
fn inv_sqrt_root(c0: f64, c1: f64) -> f64 {
    let g = |x: f64| c0 + c1 / x.sqrt() - x;
    let mut x = c0.max(c1.powf(2.0 / 3.0));
    if x.is_nan() || x <= 0.0 || x.is_infinite() {
        return c0.max(0.0);
    }
    for _ in 0..60 {
        let gx = g(x);
        let dg = -0.5 * c1 / (x * x.sqrt()) - 1.0;
        let step = gx / dg;
        x -= step;
        if step.abs() <= 1e-14 * x {
            break;
        }
    }
    x * (1.0 - 1e-12)
}

/// Relative speed above the envelope at which the envelope's braking is
/// still available (see `max_feasible_x`).
pub const SPEED_MARGIN: f64 = 0.05;
const MARGIN2: f64 = (1.0 + SPEED_MARGIN) * (1.0 + SPEED_MARGIN);

/// The largest x = v² in [0, x_cap] at `node` from which some tangential
/// acceleration within the per-axis bounds (at both ends of the interval: the
/// generator checks both) reaches at most `x_next` after `ds`.
fn max_feasible_x<const D: usize>(
    node: &Node<D>,
    next: &Node<D>,
    x_cap: f64,
    x_next: f64,
    ds: f64,
    limits: &Limits<D>,
    share: f64,
) -> (f64, f64) {
    // Braking must be let off at the jerk the generator has: where less is
    // available ahead (the curvature grows and its centripetal part takes the
    // axes' acceleration), no more may be used here than the next node's plus
    // what the jerk takes away over the interval, j ds / v.
    let j_ramp = (1.0 - limits.shares.jerk_curvature - limits.shares.jerk_coupling).max(0.1)
        * limits.min_jerk();
    // The lower bounds of both nodes at the next node's speed (see `check`).
    let lo_at_next = {
        let v_next = x_next.max(0.0).sqrt();
        let (lo_na, _) = accel_bounds(node, v_next, limits, share);
        let (lo_nb, _) = accel_bounds(next, v_next, limits, share);
        lo_na.max(lo_nb)
    };
    // Feasibility at x, and the braking available there (the per-axis lower
    // bound of both ends, the stricter).
    let check = |x: f64| -> (bool, f64) {
        let v = x.sqrt();
        // The bounds are taken a little above the speed itself: the generator
        // rounds the envelope's corners with finite jerk and may run slightly
        // above it, where centripetal acceleration and the coupling term leave
        // less braking; the braking planned here must still be there.
        let v_margin = v * (1.0 + SPEED_MARGIN);
        let (lo_a, hi_a) = accel_bounds(node, v_margin, limits, share);
        let (lo_b, hi_b) = accel_bounds(next, v_margin, limits, share);
        let (lo, hi) = (lo_a.max(lo_b), hi_a.min(hi_b));
        // The braking holds over the whole interval, where the speed falls
        // to the next node's: each axis' bound |T_i a + K_i v²| <= A_i is
        // linear in v², so it holds between the two speeds if it holds at
        // both. A centripetal part that points against the braking gives
        // room at speed that is gone near rest (a slow axis braking into the
        // end of an arc: 1.37x its acceleration limit).
        let lo = lo.max(lo_at_next);
        let braking = if lo.is_finite() && lo <= hi {
            (-lo).max(0.0)
        } else {
            0.0
        };
        let braking = if ds > 0.0 {
            braking.min(next.braking_mm_s2 + j_ramp * ds / v.max(1e-9))
        } else {
            braking
        };
        let lo = lo.max(-braking);
        if lo > hi {
            return (false, braking);
        }
        if ds <= 0.0 {
            return (x <= x_next, braking);
        }
        (lo <= (x_next - x) / (2.0 * ds), braking)
    };
    let (ok, braking) = check(x_cap);
    if ok {
        return (x_cap, braking);
    }
    // The per-axis acceleration bounds are linear in x: their limit is found in
    // closed form; the coupling-jerk bound |a| <= b / v (b = share J_i / 3|K_i|)
    // by Newton on (x_next - x) / (2 ds) + b / sqrt(x) = 0, which is convex and
    // decreasing in x. A search is left for what the two miss.
    let mut x_lin = if ds > 0.0 {
        linear_braking_limit(node, next, x_next, ds, limits, share).min(x_cap)
    } else {
        x_cap.min(x_next)
    };
    if ds > 0.0 {
        x_lin = coupling_braking_limit(node, next, x_lin, x_next, ds, limits);
        // The braking-rate cap: x <= x_next + 2 ds (B_next + j ds / sqrt(x)).
        x_lin = x_lin.min(inv_sqrt_root(
            x_next + 2.0 * ds * next.braking_mm_s2,
            2.0 * ds * ds * j_ramp,
        ));
    }
    // Both ends are checked at this node's speed: the next node's own speed
    // limit caps it too; a point limit (a stop or a corner) holds at that
    // point only, and the braking towards it is what the interval is for.
    if next.limit != Limit::Corner {
        x_lin = x_lin.min(next.v_limit_mm_s.powi(2));
    }
    // The closed forms sit exactly on the boundary: step inside by rounding.
    x_lin *= 1.0 - 1e-12;
    if x_lin > 0.0 {
        let (ok, braking) = check(x_lin);
        if ok {
            return (x_lin, braking);
        }
    }
    let (ok0, braking0) = check(0.0);
    if !ok0 {
        return (0.0, braking0);
    }
    let (mut a, mut b) = (0.0, x_lin.max(0.0));
    let mut braking_a = braking0;
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        let (ok, br) = check(m);
        if ok {
            a = m;
            braking_a = br;
        } else {
            b = m;
        }
        if b - a <= 1e-12 * b.max(1.0) {
            break;
        }
    }
    (a, braking_a)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inv_sqrt_root_is_the_largest_feasible_x() {
        for (c0, c1) in [
            (0.0, 1.0),
            (4.0, 0.0),
            (2.5, 30.0),
            (1e4, 1e-3),
            (1e-6, 1e6),
        ] {
            let x = inv_sqrt_root(c0, c1);
            let g = |x: f64| c0 + c1 / x.sqrt() - x;
            assert!(g(x) >= 0.0, "{c0} {c1}: inside");
            assert!(g(x * (1.0 + 1e-9)) < 0.0, "{c0} {c1}: and no further");
        }
    }

    type P2 = Point<2>;

    fn straight_window(len: f64, feed: f64) -> (Window<2>, Limits<2>) {
        let limits = Limits::<2>::uniform(0.001, 200.0, 2000.0, 50_000.0);
        let t = P2::new(1.0, 0.0);
        let mut w = Window::new();
        w.extend(
            (0..=100).map(|i| Node::straight(len * i as f64 / 100.0, t, feed)),
            &limits,
        );
        (w, limits)
    }

    #[test]
    fn envelope_on_a_line_is_the_braking_parabola() {
        let (w, limits) = straight_window(100.0, 150.0);
        let a = 2000.0 * limits.shares.accel_envelope;
        for n in w.iter() {
            let braking = (2.0 * a * (100.0 - n.s_mm)).sqrt();
            let expect = braking.min(150.0);
            assert!(
                (n.envelope_mm_s - expect).abs() < 1e-6 * expect.max(1.0),
                "{} vs {expect}",
                n.envelope_mm_s
            );
        }
    }

    #[test]
    fn extending_the_window_raises_the_envelope_only_near_the_old_end() {
        let (mut w, limits) = straight_window(100.0, 150.0);
        let before: Vec<f64> = w.iter().map(|n| n.envelope_mm_s).collect();
        let t = P2::new(1.0, 0.0);
        w.extend(
            (1..=100).map(|i| Node::straight(100.0 + i as f64, t, 150.0)),
            &limits,
        );
        for (i, b) in before.iter().enumerate() {
            let e = w.node(i).envelope_mm_s;
            assert!(e >= *b);
            if *b >= 150.0 {
                assert_eq!(e, *b);
            }
        }
        assert!((w.node(100).envelope_mm_s - 150.0).abs() < 1e-9);
    }

    #[test]
    fn accel_bounds_leave_only_what_centripetal_does_not_use() {
        let limits = Limits::<2>::uniform(0.001, 200.0, 2000.0, 1e9);
        let mut n = Node::straight(0.0, P2::new(1.0, 0.0), 100.0);
        n.curvature = P2::new(0.0, 0.1);
        // Centripetal on y: 0.1 * 100^2 = 1000 <= 2000; tangential along x free to ±2000.
        let (lo, hi) = accel_bounds(&n, 100.0, &limits, 1.0);
        assert!((lo + 2000.0).abs() < 1e-9 && (hi - 2000.0).abs() < 1e-9);
        // Above the centripetal limit the interval is empty.
        let (lo, hi) = accel_bounds(&n, 150.0, &limits, 1.0);
        assert!(lo > hi);
    }
}
