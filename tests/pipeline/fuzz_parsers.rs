//! Fuzzing on stable (issue 11): a short mutation run over every parser — manifest, TOA5,
//! wide and long CSV, ERD and CSV profiles, the MCAP reader (open, verify, info) and bridge
//! models — must see no panic, and no mutated MCAP file may be accepted. The long run is
//! `cargo run --release --example fuzz_parsers` (see README, "Reliability").

#[test]
fn every_parser_survives_mutated_inputs() {
    let scratch = std::env::temp_dir().join(format!("bb-fuzz-test-{}", std::process::id()));
    std::fs::create_dir_all(&scratch).unwrap();
    // About 10 s in release on the 2-core reference machine.
    let cases = std::env::var("BRIDGEBOUNDS_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(3000);
    let outcomes = crate::fuzz::run_all(&scratch, 11, cases);
    let _ = std::fs::remove_dir_all(&scratch);
    let report = crate::fuzz::report(&outcomes);
    eprintln!("{report}");
    for o in &outcomes {
        assert!(o.panics.is_empty() && o.violations.is_empty(), "{report}");
        assert!(
            o.refused > 0,
            "{}: no mutation was refused — is the target wired?\n{report}",
            o.target
        );
    }
}

#[test]
fn mutation_is_deterministic() {
    use rand::SeedableRng;
    let mut a = b"time,value\n0,1.5\n".to_vec();
    let mut b = a.clone();
    crate::fuzz::mutate(&mut rand_chacha::ChaCha8Rng::seed_from_u64(7), &mut a);
    crate::fuzz::mutate(&mut rand_chacha::ChaCha8Rng::seed_from_u64(7), &mut b);
    assert_eq!(a, b);
}
