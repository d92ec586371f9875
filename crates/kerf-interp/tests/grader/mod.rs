//! An independent grader of dry-run samples against a NURBS curve: the
//! measurements of `check_samples.py` (the reference's grader, which CI does
//! not have), with its own curve evaluation (Cox-de Boor, no kerf-geom code).
//!
//! - speed of interval i: |P_{i+1} - P_i| / (t_{i+1} - t_i), the last,
//!   partial interval left out;
//! - radial error: distance of each sample to the curve, the foot point found
//!   by Newton on (C(u) - P)·C'(u) = 0 seeded by continuity from the previous
//!   samples (the thesis curve crosses itself at (0,0));
//! - chord error: largest distance of the curve between two samples' foot
//!   points to the segment joining them (17 sub-samples, then golden-section
//!   refinement of the worst intervals);
//! - distances of the first and last samples to the curve's ends.
#![allow(dead_code, clippy::needless_range_loop)]

/// A NURBS in the plane or in space, as plain numbers.
#[derive(Debug, Clone)]
pub struct Curve {
    pub degree: usize,
    pub points: Vec<[f64; 3]>,
    pub weights: Vec<f64>,
    pub knots: Vec<f64>,
}

impl Curve {
    /// The thesis' section 6.2 curve.
    pub fn thesis(weights: [f64; 7]) -> Self {
        let pts = [
            (0., 0.),
            (-150., -150.),
            (-150., 150.),
            (0., 0.),
            (150., -150.),
            (150., 150.),
            (0., 0.),
        ];
        Curve {
            degree: 2,
            points: pts.iter().map(|&(x, y)| [x, y, 0.0]).collect(),
            weights: weights.to_vec(),
            knots: vec![0.0, 0.0, 0.0, 0.25, 0.5, 0.5, 0.75, 1.0, 1.0, 1.0],
        }
    }

    pub fn domain(&self) -> (f64, f64) {
        (self.knots[self.degree], self.knots[self.points.len()])
    }

    fn basis(&self, i: usize, p: usize, u: f64) -> f64 {
        let k = &self.knots;
        let n = self.points.len();
        if p == 0 {
            let last = i + 1 == n && u >= k[n];
            return if (k[i] <= u && u < k[i + 1]) || (last && k[i] < k[i + 1]) {
                1.0
            } else {
                0.0
            };
        }
        let mut v = 0.0;
        if k[i + p] > k[i] {
            v += (u - k[i]) / (k[i + p] - k[i]) * self.basis(i, p - 1, u);
        }
        if k[i + p + 1] > k[i + 1] {
            v += (k[i + p + 1] - u) / (k[i + p + 1] - k[i + 1]) * self.basis(i + 1, p - 1, u);
        }
        v
    }

    fn basis_d(&self, i: usize, p: usize, d: usize, u: f64) -> f64 {
        if d == 0 {
            return self.basis(i, p, u);
        }
        if p == 0 {
            return 0.0;
        }
        let k = &self.knots;
        let mut v = 0.0;
        if k[i + p] > k[i] {
            v += self.basis_d(i, p - 1, d - 1, u) / (k[i + p] - k[i]);
        }
        if k[i + p + 1] > k[i + 1] {
            v -= self.basis_d(i + 1, p - 1, d - 1, u) / (k[i + p + 1] - k[i + 1]);
        }
        p as f64 * v
    }

    /// C, C', C'' at u (the quotient rule on the homogeneous sums).
    pub fn eval(&self, u: f64) -> [[f64; 3]; 3] {
        let mut a = [[0.0; 3]; 3];
        let mut w = [0.0; 3];
        for i in 0..self.points.len() {
            for d in 0..3 {
                let b = self.basis_d(i, self.degree, d, u) * self.weights[i];
                if b != 0.0 {
                    for x in 0..3 {
                        a[d][x] += b * self.points[i][x];
                    }
                    w[d] += b;
                }
            }
        }
        let mut c = [[0.0; 3]; 3];
        for x in 0..3 {
            c[0][x] = a[0][x] / w[0];
            c[1][x] = (a[1][x] - w[1] * c[0][x]) / w[0];
            c[2][x] = (a[2][x] - 2.0 * w[1] * c[1][x] - w[2] * c[0][x]) / w[0];
        }
        c
    }

    pub fn point(&self, u: f64) -> [f64; 3] {
        self.eval(u)[0]
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Distance from q to the segment a b.
fn segment_distance(q: [f64; 3], a: [f64; 3], b: [f64; 3]) -> f64 {
    let ab = sub(b, a);
    let l2 = dot(ab, ab);
    let t = if l2 > 0.0 {
        (dot(sub(q, a), ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    norm(sub(
        q,
        [a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]],
    ))
}

#[derive(Debug, Clone)]
pub struct Report {
    pub samples: usize,
    pub max_speed_dev: f64,
    pub speed_min: f64,
    pub speed_max: f64,
    pub radial_max: f64,
    pub chord_max: f64,
    pub first_to_start: f64,
    pub last_to_end: f64,
    pub backward_steps: usize,
    /// Foot-point parameters of the first and last samples.
    pub u_first: f64,
    pub u_last: f64,
    pub total_time: f64,
}

/// Grades samples `(t, position)` against `curve` at commanded feed `feed`.
pub fn grade(samples: &[(f64, [f64; 3])], curve: &Curve, feed: f64) -> Report {
    let (lo, hi) = curve.domain();
    let n = samples.len();
    assert!(n >= 3, "too few samples to grade");
    // Foot points by continuity.
    let mut us: Vec<f64> = Vec::with_capacity(n);
    let mut radial_max = 0.0f64;
    for (i, (_, p)) in samples.iter().enumerate() {
        let seed = match i {
            0 => lo,
            1 => us[0] + (hi - lo) * 1e-4,
            _ => (2.0 * us[i - 1] - us[i - 2]).clamp(lo, hi),
        };
        let mut u: f64 = seed;
        for _ in 0..50 {
            let [c, c1, c2] = curve.eval(u);
            let r = sub(c, *p);
            let g = dot(r, c1);
            let gp = dot(c1, c1) + dot(r, c2);
            let next = (u - g / if gp > 0.0 { gp } else { dot(c1, c1) }).clamp(lo, hi);
            if (next - u).abs() <= 1e-16 * (1.0 + u.abs()) {
                u = next;
                break;
            }
            u = next;
        }
        radial_max = radial_max.max(norm(sub(curve.point(u), *p)));
        us.push(u);
    }
    // Speeds, without the final interval.
    let (mut dev, mut vmin, mut vmax) = (0.0f64, f64::INFINITY, 0.0f64);
    for i in 0..n - 2 {
        let v = norm(sub(samples[i + 1].1, samples[i].1)) / (samples[i + 1].0 - samples[i].0);
        dev = dev.max((v - feed).abs());
        vmin = vmin.min(v);
        vmax = vmax.max(v);
    }
    // Chord errors.
    let interval_error = |i: usize, s: f64| {
        let u = us[i] + (us[i + 1] - us[i]) * s;
        segment_distance(curve.point(u), samples[i].1, samples[i + 1].1)
    };
    let mut worst: Vec<(f64, usize)> = (0..n - 1)
        .map(|i| {
            (
                (0..=16)
                    .map(|k| interval_error(i, k as f64 / 16.0))
                    .fold(0.0, f64::max),
                i,
            )
        })
        .collect();
    worst.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut chord_max = worst[0].0;
    for &(_, i) in worst.iter().take(50) {
        // Golden section on [0, 1].
        let (mut a, mut b) = (0.0, 1.0);
        let g = 0.5 * (5f64.sqrt() - 1.0);
        for _ in 0..60 {
            let (x1, x2) = (b - g * (b - a), a + g * (b - a));
            if interval_error(i, x1) > interval_error(i, x2) {
                b = x2;
            } else {
                a = x1;
            }
        }
        chord_max = chord_max.max(interval_error(i, 0.5 * (a + b)));
    }
    let backward_steps = us.windows(2).filter(|w| w[1] < w[0] - 1e-12).count();
    Report {
        samples: n,
        max_speed_dev: dev,
        speed_min: vmin,
        speed_max: vmax,
        radial_max,
        chord_max,
        first_to_start: norm(sub(samples[0].1, curve.point(lo))),
        last_to_end: norm(sub(samples[n - 1].1, curve.point(hi))),
        backward_steps,
        u_first: us[0],
        u_last: us[n - 1],
        total_time: samples[n - 1].0 - samples[0].0,
    }
}

/// The reference table (`reference-results.md`): period s, feed mm/s, weights
/// all 1, and max |v - F| for first-order, second-order, speed-controlled and
/// exact (mm/s).
pub const REFERENCE: [(f64, f64, bool, [f64; 4]); 6] = [
    (0.002, 200.0, false, [5.167, 0.402, 3.28e-3, 1.13e-9]),
    (0.003, 200.0, false, [7.874, 0.386, 1.13e-2, 7.6e-10]),
    (0.001, 200.0, false, [2.544, 0.155, 4.01e-4, 2.3e-9]),
    (0.002, 100.0, false, [1.272, 0.0776, 2.01e-4, 1.2e-9]),
    (0.002, 400.0, false, [21.34, 1.940, 5.45e-2, 1.1e-9]),
    (0.002, 200.0, true, [0.575, 0.170, 4.72e-6, 4.6e-11]),
];

/// Largest |v - F| the exact interpolator may show (the double-precision
/// floor: one ulp of u moves the thesis curve up to 4.7e-12 mm, 2.4e-9 mm/s
/// at 2 ms and 4.7e-9 mm/s at 1 ms).
pub fn exact_limit(period_s: f64) -> f64 {
    if period_s >= 0.002 { 2.5e-9 } else { 5e-9 }
}

/// Checks a graded run against its reference row; `which` is 0..4 (first,
/// second, speed-controlled, exact).
pub fn check_row(report: &Report, period_s: f64, feed: f64, which: usize, reference: f64) {
    let name = ["first-order", "second-order", "speed-controlled", "exact"][which];
    let ctx = format!("{name} at {period_s} s, {feed} mm/s");
    if which == 3 {
        assert!(
            report.max_speed_dev <= exact_limit(period_s),
            "{ctx}: max |v-F| {:e}",
            report.max_speed_dev
        );
    } else {
        let rel = (report.max_speed_dev - reference).abs() / reference;
        assert!(
            rel <= 0.01,
            "{ctx}: max |v-F| {} vs reference {reference} ({:.2}% off)",
            report.max_speed_dev,
            rel * 100.0
        );
    }
    assert!(
        report.radial_max <= 1e-9,
        "{ctx}: a sample is {:e} mm off the curve",
        report.radial_max
    );
    assert!(
        report.first_to_start == 0.0 && report.last_to_end <= 1e-12,
        "{ctx}: ends {:e} {:e}",
        report.first_to_start,
        report.last_to_end
    );
    assert_eq!(report.backward_steps, 0, "{ctx}");
    assert!(
        report.u_first == 0.0 && (report.u_last - 1.0).abs() < 1e-9,
        "{ctx}: u {} .. {}",
        report.u_first,
        report.u_last
    );
}
