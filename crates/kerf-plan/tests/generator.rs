//! The generator on analytic paths: the sample stream itself is checked by
//! finite differences against the limits.

use kerf_geom::Point;
mod common;
use common::fd_ratios;
use kerf_plan::speed::speed_limit;
use kerf_plan::{Generator, Limits, Node, Window};

type P2 = Point<2>;

/// A circle of radius `r` (full turn) as nodes every `deg` degrees.
fn circle_nodes(r: f64, deg: f64, feed: f64, limits: &Limits<2>) -> Vec<Node<2>> {
    let n = (360.0 / deg).round() as usize;
    (0..=n)
        .map(|i| {
            let th = (i as f64 / n as f64) * std::f64::consts::TAU;
            let t = P2::new(-th.sin(), th.cos());
            let k = P2::new(-th.cos(), -th.sin()) / r;
            let kp = P2::new(th.sin(), -th.cos()) / (r * r);
            let (v, limit) = speed_limit(&t, &k, &kp, limits);
            let mut node = Node::straight(r * th, t, feed);
            node.curvature = k;
            node.curvature_rate = kp;
            node.v_limit_mm_s = v;
            node.limit = limit;
            node
        })
        .collect()
}

fn line_node(s: f64, t: P2, feed: f64, limits: &Limits<2>) -> Node<2> {
    let mut n = Node::straight(s, t, feed);
    let (v, limit) = speed_limit(&t, &P2::zeros(), &P2::zeros(), limits);
    n.v_limit_mm_s = v;
    n.limit = limit;
    n
}

fn run(window: &Window<2>, limits: &Limits<2>, max_steps: usize) -> (Vec<f64>, Generator<2>) {
    let mut g = Generator::<2>::at_rest(0.0);
    let mut s = vec![0.0];
    for _ in 0..max_steps {
        let m = g.step(window, limits);
        s.push(m.s_mm);
        if g.is_idle(window) {
            break;
        }
    }
    (s, g)
}

/// Largest per-axis |v|, |a|, |j| by finite differences, as fractions of the limits.

#[test]
fn a_line_starts_and_ends_at_rest_exactly_within_every_limit() {
    let limits = Limits::<2>::uniform(0.001, 200.0, 2000.0, 50_000.0);
    let t = P2::new(1.0, 1.0).normalize();
    let mut w = Window::new();
    w.extend(
        [
            line_node(0.0, t, 300.0, &limits),
            line_node(100.0, t, 300.0, &limits),
        ],
        &limits,
    );
    let (s, g) = run(&w, &limits, 100_000);
    assert_eq!(*s.last().unwrap(), 100.0, "ends exactly on the end point");
    let p: Vec<P2> = s.iter().map(|&s| t * s).collect();
    let r = fd_ratios(&p, &limits);
    assert!(r.iter().all(|&x| x <= 1.0 + 1e-6), "{r:?} {:?}", g.stats());
    assert_eq!(g.stats().overshoots, 0);
    // Time-optimal S-curve for 100 mm at these limits along the diagonal
    // (tangential limits sqrt(2) times the axis' ones): under 0.75 s.
    let time = (s.len() - 1) as f64 * limits.period_s;
    assert!(time < 0.9, "{time}");
}

#[test]
fn a_circle_is_followed_within_every_axis_limit() {
    for jerk in [50_000.0, 1e7] {
        let limits = Limits::<2>::uniform(0.001, 200.0, 2000.0, jerk);
        let r = 10.0;
        let mut w = Window::new();
        w.extend(circle_nodes(r, 1.0, 200.0, &limits), &limits);
        let (s, g) = run(&w, &limits, 100_000);
        let len = std::f64::consts::TAU * r;
        assert!(
            (s.last().unwrap() - len).abs() < 1e-9,
            "jerk {jerk}: ends at {} of {len}, {} steps, {:?}",
            s.last().unwrap(),
            s.len(),
            g.stats()
        );
        let p: Vec<P2> = s
            .iter()
            .map(|&s| P2::new((s / r).cos(), (s / r).sin()) * r)
            .collect();
        let ratios = fd_ratios(&p, &limits);
        assert!(
            ratios.iter().all(|&x| x <= 1.0 + 1e-3),
            "jerk {jerk}: {ratios:?} {:?}",
            g.stats()
        );
        assert_eq!(g.stats().overshoots, 0);
        // The speed limit of the circle: per axis, centripetal
        // sqrt(0.95 * 0.97 * 2000 / |K_i|) >= 136 mm/s, or the change of curvature
        // (0.3 J_i / |K'_i|)^(1/3) >= 114 mm/s at J = 50 000.
        let lowest = w
            .iter()
            .map(|n| n.v_limit_mm_s)
            .fold(f64::INFINITY, f64::min);
        let highest = w.iter().map(|n| n.v_limit_mm_s).fold(0.0, f64::max);
        let v_top = s
            .windows(2)
            .map(|w| (w[1] - w[0]) / limits.period_s)
            .fold(0.0, f64::max);
        assert!(
            v_top > 0.97 * lowest && v_top <= highest,
            "jerk {jerk}: top speed {v_top}, limits {lowest}..{highest}"
        );
    }
}
