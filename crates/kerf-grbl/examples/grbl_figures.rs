//! Figures of the grbl conversion (issue 7): G2/G3/G1 blocks for the thesis
//! curve at 1, 5 and 10 um, beside the G1 blocks of a chord approximation.
//!
//! `cargo run --release -p kerf-grbl --example grbl_figures`

use std::time::Instant;

use kerf_geom::Nurbs;
use kerf_grbl::convert::{chord_blocks, fit_nurbs};

fn main() {
    let curve: Nurbs<3> = kerf_geom::reference::thesis(kerf_geom::reference::THESIS_WEIGHTS);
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
