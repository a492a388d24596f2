//! JSON encoding of the per-sample messages, with allocation-free fast paths.
//!
//! Writing reuses one buffer; reading first tries the exact layout this module writes and
//! falls back to a general JSON parser, so files edited or re-written by other tools (key
//! order, whitespace) still decode.

use serde::{Deserialize, Serialize};
use std::io::Write;

/// A sensor sample as it appears in JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorSampleMsg {
    pub value: Option<f64>,
    pub flags: u8,
}

/// A road-profile sample as it appears in JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProfileSampleMsg {
    pub x: f64,
    pub elevation: Option<f64>,
    pub flags: u8,
}

/// Predicted bounds of one response at one instant (SI).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundsSample {
    pub midpoint: f64,
    pub lower: f64,
    pub upper: f64,
}

#[inline]
fn push_f64(buf: &mut Vec<u8>, v: f64) {
    if v.is_finite() {
        // serde_json writes the shortest representation that round-trips.
        serde_json::to_writer(&mut *buf, &v).expect("writing to a Vec cannot fail");
    } else {
        buf.extend_from_slice(b"null");
    }
}

#[inline]
fn push_u8(buf: &mut Vec<u8>, v: u8) {
    if v < 10 {
        buf.push(b'0' + v);
    } else {
        write!(buf, "{v}").expect("writing to a Vec cannot fail");
    }
}

/// Encodes `{"value":…,"flags":…}` into `buf` (cleared first). Non-finite values become null.
#[inline]
pub fn encode_sensor(buf: &mut Vec<u8>, value: f64, flags: u8) {
    buf.clear();
    buf.extend_from_slice(b"{\"value\":");
    push_f64(buf, value);
    buf.extend_from_slice(b",\"flags\":");
    push_u8(buf, flags);
    buf.push(b'}');
}

/// Encodes `{"x":…,"elevation":…,"flags":…}` into `buf`.
pub fn encode_profile(buf: &mut Vec<u8>, x: f64, elevation: f64, flags: u8) {
    buf.clear();
    buf.extend_from_slice(b"{\"x\":");
    push_f64(buf, x);
    buf.extend_from_slice(b",\"elevation\":");
    push_f64(buf, elevation);
    buf.extend_from_slice(b",\"flags\":");
    push_u8(buf, flags);
    buf.push(b'}');
}

/// Encodes `{"midpoint":…,"lower":…,"upper":…}` into `buf`.
pub fn encode_bounds(buf: &mut Vec<u8>, b: &BoundsSample) {
    buf.clear();
    buf.extend_from_slice(b"{\"midpoint\":");
    push_f64(buf, b.midpoint);
    buf.extend_from_slice(b",\"lower\":");
    push_f64(buf, b.lower);
    buf.extend_from_slice(b",\"upper\":");
    push_f64(buf, b.upper);
    buf.push(b'}');
}

#[inline]
fn parse_num_or_null(s: &[u8]) -> Option<f64> {
    if s == b"null" {
        return Some(f64::NAN);
    }
    // std's parser is correctly rounded, so what `push_f64` wrote comes back bit for bit.
    std::str::from_utf8(s).ok()?.parse::<f64>().ok()
}

/// Parses exactly `{"k0":v0,"k1":v1,…}` (the layout this module writes) into `out`;
/// numbers or null (NaN). Returns false on any other layout.
#[inline]
fn parse_flat(data: &[u8], keys: &[&str], out: &mut [f64]) -> bool {
    let mut rest = match data.strip_prefix(b"{").and_then(|d| d.strip_suffix(b"}")) {
        Some(r) => r,
        None => return false,
    };
    for (i, k) in keys.iter().enumerate() {
        if i > 0 {
            match rest.strip_prefix(b",") {
                Some(r) => rest = r,
                None => return false,
            }
        }
        let kb = k.as_bytes();
        if rest.len() < kb.len() + 3
            || rest[0] != b'"'
            || &rest[1..1 + kb.len()] != kb
            || &rest[1 + kb.len()..3 + kb.len()] != b"\":"
        {
            return false;
        }
        rest = &rest[kb.len() + 3..];
        let end = rest.iter().position(|&b| b == b',').unwrap_or(rest.len());
        match parse_num_or_null(&rest[..end]) {
            Some(v) => out[i] = v,
            None => return false,
        }
        rest = &rest[end..];
    }
    rest.is_empty()
}

/// Decodes a sensor sample: `(value, flags)`, with NaN for null.
#[inline]
pub fn decode_sensor(data: &[u8]) -> Result<(f64, u8), String> {
    let mut v = [0.0; 2];
    if parse_flat(data, &["value", "flags"], &mut v)
        && v[1] >= 0.0
        && v[1] <= 255.0
        && v[1].fract() == 0.0
    {
        return Ok((v[0], v[1] as u8));
    }
    let m: SensorSampleMsg =
        serde_json::from_slice(data).map_err(|e| format!("not a SensorSample: {e}"))?;
    Ok((m.value.unwrap_or(f64::NAN), m.flags))
}

/// Decodes a road-profile sample: `(x, elevation, flags)`.
pub fn decode_profile(data: &[u8]) -> Result<(f64, f64, u8), String> {
    let mut v = [0.0; 3];
    if parse_flat(data, &["x", "elevation", "flags"], &mut v)
        && v[0].is_finite()
        && v[2] >= 0.0
        && v[2] <= 255.0
        && v[2].fract() == 0.0
    {
        return Ok((v[0], v[1], v[2] as u8));
    }
    let m: ProfileSampleMsg =
        serde_json::from_slice(data).map_err(|e| format!("not a RoadProfileSample: {e}"))?;
    Ok((m.x, m.elevation.unwrap_or(f64::NAN), m.flags))
}

/// Decodes a bounds sample.
pub fn decode_bounds(data: &[u8]) -> Result<BoundsSample, String> {
    let mut v = [0.0; 3];
    if parse_flat(data, &["midpoint", "lower", "upper"], &mut v) && v.iter().all(|x| x.is_finite())
    {
        return Ok(BoundsSample {
            midpoint: v[0],
            lower: v[1],
            upper: v[2],
        });
    }
    serde_json::from_slice(data).map_err(|e| format!("not a BoundsSample: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sensor_roundtrip_is_exact() {
        let mut buf = Vec::new();
        for &(v, f) in &[
            (-1.234_567_890_123e-3, 0u8),
            (0.0, 9),
            (1e-300, 255),
            (f64::NAN, 2),
        ] {
            encode_sensor(&mut buf, v, f);
            let _: serde_json::Value = serde_json::from_slice(&buf).unwrap();
            let (v2, f2) = decode_sensor(&buf).unwrap();
            assert!(v2 == v || (v.is_nan() && v2.is_nan()), "{v} {v2}");
            assert_eq!(f, f2);
        }
        encode_sensor(&mut buf, f64::INFINITY, 4);
        assert_eq!(buf, b"{\"value\":null,\"flags\":4}");
        // Other key order / whitespace falls back to serde.
        assert_eq!(
            decode_sensor(b"{ \"flags\": 1, \"value\": 2.5 }").unwrap(),
            (2.5, 1)
        );
        assert!(decode_sensor(b"{\"value\":\"x\",\"flags\":0}").is_err());
    }

    #[test]
    fn profile_and_bounds_roundtrip() {
        let mut buf = Vec::new();
        encode_profile(&mut buf, -12.5, 0.00123, 0);
        assert_eq!(decode_profile(&buf).unwrap(), (-12.5, 0.00123, 0));
        let b = BoundsSample {
            midpoint: -1e-3,
            lower: -1.2e-3,
            upper: -0.8e-3,
        };
        encode_bounds(&mut buf, &b);
        assert_eq!(decode_bounds(&buf).unwrap(), b);
    }
}
