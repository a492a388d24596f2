//! The report page: one HTML file with its CSS inline and the plots as inline SVG.

use super::figure::{display_unit, fmt_value, Figure};
use super::{svg, ReportData, RunData};
use crate::check::{RunCheck, SensorCheck, Verdict};
use crate::store::records::FitRecord;
use std::fmt::Write as _;

use svg::escape as esc;

const CSS: &str = "
body{font:14px/1.4 sans-serif;color:#222;margin:0 auto;max-width:760px;padding:16px}
h1{font-size:22px;margin:0 0 4px} h2{font-size:18px;margin:24px 0 8px;border-bottom:2px solid #ccc}
h3{font-size:15px;margin:14px 0 6px}
table{border-collapse:collapse;margin:4px 0 10px;font-size:12px} td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;vertical-align:top}
th{background:#f2f2f2} td:first-child,th:first-child{white-space:nowrap} td.num{text-align:right;font-variant-numeric:tabular-nums}
.v{display:inline-block;padding:1px 8px;border-radius:3px;font-weight:bold}
.pass{background:#c8e6c9;color:#1b5e20} .fail{background:#ffcdd2;color:#b71c1c}
.cannot-judge{background:#fff3c4;color:#6d4c00} .none{background:#eee;color:#555}
table.matrix td{text-align:center;font-size:11px;min-width:64px} table.matrix a{color:inherit;text-decoration:none}
.hash{font-family:monospace;font-size:11px;word-break:break-all}
.synthetic{background:#fff3c4;border:1px solid #e0c060;padding:6px 10px;margin:8px 0}
figure{margin:10px 0 18px;break-inside:avoid;page-break-inside:avoid}
figcaption{font-size:12px;color:#333;margin-top:2px}
svg.plot{max-width:100%;height:auto;display:block}
ul{margin:4px 0;padding-left:20px} .notes{font-size:12px;color:#444}
@page{size:A4;margin:12mm}
@media print{body{max-width:none;padding:0;font-size:11px}
 section.run{break-before:page;page-break-before:always}
 h2{break-after:avoid} a{color:inherit;text-decoration:none}}
";

fn class_of(verdict: &str) -> &'static str {
    match verdict {
        "pass" => "pass",
        "fail" => "fail",
        "cannot judge" => "cannot-judge",
        _ => "none",
    }
}

fn badge(verdict: &str) -> String {
    format!(
        "<span class=\"v {}\">{}</span>",
        class_of(verdict),
        esc(&verdict.to_uppercase())
    )
}

fn si(v: f64, unit: &str) -> String {
    let (k, u) = display_unit(unit);
    if u.is_empty() {
        format!("{v:.4e} {unit}")
    } else {
        format!("{} {u}", fmt_value(v * k))
    }
}

fn opt<T>(v: Option<T>, f: impl Fn(T) -> String) -> String {
    v.map(f).unwrap_or_else(|| "–".into())
}

/// The whole report.
pub fn render_html(data: &ReportData) -> String {
    let mut o = String::with_capacity(1 << 20);
    let m = &data.manifest;
    let _ = write!(
        o,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta name=\"viewport\" content=\"width=device-width\">\
         <title>{}: check report</title><style>{CSS}{}</style></head><body>\n",
        esc(&m.campaign.name),
        svg::css()
    );
    header(&mut o, data);
    matrix(&mut o, data);
    campaign(&mut o, data);
    method(&mut o, data);
    if let Some(c) = data.check.as_ref().and_then(|c| c.campaign_fit.as_ref()) {
        let title = format!(
            "Campaign fit of the bridge parameters to runs {}",
            c.runs.join(", ")
        );
        fit_table(&mut o, &esc(&title), Some(&c.fit));
    }
    inputs(&mut o, data);
    let figures = super::figures(data);
    for run in &data.runs {
        let figs: Vec<&Figure> = figures
            .iter()
            .filter(|f| f.0 == run.id)
            .map(|f| &f.2)
            .collect();
        run_section(&mut o, data, run, &figs);
    }
    o.push_str("</body></html>\n");
    o
}

fn header(o: &mut String, data: &ReportData) {
    let m = &data.manifest;
    let _ = write!(
        o,
        "<header><h1>{}</h1><p>{} · {} · check of <code>{}</code> by bridgebounds {}</p>",
        esc(&m.campaign.name),
        esc(&m.bridge.name),
        esc(&m.campaign.start.0.to_rfc3339()),
        esc(&data.source),
        env!("CARGO_PKG_VERSION")
    );
    if m.campaign.synthetic {
        o.push_str(
            "<div class=\"synthetic\"><b>SYNTHETIC data</b>: generated, not measured.</div>",
        );
    }
    match (&data.check, &data.no_check) {
        (Some(c), _) => {
            let _ = write!(o, "<p>Overall verdict: {}</p>", badge(c.verdict.as_str()));
        }
        (None, why) => {
            let _ = write!(
                o,
                "<p>{} <b>No bounds</b>: {}. The measured channels are shown without a verdict.</p>",
                badge("no verdict"),
                esc(why.as_deref().unwrap_or("the file holds no predicted bounds"))
            );
        }
    }
    o.push_str("</header>\n");
}

/// What the matrix cell of a sensor in a run says.
fn cell(data: &ReportData, run: &RunData, k: usize) -> (String, &'static str) {
    let ch = &run.channels[k];
    let c = super::sensor_check(data, &run.id, &ch.sensor);
    if ch.declared_missing {
        return ("missing (declared)".into(), "none");
    }
    if ch.no_samples() {
        let cls = c.map(|c| class_of(c.verdict.as_str())).unwrap_or("none");
        return ("no samples".into(), cls);
    }
    match c {
        Some(c) if c.verdict == Verdict::Pass => {
            (format!("pass {:.0} %", 100.0 * c.fraction_inside), "pass")
        }
        Some(c) if c.verdict == Verdict::Fail => (
            format!("fail {:.0} % in", 100.0 * c.fraction_inside),
            "fail",
        ),
        Some(c) => (c.verdict.to_string(), class_of(c.verdict.as_str())),
        None if ch.bounds.is_none() => ("measured, no bounds".into(), "none"),
        None => ("–".into(), "none"),
    }
}

fn matrix(o: &mut String, data: &ReportData) {
    o.push_str("<h2 id=\"summary\">Verdicts: sensors × runs</h2><table class=\"matrix\"><tr><th>sensor</th>");
    for r in &data.runs {
        let _ = write!(o, "<th><a href=\"#run-{0}\">{0}</a></th>", esc(&r.id));
    }
    o.push_str("</tr><tr><th>run</th>");
    for r in &data.runs {
        let v = run_check(data, &r.id)
            .map(|c| c.verdict.as_str())
            .unwrap_or("–");
        let _ = write!(o, "<td class=\"{}\"><b>{}</b></td>", class_of(v), esc(v));
    }
    o.push_str("</tr>\n");
    for (k, s) in data.manifest.sensors.iter().enumerate() {
        let _ = write!(o, "<tr><th>{}</th>", esc(&s.id));
        for r in &data.runs {
            let (text, cls) = cell(data, r, k);
            let _ = write!(
                o,
                "<td class=\"{cls}\"><a href=\"#{}\">{}</a></td>",
                anchor(&r.id, &s.id),
                esc(&text)
            );
        }
        o.push_str("</tr>\n");
    }
    o.push_str("</table>\n");
}

fn anchor(run: &str, sensor: &str) -> String {
    esc(&format!("p-{run}-{sensor}"))
}

fn run_check<'a>(data: &'a ReportData, run: &str) -> Option<&'a RunCheck> {
    data.check.as_ref()?.runs.iter().find(|r| r.run == run)
}

fn campaign(o: &mut String, data: &ReportData) {
    let m = &data.manifest;
    o.push_str("<h2>Campaign</h2><table>");
    let mut row = |k: &str, v: String| {
        let _ = write!(o, "<tr><th>{k}</th><td>{v}</td></tr>");
    };
    row("campaign", esc(&m.campaign.name));
    row("start", esc(&m.campaign.start.0.to_rfc3339()));
    row(
        "operator",
        esc(m.campaign.operator.as_deref().unwrap_or("–")),
    );
    row(
        "description",
        esc(m.campaign.description.as_deref().unwrap_or("–")),
    );
    row(
        "bridge",
        format!(
            "{} ({}; model <code>{}</code>)",
            esc(&m.bridge.name),
            esc(m.bridge.location.as_deref().unwrap_or("no location")),
            esc(&m.bridge.model)
        ),
    );
    let axles: Vec<String> = m
        .vehicle
        .axle_weights
        .iter()
        .map(|f| format!("{:.1} kN", f.0 / 1e3))
        .collect();
    row(
        "vehicle",
        format!(
            "{} (model <code>{}</code>; axle weights {})",
            esc(m.vehicle.name.as_deref().unwrap_or("unnamed")),
            esc(&m.vehicle.model),
            if axles.is_empty() {
                "not given".into()
            } else {
                axles.join(", ")
            }
        ),
    );
    let lanes: Vec<String> = m
        .lanes
        .iter()
        .map(|l| {
            format!(
                "{} at y = {:.2} m{}",
                esc(&l.name),
                l.y.0,
                opt(l.width, |w| format!(", {:.2} m wide", w.0))
            )
        })
        .collect();
    row("lanes", lanes.join("; "));
    o.push_str("</table>\n");
    sensors_table(o, data);
    runs_table(o, data);
}

fn sensors_table(o: &mut String, data: &ReportData) {
    o.push_str("<h3>Sensors</h3><table><tr><th>id</th><th>quantity</th><th>girder</th><th>span</th><th>x (m)</th><th>y (m)</th><th>rate (Hz)</th><th>noise (data unit)</th><th>description</th></tr>");
    for s in &data.manifest.sensors {
        let _ = write!(
            o,
            "<tr><td>{}</td><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{:.3}</td><td class=\"num\">{:.3}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td>{}</td></tr>",
            esc(&s.id),
            s.kind.quantity(),
            s.girder,
            s.span,
            s.x.0,
            s.y.0,
            s.sample_rate_hz,
            opt(s.noise, |n| format!("{n}")),
            esc(s.description.as_deref().unwrap_or(""))
        );
    }
    o.push_str("</table>\n");
}

fn runs_table(o: &mut String, data: &ReportData) {
    o.push_str("<h3>Runs</h3><table><tr><th>id</th><th>lane</th><th>direction</th><th>speed</th><th>start</th><th>description</th></tr>");
    for r in &data.manifest.runs {
        let lane = match &r.lane {
            crate::campaign::quantity::LaneRef::Name(n) => esc(n),
            crate::campaign::quantity::LaneRef::Position(y) => format!("y = {:.2} m", y.0),
        };
        let _ = write!(
            o,
            "<tr><td><a href=\"#run-{0}\">{0}</a></td><td>{1}</td><td>{2}</td><td class=\"num\">{3:.2} m/s</td><td>{4}</td><td>{5}</td></tr>",
            esc(&r.id),
            lane,
            r.direction.as_str(),
            r.speed.0,
            esc(&r.start.0.to_rfc3339()),
            esc(r.description.as_deref().unwrap_or(""))
        );
    }
    o.push_str("</table>\n");
}

fn method(o: &mut String, data: &ReportData) {
    o.push_str("<h2>Method, intervals and tolerances</h2>");
    let methods: std::collections::BTreeSet<&str> = data
        .runs
        .iter()
        .filter_map(|r| r.method.as_deref())
        .collect();
    let _ = write!(
        o,
        "<p>Prediction: {}.</p>",
        if methods.is_empty() {
            "none (the file holds no prediction)".to_string()
        } else {
            esc(&methods.into_iter().collect::<Vec<_>>().join("; "))
        }
    );
    o.push_str("<table><tr><th>parameter</th><th>η</th><th>lower</th><th>upper</th><th>midpoint</th><th>description</th></tr>");
    for i in &data.manifest.intervals {
        let f = |v: Option<f64>| opt(v, |v| format!("{v}"));
        let _ = write!(
            o,
            "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td class=\"num\">{}</td><td>{}</td></tr>",
            esc(&i.name),
            f(i.eta),
            f(i.lower),
            f(i.upper),
            opt(i.midpoint, |v| format!("{v}")).replace('–', "model's nominal"),
            esc(i.description.as_deref().unwrap_or(""))
        );
    }
    o.push_str("</table>");
    if let Some(c) = &data.check {
        let _ = write!(
            o,
            "<p>Tolerance of each channel = model error ({} of the channel's predicted peak) + z·σ (noise z: {}). \
             A channel passes when at least {:.1} % of its samples lie within the bounds widened by its tolerance and, in time, \
             by the alignment's uncertainty; a run passes when every channel does and the best in-box fit explains it.</p>",
            opt(c.model_error, |e| format!("{:.1} %", 100.0 * e)),
            opt(c.options.noise_sigmas, |z| format!("{z}")).replace('–', "Šidák-corrected 95 % over the run's samples"),
            100.0 * c.options.min_inside
        );
    }
}

fn inputs(o: &mut String, data: &ReportData) {
    o.push_str(
        "<h2>Inputs (SHA-256)</h2><table><tr><th>file</th><th>bytes</th><th>SHA-256</th></tr>",
    );
    for i in &data.inputs {
        let _ = write!(
            o,
            "<tr><td>{}</td><td class=\"num\">{}</td><td class=\"hash\">{}</td></tr>",
            esc(&i.name),
            i.bytes,
            i.sha256
        );
    }
    o.push_str("</table><p>The first is the checked file; the others are the campaign files it carries as attachments.</p>\n");
}

fn run_section(o: &mut String, data: &ReportData, run: &RunData, figs: &[&Figure]) {
    let rc = run_check(data, &run.id);
    let _ = write!(
        o,
        "<section class=\"run\" id=\"run-{0}\"><h2>Run {0} {1}</h2>",
        esc(&run.id),
        badge(rc.map(|r| r.verdict.as_str()).unwrap_or("no verdict"))
    );
    if let Some(r) = rc {
        run_facts(o, r);
    } else {
        o.push_str("<p>No bounds for this run: measured channels only.</p>");
    }
    for (ch, fig) in run.channels.iter().zip(figs) {
        let c = super::sensor_check(data, &run.id, &ch.sensor);
        let _ = write!(
            o,
            "<figure id=\"{}\">{}<figcaption>",
            anchor(&run.id, &ch.sensor),
            svg::render(fig)
        );
        caption(o, ch, c);
        o.push_str("</figcaption></figure>\n");
    }
    if let Some(r) = rc.filter(|r| !r.notes.is_empty()) {
        o.push_str("<div class=\"notes\"><p><b>Notes of the prediction and the fits</b></p><ul>");
        for n in &r.notes {
            let _ = write!(o, "<li>{}</li>", esc(n));
        }
        o.push_str("</ul></div>");
    }
    o.push_str("</section>\n");
}

fn run_facts(o: &mut String, r: &RunCheck) {
    let list = |o: &mut String, title: &str, items: &[String]| {
        if !items.is_empty() {
            let _ = write!(o, "<p><b>{title}</b></p><ul>");
            for i in items {
                let _ = write!(o, "<li>{}</li>", esc(i));
            }
            o.push_str("</ul>");
        }
    };
    if r.reasons.is_empty() && r.verdict == Verdict::Pass {
        o.push_str("<p>Every channel lies inside its envelope and the best in-box fit explains the run.</p>");
    }
    list(o, "Why", &r.reasons);
    list(o, "Diagnosis (free fit)", &r.diagnosis);
    let _ = write!(
        o,
        "<p><b>Alignment</b>: entry {} ({}), σ {} s, the alignment explains {} of the signal, {}speed × {}, time tolerance ± {} s.</p>",
        esc(r.entry_time.as_deref().unwrap_or("?")),
        esc(r.alignment.map_or("?", |a| a.as_str())),
        opt(r.alignment_sigma_s, |v| format!("{v:.3}")),
        opt(r.alignment_explained, |v| format!("{:.1} %", 100.0 * v)),
        r.entry_shift_from_recorded_s
            .map(|v| format!("shifted {v:+.3} s from the recorded entry, "))
            .unwrap_or_default(),
        opt(r.speed_factor, |v| format!("{v:.4}")),
        opt(r.time_tolerance_s, |v| format!("{v:.3}"))
    );
    if !r.alignment_identifiable {
        let _ = write!(
            o,
            "<p><b>The alignment is not identifiable</b>: {}.</p>",
            esc(&r.alignment_problem)
        );
    }
    if !r.road.is_empty() {
        let _ = write!(o, "<p><b>Road</b>: {}.</p>", esc(&r.road));
    }
    if !r.time_step.is_empty() {
        let _ = write!(o, "<p><b>Time step</b>: {}.</p>", esc(&r.time_step));
    }
    fit_table(
        o,
        "In-box fit (parameters inside their intervals)",
        r.fit_in_box.as_ref(),
    );
    fit_table(
        o,
        "Free fit (parameters unconstrained)",
        r.fit_free.as_ref(),
    );
}

fn fit_table(o: &mut String, title: &str, f: Option<&FitRecord>) {
    let Some(f) = f else { return };
    let _ = write!(
        o,
        "<h3>{title}</h3><table><tr><th>parameter</th><th>× midpoint</th><th>± se</th><th>interval</th><th>inside</th></tr>"
    );
    for p in f.parameters.iter().filter(|p| !p.fixed) {
        let _ = write!(
            o,
            "<tr><td>{}</td><td class=\"num\">{:.3}</td><td class=\"num\">{}</td><td class=\"num\">[{:.3}, {:.3}]</td><td>{}</td></tr>",
            esc(&p.name),
            p.ratio,
            if p.identifiable { format!("{:.3}", p.ratio_se) } else { "not identifiable".into() },
            p.ratio_lower,
            p.ratio_upper,
            if p.inside { "yes" } else { "<b>no</b>" }
        );
    }
    let _ = write!(
        o,
        "</table><p style=\"font-size:12px\">{} after {} iterations; entry shift {:+.3} s, speed × {:.4}.</p>",
        if f.converged { "converged" } else { "not converged" },
        f.iterations,
        f.entry_shift_s,
        f.speed_factor
    );
}

fn caption(o: &mut String, ch: &super::Channel, c: Option<&SensorCheck>) {
    let Some(c) = c else {
        let what = if ch.no_samples() {
            ch.no_data_note()
        } else {
            "no bounds: not judged".into()
        };
        let _ = write!(o, "<b>{}</b>: {}", esc(&ch.sensor), esc(&what));
        return;
    };
    let _ = write!(
        o,
        "<b>{}</b> {} ",
        esc(&ch.sensor),
        badge(c.verdict.as_str())
    );
    if !c.message.is_empty() {
        let _ = write!(o, "{}. ", esc(&c.message));
    }
    let _ = write!(
        o,
        "{} of {} samples inside ({:.1} %); tolerance ± {} (σ {} from {}); peak change {} in [{}, {}]{}.",
        c.inside,
        c.samples,
        100.0 * c.fraction_inside,
        si(c.tolerance, &c.unit),
        si(c.noise_sigma, &c.unit),
        esc(&c.noise_source),
        opt(c.measured_peak_change, |v| si(v, &c.unit)),
        opt(c.peak_lower_change, |v| si(v, &c.unit)),
        opt(c.peak_upper_change, |v| si(v, &c.unit)),
        opt(c.fit_quasi_static_residual, |v| format!("; in-box fit misses the quasi-static part by {}", si(v, &c.unit)))
    );
}
