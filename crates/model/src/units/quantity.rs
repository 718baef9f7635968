//! The kinds of quantity a key expects, their bounds, and reading `"NUMBER UNIT"` text.

use super::table::{Dim, MAX_POWER, parse_unit};

/// A kind of quantity a configuration key expects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// m
    Length,
    /// N
    Force,
    /// kg
    Mass,
    /// kg/m
    MassPerLength,
    /// N/m
    Stiffness,
    /// N·s/m
    DampingCoefficient,
    /// m/s
    Speed,
    /// rad/s (a value in Hz is read as cycles per second, × 2π)
    AngularFrequency,
    /// s
    Time,
    /// N/s
    ForceRate,
    /// Hz = 1/s (a rate of events such as ticks or frames; not an angle per time)
    Rate,
}

impl Kind {
    fn dim(self) -> Dim {
        match self {
            Kind::Length => Dim::new(0, 1, 0, 0),
            Kind::Force => Dim::new(1, 1, -2, 0),
            Kind::Mass => Dim::new(1, 0, 0, 0),
            Kind::MassPerLength => Dim::new(1, -1, 0, 0),
            Kind::Stiffness => Dim::new(1, 0, -2, 0),
            Kind::DampingCoefficient => Dim::new(1, 0, -1, 0),
            Kind::Speed => Dim::new(0, 1, -1, 0),
            Kind::AngularFrequency => Dim::new(0, 0, -1, 1),
            Kind::Time => Dim::new(0, 0, 1, 0),
            Kind::ForceRate => Dim::new(1, 1, -3, 0),
            Kind::Rate => Dim::new(0, 0, -1, 0),
        }
    }

    /// Largest plausible magnitude, SI; see the table in docs/config.md.
    ///
    /// Generous (orders of magnitude above any collector or bench), but finite,
    /// so the products the model forms stay far from overflow.
    pub fn max_magnitude(self) -> f64 {
        match self {
            Kind::Length => 1e3,
            Kind::Force => 1e7,
            Kind::Mass => 1e5,
            Kind::MassPerLength => 1e4,
            Kind::Stiffness => 1e10,
            Kind::DampingCoefficient => 1e8,
            Kind::Speed => MAX_SPEED,
            Kind::AngularFrequency => 1e5,
            Kind::Time => 1e6,
            Kind::ForceRate => 1e10,
            Kind::Rate => 1e6,
        }
    }

    /// The SI unit values of this kind are stored in.
    pub fn si_unit(self) -> &'static str {
        match self {
            Kind::Length => "m",
            Kind::Force => "N",
            Kind::Mass => "kg",
            Kind::MassPerLength => "kg/m",
            Kind::Stiffness => "N/m",
            Kind::DampingCoefficient => "N*s/m",
            Kind::Speed => "m/s",
            Kind::AngularFrequency => "rad/s",
            Kind::Time => "s",
            Kind::ForceRate => "N/s",
            Kind::Rate => "Hz",
        }
    }

    /// Check an SI value of this kind: finite, within [`Kind::max_magnitude`], and of `sign`.
    pub fn check(self, si: f64, sign: Sign) -> Result<f64, UnitError> {
        if !si.is_finite() {
            return Err(UnitError::NotFinite);
        }
        if si.abs() > self.max_magnitude() {
            return Err(UnitError::OutOfRange {
                what: self.describe(),
                max: self.max_magnitude(),
                unit: self.si_unit(),
            });
        }
        match sign {
            Sign::Positive if si <= 0.0 => Err(UnitError::NotPositive),
            Sign::NonNegative if si < 0.0 => Err(UnitError::Negative),
            _ => Ok(si),
        }
    }

    /// What the kind is called in error messages, with example units.
    pub fn describe(self) -> &'static str {
        match self {
            Kind::Length => "a length (m, mm, in, ft)",
            Kind::Force => "a force (N, kN, lbf)",
            Kind::Mass => "a mass (kg, lbf*s^2/in)",
            Kind::MassPerLength => "a mass per length (kg/m, lbf*s^2/in^2)",
            Kind::Stiffness => "a spring rate (N/m, N/mm, lbf/in)",
            Kind::DampingCoefficient => "a damping coefficient (N*s/m, lbf*s/in)",
            Kind::Speed => "a speed (m/s, km/h, mph, ft/s)",
            Kind::AngularFrequency => "an angular frequency (rad/s, Hz)",
            Kind::Time => "a time (s, ms, us)",
            Kind::ForceRate => "a force rate (N/s, kN/s)",
            Kind::Rate => "a rate (Hz, kHz)",
        }
    }
}

/// Highest speed accepted anywhere (config, profiles, command line, bus), m/s.
///
/// 300 m/s (≈ 671 mph, 1080 km/h): above the fastest train run (603 km/h) and
/// below the speed of sound, where the model means nothing.
pub const MAX_SPEED: f64 = 300.0;

/// The sign a quantity must have.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sign {
    /// Greater than zero (durations, windows, steps, rates, spans).
    Positive,
    /// Zero or more (speeds, preloads, damping).
    NonNegative,
    /// Either sign (displacements).
    Any,
}

/// Why a quantity string could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UnitError {
    /// No number at the start.
    #[error("no number at the start (write e.g. \"200 lbf/in\")")]
    NoNumber,
    /// A number but no unit.
    #[error("missing unit (write e.g. \"{0} {1}\")")]
    MissingUnit(String, &'static str),
    /// A unit name we do not know.
    #[error("unknown unit `{0}`")]
    UnknownUnit(String),
    /// Malformed power such as `s^x`.
    #[error("bad power in `{0}`")]
    BadPower(String),
    /// The unit is of another dimension than the key expects.
    #[error("expected {expected}, but `{unit}` is not one")]
    WrongDimension {
        /// What the key wanted.
        expected: &'static str,
        /// The unit as written.
        unit: String,
    },
    /// NaN or infinite (also: overflows on conversion to SI).
    #[error("not a finite number")]
    NotFinite,
    /// Unit powers beyond ±[`MAX_POWER`] or an exponent sum that overflows.
    #[error("unit power out of range in `{0}` (powers are limited to ±12)")]
    PowerOutOfRange(String),
    /// Beyond the kind's plausible magnitude.
    #[error("out of the plausible range for {what}: magnitude at most {max:e} {unit}")]
    OutOfRange {
        /// The kind.
        what: &'static str,
        /// Largest magnitude, SI.
        max: f64,
        /// SI unit of `max`.
        unit: &'static str,
    },
    /// Zero or negative where a positive value is needed.
    #[error("must be greater than zero")]
    NotPositive,
    /// Negative where zero or more is needed.
    #[error("must not be negative")]
    Negative,
}

/// Read `"NUMBER UNIT"` as a quantity of `kind`, returning its SI value.
pub fn parse_quantity(text: &str, kind: Kind) -> Result<f64, UnitError> {
    let text = text.trim();
    let split = text
        .char_indices()
        .find(|&(_, c)| !(c.is_ascii_digit() || matches!(c, '.' | '-' | '+' | 'e' | 'E')))
        .map(|(i, _)| i)
        .unwrap_or(text.len());
    // `e` may start a unit name (none of ours does), so back off if the number fails.
    let (num, unit) = text.split_at(split);
    let value: f64 = num.trim().parse().map_err(|_| UnitError::NoNumber)?;
    if !value.is_finite() {
        return Err(UnitError::NotFinite);
    }
    let unit = unit.trim();
    if unit.is_empty() {
        return Err(UnitError::MissingUnit(
            num.trim().to_string(),
            example_unit(kind),
        ));
    }
    kind.check(value * unit_scale(unit, kind)?, Sign::Any)
}

/// The SI value of one `unit` of `kind` (`"mph"` → 0.44704), with no range check: a
/// column header's unit may be larger than any plausible value (`mi/s`).
pub fn unit_scale(unit: &str, kind: Kind) -> Result<f64, UnitError> {
    let unit_norm = match unit {
        "km/h" | "kmh" | "kph" => "kph",
        u => u,
    };
    let (scale, dim) = parse_unit(unit_norm)?;
    // The exponents of a real unit stay small; a large sum is a typo or an attack.
    if dim.0.iter().any(|p| p.abs() > MAX_POWER) {
        return Err(UnitError::PowerOutOfRange(unit.to_string()));
    }
    let scale = if dim == kind.dim() {
        scale
    } else if kind == Kind::AngularFrequency && dim == Kind::Rate.dim() {
        // Hz where rad/s is expected: cycles per second.
        scale * std::f64::consts::TAU
    } else {
        return Err(UnitError::WrongDimension {
            expected: kind.describe(),
            unit: unit.to_string(),
        });
    };
    Ok(scale)
}

/// [`parse_quantity`], then the sign check of [`Kind::check`].
pub fn parse_signed(text: &str, kind: Kind, sign: Sign) -> Result<f64, UnitError> {
    kind.check(parse_quantity(text, kind)?, sign)
}

fn example_unit(kind: Kind) -> &'static str {
    match kind {
        Kind::Length => "m",
        Kind::Force => "N",
        Kind::Mass => "kg",
        Kind::MassPerLength => "kg/m",
        Kind::Stiffness => "N/m",
        Kind::DampingCoefficient => "N*s/m",
        Kind::Speed => "km/h",
        Kind::AngularFrequency => "rad/s",
        Kind::Time => "s",
        Kind::ForceRate => "N/s",
        Kind::Rate => "Hz",
    }
}

#[cfg(test)]
mod tests {
    use crate::units::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-9 * b.abs().max(1.0)
    }

    #[test]
    fn report_units_convert() {
        assert!(close(
            parse_quantity("200 lbf/in", Kind::Stiffness).unwrap(),
            200.0 * LBF / INCH
        ));
        assert!(close(
            parse_quantity("200 lb/inch", Kind::Stiffness).unwrap(),
            200.0 * LBF / INCH
        ));
        let rho_a = parse_quantity("0.0053 lb-sec^2/inch^2", Kind::MassPerLength).unwrap();
        assert!(close(rho_a, 0.0053 * LBF / (INCH * INCH)));
        assert!(close(
            parse_quantity("0.259 lbf*s^2/in", Kind::Mass).unwrap(),
            0.259 * LBF / INCH
        ));
        assert!(close(
            parse_quantity("300 mph", Kind::Speed).unwrap(),
            134.112
        ));
        assert!(close(
            parse_quantity("100 km/h", Kind::Speed).unwrap(),
            100.0 / 3.6
        ));
        assert!(close(
            parse_quantity("12.5 ft", Kind::Length).unwrap(),
            3.81
        ));
        assert!(close(parse_quantity("0.1 ms", Kind::Time).unwrap(), 1e-4));
        assert!(close(
            parse_quantity("1 Hz", Kind::AngularFrequency).unwrap(),
            std::f64::consts::TAU
        ));
        assert!(close(
            parse_quantity("1 rev/s", Kind::AngularFrequency).unwrap(),
            std::f64::consts::TAU
        ));
        // A rate is not an angle per time: Hz stay Hz, exactly.
        assert_eq!(parse_quantity("1 kHz", Kind::Rate).unwrap(), 1000.0);
        assert!(close(
            parse_quantity("100 rad/s", Kind::AngularFrequency).unwrap(),
            100.0
        ));
        assert!(close(
            parse_quantity("5 N·s/m", Kind::DampingCoefficient).unwrap(),
            5.0
        ));
        assert!(close(
            parse_quantity("1.5e3 N", Kind::Force).unwrap(),
            1500.0
        ));
        assert!(close(
            parse_quantity("-2 mm", Kind::Length).unwrap(),
            -0.002
        ));
    }

    #[test]
    fn bad_quantities_are_named() {
        assert!(matches!(
            parse_quantity("200", Kind::Stiffness),
            Err(UnitError::MissingUnit(..))
        ));
        assert_eq!(
            parse_quantity("200 furlong", Kind::Length),
            Err(UnitError::UnknownUnit("furlong".into()))
        );
        assert!(matches!(
            parse_quantity("200 lbf", Kind::Stiffness),
            Err(UnitError::WrongDimension { .. })
        ));
        assert_eq!(parse_quantity("lbf", Kind::Force), Err(UnitError::NoNumber));
        assert!(matches!(
            parse_quantity("3 s^x", Kind::Time),
            Err(UnitError::BadPower(_))
        ));
        assert!(matches!(
            parse_quantity("6283 rad/s", Kind::Rate),
            Err(UnitError::WrongDimension { .. })
        ));
    }

    /// i8 powers once wrapped, so this read as 6283 rad/s = 1000 Hz.
    #[test]
    fn unit_exponent_overflow_is_refused() {
        for text in [
            "6283 s^127*s^127*s*rad",
            "1 s^127*s^127*s^2/s",
            "1 m^100/m^100*m",
            "1 s^-128*s",
        ] {
            let kinds = [Kind::Rate, Kind::AngularFrequency, Kind::Length, Kind::Time];
            for kind in kinds {
                let r = parse_quantity(text, kind);
                assert!(
                    matches!(
                        r,
                        Err(UnitError::PowerOutOfRange(_)) | Err(UnitError::BadPower(_))
                    ),
                    "{text} as {kind:?}: {r:?}"
                );
            }
        }
        // Legitimate powers still work.
        assert!(parse_quantity("1 lbf*s^2/in^2", Kind::MassPerLength).is_ok());
    }

    /// Absurd finite values and SI overflow are refused.
    #[test]
    fn magnitudes_are_bounded() {
        assert!(matches!(
            parse_quantity("1e30 mph", Kind::Speed),
            Err(UnitError::OutOfRange { .. })
        ));
        assert!(matches!(
            parse_quantity("1e300 m", Kind::Length),
            Err(UnitError::OutOfRange { .. })
        ));
        // Finite as written, infinite in SI.
        assert!(matches!(
            parse_quantity("1e308 mi", Kind::Length),
            Err(UnitError::NotFinite)
        ));
        assert!(matches!(
            parse_quantity("1e300 rad/s", Kind::AngularFrequency),
            Err(UnitError::OutOfRange { .. })
        ));
        assert!(parse_quantity("300 mph", Kind::Speed).is_ok());
        assert_eq!(
            parse_signed("-1 s", Kind::Time, Sign::Positive),
            Err(UnitError::NotPositive)
        );
        assert_eq!(
            parse_signed("0 s", Kind::Time, Sign::Positive),
            Err(UnitError::NotPositive)
        );
        assert_eq!(
            parse_signed("-10 mph", Kind::Speed, Sign::NonNegative),
            Err(UnitError::Negative)
        );
        assert_eq!("2 s".parse::<Duration>().unwrap().si(), 2.0);
        assert!("1e15 Hz".parse::<Rate>().is_err());
    }
}
