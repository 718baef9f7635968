//! The plant tick without and with active faults, side by side in one process: the four
//! cases of `plant_tick_with_faults` (benches/plant.rs) take turns chunk by chunk
//! (150 ticks of a fresh plant each), so every case sees the same state of a noisy
//! machine. Prints per case the time per tick over the chunks (p10, p50, p90) and, per
//! chunk, its ratio to the no-fault chunk run just before it (p10, p50, p90).
//!
//! `cargo bench --bench fault_tick [-- CHUNKS]` (default 4000 chunks per case).

use std::hint::black_box;
use std::time::Instant;

#[path = "common/demo_plant.rs"]
mod demo;
use demo::{CASES, TICKS_PER_PLANT, check_active, demo_plant};

fn pct(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() {
    let chunks: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(4000);
    let makers: Vec<_> = CASES
        .iter()
        .map(|(name, faults)| {
            check_active(name, faults);
            demo_plant(faults)
        })
        .collect();
    // ns per tick of each chunk, per case.
    let mut per_tick: Vec<Vec<f64>> = vec![Vec::with_capacity(chunks); CASES.len()];
    for _ in 0..chunks {
        for (k, make) in makers.iter().enumerate() {
            let mut p = make();
            let t = Instant::now();
            for _ in 0..TICKS_PER_PLANT {
                black_box(p.tick());
            }
            per_tick[k].push(t.elapsed().as_nanos() as f64 / TICKS_PER_PLANT as f64);
        }
    }
    println!(
        "plant tick, closed-loop demo (1 kHz, 10 RK4 substeps, 1 mode, 52.5 mph), {chunks} chunks x {TICKS_PER_PLANT} ticks per case, interleaved"
    );
    println!(
        "{:<24} {:>9} {:>9} {:>9}   {:>22}",
        "case", "p10 ns", "p50 ns", "p90 ns", "ratio to no_fault p10/p50/p90"
    );
    let base = per_tick[0].clone();
    for (k, (name, _)) in CASES.iter().enumerate() {
        let mut ratios: Vec<f64> = per_tick[k].iter().zip(&base).map(|(a, b)| a / b).collect();
        let v = &mut per_tick[k];
        println!(
            "{name:<24} {:>9.0} {:>9.0} {:>9.0}   {:>6.3} / {:.3} / {:.3}",
            pct(v, 0.1),
            pct(v, 0.5),
            pct(v, 0.9),
            pct(&mut ratios, 0.1),
            pct(&mut ratios, 0.5),
            pct(&mut ratios, 0.9)
        );
    }
}
