//! The independent verdict bench: generates synthetic campaigns from a model path that is
//! not the predict path (`bridgebounds::testbench`), runs the real CLI on each and scores the
//! verdicts against the truth.
//!
//! ```text
//! cargo run --release --example verdict_bench -- [--runs N] [--seed S] [--out DIR] [--generate-only]
//! ```
//!
//! `--runs N` runs per campaign (default 8: fast/crawl × in-box/damaged, twice, entry time
//! recorded on half); two campaigns (21 m / 6 girders with the Table 5 dump truck, class A
//! road; 14 m / 4 steel girders with a 3-axle truck, class B road). `--out` defaults to
//! `target/verdict-bench`. For each campaign it runs `bridgebounds run DIR --out DIR-out`
//! (the binary next to this example's directory), reads `DIR-out/check.json` tolerantly
//! (fields the check does not write yet are reported as "-") and prints per run and per kind
//! (fast/crawl × in-box/damaged) how many verdicts were the expected ones, and the entry-time
//! error against the truth where check.json gives an entry time.

use bridgebounds::testbench::{standard_cases, write_campaign, CampaignTruth, RunTruth};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

struct Args {
    runs: usize,
    seed: u64,
    out: PathBuf,
    generate_only: bool,
}

fn parse_args() -> Result<Args, String> {
    let mut a = Args {
        runs: 8,
        seed: 1,
        out: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target/verdict-bench"),
        generate_only: false,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut val = |name: &str| it.next().ok_or_else(|| format!("{name} needs a value"));
        match k.as_str() {
            "--runs" => {
                a.runs = val("--runs")?.parse().map_err(|e| format!("--runs: {e}"))?;
            }
            "--seed" => {
                a.seed = val("--seed")?.parse().map_err(|e| format!("--seed: {e}"))?;
            }
            "--out" => a.out = PathBuf::from(val("--out")?),
            "--generate-only" => a.generate_only = true,
            "-h" | "--help" => {
                return Err(
                    "usage: verdict_bench [--runs N] [--seed S] [--out DIR] [--generate-only]"
                        .into(),
                )
            }
            other => return Err(format!("unknown argument {other:?} (try --help)")),
        }
    }
    if a.runs == 0 {
        return Err("--runs must be at least 1".into());
    }
    Ok(a)
}

/// The CLI binary: `<target>/release/bridgebounds`, next to `examples/`.
fn binary() -> Result<PathBuf, String> {
    let exe = std::env::current_exe().map_err(|e| format!("cannot locate this example: {e}"))?;
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .ok_or("cannot find the target directory")?;
    let bin = dir.join(format!("bridgebounds{}", std::env::consts::EXE_SUFFIX));
    if bin.is_file() {
        Ok(bin)
    } else {
        Err(format!(
            "{} not found: build it first (cargo build --release --no-default-features)",
            bin.display()
        ))
    }
}

/// One scored run.
struct Score {
    campaign: String,
    truth: RunTruth,
    verdict: String,
    alignment: String,
    entry_error_ms: Option<f64>,
    /// `fit_free`'s girder.E ratio to nominal, when check.json has it.
    fit_e_ratio: Option<f64>,
    /// The run's `speed_factor`, when check.json has it.
    speed_factor: Option<f64>,
}

fn fit_e_ratio(run: &Value) -> Option<f64> {
    run.get("fit_free")?
        .get("parameters")?
        .as_array()?
        .iter()
        .find(|p| p.get("name").and_then(Value::as_str) == Some("girder.E"))?
        .get("ratio")?
        .as_f64()
}

fn entry_error_ms(run: &Value, truth: &RunTruth) -> Option<f64> {
    let got = run.get("entry_time")?.as_str()?;
    let got = chrono::DateTime::parse_from_rfc3339(got).ok()?;
    let start = chrono::DateTime::parse_from_rfc3339(&truth.start).ok()?;
    let s = (got - start).num_microseconds()? as f64 * 1e-6;
    Some((s - truth.entry_time_s) * 1e3)
}

/// Runs the CLI on one campaign and scores its runs.
fn score_campaign(bin: &Path, dir: &Path, truth: &CampaignTruth) -> Result<Vec<Score>, String> {
    let out = dir.with_file_name(format!(
        "{}-out",
        dir.file_name()
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default()
    ));
    let t0 = Instant::now();
    let res = Command::new(bin)
        .arg("run")
        .arg(dir)
        .arg("--out")
        .arg(&out)
        .output()
        .map_err(|e| format!("cannot run {}: {e}", bin.display()))?;
    let code = res.status.code().unwrap_or(-1);
    eprintln!(
        "  bridgebounds run: exit {code} in {:.1} s",
        t0.elapsed().as_secs_f64()
    );
    if code == 2 || code < 0 {
        let err = String::from_utf8_lossy(&res.stderr);
        let tail: Vec<&str> = err.lines().rev().take(6).collect();
        eprintln!("  stderr (last lines):");
        for l in tail.iter().rev() {
            eprintln!("    {l}");
        }
    }
    let report: Option<Value> = std::fs::read_to_string(out.join("check.json"))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok());
    let runs = report
        .as_ref()
        .and_then(|r| r.get("runs"))
        .and_then(Value::as_array)
        .cloned()
        .unwrap_or_default();
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default();
    Ok(truth
        .runs
        .iter()
        .map(|t| {
            let run = runs
                .iter()
                .find(|r| r.get("run").and_then(Value::as_str) == Some(&t.id));
            let field = |k: &str| {
                run.and_then(|r| r.get(k))
                    .and_then(Value::as_str)
                    .unwrap_or(if k == "verdict" { "no report" } else { "-" })
                    .to_string()
            };
            Score {
                campaign: name.clone(),
                truth: t.clone(),
                verdict: field("verdict"),
                alignment: field("alignment"),
                entry_error_ms: run.and_then(|r| entry_error_ms(r, t)),
                fit_e_ratio: run.and_then(fit_e_ratio),
                speed_factor: run
                    .and_then(|r| r.get("speed_factor"))
                    .and_then(Value::as_f64),
            }
        })
        .collect())
}

fn print_runs(scores: &[Score]) {
    println!(
        "\n{:<28} {:<5} {:<14} {:>7} {:>7} {:>7} {:>7} {:>7} {:<9} {:<13} {:<24} {:>9}",
        "campaign",
        "run",
        "kind",
        "v true",
        "v rec",
        "spd fac",
        "E/E0",
        "E fit",
        "expected",
        "verdict",
        "alignment",
        "entry err"
    );
    let opt =
        |v: Option<f64>, p: usize| v.map(|x| format!("{x:.p$}")).unwrap_or_else(|| "-".into());
    for s in scores {
        let e_ratio = s
            .truth
            .parameters
            .iter()
            .find(|p| p.name == "girder.E")
            .map(|p| p.ratio_to_nominal)
            .unwrap_or(f64::NAN);
        println!(
            "{:<28} {:<5} {:<14} {:>7.2} {:>7.2} {:>7} {:>7.3} {:>7} {:<9} {:<13} {:<24} {:>9}",
            s.campaign,
            s.truth.id,
            s.truth.kind,
            s.truth.true_speed_mps,
            s.truth.recorded_speed_mps,
            opt(s.speed_factor, 3),
            e_ratio,
            opt(s.fit_e_ratio, 3),
            s.truth.expected_verdict,
            s.verdict,
            format!(
                "{}{}",
                s.alignment,
                if s.truth.recorded_entry_time_s.is_some() {
                    " (rec)"
                } else {
                    ""
                }
            ),
            s.entry_error_ms
                .map(|e| format!("{e:+.1} ms"))
                .unwrap_or_else(|| "-".into())
        );
    }
}

fn print_table(scores: &[Score]) {
    let mut rows: BTreeMap<String, (usize, usize, Vec<f64>, Vec<f64>)> = BTreeMap::new();
    for s in scores {
        let r = rows.entry(s.truth.kind.clone()).or_default();
        r.0 += 1;
        if s.verdict == s.truth.expected_verdict {
            r.1 += 1;
        }
        if let Some(e) = s.entry_error_ms {
            if s.truth.recorded_entry_time_s.is_some() {
                r.2.push(e.abs());
            } else {
                r.3.push(e.abs());
            }
        }
    }
    let fmt = |v: &[f64]| {
        if v.is_empty() {
            "-".to_string()
        } else {
            let max = v.iter().cloned().fold(0.0, f64::max);
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            format!("{mean:.1} / {max:.1} ms")
        }
    };
    println!(
        "\n{:<16} {:>5} {:>9}   {:<22} {:<22}",
        "kind", "runs", "expected", "|entry err| recorded", "|entry err| xcorr"
    );
    let (mut n, mut ok) = (0, 0);
    for (k, (runs, good, rec, xc)) in &rows {
        n += runs;
        ok += good;
        println!(
            "{k:<16} {runs:>5} {good:>9}   {:<22} {:<22}",
            fmt(rec),
            fmt(xc)
        );
    }
    println!("{:<16} {n:>5} {ok:>9}   (mean / max)", "all");
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("verdict_bench: {e}");
            return ExitCode::from(2);
        }
    };
    let bin = if args.generate_only {
        None
    } else {
        match binary() {
            Ok(b) => Some(b),
            Err(e) => {
                eprintln!("verdict_bench: {e}");
                return ExitCode::from(2);
            }
        }
    };
    let mut scores = Vec::new();
    for case in standard_cases(args.runs) {
        let dir = args
            .out
            .join(format!("{}-{}", case.bridge.name(), case.truck.name()));
        eprintln!(
            "generating {} ({} runs, seed {})",
            dir.display(),
            case.runs.len(),
            args.seed
        );
        let t0 = Instant::now();
        let truth = match write_campaign(&dir, args.seed, &case) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("verdict_bench: {}: {e}", dir.display());
                return ExitCode::from(2);
            }
        };
        for r in &truth.runs {
            eprintln!(
                "  {} {:<14} {:>6.2} m/s: truth solve {:.2} s ({} DOFs, dt {} s), peak {:.3} mm / {:.1} µε",
                r.id, r.kind, r.true_speed_mps, r.solve_seconds, r.truth_dofs, r.truth_dt_s,
                r.peak_deflection_m * 1e3, r.peak_strain * 1e6
            );
        }
        eprintln!("  generated in {:.1} s", t0.elapsed().as_secs_f64());
        if let Some(bin) = &bin {
            match score_campaign(bin, &dir, &truth) {
                Ok(s) => scores.extend(s),
                Err(e) => {
                    eprintln!("verdict_bench: {e}");
                    return ExitCode::from(2);
                }
            }
        }
    }
    if bin.is_some() {
        print_runs(&scores);
        print_table(&scores);
    }
    ExitCode::SUCCESS
}
