//! A [`Figure`] as inline SVG. Styles are CSS classes ([`css`], put once in the page's
//! `<style>`) so that each plot carries only its coordinates; text uses the reader's
//! sans-serif font (no font is embedded or fetched). [`sheet`] lays figures out in a grid
//! as one standalone SVG file with its own `<style>`.

use super::figure::{
    Figure, Style, BAND_ALPHA, BAND_COLOR, FRAME_COLOR, GRID_COLOR, LEGEND_ORDER, LEGEND_Y, TITLE_Y,
};
use std::fmt::Write as _;

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// The classes every plot of the check report uses.
pub fn css() -> String {
    let mut o = base_css();
    for r in LEGEND_ORDER {
        o.push_str(&line_css(&r.style()));
    }
    o
}

/// The classes of the frame, grid, band and text of every plot.
fn base_css() -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "svg.plot{{font:11px sans-serif;background:#fff}} svg.plot text{{fill:#222}} \
         .fr{{fill:none;stroke:{}}} .gr{{stroke:{};stroke-width:1}} \
         .band{{fill:{};fill-opacity:{BAND_ALPHA};stroke:none}} .ttl{{font-weight:bold;font-size:12px}} \
         .note{{font-size:14px;fill:#777}} .wst{{fill:none;stroke:#d50000;stroke-width:1.5}} svg.plot text.wtx{{fill:#b00000}}",
        hex(FRAME_COLOR),
        hex(GRID_COLOR),
        hex(BAND_COLOR)
    );
    o
}

/// The class of one line style (dots are zero-length strokes with round caps).
fn line_css(s: &Style) -> String {
    let dash = s
        .dash
        .map(|(a, b)| format!(";stroke-dasharray:{a} {b}"))
        .unwrap_or_default();
    let cap = if s.dots {
        ";stroke-linecap:round"
    } else {
        ";stroke-linejoin:round"
    };
    format!(
        ".{}{{fill:none;stroke:{};stroke-width:{}{dash}{cap}}}\n",
        s.class,
        hex(s.color),
        s.width
    )
}

/// `figs` in a grid of `cols` columns (each cell as large as the largest figure) as one
/// standalone SVG document: white background, the classes of the lines drawn in its own
/// `<style>`.
pub fn sheet(figs: &[Figure], cols: usize) -> String {
    let cols = cols.max(1);
    let cw = figs.iter().map(|f| f.width).fold(0.0, f64::max);
    let ch = figs.iter().map(|f| f.height).fold(0.0, f64::max);
    let (w, h) = (
        cw * cols.min(figs.len().max(1)) as f64,
        ch * figs.len().div_ceil(cols).max(1) as f64,
    );
    let mut style = base_css();
    let mut classes = std::collections::BTreeSet::new();
    for s in figs
        .iter()
        .flat_map(|f| f.lines.iter().map(|l| &l.style).chain(&f.legend))
    {
        if classes.insert(s.class.clone()) {
            style.push_str(&line_css(s));
        }
    }
    let mut o = format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n<svg xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\">\n<style>\n{style}</style>\n<rect width=\"100%\" height=\"100%\" fill=\"#fff\"/>\n"
    );
    for (i, f) in figs.iter().enumerate() {
        let (x, y) = ((i % cols) as f64 * cw, (i / cols) as f64 * ch);
        let _ = writeln!(
            o,
            "<g transform=\"translate({} {})\">{}</g>",
            n(x),
            n(y),
            render(f)
        );
    }
    o.push_str("</svg>\n");
    o
}

/// A coordinate with at most one decimal.
fn n(v: f64) -> String {
    let r = (v * 10.0).round() / 10.0;
    if r == r.trunc() {
        format!("{}", r as i64)
    } else {
        format!("{r:.1}")
    }
}

pub fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn path(points: &[(f64, f64)]) -> String {
    let mut d = String::with_capacity(points.len() * 9);
    for (i, p) in points.iter().enumerate() {
        d.push(if i == 0 { 'M' } else { ' ' });
        d.push_str(&n(p.0));
        d.push(' ');
        d.push_str(&n(p.1));
    }
    d
}

/// The figure as an `<svg>` element.
pub fn render(f: &Figure) -> String {
    let mut o = String::with_capacity(16 * 1024);
    let _ = write!(
        o,
        "<svg class=\"plot\" xmlns=\"http://www.w3.org/2000/svg\" viewBox=\"0 0 {w} {h}\" width=\"{w}\" height=\"{h}\" role=\"img\" aria-label=\"{}\">",
        escape(&f.title),
        w = f.width,
        h = f.height
    );
    axes(&mut o, f);
    if !f.band.is_empty() {
        let _ = write!(o, "<path class=\"band\" d=\"{}Z\"/>", path(&f.band));
    }
    for l in &f.lines {
        let d: Vec<String> = l.segments.iter().map(|s| path(s)).collect();
        let _ = write!(
            o,
            "<path class=\"{}\" d=\"{}\"/>",
            l.style.class,
            d.join("")
        );
    }
    if !f.outside.is_empty() {
        let d: String = f
            .outside
            .iter()
            .map(|p| format!("M{} {}h0", n(p.0), n(p.1)))
            .collect();
        let _ = write!(o, "<path class=\"out\" d=\"{d}\"/>");
    }
    if let Some((p, l)) = &f.worst {
        let _ = write!(
            o,
            "<circle class=\"wst\" cx=\"{}\" cy=\"{}\" r=\"6\"/><text class=\"wtx\" x=\"{}\" y=\"{}\" text-anchor=\"{}\">{}</text>",
            n(p.0),
            n(p.1),
            n(l.x),
            n(l.y),
            l.anchor,
            escape(&l.text)
        );
    }
    if let Some(note) = &f.note {
        let a = f.area;
        let _ = write!(
            o,
            "<text class=\"note\" x=\"{}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            n(a.x + a.w / 2.0),
            n(a.y + a.h / 2.0),
            escape(note)
        );
    }
    legend(&mut o, f);
    o.push_str("</svg>");
    o
}

fn axes(o: &mut String, f: &Figure) {
    let a = f.area;
    let (x0, y0, x1, y1) = (a.x, a.y, a.x + a.w, a.y + a.h);
    let mut grid = String::new();
    for (x, _) in &f.x_ticks {
        let _ = write!(grid, "M{} {}V{}", n(*x), n(y0), n(y1));
    }
    for (y, _) in &f.y_ticks {
        let _ = write!(grid, "M{} {}H{}", n(x0), n(*y), n(x1));
    }
    let _ = write!(o, "<path class=\"gr\" d=\"{grid}\"/>");
    let _ = write!(
        o,
        "<rect class=\"fr\" x=\"{}\" y=\"{}\" width=\"{}\" height=\"{}\"/>",
        n(x0),
        n(y0),
        n(a.w),
        n(a.h)
    );
    for (x, t) in &f.x_ticks {
        let _ = write!(
            o,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"middle\">{t}</text>",
            n(*x),
            n(y1 + 14.0)
        );
    }
    for (y, t) in &f.y_ticks {
        let _ = write!(
            o,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{t}</text>",
            n(x0 - 5.0),
            n(y + 4.0)
        );
    }
    let _ = write!(
        o,
        "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{}</text>",
        n(x1),
        n(y1 + 32.0),
        escape(&f.x_label)
    );
    let _ = write!(
        o,
        "<text transform=\"translate(14 {}) rotate(-90)\" text-anchor=\"middle\">{}</text>",
        n(y0 + a.h / 2.0),
        escape(&f.y_label)
    );
    let _ = write!(
        o,
        "<text class=\"ttl\" x=\"{}\" y=\"{}\">{}</text>",
        n(x0),
        n(TITLE_Y),
        escape(&f.title)
    );
}

/// Legend entries in a row above the plot area, from its left edge.
fn legend(o: &mut String, f: &Figure) {
    let mut x = f.area.x;
    let y = LEGEND_Y;
    for s in &f.legend {
        let d = if s.dots {
            format!("M{} {}h0", n(x + 9.0), n(y - 4.0))
        } else {
            format!("M{} {}h18", n(x), n(y - 4.0))
        };
        let _ = write!(o, "<path class=\"{}\" d=\"{d}\"/>", s.class);
        let _ = write!(
            o,
            "<text x=\"{}\" y=\"{}\">{}</text>",
            n(x + 22.0),
            n(y),
            escape(&s.label)
        );
        x += 22.0 + 5.8 * s.label.chars().count() as f64 + 16.0;
    }
}
