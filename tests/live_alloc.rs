//! The loop's side of the live link allocates and frees nothing: a counting global
//! allocator (this test binary only) watches `poll` (applying a speed change and a
//! parameter swap), the tick and `publish` on the loop thread.

use std::path::Path;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::watched;

#[test]
fn poll_tick_publish_do_not_allocate() {
    counting_alloc::self_check();
    use collector_hil::config::Config;
    use collector_hil::hil::rt::link::{Action, LiveParams, Outcome, link};
    use collector_hil::hil::rt::plant::{Plant, SpeedOverride};

    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = Config::load(&root.join("hil-config/closed-loop-demo.toml")).unwrap();
    let damped = Config::load_with_overrides(
        &root.join("hil-config/closed-loop-demo.toml"),
        &["collector.damping_ratio=0.2".to_string()],
    )
    .unwrap();
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let (mut end, mut client, _stats) = link(&h.plant.ids);
    // The client side allocates (the boxed parameters): outside the watch.
    let params = Box::new(LiveParams {
        model: damped.model.clone(),
        actuator: damped.hil.plant.actuator,
        watchdog_periods: damped.hil.plant.watchdog_periods,
        resync_commands: damped.hil.plant.resync_commands,
    });
    client
        .push(1, Action::Speed(SpeedOverride::Constant(20.0)))
        .unwrap();
    client.push(2, Action::Params(params)).unwrap();
    client.push(3, Action::Ping).unwrap();
    let (_, n) = watched(|| {
        for _ in 0..1000 {
            end.poll(&mut plant);
            let frames = plant.tick();
            for f in frames.iter() {
                end.on_sent(f.id, true);
            }
            end.on_received(h.plant.ids.damper_command);
            end.publish(&plant, 0, 0, false);
        }
    });
    assert_eq!(n, 0, "{n} allocations or frees on the loop side");
    // All three were applied (and the old parameters are freed here, off the loop).
    let mut got = Vec::new();
    while let Some((seq, o)) = client.pop() {
        got.push((seq, matches!(o, Outcome::Swapped { .. })));
    }
    assert_eq!(got, [(1, false), (2, true), (3, false)]);
    assert_eq!(plant.speed_override(), SpeedOverride::Constant(20.0));
}
