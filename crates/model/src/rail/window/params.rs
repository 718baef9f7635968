//! The window's shape and the effects beyond the report, checked against the model.

use crate::rail::{
    MAX_ELEMENTS_PER_SPAN, MAX_JOINT_EVERY, MAX_SPANS, REAR_MARGIN_SPANS, RailError,
};
use crate::{ModelParams, RailInitial};

/// How the rail is held between supports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SupportKind {
    /// Simply supported spans, uncoupled (the report's assumption, eq 10).
    SimplySupported,
    /// Continuous (welded) rail over the supports: slope and moment pass between spans.
    Continuous,
}

/// The window and the effects beyond the report.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowParams {
    /// Simply supported or continuous rail.
    pub support: SupportKind,
    /// Spans kept behind the first collector's span.
    pub spans_behind: usize,
    /// Spans kept ahead of the first collector's span.
    pub spans_ahead: usize,
    /// Continuous rail: a rail joint (moment release) every `k` supports; `None` welded.
    pub joint_every: Option<usize>,
    /// Continuous rail: Hermite beam elements per span.
    pub elements_per_span: usize,
    /// A second collector this far behind the first, m (same rails, same parameters).
    pub second_collector: Option<f64>,
    /// Collector–vehicle suspension spring, N/m (0 in the report: no pantograph stiffness).
    pub suspension_stiffness: f64,
}

impl WindowParams {
    /// The report's arrangement: one simply supported span, one collector, no heave path.
    pub fn report() -> WindowParams {
        WindowParams {
            support: SupportKind::SimplySupported,
            spans_behind: 0,
            spans_ahead: 0,
            joint_every: None,
            elements_per_span: 8,
            second_collector: None,
            suspension_stiffness: 0.0,
        }
    }

    /// Spans in the window.
    pub fn spans(&self) -> usize {
        self.spans_behind + 1 + self.spans_ahead
    }

    /// Check every range against the model parameters.
    pub fn validate(&self, params: &ModelParams) -> Result<(), RailError> {
        if self.spans() > MAX_SPANS {
            return Err(RailError::TooManySpans {
                spans: self.spans(),
                max: MAX_SPANS,
            });
        }
        if !(1..=crate::MAX_MODES).contains(&params.modes) {
            return Err(RailError::Modes {
                modes: params.modes,
            });
        }
        if self.support == SupportKind::Continuous {
            let min = params.modes.max(2);
            if !(min..=MAX_ELEMENTS_PER_SPAN).contains(&self.elements_per_span) {
                return Err(RailError::ElementsPerSpan {
                    value: self.elements_per_span,
                    min,
                    max: MAX_ELEMENTS_PER_SPAN,
                });
            }
            if let Some(k) = self.joint_every
                && !(1..=MAX_JOINT_EVERY).contains(&k)
            {
                return Err(RailError::JointEvery {
                    value: k,
                    max: MAX_JOINT_EVERY,
                });
            }
            if matches!(params.rail_initial, RailInitial::Given(_)) {
                return Err(RailError::GivenInitialOnBeam);
            }
        } else if self.joint_every.is_some() {
            return Err(RailError::JointsOnSimpleSpans);
        }
        if let Some(d) = self.second_collector {
            let max = self.spans_behind as f64 * params.span;
            if !(d.is_finite() && d > 0.0 && d <= max) {
                return Err(RailError::SecondCollectorSpacing { spacing: d, max });
            }
            // The clamped rear end of a continuous window reflects what the first
            // collector left behind: keep the second collector away from it.
            let margin = REAR_MARGIN_SPANS;
            let max = self.spans_behind.saturating_sub(margin) as f64 * params.span;
            if self.support == SupportKind::Continuous && d > max {
                return Err(RailError::SecondCollectorNearRearEnd {
                    spacing: d,
                    max,
                    margin,
                });
            }
        }
        let k = self.suspension_stiffness;
        if !(k.is_finite() && k >= 0.0) {
            return Err(RailError::SuspensionStiffness(k));
        }
        Ok(())
    }
}
