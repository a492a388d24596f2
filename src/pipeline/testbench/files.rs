//! The files of a bench campaign: manifest, raw logger files (TOA5 deflections in LVDT
//! volts, CSV-wide strains in µε with relative times), written atomically.

use super::truth::{value_at, RunPlan, RunRecord, Setup};
use super::{rng, uniform, BenchError, RunTruth, MODEL_ERROR};
use crate::dynamics::system::ResponseKind;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::path::Path;

/// Sampling rate of every channel (Hz).
pub const FS: f64 = 100.0;
/// Noise (one standard deviation): LVDT deflection in mm, strain in µε.
pub const NOISE_DEFL_MM: f64 = 0.01;
pub const NOISE_STRAIN_UE: f64 = 1.0;
/// LVDT calibration (mm per volt).
pub const LVDT_MM_PER_V: f64 = 2.5;
/// Local clock of the campaign (UTC−5) and its first run's start.
pub const UTC_OFFSET: &str = "-05:00";
const CAMPAIGN_START: (i32, u32, u32, u32, u32) = (2026, 6, 10, 9, 0);

fn io(file: &Path, source: std::io::Error) -> BenchError {
    BenchError::Io {
        file: file.display().to_string(),
        source,
    }
}

/// Creates `dir`, `dir/raw` and `dir/profile`.
pub fn create_dirs(dir: &Path) -> Result<(), BenchError> {
    for d in [dir.to_path_buf(), dir.join("raw"), dir.join("profile")] {
        std::fs::create_dir_all(&d).map_err(|e| io(&d, e))?;
    }
    Ok(())
}

/// Writes `text` to `path` under the output rule of [`crate::output`] (a registered
/// temporary file beside it, fsynced and renamed into place), replacing an earlier bench file.
pub fn write_text(path: &Path, text: &str) -> Result<(), BenchError> {
    crate::output::write_file(path, text.as_bytes(), &[], true).map_err(BenchError::Output)
}

/// Local start of run `index` (0-based): 09:15 + 6 min per run.
fn run_start(index: usize) -> chrono::NaiveDateTime {
    let (y, mo, d, h, mi) = CAMPAIGN_START;
    let base = chrono::NaiveDate::from_ymd_opt(y, mo, d)
        .and_then(|d| d.and_hms_opt(h, mi, 0))
        .unwrap_or_default();
    base + chrono::Duration::seconds(900 + 360 * index as i64)
}

/// Start of run `index` as written in the manifest (RFC 3339 with the local offset).
pub fn run_start_rfc3339(index: usize) -> String {
    format!(
        "{}{UTC_OFFSET}",
        run_start(index).format("%Y-%m-%dT%H:%M:%S")
    )
}

fn gauss(r: &mut ChaCha8Rng) -> f64 {
    // Box–Muller
    let u1: f64 = r.random::<f64>().max(1e-300);
    let u2: f64 = r.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The raw files of one run: `raw/<id>_deflection.dat` (TOA5) and `raw/<id>_strain.csv`.
pub fn write_run_files(
    dir: &Path,
    setup: &Setup,
    plan: &RunPlan,
    record: &RunRecord,
    seed: u64,
    index: u64,
) -> Result<(), BenchError> {
    let mut r = rng(seed ^ setup.salt, 2000 + index);
    let ns = (plan.duration(setup) * FS).round() as usize;
    let mut offset = Vec::new();
    let mut drift = Vec::new();
    for s in &setup.sensors {
        let (o, d) = match s.kind {
            ResponseKind::Deflection => (0.5, 0.01),
            _ => (15.0, 1.5),
        };
        offset.push(uniform(&mut r, -o, o));
        drift.push(uniform(&mut r, -d, d));
    }
    let start = run_start(index as usize);
    let (defl, strain): (Vec<usize>, Vec<usize>) =
        (0..setup.sensors.len()).partition(|&k| setup.sensors[k].kind == ResponseKind::Deflection);
    let mut toa = toa5_header(setup, &defl);
    let mut csv = String::from("time");
    for &k in &strain {
        let _ = write!(csv, ",{}", setup.sensors[k].id);
    }
    csv.push_str(",temp_C\n");
    for i in 0..ns {
        let t = i as f64 / FS;
        let t_sim = t - plan.pre_trigger;
        let frac = t / plan.duration(setup);
        // local time stamp with 2 decimals, as a CR6 logger writes it
        let cs = (t * 100.0).round() as i64;
        let stamp = start + chrono::Duration::seconds(cs.div_euclid(100));
        let _ = write!(
            toa,
            "\"{}.{:02}\",{}",
            stamp.format("%Y-%m-%d %H:%M:%S"),
            cs.rem_euclid(100),
            20_000 + i
        );
        for &k in &defl {
            let mm = value_at(&record.histories[k], record.dt, t_sim) * 1e3
                + offset[k]
                + drift[k] * frac
                + NOISE_DEFL_MM * gauss(&mut r);
            let _ = write!(toa, ",{:.5}", mm / LVDT_MM_PER_V);
        }
        toa.push_str(",12.6\n");
        let _ = write!(csv, "{t:.2}");
        for &k in &strain {
            let ue = value_at(&record.histories[k], record.dt, t_sim) * 1e6
                + offset[k]
                + drift[k] * frac
                + NOISE_STRAIN_UE * gauss(&mut r);
            let _ = write!(csv, ",{ue:.2}");
        }
        csv.push_str(",22.0\n");
    }
    write_text(&dir.join(format!("raw/{}_deflection.dat", plan.id)), &toa)?;
    write_text(&dir.join(format!("raw/{}_strain.csv", plan.id)), &csv)
}

fn toa5_header(setup: &Setup, defl: &[usize]) -> String {
    let mut toa = String::from(
        "\"TOA5\",\"BenchBridge\",\"CR6\",\"9001\",\"CR6.Std.12.01\",\"CPU:bench.CR6\",\"1\",\"Defl100Hz\"\n\"TIMESTAMP\",\"RECORD\"",
    );
    for &k in defl {
        let _ = write!(toa, ",\"Defl({})\"", setup.sensors[k].girder);
    }
    toa.push_str(",\"BattV\"\n\"TS\",\"RN\"");
    for _ in defl {
        toa.push_str(",\"V\"");
    }
    toa.push_str(",\"Volts\"\n\"\",\"\"");
    for _ in defl {
        toa.push_str(",\"Smp\"");
    }
    toa.push_str(",\"Smp\"\n");
    toa
}

/// `campaign.toml` of the bench campaign.
pub fn manifest_text(setup: &Setup, runs: &[RunTruth], seed: u64) -> String {
    let case = &setup.case;
    let (lane, lane_y, lane_w) = case.bridge.lane();
    let weights: Vec<String> = axle_weights(setup)
        .iter()
        .map(|w| format!("\"{:.1} kN\"", w / 1e3))
        .collect();
    let mut s = format!(
        r#"# SYNTHETIC bench campaign: generated by bridgebounds::testbench (src/testbench), seed {seed}.
# The measurements were NOT made by the predict path: each run is a crossing solved by the
# dense physical-coordinate solver on a differently discretised truth bridge (x2 elements per
# girder, lumped mass) at "true" parameter values listed in truth.json, with noise, offsets,
# drift and speed/entry-time errors. truth.json gives each run's expected verdict.

[campaign]
name = "bench {bridge} / {truck} (SYNTHETIC)"
start = "2026-06-10T09:00:00{UTC_OFFSET}"
utc_offset = "{UTC_OFFSET}"
operator = "src/testbench"
synthetic = true
description = "SYNTHETIC bench campaign (seed {seed}): ISO 8608 class {class} road, 100 Hz, LVDT noise 0.01 mm, strain noise 1 µε, zero offsets, drift, recorded speed within ±3 %, entry time (when recorded) within ±10 ms."

[bridge]
name = "{bridge} (SYNTHETIC bench bridge)"
model = "bridge.toml"

[vehicle]
name = "{truck}"
model = "truck.toml"
axle_weights = [{weights}]

[[lane]]
name = "{lane}"
y = "{lane_y} m"
width = "{lane_w} m"

"#,
        bridge = case.bridge.name(),
        truck = case.truck.name(),
        class = case.road_class,
        weights = weights.join(", "),
    );
    for sd in &setup.sensors {
        write_sensor(&mut s, sd);
    }
    for (i, rt) in runs.iter().enumerate() {
        write_run(&mut s, setup, rt, i, lane);
    }
    write_profile_and_intervals(&mut s, setup);
    s
}

fn axle_weights(setup: &Setup) -> Vec<f64> {
    let n = setup
        .vehicle
        .contacts
        .iter()
        .map(|c| c.axle + 1)
        .max()
        .unwrap_or(0);
    let mut w = vec![0.0; n];
    for c in &setup.vehicle.contacts {
        w[c.axle] += c.static_load;
    }
    w
}

fn write_sensor(s: &mut String, sd: &super::truth::SensorDef) {
    let (kind, unit, extra) = match sd.kind {
        ResponseKind::Deflection => (
            "deflection",
            "mm",
            format!("scale = {LVDT_MM_PER_V}       # LVDT, mm per volt\noffset = 0.0\nvalid_range = [-50.0, 10.0]\nnoise = {NOISE_DEFL_MM}\n"),
        ),
        _ => (
            "strain",
            "ue",
            format!("valid_range = [-500.0, 1000.0]\nfibre = \"bottom\"\nnoise = {NOISE_STRAIN_UE}\n"),
        ),
    };
    let _ = write!(
        s,
        "[[sensor]]\nid = \"{id}\"\nkind = \"{kind}\"\ngirder = {g}\nspan = 1\nx = \"{x:.3} m\"\ny = \"{y:.3} m\"\nunit = \"{unit}\"\nsample_rate_hz = 100\n{extra}description = \"{kind} of girder {g} at midspan\"\n\n",
        id = sd.id,
        g = sd.girder,
        x = sd.x,
        y = sd.y,
    );
}

fn write_run(s: &mut String, setup: &Setup, rt: &RunTruth, index: usize, lane: &str) {
    let start = run_start(index).format("%Y-%m-%dT%H:%M:%S");
    let entry = match rt.recorded_entry_time_s {
        Some(e) => {
            format!("entry_time = \"{e:.3} s\"          # light gate at the first support\n")
        }
        None => String::new(),
    };
    let _ = write!(
        s,
        r#"[[run]]
id = "{id}"
lane = "{lane}"
direction = "increasing-x"
speed = "{v:.2} m/s"
start = "{start}{UTC_OFFSET}"
{entry}description = "SYNTHETIC bench run ({kind}, entry time {rec}); expected verdict: {verdict}"
[[run.file]]
path = "raw/{id}_deflection.dat"
format = "toa5"
ignore_columns = ["BattV"]
[run.file.columns]
{columns}[[run.file]]
path = "raw/{id}_strain.csv"
format = "csv-wide"
time_format = "relative-s"
ignore_columns = ["temp_C"]

"#,
        id = rt.id,
        v = rt.recorded_speed_mps,
        kind = rt.kind,
        rec = if rt.recorded_entry_time_s.is_some() {
            "recorded"
        } else {
            "not recorded"
        },
        verdict = rt.expected_verdict,
        columns = setup
            .sensors
            .iter()
            .filter(|sd| sd.kind == ResponseKind::Deflection)
            .map(|sd| format!("\"{}\" = \"Defl({})\"\n", sd.id, sd.girder))
            .collect::<String>(),
    );
}

fn write_profile_and_intervals(s: &mut String, setup: &Setup) {
    let y = setup.lane_y;
    let _ = write!(
        s,
        r#"[[road_profile]]
path = "profile/lane1.erd"
format = "erd"
x_start = "{x0} m"
filtered = "none"
description = "SYNTHETIC laser profile of lane 1 (ISO 8608 class {class}), both wheel paths"
[[road_profile.track]]
name = "lane1-left"
channel = 1
y = "{yl:.3} m"
[[road_profile.track]]
name = "lane1-right"
channel = 2
y = "{yr:.3} m"

# Interval parameters of Table 5 (midpoints: the model values).
"#,
        x0 = setup.road_x0,
        class = setup.case.road_class,
        yl = y + super::truth::HALF_TRACK,
        yr = y - super::truth::HALF_TRACK,
    );
    for iv in &setup.intervals {
        let _ = write!(
            s,
            "[[interval]]\nname = \"{}\"\neta = {}\ndescription = \"{}\"\n\n",
            iv.name, iv.eta, iv.description
        );
    }
    let _ = write!(
        s,
        "[check]\nmodel_error = \"{MODEL_ERROR}\"   # physical (truth) vs modal (predict) solver, measured: see README\n"
    );
}
