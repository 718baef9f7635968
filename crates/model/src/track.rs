//! Track changes the model can be told about between steps (fault insertion): a rail
//! defect under the brushes, and spans entered with another sag or stiffness. Empty by
//! default, and then the model runs the report's equations operation for operation.

use super::equations::RailHeight;

/// Most span changes in effect at once.
pub const MAX_SPAN_CHANGES: usize = 8;

/// Shape of a rail defect.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DefectShape {
    /// The rail is `height` lower (positive down) from the position to the span's end.
    Step,
    /// A bent rail: a triangle, zero at both supports, `height` at the position.
    Kink,
}

/// A step or kink in rail height at one span and position; it enters the brush
/// displacement (and, for a kink, its slope times the speed enters the brush damper).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RailDefect {
    /// Span index (0 is the first span).
    pub span: i64,
    /// Position within the span, m from its start.
    pub position: f64,
    /// Step or kink.
    pub shape: DefectShape,
    /// Height, m, positive downward (the model's sign).
    pub height: f64,
    /// Which rails: `[upper, lower]`.
    pub rails: [bool; 2],
}

impl RailDefect {
    /// Height offset (m) and slope (m/m) at `pos` in span `span` of length `len`.
    pub fn profile(&self, span: i64, pos: f64, len: f64) -> (f64, f64) {
        if span != self.span {
            return (0.0, 0.0);
        }
        let x0 = self.position;
        match self.shape {
            DefectShape::Step if pos >= x0 => (self.height, 0.0),
            DefectShape::Step => (0.0, 0.0),
            DefectShape::Kink if pos < x0 => {
                if x0 > 0.0 {
                    (self.height * pos / x0, self.height / x0)
                } else {
                    (0.0, 0.0)
                }
            }
            DefectShape::Kink => {
                if len > x0 {
                    (
                        self.height * (len - pos) / (len - x0),
                        -self.height / (len - x0),
                    )
                } else {
                    (0.0, 0.0)
                }
            }
        }
    }

    /// The rail height under the brushes at `pos` moving at `speed`, `None` off the defect.
    pub fn height_at(&self, span: i64, pos: f64, len: f64, speed: f64) -> Option<RailHeight> {
        let (h, slope) = self.profile(span, pos, len);
        if h == 0.0 && slope == 0.0 {
            return None;
        }
        let on = |i: usize| if self.rails[i] { 1.0 } else { 0.0 };
        Some(RailHeight {
            height: [h * on(0), h * on(1)],
            rate: [speed * slope * on(0), speed * slope * on(1)],
        })
    }
}

/// Spans `from..=to` are entered with their sag and rail stiffness scaled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpanChange {
    /// First span.
    pub from: i64,
    /// Last span.
    pub to: i64,
    /// Factor on the span-entry modal amplitudes (the static sag).
    pub sag: f64,
    /// Factor on the modal stiffness `ω_in²`.
    pub stiffness: f64,
}

/// The model's track changes: fixed capacity, no allocation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Track {
    /// The rail defect, if any.
    pub defect: Option<RailDefect>,
    changes: [Option<SpanChange>; MAX_SPAN_CHANGES],
}

impl Track {
    /// Whether nothing is changed.
    pub fn is_empty(&self) -> bool {
        self.defect.is_none() && self.changes.iter().all(Option::is_none)
    }

    /// Replace the span changes (the first [`MAX_SPAN_CHANGES`]).
    pub fn set_changes(&mut self, changes: &[SpanChange]) {
        self.changes = [None; MAX_SPAN_CHANGES];
        for (slot, c) in self.changes.iter_mut().zip(changes) {
            *slot = Some(*c);
        }
    }

    /// Sag and stiffness factors for span `span` (products over the changes covering it).
    pub fn factors(&self, span: i64) -> (f64, f64) {
        self.changes
            .iter()
            .flatten()
            .filter(|c| (c.from..=c.to).contains(&span))
            .fold((1.0, 1.0), |(s, k), c| (s * c.sag, k * c.stiffness))
    }
}
