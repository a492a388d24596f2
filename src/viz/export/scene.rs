//! The replay's pictures other than the time series: the 3D deck (girders and slab drawn
//! with their real depth, sensors coloured by verdict, the midpoint dynamic deflected shape,
//! the measured deflections at the sensors and the truck at every frame) and the per-run
//! overview of the peaks (measured peak against its peak bounds, by girder).
//!
//! It knows Rerun's archetypes, the bridge's geometry and the check report; it computes no
//! response (the deflected shape comes from `predict::midpoint_motions`).

use super::{col, rr, ExportError, FAIL, MEASURED, MIDPOINT, PASS};
use crate::check::{SensorCheck, Verdict};
use crate::model::bridge::Bridge;
use crate::predict::DeckMotion;

/// One sensor as the scene draws it.
pub struct SensorMark {
    pub id: String,
    pub xyz: [f32; 3],
}

/// Depth of the girders and thickness of the slab (m) from the bridge's description, with
/// a girder depth of twice the neutral-axis height when the description gives none.
pub fn depths(bridge: &Bridge) -> (f64, f64) {
    let spec = bridge.spec.as_ref();
    let girder = spec
        .and_then(|s| s.girder.as_ref())
        .and_then(|g| g.depth)
        .or_else(|| {
            bridge
                .spans
                .first()
                .and_then(|s| s.girders.first())
                .map(|g| 2.0 * g.neutral_axis_height)
        })
        .unwrap_or(1.0);
    let slab = spec
        .and_then(|s| s.deck.as_ref())
        .map(|d| d.thickness)
        .unwrap_or(0.2);
    (girder, slab)
}

/// The undeformed deck: slab and girders as boxes of their real depth (wireframe).
pub fn log_bridge(rec: &rerun::RecordingStream, bridge: &Bridge) -> Result<(), ExportError> {
    let (depth, slab) = depths(bridge);
    let w = bridge.deck_width;
    let (mut centers, mut halves) = (Vec::new(), Vec::new());
    for sp in &bridge.spans {
        let xm = (sp.x_start + sp.length / 2.0) as f32;
        centers.push([xm, (w / 2.0) as f32, (-slab / 2.0) as f32]);
        halves.push([
            (sp.length / 2.0) as f32,
            (w / 2.0) as f32,
            (slab / 2.0) as f32,
        ]);
    }
    rec.log_static(
        "world/bridge/slab",
        &rerun::Boxes3D::from_centers_and_half_sizes(centers, halves)
            .with_colors([col([150, 150, 150, 255])])
            .with_radii([0.01]),
    )
    .map_err(rr)?;
    let (mut centers, mut halves) = (Vec::new(), Vec::new());
    let web = ((depth - slab).max(0.05) / 2.0) as f32;
    for sp in &bridge.spans {
        let xm = (sp.x_start + sp.length / 2.0) as f32;
        for g in &sp.girders {
            centers.push([xm, g.y as f32, (-slab) as f32 - web]);
            halves.push([(sp.length / 2.0) as f32, 0.2, web]);
        }
    }
    rec.log_static(
        "world/bridge/girders",
        &rerun::Boxes3D::from_centers_and_half_sizes(centers, halves)
            .with_colors([col([110, 110, 110, 255])])
            .with_radii([0.008]),
    )
    .map_err(rr)?;
    Ok(())
}

/// The sensors of one run coloured by their verdict (strain gauges at the girder soffit).
pub fn log_sensors(
    rec: &rerun::RecordingStream,
    run: &str,
    marks: &[SensorMark],
    verdict: &dyn Fn(&str) -> Option<Verdict>,
) -> Result<(), ExportError> {
    let colors: Vec<rerun::Color> = marks
        .iter()
        .map(|m| match verdict(&m.id) {
            Some(Verdict::Fail) => col(FAIL),
            Some(Verdict::Pass) => col(PASS),
            _ => col([200, 200, 0, 255]),
        })
        .collect();
    rec.log_static(
        format!("world/{run}/sensors").as_str(),
        &rerun::Points3D::new(marks.iter().map(|m| m.xyz))
            .with_colors(colors)
            .with_labels(marks.iter().map(|m| m.id.clone()))
            .with_radii([0.18]),
    )
    .map_err(rr)?;
    Ok(())
}

/// The eye of the 3D view: an oblique view of the instrumented spans from the deck's
/// y = 0 side.
pub fn eye(bridge: &Bridge, marks: &[SensorMark]) -> ([f32; 3], [f32; 3]) {
    let on = |sp: &crate::model::bridge::Span| {
        marks.iter().any(|m| {
            let x = m.xyz[0] as f64;
            x >= sp.x_start - 1e-6 && x <= sp.x_end() + 1e-6
        })
    };
    let spans: Vec<_> = bridge.spans.iter().filter(|s| on(s)).collect();
    let (x0, x1) = match (spans.first(), spans.last()) {
        (Some(a), Some(b)) => (a.x_start, b.x_end()),
        _ => (0.0, bridge.length()),
    };
    let len = (x1 - x0).max(bridge.deck_width);
    let xc = (x0 + x1) / 2.0;
    let yc = bridge.deck_width / 2.0;
    let target = [xc as f32, yc as f32, -1.0];
    let pos = [
        (xc - 0.25 * len) as f32,
        (yc - 1.05 * len) as f32,
        (0.55 * len) as f32,
    ];
    (pos, target)
}

/// Sorts the sensors of a quantity the way the panels and the overview show them.
pub fn by_girder(marks: &mut [(u32, u32, f64, String)]) {
    marks.sort_by(|a, b| {
        (a.0, a.1)
            .cmp(&(b.0, b.1))
            .then(a.2.total_cmp(&b.2))
            .then(a.3.cmp(&b.3))
    });
}

/// The overview of one run and quantity: per sensor (left to right by girder) a whisker
/// from the lower to the upper peak bound and the measured peak as a dot coloured by the
/// verdict, all relative to the sensor's baseline. Values are drawn upward positive (the
/// 2D view's y grows downward, so y = −value·k).
pub struct Overview {
    whiskers: Vec<Vec<[f32; 2]>>,
    points: Vec<[f32; 2]>,
    colors: Vec<rerun::Color>,
    labels: Vec<String>,
    width: f32,
    unit: String,
    /// The visible range (x0, x1, y0, y1).
    pub range: [f64; 4],
}

pub fn overview(checks: &[&SensorCheck], scale: f64, unit: &str) -> Overview {
    let n = checks.len().max(1) as f64;
    let pick = |a: Option<f64>, b: Option<f64>| a.or(b).unwrap_or(f64::NAN) * scale;
    let vals: Vec<(f64, f64, f64)> = checks
        .iter()
        .map(|c| {
            (
                pick(c.peak_lower_change, c.peak_lower),
                pick(c.peak_upper_change, c.peak_upper),
                pick(c.measured_peak_change, c.measured_peak),
            )
        })
        .collect();
    let (mut vmin, mut vmax) = (0.0f64, 0.0f64);
    for v in vals.iter().flat_map(|&(a, b, m)| [a, b, m]) {
        if v.is_finite() {
            vmin = vmin.min(v);
            vmax = vmax.max(v);
        }
    }
    let range = (vmax - vmin).max(1e-9);
    // Equal axes in a 2D view: the values span 0.7 of the width.
    let k = 0.7 * n / range;
    let y = |v: f64| (-v * k) as f32;
    let mut o = Overview {
        whiskers: vec![],
        points: vec![],
        colors: vec![],
        labels: vec![],
        width: n as f32,
        unit: unit.to_string(),
        range: [-0.3, n + 0.3, -vmax * k - 0.15 * n, -vmin * k + 0.15 * n],
    };
    for (i, (c, &(lo, hi, m))) in checks.iter().zip(&vals).enumerate() {
        let x = i as f32 + 0.5;
        if lo.is_finite() && hi.is_finite() {
            o.whiskers.push(vec![[x, y(lo)], [x, y(hi)]]);
            o.whiskers.push(vec![[x - 0.15, y(lo)], [x + 0.15, y(lo)]]);
            o.whiskers.push(vec![[x - 0.15, y(hi)], [x + 0.15, y(hi)]]);
        }
        if m.is_finite() {
            o.points.push([x, y(m)]);
            o.colors.push(col(if c.passed() { PASS } else { FAIL }));
            o.labels.push(format!("{} {m:.1}", c.sensor));
        }
    }
    o
}

impl Overview {
    pub fn log(&self, rec: &rerun::RecordingStream, origin: &str) -> Result<(), ExportError> {
        rec.log_static(
            format!("{origin}/bounds").as_str(),
            &rerun::LineStrips2D::new(self.whiskers.clone())
                .with_colors([col(MIDPOINT)])
                .with_radii([0.03]),
        )
        .map_err(rr)?;
        rec.log_static(
            format!("{origin}/zero").as_str(),
            &rerun::LineStrips2D::new([[[0.0f32, 0.0], [self.width, 0.0]]])
                .with_colors([col([120, 120, 120, 255])])
                .with_radii([0.01])
                .with_labels([format!("0 {}", self.unit)]),
        )
        .map_err(rr)?;
        rec.log_static(
            format!("{origin}/measured").as_str(),
            &rerun::Points2D::new(self.points.clone())
                .with_colors(self.colors.clone())
                .with_labels(self.labels.clone())
                .with_radii([0.12]),
        )
        .map_err(rr)?;
        Ok(())
    }
}

/// The girder grid of a motion at one frame: top and soffit lines of every girder (every
/// second node), cross lines at every fifth station.
fn deck_strips(m: &DeckMotion, uz: &[f32], ex: f32, depth: f32) -> Vec<Vec<[f32; 3]>> {
    let p = |n: usize, z0: f32| {
        let [x, y] = m.nodes[n];
        [x as f32, y as f32, z0 + uz[n] * ex]
    };
    let mut out = Vec::new();
    for line in &m.girder_lines {
        let keep: Vec<usize> = line
            .iter()
            .enumerate()
            .filter(|(i, _)| i % 2 == 0 || *i + 1 == line.len())
            .map(|(_, &n)| n)
            .collect();
        out.push(keep.iter().map(|&n| p(n, 0.0)).collect());
        out.push(keep.iter().map(|&n| p(n, -depth)).collect());
    }
    let per_span = m.girder_lines.first().map(|l| l.len()).unwrap_or(1).max(1);
    for (i, line) in m.cross_lines.iter().enumerate() {
        let station = i % per_span;
        if station % 5 == 0 || station + 1 == per_span {
            out.push(line.iter().map(|&n| p(n, 0.0)).collect());
        }
    }
    out
}

/// One frame of a run: the deflected deck, the measured deflections at the deflection
/// sensors (`measured`: (x, y, value in m)) and the truck.
#[allow(clippy::too_many_arguments)]
pub fn log_frame(
    rec: &rerun::RecordingStream,
    run: &str,
    m: &DeckMotion,
    k: usize,
    ex: f64,
    depth: f64,
    measured: &[(f32, f32, f32)],
    truck: (f64, f64),
) -> Result<(), ExportError> {
    let ex32 = ex as f32;
    rec.log(
        format!("world/{run}/bridge_deflected").as_str(),
        &rerun::LineStrips3D::new(deck_strips(m, &m.uz[k], ex32, depth as f32))
            .with_radii([0.025])
            .with_colors([col(MIDPOINT)]),
    )
    .map_err(rr)?;
    rec.log(
        format!("world/{run}/measured").as_str(),
        &rerun::Points3D::new(measured.iter().map(|&(x, y, v)| [x, y, v * ex32]))
            .with_colors([col(MEASURED)])
            .with_radii([0.14]),
    )
    .map_err(rr)?;
    let wheels = &m.wheels[k];
    rec.log(
        format!("world/{run}/truck/wheels").as_str(),
        &rerun::Boxes3D::from_centers_and_half_sizes(
            wheels.iter().map(|w| [w[0] as f32, w[1] as f32, 0.5]),
            wheels.iter().map(|_| [0.5f32, 0.15, 0.5]),
        )
        .with_colors([col([60, 60, 60, 255])]),
    )
    .map_err(rr)?;
    let (len, half_width) = truck;
    let (x0, x1) = wheels
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), w| (a.min(w[0]), b.max(w[0])));
    let yc = wheels.iter().map(|w| w[1]).sum::<f64>() / wheels.len().max(1) as f64;
    let xc = if wheels.is_empty() {
        m.front_x[k]
    } else {
        (x0 + x1) / 2.0
    };
    let half_len = ((x1 - x0).max(len) / 2.0 + 0.5) as f32;
    rec.log(
        format!("world/{run}/truck/body").as_str(),
        &rerun::Boxes3D::from_centers_and_half_sizes(
            [[xc as f32, yc as f32, 2.0]],
            [[half_len, (half_width + 0.3) as f32, 1.0]],
        )
        .with_colors([col([255, 165, 0, 255])]),
    )
    .map_err(rr)?;
    Ok(())
}
