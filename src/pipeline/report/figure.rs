//! The plot model: everything already in pixels (axes, ticks, decimated polylines, markers,
//! labels), so that the SVG writer and the PNG rasteriser draw the same figure and neither
//! knows about sensors, units or methods. Two kinds are built here: the plot of one channel
//! in one run ([`Figure::channel`], the check report's) and a plot of labelled series
//! ([`Figure::series`]: `reproduce`'s bounds against time, one panel per η), each line
//! carrying its [`Style`].

use super::{Channel, ChannelBounds};
use crate::check::SensorCheck;

/// Size of every channel plot, px (fits an A4 page width at 96 dpi with 12 mm margins).
pub const WIDTH: f64 = 720.0;
pub const HEIGHT: f64 = 286.0;
/// Baselines of the title and of the legend row above the plot area.
pub const TITLE_Y: f64 = 15.0;
pub const LEGEND_Y: f64 = 32.0;

/// A rectangle in pixels (top-left origin).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

/// What a drawn element shows; fixes its colour, width, dash and legend label.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    Measured,
    Lower,
    Midpoint,
    Upper,
    Fit,
    /// The envelope the check judged against (bounds widened in time and by the tolerance).
    Envelope,
    Outside,
}

/// How a line is drawn and what the legend calls it.
#[derive(Clone, Debug, PartialEq)]
pub struct Style {
    pub color: [u8; 3],
    pub width: f64,
    /// Dash and gap lengths, px.
    pub dash: Option<(f64, f64)>,
    pub label: String,
    /// Short CSS class of the SVG element (one class per style of a document).
    pub class: String,
    /// Drawn as round dots, one per point (the legend shows one dot), not as a line.
    pub dots: bool,
}

/// Colour of the band between lower and upper (drawn at [`BAND_ALPHA`]).
pub const BAND_COLOR: [u8; 3] = [0x15, 0x65, 0xc0];
pub const BAND_ALPHA: f64 = 0.12;
/// Colour of the plot-area frame and the axes.
pub const FRAME_COLOR: [u8; 3] = [0x55, 0x55, 0x55];
/// Colour of the grid lines.
pub const GRID_COLOR: [u8; 3] = [0xe3, 0xe3, 0xe3];

impl Role {
    pub fn style(self) -> Style {
        let s = |color, width, dash, label: &str, class: &str| Style {
            color,
            width,
            dash,
            label: label.into(),
            class: class.into(),
            dots: false,
        };
        match self {
            Role::Measured => s([0x22, 0x22, 0x22], 1.0, None, "measured", "m"),
            Role::Lower => s(BAND_COLOR, 2.0, None, "lower", "lo"),
            Role::Upper => s([0xc2, 0x18, 0x5b], 2.0, None, "upper", "up"),
            Role::Midpoint => s([0x6a, 0x7f, 0x9a], 1.2, Some((6.0, 4.0)), "midpoint", "mid"),
            Role::Fit => s([0xef, 0x6c, 0x00], 1.5, None, "best fit", "fit"),
            Role::Envelope => s(
                [0x90, 0x90, 0x90],
                1.0,
                Some((2.0, 2.0)),
                "judged envelope",
                "env",
            ),
            Role::Outside => Style {
                dots: true,
                ..s([0xd5, 0x00, 0x00], 4.0, None, "outside", "out")
            },
        }
    }
}

/// One polyline, split where the data has gaps.
#[derive(Clone, Debug)]
pub struct Line {
    pub style: Style,
    pub segments: Vec<Vec<(f64, f64)>>,
}

/// A label at a point; `anchor` is `start`, `middle` or `end` (as SVG's text-anchor).
#[derive(Clone, Debug)]
pub struct Label {
    pub x: f64,
    pub y: f64,
    pub text: String,
    pub anchor: &'static str,
}

/// One plot, in pixels.
#[derive(Clone, Debug)]
pub struct Figure {
    pub width: f64,
    pub height: f64,
    pub area: Rect,
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Tick positions (px along the axis) and labels.
    pub x_ticks: Vec<(f64, String)>,
    pub y_ticks: Vec<(f64, String)>,
    /// Polygon between lower and upper (filled in [`BAND_COLOR`]).
    pub band: Vec<(f64, f64)>,
    pub lines: Vec<Line>,
    /// Samples the check counted outside the envelope.
    pub outside: Vec<(f64, f64)>,
    /// Circle and text at the worst exceedance.
    pub worst: Option<((f64, f64), Label)>,
    /// Shown in the middle of the plot area when there is nothing to plot.
    pub note: Option<String>,
    /// The legend's entries, left to right.
    pub legend: Vec<Style>,
    /// Data → pixel map of the y axis (`None` when there is no finite value).
    pub y_scale: Option<Scale>,
}

/// Display scale and unit of an SI unit: `m` in mm, `m/m` in µε.
pub fn display_unit(si: &str) -> (f64, &'static str) {
    match si {
        "m" => (1e3, "mm"),
        "m/m" => (1e6, "µε"),
        _ => (1.0, ""),
    }
}

/// "Nice" tick values covering [lo, hi], about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(hi > lo) || !lo.is_finite() || !hi.is_finite() {
        return vec![];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last).map(|k| k as f64 * step).collect()
}

/// A tick label with just enough decimals for `step`.
fn tick_label(v: f64, ticks: &[f64]) -> String {
    let step = ticks.windows(2).map(|w| w[1] - w[0]).next().unwrap_or(1.0);
    let dec = (-(step.log10().floor()) as i32).clamp(0, 6) as usize;
    let dec = if (step * 10f64.powi(dec as i32)).fract().abs() > 1e-6 {
        dec + 1
    } else {
        dec
    };
    let s = format!("{:.*}", dec, v);
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        format!("{:.*}", dec, 0.0)
    } else {
        s.replace('-', "−")
    }
}

/// Linear map from data to pixels.
#[derive(Clone, Copy, Debug)]
pub struct Scale {
    pub d0: f64,
    pub d1: f64,
    pub p0: f64,
    pub p1: f64,
}

impl Scale {
    pub fn px(&self, v: f64) -> f64 {
        self.p0 + (v - self.d0) / (self.d1 - self.d0) * (self.p1 - self.p0)
    }
}

/// Min and max of each pixel column, in time order, then the points that a straight line
/// would not reproduce within `eps` px dropped (Douglas–Peucker): peaks are kept, smooth
/// curves shrink to a few dozen points. NaN splits the line.
pub fn decimate(xs: &[f64], ys: &[f64], eps: f64) -> Vec<Vec<(f64, f64)>> {
    let mut segs = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    let mut i = 0;
    while i < xs.len() {
        if !ys[i].is_finite() || !xs[i].is_finite() {
            if !cur.is_empty() {
                segs.push(std::mem::take(&mut cur));
            }
            i += 1;
            continue;
        }
        let col = xs[i].floor();
        let (mut lo, mut hi) = ((xs[i], ys[i]), (xs[i], ys[i]));
        let mut lo_first = true;
        let mut j = i;
        while j < xs.len() && ys[j].is_finite() && xs[j].floor() == col {
            if ys[j] < lo.1 {
                lo = (xs[j], ys[j]);
                lo_first = false;
            }
            if ys[j] > hi.1 {
                hi = (xs[j], ys[j]);
                lo_first = true;
            }
            j += 1;
        }
        if lo == hi {
            cur.push(lo);
        } else if lo_first {
            cur.extend([lo, hi]);
        } else {
            cur.extend([hi, lo]);
        }
        i = j;
    }
    if !cur.is_empty() {
        segs.push(cur);
    }
    segs.into_iter().map(|s| simplify(&s, eps)).collect()
}

/// Douglas–Peucker with an explicit stack.
fn simplify(p: &[(f64, f64)], eps: f64) -> Vec<(f64, f64)> {
    if p.len() < 3 {
        return p.to_vec();
    }
    let mut keep = vec![false; p.len()];
    keep[0] = true;
    keep[p.len() - 1] = true;
    let mut stack = vec![(0usize, p.len() - 1)];
    while let Some((a, b)) = stack.pop() {
        let (ax, ay) = p[a];
        let (dx, dy) = (p[b].0 - ax, p[b].1 - ay);
        let len = (dx * dx + dy * dy).sqrt().max(1e-12);
        let (mut far, mut dmax) = (a, 0.0);
        for (k, q) in p.iter().enumerate().take(b).skip(a + 1) {
            let d = ((q.0 - ax) * dy - (q.1 - ay) * dx).abs() / len;
            if d > dmax {
                (far, dmax) = (k, d);
            }
        }
        if dmax > eps {
            keep[far] = true;
            stack.push((a, far));
            stack.push((far, b));
        }
    }
    p.iter()
        .zip(keep)
        .filter_map(|(q, k)| k.then_some(*q))
        .collect()
}

/// Largest and smallest finite value of several slices (NaN, NaN when none).
fn extent<'a>(vs: impl Iterator<Item = &'a [f64]>) -> (f64, f64) {
    vs.flat_map(|v| v.iter().copied())
        .filter(|v| v.is_finite())
        .fold((f64::NAN, f64::NAN), |(lo, hi), v| (lo.min(v), hi.max(v)))
}

const DECIMATE_EPS: f64 = 0.3;
/// Every role of the check report's plots, in the order of their legend entries.
pub(crate) const LEGEND_ORDER: [Role; 7] = [
    Role::Measured,
    Role::Lower,
    Role::Midpoint,
    Role::Upper,
    Role::Fit,
    Role::Envelope,
    Role::Outside,
];

/// The plot area of a `width` × `height` plot: room for the tick labels and the rotated y
/// label on the left, the title and legend rows above, the x label below.
fn plot_area(width: f64, height: f64) -> Rect {
    // Half-pixel edges: the 1 px frame falls on whole pixels (crisp in a browser).
    Rect {
        x: 64.5,
        y: 42.5,
        w: width - 64.0 - 14.0,
        h: height - 42.0 - 44.0,
    }
}

/// One series of a [`SeriesPlot`]: values against x (a NaN splits the line) and how they
/// are drawn. Series of the same label share one legend entry (a lower and an upper bound).
#[derive(Clone, Debug)]
pub struct Series<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub style: Style,
}

/// What a plot of labelled series shows, in data units; [`Figure::series`] maps it to
/// pixels.
#[derive(Clone, Debug)]
pub struct SeriesPlot<'a> {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Drawn in order (the last on top).
    pub series: Vec<Series<'a>>,
    /// Indices of two series (lower, upper) whose band is shaded.
    pub band: Option<(usize, usize)>,
}

impl Figure {
    /// The plot of one channel: measured, the band and lines of the bounds, the best fit,
    /// the samples outside and the worst exceedance, against seconds since entry.
    pub fn channel(ch: &Channel, check: Option<&SensorCheck>, title: &str) -> Figure {
        let (k, unit) = display_unit(&ch.unit);
        let (size, area) = ((WIDTH, HEIGHT), plot_area(WIDTH, HEIGHT));
        let (x0, x1) = ch.window_s;
        let b = ch.bounds.as_ref();
        let e = ch.envelope.as_ref();
        let (lo, hi) = extent(
            [ch.measured.as_slice(), ch.fit_value.as_slice()]
                .into_iter()
                .chain(b.iter().chain(e.iter()).map(|b| b.lower.as_slice()))
                .chain(b.iter().chain(e.iter()).map(|b| b.upper.as_slice())),
        );
        let y_label = if unit.is_empty() {
            ch.quantity.to_string()
        } else {
            format!("{} ({unit})", ch.quantity)
        };
        let mut fig = Figure::frame(size, area, title, y_label, (x0, x1), (lo * k, hi * k));
        if ch.from_start {
            fig.x_label = "time since the run's start (s)".into();
        }
        if ch.measured.iter().all(|v| !v.is_finite()) {
            fig.note = Some(ch.no_data_note());
            return fig;
        }
        let sx = fig.x_scale(x0, x1);
        let sy = fig.y_scale.expect("data range");
        let px = |t: &[f64]| t.iter().map(|&t| sx.px(t)).collect::<Vec<_>>();
        let py = |v: &[f64]| v.iter().map(|&v| sy.px(v * k)).collect::<Vec<_>>();
        if let Some(e) = e {
            let ex = px(&e.t);
            fig.add_line(Role::Envelope.style(), &ex, &py(&e.upper));
            fig.add_line(Role::Envelope.style(), &ex, &py(&e.lower));
        }
        if let Some(b) = b {
            fig.add_bounds(b, &px(&b.t), &py);
        }
        if !ch.fit_t.is_empty() {
            fig.add_line(Role::Fit.style(), &px(&ch.fit_t), &py(&ch.fit_value));
        }
        let (mx, my) = (px(&ch.t), py(&ch.measured));
        fig.add_line(Role::Measured.style(), &mx, &my);
        fig.add_outside(ch, &sx, &sy, k);
        if let Some(c) = check {
            fig.add_worst(ch, c, (&sx, &sy), (k, unit));
        }
        let rank = |s: &Style| LEGEND_ORDER.iter().position(|r| r.style().class == s.class);
        fig.legend.sort_by_key(rank);
        fig.legend.dedup();
        fig
    }

    /// A plot of labelled series of `width` × `height` px: the series against x, the band
    /// between two of them shaded, one legend entry per label in the order first drawn.
    /// The axes span every finite value (y padded by 6 %).
    pub fn series(plot: &SeriesPlot, width: f64, height: f64) -> Figure {
        let area = plot_area(width, height);
        let (x0, x1) = extent(plot.series.iter().map(|s| s.x));
        let (lo, hi) = extent(plot.series.iter().map(|s| s.y));
        let x = if x0.is_finite() { (x0, x1) } else { (0.0, 1.0) };
        let mut fig = Figure::frame(
            (width, height),
            area,
            &plot.title,
            plot.y_label.clone(),
            x,
            (lo, hi),
        );
        fig.x_label = plot.x_label.clone();
        let Some(sy) = fig.y_scale else {
            fig.note = Some("no finite value to plot".into());
            return fig;
        };
        let sx = fig.x_scale(x.0, x.1);
        let pixels = |s: &Series| -> (Vec<f64>, Vec<f64>) {
            (
                s.x.iter().map(|&v| sx.px(v)).collect(),
                s.y.iter().map(|&v| sy.px(v)).collect(),
            )
        };
        if let Some((l, u)) = plot.band {
            let ((xl, yl), (xu, yu)) = (pixels(&plot.series[l]), pixels(&plot.series[u]));
            if xl == xu {
                fig.band = band_between(&xl, &yl, &yu);
            }
        }
        for s in &plot.series {
            let (xs, ys) = pixels(s);
            fig.add_line(s.style.clone(), &xs, &ys);
        }
        let mut seen = std::collections::HashSet::new();
        fig.legend.retain(|s| seen.insert(s.label.clone()));
        fig
    }

    /// Axes, ticks and labels of a `size` plot with the plot area `area`, no data; the x
    /// label says seconds since entry until the caller says otherwise.
    fn frame(
        size: (f64, f64),
        area: Rect,
        title: &str,
        y_label: String,
        x: (f64, f64),
        y: (f64, f64),
    ) -> Figure {
        let mut fig = Figure {
            width: size.0,
            height: size.1,
            area,
            title: title.to_string(),
            x_label: "time since entry (s)".into(),
            y_label,
            x_ticks: vec![],
            y_ticks: vec![],
            band: vec![],
            lines: vec![],
            outside: vec![],
            worst: None,
            note: None,
            legend: vec![],
            y_scale: None,
        };
        let sx = fig.x_scale(x.0, x.1);
        let xt = nice_ticks(x.0, x.1, 10);
        fig.x_ticks = xt.iter().map(|&v| (sx.px(v), tick_label(v, &xt))).collect();
        if y.0.is_finite() && y.1.is_finite() {
            let pad = ((y.1 - y.0) * 0.06).max(1e-9 + y.1.abs() * 0.05);
            let sy = Scale {
                d0: y.0 - pad,
                d1: y.1 + pad,
                p0: area.y + area.h,
                p1: area.y,
            };
            let yt = nice_ticks(sy.d0, sy.d1, 5);
            fig.y_ticks = yt.iter().map(|&v| (sy.px(v), tick_label(v, &yt))).collect();
            fig.y_scale = Some(sy);
        }
        fig
    }

    fn x_scale(&self, x0: f64, x1: f64) -> Scale {
        let x1 = if x1 > x0 { x1 } else { x0 + 1.0 };
        Scale {
            d0: x0,
            d1: x1,
            p0: self.area.x,
            p1: self.area.x + self.area.w,
        }
    }

    fn add_line(&mut self, style: Style, xs: &[f64], ys: &[f64]) {
        let segments = decimate(xs, ys, DECIMATE_EPS);
        if segments.iter().any(|s| !s.is_empty()) {
            self.legend.push(style.clone());
            self.lines.push(Line { style, segments });
        }
    }

    fn add_bounds(&mut self, b: &ChannelBounds, xs: &[f64], py: &dyn Fn(&[f64]) -> Vec<f64>) {
        let (lo, mid, up) = (py(&b.lower), py(&b.midpoint), py(&b.upper));
        self.band = band_between(xs, &lo, &up);
        self.add_line(Role::Upper.style(), xs, &up);
        self.add_line(Role::Midpoint.style(), xs, &mid);
        self.add_line(Role::Lower.style(), xs, &lo);
    }

    /// One marker per pixel of the samples the check counted outside.
    fn add_outside(&mut self, ch: &Channel, sx: &Scale, sy: &Scale, k: f64) {
        let mut seen = std::collections::HashSet::new();
        for &t in &ch.outside_s {
            let i =
                ch.t.partition_point(|&x| x < t)
                    .min(ch.t.len().saturating_sub(1));
            let Some(&v) = ch.measured.get(i) else {
                continue;
            };
            let p = (sx.px(t), sy.px(v * k));
            if p.0.is_finite() && p.1.is_finite() && seen.insert((p.0 as i64, p.1 as i64)) {
                self.outside.push(p);
            }
        }
        if !self.outside.is_empty() {
            self.legend.push(Role::Outside.style());
        }
    }

    fn add_worst(&mut self, ch: &Channel, c: &SensorCheck, s: (&Scale, &Scale), u: (f64, &str)) {
        let (Some(t), true) = (c.worst_exceedance_s, c.worst_exceedance > 0.0) else {
            return;
        };
        let i =
            ch.t.partition_point(|&x| x < t)
                .min(ch.t.len().saturating_sub(1));
        let Some(&v) = ch.measured.get(i).filter(|v| v.is_finite()) else {
            return;
        };
        let p = (s.0.px(t), s.1.px(v * u.0));
        // Below the plot on the left, clear of the data; the circle marks the sample.
        let label = Label {
            x: self.area.x,
            y: self.area.y + self.area.h + 32.0,
            text: format!(
                "worst exceedance {} {} at {:+.2} s (circled)",
                fmt_value(c.worst_exceedance * u.0),
                u.1,
                t
            ),
            anchor: "start",
        };
        self.worst = Some((p, label));
    }
}

/// The polygon between a lower and an upper line of the same x pixels (upper left to
/// right, then lower back), empty when either has a gap: a band is shaded only where it is
/// whole.
fn band_between(xs: &[f64], lower: &[f64], upper: &[f64]) -> Vec<(f64, f64)> {
    let upper = decimate(xs, upper, DECIMATE_EPS);
    let lower = decimate(xs, lower, DECIMATE_EPS);
    match (upper.as_slice(), lower.as_slice()) {
        ([u], [l]) => u.iter().chain(l.iter().rev()).copied().collect(),
        _ => vec![],
    }
}

/// A value with three significant digits.
pub fn fmt_value(v: f64) -> String {
    let a = v.abs();
    let s = if a >= 100.0 {
        format!("{v:.0}")
    } else if a >= 10.0 {
        format!("{v:.1}")
    } else if a >= 1.0 {
        format!("{v:.2}")
    } else {
        format!("{v:.3}")
    };
    s.replace('-', "−")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        assert_eq!(
            nice_ticks(0.0, 10.0, 5),
            vec![0.0, 2.0, 4.0, 6.0, 8.0, 10.0]
        );
        // 4.1 / 5 = 0.82 per tick rounds up to a step of 1
        let t = nice_ticks(-3.7, 0.4, 5);
        assert_eq!(t, vec![-3.0, -2.0, -1.0, 0.0]);
        assert_eq!(tick_label(-1.0, &t), "−1");
        // 2.1 / 5 = 0.42 rounds up to 0.5: one decimal
        let t = nice_ticks(-1.7, 0.4, 5);
        assert_eq!(t, vec![-1.5, -1.0, -0.5, 0.0]);
        assert_eq!(tick_label(-1.5, &t), "−1.5");
    }

    fn style(label: &str, class: &str) -> Style {
        Style {
            color: [0, 0, 0],
            width: 1.0,
            dash: None,
            label: label.into(),
            class: class.into(),
            dots: false,
        }
    }

    #[test]
    fn a_series_point_maps_to_its_pixel() {
        // y over [0, 1], padded by 6 % to [−0.06, 1.06]; a 560 × 340 plot has its area at
        // x 64.5 + 482 px and y 42.5 + 254 px (y downwards)
        let x = [0.0, 5.0, 10.0];
        let (peak, top, floor) = ([0.0, 0.5, 0.0], [1.0; 3], [0.0; 3]);
        let plot = SeriesPlot {
            title: "t".into(),
            x_label: "time (s)".into(),
            y_label: "deflection (mm)".into(),
            series: vec![
                Series {
                    x: &x,
                    y: &floor,
                    style: style("bounds", "b"),
                },
                Series {
                    x: &x,
                    y: &top,
                    style: style("bounds", "b"),
                },
                Series {
                    x: &x,
                    y: &peak,
                    style: style("nominal", "n"),
                },
            ],
            band: Some((0, 1)),
        };
        let f = Figure::series(&plot, 560.0, 340.0);
        assert_eq!(
            f.area,
            Rect {
                x: 64.5,
                y: 42.5,
                w: 482.0,
                h: 254.0
            }
        );
        let want: (f64, f64) = (64.5 + 0.5 * 482.0, 42.5 + 254.0 * (1.06 - 0.5) / 1.12);
        assert!((want.1 - 169.5).abs() < 1e-12);
        let near =
            |p: (f64, f64), q: (f64, f64)| (p.0 - q.0).abs() < 1e-9 && (p.1 - q.1).abs() < 1e-9;
        let nominal = &f.lines[2];
        assert_eq!(nominal.style.label, "nominal");
        assert!(
            nominal.segments[0].iter().any(|&p| near(p, want)),
            "{:?}",
            nominal.segments
        );
        // the upper bound at the top of the padded range, the lower at its bottom
        let y_of = |v: f64| 42.5 + 254.0 * (1.06 - v) / 1.12;
        assert!(f.lines[1].segments[0]
            .iter()
            .all(|p| (p.1 - y_of(1.0)).abs() < 1e-9));
        assert!(f.lines[0].segments[0]
            .iter()
            .all(|p| (p.1 - y_of(0.0)).abs() < 1e-9));
        // x spans the data exactly: the first and last points at the area's edges
        assert!(near(f.lines[0].segments[0][0], (64.5, y_of(0.0))));
        assert!(near(
            *f.lines[0].segments[0].last().unwrap(),
            (546.5, y_of(0.0))
        ));
        // one legend entry per label, in the order drawn; the band between the two bounds
        let labels: Vec<&str> = f.legend.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["bounds", "nominal"]);
        assert_eq!(f.band.len(), 4, "{:?}", f.band);
        assert_eq!(f.x_label, "time (s)");
        assert_eq!(f.x_ticks.first().map(|t| t.1.as_str()), Some("0"));
        assert_eq!(f.x_ticks.last().map(|t| t.1.as_str()), Some("10"));
    }

    #[test]
    fn a_series_plot_without_finite_values_says_so() {
        let x = [0.0, 1.0];
        let y = [f64::NAN; 2];
        let plot = SeriesPlot {
            title: "t".into(),
            x_label: "x".into(),
            y_label: "y".into(),
            series: vec![Series {
                x: &x,
                y: &y,
                style: style("a", "a"),
            }],
            band: None,
        };
        let f = Figure::series(&plot, 400.0, 300.0);
        assert!(f.lines.is_empty() && f.note.is_some());
    }

    #[test]
    fn decimation_keeps_peaks_and_drops_straight_runs() {
        let xs: Vec<f64> = (0..10_000).map(|i| i as f64 * 0.05).collect();
        let mut ys: Vec<f64> = xs.iter().map(|x| x * 0.1).collect();
        ys[5_000] = 100.0;
        let d = decimate(&xs, &ys, 0.3);
        assert_eq!(d.len(), 1);
        assert!(d[0].len() < 10, "{}", d[0].len());
        assert!(d[0].iter().any(|p| p.1 == 100.0));
        ys[10] = f64::NAN;
        assert_eq!(decimate(&xs, &ys, 0.3).len(), 2);
    }
}
