//! The per-tick outputs of a replayed tick as a `ticks.csv` row, and where it first
//! differs from the recorded row: a doctored table is caught even when its hashes are
//! rewritten, because the replay recomputes every output column.

use crate::hil::recording::TickRow;
use crate::hil::rt::plant::Plant;
use crate::hil::rt::record::{TickOutputs, TickRecord};

/// Where a replayed tick's outputs first differ from its row in `ticks.csv`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RowDifference {
    /// Plant tick.
    pub tick: u64,
    /// The `ticks.csv` column.
    pub column: String,
    /// The recorded value.
    pub recorded: String,
    /// The replayed value.
    pub replayed: String,
}

impl std::fmt::Display for RowDifference {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "tick {}: ticks.csv {}: recorded {}, replayed {}",
            self.tick, self.column, self.recorded, self.replayed
        )
    }
}

/// A cell compared bit for bit (floats by their bits, so `-0.0` and NaN count).
trait Cell {
    fn same(&self, other: &Self) -> bool;
    fn show(&self) -> String;
}

impl Cell for f64 {
    fn same(&self, o: &f64) -> bool {
        self.to_bits() == o.to_bits()
    }
    fn show(&self) -> String {
        format!("{self:?}")
    }
}

impl Cell for Option<f64> {
    fn same(&self, o: &Option<f64>) -> bool {
        match (self, o) {
            (Some(a), Some(b)) => a.same(b),
            (None, None) => true,
            _ => false,
        }
    }
    fn show(&self) -> String {
        self.map_or_else(|| "(empty)".into(), |v| v.show())
    }
}

macro_rules! plain_cell {
    ($($t:ty),*) => {$(
        impl Cell for $t {
            fn same(&self, o: &$t) -> bool {
                self == o
            }
            fn show(&self) -> String {
                self.to_string()
            }
        }
    )*};
}
plain_cell!(u64, u32, bool);

macro_rules! columns {
    ($($f:ident),* $(,)?) => {
        /// The columns compared before the counters', in `ticks.csv` order.
        #[cfg(test)]
        const FIXED: &[&str] = &[$(stringify!($f)),*];

        /// The first column in which `b` differs from `a`: name, `a`'s value, `b`'s. The
        /// counter columns, last in `ticks.csv`, are compared by iterating the counters.
        fn first_column(a: &TickRow, b: &TickRow) -> Option<(&'static str, String, String)> {
            $(
                if !a.$f.same(&b.$f) {
                    return Some((stringify!($f), a.$f.show(), b.$f.show()));
                }
            )*
            let (ca, cb) = (a.counters(), b.counters());
            ca.values()
                .into_iter()
                .zip(cb.values())
                .find(|((_, x), (_, y))| x != y)
                .map(|((c, x), (_, y))| (c.name, c.show(x), c.show(y)))
        }
    };
}

columns!(
    tick,
    time_s,
    wall_ns,
    latency_ns,
    compute_ns,
    overruns,
    fault,
    command_stale,
    speed_m_per_s,
    commanded_force_n,
    applied_force_n,
    brush_damping_n_s_per_m,
    collector_disp_m,
    collector_vel_m_per_s,
    collector_acc_m_per_s2,
    brush_upper_n,
    brush_lower_n,
    rail_upper_m,
    rail_lower_m,
    span_phase,
    position_m,
    contact_lost,
    contact_lost_upper,
    contact_lost_lower,
    brush_upper_gap_m,
    brush_lower_gap_m,
    faults,
    rejected_commands,
);

/// The row the loop would have written for the plant's last tick: timing columns (inputs
/// of the replay) from `recorded`, every output from the plant.
pub(super) fn replayed_row(plant: &Plant, recorded: &TickRow, period_s: f64) -> TickRow {
    let r = TickRecord {
        tick: plant.ticks(),
        wake_ns: recorded.wall_ns,
        latency_ns: recorded.latency_ns,
        compute_ns: recorded.compute_ns,
        overruns: recorded.overruns,
        fault: recorded.fault,
        command_stale: plant.command_stale(),
        commanded_force: plant.commanded_force(),
        faults: plant.faults().active_slots(),
        applied: plant.applied(),
        outputs: TickOutputs::from(plant.outputs()),
        counters: *plant.counters(),
    };
    TickRow::of(&r, period_s, 0)
}

/// Where `replayed` first differs from `recorded`, by tick and column.
pub(super) fn difference(recorded: &TickRow, replayed: &TickRow) -> Option<RowDifference> {
    first_column(recorded, replayed).map(|(column, a, b)| RowDifference {
        tick: recorded.tick,
        column: column.to_string(),
        recorded: a,
        replayed: b,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_column_of_ticks_csv_is_compared_in_order() {
        let counters = crate::hil::rt::plant::COUNTERS.map(|c| c.name);
        let all: Vec<&str> = FIXED.iter().chain(&counters).copied().collect();
        assert_eq!(all, &crate::hil::recording::TICK_COLUMNS[..]);
    }
}
