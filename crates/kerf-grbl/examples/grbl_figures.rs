//! Figures of the grbl conversion (issue 7): G2/G3/G1 blocks for the thesis
//! curve at 1, 5 and 10 um, beside the G1 blocks of a chord approximation.
//!
//! `cargo run --release -p kerf-grbl --example grbl_figures`

use std::time::Instant;

use kerf_geom::{Nurbs, Point};
use kerf_grbl::convert::{chord_blocks, fit_nurbs};

fn main() {
    let points = [
        (0.0, 0.0),
        (-150.0, -150.0),
        (-150.0, 150.0),
        (0.0, 0.0),
        (150.0, -150.0),
        (150.0, 150.0),
        (0.0, 0.0),
    ]
    .map(|(x, y)| Point::<3>::new(x, y, 0.0))
    .to_vec();
    let curve = Nurbs::new(
        2,
        points,
        vec![1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0],
        vec![0.0, 0.0, 0.0, 0.25, 0.5, 0.5, 0.75, 1.0, 1.0, 1.0],
    )
    .expect("the thesis curve is valid");
    println!("thesis curve (degree 2, 7 control points), 4 printed decimals");
    println!(
        "| tolerance | G2/G3 | G1 | blocks | checked max deviation | chord approximation G1 | ratio | fit time |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for tol_um in [1.0, 5.0, 10.0] {
        let tol = tol_um * 1e-3;
        let t = Instant::now();
        let fit = fit_nurbs(&curve, tol, 4).expect("a fit");
        let elapsed = t.elapsed();
        let chords = chord_blocks(&curve, tol);
        println!(
            "| {tol_um} um | {} | {} | {} | {:.3} um | {chords} | {:.1}x | {:.2} s |",
            fit.arcs(),
            fit.lines(),
            fit.blocks.len(),
            fit.max_deviation_mm * 1e3,
            chords as f64 / fit.blocks.len() as f64,
            elapsed.as_secs_f64()
        );
    }
}
