//! The peer of the smoother's benchmark: grbl 1.1's planner (planner.c) as an
//! estimator of program time over a polyline. Per block: the nominal speed
//! is the feed limited by every axis' velocity along the block, the
//! acceleration every axis' acceleration along it; at each junction the
//! speed is limited by the junction deviation (the speed at which a circle
//! tangent to both blocks, `junction_deviation_mm` from the corner, takes the
//! junction's acceleration); forward and backward passes from rest to rest;
//! each block a trapezoid. No jerk limit, as in grbl.

use kerf_geom::Point;

/// A straight block: from the previous point to `to` at `feed_mm_s`
/// (infinite: a rapid, at the axes' velocity).
pub struct Block<const D: usize> {
    pub to: Point<D>,
    pub feed_mm_s: f64,
}

/// Program time, seconds, of `blocks` from `start`, at rest at both ends.
pub fn time<const D: usize>(
    start: Point<D>,
    blocks: &[Block<D>],
    vel_mm_s: [f64; D],
    accel_mm_s2: [f64; D],
    junction_deviation_mm: f64,
) -> f64 {
    struct B {
        len: f64,
        nominal: f64,
        accel: f64,
        max_entry2: f64,
        entry2: f64,
    }
    let limit = |u: &Point<D>, max: &[f64; D]| -> f64 {
        (0..D)
            .filter(|&i| u[i].abs() > 1e-12)
            .map(|i| max[i] / u[i].abs())
            .fold(f64::INFINITY, f64::min)
    };
    let mut bs: Vec<B> = Vec::with_capacity(blocks.len());
    let mut from = start;
    let mut prev_u: Option<Point<D>> = None;
    let mut prev_nominal = 0.0;
    for b in blocks {
        let d = b.to - from;
        let len = d.norm();
        from = b.to;
        if len <= 1e-9 {
            continue;
        }
        let u = d / len;
        let nominal = b.feed_mm_s.min(limit(&u, &vel_mm_s));
        let accel = limit(&u, &accel_mm_s2);
        let junction2 = match prev_u {
            None => 0.0,
            Some(pu) => {
                let cos = -pu.dot(&u);
                if cos > 0.999_999 {
                    0.0
                } else if cos < -0.999_999 {
                    f64::INFINITY
                } else {
                    let ju = (u - pu).normalize();
                    let ja = limit(&ju, &accel_mm_s2);
                    let sin_half = (0.5 * (1.0 - cos)).sqrt();
                    ja * junction_deviation_mm * sin_half / (1.0 - sin_half)
                }
            }
        };
        let max_entry2 = junction2
            .min(nominal * nominal)
            .min(prev_nominal * prev_nominal);
        bs.push(B {
            len,
            nominal,
            accel,
            max_entry2,
            entry2: 0.0,
        });
        prev_u = Some(u);
        prev_nominal = nominal;
    }
    let n = bs.len();
    if n == 0 {
        return 0.0;
    }
    // Backward pass: from rest at the end.
    let mut next_entry2 = 0.0;
    for b in bs.iter_mut().rev() {
        b.entry2 = b.max_entry2.min(next_entry2 + 2.0 * b.accel * b.len);
        next_entry2 = b.entry2;
    }
    // Forward pass: from rest at the start.
    bs[0].entry2 = 0.0;
    for i in 0..n - 1 {
        let reach = bs[i].entry2 + 2.0 * bs[i].accel * bs[i].len;
        if bs[i + 1].entry2 > reach {
            bs[i + 1].entry2 = reach;
        }
    }
    let mut t = 0.0;
    for i in 0..n {
        let b = &bs[i];
        let v0 = b.entry2.sqrt();
        let v1 = if i + 1 < n {
            bs[i + 1].entry2.sqrt()
        } else {
            0.0
        };
        let a = b.accel;
        let vc = b.nominal;
        // Peak speed of an accelerate-decelerate profile over the block.
        let peak2 = (2.0 * a * b.len + v0 * v0 + v1 * v1) / 2.0;
        if peak2 <= vc * vc {
            let vp = peak2.sqrt();
            t += (vp - v0) / a + (vp - v1) / a;
        } else {
            let d_acc = (vc * vc - v0 * v0) / (2.0 * a);
            let d_dec = (vc * vc - v1 * v1) / (2.0 * a);
            t += (vc - v0) / a + (vc - v1) / a + (b.len - d_acc - d_dec) / vc;
        }
    }
    t
}

/// The estimator on cases with a closed form, run before the figures.
pub fn self_check() {
    type P = Point<2>;
    // One 100 mm line at 50 mm/s, 1000 mm/s²: 0.05 s up, 0.05 s down,
    // 97.5 mm at speed.
    let t = time(
        P::zeros(),
        &[Block {
            to: P::new(100.0, 0.0),
            feed_mm_s: 50.0,
        }],
        [200.0, 200.0],
        [1000.0, 1000.0],
        0.01,
    );
    assert!((t - (0.1 + 97.5 / 50.0)).abs() < 1e-12, "{t}");
    // A right angle: the junction speed is sqrt(a δ s / (1 - s)), s = sin 45°,
    // the acceleration along the diagonal a / cos 45°.
    let t2 = time(
        P::zeros(),
        &[
            Block {
                to: P::new(100.0, 0.0),
                feed_mm_s: 50.0,
            },
            Block {
                to: P::new(100.0, 100.0),
                feed_mm_s: 50.0,
            },
        ],
        [200.0, 200.0],
        [1000.0, 1000.0],
        0.01,
    );
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let vj = (1000.0 * std::f64::consts::SQRT_2 * 0.01 * s / (1.0 - s)).sqrt();
    let ramp = |v0: f64| (50.0 - v0) / 1000.0;
    let dist = |v0: f64| (2500.0 - v0 * v0) / 2000.0;
    let expect = 2.0 * (ramp(0.0) + ramp(vj)) + (200.0 - 2.0 * dist(0.0) - 2.0 * dist(vj)) / 50.0;
    assert!((t2 - expect).abs() < 1e-9, "{t2} {expect}");
}
