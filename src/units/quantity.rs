//! The kinds of quantity a key expects, their bounds, and reading `"NUMBER UNIT"` text.

use super::table::{Dim, MAX_POWER, parse_unit};

/// A kind of quantity a configuration key expects.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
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

impl Quantity {
    fn dim(self) -> Dim {
        match self {
            Quantity::Length => Dim::new(0, 1, 0, 0),
            Quantity::Force => Dim::new(1, 1, -2, 0),
            Quantity::Mass => Dim::new(1, 0, 0, 0),
            Quantity::MassPerLength => Dim::new(1, -1, 0, 0),
            Quantity::Stiffness => Dim::new(1, 0, -2, 0),
            Quantity::DampingCoefficient => Dim::new(1, 0, -1, 0),
            Quantity::Speed => Dim::new(0, 1, -1, 0),
            Quantity::AngularFrequency => Dim::new(0, 0, -1, 1),
            Quantity::Time => Dim::new(0, 0, 1, 0),
            Quantity::ForceRate => Dim::new(1, 1, -3, 0),
            Quantity::Rate => Dim::new(0, 0, -1, 0),
        }
    }

    /// Largest plausible magnitude, SI; see the table in docs/config.md.
    ///
    /// Generous (orders of magnitude above any collector or bench), but finite,
    /// so the products the model forms stay far from overflow.
    pub fn max_magnitude(self) -> f64 {
        match self {
            Quantity::Length => 1e3,
            Quantity::Force => 1e7,
            Quantity::Mass => 1e5,
            Quantity::MassPerLength => 1e4,
            Quantity::Stiffness => 1e10,
            Quantity::DampingCoefficient => 1e8,
            Quantity::Speed => MAX_SPEED,
            Quantity::AngularFrequency => 1e5,
            Quantity::Time => 1e6,
            Quantity::ForceRate => 1e10,
            Quantity::Rate => 1e6,
        }
    }

    /// The SI unit values of this kind are stored in.
    pub fn si_unit(self) -> &'static str {
        match self {
            Quantity::Length => "m",
            Quantity::Force => "N",
            Quantity::Mass => "kg",
            Quantity::MassPerLength => "kg/m",
            Quantity::Stiffness => "N/m",
            Quantity::DampingCoefficient => "N*s/m",
            Quantity::Speed => "m/s",
            Quantity::AngularFrequency => "rad/s",
            Quantity::Time => "s",
            Quantity::ForceRate => "N/s",
            Quantity::Rate => "Hz",
        }
    }

    /// Check an SI value of this kind: finite, within [`Quantity::max_magnitude`], and of `sign`.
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
            Quantity::Length => "a length (m, mm, in, ft)",
            Quantity::Force => "a force (N, kN, lbf)",
            Quantity::Mass => "a mass (kg, lbf*s^2/in)",
            Quantity::MassPerLength => "a mass per length (kg/m, lbf*s^2/in^2)",
            Quantity::Stiffness => "a spring rate (N/m, N/mm, lbf/in)",
            Quantity::DampingCoefficient => "a damping coefficient (N*s/m, lbf*s/in)",
            Quantity::Speed => "a speed (m/s, km/h, mph, ft/s)",
            Quantity::AngularFrequency => "an angular frequency (rad/s, Hz)",
            Quantity::Time => "a time (s, ms, us)",
            Quantity::ForceRate => "a force rate (N/s, kN/s)",
            Quantity::Rate => "a rate (Hz, kHz)",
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
pub fn parse_quantity(text: &str, kind: Quantity) -> Result<f64, UnitError> {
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
pub fn unit_scale(unit: &str, kind: Quantity) -> Result<f64, UnitError> {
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
    } else if kind == Quantity::AngularFrequency && dim == Quantity::Rate.dim() {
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

/// [`parse_quantity`], then the sign check of [`Quantity::check`].
pub fn parse_signed(text: &str, kind: Quantity, sign: Sign) -> Result<f64, UnitError> {
    kind.check(parse_quantity(text, kind)?, sign)
}

fn example_unit(kind: Quantity) -> &'static str {
    match kind {
        Quantity::Length => "m",
        Quantity::Force => "N",
        Quantity::Mass => "kg",
        Quantity::MassPerLength => "kg/m",
        Quantity::Stiffness => "N/m",
        Quantity::DampingCoefficient => "N*s/m",
        Quantity::Speed => "km/h",
        Quantity::AngularFrequency => "rad/s",
        Quantity::Time => "s",
        Quantity::ForceRate => "N/s",
        Quantity::Rate => "Hz",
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
            parse_quantity("200 lbf/in", Quantity::Stiffness).unwrap(),
            200.0 * LBF / INCH
        ));
        assert!(close(
            parse_quantity("200 lb/inch", Quantity::Stiffness).unwrap(),
            200.0 * LBF / INCH
        ));
        let rho_a = parse_quantity("0.0053 lb-sec^2/inch^2", Quantity::MassPerLength).unwrap();
        assert!(close(rho_a, 0.0053 * LBF / (INCH * INCH)));
        assert!(close(
            parse_quantity("0.259 lbf*s^2/in", Quantity::Mass).unwrap(),
            0.259 * LBF / INCH
        ));
        assert!(close(
            parse_quantity("300 mph", Quantity::Speed).unwrap(),
            134.112
        ));
        assert!(close(
            parse_quantity("100 km/h", Quantity::Speed).unwrap(),
            100.0 / 3.6
        ));
        assert!(close(
            parse_quantity("12.5 ft", Quantity::Length).unwrap(),
            3.81
        ));
        assert!(close(
            parse_quantity("0.1 ms", Quantity::Time).unwrap(),
            1e-4
        ));
        assert!(close(
            parse_quantity("1 Hz", Quantity::AngularFrequency).unwrap(),
            std::f64::consts::TAU
        ));
        assert!(close(
            parse_quantity("1 rev/s", Quantity::AngularFrequency).unwrap(),
            std::f64::consts::TAU
        ));
        // A rate is not an angle per time: Hz stay Hz, exactly.
        assert_eq!(parse_quantity("1 kHz", Quantity::Rate).unwrap(), 1000.0);
        assert!(close(
            parse_quantity("100 rad/s", Quantity::AngularFrequency).unwrap(),
            100.0
        ));
        assert!(close(
            parse_quantity("5 N·s/m", Quantity::DampingCoefficient).unwrap(),
            5.0
        ));
        assert!(close(
            parse_quantity("1.5e3 N", Quantity::Force).unwrap(),
            1500.0
        ));
        assert!(close(
            parse_quantity("-2 mm", Quantity::Length).unwrap(),
            -0.002
        ));
    }

    #[test]
    fn bad_quantities_are_named() {
        assert!(matches!(
            parse_quantity("200", Quantity::Stiffness),
            Err(UnitError::MissingUnit(..))
        ));
        assert_eq!(
            parse_quantity("200 furlong", Quantity::Length),
            Err(UnitError::UnknownUnit("furlong".into()))
        );
        assert!(matches!(
            parse_quantity("200 lbf", Quantity::Stiffness),
            Err(UnitError::WrongDimension { .. })
        ));
        assert_eq!(
            parse_quantity("lbf", Quantity::Force),
            Err(UnitError::NoNumber)
        );
        assert!(matches!(
            parse_quantity("3 s^x", Quantity::Time),
            Err(UnitError::BadPower(_))
        ));
        assert!(matches!(
            parse_quantity("6283 rad/s", Quantity::Rate),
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
            let kinds = [
                Quantity::Rate,
                Quantity::AngularFrequency,
                Quantity::Length,
                Quantity::Time,
            ];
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
        assert!(parse_quantity("1 lbf*s^2/in^2", Quantity::MassPerLength).is_ok());
    }

    /// Absurd finite values and SI overflow are refused.
    #[test]
    fn magnitudes_are_bounded() {
        assert!(matches!(
            parse_quantity("1e30 mph", Quantity::Speed),
            Err(UnitError::OutOfRange { .. })
        ));
        assert!(matches!(
            parse_quantity("1e300 m", Quantity::Length),
            Err(UnitError::OutOfRange { .. })
        ));
        // Finite as written, infinite in SI.
        assert!(matches!(
            parse_quantity("1e308 mi", Quantity::Length),
            Err(UnitError::NotFinite)
        ));
        assert!(matches!(
            parse_quantity("1e300 rad/s", Quantity::AngularFrequency),
            Err(UnitError::OutOfRange { .. })
        ));
        assert!(parse_quantity("300 mph", Quantity::Speed).is_ok());
        assert_eq!(
            parse_signed("-1 s", Quantity::Time, Sign::Positive),
            Err(UnitError::NotPositive)
        );
        assert_eq!(
            parse_signed("0 s", Quantity::Time, Sign::Positive),
            Err(UnitError::NotPositive)
        );
        assert_eq!(
            parse_signed("-10 mph", Quantity::Speed, Sign::NonNegative),
            Err(UnitError::Negative)
        );
        assert_eq!("2 s".parse::<Duration>().unwrap().si(), 2.0);
        assert!("1e15 Hz".parse::<Rate>().is_err());
    }
}
