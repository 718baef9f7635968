//! Physical quantities written as `"NUMBER UNIT"` strings, converted to SI.
//!
//! A unit expression is a product/quotient of named units with optional integer
//! powers: `lbf/in`, `lbf*s^2/in^2`, `lb-sec^2/inch^2`, `N*s/m`, `km/h`, `rad/s`.
//! Each named unit carries an SI scale and a dimension vector (mass, length,
//! time, angle), so any spelling of a dimension converts and a wrong dimension
//! is caught. `lb` means pound-force, as in the 1972 report.
//!
//! A rate (`Hz`, `kHz`, `1/s`: events per second) and an angular frequency
//! (`rad/s`, `rev/s`) are different dimensions. Where an angular frequency is
//! expected, a value in Hz is read as cycles per second (× 2π) here, at the one
//! place a unit is read; nothing downstream converts between the two.
//!
//! Every kind has a plausible magnitude ([`Quantity::max_magnitude`]); larger values
//! (and values that overflow on conversion) are refused, so no caller receives
//! a value that makes a step loop or a matrix decomposition run away.

use std::fmt;

/// Standard gravity, m/s² (the report's 386.09 in/s² agrees to 5 digits).
pub const G: f64 = 9.80665;
/// One inch in metres.
pub const INCH: f64 = 0.0254;
/// One pound-force in newtons.
pub const LBF: f64 = 4.448_221_615_260_5;
/// One mile per hour in m/s.
pub const MPH: f64 = 0.447_04;
/// Millimetres per metre (the CAN contract carries displacements in mm).
pub const MM_PER_M: f64 = 1000.0;
/// km/h per m/s (the CAN contract carries speeds in km/h).
pub const KMH_PER_M_PER_S: f64 = 3.6;

/// Exponents of mass, length, time and angle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dim(pub [i8; 4]);

/// Largest unit power accepted in one factor (`s^12`); far above any real unit.
pub const MAX_POWER: i8 = 12;

impl Dim {
    const fn new(m: i8, l: i8, t: i8, a: i8) -> Dim {
        Dim([m, l, t, a])
    }
    /// `self · other^power` with checked exponent arithmetic (`None` on overflow).
    fn mul(self, other: Dim, power: i8) -> Option<Dim> {
        let mut d = self.0;
        for (x, y) in d.iter_mut().zip(other.0) {
            *x = x.checked_add(y.checked_mul(power)?)?;
        }
        Some(Dim(d))
    }
}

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

fn named_unit(name: &str) -> Option<(f64, Dim)> {
    let len = Dim::new(0, 1, 0, 0);
    let force = Dim::new(1, 1, -2, 0);
    let mass = Dim::new(1, 0, 0, 0);
    let time = Dim::new(0, 0, 1, 0);
    let angle = Dim::new(0, 0, 0, 1);
    let speed = Dim::new(0, 1, -1, 0);
    let rate = Dim::new(0, 0, -1, 0);
    Some(match name {
        "m" => (1.0, len),
        "mm" => (1e-3, len),
        "cm" => (1e-2, len),
        "km" => (1e3, len),
        "in" | "inch" | "inches" => (INCH, len),
        "ft" | "foot" | "feet" => (12.0 * INCH, len),
        "mi" | "mile" => (63360.0 * INCH, len),
        "N" => (1.0, force),
        "kN" => (1e3, force),
        "lbf" | "lb" | "lbs" => (LBF, force),
        "kg" => (1.0, mass),
        "g" => (1e-3, mass),
        "t" => (1e3, mass),
        "slug" => (LBF / (12.0 * INCH), mass),
        "s" | "sec" => (1.0, time),
        "ms" => (1e-3, time),
        "us" | "µs" => (1e-6, time),
        "ns" => (1e-9, time),
        "min" => (60.0, time),
        "h" | "hr" => (3600.0, time),
        "rad" => (1.0, angle),
        "rev" | "cycle" => (std::f64::consts::TAU, angle),
        "Hz" => (1.0, rate),
        "kHz" => (1e3, rate),
        "MHz" => (1e6, rate),
        "mph" => (MPH, speed),
        "kph" => (1.0 / 3.6, speed),
        _ => return None,
    })
}

/// Parse a unit expression into (SI scale, dimension).
fn parse_unit(expr: &str) -> Result<(f64, Dim), UnitError> {
    let mut scale = 1.0;
    let mut dim = Dim::new(0, 0, 0, 0);
    let mut sign: i8 = 1;
    let mut token = String::new();
    let flush = |token: &mut String, sign: i8, scale: &mut f64, dim: &mut Dim| {
        if token.is_empty() {
            return Ok(());
        }
        let (name, power) = match token.split_once('^') {
            Some((n, p)) => (
                n,
                p.parse::<i8>()
                    .map_err(|_| UnitError::BadPower(token.clone()))?,
            ),
            None => (token.as_str(), 1),
        };
        if !(-MAX_POWER..=MAX_POWER).contains(&power) {
            return Err(UnitError::PowerOutOfRange(token.clone()));
        }
        let (s, d) = named_unit(name).ok_or_else(|| UnitError::UnknownUnit(name.to_string()))?;
        let p = power * sign;
        *scale *= s.powi(p as i32);
        *dim = dim
            .mul(d, p)
            .ok_or_else(|| UnitError::PowerOutOfRange(token.clone()))?;
        token.clear();
        Ok(())
    };
    let chars: Vec<char> = expr.chars().collect();
    for (i, &ch) in chars.iter().enumerate() {
        match ch {
            '*' | '·' | ' ' => flush(&mut token, sign, &mut scale, &mut dim)?,
            // A hyphen between names multiplies (`lb-sec`); after `^` it is a sign.
            '-' if !token.ends_with('^') && i > 0 => flush(&mut token, sign, &mut scale, &mut dim)?,
            '/' => {
                flush(&mut token, sign, &mut scale, &mut dim)?;
                sign = -1;
            }
            '²' => token.push_str("^2"),
            c => token.push(c),
        }
    }
    flush(&mut token, sign, &mut scale, &mut dim)?;
    Ok((scale, dim))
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

/// Typed quantities for the command line (`FromStr`, so clap parses them).
macro_rules! quantity_type {
    ($(#[$doc:meta])* $name:ident, $kind:expr) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
        pub struct $name(f64);

        impl $name {
            /// The kind of quantity.
            pub const KIND: Quantity = $kind;
            /// The value in SI units.
            pub fn si(self) -> f64 {
                self.0
            }
            /// From an SI value, checked like a parsed one.
            pub fn from_si(si: f64) -> Result<$name, UnitError> {
                Ok($name(Self::KIND.check(si, Sign::Any)?))
            }
            /// Parse text and check its sign ([`parse_signed`]).
            pub fn parse_signed(text: &str, sign: Sign) -> Result<$name, UnitError> {
                parse_signed(text, $kind, sign).map($name)
            }
        }

        impl std::str::FromStr for $name {
            type Err = UnitError;
            fn from_str(s: &str) -> Result<$name, UnitError> {
                parse_quantity(s, $kind).map($name)
            }
        }
    };
}

quantity_type!(
    /// A speed, m/s.
    Speed,
    Quantity::Speed
);
quantity_type!(
    /// A time span, s.
    Duration,
    Quantity::Time
);
quantity_type!(
    /// A rate of events (ticks, frames), Hz.
    Rate,
    Quantity::Rate
);
quantity_type!(
    /// A damping coefficient, N·s/m.
    Damping,
    Quantity::DampingCoefficient
);
quantity_type!(
    /// A length, m.
    Length,
    Quantity::Length
);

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

/// A speed in m/s shown in mph, for the report's tables.
pub fn to_mph(speed: f64) -> f64 {
    speed / MPH
}

/// A length in m shown in inches.
pub fn to_inch(length: f64) -> f64 {
    length / INCH
}

/// Wrapper to print a value with a fixed number of decimals and its unit.
pub struct Shown(pub f64, pub usize, pub &'static str);

impl fmt::Display for Shown {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:.*} {}", self.1, self.0, self.2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
