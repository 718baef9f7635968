//! The report's analytic results for a parameter set (sections 2 and 5, eqs 5–7, 23–28).
//!
//! Linear-system quantities (coupled frequencies, RK4 stability) come from the
//! model's own right-hand side, linearised column by column, so the analysis and
//! the simulation cannot disagree about the equations.

use std::f64::consts::PI;

use serde::Serialize;

use crate::model::{LOWER, ModelParams, UPPER, frozen_frequencies};
use crate::units::{to_inch, to_mph};

/// A mode's frequency range over the span and the speed band it maps to (eqs 27–28).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SpeedBand {
    /// What mode this is: `collector`, `upper rail`, `lower rail`.
    pub mode: String,
    /// Frequency with the collector at a support, rad/s.
    pub omega_end: f64,
    /// Frequency with the collector at midspan, rad/s.
    pub omega_mid: f64,
    /// SpeedBand of resonant speeds `v = λℓ/π`, mph (low, high).
    pub speed_mph: (f64, f64),
}

/// Mathieu form of one rail's equation (eqs 24–26).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Mathieu {
    /// Which rail.
    pub rail: String,
    /// `a` at the highest speed considered.
    pub a_at_max_speed: f64,
    /// The highest speed considered, mph.
    pub max_speed_mph: f64,
    /// Speeds (mph) where `a = n²`, n = 1, 2, 3 (the principal instability tongues).
    pub speed_a_n_squared_mph: Vec<f64>,
    /// `(speed mph, a, b)` samples.
    pub samples: Vec<(f64, f64, f64)>,
}

/// The tuned collector of section 2 (eqs 5–7).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct TunedBrush {
    /// Nominal speed `v0`, mph.
    pub nominal_speed_mph: f64,
    /// Brush mass that holds contact force constant at `v0` (eq 5), kg.
    pub brush_mass_kg: f64,
    /// Same in the report's unit, lb·s²/in.
    pub brush_mass_lb_s2_per_in: f64,
    /// Whether eq 6 holds (`ω0² > 2K/M_c`), i.e. the mass is physical (positive).
    pub eq6_holds: bool,
    /// Half rail sag amplitude `A` used in eq 7, in.
    pub half_sag_in: f64,
    /// `(speed mph, contact-force fluctuation amplitude N)` from eq 7.
    pub fluctuation: Vec<(f64, f64)>,
}

/// Everything `analyze` reports.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct Analysis {
    /// `ω_c1`, `ω_c2` = sqrt(K_i/M_c), rad/s.
    pub omega_c: [f64; 2],
    /// Collector damping ratios `ξ_c1`, `ξ_c2`.
    pub xi_c: [f64; 2],
    /// Collector natural frequency at the span ends, sqrt((K1+K2)/M_c), rad/s.
    pub collector_frequency_span_end: f64,
    /// Coupled undamped frequencies at midspan (eq 27), rad/s ascending.
    pub eigenvalues_midspan: Vec<f64>,
    /// The same at the span ends, rad/s ascending.
    pub eigenvalues_span_end: Vec<f64>,
    /// Resonant speed bands (eq 28).
    pub bands: Vec<SpeedBand>,
    /// Mathieu `a`, `b` per rail.
    pub mathieu: Vec<Mathieu>,
    /// Static first-mode sag of each rail at midspan, in.
    pub rail_sag_in: [f64; 2],
    /// Tuned brush of section 2.
    pub tuned_brush: TunedBrush,
}

/// Speed (m/s) at which the span passing frequency `πv/ℓ` equals `omega`.
pub fn speed_for(omega: f64, span: f64) -> f64 {
    omega * span / PI
}

/// Compute the report's analytic results; `max_speed` and `nominal_speed` in m/s.
pub fn analyze(p: &ModelParams, max_speed: f64, nominal_speed: f64) -> Analysis {
    let omega_c = [p.omega_c(UPPER), p.omega_c(LOWER)];
    let xi_c = [p.xi_c(UPPER), p.xi_c(LOWER)];
    let k_sum = p.brushes[0].spring_rate + p.brushes[1].spring_rate;
    let collector_end = (k_sum / p.collector_mass).sqrt();
    let mid = frozen_frequencies(p, 0.5);
    let end = frozen_frequencies(p, 0.0);

    // At the supports the equations decouple, so the end frequencies carry labels;
    // pair them with the midspan frequencies in ascending order.
    let mut labelled = [
        ("collector", collector_end),
        ("upper rail", p.rails[UPPER].omega1),
        ("lower rail", p.rails[LOWER].omega1),
    ];
    labelled.sort_by(|a, b| a.1.total_cmp(&b.1));
    let mut mids = mid.clone();
    // Identical rails: the report treats their two midspan roots as one repeated
    // root (λ2 = λ3); we use their mean, which is what the report's 102.7 rad/s is.
    let rails_identical = p.rails[0] == p.rails[1] && p.brushes[0] == p.brushes[1];
    if rails_identical && mids.len() == 3 {
        let ri: Vec<usize> = (0..3).filter(|&k| labelled[k].0 != "collector").collect();
        let mean = 0.5 * (mids[ri[0]] + mids[ri[1]]);
        mids[ri[0]] = mean;
        mids[ri[1]] = mean;
    }
    let bands = labelled
        .iter()
        .zip(&mids)
        .map(|(&(mode, w_end), &w_mid)| {
            let (lo, hi) = if w_end < w_mid {
                (w_end, w_mid)
            } else {
                (w_mid, w_end)
            };
            SpeedBand {
                mode: mode.to_string(),
                omega_end: w_end,
                omega_mid: w_mid,
                speed_mph: (to_mph(speed_for(lo, p.span)), to_mph(speed_for(hi, p.span))),
            }
        })
        .collect();

    let mathieu = [UPPER, LOWER]
        .iter()
        .map(|&i| {
            let r = p.rails[i];
            let kr = p.brushes[i].spring_rate / (r.mass_per_length * p.span);
            let a_of = |v: f64| {
                let w = PI * v / p.span;
                ((r.omega1 * r.omega1 + kr) / (w * w), -kr / (w * w))
            };
            let v_a1 = speed_for((r.omega1 * r.omega1 + kr).sqrt(), p.span);
            let samples = (1..=30)
                .map(|k| {
                    let v = max_speed * k as f64 / 30.0;
                    let (a, b) = a_of(v);
                    (to_mph(v), a, b)
                })
                .collect();
            Mathieu {
                rail: if i == UPPER { "upper" } else { "lower" }.to_string(),
                a_at_max_speed: a_of(max_speed).0,
                max_speed_mph: to_mph(max_speed),
                speed_a_n_squared_mph: (1..=3).map(|n| to_mph(v_a1 / n as f64)).collect(),
                samples,
            }
        })
        .collect();

    let rail_sag = [p.sag_amplitude(UPPER, 1), p.sag_amplitude(LOWER, 1)];
    Analysis {
        omega_c,
        xi_c,
        collector_frequency_span_end: collector_end,
        eigenvalues_midspan: mid,
        eigenvalues_span_end: end,
        bands,
        mathieu,
        rail_sag_in: [to_inch(rail_sag[0]), to_inch(rail_sag[1])],
        tuned_brush: tuned_brush(p, nominal_speed, max_speed, rail_sag[LOWER] / 2.0),
    }
}

/// Eq 5: brush mass that cancels the contact-force fluctuation at `nominal_speed` (m/s).
pub fn tuned_brush_mass(k: f64, mc: f64, span: f64, nominal_speed: f64) -> f64 {
    let w0 = 2.0 * PI * nominal_speed / span;
    -k * mc / (2.0 * k - w0 * w0 * mc)
}

/// Eq 4: contact-force fluctuation amplitude (N) at `speed` for brush mass `mb`, half sag `a`.
pub fn contact_fluctuation_eq4(k: f64, mc: f64, mb: f64, span: f64, a: f64, speed: f64) -> f64 {
    let w = 2.0 * PI * speed / span;
    k * w * w * mc * a / (2.0 * k - w * w * mc) + mb * w * w * a
}

/// Eq 7: the same with the tuned mass of eq 5 substituted.
pub fn contact_fluctuation_eq7(
    k: f64,
    mc: f64,
    span: f64,
    a: f64,
    speed: f64,
    nominal: f64,
) -> f64 {
    let w = 2.0 * PI * speed / span;
    let w0 = 2.0 * PI * nominal / span;
    let wc2 = 2.0 * k / mc;
    (w * w - w0 * w0) / ((wc2 - w * w) * (wc2 - w0 * w0)) * wc2 * w * w * mc * a / 2.0
}

fn tuned_brush(p: &ModelParams, nominal: f64, max_speed: f64, half_sag: f64) -> TunedBrush {
    let k = p.brushes[UPPER].spring_rate;
    let mc = p.collector_mass;
    let w0 = 2.0 * PI * nominal / p.span;
    let mb = tuned_brush_mass(k, mc, p.span, nominal);
    TunedBrush {
        nominal_speed_mph: to_mph(nominal),
        brush_mass_kg: mb,
        brush_mass_lb_s2_per_in: mb * crate::units::INCH / crate::units::LBF,
        eq6_holds: w0 * w0 > 2.0 * k / mc,
        half_sag_in: to_inch(half_sag),
        fluctuation: (1..=12)
            .map(|j| {
                let v = max_speed * j as f64 / 12.0;
                (
                    to_mph(v),
                    contact_fluctuation_eq7(k, mc, p.span, half_sag, v, nominal).abs(),
                )
            })
            .collect(),
    }
}

impl std::fmt::Display for Analysis {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "Collector (eq 20)")?;
        writeln!(
            f,
            "  ω_c1, ω_c2 = sqrt(K/Mc)           {:8.2} {:8.2} rad/s",
            self.omega_c[0], self.omega_c[1]
        )?;
        writeln!(
            f,
            "  ξ_c1, ξ_c2                        {:8.3} {:8.3}",
            self.xi_c[0], self.xi_c[1]
        )?;
        writeln!(
            f,
            "  natural frequency at span ends    {:8.2} rad/s",
            self.collector_frequency_span_end
        )?;
        writeln!(f, "Coupled eigenvalues, first mode (eq 27)")?;
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.2}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        writeln!(
            f,
            "  at midspan                        {} rad/s",
            list(&self.eigenvalues_midspan)
        )?;
        writeln!(
            f,
            "  at span ends                      {} rad/s",
            list(&self.eigenvalues_span_end)
        )?;
        writeln!(f, "Resonant speed bands (eq 28)")?;
        for b in &self.bands {
            writeln!(
                f,
                "  {:<11} {:7.2} – {:7.2} rad/s   {:6.1} – {:6.1} mph",
                b.mode,
                b.omega_end.min(b.omega_mid),
                b.omega_end.max(b.omega_mid),
                b.speed_mph.0,
                b.speed_mph.1
            )?;
        }
        writeln!(
            f,
            "Mathieu form (eqs 24–26), a = (ω_i1² + K_i/(ρ_i a_i ℓ))/ω², ω = πv/ℓ"
        )?;
        for m in &self.mathieu {
            let s = m
                .speed_a_n_squared_mph
                .iter()
                .map(|x| format!("{x:.1}"))
                .collect::<Vec<_>>()
                .join(", ");
            writeln!(
                f,
                "  {} rail: {:.3} < a < ∞ for 0–{:.0} mph; a = 1, 4, 9 at {} mph",
                m.rail, m.a_at_max_speed, m.max_speed_mph, s
            )?;
        }
        writeln!(
            f,
            "Rail static sag at midspan (first mode, eq 11): {:.4} in upper, {:.4} in lower",
            self.rail_sag_in[0], self.rail_sag_in[1]
        )?;
        let t = &self.tuned_brush;
        writeln!(
            f,
            "Tuned brush (eqs 5–7), nominal speed {:.0} mph",
            t.nominal_speed_mph
        )?;
        writeln!(
            f,
            "  brush mass m_b = {:.4} kg ({:.5} lb·s²/in); eq 6 {}",
            t.brush_mass_kg,
            t.brush_mass_lb_s2_per_in,
            if t.eq6_holds {
                "holds (physical)"
            } else {
                "fails: no positive brush mass tunes this speed"
            }
        )?;
        writeln!(
            f,
            "  contact-force fluctuation with A = {:.4} in (eq 7):",
            t.half_sag_in
        )?;
        for (v, df) in &t.fluctuation {
            writeln!(f, "    {v:6.1} mph  ±{df:9.2} N")?;
        }
        Ok(())
    }
}
