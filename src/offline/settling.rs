//! Whether a Monte Carlo run is long enough for its brush-force statistics to settle.
//!
//! A run starts from the static state and is forced by a stationary random rail
//! profile; its response becomes stationary only as the start's transient decays, at
//! the rate `ξω` of the slowest mode. With the collector undamped (the report's Table 1,
//! `ξ_c = 0`) that rate is zero for the collector mode, and the brush-force σ of a run
//! depends on how long it ran. The formulas are in docs/continuous-rail.md ("How long a
//! Monte Carlo run must be").

use crate::model::ModelParams;
use crate::model::rail::SupportKind;

use super::rail_case::RailCase;

/// Decay times the statistics window must start after: the start's amplitude is
/// `e^−5` (0.7 %) of what it was, its share of the variance `e^−10`.
pub const SETTLE_DECAY_TIMES: f64 = 5.0;

/// The slowest decay times of a Monte Carlo's modes and what they ask of its runs.
#[derive(Clone, Debug, PartialEq)]
pub struct Settling {
    /// Collector mode, `1/(ξ_c ω_c) = 2 M_c/(c_v + C_1 + C_2)`, s; `None`: no damping
    /// of its own (the rails' damping reaches it only through the brush springs).
    pub collector: Option<f64>,
    /// Slowest rail mode of the continuous-rail cases, `1/(ξ_i ω_i1)` over both rails,
    /// s (`ω_i1` bounds a window's lowest mode from below); `Some(∞)` for undamped
    /// rails; `None` without continuous rail (simply supported spans are reset at each
    /// support, so their motion is not carried from span to span).
    pub rail: Option<f64>,
    /// Simulated time per run, s.
    pub duration: f64,
    /// Final window the statistics are taken over, s.
    pub window: f64,
}

impl Settling {
    /// The decay times of `cases` with `params`, for runs of `duration` with
    /// statistics over the last `window` seconds.
    pub fn new(params: &ModelParams, cases: &[RailCase], duration: f64, window: f64) -> Settling {
        let c = params.vehicle_damping + params.brushes[0].damping + params.brushes[1].damping;
        // The decay rate ξω of a mass on springs and dampers is c/2M whatever the springs.
        let collector = (c > 0.0).then(|| 2.0 * params.collector_mass / c);
        let continuous = cases
            .iter()
            .any(|k| k.window.support == SupportKind::Continuous);
        let rail = continuous.then(|| {
            params
                .rails
                .iter()
                .map(|r| 1.0 / (r.damping_ratio * r.omega1))
                .fold(0.0, f64::max)
        });
        Settling {
            collector,
            rail,
            duration,
            window,
        }
    }

    /// The slowest decay time, s; `None` when a mode is undamped.
    pub fn slowest(&self) -> Option<f64> {
        let tau = self.collector?.max(self.rail.unwrap_or(0.0));
        tau.is_finite().then_some(tau)
    }

    /// The shortest run that settles: the window plus [`SETTLE_DECAY_TIMES`] slowest
    /// decay times before it, s; `None` when no run length settles.
    pub fn required(&self) -> Option<f64> {
        self.slowest()
            .map(|tau| self.window + SETTLE_DECAY_TIMES * tau)
    }

    /// The warning to print, when the runs cannot settle or are too short.
    pub fn warning(&self) -> Option<String> {
        if self.collector.is_none() {
            return Some(
                "WARNING: the collector mode has no damping of its own (collector \
                 damping_ratio = 0 and vehicle damping 0): the brush-force variance under \
                 random irregularity has no stationary value to converge to, so each \
                 run's σ depends on its duration, not only on the track; give the \
                 collector damping for a converged Monte Carlo"
                    .into(),
            );
        }
        if self.rail == Some(f64::INFINITY) {
            return Some(
                "WARNING: the rail modes are undamped (rails damping_ratio = 0): on \
                 continuous rail the brush-force variance has no stationary value to \
                 converge to"
                    .into(),
            );
        }
        let required = self.required()?;
        (self.duration < required).then(|| {
            format!(
                "WARNING: --duration {} s is shorter than the {required:.3} s a run needs \
                 to settle ({} s window + {SETTLE_DECAY_TIMES} × the slowest decay time \
                 {:.3} s): the statistics include the start's transient",
                self.duration,
                self.window,
                self.slowest().unwrap_or(f64::NAN)
            )
        })
    }

    /// The summary's lines: the decay times, the run length they ask for, the
    /// sampling error of one run's σ, and the warning if there is one.
    pub fn summary(&self) -> String {
        let show = |t: Option<f64>| match t {
            None => "undamped".to_string(),
            Some(t) if t.is_infinite() => "undamped".to_string(),
            Some(t) => format!("{t:.3} s"),
        };
        let mut s = format!(
            "settling: decay time 1/(ξω) of the collector mode {}",
            show(self.collector)
        );
        if self.rail.is_some() {
            s += &format!(", of the slowest rail mode {}", show(self.rail));
        }
        s += "\n";
        if let (Some(tau), Some(required)) = (self.slowest(), self.required()) {
            // One run's σ from a window W of a mode decaying in τ scatters by about
            // ½√(τ/W) (docs/continuous-rail.md): what the seeds' bands carry besides
            // the track.
            s += &format!(
                "  a run needs ≥ {required:.3} s (window {} s + {SETTLE_DECAY_TIMES} × {tau:.3} \
                 s); this run has {} s; one run's σ has a sampling scatter of about {:.1} %\n",
                self.window,
                self.duration,
                50.0 * (tau / self.window).sqrt()
            );
        }
        if let Some(w) = self.warning() {
            s += &format!("  {w}\n");
        }
        s
    }
}
