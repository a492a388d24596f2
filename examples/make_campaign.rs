//! Generates the bundled SYNTHETIC campaign `recordings/cypress-bayou/`, modelled on the
//! paper's field test (Cypress Bayou bridge, 2-axle dump truck in lane 1 at 17.88 m/s).
//!
//! ```text
//! cargo run --release --example make_campaign [-- OUT_DIR]
//! ```
//!
//! Reads `bridge.toml` and `truck.toml` from OUT_DIR (default `recordings/cypress-bayou`) and
//! writes `campaign.toml`, `profile/lane1.erd` and `raw/run{1,2}_{deflection.dat,strain.csv}`.
//! Everything is seeded (`SEED`): running it again gives byte-identical files.
//!
//! How the data are made:
//! 1. a two-track road profile (wheel paths at ±0.915 m of the lane centre) is synthesised
//!    from the "good" class power-law PSD (20e-6 m³/cycle at 1/(2π) cycle/m, w = 2; Huang /
//!    Deng & Cai) from x = −40 m to 80 m at 50 mm, written as an ERD file in mm as a laser
//!    profiler exports it, and read back at the written precision;
//! 2. each run is one crossing solved by the VBI solver at "true" parameter values: run 1
//!    inside every interval of the manifest (girder E −4 %, steer suspension +6 %, rear
//!    suspension −7 %, tyres +4 % of their midpoints); run 2 the same but with girder E 30 %
//!    below the interval's lower bound (0.7 × (1 − 0.147) × 2.77e10 Pa);
//! 3. the responses (deflection and bottom-fibre strain at midspan of the seven girders of
//!    span 3) are sampled at 100 Hz with 2 s of quiet before the truck starts on the approach,
//!    1 s of free vibration after it leaves the bridge and a faded tail, then given a zero
//!    offset per channel, a slow linear drift and Gaussian noise (0.01 mm, 1 µε);
//! 4. deflections are written as LVDT volts (2.5 mm/V) to a Campbell Scientific TOA5 file,
//!    strains in µε to a CSV file with times relative to the run start.
//!
//! Run 1 records its entry time (a light gate); run 2 does not, so `predict` aligns it by
//! cross-correlation.

use bridgebounds::campaign::Manifest;
use bridgebounds::dynamics::system::{BridgeSystem, ModalOptions, ResponseKind, ResponseLocation};
use bridgebounds::dynamics::vbi::{solve, Crossing, SolveOptions};
use bridgebounds::interval::params::ParametricModel;
use bridgebounds::model::bridge::BridgeSpec;
use bridgebounds::model::road::{synthesize, Band, RoadProfile, RoughnessPsd, Track};
use bridgebounds::model::vehicle::VehicleSpec;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const SEED: u64 = 20260503;
const FS: f64 = 100.0;
const SPEED: f64 = 17.88;
const LANE_Y: f64 = 3.35;
const HALF_TRACK: f64 = 0.915;
const PROFILE_X0: f64 = -40.0;
const PROFILE_LEN: f64 = 120.0;
const PROFILE_DX: f64 = 0.05;
const NOISE_DEFL_MM: f64 = 0.01;
const NOISE_STRAIN_UE: f64 = 1.0;
const LVDT_MM_PER_V: f64 = 2.5;

struct RunSpec {
    id: &'static str,
    start_local: &'static str, // local time, UTC−5
    start_epoch_s: i64,
    pre_s: f64,
    record_entry: bool,
    girder_e_factor: f64, // of the midpoint
    description: &'static str,
}

fn manifest_text(runs: &[RunSpec], entry: &[f64]) -> String {
    let mut s = String::new();
    s.push_str(
        r#"# SYNTHETIC campaign: generated, not measured. Regenerate (deterministic, seeded) with
#   cargo run --release --example make_campaign
# and run the whole pipeline with
#   bridgebounds run recordings/cypress-bayou
# Modelled on the paper's field test (Cypress Bayou bridge, LA 408, three simple spans of
# 16.764 m, span 3 instrumented, 2-axle dump truck of Table 5 in lane 1 at 17.88 m/s).
# run1: "true" parameters inside every interval -> the check must PASS.
# run2: girder E 30 % below the interval's lower bound -> the check must FAIL.
# To load a real campaign, copy this file, point [bridge]/[vehicle] at your models,
# list your sensors and runs with their raw files, and run `bridgebounds run DIR`.

[campaign]
name = "Cypress Bayou span 3 load test (SYNTHETIC)"
start = "2026-05-03T10:00:00-05:00"
utc_offset = "-05:00"
operator = "examples/make_campaign.rs"
synthetic = true
description = "SYNTHETIC data from the bridgebounds VBI solver (examples/make_campaign.rs, seed 20260503): good-class road profile, 100 Hz, LVDT noise 0.01 mm, strain noise 1 µε, zero offsets and drift. run1 from parameters inside the intervals (must pass); run2 from a girder E 30 % below the interval (must fail)."

[bridge]
name = "Cypress Bayou bridge (LA 408 East)"
location = "District 61, Baton Rouge, Louisiana, USA"
model = "bridge.toml"

[vehicle]
name = "2-axle dump truck (Table 5)"
model = "truck.toml"
axle_weights = ["80.1 kN", "177.5 kN"]   # static, from the model (30 % / 70 % split)

[[lane]]
name = "lane1"
y = "3.35 m"
width = "3.66 m"

"#,
    );
    for g in 1..=7 {
        let y = 0.91 + (g - 1) as f64 * 1.83;
        let _ = write!(
            s,
            r#"[[sensor]]
id = "G{g}-D"
kind = "deflection"
girder = {g}
span = 3
x = "8.382 m"
y = "{y:.2} m"
unit = "mm"
scale = {LVDT_MM_PER_V}       # LVDT, mm per volt
offset = 0.0
sample_rate_hz = 100
valid_range = [-50.0, 10.0]
noise = {NOISE_DEFL_MM}       # mm, LVDT specification
description = "LVDT under girder {g} at midspan of span 3"

"#
        );
    }
    for g in 1..=7 {
        let y = 0.91 + (g - 1) as f64 * 1.83;
        let _ = write!(
            s,
            r#"[[sensor]]
id = "G{g}-S"
kind = "strain"
girder = {g}
span = 3
x = "8.382 m"
y = "{y:.2} m"
unit = "ue"
sample_rate_hz = 100
valid_range = [-500.0, 1000.0]
fibre = "bottom"
description = "strain transducer on the bottom flange of girder {g}, midspan of span 3"

"#
        );
    }
    for (r, e) in runs.iter().zip(entry) {
        let _ = write!(
            s,
            r#"[[run]]
id = "{}"
lane = "lane1"
direction = "increasing-x"
speed = "17.88 m/s"
start = "{}-05:00"
{}description = "{}"
[[run.file]]
path = "raw/{}_deflection.dat"
format = "toa5"
ignore_columns = ["BattV"]
[run.file.columns]
"G1-D" = "Defl(1)"
"G2-D" = "Defl(2)"
"G3-D" = "Defl(3)"
"G4-D" = "Defl(4)"
"G5-D" = "Defl(5)"
"G6-D" = "Defl(6)"
"G7-D" = "Defl(7)"
[[run.file]]
path = "raw/{}_strain.csv"
format = "csv-wide"
time_format = "relative-s"
ignore_columns = ["temp_C"]

"#,
            r.id,
            r.start_local.replace(' ', "T"),
            if r.record_entry {
                format!("entry_time = \"{e:.3} s\"          # light gate at the first support\n")
            } else {
                String::new()
            },
            r.description,
            r.id,
            r.id
        );
    }
    s.push_str(
        r#"[[road_profile]]
path = "profile/lane1.erd"
format = "erd"
x_start = "-40 m"
filtered = "none"
description = "SYNTHETIC laser profile of lane 1 (good class), both wheel paths"
[[road_profile.track]]
name = "lane1-left"
channel = 1
y = "4.265 m"
[[road_profile.track]]
name = "lane1-right"
channel = 2
y = "2.435 m"

# Interval parameters of Table 5 (midpoints: the model values).
[[interval]]
name = "girder.E"
eta = 0.147
description = "1.96 x COV 0.075 (Tabsh and Nowak 1991)"

[[interval]]
name = "vehicle.front.suspension.k"
eta = 0.158
description = "steer suspension (Harwood et al. 2003)"

[[interval]]
name = "vehicle.rear.suspension.k"
eta = 0.236
description = "rear suspension (Harwood et al. 2003)"

[[interval]]
name = "vehicle.*.tyre.k"
eta = 0.137
description = "front and rear tyres, moved together (Fancher et al. 1986)"

[predict]
subintervals = "auto:2:2"
"#,
    );
    s
}

fn local_stamp(epoch_s: i64, t: f64) -> String {
    // local (UTC−5) time stamp with 2 decimals, as a CR6 logger writes it
    let cs = (t * 100.0).round() as i64;
    let secs = epoch_s + cs.div_euclid(100) - 5 * 3600;
    let frac = cs.rem_euclid(100);
    let dt = chrono::DateTime::from_timestamp(secs, 0).expect("valid time");
    format!("{}.{frac:02}", dt.format("%Y-%m-%d %H:%M:%S"))
}

#[allow(clippy::needless_range_loop)] // channels index several parallel arrays
fn main() {
    let out: PathBuf = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("recordings/cypress-bayou"));
    let read = |name: &str| {
        std::fs::read_to_string(out.join(name))
            .unwrap_or_else(|e| panic!("{}: {e}", out.join(name).display()))
    };
    let btext = read("bridge.toml");
    let vtext = read("truck.toml");
    let bspec: BridgeSpec = toml::from_str(&btext).expect("bridge.toml parses");
    let vspec: VehicleSpec = toml::from_str(&vtext).expect("truck.toml parses");
    std::fs::create_dir_all(out.join("profile")).unwrap();
    std::fs::create_dir_all(out.join("raw")).unwrap();

    // 1. Road profile, written as ERD (mm, 4 decimals) and read back at that precision.
    let psd = RoughnessPsd::from_name("good").unwrap();
    let road = synthesize(
        &psd,
        Band::default(),
        PROFILE_X0,
        PROFILE_LEN,
        PROFILE_DX,
        &[HALF_TRACK, -HALF_TRACK], // left (+y), right
        SEED,
    )
    .expect("synthesis");
    let n = road.n_samples();
    let mm: Vec<Vec<f64>> = road
        .tracks
        .iter()
        .map(|t| {
            t.elevation
                .iter()
                .map(|e| (e * 1e4 * 1e3).round() / 1e4)
                .collect()
        })
        .collect();
    let mut erd = String::new();
    erd.push_str("ERDFILEV2.00\n");
    let _ = writeln!(
        erd,
        "{:>6},{:>8},{:>7},{:>7},{:>7},{:>13.4},{:>7},",
        2, n, -1, 1, 5, PROFILE_DX, -1
    );
    erd.push_str("TITLE   Cypress Bayou LA 408 lane 1 wheel paths, SYNTHETIC (make_campaign)\n");
    erd.push_str("SHORTNAMLeft    Right   \n");
    erd.push_str("UNITSNAMmm      mm      \n");
    erd.push_str("XUNITS  m\n");
    erd.push_str("DATE    03/May/2026\n");
    erd.push_str("END\n");
    for i in 0..n {
        let _ = writeln!(erd, "{:>10.4}{:>10.4}", mm[0][i], mm[1][i]);
    }
    std::fs::write(out.join("profile/lane1.erd"), &erd).unwrap();
    let sim_road = RoadProfile::new(
        PROFILE_X0,
        PROFILE_DX,
        vec![
            Track {
                name: "left".into(),
                lateral_offset: HALF_TRACK,
                elevation: mm[0].iter().map(|v| v * 1e-3).collect(),
            },
            Track {
                name: "right".into(),
                lateral_offset: -HALF_TRACK,
                elevation: mm[1].iter().map(|v| v * 1e-3).collect(),
            },
        ],
    )
    .unwrap();

    // 2. Runs.
    let runs = [
        RunSpec {
            id: "run1",
            start_local: "2026-05-03 10:15:00",
            start_epoch_s: 1_777_821_300,
            pre_s: 2.0,
            record_entry: true,
            girder_e_factor: 0.96,
            description: "SYNTHETIC: true parameters inside the intervals (girder E -4 %, steer k +6 %, rear k -7 %, tyres +4 %); must pass",
        },
        RunSpec {
            id: "run2",
            start_local: "2026-05-03 10:30:00",
            start_epoch_s: 1_777_821_300 + 900,
            pre_s: 2.6,
            record_entry: false,
            girder_e_factor: 0.7 * (1.0 - 0.147),
            description: "SYNTHETIC: girder E 30 % below the interval's lower bound; must fail (entry time not recorded: aligned by cross-correlation)",
        },
    ];
    // The manifest's interval parameters, resolved as `predict` resolves them.
    let placeholder = manifest_text(&runs, &[0.0, 0.0]);
    let m = Manifest::from_toml_str(&placeholder, "campaign.toml").expect("manifest valid");
    let pfile = bridgebounds::predict::param_file(&m, &bspec, &vspec);
    let model = ParametricModel::new(
        &out.join("bridge.toml"),
        &out.join("truck.toml"),
        bspec.clone(),
        vspec.clone(),
        &pfile,
    )
    .expect("interval parameters resolve");
    let mut entries = Vec::new();
    for (ri, r) in runs.iter().enumerate() {
        let mid = model.midpoint();
        let factors = [r.girder_e_factor, 1.06, 0.93, 1.04];
        let values: Vec<f64> = mid.iter().zip(factors).map(|(m, f)| m * f).collect();
        let (bridge, vehicle) = model.build(&values).expect("true model");
        let sys = BridgeSystem::new(bridge, ModalOptions::default()).expect("bridge system");
        let mut responses = Vec::new();
        for kind in [ResponseKind::Deflection, ResponseKind::Strain] {
            for g in 1..=7 {
                let loc = ResponseLocation {
                    span: 3,
                    girder: g,
                    x_fraction: 0.5,
                };
                responses.push(sys.response(kind.clone(), loc).expect("response"));
            }
        }
        let mut crossing = Crossing::over(&sys, &vehicle, SPEED, LANE_Y, 1e-3);
        let t_exit = (crossing.x_end - crossing.x_start) / SPEED;
        crossing.x_end += SPEED * 1.0; // 1 s of free vibration after the last axle leaves
        let sol = solve(
            &sys,
            &vehicle,
            &sim_road,
            &crossing,
            &responses,
            &SolveOptions::default(),
        )
        .expect("crossing");
        let t_entry = -crossing.x_start / SPEED;
        entries.push(r.pre_s + t_entry);
        let t_sim_end = *sol.time.last().unwrap();
        let duration = r.pre_s + t_sim_end + 2.0;
        let ns = (duration * FS).round() as usize;
        let mut rng = ChaCha8Rng::seed_from_u64(SEED);
        rng.set_stream(ri as u64 + 100);
        let mut gauss = move || {
            // Box–Muller
            let u1: f64 = rng.random::<f64>().max(1e-300);
            let u2: f64 = rng.random::<f64>();
            (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
        };
        let value_at = |k: usize, t_sim: f64| -> f64 {
            let y = &sol.responses[k];
            if t_sim <= 0.0 {
                return 0.0;
            }
            let u = t_sim / 1e-3;
            let last = (y.len() - 1) as f64;
            if u >= last {
                // faded residual vibration after the simulated free vibration
                return y[y.len() - 1] * (-(t_sim - t_sim_end) / 0.15).exp();
            }
            let i = u.floor() as usize;
            y[i] + (u - i as f64) * (y[i + 1] - y[i])
        };
        let _ = t_exit;
        // Per-channel zero offsets and drifts (deterministic).
        let defl_offset_mm = [0.42, -0.18, 0.07, 0.31, -0.25, 0.12, -0.05];
        let strain_offset_ue = [8.0, -5.5, 3.2, 12.4, -2.1, 6.6, -9.3];
        let drift_mm = 0.004; // over the run
        let drift_ue = 0.8;
        // TOA5 deflections (volts).
        let mut toa = String::new();
        let _ = writeln!(
            toa,
            "\"TOA5\",\"CypressBayou\",\"CR6\",\"7319\",\"CR6.Std.12.01\",\"CPU:bridge_test.CR6\",\"28815\",\"Defl100Hz\""
        );
        toa.push_str("\"TIMESTAMP\",\"RECORD\"");
        for g in 1..=7 {
            let _ = write!(toa, ",\"Defl({g})\"");
        }
        toa.push_str(",\"BattV\"\n\"TS\",\"RN\"");
        for _ in 1..=7 {
            toa.push_str(",\"V\"");
        }
        toa.push_str(",\"Volts\"\n\"\",\"\"");
        for _ in 1..=7 {
            toa.push_str(",\"Smp\"");
        }
        toa.push_str(",\"Smp\"\n");
        let mut csv = String::from("time,G1-S,G2-S,G3-S,G4-S,G5-S,G6-S,G7-S,temp_C\n");
        for i in 0..ns {
            let t = i as f64 / FS;
            let t_sim = t - r.pre_s;
            let frac = t / duration;
            let _ = write!(
                toa,
                "\"{}\",{}",
                local_stamp(r.start_epoch_s, t),
                10_000 + ri * 5_000 + i
            );
            for g in 0..7 {
                let mm_v = value_at(g, t_sim) * 1e3
                    + defl_offset_mm[g]
                    + drift_mm * frac
                    + NOISE_DEFL_MM * gauss();
                let _ = write!(toa, ",{:.5}", mm_v / LVDT_MM_PER_V);
            }
            toa.push_str(",12.7\n");
            let _ = write!(csv, "{t:.2}");
            for g in 0..7 {
                let ue = value_at(7 + g, t_sim) * 1e6
                    + strain_offset_ue[g]
                    + drift_ue * frac
                    + NOISE_STRAIN_UE * gauss();
                let _ = write!(csv, ",{ue:.2}");
            }
            csv.push_str(",24.5\n");
        }
        std::fs::write(out.join(format!("raw/{}_deflection.dat", r.id)), toa).unwrap();
        std::fs::write(out.join(format!("raw/{}_strain.csv", r.id)), csv).unwrap();
        let peak_d = sol.responses[3].iter().fold(0.0f64, |a, v| a.min(*v));
        let peak_s = sol.responses[10].iter().fold(0.0f64, |a, v| a.max(*v));
        eprintln!(
            "{}: {} samples per channel; G4 peak deflection {:.3} mm, strain {:.1} µε; entry at {:.3} s",
            r.id,
            ns,
            peak_d * 1e3,
            peak_s * 1e6,
            r.pre_s + t_entry
        );
    }
    std::fs::write(out.join("campaign.toml"), manifest_text(&runs, &entries)).unwrap();
    eprintln!("wrote {}", out.display());
}
