mod actuator;
mod bad_config;
mod bus_outage;
mod cli;
mod contact;
mod contact_loss;
mod counters;
mod dbc_contract;
mod determinism;
mod edges;
mod evidence;
mod fault_wiring;
mod faults;
mod faults_rail;
mod fmu;
mod futex;
mod fuzz_frames;
mod fuzz_inputs;
mod hil_loop;
mod input_bounds;
mod live;
mod live_change;
mod live_control;
mod live_http;
mod live_loop;
mod lockstep_in_tick;
mod model_equations;
mod monte_carlo_parts;
mod notify;
mod outage_replay;
mod peers;
mod position;
mod rail_cli;
mod rail_config;
mod rail_converge;
mod rail_fidelity;
mod rail_lanes;
mod rail_plant;
mod rail_shift;
mod rail_window;
mod rail_window_runs;
mod recording;
mod report_numbers;
mod round_trip;
mod scenario_files;
mod scenario_live;
mod scenarios;
mod shard;
mod signals;
mod signals_test;
mod soak;
mod span_and_order;
mod sweep_resonances;
mod systemd_watchdog;
mod vcan;
mod vcan_bench;
mod vcan_rail;
mod vcan_reliability;
mod vcan_trust;
mod verdicts;

use std::path::Path;
use std::sync::{Mutex, MutexGuard};

use collector_hil::config::Config;

static CPU_HEAVY: Mutex<()> = Mutex::new(());

/// Held by the tests that judge wall-clock timing and by the ones that keep both cores
/// busy (lock-step scenario runs as fast as they go, headless Chromium), so that on a
/// 2-core machine a real-time verdict is not measured while they run.
pub fn cpu_heavy() -> MutexGuard<'static, ()> {
    // A failed holder leaves nothing to repair: keep going.
    CPU_HEAVY.lock().unwrap_or_else(|e| e.into_inner())
}

/// Load a preset from `hil-config/` with overrides.
pub fn preset(name: &str, overrides: &[&str]) -> Config {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config")
        .join(name);
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Config::load_with_overrides(&path, &o).unwrap_or_else(|e| panic!("{e}"))
}
