//! Manifest value types that carry a unit or a time zone: lengths, speeds, forces, instants
//! and offsets. Each one deserializes from the text an engineer writes (`"17.88 m/s"`,
//! `"27.5 ft"`, `"2026-05-03T10:15:00-05:00"`) and holds the SI value; a bad value is a
//! serde error, so the TOML parser reports it with its line and column.

use super::time::{parse_datetime_with_offset, to_unix_ns, UtcOffset};
use super::units::{split_quantity, DataUnit, ForceUnit, LengthUnit, SpeedUnit, TimeUnit};
use chrono::{DateTime, FixedOffset};
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::Deserialize;
use std::fmt;

/// A length in metres. Written as a number (metres) or `"<number> <unit>"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Length(pub f64);

/// A speed in m/s. Must be written with its unit: `"17.88 m/s"`, `"64.4 km/h"`, `"40 mph"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Speed(pub f64);

/// A force in newtons. Must be written with its unit: `"98.5 kN"`, `"22 kip"`, `"10000 kg"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Force(pub f64);

/// An instant with its UTC offset, written in ISO-8601 (a string or a TOML offset date-time).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Timestamp(pub DateTime<FixedOffset>);

impl Timestamp {
    /// The Unix epoch (a placeholder until a run's start is resolved).
    pub fn epoch() -> Self {
        Timestamp(DateTime::from_timestamp_nanos(0).fixed_offset())
    }

    /// The instant `ns` after the Unix epoch, written in `offset`.
    pub fn from_unix_ns(ns: u64, offset: UtcOffset) -> Self {
        let utc = DateTime::from_timestamp_nanos(ns.min(i64::MAX as u64) as i64);
        let tz = FixedOffset::east_opt(offset.0).unwrap_or(FixedOffset::east_opt(0).expect("UTC"));
        Timestamp(utc.with_timezone(&tz))
    }

    /// Nanoseconds since the Unix epoch.
    pub fn unix_ns(&self) -> u64 {
        to_unix_ns(&self.0).expect("validated at parse time")
    }

    /// The offset the instant was written in.
    pub fn offset(&self) -> UtcOffset {
        UtcOffset(self.0.offset().local_minus_utc())
    }

    /// RFC 3339 text in the original offset.
    pub fn to_rfc3339(&self) -> String {
        self.0.to_rfc3339()
    }
}

/// A fixed UTC offset field (`"-05:00"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Offset(pub UtcOffset);

/// A unit of raw sensor data (`"mm"`, `"µε"`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DataUnitField(pub DataUnit);

/// A length unit field (`"mm"`, `"ft"`, …).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LengthUnitField(pub LengthUnit);

/// A moment of a run: an absolute instant or a duration after the run's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RunTime {
    /// An absolute instant.
    At(Timestamp),
    /// Nanoseconds after the run's `start`.
    AfterStart(i64),
}

impl RunTime {
    /// Nanoseconds since the Unix epoch, given the run's start.
    pub fn unix_ns(&self, run_start_ns: u64) -> Option<u64> {
        match self {
            RunTime::At(t) => Some(t.unix_ns()),
            RunTime::AfterStart(ns) => u64::try_from(run_start_ns as i128 + *ns as i128).ok(),
        }
    }
}

/// Which lane a run used: a `[[lane]]` name or a lateral position of the lane centre.
#[derive(Debug, Clone, PartialEq)]
pub enum LaneRef {
    Name(String),
    Position(Length),
}

fn with_unit<E: de::Error, U>(
    v: &str,
    what: &str,
    example: &str,
    valid: &str,
    parse: fn(&str) -> Option<U>,
    unit_required: bool,
) -> Result<(f64, Option<U>), E> {
    let (value, unit) = split_quantity(v)
        .ok_or_else(|| E::custom(format!("expected {what} like {example}; found \"{v}\"")))?;
    if !value.is_finite() {
        return Err(E::custom(format!(
            "expected a finite {what}; found \"{v}\""
        )));
    }
    if unit.is_empty() {
        if unit_required {
            return Err(E::custom(format!(
                "expected {what} with its unit, like {example}; found \"{v}\" (valid units: {valid})"
            )));
        }
        return Ok((value, None));
    }
    match parse(unit) {
        Some(u) => Ok((value, Some(u))),
        None => Err(E::custom(format!(
            "unknown unit \"{unit}\" in \"{v}\"; valid units: {valid}"
        ))),
    }
}

struct LengthVisitor;
impl<'de> Visitor<'de> for LengthVisitor {
    type Value = Length;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a length: a number of metres or a string like \"8.382 m\" or \"27.5 ft\"")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Length, E> {
        if !v.is_finite() {
            return Err(E::custom(format!("expected a finite length; found {v}")));
        }
        Ok(Length(v))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Length, E> {
        Ok(Length(v as f64))
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Length, E> {
        Ok(Length(v as f64))
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Length, E> {
        let (x, u) = with_unit::<E, _>(
            v,
            "a length",
            "\"8.382 m\"",
            LengthUnit::VALID,
            LengthUnit::parse,
            false,
        )?;
        Ok(Length(x * u.map_or(1.0, LengthUnit::to_si)))
    }
}
impl<'de> Deserialize<'de> for Length {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(LengthVisitor)
    }
}

struct SpeedVisitor;
impl<'de> Visitor<'de> for SpeedVisitor {
    type Value = Speed;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a speed with its unit, like \"17.88 m/s\", \"64.4 km/h\" or \"40 mph\"")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Speed, E> {
        Err(E::custom(format!(
            "expected a speed with its unit, like \"17.88 m/s\"; found the bare number {v} (valid units: {})",
            SpeedUnit::VALID
        )))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Speed, E> {
        self.visit_f64(v as f64)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Speed, E> {
        let (x, u) = with_unit::<E, _>(
            v,
            "a speed",
            "\"17.88 m/s\"",
            SpeedUnit::VALID,
            SpeedUnit::parse,
            true,
        )?;
        let s = x * u.expect("unit required").to_si();
        if s <= 0.0 || s > 100.0 {
            return Err(E::custom(format!(
                "expected a positive speed of at most 100 m/s (360 km/h); found \"{v}\""
            )));
        }
        Ok(Speed(s))
    }
}
impl<'de> Deserialize<'de> for Speed {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(SpeedVisitor)
    }
}

struct ForceVisitor;
impl<'de> Visitor<'de> for ForceVisitor {
    type Value = Force;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a force with its unit, like \"98.5 kN\" or \"22 kip\"")
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Force, E> {
        Err(E::custom(format!(
            "expected a force with its unit, like \"98.5 kN\"; found the bare number {v} (valid units: {})",
            ForceUnit::VALID
        )))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Force, E> {
        self.visit_f64(v as f64)
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Force, E> {
        let (x, u) = with_unit::<E, _>(
            v,
            "a force",
            "\"98.5 kN\"",
            ForceUnit::VALID,
            ForceUnit::parse,
            true,
        )?;
        let f = x * u.expect("unit required").to_si();
        if f <= 0.0 {
            return Err(E::custom(format!(
                "expected a positive force; found \"{v}\""
            )));
        }
        Ok(Force(f))
    }
}
impl<'de> Deserialize<'de> for Force {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ForceVisitor)
    }
}

fn parse_timestamp<E: de::Error>(v: &str) -> Result<Timestamp, E> {
    let dt = parse_datetime_with_offset(v).ok_or_else(|| {
        if super::time::parse_datetime_fast(v.as_bytes()).is_some() {
            E::custom(format!(
                "expected an ISO-8601 date-time with a UTC offset, like \"2026-05-03T10:15:00-05:00\"; \
                 found \"{v}\", which has no offset"
            ))
        } else {
            E::custom(format!(
                "expected an ISO-8601 date-time with a UTC offset, like \"2026-05-03T10:15:00-05:00\"; found \"{v}\""
            ))
        }
    })?;
    if to_unix_ns(&dt).is_none() {
        return Err(E::custom(format!(
            "date-time \"{v}\" is before 1970 or out of range"
        )));
    }
    Ok(Timestamp(dt))
}

struct TimestampVisitor;
impl<'de> Visitor<'de> for TimestampVisitor {
    type Value = Timestamp;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("an ISO-8601 date-time with a UTC offset, like \"2026-05-03T10:15:00-05:00\"")
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<Timestamp, E> {
        parse_timestamp(v)
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<Timestamp, A::Error> {
        // A TOML date-time literal (`start = 2026-05-03T10:15:00-05:00`).
        let dt = toml::value::Datetime::deserialize(de::value::MapAccessDeserializer::new(map))?;
        parse_timestamp(&dt.to_string())
    }
}
impl<'de> Deserialize<'de> for Timestamp {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(TimestampVisitor)
    }
}

struct RunTimeVisitor;
impl<'de> Visitor<'de> for RunTimeVisitor {
    type Value = RunTime;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str(
            "an ISO-8601 date-time with offset, or a time after the run start like \"2.35 s\"",
        )
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<RunTime, E> {
        if let Some((x, unit)) = split_quantity(v) {
            if !unit.is_empty() && !unit.contains(':') {
                return match TimeUnit::parse(unit) {
                    Some(u) if x.is_finite() && (x * u.to_si()).abs() < 9.0e9 => {
                        Ok(RunTime::AfterStart((x * u.to_si() * 1e9).round() as i64))
                    }
                    _ => Err(E::custom(format!(
                        "expected a date-time with offset or a duration like \"2.35 s\"; found \"{v}\" (valid units: {})",
                        TimeUnit::VALID
                    ))),
                };
            }
        }
        parse_timestamp(v).map(RunTime::At)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<RunTime, E> {
        Err(E::custom(format!(
            "expected a date-time with offset or a duration with its unit like \"{v} s\"; found the bare number {v}"
        )))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<RunTime, E> {
        self.visit_f64(v as f64)
    }
    fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RunTime, A::Error> {
        TimestampVisitor.visit_map(map).map(RunTime::At)
    }
}
impl<'de> Deserialize<'de> for RunTime {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(RunTimeVisitor)
    }
}

struct LaneVisitor;
impl<'de> Visitor<'de> for LaneVisitor {
    type Value = LaneRef;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("a lane name from [[lane]] or a lateral position like \"1.83 m\"")
    }
    fn visit_str<E: de::Error>(self, v: &str) -> Result<LaneRef, E> {
        if split_quantity(v).is_some() {
            LengthVisitor.visit_str(v).map(LaneRef::Position)
        } else {
            Ok(LaneRef::Name(v.to_string()))
        }
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<LaneRef, E> {
        Ok(LaneRef::Position(Length(v)))
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<LaneRef, E> {
        Ok(LaneRef::Position(Length(v as f64)))
    }
}
impl<'de> Deserialize<'de> for LaneRef {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(LaneVisitor)
    }
}

macro_rules! string_field {
    ($ty:ident, $expecting:expr, |$v:ident| $parse:expr) => {
        impl<'de> Deserialize<'de> for $ty {
            fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                struct V;
                impl<'de> Visitor<'de> for V {
                    type Value = $ty;
                    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                        f.write_str($expecting)
                    }
                    fn visit_str<E: de::Error>(self, $v: &str) -> Result<$ty, E> {
                        $parse
                    }
                }
                d.deserialize_str(V)
            }
        }
    };
}

string_field!(
    Offset,
    "a UTC offset like \"-05:00\", \"+02:00\" or \"Z\"",
    |v| {
        UtcOffset::parse(v).map(Offset).ok_or_else(|| {
            E::custom(format!(
                "expected a fixed UTC offset like \"-05:00\", \"+02:00\" or \"Z\"; found \"{v}\" \
             (named time zones are not supported: write the offset in force during the test)"
            ))
        })
    }
);

string_field!(DataUnitField, "a unit of length or strain", |v| {
    DataUnit::parse(v).map(DataUnitField).ok_or_else(|| {
        E::custom(format!(
            "unknown unit \"{v}\"; valid units: {}",
            DataUnit::VALID
        ))
    })
});

string_field!(LengthUnitField, "a unit of length", |v| {
    LengthUnit::parse(v).map(LengthUnitField).ok_or_else(|| {
        E::custom(format!(
            "unknown length unit \"{v}\"; valid units: {}",
            LengthUnit::VALID
        ))
    })
});
