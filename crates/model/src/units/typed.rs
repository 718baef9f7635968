//! Typed quantities for the command line (`FromStr`, so clap parses them).

use super::{Kind, Sign, UnitError, parse_quantity, parse_signed};

/// Typed quantities for the command line (`FromStr`, so clap parses them).
macro_rules! quantity_type {
    ($(#[$doc:meta])* $name:ident, $kind:expr) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
        pub struct $name(f64);

        impl $name {
            /// The kind of quantity.
            pub const KIND: Kind = $kind;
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
    Kind::Speed
);
quantity_type!(
    /// A time span, s.
    Duration,
    Kind::Time
);
quantity_type!(
    /// A rate of events (ticks, frames), Hz.
    Rate,
    Kind::Rate
);
quantity_type!(
    /// A damping coefficient, N·s/m.
    Damping,
    Kind::DampingCoefficient
);
quantity_type!(
    /// A length, m.
    Length,
    Kind::Length
);
