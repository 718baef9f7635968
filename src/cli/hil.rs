//! Real-time commands: run, check-config, controller, replay-profile, demo, bench-loop, dbc.

use anyhow::{Context, Result};

use collector_hil::config::Config;
use collector_hil::hil::session::LiveRecording;

use super::args::*;

/// `run`.
pub fn run(args: RunArgs) -> Result<()> {
    let RunArgs {
        config,
        interface,
        telemetry,
        record,
        ticks,
        faults,
        controller,
        round_trip,
        live,
    } = args;
    let cfg = config.load_on(interface)?;
    let mut opts = live.options(&config, &cfg);
    // A config the recording cannot copy (unreadable) only disables live recording.
    opts.record =
        match super::replay::record_request(&config, &cfg, std::path::PathBuf::new(), "run") {
            Ok(r) => LiveRecording::Allowed(r.config),
            Err(e) => LiveRecording::Refused(format!("this run cannot start recordings: {e:#}")),
        };
    let h = cfg.hil.integration.h();
    for (i, f) in faults.iter().enumerate() {
        f.spec
            .check_against(&cfg.model, h, cfg.rail_model.is_some())
            .with_context(|| format!("--fault '{f}' (fault {i})"))?;
    }
    let faults = collector_hil::hil::fault::FaultTimeline::new(faults, cfg.hil.plant.rate_hz)
        .context("--fault")?;
    if let Some(t) = &telemetry {
        check_out_file(t)?;
    }
    let record = record
        .map(|dir| super::replay::record_request(&config, &cfg, dir, "run"))
        .transpose()?;
    collector_hil::hil::daemon::run(
        &cfg.setup(),
        telemetry.as_deref(),
        ticks,
        record,
        opts,
        faults,
        collector_hil::hil::daemon::RunExtras {
            controller: controller.map(|_| 2000.0),
            round_trip,
        },
    )?;
    Ok(())
}

/// `check-config`: a readable table of what the config resolves to.
pub fn check_config(args: CheckConfigArgs) -> Result<()> {
    use collector_hil::hil::rt::OverrunPolicy;
    use collector_hil::hil::rt::plant::SpeedSource;
    use collector_hil::units::{INCH, LBF, to_mph};
    let CheckConfigArgs { file, overrides } = args;
    let cfg = Config::load_with_overrides(&file, &overrides)?;
    let h = &cfg.hil;
    // As an ExecStartPre this must refuse what `run` would refuse on the configured bus.
    h.check_bus_load(&h.interface)
        .with_context(|| format!("{}", file.display()))?;
    let p = &h.plant;
    let a = &p.actuator;
    println!("{}: valid", file.display());
    let row = |k: &str, v: String| println!("  {k:<26} {v}");
    println!("model");
    row(
        "rail model",
        match &cfg.rail_model {
            None => "report (simply supported spans, reset at each support)".to_string(),
            Some(r) => format!("window: {}", r.describe()),
        },
    );
    row(
        "contact",
        super::offline::contact_model_name(cfg.model.contact).to_string(),
    );
    row("rail modes", cfg.model.modes.to_string());
    row(
        "span",
        format!(
            "{:.3} m ({:.2} ft)",
            cfg.model.span,
            cfg.model.span / (12.0 * INCH)
        ),
    );
    row(
        "RK4 substep",
        format!(
            "{:.4} ms, stability margin {:.1}",
            h.integration.h() * 1e3,
            collector_hil::model::rk4_stability_margin(&cfg.model, h.integration.h())
        ),
    );
    println!("loop");
    row("rate", format!("{:.0} Hz", p.rate_hz));
    row("substeps per tick", h.integration.substeps.to_string());
    row(
        "overrun policy",
        match h.overrun {
            OverrunPolicy::Continue => "continue (count overruns)".to_string(),
            OverrunPolicy::Fault {
                count,
                window_ticks,
            } => format!("fault after {count} overruns within {window_ticks} ticks"),
        },
    );
    row(
        "speed source",
        match &p.speed {
            SpeedSource::Constant(v) => format!("constant {:.2} m/s ({:.1} mph)", v, to_mph(*v)),
            SpeedSource::Profile(pr) => format!(
                "profile, {} points over {:.1} s",
                pr.points().len(),
                pr.end_time()
            ),
            SpeedSource::Bus => "SpeedCommand frames".to_string(),
        },
    );
    row(
        "watchdog",
        format!(
            "{} tick periods ({:.1} ms), resync after {} commands",
            p.watchdog_periods,
            p.watchdog_periods as f64 / p.rate_hz * 1e3,
            p.resync_commands
        ),
    );
    println!("bus");
    row("interface", h.interface.clone());
    row(
        "bit rate",
        collector_hil::config::describe_bitrate(h.bitrate, h.data_bitrate),
    );
    row(
        "load",
        format!(
            "{:.1} % (limit {:.0} %)",
            h.bus_load * 100.0,
            collector_hil::config::MAX_BUS_LOAD * 100.0
        ),
    );
    row("status every", format!("{} ticks", p.status_every));
    println!("ids");
    for (name, id) in [
        ("PlantForces", p.ids.plant_forces),
        ("PlantMotion", p.ids.plant_motion),
        ("PlantRails", p.ids.plant_rails),
        ("PlantStatus", p.ids.plant_status),
        ("PlantContact", p.ids.plant_contact),
        ("DamperCommand", p.ids.damper_command),
        ("SpeedCommand", p.ids.speed_command),
        ("VehicleMotion", p.ids.vehicle_motion),
    ] {
        row(name, format!("0x{id:03X}"));
    }
    println!("actuator");
    row(
        "max force",
        format!("{:.0} N ({:.0} lbf)", a.max_force, a.max_force / LBF),
    );
    row("rate limit", format!("{:.0} N/s", a.rate_limit));
    row("lag", format!("{:.2} ms", a.lag * 1e3));
    row(
        "delay",
        format!(
            "{} ticks ({:.2} ms)",
            a.delay_ticks,
            a.delay_ticks as f64 / p.rate_hz * 1e3
        ),
    );
    row("max coefficient", format!("{:.0} N*s/m", a.max_coefficient));
    row(
        "command force limit",
        format!("{:.0} N", a.command_force_limit),
    );
    Ok(())
}

/// The in-process bus lives inside one process: a command that needs a peer
/// (the plant in another process) would wait forever on it.
fn refuse_inprocess(interface: &str, command: &str) -> Result<()> {
    if interface == "inprocess" {
        anyhow::bail!(
            "{command} --interface inprocess: the in-process bus has no peer outside this \
             process, so no plant would ever answer. Run `collector-hil run` and the {command} \
             on one SocketCAN interface (e.g. vcan0), or use `collector-hil demo`, which runs \
             plant and controller together in one process"
        );
    }
    Ok(())
}

/// `controller`.
pub fn controller(args: ControllerArgs) -> Result<()> {
    let ControllerArgs {
        config,
        interface,
        damping,
        ticks,
        echo_tick,
    } = args;
    let cfg = config.load_on(interface)?;
    refuse_inprocess(&cfg.hil.interface, "controller")?;
    let c = damping.si();
    let stop = collector_hil::hil::signals::stop_flag()?;
    let (ctl, report) = if echo_tick {
        collector_hil::hil::daemon::answer_controller(&cfg.setup(), c, ticks, stop)?
    } else {
        collector_hil::hil::daemon::controller(&cfg.setup(), c, ticks, stop)?
    };
    println!(
        "controller stopped after plant tick {}",
        ctl.observed().tick
    );
    println!("controller: {}", report.summary());
    Ok(())
}

/// `replay-profile`.
pub fn replay_profile(args: ReplayProfileArgs) -> Result<()> {
    let ReplayProfileArgs {
        profile,
        config,
        interface,
        rate,
    } = args;
    let cfg = config.load_on(interface)?;
    if cfg.hil.interface == "inprocess" {
        // Harmless (it ends with the profile), and it exercises the command without CAN.
        tracing::warn!(
            "replay-profile --interface inprocess: no plant is on the other end, the frames go \
             nowhere; use a SocketCAN interface such as vcan0 to drive a plant"
        );
    }
    let p = collector_hil::config::load_profile(&profile)?;
    let hz = rate.si();
    let stop = collector_hil::hil::signals::stop_flag()?;
    let r = collector_hil::hil::daemon::replay_profile(&cfg.setup(), &p, hz, stop)?;
    println!("sent {} SpeedCommand frames", r.sent);
    println!("replay-profile: {}", r.summary());
    Ok(())
}

/// `demo`.
pub fn demo(args: DemoArgs) -> Result<()> {
    let DemoArgs {
        config,
        duration,
        output,
    } = args;
    let cfg = config.load()?;
    check_out_dir(&output)?;
    let d = duration.si();
    collector_hil::hil::daemon::demo(&cfg.setup(), &output, d)?;
    Ok(())
}

/// `bench-loop`.
pub fn bench_loop(args: BenchLoopArgs) -> Result<()> {
    let BenchLoopArgs {
        mut config,
        rate,
        ticks,
        live,
        faults,
    } = args;
    // The in-process bus has no bit rate: give the load check a fast one.
    config
        .overrides
        .push(format!("hil.rate=\"{} Hz\"", rate.si()));
    config
        .overrides
        .push("hil.bitrate_bit_per_s=8000000".into());
    config.overrides.push("hil.status_every_ticks=100".into());
    let cfg = config.load()?;
    let h = cfg.hil.integration.h();
    for (i, f) in faults.iter().enumerate() {
        f.spec
            .check_against(&cfg.model, h, cfg.rail_model.is_some())
            .with_context(|| format!("--fault '{f}' (fault {i})"))?;
    }
    let faults = collector_hil::hil::fault::FaultTimeline::new(faults, cfg.hil.plant.rate_hz)
        .context("--fault")?;
    print!(
        "{}",
        collector_hil::hil::daemon::bench_loop(&cfg.setup(), ticks, live, faults)?
    );
    Ok(())
}

/// `dbc`.
pub fn dbc(args: DbcArgs) -> Result<()> {
    let DbcArgs { config } = args;
    use collector_hil::can::dbc::dbc_text;
    print!("{}", dbc_text(&config.load()?.hil.plant.layout()));
    Ok(())
}
