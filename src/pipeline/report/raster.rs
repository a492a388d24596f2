//! A [`Figure`] as a PNG image, at twice the SVG's size for print: lines stamped as
//! anti-aliased discs along each segment, the band filled by scanlines, text from the DejaVu
//! Sans bitmaps generated at 2 × 11 px into [`super::font`]. [`render_sheet_png`] lays
//! figures out in a grid as one image. Nothing here knows about sensors or units.

use super::figure::{
    Figure, Role, BAND_ALPHA, BAND_COLOR, FRAME_COLOR, GRID_COLOR, LEGEND_Y, TITLE_Y,
};
use super::font;

const WORST_TEXT: [u8; 3] = [0xb0, 0, 0];

/// Pixels per SVG pixel.
const SCALE: f64 = 2.0;

/// An RGB canvas.
struct Canvas {
    w: usize,
    h: usize,
    px: Vec<[f32; 3]>,
    /// Coverage of the stroke being drawn (a pixel is blended once, to its maximum), and
    /// the pixels it touched, reset at the next stroke.
    cover: Vec<f32>,
    touched: Vec<usize>,
}

impl Canvas {
    fn new(w: usize, h: usize) -> Canvas {
        Canvas {
            w,
            h,
            px: vec![[1.0; 3]; w * h],
            cover: vec![0.0; w * h],
            touched: Vec::new(),
        }
    }

    fn blend(&mut self, x: i64, y: i64, c: [u8; 3], a: f64) {
        if x < 0 || y < 0 || x as usize >= self.w || y as usize >= self.h || a <= 0.0 {
            return;
        }
        let p = &mut self.px[y as usize * self.w + x as usize];
        let a = a.min(1.0) as f32;
        for k in 0..3 {
            p[k] = p[k] * (1.0 - a) + (c[k] as f32 / 255.0) * a;
        }
    }

    /// A disc of radius `r` centred on (x, y), edge anti-aliased.
    fn disc(&mut self, x: f64, y: f64, r: f64, c: [u8; 3]) {
        let (x0, x1) = ((x - r - 1.0).floor() as i64, (x + r + 1.0).ceil() as i64);
        let (y0, y1) = ((y - r - 1.0).floor() as i64, (y + r + 1.0).ceil() as i64);
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                if xx < 0 || yy < 0 || xx as usize >= self.w || yy as usize >= self.h {
                    continue;
                }
                let d = ((xx as f64 + 0.5 - x).powi(2) + (yy as f64 + 0.5 - y).powi(2)).sqrt();
                let a = (r + 0.5 - d).clamp(0.0, 1.0) as f32;
                let i = yy as usize * self.w + xx as usize;
                let had = self.cover[i];
                if a > had {
                    if had == 0.0 {
                        self.touched.push(i);
                    }
                    self.cover[i] = a;
                    self.blend(xx, yy, c, ((a - had) / (1.0 - had).max(1e-6)) as f64);
                }
            }
        }
    }

    /// A polyline of width `w`, dashed when `dash` is given.
    fn polyline(&mut self, pts: &[(f64, f64)], w: f64, c: [u8; 3], dash: Option<(f64, f64)>) {
        for i in self.touched.drain(..) {
            self.cover[i] = 0.0;
        }
        let r = (w / 2.0).max(0.5);
        let mut along = 0.0;
        for s in pts.windows(2) {
            let (a, b) = (s[0], s[1]);
            let len = ((b.0 - a.0).powi(2) + (b.1 - a.1).powi(2)).sqrt();
            let step = if r >= 1.0 { 1.0 } else { 0.5 };
            let steps = (len / step).ceil().max(1.0) as usize;
            for k in 0..=steps {
                let f = k as f64 / steps as f64;
                let on = dash.is_none_or(|(d, g)| (along + f * len) % (d + g) < d);
                if on {
                    self.disc(a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1), r, c);
                }
            }
            along += len;
        }
        if pts.len() == 1 {
            self.disc(pts[0].0, pts[0].1, r, c);
        }
    }

    /// Even-odd scanline fill of a polygon.
    fn fill(&mut self, poly: &[(f64, f64)], c: [u8; 3], a: f64) {
        for y in 0..self.h {
            let yc = y as f64 + 0.5;
            let mut xs: Vec<f64> = Vec::new();
            for i in 0..poly.len() {
                let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
                if (p.1 <= yc) != (q.1 <= yc) {
                    xs.push(p.0 + (yc - p.1) / (q.1 - p.1) * (q.0 - p.0));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks(2) {
                if let [x0, x1] = pair {
                    for x in x0.round() as i64..x1.round() as i64 {
                        self.blend(x, y as i64, c, a);
                    }
                }
            }
        }
    }

    fn rect(&mut self, x: f64, y: f64, w: f64, h: f64, c: [u8; 3]) {
        let pts = [(x, y), (x + w, y), (x + w, y + h), (x, y + h), (x, y)];
        self.polyline(&pts, 1.0, c, None);
    }

    /// Text with its baseline at `y`; `anchor` as in SVG; `vertical` reads bottom to top.
    fn text(&mut self, x: f64, y: f64, s: &str, anchor: &str, vertical: bool) {
        self.glyphs(x, y, s, anchor, vertical, [0x22; 3]);
    }

    fn text_in(&mut self, x: f64, y: f64, s: &str, anchor: &str, color: [u8; 3]) {
        self.glyphs(x, y, s, anchor, false, color);
    }

    fn glyphs(&mut self, x: f64, y: f64, s: &str, anchor: &str, vertical: bool, color: [u8; 3]) {
        let width: f64 = s.chars().map(|ch| glyph(ch).1 as f64).sum();
        let start = match anchor {
            "middle" => -width / 2.0,
            "end" => -width,
            _ => 0.0,
        };
        let mut pen = start;
        for ch in s.chars() {
            let (_, adv, left, w, bits) = glyph(ch);
            for (i, b) in bits.bytes().enumerate() {
                let a = (b as char).to_digit(16).unwrap_or(0) as f64 / 15.0;
                let (gx, gy) = ((i % w as usize) as f64, (i / w as usize) as f64);
                let (dx, dy) = (pen + left as f64 + gx, gy - font::ASCENT as f64);
                let (px, py) = if vertical {
                    (x + dy, y - dx)
                } else {
                    (x + dx, y + dy)
                };
                self.blend(px as i64, py as i64, color, a);
            }
            pen += adv as f64;
        }
    }

    fn png(&self) -> Vec<u8> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.w as u32, self.h as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().expect("PNG header into memory");
            let data: Vec<u8> = self
                .px
                .iter()
                .flat_map(|p| p.map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8))
                .collect();
            wr.write_image_data(&data).expect("PNG data into memory");
        }
        out
    }
}

fn glyph(ch: char) -> (char, u8, i8, u8, &'static str) {
    font::GLYPHS
        .iter()
        .find(|g| g.0 == ch)
        .or_else(|| font::GLYPHS.iter().find(|g| g.0 == '?'))
        .copied()
        .expect("the font has '?'")
}

/// The figure as PNG bytes, at twice the SVG's pixel size.
pub fn render_png(f: &Figure) -> Vec<u8> {
    draw(f).png()
}

/// `figs` in a grid of `cols` columns (each cell as large as the largest figure, white
/// around smaller ones) as PNG bytes, at twice the SVG's pixel size.
pub fn render_sheet_png(figs: &[Figure], cols: usize) -> Vec<u8> {
    let cols = cols.max(1);
    let drawn: Vec<Canvas> = figs.iter().map(draw).collect();
    let cw = drawn.iter().map(|c| c.w).max().unwrap_or(1);
    let ch = drawn.iter().map(|c| c.h).max().unwrap_or(1);
    let rows = figs.len().div_ceil(cols).max(1);
    let mut sheet = Canvas::new(cw * cols.min(figs.len().max(1)), ch * rows);
    for (i, c) in drawn.iter().enumerate() {
        let (x0, y0) = ((i % cols) * cw, (i / cols) * ch);
        for y in 0..c.h {
            let row = &c.px[y * c.w..(y + 1) * c.w];
            let at = (y0 + y) * sheet.w + x0;
            sheet.px[at..at + c.w].copy_from_slice(row);
        }
    }
    sheet.png()
}

/// The figure drawn on a canvas of twice its pixel size.
fn draw(f: &Figure) -> Canvas {
    let mut c = Canvas::new((f.width * SCALE) as usize, (f.height * SCALE) as usize);
    let s = |p: (f64, f64)| (p.0 * SCALE, p.1 * SCALE);
    let a = f.area;
    let (x0, y0, x1, y1) = (
        a.x * SCALE,
        a.y * SCALE,
        (a.x + a.w) * SCALE,
        (a.y + a.h) * SCALE,
    );
    for (x, t) in &f.x_ticks {
        c.polyline(&[(x * SCALE, y0), (x * SCALE, y1)], 1.0, GRID_COLOR, None);
        c.text(x * SCALE, y1 + 24.0, t, "middle", false);
    }
    for (y, t) in &f.y_ticks {
        c.polyline(&[(x0, y * SCALE), (x1, y * SCALE)], 1.0, GRID_COLOR, None);
        c.text(x0 - 8.0, y * SCALE + 4.0, t, "end", false);
    }
    if !f.band.is_empty() {
        let poly: Vec<_> = f.band.iter().map(|&p| s(p)).collect();
        c.fill(&poly, BAND_COLOR, BAND_ALPHA);
    }
    for l in &f.lines {
        let st = &l.style;
        for seg in &l.segments {
            let pts: Vec<_> = seg.iter().map(|&p| s(p)).collect();
            c.polyline(
                &pts,
                st.width * SCALE,
                st.color,
                st.dash.map(|(d, g)| (d * SCALE, g * SCALE)),
            );
        }
    }
    let out = Role::Outside.style();
    for &p in &f.outside {
        c.polyline(&[s(p)], out.width * SCALE, out.color, None);
    }
    if let Some((p, l)) = &f.worst {
        let q = s(*p);
        let ring: Vec<_> = (0..=40)
            .map(|k| {
                let t = k as f64 / 40.0 * std::f64::consts::TAU;
                (q.0 + 12.0 * t.cos(), q.1 + 12.0 * t.sin())
            })
            .collect();
        c.polyline(&ring, 3.0, out.color, None);
        c.text_in(l.x * SCALE, l.y * SCALE, &l.text, l.anchor, WORST_TEXT);
    }
    if let Some(n) = &f.note {
        c.text((x0 + x1) / 2.0, (y0 + y1) / 2.0, n, "middle", false);
    }
    c.rect(x0, y0, x1 - x0, y1 - y0, FRAME_COLOR);
    c.text(x1, y1 + 64.0, &f.x_label, "end", false);
    c.text(26.0, (y0 + y1) / 2.0, &f.y_label, "middle", true);
    c.text(x0, TITLE_Y * SCALE, &f.title, "start", false);
    legend(&mut c, f);
    c
}

fn legend(c: &mut Canvas, f: &Figure) {
    let mut x = f.area.x * SCALE;
    let y = LEGEND_Y * SCALE;
    for st in &f.legend {
        let pts = if st.dots {
            vec![(x + 18.0, y - 8.0)]
        } else {
            vec![(x, y - 8.0), (x + 36.0, y - 8.0)]
        };
        let dash = st.dash.map(|(d, g)| (d * SCALE, g * SCALE));
        c.polyline(&pts, st.width * SCALE, st.color, dash);
        c.text(x + 44.0, y, &st.label, "start", false);
        let w: f64 = st.label.chars().map(|ch| glyph(ch).1 as f64).sum();
        x += 44.0 + w + 32.0;
    }
}
