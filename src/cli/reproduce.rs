//! `bridgebounds reproduce --table 2|3|4`: the paper's Tables 2–4 with our implementation,
//! beside the published values (examples/paper/published.csv), and beside them the bounds
//! refined with full solves (`interval::refine`: attained and outer), and the paper's
//! Figs. 8 and 11 (bounds against time, one panel per η) as SVG and PNG on the report's plot
//! model (`report::figure`). The set-up (models, response, lane, roads) is
//! `interval::paper`'s, shared with the benchmarks.

use anyhow::{bail, Context, Result};
use bridgebounds::interval::paper;
use bridgebounds::interval::pso::PsoOptions;
use bridgebounds::interval::reference::{
    iam_bounds, monte_carlo, subinterval_bounds, BoundsSet, McOptions, McResult,
};
use bridgebounds::interval::refine::{refine_with_progress, RefineOptions};
use bridgebounds::interval::{Analysis, IamResult};
use bridgebounds::progress::{self, Progress};
use bridgebounds::report::figure::{Figure, Series, SeriesPlot, Style, BAND_COLOR};
use clap::Args;
use std::fmt::Write as _;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Args)]
pub struct ReproduceArgs {
    /// 2 (deflection bounds), 3 (bending-moment bounds) or 4 (computing cost).
    #[arg(long)]
    pub table: u8,
    /// Few profiles and samples, for CI (2 profiles, 100 Monte Carlo samples, speeds 20 m/s).
    #[arg(long)]
    pub quick: bool,
    /// Random road profiles per case (default 10, the paper's).
    #[arg(long, value_parser = super::args::count_1)]
    pub profiles: Option<usize>,
    /// Monte Carlo samples per profile (default 2000, the paper's).
    #[arg(long, value_parser = super::args::mc_samples)]
    pub samples: Option<usize>,
    /// Output directory (table2.csv / table3.csv / table4.csv and .md).
    #[arg(long, default_value = "reproduction")]
    pub out: PathBuf,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Overwrite the tables and figures of an earlier reproduction in --out.
    #[arg(long)]
    pub force: bool,
}

struct Published {
    table: u8,
    speed: f64,
    eta: f64,
    v: [Option<f64>; 6],
}

/// The files a reproduction writes into --out.
fn outputs_of(a: &ReproduceArgs) -> Vec<std::path::PathBuf> {
    let t = a.table;
    let mut v = vec![
        a.out.join(format!("table{t}.csv")),
        a.out.join(format!("table{t}.md")),
    ];
    if let Some(stem) = figure_stem(t) {
        v.push(a.out.join(format!("{stem}.svg")));
        v.push(a.out.join(format!("{stem}.png")));
    }
    v
}

/// The file name (without extension) of a table's figure: the paper's Fig. 8 (deflection)
/// or Fig. 11 (moment); Table 4 has none.
fn figure_stem(table: u8) -> Option<&'static str> {
    match table {
        2 => Some("fig8_deflection_bounds"),
        3 => Some("fig11_moment_bounds"),
        _ => None,
    }
}

/// A row of examples/paper/published.csv (an empty cell: the paper gives no value).
#[derive(serde::Deserialize)]
struct PublishedRow {
    table: u8,
    speed_m_s: f64,
    eta: f64,
    iam_upper: Option<f64>,
    iam_sub_upper: Option<f64>,
    mcm_upper: Option<f64>,
    iam_lower: Option<f64>,
    iam_sub_lower: Option<f64>,
    mcm_lower: Option<f64>,
}

fn published() -> Result<Vec<Published>> {
    let text = include_str!("../../examples/paper/published.csv");
    let mut rd = csv::ReaderBuilder::new()
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    rd.deserialize::<PublishedRow>()
        .map(|row| {
            let r = row.context("examples/paper/published.csv")?;
            Ok(Published {
                table: r.table,
                speed: r.speed_m_s,
                eta: r.eta,
                v: [
                    r.iam_upper,
                    r.iam_sub_upper,
                    r.mcm_upper,
                    r.iam_lower,
                    r.iam_sub_lower,
                    r.mcm_lower,
                ],
            })
        })
        .collect()
}

#[derive(Default, Clone)]
struct CaseResult {
    iam: (f64, f64),
    sub: (f64, f64),
    mcm: (f64, f64),
    /// Refined with full solves: attained (inner) and outer peak bounds.
    refined: (f64, f64),
    refined_outer: (f64, f64),
    /// Largest gap of any profile, fraction of the peak.
    refined_gap: f64,
    refined_s: f64,
    refined_solves: usize,
    iam_s: f64,
    sub_s: f64,
    mcm_s: f64,
    iam_solves: usize,
    sub_solves: usize,
}

/// What a reproduction computes: the cases (η × speed) and, per case, the profiles and the
/// Monte Carlo samples.
struct Plan {
    profiles: usize,
    samples: usize,
    speeds: Vec<f64>,
    etas: Vec<f64>,
    /// The speed whose first profile the figure shows (20 m/s, or the only speed).
    fig_speed: f64,
}

impl Plan {
    fn of(a: &ReproduceArgs) -> Result<Plan> {
        if !(2..=4).contains(&a.table) {
            bail!("--table must be 2, 3 or 4, found {}", a.table);
        }
        let profiles = a.profiles.unwrap_or(if a.quick { 2 } else { 10 });
        let samples = a.samples.unwrap_or(if a.quick { 100 } else { 2000 });
        if profiles == 0 {
            bail!("--profiles must be at least 1");
        }
        if samples == 0 {
            bail!("--samples must be at least 1");
        }
        let speeds: Vec<f64> = if a.quick {
            vec![20.0]
        } else {
            paper::SPEEDS.to_vec()
        };
        let etas: Vec<f64> = if a.table == 4 {
            vec![0.10]
        } else {
            paper::ETAS.to_vec()
        };
        let fig_speed = if speeds.contains(&20.0) {
            20.0
        } else {
            speeds[0]
        };
        Ok(Plan {
            profiles,
            samples,
            speeds,
            etas,
            fig_speed,
        })
    }
}

pub fn run(a: ReproduceArgs) -> Result<ExitCode> {
    let plan = Plan::of(&a)?;
    let pso = PsoOptions {
        seed: a.seed,
        ..PsoOptions::default()
    };
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    super::precheck(&outputs_of(&a), &[], a.force)?;
    let mut rows: Vec<(f64, f64, CaseResult)> = Vec::new();
    // Time histories of the first profile at the figure's speed, one panel per η.
    let mut panels: Vec<Figure> = Vec::new();
    let progress = super::progress::Bars::stderr(false);
    let cases = (plan.etas.len() * plan.speeds.len()) as u64;
    let all = progress::stage(&progress, &format!("table {}: cases", a.table), cases);
    for &eta in &plan.etas {
        let an = paper::analysis(a.table, eta)?;
        // The paper's three most contributing parameters a1, a10, a23, two subintervals each.
        let split = ["a1", "a10", "a23"]
            .iter()
            .map(|l| {
                an.model
                    .params
                    .iter()
                    .position(|p| p.label == *l)
                    .map(|i| (i, 2))
                    .with_context(|| format!("the paper's model has no parameter {l}"))
            })
            .collect::<Result<Vec<_>>>()?;
        for &speed in &plan.speeds {
            let case = Case {
                an: &an,
                split: &split,
                pso: &pso,
                speed,
                eta,
            };
            let acc = case_result(&a, &plan, &case, &mut panels, &progress)?;
            progress.note(&format!(
                "v = {speed} m/s, eta = {eta}: IAM [{:.4e}, {:.4e}], IAM+sub [{:.4e}, {:.4e}], MCM [{:.4e}, {:.4e}], refined [{:.4e}, {:.4e}] ({} profiles, {} samples)",
                acc.iam.0, acc.iam.1, acc.sub.0, acc.sub.1, acc.mcm.0, acc.mcm.1, acc.refined.0, acc.refined.1, plan.profiles, plan.samples
            ));
            all.advance(1);
            rows.push((speed, eta, acc));
        }
    }
    drop(all);
    drop(progress);
    if a.table == 4 {
        return write_table4(&a, &plan, &rows[0].2);
    }
    write_table(&a, &plan, &rows, &panels)
}

/// One case of a table: the model of its η, the subintervals, the PSO options and the speed.
struct Case<'a> {
    an: &'a Analysis,
    split: &'a [(usize, usize)],
    pso: &'a PsoOptions,
    speed: f64,
    eta: f64,
}

/// One case (speed, η) over every profile: the bounds of each method averaged over the
/// profiles, their solves and times; the figure's panel from the first profile. Reports a
/// stage of one unit per profile to `progress` (its Monte Carlo a stage inside it).
fn case_result(
    a: &ReproduceArgs,
    plan: &Plan,
    case: &Case<'_>,
    panels: &mut Vec<Figure>,
    progress: &(dyn Progress + Sync),
) -> Result<CaseResult> {
    let Case {
        an,
        split,
        pso,
        speed,
        eta,
    } = *case;
    let mut acc = CaseResult::default();
    let label = format!("v = {speed} m/s, eta = {eta}");
    let profiles = progress::stage(progress, &label, plan.profiles as u64);
    for prof in 0..plan.profiles {
        let seed = a.seed * 1000 + prof as u64;
        let sc = paper::scenario(an, speed, seed)?;
        let t = Instant::now();
        let iam = an.iam(&sc)?;
        let b = iam_bounds(&iam, pso);
        acc.iam_s += t.elapsed().as_secs_f64();
        acc.iam_solves = iam.solves;
        let t = Instant::now();
        let rf = refine_with_progress(an, &sc, &iam, pso, &RefineOptions::default(), progress)?;
        acc.refined_s += t.elapsed().as_secs_f64();
        acc.refined_solves = acc.refined_solves.max(rf.solves);
        acc.refined_gap = acc.refined_gap.max(rf.gap[0]);
        acc.refined.0 += rf.inner_peak[0].lower;
        acc.refined.1 += rf.inner_peak[0].upper;
        acc.refined_outer.0 += rf.outer.peak[0].lower;
        acc.refined_outer.1 += rf.outer.peak[0].upper;
        let t = Instant::now();
        let sb = subinterval_bounds(an, &sc, split, pso)?;
        acc.sub_s += t.elapsed().as_secs_f64();
        acc.sub_solves = sb.solves;
        let t = Instant::now();
        let mc = monte_carlo(
            an,
            &sc,
            &McOptions {
                samples: plan.samples,
                seed,
                latin_hypercube: false,
            },
            &[b.peak[0].sign],
            progress,
        )?;
        acc.mcm_s += t.elapsed().as_secs_f64();
        if speed == plan.fig_speed && prof == 0 && a.table != 4 {
            panels.push(figure_panel(a.table, case, &iam, &b, &mc, plan.samples));
        }
        acc.iam.0 += b.peak[0].lower;
        acc.iam.1 += b.peak[0].upper;
        acc.sub.0 += sb.peak[0].lower;
        acc.sub.1 += sb.peak[0].upper;
        acc.mcm.0 += mc.peak_bounds[0].0;
        acc.mcm.1 += mc.peak_bounds[0].1;
        profiles.advance(1);
    }
    drop(profiles);
    let n = plan.profiles as f64;
    for v in [
        &mut acc.iam,
        &mut acc.sub,
        &mut acc.mcm,
        &mut acc.refined,
        &mut acc.refined_outer,
    ] {
        v.0 /= n;
        v.1 /= n;
    }
    Ok(acc)
}

/// Size of one panel of the figure, px (two panels side by side fit an A4 page's width at
/// 96 dpi in landscape; the PNG is twice as large).
const PANEL_SIZE: (f64, f64) = (560.0, 320.0);

/// The figure's panel of one case: the nominal (midpoint) response, the IAM's bounds (its
/// band shaded) and the Monte Carlo envelope of `samples` full solves, against time.
fn figure_panel(
    table: u8,
    case: &Case<'_>,
    iam: &IamResult,
    b: &BoundsSet,
    mc: &McResult,
    samples: usize,
) -> Figure {
    let (scale, quantity, y_label) = if table == 3 {
        (1e-5, "bending moment", "bending moment (10⁵ N·m)")
    } else {
        (1e3, "deflection", "deflection (mm)")
    };
    let shown = |v: &[f64]| v.iter().map(|v| v * scale).collect::<Vec<f64>>();
    let (mid, lo, up) = (
        shown(&iam.midpoint[0]),
        shown(&b.lower[0]),
        shown(&b.upper[0]),
    );
    let (mc_lo, mc_up) = (shown(&mc.lower[0]), shown(&mc.upper[0]));
    let style = |color, width, dash, label: String, class: &str| Style {
        color,
        width,
        dash,
        label,
        class: class.into(),
        dots: false,
    };
    let iam_style = style(BAND_COLOR, 2.0, None, "IAM bounds".into(), "iam");
    let mc_style = style(
        [0xd8, 0x43, 0x15],
        1.5,
        Some((6.0, 3.0)),
        format!("Monte Carlo, {samples} samples"),
        "mcm",
    );
    let t = iam.time.as_slice();
    let plot = SeriesPlot {
        title: format!(
            "{quantity} at midspan of girder 4 · {} m/s · η = {}",
            case.speed, case.eta
        ),
        x_label: "time (s)".into(),
        y_label: y_label.into(),
        series: vec![
            Series {
                x: t,
                y: &lo,
                style: iam_style.clone(),
            },
            Series {
                x: t,
                y: &up,
                style: iam_style,
            },
            Series {
                x: t,
                y: &mc_lo,
                style: mc_style.clone(),
            },
            Series {
                x: t,
                y: &mc_up,
                style: mc_style,
            },
            Series {
                x: t,
                y: &mid,
                style: style([0x22; 3], 1.2, None, "nominal (midpoint)".into(), "mid"),
            },
        ],
        band: Some((0, 1)),
    };
    Figure::series(&plot, PANEL_SIZE.0, PANEL_SIZE.1)
}

/// Table 4: the cost of each method on the first case.
fn write_table4(a: &ReproduceArgs, plan: &Plan, r: &CaseResult) -> Result<ExitCode> {
    let samples = plan.samples;
    let n = plan.profiles as f64;
    let mut md = String::from("| Method | Solves of the VBI equation | Computing time, ours (s) | Paper (s) |\n|---|---|---|---|\n");
    let _ = writeln!(
        md,
        "| IAM | {} | {:.3} | 1,500 |",
        r.iam_solves,
        r.iam_s / n
    );
    let _ = writeln!(
        md,
        "| IAM with subintervals | {} | {:.3} | 12,000 |",
        r.sub_solves,
        r.sub_s / n
    );
    let _ = writeln!(
        md,
        "| IAM refined with full solves (after the IAM) | {} (largest) | {:.3} | - |",
        r.refined_solves,
        r.refined_s / n
    );
    let _ = writeln!(
        md,
        "| MCM ({samples}) | {samples} | {:.3} | 110,000 |",
        r.mcm_s / n
    );
    let mut csv = super::csv_out::CsvOut::new();
    csv.record(["method", "solves", "seconds", "paper_seconds"])?;
    let secs = |s: f64| format!("{:.4}", s / n);
    csv.record([
        "iam".into(),
        r.iam_solves.to_string(),
        secs(r.iam_s),
        "1500".into(),
    ])?;
    csv.record([
        "iam_sub".into(),
        r.sub_solves.to_string(),
        secs(r.sub_s),
        "12000".into(),
    ])?;
    csv.record([
        "refined".into(),
        r.refined_solves.to_string(),
        secs(r.refined_s),
        String::new(),
    ])?;
    csv.record([
        "mcm".into(),
        samples.to_string(),
        secs(r.mcm_s),
        "110000".into(),
    ])?;
    let csv = csv.into_bytes()?;
    super::write_output(&a.out.join("table4.csv"), &csv, &[], a.force)?;
    super::write_output(&a.out.join("table4.md"), md.as_bytes(), &[], a.force)?;
    println!("{md}");
    Ok(ExitCode::SUCCESS)
}

/// The columns of table2.csv and table3.csv.
const TABLE_COLUMNS: [&str; 19] = [
    "speed_m_s",
    "eta",
    "iam_upper",
    "iam_sub_upper",
    "mcm_upper",
    "paper_iam_upper",
    "paper_mcm_upper",
    "iam_lower",
    "iam_sub_lower",
    "mcm_lower",
    "paper_iam_lower",
    "paper_mcm_lower",
    "refined_upper",
    "refined_outer_upper",
    "refined_lower",
    "refined_outer_lower",
    "refined_gap_max",
    "refined_solves_max",
    "refined_seconds_mean",
];

/// Table 2 or 3: the bounds of every case beside the published values, as CSV, Markdown and
/// the figure.
fn write_table(
    a: &ReproduceArgs,
    plan: &Plan,
    rows: &[(f64, f64, CaseResult)],
    panels: &[Figure],
) -> Result<ExitCode> {
    let pubs = published()?;
    let paper = |speed: f64, eta: f64| published_row(&pubs, a.table, speed, eta);
    let csv = table_csv(a.table, plan, rows, &paper)?;
    let md = table_markdown(a.table, plan, rows, &paper);
    write_figure(a, panels)?;
    let name = format!("table{}", a.table);
    let (csv_path, md_path) = (
        a.out.join(format!("{name}.csv")),
        a.out.join(format!("{name}.md")),
    );
    super::write_output(&csv_path, &csv, &[], a.force)?;
    super::write_output(&md_path, md.as_bytes(), &[], a.force)?;
    println!("{md}");
    eprintln!("wrote {} and {}", csv_path.display(), md_path.display());
    Ok(ExitCode::SUCCESS)
}

/// The published row of `table` at (speed, η), if the paper gives one.
fn published_row(pubs: &[Published], table: u8, speed: f64, eta: f64) -> Option<&Published> {
    pubs.iter()
        .find(|p| p.table == table && p.speed == speed && (p.eta - eta).abs() < 1e-9)
}

/// The published values' unit in SI (the paper gives mm and 10⁵ N·m) and its name.
fn paper_unit(table: u8) -> (f64, &'static str) {
    if table == 3 {
        (1e5, "1e5 N·m")
    } else {
        (1e-3, "mm")
    }
}

/// table2.csv / table3.csv: one record per case, SI units, the paper's values converted.
fn table_csv<'p>(
    table: u8,
    plan: &Plan,
    rows: &[(f64, f64, CaseResult)],
    paper: &dyn Fn(f64, f64) -> Option<&'p Published>,
) -> Result<Vec<u8>> {
    let (scale, _) = paper_unit(table);
    let opt = |v: Option<f64>| v.map(|x| format!("{:.6e}", x * scale)).unwrap_or_default();
    let e6 = |x: f64| format!("{x:.6e}");
    let mut csv = super::csv_out::CsvOut::new();
    csv.record(TABLE_COLUMNS)?;
    for (speed, eta, r) in rows {
        let pv = |i: usize| paper(*speed, *eta).and_then(|p| p.v[i]);
        csv.record([
            speed.to_string(),
            eta.to_string(),
            e6(r.iam.1),
            e6(r.sub.1),
            e6(r.mcm.1),
            opt(pv(0)),
            opt(pv(2)),
            e6(r.iam.0),
            e6(r.sub.0),
            e6(r.mcm.0),
            opt(pv(3)),
            opt(pv(5)),
            e6(r.refined.1),
            e6(r.refined_outer.1),
            e6(r.refined.0),
            e6(r.refined_outer.0),
            format!("{:.6}", r.refined_gap),
            r.refined_solves.to_string(),
            format!("{:.4}", r.refined_s / plan.profiles as f64),
        ])?;
    }
    csv.into_bytes()
}

/// table2.md / table3.md: the caption and one row per case in the paper's units, the
/// published values in parentheses.
fn table_markdown<'p>(
    table: u8,
    plan: &Plan,
    rows: &[(f64, f64, CaseResult)],
    paper: &dyn Fn(f64, f64) -> Option<&'p Published>,
) -> String {
    let (scale, unit) = paper_unit(table);
    let rel = |x: f64, r: f64| 100.0 * (x - r) / r.abs();
    let mut md = format!(
        "Table {} — bounds of the maximum {} of girder 4 at midspan ({unit}); ours averaged over {} good-road profiles, MCM with {} samples; paper values in parentheses; relative difference (IAM − MCM)/|MCM|; refined: attained by full solves [outer bound], largest gap of any profile.\n\n| Speed (m/s) | η | IAM upper | IAM+sub upper | MCM upper | rel. diff. % | IAM lower | IAM+sub lower | MCM lower | rel. diff. % | refined upper [outer] | refined lower [outer] | gap % |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        table,
        if table == 3 { "bending moment" } else { "deflection" },
        plan.profiles,
        plan.samples
    );
    for (speed, eta, r) in rows {
        let pv = |i: usize| paper(*speed, *eta).and_then(|p| p.v[i]);
        let pp = |i: usize| pv(i).map(|v| format!(" ({v:.2})")).unwrap_or_default();
        let prel = |a: usize, b: usize| match (pv(a), pv(b)) {
            (Some(x), Some(y)) => format!(" ({:.2})", rel(x, y)),
            _ => String::new(),
        };
        let _ = writeln!(
            md,
            "| {speed} | {eta} | {:.3}{} | {:.3}{} | {:.3}{} | {:.2}{} | {:.3}{} | {:.3}{} | {:.3}{} | {:.2}{} | {:.3} [{:.3}] | {:.3} [{:.3}] | {:.1} |",
            r.iam.1 / scale, pp(0), r.sub.1 / scale, pp(1), r.mcm.1 / scale, pp(2), rel(r.iam.1, r.mcm.1), prel(0, 2),
            r.iam.0 / scale, pp(3), r.sub.0 / scale, pp(4), r.mcm.0 / scale, pp(5), rel(r.iam.0, r.mcm.0), prel(3, 5),
            r.refined.1 / scale, r.refined_outer.1 / scale, r.refined.0 / scale, r.refined_outer.0 / scale, 100.0 * r.refined_gap
        );
    }
    md
}

/// The figure's panels, two per row, as SVG and as PNG (twice the size) beside the tables.
fn write_figure(a: &ReproduceArgs, panels: &[Figure]) -> Result<()> {
    let Some(stem) = figure_stem(a.table).filter(|_| !panels.is_empty()) else {
        return Ok(());
    };
    let svg = a.out.join(format!("{stem}.svg"));
    let png = a.out.join(format!("{stem}.png"));
    let svg_text = bridgebounds::report::svg::sheet(panels, 2);
    super::write_output(&svg, svg_text.as_bytes(), &[], a.force)?;
    let png_bytes = bridgebounds::report::raster::render_sheet_png(panels, 2);
    super::write_output(&png, &png_bytes, &[], a.force)?;
    eprintln!("wrote {} and {}", svg.display(), png.display());
    Ok(())
}
