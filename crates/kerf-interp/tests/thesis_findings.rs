//! The reference's findings about the thesis, checked: eq. (13)'s sign typo,
//! the +-5e-12 mm/s that only the linearised point reaches, and the
//! second-order figure off the knot-straddling steps.

#[allow(dead_code)]
#[path = "../examples/thesis_findings.rs"]
mod findings;

use findings::{
    Eq13Literal, WEIGHTS, linearised_speed_dev, second_order_off_knots, speeds, thesis,
};
use kerf_interp::{Interpolator, SpeedControlled};

#[test]
fn eq13_as_printed_goes_negative_hundreds_of_times_and_crawls() {
    let (v, _, stats) = speeds(&thesis(WEIGHTS), Eq13Literal::default(), 0.002, 200.0);
    assert!(stats.negative_discriminants > 100, "{stats:?}");
    let slowest = v.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(slowest < 2.0, "slowest step {slowest} mm/s");
}

#[test]
fn the_cross_product_never_goes_negative_on_the_thesis_curve_even_at_5000_mm_s() {
    for feed in [200.0, 1000.0, 5000.0] {
        let (_, _, stats) = speeds(&thesis(WEIGHTS), SpeedControlled::default(), 0.002, feed);
        assert_eq!(stats.negative_discriminants, 0, "F = {feed}");
        assert_eq!(SpeedControlled::default().name(), "speed-controlled");
    }
}

#[test]
fn five_e_minus_12_is_the_linearised_point_not_the_curve() {
    let curve = thesis(WEIGHTS);
    let linear = linearised_speed_dev(&curve, 0.002, 200.0);
    assert!(linear < 1e-10, "{linear}");
    let (v, _, _) = speeds(&curve, SpeedControlled::default(), 0.002, 200.0);
    let on_curve = v.iter().map(|x| (x - 200.0).abs()).fold(0.0, f64::max);
    assert!((on_curve - 3.28e-3).abs() < 0.01 * 3.28e-3, "{on_curve}");
}

#[test]
fn second_order_is_0_151_off_the_knot_straddling_steps() {
    let (all, off) = second_order_off_knots(&thesis(WEIGHTS));
    assert!(
        (all - 0.402).abs() < 0.004 && (off - 0.151).abs() < 0.0015,
        "{all} {off}"
    );
}
