//! One rail arrangement to compare (a case of `compare-rails` and Monte Carlo) and the
//! statistics of one run of it: what the scalar runners (`rails`) and the lane runners
//! (`rail_lanes`) both take and give.

use serde::{Deserialize, Serialize};

use crate::model::rail::{SupportKind, WindowParams};
use crate::model::{ContactSummary, LOWER, UPPER};

/// One rail arrangement to compare.
#[derive(Clone, Debug, PartialEq)]
pub struct RailCase {
    /// Short name for tables and CSV (`report`, `simple`, `continuous`, …).
    pub name: String,
    /// The window.
    pub window: WindowParams,
}

/// The comparison's cases: the report model, the same window simply supported and
/// continuous, each with one and with two collectors `spacing` m apart.
pub fn standard_cases(
    behind: usize,
    ahead: usize,
    elements_per_span: usize,
    joint_every: Option<usize>,
    spacing: f64,
) -> Vec<RailCase> {
    let w = |support, second| WindowParams {
        support,
        spans_behind: behind,
        spans_ahead: ahead,
        joint_every: if support == SupportKind::Continuous {
            joint_every
        } else {
            None
        },
        elements_per_span,
        second_collector: second,
        ..WindowParams::report()
    };
    vec![
        RailCase {
            name: "report".into(),
            window: WindowParams::report(),
        },
        RailCase {
            name: "simple".into(),
            window: w(SupportKind::SimplySupported, None),
        },
        RailCase {
            name: "continuous".into(),
            window: w(SupportKind::Continuous, None),
        },
        RailCase {
            name: "simple-2c".into(),
            window: w(SupportKind::SimplySupported, Some(spacing)),
        },
        RailCase {
            name: "continuous-2c".into(),
            window: w(SupportKind::Continuous, Some(spacing)),
        },
    ]
}

/// Amplitudes and contact statistics of one constant-speed run, over its final window.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RailPoint {
    /// Case name.
    pub case: String,
    /// Speed, m/s.
    pub speed: f64,
    /// First collector: half peak-to-peak displacement, m.
    pub collector_osc: f64,
    /// Lower rail at midspan of the first collector's span: half peak-to-peak, m.
    pub rail_midspan_osc: f64,
    /// Largest lower-rail displacement under the first collector, m.
    pub rail_under_max: f64,
    /// First collector, upper and lower brush pressure (each with its own contact lost %).
    pub brush: [ContactSummary; 2],
    /// First collector: steps with contact lost at either brush (one or both), %.
    pub contact_lost_either_percent: f64,
    /// Second collector, upper and lower brush pressure.
    pub trailing_brush: Option<[ContactSummary; 2]>,
    /// Second collector: steps with contact lost at either brush, %.
    pub trailing_contact_lost_either_percent: Option<f64>,
}

impl RailPoint {
    /// The worse of the first collector's brushes (larger σ).
    pub fn worst_brush(&self) -> &ContactSummary {
        if self.brush[UPPER].std_n >= self.brush[LOWER].std_n {
            &self.brush[UPPER]
        } else {
            &self.brush[LOWER]
        }
    }
}
