//! Mutation fuzzing of every parser on stable Rust, shared by `tests/fuzz_parsers.rs` (a short
//! run in `cargo test`) and `examples/fuzz_parsers.rs` (a long one).
//!
//! Each target starts from a valid input of the fixture campaign (the manifest, a TOA5 file, a
//! wide and a long CSV, an ERD and a CSV profile, the ingested MCAP file, a bridge model) and
//! applies 1–4 random mutations from a seeded ChaCha8 stream: bit flips, bytes set to
//! separators or digits, deleted, duplicated or inserted ranges, truncation, and numeric
//! tokens swapped for `nan`, `inf`, `-1`, `0`, `1e308` or `999999999999`. The parser must
//! return `Ok` or `Err`: a panic is caught and counted with the seed that reproduces it, and
//! an abort (an allocation of 10¹⁸ bytes) would end the run. For the MCAP file the property
//! is stronger: every single-bit flip is refused (the CRCs cover every byte).
#![allow(dead_code)]

#[path = "../../../src/cli/args.rs"]
pub mod args;

use bridgebounds::campaign::{Manifest, RawFile, RoadProfileFile};
use bridgebounds::ingest::{profile, read, table};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

pub fn fixture_dir() -> PathBuf {
    crate::support::root().join("tests/fixtures/campaign")
}

/// What a run of one target found.
#[derive(Debug, Default, Clone)]
pub struct Outcome {
    pub target: &'static str,
    pub cases: u64,
    pub accepted: u64,
    pub refused: u64,
    /// `(case seed, panic message)` of every panic.
    pub panics: Vec<(u64, String)>,
    /// Cases whose result broke the target's property (e.g. a flipped MCAP accepted).
    pub violations: Vec<(u64, String)>,
    pub seconds: f64,
}

const TOKENS: [&[u8]; 9] = [
    b"nan",
    b"inf",
    b"-1",
    b"0",
    b"1e308",
    b"999999999999",
    b"-0",
    b"\"",
    b"",
];
const BYTES: [u8; 10] = [b'\n', b'\r', b',', b'"', b' ', b'9', b'-', b'.', 0, 0xFF];

/// Applies 1–4 random mutations to `data`.
pub fn mutate(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
    for _ in 0..rng.random_range(1..=4) {
        let n = data.len();
        match rng.random_range(0..8) {
            0 if n > 0 => {
                let i = rng.random_range(0..n);
                data[i] ^= 1 << rng.random_range(0..8);
            }
            1 if n > 0 => {
                let i = rng.random_range(0..n);
                data[i] = BYTES[rng.random_range(0..BYTES.len())];
            }
            2 if n > 0 => {
                let a = rng.random_range(0..n);
                let b = (a + rng.random_range(1..=64)).min(n);
                data.drain(a..b);
            }
            3 if n > 0 => {
                let a = rng.random_range(0..n);
                let b = (a + rng.random_range(1..=256)).min(n);
                let piece: Vec<u8> = data[a..b].to_vec();
                let at = rng.random_range(0..=data.len());
                data.splice(at..at, piece);
            }
            4 => {
                let at = rng.random_range(0..=n);
                let len = rng.random_range(1..=16);
                let mut piece = vec![0u8; len];
                rng.fill_bytes(&mut piece);
                data.splice(at..at, piece);
            }
            5 if n > 0 => data.truncate(rng.random_range(0..n)),
            6 => replace_number(rng, data),
            _ if n > 0 => {
                let i = rng.random_range(0..n);
                data[i] = rng.random();
            }
            _ => data.push(b'0'),
        }
    }
}

/// Replaces a random run of digits by one of [`TOKENS`].
fn replace_number(rng: &mut ChaCha8Rng, data: &mut Vec<u8>) {
    if data.is_empty() {
        return;
    }
    let start = rng.random_range(0..data.len());
    let Some(a) = (start..data.len()).find(|&i| data[i].is_ascii_digit()) else {
        return;
    };
    let b = (a..data.len())
        .find(|&i| !(data[i].is_ascii_digit() || data[i] == b'.'))
        .unwrap_or(data.len());
    let tok = TOKENS[rng.random_range(0..TOKENS.len())];
    data.splice(a..b, tok.iter().copied());
}

/// Runs `cases` mutated inputs through `parse`; `Ok(true)` counts as accepted, `Ok(false)` as
/// refused, `Err(message)` as a violation of the target's property.
pub fn run_target(
    target: &'static str,
    seed: u64,
    cases: u64,
    base: &[u8],
    mut parse: impl FnMut(&[u8]) -> Result<bool, String>,
) -> Outcome {
    let t0 = std::time::Instant::now();
    let mut out = Outcome {
        target,
        ..Default::default()
    };
    let mut data = Vec::with_capacity(base.len() * 2);
    for k in 0..cases {
        let case_seed = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ k;
        let mut rng = ChaCha8Rng::seed_from_u64(case_seed);
        data.clear();
        data.extend_from_slice(base);
        mutate(&mut rng, &mut data);
        out.cases += 1;
        match catch_unwind(AssertUnwindSafe(|| parse(&data))) {
            Ok(Ok(true)) => out.accepted += 1,
            Ok(Ok(false)) => out.refused += 1,
            Ok(Err(v)) => out.violations.push((case_seed, v)),
            Err(p) => {
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                out.panics.push((case_seed, msg));
            }
        }
    }
    out.seconds = t0.elapsed().as_secs_f64();
    out
}

/// The fixture's manifest, and the bytes of a file it names.
pub struct Fixture {
    pub manifest_text: String,
    pub manifest: Manifest,
    pub mcap: Vec<u8>,
}

impl Fixture {
    /// Loads the fixture and ingests it into `scratch/fixture.mcap`.
    pub fn load(scratch: &Path) -> Fixture {
        let dir = fixture_dir();
        let manifest_text = std::fs::read_to_string(dir.join("campaign.toml")).unwrap();
        let manifest = Manifest::from_toml_str(&manifest_text, "campaign.toml").unwrap();
        let out = scratch.join("fixture.mcap");
        let _ = std::fs::remove_file(&out);
        bridgebounds::ingest::ingest(&dir, &out, &bridgebounds::progress::Silent)
            .expect("ingest fixture");
        let mcap = std::fs::read(&out).unwrap();
        Fixture {
            manifest_text,
            manifest,
            mcap,
        }
    }

    fn raw_file(&self, path: &str) -> (&RawFile, u64) {
        for r in &self.manifest.runs {
            if let Some(f) = r.files.iter().find(|f| f.path == path) {
                return (f, r.start.unix_ns());
            }
        }
        panic!("no file {path} in the fixture manifest")
    }

    fn profile_spec(&self, path: &str) -> &RoadProfileFile {
        self.manifest
            .road_profiles
            .iter()
            .find(|p| p.path == path)
            .unwrap()
    }
}

fn table_target(fx: &Fixture, name: &'static str, path: &str, seed: u64, cases: u64) -> Outcome {
    let base = std::fs::read(fixture_dir().join(path)).unwrap();
    let (spec, start) = fx.raw_file(path);
    let ctx = table::FileContext {
        manifest: &fx.manifest,
        shown: path,
        spec,
        run_start_ns: start,
        utc_offset: spec
            .utc_offset
            .map(|o| o.0)
            .unwrap_or_else(|| fx.manifest.utc_offset()),
        part: false,
    };
    assert!(
        read::read_table(&ctx, &base).is_ok(),
        "{path}: the unmutated file must parse"
    );
    run_target(name, seed, cases, &base, |d| {
        Ok(read::read_table(&ctx, d).is_ok())
    })
}

fn profile_target(fx: &Fixture, name: &'static str, path: &str, seed: u64, cases: u64) -> Outcome {
    let full = fixture_dir().join(path);
    let base = std::fs::read(&full).unwrap();
    let spec = fx.profile_spec(path);
    assert!(
        profile::read_profile(spec, path, &full, &base).is_ok(),
        "{path} must parse"
    );
    run_target(name, seed, cases, &base, |d| {
        Ok(profile::read_profile(spec, path, &full, d).is_ok())
    })
}

fn manifest_target(fx: &Fixture, seed: u64, cases: u64) -> Outcome {
    run_target("manifest", seed, cases, fx.manifest_text.as_bytes(), |d| {
        Ok(std::str::from_utf8(d)
            .map(|t| Manifest::from_toml_str(t, "campaign.toml").is_ok())
            .unwrap_or(false))
    })
}

fn bridge_target(seed: u64, cases: u64) -> Outcome {
    use bridgebounds::model::bridge::{Bridge, BridgeSpec};
    let path = crate::support::root().join("recordings/cypress-bayou/bridge.toml");
    let base = std::fs::read(&path).unwrap();
    let spec: BridgeSpec = toml::from_str(std::str::from_utf8(&base).unwrap()).unwrap();
    assert!(
        Bridge::from_spec(spec, &path).is_ok(),
        "the unmutated bridge must build"
    );
    run_target("bridge model", seed, cases, &base, |d| {
        let Ok(text) = std::str::from_utf8(d) else {
            return Ok(false);
        };
        let Ok(spec) = toml::from_str::<BridgeSpec>(text) else {
            return Ok(false);
        };
        Ok(Bridge::from_spec(spec, Path::new("bridge.toml")).is_ok())
    })
}

/// MCAP reader: with one to four mutations the file must be refused (the CRCs and length
/// checks cover every byte), whatever the reader of the pipeline is: open, verify, info.
fn mcap_target(fx: &Fixture, seed: u64, cases: u64) -> Outcome {
    use bridgebounds::store::{verify_bytes, CampaignReader, FileInfo};
    let p = Path::new("fuzz.mcap");
    assert!(CampaignReader::from_bytes(p, fx.mcap.clone()).is_ok());
    run_target("mcap", seed, cases, &fx.mcap, |d| {
        let opened = CampaignReader::from_bytes(p, d.to_vec()).is_ok();
        let verified = verify_bytes(d, "fuzz.mcap").is_ok();
        let _ = FileInfo::from_bytes(d, "fuzz.mcap");
        if d == fx.mcap.as_slice() {
            return Ok(true);
        }
        if opened || verified {
            return Err(format!(
                "a mutated file was accepted (open {opened}, verify {verified})"
            ));
        }
        Ok(false)
    })
}

/// Recomputes the data-section and summary CRCs of a mutated file, as someone editing a file
/// on purpose would, so that the mutation reaches the decoder. Leaves files whose footer or
/// DataEnd record no longer sits where it should as they are.
pub fn resign(d: &mut [u8]) {
    let n = d.len();
    if n < 8 + 29 + 13 + 8 {
        return;
    }
    let f = n - 8 - 29;
    let ss = u64::from_le_bytes(d[f + 9..f + 17].try_into().unwrap()) as usize;
    if ss < 8 + 13 || ss > f {
        return;
    }
    let de = ss - 13;
    let crc = crc32fast::hash(&d[..de]);
    d[de + 9..de + 13].copy_from_slice(&crc.to_le_bytes());
    let crc = crc32fast::hash(&d[ss..f + 25]);
    d[f + 25..f + 29].copy_from_slice(&crc.to_le_bytes());
}

/// MCAP reader on re-signed mutations (see [`resign`]): the CRCs no longer protect the
/// decoder, so this exercises the length checks. Accepted or refused, never a panic or abort.
fn mcap_resigned_target(fx: &Fixture, seed: u64, cases: u64) -> Outcome {
    use bridgebounds::store::{verify_bytes, CampaignReader, FileInfo};
    let p = Path::new("fuzz.mcap");
    let mut buf = Vec::new();
    run_target("mcap resigned", seed, cases, &fx.mcap, |d| {
        buf.clear();
        buf.extend_from_slice(d);
        resign(&mut buf);
        let opened = CampaignReader::from_bytes(p, buf.clone());
        let ok = match opened {
            Ok(r) => {
                let _ = r.all_sensor_series();
                let _ = r.road_profile();
                r.verify().is_ok()
            }
            Err(_) => false,
        };
        let _ = verify_bytes(&buf, "fuzz.mcap");
        let _ = FileInfo::from_bytes(&buf, "fuzz.mcap");
        Ok(ok)
    })
}

/// The CLI's numeric value parsers (`src/cli/args.rs`) on mutated numbers: whatever they
/// accept must satisfy the range they promise.
fn args_target(seed: u64, cases: u64) -> Outcome {
    let promise = |s: &str| -> Result<bool, String> {
        let mut accepted = false;
        let mut check = |name: &str, r: Result<f64, String>, ok: &dyn Fn(f64) -> bool| {
            if let Ok(v) = r {
                accepted = true;
                if !(v.is_finite() && ok(v)) {
                    return Err(format!("{name}({s:?}) accepted {v}"));
                }
            }
            Ok(())
        };
        check("finite", args::finite(s), &|_| true)?;
        check("positive", args::positive(s), &|v| v > 0.0)?;
        check("non_negative", args::non_negative(s), &|v| v >= 0.0)?;
        check("fraction", args::fraction(s), &|v| (0.0..=1.0).contains(&v))?;
        check("eta", args::eta(s), &|v| (0.0..1.0).contains(&v))?;
        check("speed", args::speed(s), &|v| v > 0.0 && v <= 100.0)?;
        let counts: [(&str, Result<usize, String>, usize, usize); 4] = [
            ("count_1", args::count_1(s), 1, 1_000_000_000),
            ("mc_samples", args::mc_samples(s), 1, 1_000_000_000),
            (
                "pso_particles",
                args::pso_particles(s),
                2,
                args::MAX_PSO_PARTICLES,
            ),
            (
                "pso_iterations",
                args::pso_iterations(s),
                1,
                args::MAX_PSO_ITERATIONS,
            ),
        ];
        for (name, r, lo, hi) in counts {
            if let Ok(v) = r {
                accepted = true;
                if !(lo..=hi).contains(&v) {
                    return Err(format!("{name}({s:?}) accepted {v}"));
                }
            }
        }
        Ok(accepted)
    };
    let bases: [&[u8]; 4] = [b"20", b"0.95", b"1e-3", b"150"];
    let mut outs: Vec<Outcome> = bases
        .iter()
        .enumerate()
        .map(|(i, b)| {
            run_target("cli numbers", seed ^ i as u64, cases / 4, b, |d| {
                promise(&String::from_utf8_lossy(d))
            })
        })
        .collect();
    let mut o = outs.remove(0);
    for x in outs {
        o.cases += x.cases;
        o.accepted += x.accepted;
        o.refused += x.refused;
        o.panics.extend(x.panics);
        o.violations.extend(x.violations);
        o.seconds += x.seconds;
    }
    o
}

/// Runs every target with `cases` cases each (the re-signed MCAP and bridge-model targets a
/// tenth: they decode a whole file or build a grillage per case).
pub fn run_all(scratch: &Path, seed: u64, cases: u64) -> Vec<Outcome> {
    let fx = Fixture::load(scratch);
    vec![
        args_target(seed, cases),
        manifest_target(&fx, seed, cases),
        table_target(&fx, "toa5", "raw/run1_deflection.dat", seed, cases),
        table_target(&fx, "csv-wide", "raw/run1_strain.csv", seed, cases),
        table_target(&fx, "csv-long", "raw/run2_all.csv", seed, cases),
        profile_target(&fx, "erd", "profile/lane1.erd", seed, cases),
        profile_target(&fx, "profile csv", "profile/lane2.csv", seed, cases),
        mcap_target(&fx, seed, cases),
        mcap_resigned_target(&fx, seed, (cases / 10).max(1)),
        bridge_target(seed, (cases / 10).max(1)),
    ]
}

/// One line per target.
pub fn report(outcomes: &[Outcome]) -> String {
    let mut s = String::new();
    for o in outcomes {
        s.push_str(&format!(
            "{:<13} {:>9} cases {:>9} accepted {:>9} refused {:>3} panics {:>3} violations {:>8.2} s ({:.1} µs/case)\n",
            o.target,
            o.cases,
            o.accepted,
            o.refused,
            o.panics.len(),
            o.violations.len(),
            o.seconds,
            o.seconds * 1e6 / o.cases.max(1) as f64
        ));
        for (seed, m) in o.panics.iter().chain(&o.violations).take(5) {
            s.push_str(&format!("    case seed {seed}: {m}\n"));
        }
    }
    s
}
