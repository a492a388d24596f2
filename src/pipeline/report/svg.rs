//! A [`Figure`] as inline SVG. Styles are CSS classes ([`CSS`], put once in the page's
//! `<style>`) so that each plot carries only its coordinates; text uses the reader's
//! sans-serif font (no font is embedded or fetched).

use super::figure::{
    Figure, Role, BAND_ALPHA, BAND_COLOR, FRAME_COLOR, GRID_COLOR, LEGEND_Y, TITLE_Y,
};
use std::fmt::Write as _;

fn hex(c: [u8; 3]) -> String {
    format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
}

/// The classes every plot uses.
pub fn css() -> String {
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
    for r in [
        Role::Measured,
        Role::Lower,
        Role::Midpoint,
        Role::Upper,
        Role::Fit,
        Role::Envelope,
        Role::Outside,
    ] {
        let s = r.style();
        let dash = s
            .dash
            .map(|(a, b)| format!(";stroke-dasharray:{a} {b}"))
            .unwrap_or_default();
        let cap = if r == Role::Outside {
            ";stroke-linecap:round"
        } else {
            ";stroke-linejoin:round"
        };
        let _ = writeln!(
            o,
            ".{}{{fill:none;stroke:{};stroke-width:{}{dash}{cap}}}",
            s.class,
            hex(s.color),
            s.width
        );
    }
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
            l.role.style().class,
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
    for r in &f.legend {
        let s = r.style();
        let d = if *r == Role::Outside {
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
            s.label
        );
        x += 22.0 + 5.8 * s.label.chars().count() as f64 + 16.0;
    }
}
