//! Converts one program and prints timing: `cargo run --release -p kerf-grbl --example convert_file FILE [TOL]`.
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let Some(file) = args.get(1) else {
        eprintln!("usage: convert_file FILE [TOLERANCE_MM]");
        std::process::exit(2);
    };
    let tol = args.get(2).and_then(|t| t.parse().ok()).unwrap_or(0.005);
    let text = std::fs::read_to_string(file).unwrap_or_else(|e| {
        eprintln!("{file}: {e}");
        std::process::exit(2)
    });
    let t = std::time::Instant::now();
    let options = kerf_grbl::convert::ConvertOptions {
        tolerance_mm: tol,
        ..Default::default()
    };
    match kerf_grbl::convert::convert_program(&text, file, kerf_gcode::Config::default(), &options)
    {
        Ok(c) => eprintln!(
            "{file}: {} lines, {:?}, {:.2} s",
            c.lines.len(),
            c.stats,
            t.elapsed().as_secs_f64()
        ),
        Err(e) => eprintln!("{e}"),
    }
}
