//! The named units (scale and dimension each) and the grammar of a unit expression.

use super::{INCH, LBF, MPH, UnitError};

/// Exponents of mass, length, time and angle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Dim(pub [i8; 4]);

/// Largest unit power accepted in one factor (`s^12`); far above any real unit.
pub const MAX_POWER: i8 = 12;

impl Dim {
    pub(super) const fn new(m: i8, l: i8, t: i8, a: i8) -> Dim {
        Dim([m, l, t, a])
    }
    /// `self · other^power` with checked exponent arithmetic (`None` on overflow).
    pub(super) fn mul(self, other: Dim, power: i8) -> Option<Dim> {
        let mut d = self.0;
        for (x, y) in d.iter_mut().zip(other.0) {
            *x = x.checked_add(y.checked_mul(power)?)?;
        }
        Some(Dim(d))
    }
}

pub(super) fn named_unit(name: &str) -> Option<(f64, Dim)> {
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
pub(super) fn parse_unit(expr: &str) -> Result<(f64, Dim), UnitError> {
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
