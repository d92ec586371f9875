//! Figures of the grbl conversion (issues 7 and 14): G2/G3/G1 blocks for the
//! thesis curve at 1, 5 and 10 um, beside the G1 blocks of a chord
//! approximation, for boards with grbl's arc tolerance `$12` at 0 (the arcs
//! taken as exact: the text alone), 0.001 and 0.002 mm (grbl's default).
//!
//! `cargo run --release -p kerf-grbl --example grbl_figures`

use std::time::Instant;

use kerf_geom::Nurbs;
use kerf_grbl::convert::{GrblArcs, chord_blocks, fit_nurbs};

fn main() {
    let curve: Nurbs<3> = kerf_geom::reference::thesis(kerf_geom::reference::THESIS_WEIGHTS);
    println!("thesis curve (degree 2, 7 control points), 4 printed decimals");
    println!(
        "| tolerance | $12 | G2/G3 | G1 | blocks | checked max deviation (executed) | chord approximation G1 | ratio | fit time |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for tol_um in [1.0, 5.0, 10.0] {
        let tol = tol_um * 1e-3;
        let chords = chord_blocks(&curve, tol);
        for arc_tol in [0.0, 0.001, 0.002] {
            let t = Instant::now();
            let fit = fit_nurbs(&curve, tol, 4, &GrblArcs::new(arc_tol)).expect("a fit");
            let elapsed = t.elapsed();
            println!(
                "| {tol_um} um | {arc_tol} | {} | {} | {} | {:.3} um | {chords} | {:.1}x | {:.2} s |",
                fit.arcs(),
                fit.lines(),
                fit.blocks.len(),
                fit.max_deviation_mm * 1e3,
                chords as f64 / fit.blocks.len() as f64,
                elapsed.as_secs_f64()
            );
        }
    }
}
