//! Real-time commands: run, check-config, controller, replay-profile, demo, bench-loop, dbc.

use anyhow::Result;

use collector_hil::config::Config;
use collector_hil::units::{Quantity, parse_quantity};

use super::args::*;

/// `run`.
pub fn run(args: RunArgs) -> Result<()> {
    let RunArgs {
        config,
        interface,
        telemetry,
        record,
        ticks,
        live,
    } = args;
    let cfg = config.load_on(interface)?;
    let opts = live.options(&config, &cfg);
    let record = record
        .map(|dir| super::replay::record_request(&config, &cfg, dir, "run"))
        .transpose()?;
    collector_hil::hil::daemon::run(&cfg.setup(), telemetry.as_deref(), ticks, record, opts)?;
    Ok(())
}

/// `check-config`.
pub fn check_config(args: CheckConfigArgs) -> Result<()> {
    let CheckConfigArgs { file, overrides } = args;
    let cfg = Config::load_with_overrides(&file, &overrides)?;
    let h = &cfg.hil;
    println!("{}: valid", file.display());
    println!(
        "  model: {} rail mode(s), RK4 step {:.4} ms, stability margin {:.1}",
        cfg.model.modes,
        h.integration.h() * 1e3,
        collector_hil::model::rk4_stability_margin(&cfg.model, h.integration.h())
    );
    println!(
        "  loop: {:.0} Hz, {} substep(s) per tick, overrun policy {:?}",
        h.plant.rate_hz, h.integration.substeps, h.overrun
    );
    println!(
        "  bus: {} at {}, load {:.1} % (limit {:.0} %)",
        h.interface,
        collector_hil::config::describe_bitrate(h.bitrate, h.data_bitrate),
        h.bus_load * 100.0,
        collector_hil::config::MAX_BUS_LOAD * 100.0
    );
    println!(
        "  watchdog: {} ticks, resync after {} commands",
        h.plant.watchdog_ticks, h.plant.resync_commands
    );
    println!("  ids: {:X?}", h.plant.ids);
    println!("  actuator: {:?}", h.plant.actuator);
    Ok(())
}

/// `controller`.
pub fn controller(args: ControllerArgs) -> Result<()> {
    let ControllerArgs {
        config,
        interface,
        damping,
        ticks,
    } = args;
    let cfg = config.load_on(interface)?;
    let c = parse_quantity(&damping, Quantity::DampingCoefficient)
        .map_err(|e| anyhow::anyhow!("--damping {damping}: {e}"))?;
    let stop = collector_hil::hil::rt::stop_on_signal()?;
    let (ctl, report) = collector_hil::hil::daemon::controller(&cfg.setup(), c, ticks, stop)?;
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
    let p = collector_hil::config::load_profile(&profile)?;
    let hz = parse_quantity(&rate, Quantity::Rate)
        .map_err(|e| anyhow::anyhow!("--rate {rate}: {e}"))?
        / std::f64::consts::TAU;
    let stop = collector_hil::hil::rt::stop_on_signal()?;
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
    let d = parse_quantity(&duration, Quantity::Time)
        .map_err(|e| anyhow::anyhow!("--duration {duration}: {e}"))?;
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
    } = args;
    // The in-process bus has no bit rate: give the load check a fast one.
    config.overrides.push(format!("hil.rate=\"{rate}\""));
    config
        .overrides
        .push("hil.bitrate_bit_per_s=8000000".into());
    config.overrides.push("hil.status_every_ticks=100".into());
    let cfg = config.load()?;
    print!(
        "{}",
        collector_hil::hil::daemon::bench_loop(&cfg.setup(), ticks, live)?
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
