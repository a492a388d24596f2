//! The HTML check report (issue 13): self-contained, and drawn where it should be in a real
//! browser; its bad inputs through the CLI.
//!
//! The browser test renders a report with known flat bounds in headless Chromium, takes a
//! screenshot and finds the lower and upper bound lines of the first plot by their colours
//! at the rows the plot model puts them. It is skipped with a message when `chromium` is not
//! installed, unless `BRIDGEBOUNDS_REQUIRE_CHROMIUM=1` (set by `.ci/run`, which installs it).

use bridgebounds::campaign::Manifest;
use bridgebounds::report::figure::{Role, FRAME_COLOR};
use bridgebounds::report::{figures, render_html, Channel, ChannelBounds, ReportData, RunData};
use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    crate::support::root()
}

fn tmp_dir(tag: &str) -> PathBuf {
    let p = std::env::temp_dir().join(format!("bridgebounds-report-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&p);
    std::fs::create_dir_all(&p).unwrap();
    p
}

const LOWER_MM: f64 = -2.0;
const UPPER_MM: f64 = 1.0;

/// The bundled campaign's manifest with one run whose first channel has flat bounds
/// [−2, 1] mm and a measured sine inside them except a short excursion; the second
/// channel has no samples.
fn fixture() -> ReportData {
    let path = repo().join("recordings/cypress-bayou/campaign.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut manifest = Manifest::from_toml_str(&text, "campaign.toml").unwrap();
    manifest.runs.truncate(1);
    let t: Vec<f64> = (0..800).map(|i| -2.0 + i as f64 * 0.01).collect();
    let mut channels = Vec::new();
    for (k, s) in manifest.sensors.iter().enumerate() {
        let mut ch = Channel {
            sensor: s.id.clone(),
            quantity: s.kind.quantity().into(),
            unit: s.kind.si_unit().into(),
            window_s: (-2.0, 6.0),
            ..Default::default()
        };
        if k != 1 {
            let scale = if s.kind.si_unit() == "m" { 1e-3 } else { 1e-6 };
            ch.t = t.clone();
            ch.measured = t
                .iter()
                .map(|x| scale * (-0.5 + 0.8 * (x * 2.0).sin()))
                .collect();
            ch.bounds = Some(ChannelBounds {
                t: t.clone(),
                lower: vec![LOWER_MM * scale; t.len()],
                midpoint: vec![-0.5 * scale; t.len()],
                upper: vec![UPPER_MM * scale; t.len()],
            });
        }
        channels.push(ch);
    }
    ReportData {
        source: "fixture.mcap".into(),
        manifest,
        check: None,
        no_check: Some("a test fixture".into()),
        runs: vec![RunData {
            id: "run1".into(),
            entry_ns: 0,
            window_ns: (0, 8_000_000_000),
            method: Some("fixture".into()),
            channels,
        }],
        inputs: vec![],
    }
}

#[test]
fn the_report_is_one_self_contained_file_that_says_which_cells_have_no_samples() {
    let data = fixture();
    let html = render_html(&data);
    for banned in ["<script", "<link", "@import", "url(", "src=", "@font-face"] {
        assert!(!html.contains(banned), "the report holds {banned:?}");
    }
    let external: Vec<&str> = html
        .match_indices("http")
        .map(|(i, _)| &html[i..(i + 30).min(html.len())])
        .filter(|s| !s.starts_with("http://www.w3.org/2000/svg"))
        .collect();
    assert!(external.is_empty(), "external references: {external:?}");
    assert!(html.contains("Verdicts: sensors × runs"));
    assert!(
        html.contains("no samples"),
        "the empty channel's cell says so"
    );
    assert!(html.contains("No bounds"), "{}", &html[..2000]);
    assert_eq!(
        html.matches("<svg class=\"plot\"").count(),
        data.manifest.sensors.len()
    );
    assert!(html.contains("deflection (mm)") && html.contains("strain (µε)"));
}

fn chromium() -> Option<PathBuf> {
    let found = ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .map(|n| {
            std::env::var_os("PATH")
                .map(|p| {
                    std::env::split_paths(&p)
                        .map(|d| d.join(n))
                        .collect::<Vec<_>>()
                })
                .unwrap_or_default()
        })
        .flatten()
        .find(|p| p.is_file());
    if found.is_none() {
        let msg = "chromium not installed: skipping the browser test (apt-get install chromium)";
        if std::env::var("BRIDGEBOUNDS_REQUIRE_CHROMIUM").is_ok_and(|v| v == "1") {
            panic!("{msg} (BRIDGEBOUNDS_REQUIRE_CHROMIUM=1 makes this a failure)");
        }
        eprintln!("SKIPPED: {msg}");
    }
    found
}

/// Headless screenshot of `html` at 800 px width; the decoded RGB rows.
pub fn screenshot(browser: &Path, html: &Path, png: &Path, height: u32) -> (usize, usize, Vec<u8>) {
    let o = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--force-device-scale-factor=1",
            "--default-background-color=ffffffff",
        ])
        .arg(format!("--screenshot={}", png.display()))
        .arg(format!("--window-size=800,{height}"))
        .arg(format!("file://{}", html.display()))
        .output()
        .expect("chromium runs");
    assert!(
        png.is_file(),
        "no screenshot: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let dec = png::Decoder::new(std::fs::File::open(png).unwrap());
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size()];
    let info = r.next_frame(&mut buf).unwrap();
    let ch = info.color_type.samples();
    let rgb: Vec<u8> = buf[..info.buffer_size()]
        .chunks(ch)
        .flat_map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width as usize, info.height as usize, rgb)
}

fn near(p: &[u8], c: [u8; 3], tol: i32) -> bool {
    (0..3).all(|k| (p[k] as i32 - c[k] as i32).abs() <= tol)
}

/// Rows where at least `min` pixels have colour `c`.
fn rows_with(img: &(usize, usize, Vec<u8>), c: [u8; 3], min: usize) -> Vec<usize> {
    let (w, h, px) = img;
    (0..*h)
        .filter(|&y| {
            (0..*w)
                .filter(|&x| near(&px[(y * w + x) * 3..], c, 40))
                .count()
                >= min
        })
        .collect()
}

#[test]
fn a_browser_draws_the_bounds_where_the_plot_model_puts_them() {
    let Some(browser) = chromium() else { return };
    let data = fixture();
    let dir = tmp_dir("browser");
    let html = dir.join("report.html");
    std::fs::write(&html, render_html(&data)).unwrap();
    let img = screenshot(&browser, &html, &dir.join("shot.png"), 5200);
    let (w, h, px) = &img;
    let white = px.chunks(3).filter(|p| near(p, [255, 255, 255], 8)).count();
    let ink = w * h - white;
    assert!(
        ink > w * h / 50,
        "the page is blank: {ink} non-white pixels of {}",
        w * h
    );

    // The first plot: its frame is the first pair of long rows of the frame colour after
    // the tables (whose borders are lighter); its bound lines lie between them.
    let fig = &figures(&data)[0].2;
    let long = (fig.area.w * 0.8) as usize;
    let frame = rows_with(&img, FRAME_COLOR, long);
    assert!(frame.len() >= 2, "no plot frame in the screenshot");
    let top = frame[0];
    let bottom = *frame.iter().find(|&&y| y > top + 50).expect("frame bottom");
    let sy = fig.y_scale.expect("y scale");
    let expect = |mm: f64| {
        let f = (sy.px(mm) - fig.area.y) / fig.area.h;
        top as f64 + f * (bottom - top) as f64
    };
    for (role, mm) in [(Role::Lower, LOWER_MM), (Role::Upper, UPPER_MM)] {
        let rows: Vec<usize> = rows_with(&img, role.style().color, long)
            .into_iter()
            .filter(|&y| y > top && y < bottom)
            .collect();
        let want = expect(mm);
        assert!(
            rows.iter().any(|&y| (y as f64 - want).abs() <= 2.0),
            "{role:?} line not at row {want:.1} of the plot [{top}, {bottom}]: rows {rows:?}"
        );
    }
    // The measured line (dark) crosses the plot between the bounds.
    let measured = (top..bottom)
        .filter(|&y| {
            (0..*w)
                .filter(|&x| near(&px[(y * w + x) * 3..], Role::Measured.style().color, 50))
                .count()
                > 3
        })
        .count();
    assert!(
        measured > 20,
        "no measured line in the plot ({measured} rows)"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

fn bridgebounds(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_bridgebounds"))
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn a_file_without_bounds_gives_a_report_of_the_measured_channels_and_no_verdict() {
    let dir = tmp_dir("nobounds");
    let mcap = dir.join("campaign.mcap");
    let campaign = repo().join("recordings/cypress-bayou");
    let o = bridgebounds(&[
        "ingest",
        campaign.to_str().unwrap(),
        "-o",
        mcap.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = dir.join("r.html");
    let pngs = dir.join("png");
    let args = [
        "check",
        mcap.to_str().unwrap(),
        "--html",
        html.to_str().unwrap(),
        "--png",
        pngs.to_str().unwrap(),
    ];
    let o = bridgebounds(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("no /bounds/"), "{err}");
    let text = std::fs::read_to_string(&html).expect("the report is written");
    assert!(text.contains("No bounds"));
    assert!(text.contains("measured, no bounds"));
    assert_eq!(text.matches("<svg class=\"plot\"").count(), 2 * 14);
    assert_eq!(std::fs::read_dir(&pngs).unwrap().count(), 2 * 14);
    let png = std::fs::read(pngs.join("run1_G1-D.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));

    // An existing output is refused without --force, and left as it was.
    let before = std::fs::read(&html).unwrap();
    std::fs::write(&html, b"keep").unwrap();
    let o = bridgebounds(&args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("--force") || err.contains("exists"), "{err}");
    assert_eq!(std::fs::read(&html).unwrap(), b"keep");
    let mut forced = args.to_vec();
    forced.push("--force");
    let o = bridgebounds(&forced);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(
        std::fs::read(&html).unwrap(),
        before,
        "the same report again with --force"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
