//! Line plots rendered to PNG: axes with ticks, labelled series, a legend, panels in a grid.
//!
//! Just enough to show bounds versus time (the paper's Figs. 8 and 11) without a plotting
//! stack: lines are rasterised into an RGB buffer (Bresenham, 2 px wide), text uses a
//! built-in 5×7 bitmap font (upper case, digits, a few symbols), and the `png` crate encodes
//! the image. It knows nothing about bridges.

use std::path::Path;

#[derive(Clone, Debug)]
pub struct Series {
    pub label: String,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub color: [u8; 3],
    pub dashed: bool,
}

#[derive(Clone, Debug, Default)]
pub struct Panel {
    pub title: String,
    pub xlabel: String,
    pub ylabel: String,
    pub series: Vec<Series>,
}

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("{path}: {message}")]
    Write { path: String, message: String },
}

const FONT: &[(char, [&str; 7])] = &[
    (
        '0',
        [
            ".###.", "#...#", "#..##", "#.#.#", "##..#", "#...#", ".###.",
        ],
    ),
    (
        '1',
        [
            "..#..", ".##..", "..#..", "..#..", "..#..", "..#..", ".###.",
        ],
    ),
    (
        '2',
        [
            ".###.", "#...#", "....#", "...#.", "..#..", ".#...", "#####",
        ],
    ),
    (
        '3',
        [
            "#####", "...#.", "..#..", "...#.", "....#", "#...#", ".###.",
        ],
    ),
    (
        '4',
        [
            "...#.", "..##.", ".#.#.", "#..#.", "#####", "...#.", "...#.",
        ],
    ),
    (
        '5',
        [
            "#####", "#....", "####.", "....#", "....#", "#...#", ".###.",
        ],
    ),
    (
        '6',
        [
            "..##.", ".#...", "#....", "####.", "#...#", "#...#", ".###.",
        ],
    ),
    (
        '7',
        [
            "#####", "....#", "...#.", "..#..", ".#...", ".#...", ".#...",
        ],
    ),
    (
        '8',
        [
            ".###.", "#...#", "#...#", ".###.", "#...#", "#...#", ".###.",
        ],
    ),
    (
        '9',
        [
            ".###.", "#...#", "#...#", ".####", "....#", "...#.", ".##..",
        ],
    ),
    (
        'A',
        [
            ".###.", "#...#", "#...#", "#####", "#...#", "#...#", "#...#",
        ],
    ),
    (
        'B',
        [
            "####.", "#...#", "#...#", "####.", "#...#", "#...#", "####.",
        ],
    ),
    (
        'C',
        [
            ".###.", "#...#", "#....", "#....", "#....", "#...#", ".###.",
        ],
    ),
    (
        'D',
        [
            "###..", "#..#.", "#...#", "#...#", "#...#", "#..#.", "###..",
        ],
    ),
    (
        'E',
        [
            "#####", "#....", "#....", "####.", "#....", "#....", "#####",
        ],
    ),
    (
        'F',
        [
            "#####", "#....", "#....", "####.", "#....", "#....", "#....",
        ],
    ),
    (
        'G',
        [
            ".###.", "#...#", "#....", "#.###", "#...#", "#...#", ".####",
        ],
    ),
    (
        'H',
        [
            "#...#", "#...#", "#...#", "#####", "#...#", "#...#", "#...#",
        ],
    ),
    (
        'I',
        [
            ".###.", "..#..", "..#..", "..#..", "..#..", "..#..", ".###.",
        ],
    ),
    (
        'J',
        [
            "..###", "...#.", "...#.", "...#.", "...#.", "#..#.", ".##..",
        ],
    ),
    (
        'K',
        [
            "#...#", "#..#.", "#.#..", "##...", "#.#..", "#..#.", "#...#",
        ],
    ),
    (
        'L',
        [
            "#....", "#....", "#....", "#....", "#....", "#....", "#####",
        ],
    ),
    (
        'M',
        [
            "#...#", "##.##", "#.#.#", "#.#.#", "#...#", "#...#", "#...#",
        ],
    ),
    (
        'N',
        [
            "#...#", "#...#", "##..#", "#.#.#", "#..##", "#...#", "#...#",
        ],
    ),
    (
        'O',
        [
            ".###.", "#...#", "#...#", "#...#", "#...#", "#...#", ".###.",
        ],
    ),
    (
        'P',
        [
            "####.", "#...#", "#...#", "####.", "#....", "#....", "#....",
        ],
    ),
    (
        'Q',
        [
            ".###.", "#...#", "#...#", "#...#", "#.#.#", "#..#.", ".##.#",
        ],
    ),
    (
        'R',
        [
            "####.", "#...#", "#...#", "####.", "#.#..", "#..#.", "#...#",
        ],
    ),
    (
        'S',
        [
            ".####", "#....", "#....", ".###.", "....#", "....#", "####.",
        ],
    ),
    (
        'T',
        [
            "#####", "..#..", "..#..", "..#..", "..#..", "..#..", "..#..",
        ],
    ),
    (
        'U',
        [
            "#...#", "#...#", "#...#", "#...#", "#...#", "#...#", ".###.",
        ],
    ),
    (
        'V',
        [
            "#...#", "#...#", "#...#", "#...#", "#...#", ".#.#.", "..#..",
        ],
    ),
    (
        'W',
        [
            "#...#", "#...#", "#...#", "#.#.#", "#.#.#", "#.#.#", ".#.#.",
        ],
    ),
    (
        'X',
        [
            "#...#", "#...#", ".#.#.", "..#..", ".#.#.", "#...#", "#...#",
        ],
    ),
    (
        'Y',
        [
            "#...#", "#...#", ".#.#.", "..#..", "..#..", "..#..", "..#..",
        ],
    ),
    (
        'Z',
        [
            "#####", "....#", "...#.", "..#..", ".#...", "#....", "#####",
        ],
    ),
    (
        '-',
        [
            ".....", ".....", ".....", "#####", ".....", ".....", ".....",
        ],
    ),
    (
        '+',
        [
            ".....", "..#..", "..#..", "#####", "..#..", "..#..", ".....",
        ],
    ),
    (
        '.',
        [
            ".....", ".....", ".....", ".....", ".....", ".##..", ".##..",
        ],
    ),
    (
        ',',
        [
            ".....", ".....", ".....", ".....", ".##..", "..#..", ".#...",
        ],
    ),
    (
        ':',
        [
            ".....", ".##..", ".##..", ".....", ".##..", ".##..", ".....",
        ],
    ),
    (
        '=',
        [
            ".....", ".....", "#####", ".....", "#####", ".....", ".....",
        ],
    ),
    (
        '(',
        [
            "...#.", "..#..", ".#...", ".#...", ".#...", "..#..", "...#.",
        ],
    ),
    (
        ')',
        [
            ".#...", "..#..", "...#.", "...#.", "...#.", "..#..", ".#...",
        ],
    ),
    (
        '/',
        [
            "....#", "...#.", "...#.", "..#..", ".#...", ".#...", "#....",
        ],
    ),
    (
        '[',
        [
            ".###.", ".#...", ".#...", ".#...", ".#...", ".#...", ".###.",
        ],
    ),
    (
        ']',
        [
            ".###.", "...#.", "...#.", "...#.", "...#.", "...#.", ".###.",
        ],
    ),
    (
        '%',
        [
            "##...", "##..#", "...#.", "..#..", ".#...", "#..##", "...##",
        ],
    ),
];

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<u8>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        Canvas {
            w,
            h,
            px: vec![255; w * h * 3],
        }
    }

    fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            let i = (y as usize * self.w + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }

    fn line(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: [u8; 3], width: i64, dash: bool) {
        let (dx, dy) = ((x1 - x0).abs(), -(y1 - y0).abs());
        let (sx, sy) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let (mut x, mut y, mut err) = (x0, y0, dx + dy);
        let mut n = 0u32;
        loop {
            if !dash || (n / 6) % 2 == 0 {
                for ox in 0..width {
                    for oy in 0..width {
                        self.set(x + ox, y + oy, c);
                    }
                }
            }
            n += 1;
            if x == x1 && y == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x += sx;
            }
            if e2 <= dx {
                err += dx;
                y += sy;
            }
        }
    }

    fn text(&mut self, x: i64, y: i64, s: &str, c: [u8; 3], scale: i64) {
        let mut cx = x;
        for ch in s.chars() {
            let up = ch.to_ascii_uppercase();
            if let Some((_, rows)) = FONT.iter().find(|(k, _)| *k == up) {
                for (r, row) in rows.iter().enumerate() {
                    for (col, b) in row.bytes().enumerate() {
                        if b == b'#' {
                            for ox in 0..scale {
                                for oy in 0..scale {
                                    self.set(
                                        cx + col as i64 * scale + ox,
                                        y + r as i64 * scale + oy,
                                        c,
                                    );
                                }
                            }
                        }
                    }
                }
            }
            cx += 6 * scale;
        }
    }

    fn text_width(s: &str, scale: i64) -> i64 {
        s.chars().count() as i64 * 6 * scale
    }
}

/// A "nice" tick step for a range.
fn ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    let span = (hi - lo).abs().max(1e-300);
    let raw = span / n as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * step {
        out.push(if t.abs() < 1e-12 * step { 0.0 } else { t });
        t += step;
    }
    out
}

fn fmt_tick(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if !(1e-3..1e5).contains(&a) {
        format!("{v:.1e}")
    } else {
        let s = format!("{v:.4}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    }
}

fn draw_panel(c: &mut Canvas, ox: i64, oy: i64, w: i64, h: i64, p: &Panel) {
    let (left, right, top, bottom) = (90, 20, 34, 52);
    let (pw, ph) = (w - left - right, h - top - bottom);
    let (x0, y0) = (ox + left, oy + top);
    let all_x = p.series.iter().flat_map(|s| s.x.iter().copied());
    let all_y = p
        .series
        .iter()
        .flat_map(|s| s.y.iter().copied())
        .filter(|v| v.is_finite());
    let (xmin, xmax) = all_x.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
        (a.0.min(v), a.1.max(v))
    });
    let (mut ymin, mut ymax) = all_y.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
        (a.0.min(v), a.1.max(v))
    });
    if !(ymax > ymin) {
        ymin -= 1.0;
        ymax += 1.0;
    }
    let pad = 0.05 * (ymax - ymin);
    ymin -= pad;
    ymax += pad;
    let px = |x: f64| x0 + ((x - xmin) / (xmax - xmin).max(1e-300) * pw as f64) as i64;
    let py = |y: f64| y0 + ph - ((y - ymin) / (ymax - ymin) * ph as f64) as i64;
    let grey = [200, 200, 200];
    let black = [0, 0, 0];
    for t in ticks(xmin, xmax, 6) {
        let x = px(t);
        c.line(x, y0, x, y0 + ph, grey, 1, false);
        let s = fmt_tick(t);
        c.text(x - Canvas::text_width(&s, 1) / 2, y0 + ph + 6, &s, black, 1);
    }
    for t in ticks(ymin, ymax, 6) {
        let y = py(t);
        c.line(x0, y, x0 + pw, y, grey, 1, false);
        let s = fmt_tick(t);
        c.text(x0 - Canvas::text_width(&s, 1) - 6, y - 3, &s, black, 1);
    }
    c.line(x0, y0, x0 + pw, y0, black, 1, false);
    c.line(x0, y0 + ph, x0 + pw, y0 + ph, black, 1, false);
    c.line(x0, y0, x0, y0 + ph, black, 1, false);
    c.line(x0 + pw, y0, x0 + pw, y0 + ph, black, 1, false);
    for s in &p.series {
        let mut prev: Option<(i64, i64)> = None;
        for (x, y) in s.x.iter().zip(&s.y) {
            if !y.is_finite() {
                prev = None;
                continue;
            }
            let q = (px(*x), py(*y));
            if let Some(p0) = prev {
                c.line(p0.0, p0.1, q.0, q.1, s.color, 2, s.dashed);
            }
            prev = Some(q);
        }
    }
    c.text(
        x0 + pw / 2 - Canvas::text_width(&p.title, 2) / 2,
        oy + 8,
        &p.title,
        black,
        2,
    );
    c.text(
        x0 + pw / 2 - Canvas::text_width(&p.xlabel, 1) / 2,
        y0 + ph + 24,
        &p.xlabel,
        black,
        1,
    );
    c.text(ox + 4, y0 - 14, &p.ylabel, black, 1);
    // legend, top right inside the plot
    let mut ly = y0 + 8;
    for s in &p.series {
        let lx = x0 + pw - Canvas::text_width(&s.label, 1) - 40;
        c.line(lx, ly + 3, lx + 24, ly + 3, s.color, 2, s.dashed);
        c.text(lx + 30, ly, &s.label, black, 1);
        ly += 12;
    }
}

/// Renders panels in a grid of `cols` columns to a PNG file (written atomically).
pub fn render_png(
    panels: &[Panel],
    cols: usize,
    panel_w: usize,
    panel_h: usize,
    path: &Path,
) -> Result<(), PlotError> {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let mut c = Canvas::new(cols * panel_w, rows * panel_h);
    for (i, p) in panels.iter().enumerate() {
        draw_panel(
            &mut c,
            ((i % cols) * panel_w) as i64,
            ((i / cols) * panel_h) as i64,
            panel_w as i64,
            panel_h as i64,
            p,
        );
    }
    let err = |m: String| PlotError::Write {
        path: path.display().to_string(),
        message: m,
    };
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, c.w as u32, c.h as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| err(e.to_string()))?;
        wr.write_image_data(&c.px).map_err(|e| err(e.to_string()))?;
    }
    // The caller has applied the --force rule to the figure's path; inputs are never PNGs.
    crate::output::write_file(path, &bytes, &[], true).map_err(|e| err(e.to_string()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_and_cover_the_range() {
        let t = ticks(-2.3e-3, -1.1e-3, 6);
        assert!(t.len() >= 3 && t[0] >= -2.3e-3 && *t.last().unwrap() <= -1.1e-3 + 1e-12);
        let step = t[1] - t[0];
        assert!((step - 2e-4).abs() < 1e-12, "{step}");
    }

    #[test]
    fn writes_a_png_that_decodes() {
        let dir = std::env::temp_dir().join(format!("bb-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = Panel {
            title: "test".into(),
            xlabel: "t (s)".into(),
            ylabel: "y".into(),
            series: vec![Series {
                label: "sin".into(),
                x: (0..100).map(|i| i as f64).collect(),
                y: (0..100).map(|i| (i as f64 / 10.0).sin()).collect(),
                color: [200, 0, 0],
                dashed: false,
            }],
        };
        let path = dir.join("t.png");
        render_png(&[p.clone(), p], 2, 400, 300, &path).unwrap();
        let dec = png::Decoder::new(std::fs::File::open(&path).unwrap());
        let reader = dec.read_info().unwrap();
        assert_eq!((reader.info().width, reader.info().height), (800, 300));
    }
}
