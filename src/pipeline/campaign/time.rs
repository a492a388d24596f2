//! Time stamps: ISO-8601 parsing with explicit UTC offsets, and fast parsers for the
//! time columns of raw files.
//!
//! Inside the program every instant is `u64` nanoseconds since the Unix epoch (UTC), the
//! MCAP `log_time`. Time zones are fixed UTC offsets (`-05:00`, `+02:00`, `Z`): a load test
//! lasts hours, not across a daylight-saving change, and a fixed offset is unambiguous.
//! The hot-path parsers here do not allocate; chrono is used for the manifest and output.

use chrono::{DateTime, FixedOffset, SecondsFormat, TimeZone, Utc};

/// Nanoseconds per second.
pub const NS_PER_S: i64 = 1_000_000_000;

/// A fixed offset from UTC, in seconds east of Greenwich.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct UtcOffset(pub i32);

impl UtcOffset {
    /// Parses `Z`, `UTC`, `+02:00`, `-0500`, `-05`.
    pub fn parse(s: &str) -> Option<Self> {
        let t = s.trim();
        if t.eq_ignore_ascii_case("z") || t.eq_ignore_ascii_case("utc") {
            return Some(Self(0));
        }
        let (sign, rest) = match t.as_bytes().first()? {
            b'+' => (1, &t[1..]),
            b'-' => (-1, &t[1..]),
            _ => return None,
        };
        let digits: String = rest.chars().filter(|c| *c != ':').collect();
        if !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        let (h, m) = match digits.len() {
            2 => (digits.parse::<i32>().ok()?, 0),
            4 => (
                digits[..2].parse::<i32>().ok()?,
                digits[2..].parse::<i32>().ok()?,
            ),
            _ => return None,
        };
        if h > 18 || m > 59 || (rest.contains(':') && rest.len() != 5) {
            return None;
        }
        Some(Self(sign * (h * 3600 + m * 60)))
    }

    /// The offset as chrono's type.
    pub fn fixed(self) -> FixedOffset {
        FixedOffset::east_opt(self.0).expect("offset validated at parse time")
    }

    /// Formats as `+HH:MM`.
    pub fn to_iso(self) -> String {
        let sign = if self.0 < 0 { '-' } else { '+' };
        let a = self.0.abs();
        format!("{sign}{:02}:{:02}", a / 3600, (a % 3600) / 60)
    }
}

/// Parses an ISO-8601 / RFC 3339 date-time that carries an offset
/// (`2026-05-03T10:15:00-05:00`, `2026-05-03 10:15:00.25Z`).
pub fn parse_datetime_with_offset(s: &str) -> Option<DateTime<FixedOffset>> {
    let t = s.trim();
    DateTime::parse_from_rfc3339(t)
        .ok()
        .or_else(|| DateTime::parse_from_str(t, "%Y-%m-%dT%H:%M:%S%.f%:z").ok())
        .or_else(|| DateTime::parse_from_str(t, "%Y-%m-%d %H:%M:%S%.f%:z").ok())
        .or_else(|| DateTime::parse_from_str(t, "%Y-%m-%dT%H:%M%:z").ok())
}

/// Nanoseconds since the Unix epoch of a chrono date-time, if it is at or after 1970.
pub fn to_unix_ns(dt: &DateTime<FixedOffset>) -> Option<u64> {
    let ns = dt.timestamp_nanos_opt()?;
    u64::try_from(ns).ok()
}

/// Formats nanoseconds since the Unix epoch as RFC 3339 in the given offset.
pub fn format_ns(ns: u64, offset: UtcOffset) -> String {
    let secs = (ns / 1_000_000_000) as i64;
    let nanos = (ns % 1_000_000_000) as u32;
    match Utc.timestamp_opt(secs, nanos).single() {
        Some(utc) => utc
            .with_timezone(&offset.fixed())
            .to_rfc3339_opts(SecondsFormat::AutoSi, true),
        None => format!("{ns} ns"),
    }
}

/// Formats nanoseconds since the Unix epoch as RFC 3339 in UTC (`…Z`).
pub fn format_ns_utc(ns: u64) -> String {
    format_ns(ns, UtcOffset(0))
}

/// Days since 1970-01-01 of a proleptic Gregorian date (H. Hinnant's `days_from_civil`).
pub fn days_from_civil(y: i64, m: u32, d: u32) -> i64 {
    let y = if m <= 2 { y - 1 } else { y };
    let era = if y >= 0 { y } else { y - 399 } / 400;
    let yoe = y - era * 400;
    let m = m as i64;
    let doy = (153 * (if m > 2 { m - 3 } else { m + 9 }) + 2) / 5 + d as i64 - 1;
    let doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    era * 146_097 + doe - 719_468
}

fn days_in_month(y: i64, m: u32) -> u32 {
    match m {
        1 | 3 | 5 | 7 | 8 | 10 | 12 => 31,
        4 | 6 | 9 | 11 => 30,
        _ => {
            if (y % 4 == 0 && y % 100 != 0) || y % 400 == 0 {
                29
            } else {
                28
            }
        }
    }
}

fn digits(b: &[u8]) -> Option<u32> {
    let mut v: u32 = 0;
    for &c in b {
        if !c.is_ascii_digit() {
            return None;
        }
        v = v * 10 + (c - b'0') as u32;
    }
    Some(v)
}

/// Result of parsing a date-time text from a raw file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParsedDateTime {
    /// Nanoseconds since 1970-01-01T00:00:00 of the *wall-clock* reading (no offset applied).
    pub naive_ns: i64,
    /// The offset written in the text, if any.
    pub offset: Option<UtcOffset>,
}

impl ParsedDateTime {
    /// Nanoseconds since the Unix epoch (UTC), using the text's offset or `default`.
    pub fn to_unix_ns(self, default: UtcOffset) -> i64 {
        let off = self.offset.unwrap_or(default);
        self.naive_ns - off.0 as i64 * NS_PER_S
    }
}

/// Parses `YYYY-MM-DD[ T]HH:MM:SS[.fffffffff][Z|±HH:MM]` without allocating.
///
/// This is the layout of Campbell Scientific TOA5 `TIMESTAMP`s and of most CSV exports.
/// Fractions finer than a nanosecond are rejected rather than rounded.
pub fn parse_datetime_fast(s: &[u8]) -> Option<ParsedDateTime> {
    let s = trim_ascii(s);
    if s.len() < 19 {
        return None;
    }
    if s[4] != b'-'
        || s[7] != b'-'
        || !(s[10] == b' ' || s[10] == b'T')
        || s[13] != b':'
        || s[16] != b':'
    {
        return None;
    }
    let y = digits(&s[0..4])? as i64;
    let mo = digits(&s[5..7])?;
    let d = digits(&s[8..10])?;
    let h = digits(&s[11..13])?;
    let mi = digits(&s[14..16])?;
    let sec = digits(&s[17..19])?;
    if !(1..=12).contains(&mo)
        || d == 0
        || d > days_in_month(y, mo)
        || h > 23
        || mi > 59
        || sec > 59
    {
        return None;
    }
    let mut rest = &s[19..];
    let mut frac_ns: i64 = 0;
    if let Some(b'.') = rest.first() {
        let mut n = 1;
        let mut scale = 100_000_000i64;
        while n < rest.len() && rest[n].is_ascii_digit() {
            if scale == 0 {
                return None;
            }
            frac_ns += (rest[n] - b'0') as i64 * scale;
            scale /= 10;
            n += 1;
        }
        if n == 1 {
            return None;
        }
        rest = &rest[n..];
    }
    let offset = if rest.is_empty() {
        None
    } else {
        Some(UtcOffset::parse(std::str::from_utf8(rest).ok()?)?)
    };
    let days = days_from_civil(y, mo, d);
    let secs = days * 86_400 + (h as i64) * 3600 + (mi as i64) * 60 + sec as i64;
    Some(ParsedDateTime {
        naive_ns: secs * NS_PER_S + frac_ns,
        offset,
    })
}

/// Parses a decimal number of seconds (`12.345`, `-0.5`, `7`) into exact integer
/// nanoseconds scaled by `10^-scale_pow` (0 for seconds, 3 for milliseconds, 9 for ns).
///
/// Falls back to floating point for exponent notation (`1.5e-3`), rounding to the nearest ns.
pub fn parse_decimal_time(s: &[u8], scale_pow: u32) -> Option<i64> {
    let s = trim_ascii(s);
    if s.is_empty() {
        return None;
    }
    let (neg, body) = match s[0] {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    let unit_ns: i64 = 10i64.pow(9 - scale_pow.min(9));
    let mut int: i64 = 0;
    let mut i = 0;
    while i < body.len() && body[i].is_ascii_digit() {
        int = int.checked_mul(10)?.checked_add((body[i] - b'0') as i64)?;
        i += 1;
    }
    let mut frac_ns: i64 = 0;
    let mut had_frac_digits = false;
    if i < body.len() && body[i] == b'.' {
        i += 1;
        let mut scale = unit_ns / 10;
        while i < body.len() && body[i].is_ascii_digit() {
            had_frac_digits = true;
            let dgt = (body[i] - b'0') as i64;
            if scale == 0 {
                if dgt != 0 {
                    // Sub-nanosecond digits: fall back to float rounding.
                    return float_time(s, unit_ns);
                }
            } else {
                frac_ns += dgt * scale;
                scale /= 10;
            }
            i += 1;
        }
    }
    if i != body.len() {
        return float_time(s, unit_ns);
    }
    if i == 0 || (!had_frac_digits && body.last() == Some(&b'.') && body.len() == 1) {
        return None;
    }
    let v = int.checked_mul(unit_ns)?.checked_add(frac_ns)?;
    Some(if neg { -v } else { v })
}

fn float_time(s: &[u8], unit_ns: i64) -> Option<i64> {
    let v: f64 = std::str::from_utf8(s).ok()?.parse().ok()?;
    if !v.is_finite() {
        return None;
    }
    let ns = (v * unit_ns as f64).round();
    if ns.abs() > 9.0e18 {
        return None;
    }
    Some(ns as i64)
}

/// Trims ASCII whitespace and one pair of surrounding double quotes.
pub fn trim_ascii(s: &[u8]) -> &[u8] {
    let mut a = 0;
    let mut b = s.len();
    while a < b && s[a].is_ascii_whitespace() {
        a += 1;
    }
    while b > a && s[b - 1].is_ascii_whitespace() {
        b -= 1;
    }
    if b - a >= 2 && s[a] == b'"' && s[b - 1] == b'"' {
        a += 1;
        b -= 1;
    }
    &s[a..b]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets() {
        assert_eq!(UtcOffset::parse("-05:00"), Some(UtcOffset(-18_000)));
        assert_eq!(UtcOffset::parse("+0230"), Some(UtcOffset(9_000)));
        assert_eq!(UtcOffset::parse("Z"), Some(UtcOffset(0)));
        assert_eq!(UtcOffset::parse("CET"), None);
        assert_eq!(UtcOffset(-18_000).to_iso(), "-05:00");
    }

    #[test]
    fn fast_datetime_matches_chrono() {
        let p = parse_datetime_fast(b"2026-05-03 10:15:00.005").unwrap();
        let off = UtcOffset(-5 * 3600);
        let chrono_ns =
            to_unix_ns(&parse_datetime_with_offset("2026-05-03T10:15:00.005-05:00").unwrap())
                .unwrap();
        assert_eq!(p.to_unix_ns(off) as u64, chrono_ns);
        let q = parse_datetime_fast(b"\"2024-02-29T23:59:59Z\"").unwrap();
        assert_eq!(q.offset, Some(UtcOffset(0)));
        assert_eq!(q.to_unix_ns(off), 1_709_251_199 * NS_PER_S);
        assert!(parse_datetime_fast(b"2023-02-29 00:00:00").is_none());
        assert!(parse_datetime_fast(b"2023-13-01 00:00:00").is_none());
    }

    #[test]
    fn decimal_seconds_are_exact() {
        assert_eq!(parse_decimal_time(b"1234.567", 0), Some(1_234_567_000_000));
        assert_eq!(parse_decimal_time(b"-0.5", 0), Some(-500_000_000));
        assert_eq!(parse_decimal_time(b"12", 3), Some(12_000_000));
        assert_eq!(parse_decimal_time(b"1.5e-3", 0), Some(1_500_000));
        assert_eq!(parse_decimal_time(b"0.0000000001", 0), Some(0));
        assert_eq!(parse_decimal_time(b"abc", 0), None);
        assert_eq!(parse_decimal_time(b"", 0), None);
    }

    #[test]
    fn formats_rfc3339() {
        assert_eq!(
            format_ns_utc(1_709_251_199 * 1_000_000_000),
            "2024-02-29T23:59:59Z"
        );
        assert_eq!(
            format_ns(1_500_000_000, UtcOffset(3600)),
            "1970-01-01T01:00:01.500+01:00"
        );
    }
}
