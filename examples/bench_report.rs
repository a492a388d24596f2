//! Time and size of the check report of a 12-run, 14-sensor campaign (issue 13's targets:
//! ≤ 1 s to write, ≤ 5 MB).
//!
//!     cargo run --release --no-default-features -- run recordings/cypress-bayou --force
//!     cargo run --release --no-default-features --example bench_report [BOUNDS_MCAP]
//!
//! The bundled campaign has 14 sensors and 2 runs; its 2 checked runs are repeated 6 times
//! (runs r01…r12, each with its own series, check and plots) to make a 12-run campaign of
//! real data. Reading the MCAP file and checking it are not part of the report and are timed
//! apart; "write" is building every plot, the HTML and writing the file.

use bridgebounds::check::{check, CheckOptions};
use bridgebounds::report::{png_files, render_html, ReportData};
use bridgebounds::store::CampaignReader;
use std::path::PathBuf;
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let path = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("cypress-bayou-out/campaign.bounds.mcap"));
    if !path.exists() {
        anyhow::bail!(
            "{} not found: run `cargo run --release --no-default-features -- run recordings/cypress-bayou --force` first",
            path.display()
        );
    }
    let t = Instant::now();
    let report = check(&path, &CheckOptions::default())?;
    let t_check = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let reader = CampaignReader::open(&path)?;
    let data = ReportData::from_reader(&reader, Some(&report), None)?;
    let t_read = t.elapsed().as_secs_f64();
    let data = repeat_runs(data, 12);
    let out = std::env::temp_dir().join(format!("bench_report_{}.html", std::process::id()));
    let t = Instant::now();
    let html = render_html(&data);
    std::fs::write(&out, &html)?;
    let t_write = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let pngs = png_files(&data);
    let t_png = t.elapsed().as_secs_f64();
    let png_bytes: usize = pngs.iter().map(|p| p.1.len()).sum();
    println!(
        "{} runs × {} sensors ({} plots): check {:.2} s, read series + hash inputs {:.2} s (not part of the report)",
        data.runs.len(),
        data.manifest.sensors.len(),
        data.runs.len() * data.manifest.sensors.len(),
        t_check,
        t_read
    );
    println!(
        "report.html: {:.2} MB written in {:.3} s (target ≤ 5 MB, ≤ 1 s)",
        html.len() as f64 / 1e6,
        t_write
    );
    println!(
        "--png: {} files, {:.1} MB in {:.2} s",
        pngs.len(),
        png_bytes as f64 / 1e6,
        t_png
    );
    let _ = std::fs::remove_file(&out);
    // Size is deterministic and gates (CI runs this); time depends on the machine's load.
    if html.len() > 5_000_000 {
        anyhow::bail!("report.html over the 5 MB target");
    }
    if t_write > 1.0 {
        eprintln!("warning: writing took over the 1 s target (a loaded machine?)");
    }
    Ok(())
}

/// The campaign's runs repeated until there are `n`, renamed r01, r02, …
fn repeat_runs(mut d: ReportData, n: usize) -> ReportData {
    let (runs, mruns) = (d.runs.clone(), d.manifest.runs.clone());
    let checks = d.check.as_ref().map(|c| c.runs.clone()).unwrap_or_default();
    d.runs.clear();
    d.manifest.runs.clear();
    if let Some(c) = d.check.as_mut() {
        c.runs.clear();
    }
    for k in 0..n {
        let i = k % runs.len();
        let id = format!("r{:02}", k + 1);
        let mut r = runs[i].clone();
        r.id = id.clone();
        d.runs.push(r);
        let mut m = mruns[i].clone();
        m.id = id.clone();
        d.manifest.runs.push(m);
        if let (Some(c), Some(rc)) = (d.check.as_mut(), checks.get(i)) {
            let mut rc = rc.clone();
            rc.run = id;
            c.runs.push(rc);
        }
    }
    d
}
