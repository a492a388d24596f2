//! Road-profile files: UMTRI ERD (text data) and CSV, read into tracks along the bridge x.
//!
//! ERD: line 1 `ERDFILEV2.00`; line 2 the storage description, of which field 1 is the
//! number of channels, field 2 the samples per channel and field 6 the sample interval in
//! `XUNITS` (the other fields are kept verbatim in the metadata); optional keyword lines
//! (8-character keys, per-channel values in 8-character columns: `UNITSNAM`, `SHORTNAM`…);
//! `END`; then the numbers, NCHAN per sample. Binary ERD (data in a `.bin` file) is refused.

use super::IngestError;
use crate::campaign::units::LengthUnit;
use crate::campaign::{flags, Direction, ProfileFormat, ProfileTrack, RoadProfileFile};
use std::collections::BTreeMap;
use std::path::Path;

/// Most channels an ERD file may declare.
pub const MAX_ERD_CHANNELS: usize = 256;
/// Accepted sample interval of a road profile (m): 1 µm to 10 m.
pub const MIN_PROFILE_DX_M: f64 = 1e-6;
pub const MAX_PROFILE_DX_M: f64 = 10.0;
/// Longest road profile accepted (m).
pub const MAX_PROFILE_LENGTH_M: f64 = 1e5;

/// Tracks read from one profile file, with facts for the metadata.
pub struct ProfileData {
    pub tracks: Vec<ProfileTrack>,
    /// Per track: channel metadata (source channel/column, original unit).
    pub track_metadata: Vec<BTreeMap<String, String>>,
    /// Facts about the file (header fields, sample interval, direction…).
    pub facts: BTreeMap<String, String>,
    /// CSV: the file's own distance of its first sample, in m (ERD files have none).
    pub first_x_m: Option<f64>,
    /// CSV: +1 when the file's distances increase, −1 when they decrease (ERD: +1).
    pub x_sign: f64,
}

/// The length unit a column name carries as its last word (`Profile_mm`, `x [m]`,
/// `elev (in)`), if any. Names of one word (`x`, `left`) carry none.
pub fn unit_in_name(name: &str) -> Option<LengthUnit> {
    let words: Vec<&str> = name
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect();
    match words.as_slice() {
        [_, .., last] => LengthUnit::parse(last),
        _ => None,
    }
}

/// Refuses a column whose name says one unit when another was declared (a `Profile_mm`
/// column read as metres).
fn check_name_unit(
    shown: &str,
    column: &str,
    what: &str,
    declared: LengthUnit,
) -> Result<(), IngestError> {
    match unit_in_name(column) {
        Some(u) if u != declared => Err(IngestError::format(
            shown,
            Some(1),
            format!(
                "column \"{column}\" is named in {} but its {what} unit is given as \"{}\"; give the unit the values are in",
                u.symbol(),
                declared.symbol()
            ),
        )),
        _ => Ok(()),
    }
}

/// Reads one `[[road_profile]]` file. `path` is the resolved file (to look for a `.bin`).
pub fn read_profile(
    spec: &RoadProfileFile,
    shown: &str,
    path: &Path,
    bytes: &[u8],
) -> Result<ProfileData, IngestError> {
    match spec.format {
        ProfileFormat::Erd => read_erd(spec, shown, path, bytes),
        ProfileFormat::Csv => read_csv(spec, shown, bytes),
    }
}

fn per_channel(value: &str, n: usize) -> Vec<String> {
    // Values in 8-character columns; fall back to whitespace splitting for short lines.
    let chars: Vec<char> = value.chars().collect();
    let mut cols: Vec<String> = chars
        .chunks(8)
        .map(|c| c.iter().collect::<String>().trim().to_string())
        .collect();
    if cols.len() < n {
        cols = value.split_whitespace().map(str::to_string).collect();
    }
    cols
}

fn elevation_factor(
    spec: &RoadProfileFile,
    shown: &str,
    from_file: Option<&str>,
    what: &str,
) -> Result<(f64, String), IngestError> {
    let file_unit = match from_file {
        Some(u) if !u.is_empty() => Some(LengthUnit::parse(u).ok_or_else(|| {
            IngestError::format(
                shown,
                None,
                format!("{what}: unknown unit \"{u}\" in the file; give `unit` in the manifest (valid units: {})", LengthUnit::VALID),
            )
        })),
        _ => None,
    };
    let unit = match (spec.unit.map(|u| u.0), file_unit) {
        (Some(m), Some(Ok(f))) if m != f => {
            return Err(IngestError::format(
                shown,
                None,
                format!("{what}: the manifest says unit \"{}\" but the file says \"{}\"", m.symbol(), f.symbol()),
            ))
        }
        (Some(m), _) => m,
        (None, Some(f)) => f?,
        (None, None) => {
            return Err(IngestError::format(
                shown,
                None,
                format!("{what}: no elevation unit in the file; give `unit` in the manifest (valid units: {})", LengthUnit::VALID),
            ))
        }
    };
    Ok((unit.to_si(), unit.symbol().to_string()))
}

fn build_track(
    spec: &RoadProfileFile,
    name: &str,
    y: f64,
    source: &str,
    dx_m: &[f64],
    values: Vec<(f64, u8)>,
) -> ProfileTrack {
    let dir = spec.direction.unwrap_or(Direction::IncreasingX);
    let sign = if dir == Direction::IncreasingX {
        1.0
    } else {
        -1.0
    };
    let mut t = ProfileTrack {
        name: name.to_string(),
        y,
        source: source.to_string(),
        ..Default::default()
    };
    for (i, (e, f)) in values.into_iter().enumerate() {
        t.x.push(spec.x_start.0 + sign * dx_m[i]);
        t.elevation.push(e);
        t.flags.push(f);
    }
    if dir == Direction::DecreasingX {
        t.x.reverse();
        t.elevation.reverse();
        t.flags.reverse();
    }
    t
}

fn classify(v: f64) -> (f64, u8) {
    if v.is_nan() {
        (f64::NAN, flags::NAN)
    } else if v.is_infinite() {
        (f64::NAN, flags::INF)
    } else {
        (v, 0)
    }
}

/// Line 2 of an ERD file: channel and sample counts and the sample interval (in XUNITS).
struct ErdStorage<'a> {
    desc: &'a str,
    nchan: usize,
    nsamp: usize,
    dx: f64,
}

type ErdLines<'a> = std::iter::Enumerate<std::str::Lines<'a>>;

fn read_erd(
    spec: &RoadProfileFile,
    shown: &str,
    path: &Path,
    bytes: &[u8],
) -> Result<ProfileData, IngestError> {
    let text = std::str::from_utf8(bytes).map_err(|e| {
        IngestError::format(
            shown,
            None,
            format!("expected a text ERD file; found non-UTF-8 bytes ({e})"),
        )
    })?;
    let mut lines = text.lines().enumerate();
    let st = read_erd_storage(shown, &mut lines)?;
    let (keys, end_line) = read_erd_keys(shown, &mut lines)?;
    // Each number takes at least two bytes: the capacity never exceeds what the file holds.
    let cap = st.nchan.saturating_mul(st.nsamp).min(bytes.len() / 2);
    let values = read_erd_values(shown, lines, cap)?;
    check_erd_values(shown, path, &st, &values, end_line)?;
    let dx_m = st.dx * erd_x_unit(spec, shown, &keys)?.to_si();
    if !(MIN_PROFILE_DX_M..=MAX_PROFILE_DX_M).contains(&dx_m)
        || dx_m * (st.nsamp as f64 - 1.0) > MAX_PROFILE_LENGTH_M
    {
        return Err(IngestError::format(
            shown,
            Some(2),
            format!(
                "storage description: a sample interval of {dx_m} m over {} samples; expected {MIN_PROFILE_DX_M} to {MAX_PROFILE_DX_M} m and at most {MAX_PROFILE_LENGTH_M} m of road",
                st.nsamp
            ),
        ));
    }
    let (tracks, track_metadata) = erd_tracks(spec, shown, &st, &keys, &values, dx_m)?;
    let mut facts = BTreeMap::new();
    facts.insert("format".into(), "erd".into());
    facts.insert("erd.storage".into(), st.desc.trim().to_string());
    for (k, v) in &keys {
        facts.insert(
            format!("erd.{}", k.to_ascii_lowercase()),
            v.trim().to_string(),
        );
    }
    facts.insert("channels".into(), st.nchan.to_string());
    facts.insert("samples".into(), st.nsamp.to_string());
    facts.insert("dx_m".into(), format!("{dx_m}"));
    Ok(ProfileData {
        tracks,
        track_metadata,
        facts,
        first_x_m: None,
        x_sign: 1.0,
    })
}

/// Lines 1 and 2: the identifier and the storage description, with its sizes held to
/// what is accepted before anything is allocated from them.
fn read_erd_storage<'a>(
    shown: &str,
    lines: &mut ErdLines<'a>,
) -> Result<ErdStorage<'a>, IngestError> {
    let (_, id) = lines.next().ok_or_else(|| {
        IngestError::format(shown, Some(1), "empty file; expected ERDFILEV2.00".into())
    })?;
    if !id
        .trim_start()
        .to_ascii_uppercase()
        .starts_with("ERDFILEV2")
    {
        return Err(IngestError::format(
            shown,
            Some(1),
            format!(
                "expected the ERD identifier ERDFILEV2.00; found \"{}\"",
                id.trim()
            ),
        ));
    }
    let (_, desc) = lines.next().ok_or_else(|| {
        IngestError::format(
            shown,
            Some(2),
            "truncated header: no storage-description line".into(),
        )
    })?;
    let fields: Vec<&str> = desc
        .split([',', ' ', '\t'])
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .collect();
    let num = |i: usize, what: &str| -> Result<f64, IngestError> {
        fields
            .get(i)
            .and_then(|s| s.parse::<f64>().ok())
            .ok_or_else(|| {
                IngestError::format(
                    shown,
                    Some(2),
                    format!(
                        "storage description: expected {what} in field {}; found \"{desc}\"",
                        i + 1
                    ),
                )
            })
    };
    let nchan = num(0, "the number of channels")?;
    let nsamp = num(1, "the number of samples")?;
    let dx = num(5, "the sample interval")?;
    check_erd_sizes(shown, desc, nchan, nsamp, dx)?;
    Ok(ErdStorage {
        desc,
        nchan: nchan as usize,
        nsamp: nsamp as usize,
        dx,
    })
}

fn check_erd_sizes(
    shown: &str,
    desc: &str,
    nchan: f64,
    nsamp: f64,
    dx: f64,
) -> Result<(), IngestError> {
    if nchan < 1.0
        || nchan.fract() != 0.0
        || nsamp < 1.0
        || nsamp.fract() != 0.0
        || !dx.is_finite()
        || dx <= 0.0
    {
        return Err(IngestError::format(
            shown,
            Some(2),
            format!("storage description: expected positive integer channel and sample counts and a positive interval; found \"{}\"", desc.trim()),
        ));
    }
    // Sizes come from the file: hold them to what the file can hold before allocating.
    if nchan > MAX_ERD_CHANNELS as f64 {
        return Err(IngestError::format(
            shown,
            Some(2),
            format!(
                "storage description: {nchan} channels; at most {MAX_ERD_CHANNELS} are accepted"
            ),
        ));
    }
    Ok(())
}

/// The keyword lines up to `END`: keys (8 characters, upper case) → values; and the line
/// of `END`.
fn read_erd_keys(
    shown: &str,
    lines: &mut ErdLines<'_>,
) -> Result<(BTreeMap<String, String>, usize), IngestError> {
    let mut keys: BTreeMap<String, String> = BTreeMap::new();
    for (i, l) in lines.by_ref() {
        if l.trim().eq_ignore_ascii_case("END")
            || l.trim_start().to_ascii_uppercase().starts_with("END ")
        {
            return Ok((keys, i + 1));
        }
        if l.trim().is_empty() {
            continue;
        }
        let (k, v) = if l.len() >= 8 && l.is_char_boundary(8) {
            l.split_at(8)
        } else {
            (l, "")
        };
        keys.insert(k.trim().to_ascii_uppercase(), v.trim_end().to_string());
    }
    Err(IngestError::format(
        shown,
        None,
        "no END line after the ERD header".into(),
    ))
}

/// The data: NCHAN numbers per sample, in any line wrapping.
fn read_erd_values(
    shown: &str,
    lines: ErdLines<'_>,
    capacity: usize,
) -> Result<Vec<f64>, IngestError> {
    let mut values: Vec<f64> = Vec::with_capacity(capacity);
    for (i, l) in lines {
        for tok in l.split([',', ' ', '\t']).filter(|s| !s.is_empty()) {
            let v: f64 = tok.trim().parse().map_err(|_| {
                IngestError::format(
                    shown,
                    Some(i as u64 + 1),
                    format!("expected a number in the data section; found \"{tok}\""),
                )
            })?;
            values.push(v);
        }
    }
    Ok(values)
}

/// Refuses binary ERD data and a count of numbers other than channels × samples.
fn check_erd_values(
    shown: &str,
    path: &Path,
    st: &ErdStorage<'_>,
    values: &[f64],
    end_line: usize,
) -> Result<(), IngestError> {
    if values.is_empty() {
        let bin = path.with_extension("bin");
        let also = path.with_file_name(format!(
            "{}.bin",
            path.file_name()
                .map(|n| n.to_string_lossy())
                .unwrap_or_default()
        ));
        if bin.exists() || also.exists() {
            return Err(IngestError::format(
                shown,
                Some(end_line as u64),
                "binary ERD data (.bin file) is not supported; export the profile as a text ERD or CSV".into(),
            ));
        }
    }
    let (nchan, nsamp) = (st.nchan, st.nsamp);
    if values.len() != nchan.saturating_mul(nsamp) {
        return Err(IngestError::format(
            shown,
            None,
            format!(
                "expected {} numbers after END ({nchan} channels × {nsamp} samples); found {} (truncated or mis-described file)",
                nchan as f64 * nsamp as f64,
                values.len()
            ),
        ));
    }
    Ok(())
}

/// The unit of the sample interval: the manifest's `x_unit`, else the file's `XUNITS`.
fn erd_x_unit(
    spec: &RoadProfileFile,
    shown: &str,
    keys: &BTreeMap<String, String>,
) -> Result<LengthUnit, IngestError> {
    if let Some(u) = spec.x_unit.map(|u| u.0) {
        return Ok(u);
    }
    match keys.get("XUNITS") {
        Some(u) => LengthUnit::parse(u.trim()).ok_or_else(|| {
            IngestError::format(
                shown,
                None,
                format!(
                    "unknown XUNITS \"{}\"; give x_unit in the manifest (valid units: {})",
                    u.trim(),
                    LengthUnit::VALID
                ),
            )
        }),
        None => Err(IngestError::format(
            shown,
            None,
            "no XUNITS in the ERD header; give x_unit in the manifest".into(),
        )),
    }
}

/// One track per manifest track, from its channel, with its channel metadata.
fn erd_tracks(
    spec: &RoadProfileFile,
    shown: &str,
    st: &ErdStorage<'_>,
    keys: &BTreeMap<String, String>,
    values: &[f64],
    dx_m: f64,
) -> Result<(Vec<ProfileTrack>, Vec<BTreeMap<String, String>>), IngestError> {
    let (nchan, nsamp) = (st.nchan, st.nsamp);
    let per = |k: &str| {
        keys.get(k)
            .map(|v| per_channel(v, nchan))
            .unwrap_or_default()
    };
    let (units, names) = (per("UNITSNAM"), per("SHORTNAM"));
    let offsets: Vec<f64> = (0..nsamp).map(|i| i as f64 * dx_m).collect();
    let mut tracks = Vec::new();
    let mut track_metadata = Vec::new();
    for t in &spec.tracks {
        let c = t.channel.expect("validated: ERD tracks have a channel");
        if c > nchan {
            return Err(IngestError::format(
                shown,
                Some(2),
                format!(
                    "track \"{}\": channel {c} requested but the file has {nchan} channel(s)",
                    t.name
                ),
            ));
        }
        let (factor, unit_sym) = elevation_factor(
            spec,
            shown,
            units.get(c - 1).map(String::as_str),
            &format!("track \"{}\"", t.name),
        )?;
        let vals: Vec<(f64, u8)> = (0..nsamp)
            .map(|i| {
                let (v, f) = classify(values[i * nchan + c - 1]);
                (v * factor, f)
            })
            .collect();
        tracks.push(build_track(
            spec, &t.name, t.y.0, &spec.path, &offsets, vals,
        ));
        let mut md = BTreeMap::new();
        md.insert("erd_channel".into(), c.to_string());
        md.insert("original_unit".into(), unit_sym);
        if let Some(n) = names.get(c - 1) {
            md.insert("erd_shortname".into(), n.clone());
        }
        track_metadata.push(md);
    }
    Ok((tracks, track_metadata))
}

/// The header of a profile CSV: its cells, the distance field and the field of each track.
fn csv_header(
    spec: &RoadProfileFile,
    shown: &str,
    rec: &csv::ByteRecord,
) -> Result<(Vec<String>, usize, Vec<usize>), IngestError> {
    let header: Vec<String> = rec
        .iter()
        .map(|c| String::from_utf8_lossy(c).trim().to_string())
        .collect();
    let x_name = spec.x_column.as_deref().unwrap_or("x");
    let xf = header.iter().position(|h| h == x_name).ok_or_else(|| {
        IngestError::format(
            shown,
            Some(1),
            format!(
                "missing distance column \"{x_name}\"; found columns: {}",
                header.join(", ")
            ),
        )
    })?;
    let mut cols = Vec::new();
    for t in &spec.tracks {
        let name = t.column.as_deref().unwrap_or(&t.name);
        let j = header.iter().position(|h| h == name).ok_or_else(|| {
            IngestError::format(
                shown,
                Some(1),
                format!(
                    "missing column \"{name}\" for track \"{}\"; found columns: {}",
                    t.name,
                    header.join(", ")
                ),
            )
        })?;
        cols.push(j);
    }
    Ok((header, xf, cols))
}

/// The distances and, per track, the (scaled by `factor`) elevations and flags of a profile
/// CSV's rows; distances must be strictly monotonic.
fn csv_rows(
    rdr: &mut csv::Reader<&[u8]>,
    shown: &str,
    x_name: &str,
    (header, xf, cols): (&[String], usize, &[usize]),
    factor: f64,
) -> Result<(Vec<f64>, Vec<Vec<(f64, u8)>>), IngestError> {
    let err = |e: csv::Error| {
        IngestError::format(
            shown,
            e.position().map(|p| p.line()),
            format!("unreadable CSV: {e}"),
        )
    };
    let mut rec = csv::ByteRecord::new();
    let mut xs: Vec<f64> = Vec::new();
    let mut vals: Vec<Vec<(f64, u8)>> = vec![Vec::new(); cols.len()];
    let mut prev: Option<(f64, u64)> = None;
    let mut sign = 0.0f64;
    while rdr.read_byte_record(&mut rec).map_err(err)? {
        let line = rec.position().map(|p| p.line()).unwrap_or(0);
        if rec.len() != header.len() {
            return Err(IngestError::format(
                shown,
                Some(line),
                format!(
                    "expected {} fields as in the header; found {}",
                    header.len(),
                    rec.len()
                ),
            ));
        }
        let cell = String::from_utf8_lossy(&rec[xf]);
        let x: f64 = cell
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| {
                IngestError::format(
                    shown,
                    Some(line),
                    format!("column \"{x_name}\": expected a distance; found \"{cell}\""),
                )
            })?;
        if let Some((px, pl)) = prev {
            let s = (x - px).signum();
            if x == px || (sign != 0.0 && s != sign) {
                return Err(IngestError::format(
                    shown,
                    Some(line),
                    format!("distance is not monotonic: {x} after {px} (line {pl})"),
                ));
            }
            sign = s;
        }
        prev = Some((x, line));
        xs.push(x);
        for (k, &j) in cols.iter().enumerate() {
            let c = String::from_utf8_lossy(&rec[j]);
            let c = c.trim();
            let (v, f) = if c.is_empty() {
                (f64::NAN, flags::NAN)
            } else {
                classify(c.parse::<f64>().map_err(|_| {
                    IngestError::format(
                        shown,
                        Some(line),
                        format!(
                            "column \"{}\": expected an elevation; found \"{c}\"",
                            header[j]
                        ),
                    )
                })?)
            };
            vals[k].push((v * factor, f));
        }
    }
    Ok((xs, vals))
}

/// The distances from the first sample in metres; at least 2 samples, a road no longer
/// than [`MAX_PROFILE_LENGTH_M`] and steps of at least [`MIN_PROFILE_DX_M`].
fn csv_offsets(xs: &[f64], xfac: f64, shown: &str, x_name: &str) -> Result<Vec<f64>, IngestError> {
    if xs.len() < 2 {
        return Err(IngestError::format(
            shown,
            None,
            format!("expected at least 2 profile samples; found {}", xs.len()),
        ));
    }
    let offsets: Vec<f64> = xs.iter().map(|x| (x - xs[0]).abs() * xfac).collect();
    let length = offsets.last().copied().unwrap_or(0.0);
    let min_step = offsets
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    if !(length <= MAX_PROFILE_LENGTH_M) || !(min_step >= MIN_PROFILE_DX_M) {
        return Err(IngestError::format(
            shown,
            None,
            format!(
                "column \"{x_name}\": the profile covers {length} m with steps down to {min_step} m; expected at most {MAX_PROFILE_LENGTH_M} m of road and steps of at least {MIN_PROFILE_DX_M} m"
            ),
        ));
    }
    Ok(offsets)
}

fn read_csv(spec: &RoadProfileFile, shown: &str, bytes: &[u8]) -> Result<ProfileData, IngestError> {
    let d = spec.delimiter.unwrap_or(',');
    if !d.is_ascii() {
        return Err(IngestError::format(
            shown,
            None,
            format!("the delimiter must be an ASCII character; found '{d}'"),
        ));
    }
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .delimiter(d as u8)
        .from_reader(bytes);
    let mut rec = csv::ByteRecord::new();
    let first = rdr.read_byte_record(&mut rec).map_err(|e| {
        IngestError::format(
            shown,
            e.position().map(|p| p.line()),
            format!("unreadable CSV: {e}"),
        )
    })?;
    if !first {
        return Err(IngestError::format(shown, Some(1), "no header line".into()));
    }
    let (header, xf, cols) = csv_header(spec, shown, &rec)?;
    let x_name = spec.x_column.as_deref().unwrap_or("x");
    let (factor, unit_sym) = elevation_factor(spec, shown, None, "elevation")?;
    if let Some(u) = spec.unit {
        for &j in &cols {
            check_name_unit(shown, &header[j], "elevation", u.0)?;
        }
    }
    let x_unit = spec.x_unit.map_or(LengthUnit::Metre, |u| u.0);
    check_name_unit(shown, &header[xf], "distance", x_unit)?;
    let xfac = x_unit.to_si();
    let (xs, mut vals) = csv_rows(&mut rdr, shown, x_name, (&header, xf, &cols), factor)?;
    let offsets = csv_offsets(&xs, xfac, shown, x_name)?;
    let mut tracks = Vec::new();
    let mut track_metadata = Vec::new();
    for (k, t) in spec.tracks.iter().enumerate() {
        tracks.push(build_track(
            spec,
            &t.name,
            t.y.0,
            &spec.path,
            &offsets,
            std::mem::take(&mut vals[k]),
        ));
        let mut md = BTreeMap::new();
        md.insert("csv_column".into(), header[cols[k]].clone());
        md.insert("original_unit".into(), unit_sym.clone());
        track_metadata.push(md);
    }
    let mut facts = BTreeMap::new();
    facts.insert("format".into(), "csv".into());
    facts.insert("samples".into(), xs.len().to_string());
    Ok(ProfileData {
        tracks,
        track_metadata,
        facts,
        first_x_m: Some(xs[0] * xfac),
        x_sign: if xs[1] > xs[0] { 1.0 } else { -1.0 },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_in_column_names() {
        assert_eq!(unit_in_name("Profile_mm"), Some(LengthUnit::Millimetre));
        assert_eq!(unit_in_name("Distance_m"), Some(LengthUnit::Metre));
        assert_eq!(unit_in_name("station_ft"), Some(LengthUnit::Foot));
        assert_eq!(unit_in_name("elev (in)"), Some(LengthUnit::Inch));
        assert_eq!(unit_in_name("x [mm]"), Some(LengthUnit::Millimetre));
        for none in ["x", "left", "mm", "y=-0.9", "track_left", ""] {
            assert_eq!(unit_in_name(none), None, "{none}");
        }
    }
}
