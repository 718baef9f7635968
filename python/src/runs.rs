//! The runs: analyze, simulate, sweep, study, compare_rails, monte_carlo (and its parts
//! for a cluster: samples over some speeds and seeds, joined into bands). Each returns
//! what the command line computes, with the CSV text the command line writes.

use std::sync::Arc;

use numpy::PyArray1;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use collector_hil::config::Config as Cfg;
use collector_hil::model::SpeedProfile;
use collector_hil::model::rail::IrregularitySpec;
use collector_hil::model::rail::irregularity::Band;
use collector_hil::offline::rail_setup::{self, WindowOptions};
use collector_hil::offline::rails::{self, MonteCarloSample, RailCase};
use collector_hil::offline::{analysis, simulate as sim, study as st, sweep as sw};
use collector_hil::units::{Duration, Length, Sign, Speed};

use crate::config::Config;
use crate::{error, run_detached};

/// A speed with its unit (`"300 mph"`), greater than zero; `what` names the keyword.
fn speed(s: &str, what: &str) -> PyResult<f64> {
    Speed::parse_signed(s, Sign::Positive)
        .map(Speed::si)
        .map_err(|e| error(format!("{what}: {e}")))
}

fn duration(s: &str, what: &str) -> PyResult<f64> {
    Duration::parse_signed(s, Sign::Positive)
        .map(Duration::si)
        .map_err(|e| error(format!("{what}: {e}")))
}

fn length(s: &str, what: &str, sign: Sign) -> PyResult<f64> {
    Length::parse_signed(s, sign)
        .map(Length::si)
        .map_err(|e| error(format!("{what}: {e}")))
}

/// The config's window model for an offline run; heave from the bus needs the loop.
fn offline_rail(cfg: &Cfg) -> Result<Option<&collector_hil::model::rail::RailSetup>, String> {
    match &cfg.rail_model {
        Some(r) if r.heave_from_bus => Err(format!(
            "{}: rail_model.heave_from_bus = true: heave from VehicleMotion frames needs the \
             real-time loop (run/test); offline, give rail_model.heave_profile",
            cfg.source.display()
        )),
        r => Ok(r.as_ref()),
    }
}

/// CSV text as columns: numbers as float64 arrays, other columns (case names) as lists.
fn columns<'py>(py: Python<'py>, csv: &str) -> PyResult<Bound<'py, PyDict>> {
    let mut lines = csv.lines();
    let names: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let mut cells: Vec<Vec<&str>> = vec![Vec::new(); names.len()];
    for line in lines {
        for (c, v) in cells.iter_mut().zip(line.split(',')) {
            c.push(v);
        }
    }
    let out = PyDict::new(py);
    for (name, col) in names.iter().zip(cells) {
        match col
            .iter()
            .map(|v| v.parse::<f64>())
            .collect::<Result<Vec<f64>, _>>()
        {
            Ok(nums) => out.set_item(name, PyArray1::from_vec(py, nums))?,
            Err(_) => out.set_item(name, PyList::new(py, col)?)?,
        }
    }
    Ok(out)
}

fn to_csv(f: impl FnOnce(&mut Vec<u8>) -> std::io::Result<()>) -> Result<String, String> {
    let mut buf = Vec::new();
    f(&mut buf).map_err(|e| e.to_string())?;
    String::from_utf8(buf).map_err(|e| e.to_string())
}

/// `analyze`: the report's closed-form analysis, as the command line's `--json`.
#[pyfunction]
#[pyo3(signature = (config, max_speed = "300 mph", nominal_speed = "300 mph"))]
fn analyze(config: &Config, max_speed: &str, nominal_speed: &str) -> PyResult<String> {
    let (max, nominal) = (
        speed(max_speed, "max_speed")?,
        speed(nominal_speed, "nominal_speed")?,
    );
    let a = analysis::analyze(&config.inner.model, max, nominal);
    serde_json::to_string(&a).map_err(error)
}

/// `simulate`: the time series as the command line's CSV (columns, and the text).
#[pyfunction]
#[pyo3(signature = (config, speed = None, profile = None, duration = None))]
fn simulate<'py>(
    py: Python<'py>,
    config: &Config,
    speed: Option<&str>,
    profile: Option<std::path::PathBuf>,
    duration: Option<&str>,
) -> PyResult<(Bound<'py, PyDict>, String)> {
    let cfg = config.inner.clone();
    let from_call = speed.is_some() || profile.is_some();
    let (prof, profile_len) = match (speed, profile) {
        (Some(s), _) => (SpeedProfile::constant(self::speed(s, "speed")?), None),
        (None, Some(p)) => {
            let prof = collector_hil::config::load_profile(&p).map_err(error)?;
            let len = prof.end_time();
            (prof, Some(len))
        }
        (None, None) => match &cfg.run.speed {
            collector_hil::config::RunSpeed::Constant(v) => (SpeedProfile::constant(*v), None),
            collector_hil::config::RunSpeed::Profile(p) => {
                let prof = collector_hil::config::load_profile(p).map_err(error)?;
                let len = prof.end_time();
                (prof, Some(len))
            }
        },
    };
    let config_duration = if from_call { None } else { cfg.run.duration };
    let dur = match duration {
        Some(d) => self::duration(d, "duration")?,
        None => config_duration
            .or(profile_len)
            .or(cfg.run.duration)
            .unwrap_or(10.0),
    };
    let csv = run_detached(py, move || {
        let setup = offline_rail(&cfg)?;
        to_csv(|w| match setup {
            None => sim::simulate(&cfg.model, cfg.integration, &prof, dur, Some(w)).map(|_| ()),
            Some(s) => sim::simulate_window(&cfg.model, cfg.integration, s, &prof, dur, Some(w))
                .map(|_| ())
                .map_err(|e| match e {
                    sim::WindowRunError::Io(e) => e,
                    e => std::io::Error::other(format!(
                        "[rail_model] in {}: {e}",
                        cfg.source.display()
                    )),
                }),
        })
    })?;
    Ok((columns(py, &csv)?, csv))
}

/// `sweep` over the config's `[sweep]` grid: the points (JSON, full precision) and CSV.
#[pyfunction]
#[pyo3(signature = (config, si = false))]
fn sweep(py: Python<'_>, config: &Config, si: bool) -> PyResult<(String, String)> {
    let cfg = config.inner.clone();
    run_detached(py, move || {
        let g = cfg.sweep;
        let points = sweep_points(&cfg, &g.speeds(), g.duration, g.window)?;
        let csv = to_csv(|w| sw::write_sweep_csv(w, &points, si))?;
        Ok((
            serde_json::to_string(&points).map_err(|e| e.to_string())?,
            csv,
        ))
    })
}

fn sweep_points(
    cfg: &Cfg,
    speeds: &[f64],
    duration: f64,
    window: f64,
) -> Result<Vec<collector_hil::offline::window::SweepPoint>, String> {
    Ok(match offline_rail(cfg)? {
        None => sw::sweep(
            &cfg.model,
            cfg.integration,
            speeds,
            duration,
            window,
            &|| {},
        ),
        Some(setup) => sw::sweep_window(
            &cfg.model,
            cfg.integration,
            setup,
            speeds,
            duration,
            window,
            &|| {},
        )
        .map_err(|e| format!("[rail_model] in {}: {e}", cfg.source.display()))?,
    })
}

/// `study`: each parameter's values (all four parameters unless named), one sweep each;
/// the rows as the command line's study.csv (columns, and the text).
#[pyfunction]
#[pyo3(signature = (config, parameter = None))]
fn study<'py>(
    py: Python<'py>,
    config: &Config,
    parameter: Option<&str>,
) -> PyResult<(Bound<'py, PyDict>, String)> {
    let params = match parameter {
        None => st::Parameter::ALL.to_vec(),
        Some(p) => vec![st::Parameter::parse(p).ok_or_else(|| {
            error(format!(
                "parameter `{p}`: expected one of {}",
                st::Parameter::NAMES
            ))
        })?],
    };
    let cfg = config.inner.clone();
    let csv = run_detached(py, move || {
        let g = cfg.sweep;
        let mut rows = Vec::new();
        for &param in &params {
            for &value in param.values() {
                let mut o = cfg.origin.overrides.to_vec();
                o.push(param.override_for(value));
                let c = Cfg::parse_with_overrides(&cfg.origin.text, &cfg.source, &o)
                    .map_err(|e| e.to_string())?;
                let points = sweep_points(&c, &g.speeds(), g.duration, g.window)?;
                rows.push(st::StudyRow::new(param, value, &c.model, &points, g.to));
            }
        }
        to_csv(|w| st::write_csv(w, &rows))
    })?;
    Ok((columns(py, &csv)?, csv))
}

/// The grid and window keywords of compare_rails and monte_carlo.
struct RailRun {
    cases: Vec<RailCase>,
    speeds: Vec<f64>,
    duration: f64,
    window: f64,
}

#[allow(clippy::too_many_arguments)]
fn rail_run(
    cfg: &Cfg,
    cases: Vec<String>,
    from: &str,
    to: &str,
    step: Option<&str>,
    default_step: f64,
    speeds: Option<Vec<f64>>,
    duration: &str,
    window: &str,
    behind: Option<usize>,
    ahead: Option<usize>,
    elements_per_span: Option<usize>,
    joint_every: Option<usize>,
    spacing: Option<&str>,
) -> PyResult<RailRun> {
    let (d, w) = (
        self::duration(duration, "duration")?,
        self::duration(window, "window")?,
    );
    let step = match step {
        Some(s) => speed(s, "step")?,
        None => default_step,
    };
    let grid = rail_setup::rail_speeds(speed(from, "from")?, speed(to, "to")?, step, d, w)
        .map_err(error)?;
    let speeds = match speeds {
        // A part of the grid (a cluster's job): each must be on it, so that its rows are
        // the whole run's.
        Some(v) => {
            if let Some(x) = v
                .iter()
                .find(|x| !grid.iter().any(|g| g.to_bits() == x.to_bits()))
            {
                return Err(error(format!(
                    "speeds: {x} m/s is not on the grid from..to by step (rail_speeds gives it)"
                )));
            }
            v
        }
        None => grid,
    };
    let opts = WindowOptions {
        behind,
        ahead,
        elements_per_span,
        joint_every,
        spacing: spacing
            .map(|s| length(s, "spacing", Sign::Positive))
            .transpose()?,
    };
    let names: Vec<&str> = cases.iter().map(String::as_str).collect();
    let cases = rail_setup::cases(
        &cfg.model,
        cfg.rail_model.as_ref().map(|s| &s.window),
        &opts,
        &names,
    )
    .map_err(error)?;
    Ok(RailRun {
        cases,
        speeds,
        duration: d,
        window: w,
    })
}

/// The grid of compare_rails (default step 2.5 mph) or monte_carlo (10 mph), m/s.
#[pyfunction]
#[pyo3(signature = (from_ = "5 mph", to = "300 mph", step = None, duration = "10 s", window = "2 s", monte_carlo = false))]
fn rail_speeds(
    from_: &str,
    to: &str,
    step: Option<&str>,
    duration: &str,
    window: &str,
    monte_carlo: bool,
) -> PyResult<Vec<f64>> {
    let step = match step {
        Some(s) => speed(s, "step")?,
        None if monte_carlo => rail_setup::MONTE_CARLO_STEP,
        None => rail_setup::COMPARE_STEP,
    };
    rail_setup::rail_speeds(
        speed(from_, "from")?,
        speed(to, "to")?,
        step,
        self::duration(duration, "duration")?,
        self::duration(window, "window")?,
    )
    .map_err(error)
}

/// `compare-rails`: every case over the grid; the points (JSON) and compare.csv's text.
#[pyfunction]
#[pyo3(signature = (config, cases = None, from_ = "5 mph", to = "300 mph", step = None,
    duration = "10 s", window = "2 s", behind = None, ahead = None, elements_per_span = None,
    joint_every = None, spacing = None))]
#[allow(clippy::too_many_arguments)]
fn compare_rails(
    py: Python<'_>,
    config: &Config,
    cases: Option<Vec<String>>,
    from_: &str,
    to: &str,
    step: Option<&str>,
    duration: &str,
    window: &str,
    behind: Option<usize>,
    ahead: Option<usize>,
    elements_per_span: Option<usize>,
    joint_every: Option<usize>,
    spacing: Option<&str>,
) -> PyResult<(String, String)> {
    let cfg = config.inner.clone();
    let cases = cases.unwrap_or_else(|| rail_setup::CASE_NAMES.map(String::from).to_vec());
    let r = rail_run(
        &cfg,
        cases,
        from_,
        to,
        step,
        rail_setup::COMPARE_STEP,
        None,
        duration,
        window,
        behind,
        ahead,
        elements_per_span,
        joint_every,
        spacing,
    )?;
    run_detached(py, move || {
        let p = rails::compare(
            &cfg.model,
            cfg.integration,
            &r.cases,
            &r.speeds,
            r.duration,
            r.window,
            &|| {},
        )
        .map_err(|e| e.to_string())?;
        let csv = to_csv(|w| rails::write_compare_csv(w, &p))?;
        Ok((serde_json::to_string(&p).map_err(|e| e.to_string())?, csv))
    })
}

/// The irregularity keywords of monte_carlo.
#[allow(clippy::too_many_arguments)]
fn spec(
    cfg: &Cfg,
    psd: &str,
    min_wavelength: &str,
    max_wavelength: &str,
    dx: &str,
    support_sigma: &str,
    correlation: f64,
    seed: u64,
) -> PyResult<IrregularitySpec> {
    let spec = IrregularitySpec {
        psd: rail_setup::parse_psd(psd).map_err(|e| error(format!("psd: {e}")))?,
        band: Band {
            min_wavelength: length(min_wavelength, "min_wavelength", Sign::Positive)?,
            max_wavelength: length(max_wavelength, "max_wavelength", Sign::Positive)?,
        },
        dx: length(dx, "dx", Sign::Positive)?,
        support_sigma: length(support_sigma, "support_sigma", Sign::NonNegative)?,
        correlation: rail_setup::check_correlation(correlation)
            .map_err(|e| error(format!("correlation: {e}")))?,
    };
    // As the command line: check the spectrum, band and spacing before the long work.
    spec.profiles(cfg.model.span, 2.0 * spec.dx, seed)
        .map_err(|e| {
            error(format!(
                "--psd/--min-wavelength/--max-wavelength/--dx/--support-sigma/--correlation: {e}"
            ))
        })?;
    Ok(spec)
}

/// `monte-carlo` (or its runs over a part of the grid's speeds and seeds with
/// `samples = True`): the points or samples (JSON) and the CSV (empty for samples).
#[pyfunction]
#[pyo3(signature = (config, cases = None, from_ = "5 mph", to = "300 mph", step = None,
    duration = "10 s", window = "2 s", behind = None, ahead = None, elements_per_span = None,
    joint_every = None, spacing = None, seeds = 8, seed = 1, psd = "fra-6",
    min_wavelength = "1 m", max_wavelength = "100 m", dx = "0.1 m", support_sigma = "0 mm",
    correlation = 0.0, speeds = None, samples = false))]
#[allow(clippy::too_many_arguments)]
fn monte_carlo(
    py: Python<'_>,
    config: &Config,
    cases: Option<Vec<String>>,
    from_: &str,
    to: &str,
    step: Option<&str>,
    duration: &str,
    window: &str,
    behind: Option<usize>,
    ahead: Option<usize>,
    elements_per_span: Option<usize>,
    joint_every: Option<usize>,
    spacing: Option<&str>,
    seeds: usize,
    seed: u64,
    psd: &str,
    min_wavelength: &str,
    max_wavelength: &str,
    dx: &str,
    support_sigma: &str,
    correlation: f64,
    speeds: Option<Vec<f64>>,
    samples: bool,
) -> PyResult<(String, String)> {
    let cfg = config.inner.clone();
    let cases = cases.unwrap_or_else(|| vec!["simple".into(), "continuous".into()]);
    let r = rail_run(
        &cfg,
        cases,
        from_,
        to,
        step,
        rail_setup::MONTE_CARLO_STEP,
        speeds,
        duration,
        window,
        behind,
        ahead,
        elements_per_span,
        joint_every,
        spacing,
    )?;
    if !(1..=10_000).contains(&seeds) {
        return Err(error(format!("--seeds {seeds}: must be within 1..=10000")));
    }
    let spec = Arc::new(spec(
        &cfg,
        psd,
        min_wavelength,
        max_wavelength,
        dx,
        support_sigma,
        correlation,
        seed,
    )?);
    run_detached(py, move || {
        let s = rails::monte_carlo_samples(
            &cfg.model,
            cfg.integration,
            &r.cases,
            &spec,
            &r.speeds,
            seeds,
            seed,
            r.duration,
            r.window,
            &|| {},
        )
        .map_err(|e| e.to_string())?;
        if samples {
            return Ok((
                serde_json::to_string(&s).map_err(|e| e.to_string())?,
                String::new(),
            ));
        }
        let p: Vec<_> = s
            .chunks(seeds)
            .map(|c| rails::monte_carlo_bands(c).remove(0))
            .collect();
        let csv = to_csv(|w| rails::write_monte_carlo_csv(w, &p))?;
        Ok((serde_json::to_string(&p).map_err(|e| e.to_string())?, csv))
    })
}

/// Join samples (dicts as `monte_carlo(samples=True)` gives, ordered by case then
/// speed) into points (JSON) and the CSV. The numbers are read as Python floats, not
/// through JSON text, so they arrive bit for bit.
#[pyfunction]
fn monte_carlo_bands(samples: Vec<Bound<'_, PyDict>>) -> PyResult<(String, String)> {
    let s = samples
        .iter()
        .enumerate()
        .map(|(i, d)| {
            let get = |k: &str| -> PyResult<Bound<'_, PyAny>> {
                d.get_item(k)?
                    .ok_or_else(|| error(format!("samples[{i}]: no key `{k}`")))
            };
            let bad = |k: &str| error(format!("samples[{i}]: `{k}` has the wrong type"));
            let num = |k: &str| get(k)?.extract::<f64>().map_err(|_| bad(k));
            Ok(MonteCarloSample {
                case: get("case")?.extract().map_err(|_| bad("case"))?,
                speed: num("speed")?,
                seed: get("seed")?.extract().map_err(|_| bad("seed"))?,
                std_n: num("std_n")?,
                min_n: num("min_n")?,
                contact_lost_upper_percent: num("contact_lost_upper_percent")?,
                contact_lost_lower_percent: num("contact_lost_lower_percent")?,
                contact_lost_either_percent: num("contact_lost_either_percent")?,
            })
        })
        .collect::<PyResult<Vec<_>>>()?;
    if s.is_empty() {
        return Err(error("samples: none given"));
    }
    let p = rails::monte_carlo_bands(&s);
    let csv = to_csv(|w| rails::write_monte_carlo_csv(w, &p)).map_err(error)?;
    Ok((serde_json::to_string(&p).map_err(error)?, csv))
}

pub(crate) fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(analyze, m)?)?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(study, m)?)?;
    m.add_function(wrap_pyfunction!(rail_speeds, m)?)?;
    m.add_function(wrap_pyfunction!(compare_rails, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo, m)?)?;
    m.add_function(wrap_pyfunction!(monte_carlo_bands, m)?)?;
    Ok(())
}
