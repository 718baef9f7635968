//! The plant's event counters, declared once.
//!
//! [`with_counters!`] holds the one list (name, type, help, unit, metric); it hands that
//! list to a macro that generates something from it. Here it makes [`Counters`],
//! [`COUNTERS`] and [`Counters::values`]; `recording::table` makes the counter columns of
//! `ticks.csv` from it. Everything else (the live atomics, the metrics text, the MDF
//! channels, the replay's compare, the stats reply) iterates [`Counters::values`], so a
//! counter added to the list reaches all of them, each with its own value.

/// How a counter is exported on `/metrics` (under the `collector_hil` prefix).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Metric {
    /// A counter of this name (`_total` is appended by the encoder).
    Counter(&'static str),
    /// One series of a labelled counter family: family name, its help, label, label value.
    Labelled {
        /// Family name.
        family: &'static str,
        /// The family's help (the series' own help is the counter's).
        help: &'static str,
        /// Label name.
        label: &'static str,
        /// This series' label value.
        value: &'static str,
    },
    /// A gauge of this name with the value as it is (flags, codes).
    Gauge(&'static str),
    /// A count of plant ticks shown as seconds of plant time, a gauge of this name.
    TickSeconds(&'static str),
}

impl Metric {
    /// The metric (family) name, without the prefix.
    pub fn name(&self) -> &'static str {
        match *self {
            Metric::Counter(n) | Metric::Gauge(n) | Metric::TickSeconds(n) => n,
            Metric::Labelled { family, .. } => family,
        }
    }
}

/// What is known about one counter besides its value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CounterInfo {
    /// Field name, `ticks.csv` column, MDF channel and JSON key.
    pub name: &'static str,
    /// One line saying what is counted (doc comment, metric help).
    pub help: &'static str,
    /// What is counted (`frames`, `ticks`, `events`, `signals`; empty for a flag or a
    /// code): the MDF channel's unit.
    pub unit: &'static str,
    /// How it is exported on `/metrics`.
    pub metric: Metric,
    /// How the value sits in the `u64` of [`Counters::values`].
    pub kind: ValueKind,
}

/// A counter's type, as carried in a `u64`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueKind {
    /// A `u64` count.
    Count,
    /// A `bool`, 0 or 1.
    Flag,
    /// An `i32`, sign-extended.
    Signed,
}

impl CounterInfo {
    /// `v` (from [`Counters::values`]) as a number.
    pub fn as_f64(&self, v: u64) -> f64 {
        match self.kind {
            ValueKind::Signed => v as i64 as f64,
            ValueKind::Count | ValueKind::Flag => v as f64,
        }
    }

    /// `v` as `ticks.csv` writes it.
    pub fn show(&self, v: u64) -> String {
        match self.kind {
            ValueKind::Count => v.to_string(),
            ValueKind::Flag => (v != 0).to_string(),
            ValueKind::Signed => (v as i64).to_string(),
        }
    }
}

/// A counter's type: carried in a `u64` (lossless, so values compare bit for bit).
pub trait CounterValue: Copy {
    /// How it is stored.
    const KIND: ValueKind;
    /// The value in a `u64`.
    fn to_u64(self) -> u64;
    /// Back from [`CounterValue::to_u64`].
    fn from_u64(v: u64) -> Self;
}

impl CounterValue for u64 {
    const KIND: ValueKind = ValueKind::Count;
    fn to_u64(self) -> u64 {
        self
    }
    fn from_u64(v: u64) -> u64 {
        v
    }
}

impl CounterValue for bool {
    const KIND: ValueKind = ValueKind::Flag;
    fn to_u64(self) -> u64 {
        self as u64
    }
    fn from_u64(v: u64) -> bool {
        v != 0
    }
}

impl CounterValue for i32 {
    const KIND: ValueKind = ValueKind::Signed;
    fn to_u64(self) -> u64 {
        self as i64 as u64
    }
    fn from_u64(v: u64) -> i32 {
        v as i64 as i32
    }
}

/// Family help of `commands_rejected` (one series per reason).
const REJECTED_HELP: &str = "DamperCommand frames rejected, per reason";

/// The one list of counters, handed to `$cb!` after the tokens `$pre`:
/// `with_counters!(cb! { pre })` expands to `cb! { pre ; name: type { help, unit, metric }, … }`.
/// The order is the order of `ticks.csv`'s counter columns.
macro_rules! with_counters {
    ($cb:ident ! { $($pre:tt)* }) => {
        $cb! { $($pre)* ;
            commands_received: u64 {
                help: "DamperCommand frames received",
                unit: "frames",
                metric: Metric::Counter("commands_received"),
            },
            rejected_length: u64 {
                help: "DamperCommand frames rejected: length not 8",
                unit: "frames",
                metric: Metric::Labelled { family: "commands_rejected", help: REJECTED_HELP, label: "reason", value: "length" },
            },
            rejected_counter: u64 {
                help: "DamperCommand frames rejected: counter did not advance by one",
                unit: "frames",
                metric: Metric::Labelled { family: "commands_rejected", help: REJECTED_HELP, label: "reason", value: "counter" },
            },
            rejected_range: u64 {
                help: "DamperCommand frames rejected: mode or value out of range",
                unit: "frames",
                metric: Metric::Labelled { family: "commands_rejected", help: REJECTED_HELP, label: "reason", value: "range" },
            },
            rejected_not_finite: u64 {
                help: "DamperCommand frames rejected: NaN or infinite force",
                unit: "frames",
                metric: Metric::Labelled { family: "commands_rejected", help: REJECTED_HELP, label: "reason", value: "not_finite" },
            },
            watchdog_fallbacks: u64 {
                help: "Falls back to passive after the command watchdog expired",
                unit: "events",
                metric: Metric::Counter("watchdog_fallbacks"),
            },
            actuator_saturations: u64 {
                help: "Ticks with actuator force or coefficient saturated",
                unit: "ticks",
                metric: Metric::Counter("actuator_saturations"),
            },
            encode_saturations: u64 {
                help: "Output signals saturated by the codec's range",
                unit: "signals",
                metric: Metric::Counter("encode_saturations"),
            },
            contact_lost_ticks: u64 {
                help: "Plant time with contact lost at either brush",
                unit: "ticks",
                metric: Metric::TickSeconds("contact_lost_seconds"),
            },
            speed_commands: u64 {
                help: "SpeedCommand frames taken",
                unit: "frames",
                metric: Metric::Counter("speed_commands"),
            },
            speed_rejected: u64 {
                help: "SpeedCommand frames refused (length, range)",
                unit: "frames",
                metric: Metric::Counter("speed_commands_rejected"),
            },
            vehicle_motion: u64 {
                help: "VehicleMotion frames taken (window model reading heave from the bus)",
                unit: "frames",
                metric: Metric::Counter("vehicle_motion"),
            },
            vehicle_motion_rejected: u64 {
                help: "VehicleMotion frames refused (length, range)",
                unit: "frames",
                metric: Metric::Counter("vehicle_motion_rejected"),
            },
            vehicle_motion_stale: u64 {
                help: "Times the heave from the bus went stale (velocity then 0, displacement held)",
                unit: "events",
                metric: Metric::Counter("vehicle_motion_stale"),
            },
            unknown_frames: u64 {
                help: "Frames with ids the plant does not read",
                unit: "frames",
                metric: Metric::Counter("unknown_frames"),
            },
            bus_down: bool {
                help: "1 while the bus is down (the loop reopens it; the plant runs passive)",
                unit: "",
                metric: Metric::Gauge("bus_down"),
            },
            bus_outages: u64 {
                help: "Bus outages so far, as the loop counts them",
                unit: "events",
                metric: Metric::Counter("bus_outages"),
            },
            last_bus_errno: i32 {
                help: "OS error number of the last bus error (0: none)",
                unit: "",
                metric: Metric::Gauge("last_bus_errno"),
            },
        }
    };
}
pub(crate) use with_counters;

macro_rules! define_counters {
    (; $( $name:ident : $ty:ty {
        help: $help:literal,
        unit: $unit:literal,
        metric: $metric:expr $(,)?
    } ),* $(,)?) => {
        /// Why commands were refused, and other events the status frame and summary report.
        #[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
        pub struct Counters {
            $(
                #[doc = concat!($help, ".")]
                pub $name: $ty,
            )*
        }

        /// Every counter, in the order of [`Counters::values`].
        pub const COUNTERS: [CounterInfo; COUNTER_COUNT] = [
            $(CounterInfo {
                name: stringify!($name),
                help: $help,
                unit: $unit,
                metric: $metric,
                kind: <$ty as CounterValue>::KIND,
            }),*
        ];

        /// How many counters there are.
        pub const COUNTER_COUNT: usize = [$(stringify!($name)),*].len();

        impl Counters {
            /// Every counter with its value, in [`COUNTERS`] order (no allocation).
            pub fn values(&self) -> [(&'static CounterInfo, u64); COUNTER_COUNT] {
                let v = [$(CounterValue::to_u64(self.$name)),*];
                std::array::from_fn(|k| (&COUNTERS[k], v[k]))
            }

            /// The counters back from the values of [`Counters::values`] (in that order).
            pub fn from_values(v: &[u64; COUNTER_COUNT]) -> Counters {
                let mut it = v.iter();
                Counters {
                    $($name: <$ty as CounterValue>::from_u64(*it.next().unwrap_or(&0)),)*
                }
            }
        }
    };
}

with_counters!(define_counters! {});

impl Counters {
    /// All rejected damper commands.
    pub fn rejected_commands(&self) -> u64 {
        self.rejected_length
            + self.rejected_counter
            + self.rejected_range
            + self.rejected_not_finite
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_and_follow_the_declaration() {
        let mut v = [0u64; COUNTER_COUNT];
        for (k, x) in v.iter_mut().enumerate() {
            *x = k as u64 + 2;
        }
        let bus_down = COUNTERS.iter().position(|c| c.name == "bus_down").unwrap();
        v[bus_down] = 1;
        let errno = COUNTERS
            .iter()
            .position(|c| c.name == "last_bus_errno")
            .unwrap();
        v[errno] = (-5i32) as i64 as u64;
        let c = Counters::from_values(&v);
        assert_eq!(c.commands_received, 2);
        assert!(c.bus_down);
        assert_eq!(c.last_bus_errno, -5);
        assert_eq!(COUNTERS[errno].as_f64(v[errno]), -5.0);
        assert_eq!(COUNTERS[errno].show(v[errno]), "-5");
        assert_eq!(COUNTERS[bus_down].show(1), "true");
        let back: Vec<u64> = c.values().iter().map(|(_, x)| *x).collect();
        assert_eq!(back, v);
        let json = serde_json::to_value(c).unwrap();
        let keys: Vec<&str> = json
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let mut names: Vec<&str> = COUNTERS.iter().map(|c| c.name).collect();
        names.sort_unstable();
        let mut keys = keys;
        keys.sort_unstable();
        assert_eq!(keys, names);
    }
}
