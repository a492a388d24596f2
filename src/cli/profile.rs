//! The one road-profile reader of the commands (`road stats`, `simulate --profile`, `bounds
//! --profile`): the campaign's `[[road_profile]]` reader ([`bridgebounds::ingest::profile`])
//! with its keys (format, x column and unit, elevation unit, tracks) chosen by flags or a
//! sidecar TOML, or read off the header when it says them (`Distance_m,Profile_mm`; the
//! `distance_m,y=<offset>` columns `road synth` writes, in m). Then the road a crossing sees:
//! a tyre-enveloping moving average for texture-resolution profiles, a flat lead-in or
//! lead-out on request, the coverage check, and the time-step warning.
//!
//! It knows the command line and the two profile types; it must not know the solver.

use anyhow::{anyhow, bail, Context, Result};
use bridgebounds::campaign::units::LengthUnit;
use bridgebounds::campaign::{ProfileFormat, RoadProfileFile};
use bridgebounds::ingest::profile::{read_profile, unit_in_name, ProfileData};
use bridgebounds::model::road::{
    parse_flat, round_length, CrossingRoadOptions, RoadProfile, Track, TyreFilter, TYRE_BASE_M,
};
use clap::Args;
use std::path::{Path, PathBuf};

/// Steepest slope over one tyre base a road profile may show before its unit is suspect: a
/// 50 mm pothole edge over 250 mm is 20 %; millimetres read as metres give hundreds of %.
pub const MAX_PLAUSIBLE_SLOPE: f64 = 0.5;

/// How to read a profile file: the keys of a campaign's `[[road_profile]]`.
#[derive(Args, Clone, Debug, Default)]
pub struct ProfileFileArgs {
    /// Elevation unit of the profile (m, cm, mm, in, ft). Default: the unit the elevation
    /// columns' names carry (`Profile_mm`), or m for `y=<offset>` columns (`road synth`).
    #[arg(long = "profile-unit")]
    pub unit: Option<String>,
    /// Distance column (default: `x`, `distance_m`, `distance`, `station` or `chainage`, any
    /// case).
    #[arg(long = "profile-x-column")]
    pub x_column: Option<String>,
    /// Distance unit (default: the one the distance column's name carries, else m).
    #[arg(long = "profile-x-unit")]
    pub x_unit: Option<String>,
    /// A track `COLUMN=Y`: an elevation column and its lateral offset from the vehicle's
    /// centre line (m, +y to the left). Repeatable. Default: every `y=<offset>` column, or
    /// the one elevation column at offset 0.
    #[arg(long = "profile-track")]
    pub tracks: Vec<String>,
    /// Bridge x of the profile's first sample (m; default: the file's own distance, 0 for ERD).
    #[arg(long = "profile-x-start", allow_hyphen_values = true)]
    pub x_start: Option<String>,
    /// A sidecar TOML with the keys of a campaign's `[[road_profile]]` (format, unit, x_unit,
    /// x_column, delimiter, direction, x_start, and `[[track]]` tables with name, y, column or
    /// channel); the flags above override it.
    #[arg(long = "profile-spec")]
    pub spec: Option<PathBuf>,
}

/// How a crossing uses a measured profile (and, for `--approach`, any road).
#[derive(Args, Clone, Debug)]
pub struct RoadUseArgs {
    /// Approach length for this crossing (m before the first support where the vehicle's front
    /// axle starts; default: the bridge file's `approach_length`).
    #[arg(long, value_parser = super::args::non_negative)]
    pub approach: Option<f64>,
    /// `flat` or `flat:LEN`: a flat road (at the profile's first elevation) of LEN m before the
    /// profile's first sample; without LEN, as long as the crossing needs.
    #[arg(long = "lead-in")]
    pub lead_in: Option<String>,
    /// `flat` or `flat:LEN`: the same after the profile's last sample.
    #[arg(long = "lead-out")]
    pub lead_out: Option<String>,
    /// Tyre-enveloping moving average of a measured profile: `auto` (250 mm when the profile
    /// is sampled every 10 mm or finer), `off`, or a base length (`250mm`, `0.3`, in m
    /// unless marked mm).
    #[arg(long = "tyre-filter", default_value = "auto")]
    pub tyre_filter: String,
}

/// A profile read for a command, with what the command should say about it.
pub struct LoadedProfile {
    pub road: RoadProfile,
    /// One line on the file: tracks, extent, spacing and units.
    pub summary: String,
    /// What was inferred or changed (said in the output).
    pub notes: Vec<String>,
}

/// Reads `path` as the campaign reader does, with the keys from `a` (sidecar, flags, header).
pub fn read_road_profile(path: &Path, a: &ProfileFileArgs) -> Result<LoadedProfile> {
    let shown = path.display().to_string();
    let bytes = bridgebounds::input::read_file(path, bridgebounds::input::MAX_DATA_BYTES)
        .with_context(|| format!("cannot read {shown}"))?;
    let mut notes = Vec::new();
    let (mut table, origin) = spec_table(path, a)?;
    let own_x = !table.contains_key("x_start");
    if own_x {
        table.insert("x_start".into(), toml::Value::Float(0.0));
    }
    let format = table
        .get("format")
        .and_then(|v| v.as_str())
        .unwrap_or("csv")
        .to_string();
    if format == "csv" {
        let header = header_columns(&bytes, &table);
        complete_csv_keys(&shown, &header, &mut table, &mut notes)?;
    } else if !table.contains_key("track") {
        bail!("{shown}: no tracks chosen: an ERD profile needs `[[track]]` tables with name, y and channel in a --profile-spec file");
    }
    let spec: RoadProfileFile = toml::Value::Table(table)
        .try_into()
        .map_err(|e| anyhow!("{origin}: {e}"))?;
    check_spec(&spec, &origin)?;
    let pd = read_profile(&spec, &shown, path, &bytes)?;
    let unit = pd
        .track_metadata
        .first()
        .and_then(|m| m.get("original_unit"))
        .cloned()
        .unwrap_or_else(|| "m".into());
    let road = to_model_road(pd, own_x, &shown, &mut notes)?;
    check_plausible(&road, &shown, &unit)?;
    let summary = format!(
        "{shown}: {} track(s), x = {} to {} m, {} samples every {} mm, elevations in {unit}",
        road.tracks.len(),
        round_length(road.x0),
        round_length(road.x_end()),
        road.n_samples(),
        round_length(road.dx * 1000.0),
    );
    Ok(LoadedProfile {
        road,
        summary,
        notes,
    })
}

/// The `[[road_profile]]` keys as a TOML table: the sidecar's, overridden by the flags, with
/// `path` and `format` filled in. Also returns what to name in errors about them.
fn spec_table(path: &Path, a: &ProfileFileArgs) -> Result<(toml::Table, String)> {
    let (mut t, origin) = match &a.spec {
        Some(sc) => {
            let body = bridgebounds::input::read_text(sc)
                .with_context(|| format!("cannot read {}", sc.display()))?;
            let t: toml::Table = body.parse().map_err(|e| anyhow!("{}: {e}", sc.display()))?;
            (t, sc.display().to_string())
        }
        None => (toml::Table::new(), "the --profile-* options".to_string()),
    };
    let s = text;
    t.insert("path".into(), s(&path.display().to_string()));
    if !t.contains_key("format") {
        let erd = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("erd"));
        t.insert("format".into(), s(if erd { "erd" } else { "csv" }));
    }
    for (key, flag) in [
        ("unit", &a.unit),
        ("x_column", &a.x_column),
        ("x_unit", &a.x_unit),
        ("x_start", &a.x_start),
    ] {
        if let Some(v) = flag {
            t.insert(key.into(), s(v));
        }
    }
    if let Some(v) = a
        .x_start
        .as_deref()
        .and_then(|v| v.trim().parse::<f64>().ok())
    {
        t.insert("x_start".into(), toml::Value::Float(v));
    }
    if !a.tracks.is_empty() {
        let tracks = a
            .tracks
            .iter()
            .map(|spec| track_flag(spec).map(toml::Value::Table))
            .collect::<Result<Vec<_>>>()?;
        t.insert("track".into(), toml::Value::Array(tracks));
    }
    Ok((t, origin))
}

/// A TOML string value.
fn text(v: &str) -> toml::Value {
    toml::Value::String(v.to_string())
}

/// `--profile-track COLUMN=Y` as a `[[track]]` table (the last `=` splits, so `y=0.9=0.9`
/// names the column `y=0.9`).
fn track_flag(spec: &str) -> Result<toml::Table> {
    let (col, y) = spec
        .rsplit_once('=')
        .filter(|(c, y)| !c.trim().is_empty() && !y.trim().is_empty())
        .ok_or_else(|| {
            anyhow!("--profile-track `{spec}`: expected COLUMN=Y (Y the lateral offset in m)")
        })?;
    let y: f64 = y
        .trim()
        .parse()
        .ok()
        .filter(|v: &f64| v.is_finite())
        .ok_or_else(|| anyhow!("--profile-track `{spec}`: `{y}` is not a lateral offset in m"))?;
    let mut t = toml::Table::new();
    t.insert("name".into(), toml::Value::String(col.trim().into()));
    t.insert("column".into(), toml::Value::String(col.trim().into()));
    t.insert("y".into(), toml::Value::Float(y));
    Ok(t)
}

/// The header row's column names (first line, the table's delimiter or `,`).
fn header_columns(bytes: &[u8], t: &toml::Table) -> Vec<String> {
    let d = t
        .get("delimiter")
        .and_then(|v| v.as_str())
        .and_then(|s| s.chars().next())
        .unwrap_or(',');
    let end = bytes
        .iter()
        .position(|&b| b == b'\n')
        .unwrap_or(bytes.len());
    let line = String::from_utf8_lossy(&bytes[..end]);
    let line = line.trim_start_matches('\u{feff}').trim_end_matches('\r');
    line.split(d)
        .map(|c| c.trim().trim_matches('"').to_string())
        .collect()
}

/// The lateral offset a `y=<offset>` column name gives.
fn legacy_offset(name: &str) -> Option<f64> {
    name.strip_prefix("y=")?
        .trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
}

/// Fills in from the header what neither the sidecar nor the flags said: the distance column
/// and unit, the tracks and the elevation unit. Refuses to guess an elevation unit.
fn complete_csv_keys(
    shown: &str,
    header: &[String],
    t: &mut toml::Table,
    notes: &mut Vec<String>,
) -> Result<()> {
    let x_col = distance_column(shown, header, t)?;
    if !t.contains_key("x_unit") {
        if let Some(u) = unit_in_name(&x_col) {
            t.insert("x_unit".into(), text(u.symbol()));
        }
    }
    if !t.contains_key("track") {
        let tracks = header_tracks(shown, header, &x_col, notes)?;
        t.insert("track".into(), toml::Value::Array(tracks));
    }
    if !t.contains_key("unit") {
        let unit = elevation_unit(shown, t, notes)?;
        t.insert("unit".into(), text(unit));
    }
    Ok(())
}

/// The distance column: the one given (which must be in the header), else the first of the
/// usual names, recorded in `t`.
fn distance_column(shown: &str, header: &[String], t: &mut toml::Table) -> Result<String> {
    let listed = header.join(", ");
    let given = t
        .get("x_column")
        .and_then(|v| v.as_str())
        .map(str::to_string);
    match given {
        Some(x) if !header.contains(&x) => {
            bail!("{shown}: line 1: no distance column \"{x}\"; found columns: {listed}")
        }
        Some(x) => Ok(x),
        None => {
            let found = ["x", "distance_m", "distance", "station", "chainage"]
                .iter()
                .find_map(|want| header.iter().find(|h| h.eq_ignore_ascii_case(want)))
                .ok_or_else(|| {
                    anyhow!("{shown}: line 1: no distance column among {listed}; name it with --profile-x-column")
                })?
                .clone();
            t.insert("x_column".into(), text(&found));
            Ok(found)
        }
    }
}

/// The tracks from the header's other columns: `y=<offset>` columns at their offsets, or a
/// single column on the centre line; several other columns need --profile-track.
fn header_tracks(
    shown: &str,
    header: &[String],
    x_col: &str,
    notes: &mut Vec<String>,
) -> Result<Vec<toml::Value>> {
    let track = |name: &str, y: f64| {
        let mut tr = toml::Table::new();
        tr.insert("name".into(), text(name));
        tr.insert("y".into(), toml::Value::Float(y));
        toml::Value::Table(tr)
    };
    let others: Vec<&String> = header.iter().filter(|h| **h != x_col).collect();
    let legacy = !others.is_empty() && others.iter().all(|h| legacy_offset(h).is_some());
    Ok(match others.as_slice() {
        _ if legacy => others
            .iter()
            .map(|h| track(h, legacy_offset(h).unwrap_or(0.0)))
            .collect(),
        [one] => {
            notes.push(format!(
                "track `{one}` taken at lateral offset 0 (the vehicle's centre line)"
            ));
            vec![track(one, 0.0)]
        }
        _ => bail!(
            "{shown}: line 1: {} elevation columns ({}) and no tracks chosen; give --profile-track COLUMN=Y for each wheel track",
            others.len(),
            others.iter().map(|h| h.as_str()).collect::<Vec<_>>().join(", ")
        ),
    })
}

/// The elevation unit from the tracks' column names (all naming the same unit), or m for
/// `y=<offset>` columns; refuses to guess otherwise.
fn elevation_unit(shown: &str, t: &toml::Table, notes: &mut Vec<String>) -> Result<&'static str> {
    let columns = track_columns(t);
    let hints: Vec<Option<LengthUnit>> = columns.iter().map(|c| unit_in_name(c)).collect();
    let all_legacy = columns.iter().all(|c| legacy_offset(c).is_some());
    if let Some(Some(u)) = hints
        .first()
        .filter(|_| hints.windows(2).all(|w| w[0] == w[1]))
    {
        notes.push(format!(
            "elevations in {} (from the column name `{}`)",
            u.symbol(),
            columns[0]
        ));
        Ok(u.symbol())
    } else if all_legacy {
        notes.push(
            "elevations read as m (`y=<offset>` columns, as `road synth` writes them); --profile-unit says otherwise".into(),
        );
        Ok("m")
    } else {
        bail!(
            "{shown}: the elevation unit of {} is not known: give --profile-unit (m, cm, mm, in, ft) or `unit` in a --profile-spec file",
            columns.join(", ")
        );
    }
}

/// The columns the tracks of a `[[road_profile]]` table read (`column`, else `name`).
fn track_columns(t: &toml::Table) -> Vec<String> {
    t.get("track")
        .and_then(|v| v.as_array())
        .map(|a| {
            a.iter()
                .filter_map(|tr| {
                    let tr = tr.as_table()?;
                    tr.get("column")
                        .or_else(|| tr.get("name"))
                        .and_then(|v| v.as_str())
                        .map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default()
}

/// What the campaign's manifest validation checks of a `[[road_profile]]` and the reader
/// relies on.
fn check_spec(spec: &RoadProfileFile, origin: &str) -> Result<()> {
    if spec.tracks.is_empty() {
        bail!("{origin}: no track: give --profile-track COLUMN=Y or `[[track]]` tables");
    }
    for t in &spec.tracks {
        match spec.format {
            ProfileFormat::Erd if t.channel.is_none() => bail!(
                "{origin}: track \"{}\": an ERD track needs its 1-based `channel`",
                t.name
            ),
            ProfileFormat::Erd if t.channel == Some(0) => {
                bail!("{origin}: track \"{}\": channels count from 1", t.name)
            }
            ProfileFormat::Csv if t.channel.is_some() => bail!(
                "{origin}: track \"{}\": CSV tracks are selected by `column`, not `channel`",
                t.name
            ),
            _ => {}
        }
    }
    if spec.format == ProfileFormat::Csv && spec.unit.is_none() {
        bail!("{origin}: a CSV profile needs its elevation unit (`unit`, e.g. \"mm\")");
    }
    Ok(())
}

/// The reader's tracks as one model road on a uniform grid: x along the file's own distance
/// unless an `x_start` was given, gaps filled by linear interpolation (said in a note).
fn to_model_road(
    pd: ProfileData,
    own_x: bool,
    shown: &str,
    notes: &mut Vec<String>,
) -> Result<RoadProfile> {
    let first = pd
        .tracks
        .first()
        .ok_or_else(|| anyhow!("{shown}: no track read"))?;
    let mut xs = first.x.clone();
    let mut reverse = false;
    if own_x {
        let x0 = pd.first_x_m.unwrap_or(0.0);
        xs = xs.iter().map(|d| x0 + pd.x_sign * d).collect();
        reverse = pd.x_sign < 0.0;
    }
    if reverse {
        xs.reverse();
    }
    let n = xs.len();
    let dx = (xs[n - 1] - xs[0]) / (n - 1) as f64;
    let uneven = xs
        .iter()
        .enumerate()
        .map(|(i, x)| (x - (xs[0] + i as f64 * dx)).abs())
        .fold(0.0, f64::max)
        > 0.01 * dx;
    if uneven {
        notes.push(format!(
            "x is not evenly spaced: resampled linearly to its mean spacing of {} mm",
            round_length(dx * 1000.0)
        ));
    }
    let mut tracks = Vec::new();
    for t in pd.tracks {
        let mut e = t.elevation;
        if reverse {
            e.reverse();
        }
        let filled = fill_gaps(&mut e).ok_or_else(|| {
            anyhow!(
                "{shown}: track \"{}\" has fewer than two elevations",
                t.name
            )
        })?;
        if filled > 0 {
            notes.push(format!(
                "track `{}`: {filled} missing elevation(s) filled by linear interpolation",
                t.name
            ));
        }
        let elevation = if uneven { resample(&xs, &e, dx) } else { e };
        tracks.push(Track {
            name: t.name,
            lateral_offset: t.y,
            elevation,
        });
    }
    RoadProfile::new(xs[0], dx, tracks).map_err(|e| anyhow!("{shown}: {e}"))
}

/// Replaces NaNs by linear interpolation between valid neighbours (held at the ends);
/// returns how many, or None with fewer than two valid values.
fn fill_gaps(e: &mut [f64]) -> Option<usize> {
    let valid: Vec<usize> = (0..e.len()).filter(|&i| e[i].is_finite()).collect();
    if valid.len() < 2 {
        return None;
    }
    let mut k = 0;
    for i in 0..e.len() {
        if e[i].is_finite() {
            continue;
        }
        while k + 1 < valid.len() && valid[k + 1] < i {
            k += 1;
        }
        let (a, b) = (valid[k], valid[(k + 1).min(valid.len() - 1)]);
        e[i] = if i < a || a == b || i > b {
            e[if i < a { a } else { b }]
        } else {
            e[a] + (e[b] - e[a]) * (i - a) as f64 / (b - a) as f64
        };
    }
    Some(e.len() - valid.len())
}

/// `e` sampled at `xs` (increasing), linearly interpolated onto xs[0] + i·dx.
fn resample(xs: &[f64], e: &[f64], dx: f64) -> Vec<f64> {
    (0..xs.len())
        .map(|i| {
            let x = xs[0] + i as f64 * dx;
            let k = xs.partition_point(|v| *v <= x).clamp(1, xs.len() - 1);
            let f = ((x - xs[k - 1]) / (xs[k] - xs[k - 1])).clamp(0.0, 1.0);
            e[k - 1] + f * (e[k] - e[k - 1])
        })
        .collect()
}

/// Refuses a profile whose slope over one tyre base is implausible for a road in `unit`
/// (millimetres read as metres), naming the track and where.
fn check_plausible(road: &RoadProfile, shown: &str, unit: &str) -> Result<()> {
    let k = ((TYRE_BASE_M / road.dx).round() as usize).max(1);
    let base = k as f64 * road.dx;
    for t in &road.tracks {
        let e = &t.elevation;
        let worst = (0..e.len().saturating_sub(k))
            .map(|i| (i, (e[i + k] - e[i]).abs() / base))
            .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
        if worst.1 > MAX_PLAUSIBLE_SLOPE {
            bail!(
                "{shown}: track `{}` rises {} {unit} over {} m near x = {} m (a {:.0} % slope): not a road profile in {unit}; give the unit the values are in with --profile-unit (e.g. mm)",
                t.name,
                round_length(
                    (e[worst.0 + k] - e[worst.0]).abs() / LengthUnit::parse(unit).map_or(1.0, |u| u.to_si())
                ),
                round_length(base),
                round_length(road.x_at(worst.0)),
                worst.1 * 100.0
            );
        }
    }
    Ok(())
}

/// The tyre filter of `--tyre-filter`.
fn tyre_filter(spec: &str) -> Result<TyreFilter> {
    TyreFilter::parse(spec).ok_or_else(|| {
        anyhow!("--tyre-filter `{spec}`: expected auto, off or a base length of at most 5 m (e.g. 250mm or 0.25)")
    })
}

/// `flat` or `flat:LEN` → Some(None) or Some(Some(LEN)).
fn flat_length(flag: &str, spec: &Option<String>) -> Result<Option<Option<f64>>> {
    let Some(s) = spec else { return Ok(None) };
    parse_flat(s).map(Some).ok_or_else(|| {
        anyhow!(
            "{flag} `{}`: expected `flat` or `flat:LEN` (LEN in m)",
            s.trim()
        )
    })
}

/// What a crossing needs of its road: x from `need.0` to `need.1`, for an approach, a
/// bridge and a vehicle of the given lengths (m).
pub struct RoadNeed {
    pub from: f64,
    pub to: f64,
    pub approach: f64,
    pub bridge: f64,
    pub vehicle: f64,
}

/// The measured road as the crossing sees it: tyre-filtered (and resampled to a tenth of
/// the base), extended flat on request, and checked to cover what the crossing needs.
/// Pushes a note for everything it did.
pub fn crossing_road(
    loaded: LoadedProfile,
    shown: &str,
    u: &RoadUseArgs,
    need: &RoadNeed,
    notes: &mut Vec<String>,
) -> Result<RoadProfile> {
    let opts = CrossingRoadOptions {
        tyre_filter: tyre_filter(&u.tyre_filter)?,
        lead_in: flat_length("--lead-in", &u.lead_in)?,
        lead_out: flat_length("--lead-out", &u.lead_out)?,
    };
    let road = loaded
        .road
        .for_crossing(&opts, need.from, need.to, "--tyre-filter off", notes);
    check_coverage(&road, shown, need)?;
    Ok(road)
}

/// Refuses a road that does not cover the crossing, saying which option fixes it.
fn check_coverage(road: &RoadProfile, shown: &str, need: &RoadNeed) -> Result<()> {
    let (short_start, short_end) = road.falls_short(need.from, need.to);
    if !(short_start || short_end) {
        return Ok(());
    }
    let mut fixes = Vec::new();
    if short_start {
        fixes.push(format!(
            "--lead-in flat (or flat:LEN) for a flat road before x = {} m, or --approach LEN for an approach shorter than {} m",
            round_length(road.x0),
            round_length(need.approach)
        ));
    }
    if short_end {
        fixes.push(format!(
            "--lead-out flat for a flat road after x = {} m",
            round_length(road.x_end())
        ));
    }
    bail!(
        "{shown}: the profile covers x = {} to {} m but the crossing needs {} to {} m (vehicle {v} m + approach {} m before the bridge, bridge {} m, vehicle {v} m after it); give {}",
        round_length(road.x0),
        round_length(road.x_end()),
        round_length(need.from),
        round_length(need.to),
        round_length(need.approach),
        round_length(need.bridge),
        fixes.join("; "),
        v = round_length(need.vehicle),
    )
}

/// Warns when the vehicle moves farther per time step than the road's sample spacing: the
/// solver's contact points then skip profile detail.
pub fn warn_time_step(road: &RoadProfile, speed: f64, dt: f64) {
    if let Some(w) = bridgebounds::interval::time_step_skips_profile(road.dx, speed, dt) {
        eprintln!(
            "warning: {w}; use --dt {:.2e} or less, or a longer --tyre-filter",
            road.dx / speed
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_are_filled_between_neighbours_and_held_at_the_ends() {
        let mut e = vec![f64::NAN, 1.0, f64::NAN, f64::NAN, 4.0, f64::NAN];
        assert_eq!(fill_gaps(&mut e), Some(4));
        assert_eq!(e, vec![1.0, 1.0, 2.0, 3.0, 4.0, 4.0]);
        assert_eq!(fill_gaps(&mut [f64::NAN, 1.0]), None);
    }

    #[test]
    fn flags_parse() {
        let base = |s: &str, dx: f64| tyre_filter(s).map(|f| f.base_for(dx));
        assert_eq!(base("off", 0.001).unwrap(), None);
        assert_eq!(base("auto", 0.001).unwrap(), Some(0.25));
        assert_eq!(base("auto", 0.025).unwrap(), None);
        assert_eq!(base("300mm", 0.1).unwrap(), Some(0.3));
        assert_eq!(base("0.2", 0.1).unwrap(), Some(0.2));
        assert!(base("-1", 0.1).is_err());
        let l = |s: &str| flat_length("--lead-in", &Some(s.to_string()));
        assert_eq!(l("flat").unwrap(), Some(None));
        assert_eq!(l("flat:40").unwrap(), Some(Some(40.0)));
        assert!(l("ramp:4").is_err());
        let t = track_flag("y=0.9=0.9").unwrap();
        assert_eq!(t.get("column").and_then(|v| v.as_str()), Some("y=0.9"));
        assert!(track_flag("Profile_mm").is_err());
    }
}
