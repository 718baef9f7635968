//! Offline runs: one simulation to a CSV time series, and a speed sweep (figs 9–11).

use std::io::Write;
use std::path::Path;

use rayon::prelude::*;
use serde::Serialize;

use crate::integrator::IntegrationParameters;
use crate::lanes::{Lanes, Real};
use crate::model::{LOWER, Model, ModelParams, Outputs, StepInputs, UPPER};
use crate::profile::SpeedProfile;
use crate::stats::{ContactSummary, Running};

/// Write a file through a temporary sibling and rename, so no half-written file is left.
pub fn write_atomically(
    path: &Path,
    body: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    let result = (|| {
        let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
        body(&mut w)?;
        w.flush()?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()
    })();
    match result {
        Ok(()) => std::fs::rename(&tmp, path),
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            Err(e)
        }
    }
}

/// The CSV header of a time series, SI with units in the names.
pub const TIME_SERIES_HEADER: &str = "time_s,position_m,speed_m_per_s,span_index,span_phase,\
collector_disp_m,collector_vel_m_per_s,collector_acc_m_per_s2,\
rail_upper_under_m,rail_lower_under_m,rail_upper_midspan_m,rail_lower_midspan_m,\
brush_upper_pressure_n,brush_lower_pressure_n,contact_lost_upper,contact_lost_lower";

/// One CSV row for `o`.
pub fn write_row(w: &mut dyn Write, o: &Outputs) -> std::io::Result<()> {
    writeln!(
        w,
        "{:.7},{:.6},{:.6},{},{:.6},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.6},{:.6},{},{}",
        o.time,
        o.position,
        o.speed,
        o.span_index,
        o.span_phase,
        o.collector_disp,
        o.collector_vel,
        o.collector_acc,
        o.rail_under[UPPER],
        o.rail_under[LOWER],
        o.rail_midspan[UPPER],
        o.rail_midspan[LOWER],
        o.brush_pressure[UPPER],
        o.brush_pressure[LOWER],
        o.contact_lost(UPPER) as u8,
        o.contact_lost(LOWER) as u8
    )
}

/// What a single run reports at the end.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RunSummary {
    /// Steps taken.
    pub steps: u64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Spans entered.
    pub spans_entered: u64,
    /// Mean collector displacement, m.
    pub collector_dc_m: f64,
    /// Half peak-to-peak collector displacement, m.
    pub collector_osc_m: f64,
    /// Mean of the collector displacement relative to the midpoint between the rails under it, m.
    pub collector_rel_dc_m: f64,
    /// Mean rail displacement under the collector, m (upper, lower).
    pub rail_under_dc_m: [f64; 2],
    /// Upper brush contact pressure.
    pub brush_upper: ContactSummary,
    /// Lower brush contact pressure.
    pub brush_lower: ContactSummary,
}

fn simulate_n<const N: usize>(
    params: &ModelParams,
    integration: IntegrationParameters,
    profile: &SpeedProfile,
    duration: f64,
    mut sink: Option<&mut dyn Write>,
) -> std::io::Result<RunSummary> {
    let mut model = Model::<N>::new(params.clone(), integration);
    let steps = (duration / integration.dt).round() as u64;
    let mut stats = [Running::default(); 2];
    let (mut yc, mut rel) = (Running::default(), Running::default());
    let mut under = [Running::default(); 2];
    let mut spans = 0;
    if let Some(w) = sink.as_deref_mut() {
        writeln!(w, "{TIME_SERIES_HEADER}")?;
        write_row(w, model.outputs())?;
    }
    for k in 0..steps {
        let t = k as f64 * integration.dt;
        model.step(&StepInputs::passive(profile.speed_at(t)));
        let o = model.outputs();
        stats[UPPER].push(o.brush_pressure[UPPER]);
        stats[LOWER].push(o.brush_pressure[LOWER]);
        spans += o.span_entered as u64;
        yc.push(o.collector_disp);
        rel.push(o.collector_disp - 0.5 * (o.rail_under[UPPER] + o.rail_under[LOWER]));
        under[UPPER].push(o.rail_under[UPPER]);
        under[LOWER].push(o.rail_under[LOWER]);
        if let Some(w) = sink.as_deref_mut() {
            write_row(w, o)?;
        }
    }
    Ok(RunSummary {
        steps,
        duration_s: steps as f64 * integration.dt,
        spans_entered: spans,
        collector_dc_m: yc.mean(),
        collector_osc_m: yc.half_range(),
        collector_rel_dc_m: rel.mean(),
        rail_under_dc_m: [under[UPPER].mean(), under[LOWER].mean()],
        brush_upper: stats[UPPER].contact_summary(),
        brush_lower: stats[LOWER].contact_summary(),
    })
}

/// Run one simulation through `profile` for `duration` s, writing every step to `sink` as CSV.
pub fn simulate(
    params: &ModelParams,
    integration: IntegrationParameters,
    profile: &SpeedProfile,
    duration: f64,
    sink: Option<&mut dyn Write>,
) -> std::io::Result<RunSummary> {
    crate::dispatch_modes!(
        params.modes,
        simulate_n(params, integration, profile, duration, sink)
    )
}

/// Result of one constant-speed run of a sweep: amplitudes over the final window.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct SweepPoint {
    /// Vehicle speed, m/s.
    pub speed: f64,
    /// Collector displacement: half peak-to-peak, m.
    pub collector_osc: f64,
    /// Collector displacement: mean, m.
    pub collector_dc: f64,
    /// Collector acceleration: half peak-to-peak, m/s².
    pub collector_acc_osc: f64,
    /// Upper rail midspan displacement: half peak-to-peak, m.
    pub rail_midspan_osc: [f64; 2],
    /// Rail midspan displacement: mean, m.
    pub rail_midspan_dc: [f64; 2],
    /// Smallest brush pressure in the window, N (upper, lower).
    pub brush_min: [f64; 2],
    /// Share of the window with contact lost at either brush, %.
    pub contact_lost_percent: f64,
}

/// Simulate `duration` s at constant `speed`, measuring over the last `window` s.
pub fn sweep_point(
    params: &ModelParams,
    integration: IntegrationParameters,
    speed: f64,
    duration: f64,
    window: f64,
) -> SweepPoint {
    crate::dispatch_modes!(
        params.modes,
        sweep_point_n(params, integration, speed, duration, window)
    )
}

/// Min, max and sum of one quantity over a sweep's final window.
#[derive(Clone, Copy, Debug)]
struct MinMaxSum<T: Real> {
    min: T,
    max: T,
    sum: T,
}

impl<T: Real> MinMaxSum<T> {
    fn empty() -> MinMaxSum<T> {
        MinMaxSum {
            min: T::from(f64::INFINITY),
            max: T::from(f64::NEG_INFINITY),
            sum: T::zero(),
        }
    }

    #[inline(always)]
    fn push(&mut self, x: T) {
        self.min = self.min.zip_with(x, f64::min);
        self.max = self.max.zip_with(x, f64::max);
        self.sum += x;
    }
}

impl<const L: usize> MinMaxSum<Lanes<L>> {
    fn lane(&self, l: usize) -> MinMaxSum<f64> {
        MinMaxSum {
            min: self.min.0[l],
            max: self.max.0[l],
            sum: self.sum.0[l],
        }
    }
}

impl MinMaxSum<f64> {
    fn half_range(&self) -> f64 {
        0.5 * (self.max - self.min)
    }
}

/// What a sweep measures over the final window of one speed's run (`T = Lanes`: of several).
///
/// Shared by the scalar and the batched sweep, so both give the same bits.
#[derive(Clone, Copy, Debug)]
pub struct SweepWindow<T: Real = f64> {
    n: u64,
    collector: MinMaxSum<T>,
    acc: MinMaxSum<T>,
    midspan: [MinMaxSum<T>; 2],
    brush_min: [T; 2],
    /// Steps with contact lost at either brush (a count; exact in f64 to 2⁵³).
    lost: T,
}

impl<T: Real> Default for SweepWindow<T> {
    fn default() -> Self {
        SweepWindow {
            n: 0,
            collector: MinMaxSum::empty(),
            acc: MinMaxSum::empty(),
            midspan: [MinMaxSum::empty(); 2],
            brush_min: [T::from(f64::INFINITY); 2],
            lost: T::zero(),
        }
    }
}

impl<T: Real> SweepWindow<T> {
    /// Add one step's collector displacement and acceleration, rail midspans, brush pressures.
    #[inline(always)]
    pub fn push(&mut self, collector: T, acc: T, midspan: [T; 2], pressure: [T; 2]) {
        self.n += 1;
        self.collector.push(collector);
        self.acc.push(acc);
        for i in 0..2 {
            self.midspan[i].push(midspan[i]);
            self.brush_min[i] = self.brush_min[i].zip_with(pressure[i], f64::min);
        }
        self.lost += pressure[UPPER].zip_with(pressure[LOWER], |upper, lower| {
            f64::from(u8::from(upper <= 0.0 || lower <= 0.0))
        });
    }
}

impl<const L: usize> SweepWindow<Lanes<L>> {
    /// The window of lane `l`.
    pub fn lane(&self, l: usize) -> SweepWindow {
        SweepWindow {
            n: self.n,
            collector: self.collector.lane(l),
            acc: self.acc.lane(l),
            midspan: [self.midspan[0].lane(l), self.midspan[1].lane(l)],
            brush_min: [self.brush_min[0].0[l], self.brush_min[1].0[l]],
            lost: self.lost.0[l],
        }
    }
}

impl SweepWindow {
    /// The sweep point at `speed`.
    pub fn point(&self, speed: f64) -> SweepPoint {
        let n = self.n.max(1) as f64;
        SweepPoint {
            speed,
            collector_osc: self.collector.half_range(),
            collector_dc: self.collector.sum / n,
            collector_acc_osc: self.acc.half_range(),
            rail_midspan_osc: [self.midspan[0].half_range(), self.midspan[1].half_range()],
            rail_midspan_dc: [self.midspan[0].sum / n, self.midspan[1].sum / n],
            brush_min: self.brush_min,
            contact_lost_percent: 100.0 * self.lost / n,
        }
    }
}

/// Steps of a sweep run and the first step inside the final window.
pub fn sweep_steps(integration: IntegrationParameters, duration: f64, window: f64) -> (u64, u64) {
    let steps = (duration / integration.dt).round() as u64;
    (
        steps,
        steps.saturating_sub((window / integration.dt).round() as u64),
    )
}

fn sweep_point_n<const N: usize>(
    params: &ModelParams,
    integration: IntegrationParameters,
    speed: f64,
    duration: f64,
    window: f64,
) -> SweepPoint {
    let mut model = Model::<N>::new(params.clone(), integration);
    let (steps, first_measured) = sweep_steps(integration, duration, window);
    let inputs = StepInputs::passive(speed);
    let mut w = SweepWindow::default();
    for k in 0..steps {
        model.step(&inputs);
        if k >= first_measured {
            let o = model.outputs();
            w.push(
                o.collector_disp,
                o.collector_acc,
                o.rail_midspan,
                o.brush_pressure,
            );
        }
    }
    w.point(speed)
}

/// Run a sweep over `speeds` in parallel; `progress` is called once per finished speed.
pub fn sweep(
    params: &ModelParams,
    integration: IntegrationParameters,
    speeds: &[f64],
    duration: f64,
    window: f64,
    progress: &(dyn Fn() + Sync),
) -> Vec<SweepPoint> {
    if !crate::batch::fits(params, integration, speeds) {
        return speeds
            .par_iter()
            .map(|&v| {
                let p = sweep_point(params, integration, v, duration, window);
                progress();
                p
            })
            .collect();
    }
    speeds
        .par_chunks(crate::batch::LANES)
        .flat_map_iter(|chunk| {
            let points = crate::batch::sweep_chunk(params, integration, chunk, duration, window);
            chunk.iter().for_each(|_| progress());
            points
        })
        .collect()
}

/// Column names of a sweep CSV in the report's units.
pub const SWEEP_HEADER_REPORT: &str = "speed_mph,collector_osc_in,collector_dc_in,collector_acc_osc_g,\
rail_upper_midspan_osc_in,rail_lower_midspan_osc_in,rail_upper_midspan_dc_in,rail_lower_midspan_dc_in,\
brush_upper_min_lbf,brush_lower_min_lbf,contact_lost_pct";

/// Column names of a sweep CSV in SI.
pub const SWEEP_HEADER_SI: &str = "speed_m_per_s,collector_osc_m,collector_dc_m,collector_acc_osc_m_per_s2,\
rail_upper_midspan_osc_m,rail_lower_midspan_osc_m,rail_upper_midspan_dc_m,rail_lower_midspan_dc_m,\
brush_upper_min_n,brush_lower_min_n,contact_lost_pct";

/// Write sweep points as CSV, in report units (`si = false`) or SI.
pub fn write_sweep_csv(w: &mut dyn Write, points: &[SweepPoint], si: bool) -> std::io::Result<()> {
    use crate::units::{G, INCH, LBF, MPH};
    let (lv, ll, la, lf) = if si {
        (1.0, 1.0, 1.0, 1.0)
    } else {
        (MPH, INCH, G, LBF)
    };
    writeln!(
        w,
        "{}",
        if si {
            SWEEP_HEADER_SI
        } else {
            SWEEP_HEADER_REPORT
        }
    )?;
    for p in points {
        writeln!(
            w,
            "{:.4},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.4},{:.4},{:.3}",
            p.speed / lv,
            p.collector_osc / ll,
            p.collector_dc / ll,
            p.collector_acc_osc / la,
            p.rail_midspan_osc[0] / ll,
            p.rail_midspan_osc[1] / ll,
            p.rail_midspan_dc[0] / ll,
            p.rail_midspan_dc[1] / ll,
            p.brush_min[0] / lf,
            p.brush_min[1] / lf,
            p.contact_lost_percent
        )?;
    }
    Ok(())
}
