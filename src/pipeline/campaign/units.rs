//! Units accepted at the edge of the program and their conversion to SI.
//!
//! Raw data and manifest quantities may be written in the units engineers use on site
//! (mm, in, ft; µε; km/h, mph; kN, kip). Everything is converted to SI (m, strain, m/s, N)
//! here, once, and nothing downstream ever sees another unit. An unknown unit is an error
//! that lists the valid spellings.

use std::fmt;

/// Standard gravity, used only to turn a measured axle *mass* (kg, t) into a weight (N).
pub const STANDARD_GRAVITY: f64 = 9.806_65;

/// A unit of length.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum LengthUnit {
    Metre,
    Centimetre,
    Millimetre,
    Inch,
    Foot,
}

impl LengthUnit {
    /// Spellings accepted by [`LengthUnit::parse`].
    pub const VALID: &'static str = "m, cm, mm, in, ft";

    /// Parses a length unit (case-insensitive; `inch`, `inches`, `feet`, `foot` also accepted).
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s.trim().to_ascii_lowercase().as_str() {
            "m" | "metre" | "meter" | "metres" | "meters" => Self::Metre,
            "cm" => Self::Centimetre,
            "mm" => Self::Millimetre,
            "in" | "inch" | "inches" | "\"" => Self::Inch,
            "ft" | "foot" | "feet" | "'" => Self::Foot,
            _ => return None,
        })
    }

    /// Multiply a value in this unit by this factor to get metres.
    pub fn to_si(self) -> f64 {
        match self {
            Self::Metre => 1.0,
            Self::Centimetre => 0.01,
            Self::Millimetre => 0.001,
            Self::Inch => 0.0254,
            Self::Foot => 0.3048,
        }
    }

    /// The canonical short symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Metre => "m",
            Self::Centimetre => "cm",
            Self::Millimetre => "mm",
            Self::Inch => "in",
            Self::Foot => "ft",
        }
    }
}

/// A unit of strain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum StrainUnit {
    /// Dimensionless strain (m/m).
    Strain,
    /// Microstrain, 1e-6 m/m.
    Microstrain,
}

impl StrainUnit {
    /// Spellings accepted by [`StrainUnit::parse`].
    pub const VALID: &'static str = "strain (or m/m), µε (or ue, με, microstrain)";

    /// Parses a strain unit.
    pub fn parse(s: &str) -> Option<Self> {
        let t = s.trim();
        let lower = t.to_lowercase();
        Some(match lower.as_str() {
            "strain" | "m/m" | "mm/mm" | "in/in" | "ε" => Self::Strain,
            "µε" | "με" | "ue" | "uε" | "microstrain" | "µstrain" | "ustrain" | "micro-strain" => {
                Self::Microstrain
            }
            _ => return None,
        })
    }

    /// Multiply a value in this unit by this factor to get strain (m/m).
    pub fn to_si(self) -> f64 {
        match self {
            Self::Strain => 1.0,
            Self::Microstrain => 1e-6,
        }
    }

    /// The canonical symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Strain => "strain",
            Self::Microstrain => "µε",
        }
    }
}

/// The unit of a sensor's raw data: a length (deflection) or a strain.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DataUnit {
    Length(LengthUnit),
    Strain(StrainUnit),
}

impl DataUnit {
    /// Spellings accepted by [`DataUnit::parse`].
    pub const VALID: &'static str =
        "m, cm, mm, in, ft (deflection); strain, µε/ue/microstrain (strain)";

    /// Parses a length or strain unit.
    pub fn parse(s: &str) -> Option<Self> {
        LengthUnit::parse(s)
            .map(Self::Length)
            .or_else(|| StrainUnit::parse(s).map(Self::Strain))
    }

    /// Multiply a value in this unit by this factor to get SI (m or m/m).
    pub fn to_si(self) -> f64 {
        match self {
            Self::Length(u) => u.to_si(),
            Self::Strain(u) => u.to_si(),
        }
    }

    /// The canonical symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            Self::Length(u) => u.symbol(),
            Self::Strain(u) => u.symbol(),
        }
    }
}

impl fmt::Display for DataUnit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.symbol())
    }
}

/// A unit of speed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SpeedUnit {
    MetresPerSecond,
    KilometresPerHour,
    MilesPerHour,
    FeetPerSecond,
}

impl SpeedUnit {
    /// Spellings accepted by [`SpeedUnit::parse`].
    pub const VALID: &'static str = "m/s, km/h (or kph), mph, ft/s";

    /// Parses a speed unit.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s.trim().to_ascii_lowercase().as_str() {
            "m/s" | "mps" => Self::MetresPerSecond,
            "km/h" | "kph" | "kmh" | "km/hr" => Self::KilometresPerHour,
            "mph" | "mi/h" => Self::MilesPerHour,
            "ft/s" | "fps" => Self::FeetPerSecond,
            _ => return None,
        })
    }

    /// Multiply a value in this unit by this factor to get m/s.
    pub fn to_si(self) -> f64 {
        match self {
            Self::MetresPerSecond => 1.0,
            Self::KilometresPerHour => 1000.0 / 3600.0,
            Self::MilesPerHour => 1609.344 / 3600.0,
            Self::FeetPerSecond => 0.3048,
        }
    }
}

/// A unit of force (or of mass, converted to weight with [`STANDARD_GRAVITY`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ForceUnit {
    Newton,
    Kilonewton,
    PoundForce,
    Kip,
    Kilogram,
    Tonne,
}

impl ForceUnit {
    /// Spellings accepted by [`ForceUnit::parse`].
    pub const VALID: &'static str = "N, kN, lbf (or lb), kip, kg, t (masses use g = 9.80665 m/s²)";

    /// Parses a force unit.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s.trim().to_ascii_lowercase().as_str() {
            "n" => Self::Newton,
            "kn" => Self::Kilonewton,
            "lbf" | "lb" | "lbs" => Self::PoundForce,
            "kip" | "kips" => Self::Kip,
            "kg" => Self::Kilogram,
            "t" | "tonne" | "tonnes" => Self::Tonne,
            _ => return None,
        })
    }

    /// Multiply a value in this unit by this factor to get newtons.
    pub fn to_si(self) -> f64 {
        match self {
            Self::Newton => 1.0,
            Self::Kilonewton => 1000.0,
            Self::PoundForce => 4.448_221_615_260_5,
            Self::Kip => 4_448.221_615_260_5,
            Self::Kilogram => STANDARD_GRAVITY,
            Self::Tonne => 1000.0 * STANDARD_GRAVITY,
        }
    }
}

/// A unit of time, for durations written in the manifest (`"2.35 s"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum TimeUnit {
    Second,
    Millisecond,
}

impl TimeUnit {
    /// Spellings accepted by [`TimeUnit::parse`].
    pub const VALID: &'static str = "s, ms";

    /// Parses a time unit.
    pub fn parse(s: &str) -> Option<Self> {
        Some(match s.trim().to_ascii_lowercase().as_str() {
            "s" | "sec" | "seconds" => Self::Second,
            "ms" => Self::Millisecond,
            _ => return None,
        })
    }

    /// Multiply a value in this unit by this factor to get seconds.
    pub fn to_si(self) -> f64 {
        match self {
            Self::Second => 1.0,
            Self::Millisecond => 1e-3,
        }
    }
}

/// Splits `"17.88 m/s"` (or `"17.88m/s"`) into the number and the unit text.
///
/// Returns `None` when the text does not start with a number.
pub fn split_quantity(s: &str) -> Option<(f64, &str)> {
    let t = s.trim();
    let bytes = t.as_bytes();
    let mut end = 0;
    let mut seen_digit = false;
    while end < bytes.len() {
        let c = bytes[end];
        let ok = match c {
            b'0'..=b'9' => {
                seen_digit = true;
                true
            }
            b'+' | b'-' => end == 0 || matches!(bytes[end - 1], b'e' | b'E'),
            b'.' => true,
            b'e' | b'E' => {
                // An exponent only if a digit (or sign + digit) follows; otherwise it is the unit.
                seen_digit
                    && bytes
                        .get(end + 1)
                        .is_some_and(|n| n.is_ascii_digit() || matches!(n, b'+' | b'-'))
            }
            _ => false,
        };
        if !ok {
            break;
        }
        end += 1;
    }
    if !seen_digit {
        return None;
    }
    let value: f64 = t[..end].parse().ok()?;
    Some((value, t[end..].trim()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_quantities() {
        assert_eq!(split_quantity("17.88 m/s"), Some((17.88, "m/s")));
        assert_eq!(split_quantity("40mph"), Some((40.0, "mph")));
        assert_eq!(split_quantity("-1.5e-3 m"), Some((-1.5e-3, "m")));
        assert_eq!(split_quantity("2 ft"), Some((2.0, "ft")));
        assert_eq!(split_quantity("m/s"), None);
        assert_eq!(split_quantity("3"), Some((3.0, "")));
    }

    #[test]
    fn converts_to_si() {
        assert!((LengthUnit::parse("in").unwrap().to_si() - 0.0254).abs() < 1e-15);
        assert!((SpeedUnit::parse("km/h").unwrap().to_si() * 64.368 - 17.88).abs() < 1e-12);
        assert!((SpeedUnit::parse("mph").unwrap().to_si() - 0.44704).abs() < 1e-12);
        assert_eq!(
            DataUnit::parse("µε"),
            Some(DataUnit::Strain(StrainUnit::Microstrain))
        );
        assert_eq!(
            DataUnit::parse("ue"),
            Some(DataUnit::Strain(StrainUnit::Microstrain))
        );
        assert_eq!(
            DataUnit::parse("με"),
            Some(DataUnit::Strain(StrainUnit::Microstrain))
        );
        assert_eq!(
            DataUnit::parse("MM"),
            Some(DataUnit::Length(LengthUnit::Millimetre))
        );
        assert_eq!(DataUnit::parse("furlong"), None);
        assert!((ForceUnit::parse("kip").unwrap().to_si() - 4448.2216152605).abs() < 1e-9);
    }
}
