//! The `kerf` command line.

fn main() {
    println!("kerf");
}
