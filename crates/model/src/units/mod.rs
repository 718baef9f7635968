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
//! Every kind has a plausible magnitude ([`Kind::max_magnitude`]); larger values
//! (and values that overflow on conversion) are refused, so no caller receives
//! a value that makes a step loop or a matrix decomposition run away.

mod quantity;
mod table;
mod typed;

pub use quantity::{Kind, MAX_SPEED, Sign, UnitError, parse_quantity, parse_signed, unit_scale};
pub use table::{Dim, MAX_POWER};
pub use typed::{Damping, Duration, Length, Rate, Speed};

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
