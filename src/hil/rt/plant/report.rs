//! The report model for any rail-mode count, as one type: the plant above it is compiled
//! once, while each `Model<N>` keeps its stack arrays (one `match` per call, outside RK4).

use crate::model::{IntegrationParameters, Model, ModelParams, Outputs, RailDefect};
use crate::model::{SpanChange, StepInputs};

/// `Model<N>` for the mode count the parameters ask for (1..=8).
// Inline like the model itself: its tick chases no pointer, and there is one per plant.
#[allow(clippy::large_enum_variant)]
pub(super) enum ReportModel {
    M1(Model<1>),
    M2(Model<2>),
    M3(Model<3>),
    M4(Model<4>),
    M5(Model<5>),
    M6(Model<6>),
    M7(Model<7>),
    M8(Model<8>),
}

/// `$body` with `$m` bound to the `Model<N>` inside `$self`, whatever its `N`.
macro_rules! each {
    ($self:expr, $m:ident => $body:expr) => {
        match $self {
            ReportModel::M1($m) => $body,
            ReportModel::M2($m) => $body,
            ReportModel::M3($m) => $body,
            ReportModel::M4($m) => $body,
            ReportModel::M5($m) => $body,
            ReportModel::M6($m) => $body,
            ReportModel::M7($m) => $body,
            ReportModel::M8($m) => $body,
        }
    };
}

impl ReportModel {
    /// The model for `params.modes` rail modes (config validation allows 1..=8).
    pub(super) fn new(params: ModelParams, integration: IntegrationParameters) -> ReportModel {
        match params.modes {
            1 => ReportModel::M1(Model::new(params, integration)),
            2 => ReportModel::M2(Model::new(params, integration)),
            3 => ReportModel::M3(Model::new(params, integration)),
            4 => ReportModel::M4(Model::new(params, integration)),
            5 => ReportModel::M5(Model::new(params, integration)),
            6 => ReportModel::M6(Model::new(params, integration)),
            7 => ReportModel::M7(Model::new(params, integration)),
            8 => ReportModel::M8(Model::new(params, integration)),
            n => unreachable!("{n} rail modes: validation allows 1..=8"),
        }
    }

    pub(super) fn params(&self) -> &ModelParams {
        each!(self, m => m.params())
    }

    pub(super) fn integration(&self) -> IntegrationParameters {
        each!(self, m => m.integration())
    }

    pub(super) fn outputs(&self) -> &Outputs {
        each!(self, m => m.outputs())
    }

    pub(super) fn swap_params(&mut self, p: &mut ModelParams) {
        each!(self, m => m.swap_params(p))
    }

    pub(super) fn set_rail_defect(&mut self, defect: Option<RailDefect>) {
        each!(self, m => m.set_rail_defect(defect))
    }

    pub(super) fn set_span_changes(&mut self, changes: &[SpanChange]) {
        each!(self, m => m.set_span_changes(changes))
    }

    pub(super) fn lift_offs(&self) -> [u64; 2] {
        each!(self, m => m.lift_offs())
    }

    pub(super) fn step(&mut self, inputs: &StepInputs) {
        each!(self, m => m.step(inputs))
    }
}
