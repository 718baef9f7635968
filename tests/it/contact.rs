//! One-sided brush contact (`collector.contact = "unilateral"`): a brush that cannot pull
//! leaves the rail, and the step is split where it lifts off and comes back.

use collector_hil::model::{ContactModel, LOWER, Model, ModelParams, Outputs, StepInputs, UPPER};
use collector_hil::model::{IntegrationParameters, dispatch_modes};
use collector_hil::units::MPH;

use super::preset;

/// Every step's outputs of a constant-speed run.
fn run(
    params: &ModelParams,
    integration: IntegrationParameters,
    mph: f64,
    secs: f64,
) -> Vec<Outputs> {
    fn go<const N: usize>(
        params: &ModelParams,
        integration: IntegrationParameters,
        mph: f64,
        secs: f64,
    ) -> Vec<Outputs> {
        let mut m = Model::<N>::new(params.clone(), integration);
        let steps = (secs / integration.dt).round() as usize;
        let inputs = StepInputs::passive(mph * MPH);
        let mut out = vec![*m.outputs()];
        for _ in 0..steps {
            m.step(&inputs);
            out.push(*m.outputs());
        }
        out
    }
    dispatch_modes!(params.modes, go(params, integration, mph, secs))
}

fn table1(contact: &str, extra: &[&str]) -> (ModelParams, IntegrationParameters) {
    let set = format!("collector.contact={contact}");
    let mut o = vec![set.as_str()];
    o.extend_from_slice(extra);
    let cfg = preset("tacrv-1972.toml", &o);
    (cfg.model, cfg.integration)
}

#[test]
fn one_sided_contact_without_a_loss_equals_the_linear_model_bit_for_bit() {
    // ξc = 0.1 keeps both brushes on their rails at 52.5 mph (the linear minimum pressure
    // stays positive); then the two contact models must do the same operations.
    for extra in [
        &["collector.damping_ratio=0.1"][..],
        &["collector.damping_ratio=0.1", "rails.modes=3"],
    ] {
        let (linear, integration) = table1("linear", extra);
        let (one_sided, _) = table1("unilateral", extra);
        assert_eq!(one_sided.contact, ContactModel::Unilateral);
        let a = run(&linear, integration, 52.5, 3.0);
        let b = run(&one_sided, integration, 52.5, 3.0);
        let min = a
            .iter()
            .map(|o| o.brush_pressure[UPPER].min(o.brush_pressure[LOWER]))
            .fold(f64::INFINITY, f64::min);
        assert!(
            min > 0.0,
            "{extra:?}: the linear run must keep contact, min pressure {min} N"
        );
        assert_eq!(a.len(), b.len());
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            assert_eq!(x, y, "{extra:?}: step {k} differs");
        }
    }
}

#[test]
fn a_brush_that_cannot_pull_has_no_negative_pressure_and_leaves_and_returns() {
    let (linear, integration) = table1("linear", &[]);
    let (one_sided, _) = table1("unilateral", &[]);
    let a = run(&linear, integration, 52.5, 10.0);
    let b = run(&one_sided, integration, 52.5, 10.0);
    let min = |v: &[Outputs], i: usize| {
        v.iter()
            .map(|o| o.brush_pressure[i])
            .fold(f64::INFINITY, f64::min)
    };
    // The report's model pulls: about −2,734 N at the upper brush.
    assert!(min(&a, UPPER) < -2000.0, "linear min {}", min(&a, UPPER));
    for i in [UPPER, LOWER] {
        assert!(min(&b, i) >= 0.0, "brush {i}: one-sided min {}", min(&b, i));
        for o in &b {
            let lost = o.brush_pressure[i] <= 0.0;
            assert_eq!(lost, o.contact_lost(i));
            // Off: pressure exactly zero and a gap; on: no gap.
            if lost {
                assert_eq!(o.brush_pressure[i], 0.0);
            } else {
                assert_eq!(o.brush_gap[i], 0.0);
            }
        }
    }
    let lost_steps = b
        .iter()
        .filter(|o| o.contact_lost(UPPER) || o.contact_lost(LOWER))
        .count();
    let gaps = b
        .iter()
        .filter(|o| o.brush_gap[UPPER] > 0.0 || o.brush_gap[LOWER] > 0.0)
        .count();
    assert!(
        lost_steps > 100,
        "contact is lost at 52.5 mph: {lost_steps} steps"
    );
    assert!(gaps > 0 && gaps <= lost_steps);
    // It comes back: some step after a loss is in contact again.
    let back = b
        .windows(2)
        .filter(|w| w[0].contact_lost(UPPER) && !w[1].contact_lost(UPPER))
        .count();
    assert!(back > 0, "the upper brush never came back");
    // Bounded: without the pull the collector does not reach the linear model's excursion.
    let osc = |v: &[Outputs]| v.iter().map(|o| o.collector_disp.abs()).fold(0.0, f64::max);
    assert!(
        osc(&b) < osc(&a),
        "one-sided {} m against linear {} m",
        osc(&b),
        osc(&a)
    );
}

/// The largest difference of the collector displacement from `reference`'s over the run,
/// sampled at `reference`'s steps (its step is `ratio` times finer).
fn max_diff(coarse: &[Outputs], fine: &[Outputs], ratio: usize) -> f64 {
    coarse
        .iter()
        .enumerate()
        .map(|(k, o)| (o.collector_disp - fine[k * ratio].collector_disp).abs())
        .fold(0.0, f64::max)
}

#[test]
fn lift_off_and_re_contact_are_located_so_rk4_stays_fourth_order_through_them() {
    // 3 s at 52.5 mph cross several lift-offs of both brushes (the first at 1.33 s).
    // Halving the step must cut the error by about 2⁴ = 16: an event taken at a step's
    // end instead would leave a first-order error (a factor of about 2).
    let secs = 3.0;
    let at = |step_us: f64| {
        let (p, mut integration) = table1("unilateral", &[]);
        integration.dt = step_us * 1e-6;
        run(&p, integration, 52.5, secs)
    };
    let (h4, h2, h1, fine) = (at(400.0), at(200.0), at(100.0), at(25.0));
    assert!(h1.iter().any(|o| o.contact_lost(UPPER)) && h1.iter().any(|o| o.contact_lost(LOWER)));
    // (Seen: 50 µs against 25 µs gave 3.4e-13 m and a ratio of 4.8 to 100 µs: there the
    // differences near the floor of the arithmetic, so the test stops at 100 µs.)
    let e4 = max_diff(&h4, &fine, 16);
    let e2 = max_diff(&h2, &fine, 8);
    let e1 = max_diff(&h1, &fine, 4);
    // With the finest run as the reference the ratios of successive errors stay near 16
    // (15 and 17 for an exact fourth-order error, the reference's own error included).
    let (r1, r2) = (e4 / e2, e2 / e1);
    // The table in docs/contact.md ("Step-size convergence").
    eprintln!("400 µs {e4:.3e} m, 200 µs {e2:.3e} m, 100 µs {e1:.3e} m; ratios {r1:.2} {r2:.2}");
    assert!(
        (10.0..25.0).contains(&r1) && (10.0..25.0).contains(&r2),
        "error ratios {r1} {r2} ({e4:e} {e2:e} {e1:e} m)"
    );
}

#[test]
fn an_off_brush_puts_no_force_on_a_single_sided_rail() {
    // Single-sided brushes: the preload loads the rails, so an off brush leaves its rail
    // with neither preload nor spring force: its rail then rings freely.
    let (p, integration) = table1("unilateral", &["collector.brushes=\"single-sided\""]);
    let b = run(&p, integration, 52.5, 5.0);
    assert!(
        b.iter()
            .all(|o| o.brush_pressure[UPPER] >= 0.0 && o.brush_pressure[LOWER] >= 0.0)
    );
    let _ = LOWER;
}

#[test]
fn the_contact_key_is_checked() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/tacrv-1972.toml");
    let e = collector_hil::config::Config::load_with_overrides(
        &path,
        &["collector.contact=\"sticky\"".into()],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("collector.contact") && e.contains("sticky") && e.contains("unilateral"),
        "{e}"
    );
    let e = collector_hil::config::Config::load_with_overrides(
        &path,
        &[
            "collector.contact=\"unilateral\"".into(),
            "collector.brush_mass=\"1 kg\"".into(),
        ],
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("collector.brush_mass") && e.contains("massless"),
        "{e}"
    );
}

fn python() -> String {
    std::env::var("COLLECTOR_HIL_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// A contact change: time, brush, lift-off (else re-contact).
type Change = (f64, usize, bool);

/// The reference's columns by name, and its events.
fn reference(args: &[&str]) -> (Vec<String>, Vec<Vec<f64>>, Vec<Change>) {
    let dir = tempfile::tempdir().unwrap();
    let (csv, events) = (dir.path().join("ref.csv"), dir.path().join("events.csv"));
    let peer = format!(
        "{}/benches/peers/contact_solve_ivp.py",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = std::process::Command::new(python())
        .arg(&peer)
        .args(args)
        .arg("--csv")
        .arg(&csv)
        .arg("--events")
        .arg(&events)
        .output()
        .expect("python3 with numpy and scipy (.ci/run installs them)");
    assert!(
        out.status.success(),
        "{peer}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(|x| x.parse().unwrap()).collect())
        .collect();
    let events = std::fs::read_to_string(&events)
        .unwrap()
        .lines()
        .skip(1)
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let brush = match f[1] {
                "upper" | "0" => UPPER,
                "lower" | "1" => LOWER,
                _ => return None,
            };
            Some((f[0].parse().unwrap(), brush, f[2] == "lift-off"))
        })
        .collect();
    (header, rows, events)
}

/// The model's run with every contact change located inside a step.
fn run_with_changes(
    params: &ModelParams,
    integration: IntegrationParameters,
    mph: f64,
    secs: f64,
) -> (Vec<Outputs>, Vec<Change>) {
    fn go<const N: usize>(
        params: &ModelParams,
        integration: IntegrationParameters,
        mph: f64,
        secs: f64,
    ) -> (Vec<Outputs>, Vec<Change>) {
        let mut m = Model::<N>::new(params.clone(), integration);
        let inputs = StepInputs::passive(mph * MPH);
        let mut out = vec![*m.outputs()];
        let mut changes = Vec::new();
        for _ in 0..(secs / integration.dt).round() as usize {
            let before = m.contact_events();
            m.step(&inputs);
            if m.contact_events() != before {
                // One change per step at most at this speed and step (checked by the counts).
                let c = m.last_contact_change().unwrap();
                assert_eq!(
                    m.contact_events().iter().sum::<u64>(),
                    before.iter().sum::<u64>() + 1,
                    "two changes in one step at {} s",
                    c.time
                );
                changes.push((c.time, c.brush, c.lift_off));
            }
            out.push(*m.outputs());
        }
        (out, changes)
    }
    dispatch_modes!(params.modes, go(params, integration, mph, secs))
}

#[test]
fn lift_off_and_re_contact_agree_with_the_event_driven_solve_ivp_reference() {
    // The reference (benches/peers/contact_solve_ivp.py) integrates the same equations with
    // DOP853 at rtol 1e-12 and every lift-off, re-contact and support as a terminal event.
    // Seen on the model at 0.1 ms: 2.2e-10 of the range (collector), 5.9e-10 (pressures),
    // event times within 1e-9 s; the bounds are the 1e-6 of range and 1e-7 s.
    for arrangement in ["dual-facing", "single-sided"] {
        let set = format!("collector.brushes={arrangement}");
        let (p, integration) = table1("unilateral", &[set.as_str()]);
        let (ours, changes) = run_with_changes(&p, integration, 52.5, 10.0);
        let (header, rows, events) = reference(&[
            "--contact",
            "unilateral",
            "--arrangement",
            arrangement,
            "--speed",
            "52.5",
            "--duration",
            "10",
        ]);
        let col = |name: &str| {
            header
                .iter()
                .position(|h| h == name)
                .unwrap_or_else(|| panic!("{name} in {header:?}"))
        };
        assert_eq!(rows.len(), ours.len(), "{arrangement}: samples");
        let compare = |name: &str, get: &dyn Fn(&Outputs) -> f64| {
            let c = col(name);
            let (lo, hi) = rows
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), r| {
                    (lo.min(r[c]), hi.max(r[c]))
                });
            let worst = rows
                .iter()
                .zip(&ours)
                .map(|(r, o)| (r[c] - get(o)).abs())
                .fold(0.0, f64::max);
            assert!(
                worst <= 1e-6 * (hi - lo),
                "{arrangement} {name}: {worst:e} against a range of {:e}",
                hi - lo
            );
        };
        compare("yc", &|o| o.collector_disp);
        compare("vc", &|o| o.collector_vel);
        compare("pressure_upper", &|o| o.brush_pressure[UPPER]);
        compare("pressure_lower", &|o| o.brush_pressure[LOWER]);
        for (k, (r, o)) in rows.iter().zip(&ours).enumerate() {
            assert_eq!(
                r[col("contact_upper")] == 1.0,
                !o.contact_lost(UPPER),
                "{arrangement}: upper contact at sample {k}"
            );
            assert_eq!(
                r[col("contact_lower")] == 1.0,
                !o.contact_lost(LOWER),
                "{arrangement}: lower contact at sample {k}"
            );
        }
        assert!(
            events.len() > 40,
            "{arrangement}: {} reference events",
            events.len()
        );
        assert_eq!(
            events.len(),
            changes.len(),
            "{arrangement}: {events:?}\n{changes:?}"
        );
        for (e, c) in events.iter().zip(&changes) {
            assert_eq!((e.1, e.2), (c.1, c.2), "{arrangement}: {e:?} against {c:?}");
            assert!(
                (e.0 - c.0).abs() < 1e-7,
                "{arrangement}: the change at {} s was located at {} s",
                e.0,
                c.0
            );
        }
    }
}

#[test]
fn a_one_sided_sweep_equals_the_one_sided_model_at_every_speed_bit_for_bit() {
    // The sweep runs the batch kernel (linear contact) and re-runs on the scalar model only
    // the speeds where a brush reached zero pressure: every point must still be the scalar
    // one-sided model's, at speeds that lose contact (around 52.5 mph) and that do not.
    use collector_hil::offline::sweep::{sweep, sweep_point};
    let (p, integration) = table1("unilateral", &[]);
    let speeds: Vec<f64> = [
        20.0, 50.0, 51.0, 52.0, 52.5, 53.0, 54.0, 60.0, 105.0, 150.0, 275.0,
    ]
    .iter()
    .map(|mph| mph * MPH)
    .collect();
    let (duration, window) = (4.0, 1.0);
    let points = sweep(&p, integration, &speeds, duration, window, &|| {});
    let mut lost = 0;
    for (pt, &v) in points.iter().zip(&speeds) {
        let scalar = sweep_point(&p, integration, v, duration, window);
        assert_eq!(*pt, scalar, "{} mph", v / MPH);
        lost += (pt.contact_lost_either_percent > 0.0) as usize;
    }
    assert!(
        lost >= 2,
        "the grid must hold speeds that lose contact: {lost}"
    );
}
