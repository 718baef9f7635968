//! What a verdict concludes beyond its rows: PASS, FAIL, or why the run cannot judge the
//! controller (INCONCLUSIVE: the host was not real-time faithful, or the evidence is
//! incomplete; ABORTED: a signal ended it; LOCK-STEP MISS: ticks ran without their
//! command). The rules, the threshold and the exit codes are in docs/scenarios.md.

use serde::Serialize;

/// The run's timing as numbers (the judge's input; `summary.json` carries it as is).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct RunTiming {
    /// Lock-step on a simulated clock (no wall-clock figures).
    pub lockstep: bool,
    /// Ticks run.
    pub ticks: u64,
    /// Missed deadlines (real time).
    pub overruns: u64,
    /// Ticks skipped by re-phasing after overruns (real time).
    pub skipped_ticks: u64,
    /// Lock-step ticks whose command did not come within the timeout.
    pub lockstep_misses: u64,
    /// Wake-up latency percentiles and maximum, µs (`None` in lock-step: simulated clock).
    pub latency_p50_us: Option<f64>,
    /// 99th percentile, µs.
    pub latency_p99_us: Option<f64>,
    /// Largest, µs.
    pub latency_max_us: Option<f64>,
    /// Compute time per tick percentiles and maximum, µs (`None` in lock-step).
    pub compute_p50_us: Option<f64>,
    /// 99th percentile, µs.
    pub compute_p99_us: Option<f64>,
    /// Largest, µs.
    pub compute_max_us: Option<f64>,
}

impl RunTiming {
    /// From the loop's statistics.
    pub fn of(t: &crate::hil::rt::Timing, ticks: u64, lockstep: bool, misses: u64) -> RunTiming {
        let us = |v: u64| (!lockstep).then_some(v as f64 / 1e3);
        RunTiming {
            lockstep,
            ticks,
            overruns: t.overruns,
            skipped_ticks: t.skipped_ticks,
            lockstep_misses: misses,
            latency_p50_us: us(t.latency.value_at_quantile(0.5)),
            latency_p99_us: us(t.latency.value_at_quantile(0.99)),
            latency_max_us: us(t.latency.max()),
            compute_p50_us: us(t.compute.value_at_quantile(0.5)),
            compute_p99_us: us(t.compute.value_at_quantile(0.99)),
            compute_max_us: us(t.compute.max()),
        }
    }

    /// From a recording's manifest figures (`replay --scenario`); a recording does not
    /// keep the lock-step miss count, so `misses` is what the caller knows.
    pub fn of_manifest(
        t: &crate::hil::recording::TimingInfo,
        ticks: u64,
        lockstep: bool,
        misses: u64,
    ) -> RunTiming {
        let us = |v: u64| (!lockstep).then_some(v as f64 / 1e3);
        RunTiming {
            lockstep,
            ticks,
            overruns: t.overruns,
            skipped_ticks: t.skipped_ticks,
            lockstep_misses: misses,
            latency_p50_us: us(t.latency_p50_ns),
            latency_p99_us: us(t.latency_p99_ns),
            latency_max_us: us(t.latency_max_ns),
            compute_p50_us: us(t.compute_p50_ns),
            compute_p99_us: us(t.compute_p99_ns),
            compute_max_us: us(t.compute_max_ns),
        }
    }

    /// Overruns or skipped ticks above `tolerance` (a share of the ticks): a real-time run
    /// whose results may not be faithful. Never for lock-step (its clock is simulated).
    pub fn unfaithful(&self, tolerance: f64) -> bool {
        if self.lockstep {
            return false;
        }
        let n = self.ticks.max(1) as f64;
        self.overruns as f64 / n > tolerance || self.skipped_ticks as f64 / n > tolerance
    }

    /// `787 overruns (3.94 %), 1430 skipped ticks (7.15 %) in 20000 ticks`.
    pub fn describe(&self) -> String {
        let n = self.ticks.max(1) as f64;
        format!(
            "{} overruns ({:.2} %), {} skipped ticks ({:.2} %) in {} ticks",
            self.overruns,
            100.0 * self.overruns as f64 / n,
            self.skipped_ticks,
            100.0 * self.skipped_ticks as f64 / n,
            self.ticks
        )
    }
}

/// Why a verdict is INCONCLUSIVE.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "cause", rename_all = "snake_case")]
pub enum Inconclusive {
    /// Overruns or skipped ticks above the scenario's `realtime_tolerance`.
    NotRealTime {
        /// The figures.
        timing: RunTiming,
        /// The tolerance, % of the ticks.
        tolerance_percent: f64,
    },
    /// The recording is not the whole run (a failed write, e.g. a full disk).
    EvidenceIncomplete {
        /// What failed.
        reason: String,
    },
    /// The speed comes from the bus and no `SpeedCommand` drove it: the plant stood still.
    NoSpeedInput {
        /// What arrived (none, or only 0 m/s).
        reason: String,
    },
}

/// What one scenario's verdict concludes.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// Every criterion passed on a faithful run.
    Pass,
    /// A criterion failed on a faithful run.
    Fail {
        /// The failed criteria.
        failed: Vec<String>,
    },
    /// The run cannot judge the controller: the host or the evidence failed.
    Inconclusive(Inconclusive),
    /// A signal ended the scenario; the rows judge the ticks run so far.
    Aborted {
        /// The signal (`SIGINT`, `SIGTERM`, …).
        signal: String,
        /// Ticks run.
        ticks: u64,
        /// Ticks the scenario has.
        expected: u64,
    },
    /// Lock-step: every criterion passed, but ticks ran without their command.
    LockstepMiss {
        /// Ticks without their command within the timeout.
        misses: u64,
        /// Ticks run.
        ticks: u64,
    },
}

impl Outcome {
    /// The word shown: `PASS`, `FAIL`, `INCONCLUSIVE`, `ABORTED`, `LOCK-STEP MISS`.
    pub fn label(&self) -> &'static str {
        match self {
            Outcome::Pass => "PASS",
            Outcome::Fail { .. } => "FAIL",
            Outcome::Inconclusive(_) => "INCONCLUSIVE",
            Outcome::Aborted { .. } => "ABORTED",
            Outcome::LockstepMiss { .. } => "LOCK-STEP MISS",
        }
    }

    /// Machine-readable (`summary.json`'s `outcome`): `pass`, `fail`, `inconclusive`,
    /// `aborted`, `lockstep_miss`.
    pub fn key(&self) -> &'static str {
        match self {
            Outcome::Pass => "pass",
            Outcome::Fail { .. } => "fail",
            Outcome::Inconclusive(_) => "inconclusive",
            Outcome::Aborted { .. } => "aborted",
            Outcome::LockstepMiss { .. } => "lockstep_miss",
        }
    }

    /// One sentence with the figures (empty for PASS).
    pub fn reason(&self) -> String {
        match self {
            Outcome::Pass => String::new(),
            Outcome::Fail { failed } => format!("criteria failed: {}", failed.join(", ")),
            Outcome::Inconclusive(Inconclusive::NotRealTime {
                timing,
                tolerance_percent,
            }) => format!(
                "the run was not real-time faithful: {} (tolerance {} % of the ticks); \
                 the host, not the controller, may have failed: run again on an idle or \
                 isolated core, or use --lockstep",
                timing.describe(),
                super::criteria::fmt_num(*tolerance_percent)
            ),
            Outcome::Inconclusive(Inconclusive::EvidenceIncomplete { reason }) => {
                format!("the evidence is incomplete: {reason}")
            }
            Outcome::Inconclusive(Inconclusive::NoSpeedInput { reason }) => format!(
                "no speed input: {reason}; send SpeedCommand frames during the run, or give \
                 the scenario a `speed`"
            ),
            Outcome::Aborted {
                signal,
                ticks,
                expected,
            } => format!(
                "{signal} ended the scenario after {ticks} of {expected} ticks; the rows judge those ticks"
            ),
            Outcome::LockstepMiss { misses, ticks } => format!(
                "lock-step: {misses} of {ticks} ticks got no command within the timeout \
                 (every criterion passed, but those ticks ran without their command); \
                 raise --lockstep-timeout or look at the controller's answer time"
            ),
        }
    }

    /// The exit status of `test` for this outcome alone.
    pub fn exit_code(&self) -> u8 {
        match self {
            Outcome::Pass => EXIT_PASS,
            Outcome::Fail { .. } => EXIT_FAIL,
            Outcome::Inconclusive(_) => EXIT_INCONCLUSIVE,
            Outcome::Aborted { .. } => EXIT_ABORTED,
            Outcome::LockstepMiss { .. } => EXIT_LOCKSTEP_MISS,
        }
    }

    /// Rank across scenarios: the highest decides the exit status of a suite.
    fn rank(&self) -> u8 {
        match self {
            Outcome::Pass => 0,
            Outcome::Inconclusive(_) => 1,
            Outcome::LockstepMiss { .. } => 2,
            Outcome::Fail { .. } => 3,
            Outcome::Aborted { .. } => 4,
        }
    }
}

/// `test`: every scenario passed.
pub const EXIT_PASS: u8 = 0;
/// `test`: a criterion failed on a faithful run.
pub const EXIT_FAIL: u8 = 1;
/// `test`: usage or configuration error (nothing judged).
pub const EXIT_USAGE: u8 = 2;
/// `test`: a scenario was INCONCLUSIVE (host not real-time faithful, or evidence incomplete).
pub const EXIT_INCONCLUSIVE: u8 = 3;
/// `test`: a signal ended the suite.
pub const EXIT_ABORTED: u8 = 4;
/// `test`: a lock-step run passed with ticks that missed their command.
pub const EXIT_LOCKSTEP_MISS: u8 = 5;

/// The exit status of a suite: ABORTED > FAIL > LOCK-STEP MISS > INCONCLUSIVE > PASS
/// (a defect found elsewhere is not hidden by a scenario that could not judge).
pub fn suite_exit_code<'a>(outcomes: impl IntoIterator<Item = &'a Outcome>) -> u8 {
    outcomes
        .into_iter()
        .max_by_key(|o| o.rank())
        .map(Outcome::exit_code)
        .unwrap_or(EXIT_PASS)
}

/// Whether a quantity's measurement depends on the loop keeping time (and so on the host
/// in real time, on the controller's answer time in lock-step).
pub fn timing_dependent(q: super::Quantity) -> bool {
    use super::Quantity as Q;
    matches!(q, Q::StaleCommandTime | Q::WatchdogFallbacks | Q::Overruns)
}

impl super::Verdict {
    /// The run's timing figures: a real-time run above the tolerance becomes INCONCLUSIVE,
    /// lock-step misses a LOCK-STEP MISS (unless a criterion failed).
    pub fn set_timing(&mut self, timing: RunTiming) {
        self.timing = Some(timing);
        self.conclude();
    }

    /// The recording is not the whole run (e.g. a write failed): INCONCLUSIVE.
    pub fn set_evidence_incomplete(&mut self, reason: impl Into<String>) {
        let reason = reason.into();
        // A second reason (the verdict files after the recording) adds to the first.
        self.evidence_incomplete = Some(match self.evidence_incomplete.take() {
            Some(first) => format!("{first}; {reason}"),
            None => reason,
        });
        self.conclude();
    }

    /// The plant's `SpeedCommand` counter at the end: a scenario whose speed comes from
    /// the bus and that got no valid one is INCONCLUSIVE (unless a criterion failed).
    pub fn set_speed_commands(&mut self, valid: u64) {
        if self.speed_from_bus && valid == 0 {
            self.set_no_speed_input(format!(
                "the speed comes from the bus, but no valid SpeedCommand arrived in {} ticks: \
                 the plant stood at 0 m/s",
                self.ticks
            ));
        }
    }

    /// The speed from the bus never drove the plant (`reason` says how): INCONCLUSIVE
    /// unless a criterion failed, and a note either way. A later reason replaces an
    /// earlier one (the counter's is the more exact).
    pub fn set_no_speed_input(&mut self, reason: String) {
        if let Some(old) = self.no_speed_input.take() {
            self.notes.retain(|n| *n != old);
        }
        self.notes.push(reason.clone());
        self.no_speed_input = Some(reason);
        self.conclude();
    }

    /// A signal (`"SIGTERM"`) ended the scenario: ABORTED.
    pub fn set_aborted(&mut self, signal: impl Into<String>) {
        self.aborted = Some(signal.into());
        self.conclude();
    }

    /// Derive the outcome and the rows' timing notes from the rows and the run's facts.
    /// Precedence for one scenario: ABORTED, INCONCLUSIVE (evidence), INCONCLUSIVE (not
    /// real-time faithful), FAIL, INCONCLUSIVE (no speed input), LOCK-STEP MISS, PASS.
    /// A failure at standstill is still the controller's; a pass there proves nothing.
    pub(crate) fn conclude(&mut self) {
        let unfaithful = self
            .timing
            .filter(|t| t.unfaithful(self.realtime_tolerance));
        let misses = self.timing.filter(|t| t.lockstep && t.lockstep_misses > 0);
        let note = match (unfaithful, misses) {
            (Some(t), _) => Some(format!(
                "timing-dependent: the run was not real-time faithful ({}), so this result tells of the host as much as of the controller",
                t.describe()
            )),
            (None, Some(t)) => Some(format!(
                "timing-dependent: {} of {} lock-step ticks ran without their command (timeout)",
                t.lockstep_misses, t.ticks
            )),
            _ => None,
        };
        for r in &mut self.rows {
            r.timing_note = note
                .clone()
                .filter(|_| timing_dependent(r.criterion.quantity));
        }
        let failed: Vec<String> = self.failed().iter().map(|s| s.to_string()).collect();
        self.outcome = if let Some(signal) = &self.aborted {
            Outcome::Aborted {
                signal: signal.clone(),
                ticks: self.ticks,
                expected: self.expected_ticks,
            }
        } else if let Some(reason) = &self.evidence_incomplete {
            Outcome::Inconclusive(Inconclusive::EvidenceIncomplete {
                reason: reason.clone(),
            })
        } else if let Some(t) = unfaithful {
            Outcome::Inconclusive(Inconclusive::NotRealTime {
                timing: t,
                tolerance_percent: 100.0 * self.realtime_tolerance,
            })
        } else if !failed.is_empty() {
            Outcome::Fail { failed }
        } else if let Some(reason) = &self.no_speed_input {
            Outcome::Inconclusive(Inconclusive::NoSpeedInput {
                reason: reason.clone(),
            })
        } else if let Some(t) = misses {
            Outcome::LockstepMiss {
                misses: t.lockstep_misses,
                ticks: t.ticks,
            }
        } else {
            Outcome::Pass
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn timing(overruns: u64, skipped: u64) -> RunTiming {
        RunTiming {
            ticks: 20_000,
            overruns,
            skipped_ticks: skipped,
            ..RunTiming::default()
        }
    }

    #[test]
    fn the_threshold_is_the_share_run_warns_at_and_never_applies_to_lockstep() {
        let tol = crate::hil::rt::HEALTH_THRESHOLD;
        assert!(!timing(20, 0).unfaithful(tol)); // exactly 0.1 %: not above
        assert!(timing(21, 0).unfaithful(tol));
        assert!(timing(0, 21).unfaithful(tol));
        assert!(timing(1, 0).unfaithful(0.0));
        assert!(!timing(0, 0).unfaithful(0.0));
        let ls = RunTiming {
            lockstep: true,
            ..timing(20_000, 20_000)
        };
        assert!(!ls.unfaithful(0.0));
    }

    #[test]
    fn suite_exit_status_follows_the_documented_precedence() {
        let pass = Outcome::Pass;
        let fail = Outcome::Fail {
            failed: vec!["x".into()],
        };
        let inc = Outcome::Inconclusive(Inconclusive::EvidenceIncomplete {
            reason: "disk full".into(),
        });
        let ab = Outcome::Aborted {
            signal: "SIGTERM".into(),
            ticks: 1,
            expected: 2,
        };
        let miss = Outcome::LockstepMiss {
            misses: 1,
            ticks: 2,
        };
        assert_eq!(suite_exit_code([&pass, &pass]), 0);
        assert_eq!(suite_exit_code([&pass, &inc]), 3);
        assert_eq!(suite_exit_code([&inc, &miss]), 5);
        assert_eq!(suite_exit_code([&inc, &fail, &miss]), 1);
        assert_eq!(suite_exit_code([&fail, &ab, &pass]), 4);
        assert_eq!(suite_exit_code([]), 0);
    }
}
