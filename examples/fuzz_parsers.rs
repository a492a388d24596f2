//! Long mutation-fuzzing run over every parser (issue 11): `cargo run --release --example
//! fuzz_parsers [CASES_PER_TARGET] [SEED]` (default 130,000 per target: 8 targets with all of
//! them — CLI numbers, manifest, TOA5, wide and long CSV, ERD, profile CSV, MCAP — and two
//! with a tenth — re-signed MCAP, bridge model —, 1.07 M cases in all). Prints one line per target and
//! exits with 1 if any case panicked or a mutated MCAP file was accepted.

mod support {
    #![allow(dead_code)]
    include!("../tests/support/common.rs");
}
#[path = "../tests/support/fuzz/mod.rs"]
mod fuzz;

fn main() {
    let mut args = std::env::args().skip(1);
    let cases: u64 = args.next().and_then(|v| v.parse().ok()).unwrap_or(130_000);
    let seed: u64 = args.next().and_then(|v| v.parse().ok()).unwrap_or(1);
    // Panics are caught and counted; keep their default messages off the terminal.
    std::panic::set_hook(Box::new(|_| {}));
    let scratch = std::env::temp_dir().join(format!("bb-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).expect("scratch directory");
    let t0 = std::time::Instant::now();
    let outcomes = fuzz::run_all(&scratch, seed, cases);
    let _ = std::fs::remove_dir_all(&scratch);
    print!("{}", fuzz::report(&outcomes));
    let total: u64 = outcomes.iter().map(|o| o.cases).sum();
    let bad: usize = outcomes
        .iter()
        .map(|o| o.panics.len() + o.violations.len())
        .sum();
    println!(
        "total: {total} cases in {:.1} s, {bad} panics or violations (seed {seed})",
        t0.elapsed().as_secs_f64()
    );
    std::process::exit(if bad == 0 { 0 } else { 1 });
}
