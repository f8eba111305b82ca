//! Throughput of the LAMMPS peer scene (`cases/settle_big.toml`, after
//! `benches/settle_big_lammps.in`): particle-steps per second per
//! 20,000-step segment, on 1 and 2 threads, where each segment's wall
//! time went (the simulation's sampled stage counters), and the bytes of
//! arrays a step reads and writes per particle (each element once).
//!
//!     cargo bench --bench throughput -- [10k|100k|1m] [segments] [threads] [steps] [touching] [compensated]
//!
//! (threads: 1 or 2, both by default; steps per segment, 20,000 by
//! default; `touching` starts from a lattice of touching spheres, spacing
//! 1.01 d, that compacts under gravity from its first step; `compensated`
//! gives the centres a low-order part, which the scene does not need.)
//!
//! `benches/vs_lammps.sh` runs it beside LAMMPS on the same machine.

use sedem::case::Case;
use sedem::simulation::{Counters, RunOptions, Simulation};
use std::time::{Duration, Instant};

#[path = "common/settle_scene.rs"]
mod settle_scene;
use settle_scene::settle_scene;

/// Lattice spacing of the scene, m.
const SPACING: f64 = 1.1e-4;

/// Lattice spacing of the touching variant, m.
const TOUCHING: f64 = 1.01e-4;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let size = args.first().map_or("10k", String::as_str);
    let segments: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(4);
    let thread_counts: Vec<usize> = match args.get(2).and_then(|s| s.parse().ok()) {
        Some(threads) => vec![threads],
        None => vec![1, 2],
    };
    let steps_per_segment: u64 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(20_000);
    let variant = |word: &str| args.iter().skip(4).any(|a| a == word);
    let touching = variant("touching");
    let (nx, ny, nz) = match size {
        "1m" => (100, 100, 100),
        "100k" => (100, 40, 25),
        _ => (20, 20, 25),
    };
    let mut text = settle_scene([nx, ny, nz], if touching { TOUCHING } else { SPACING }, false);
    if variant("compensated") {
        text = text.replace("[run]\n", "[run]\nposition_precision = \"compensated\"\n");
    }
    let case = Case::parse(&text, "settle_big").expect("the shipped scene is valid");
    let segment_time = steps_per_segment as f64 * 5.0e-7;
    println!(
        "{:>7} {:>7} {:>4} {:>7} {:>9} {:>13} {:>9} {:>13} {:>14} {:>12} {:>12}",
        "N",
        "threads",
        "seg",
        "steps",
        "wall [s]",
        "Mpart-step/s",
        "contacts",
        "integrate [s]",
        "neighbours [s]",
        "contacts [s]",
        "B/part-step"
    );
    for threads in thread_counts {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("thread pool");
        pool.install(|| {
            let options = RunOptions { parallel: threads > 1, ..Default::default() };
            let mut sim = Simulation::new(&case, options).expect("valid start");
            let n = sim.particles().len();
            for seg in 1..=segments {
                let (steps0, counters0) = (sim.steps(), sim.counters().clone());
                let start = Instant::now();
                sim.advance_to(seg as f64 * segment_time).expect("stable");
                let wall = start.elapsed().as_secs_f64();
                let steps = sim.steps() - steps0;
                let (now, before) = (sim.counters(), &counters0);
                let spent = |stage: fn(&Counters) -> Duration| {
                    (now.scaled(stage(now), sim.steps()) - before.scaled(stage(before), steps0)).as_secs_f64()
                };
                println!(
                    "{n:>7} {threads:>7} {seg:>4} {steps:>7} {wall:>9.2} {:>13.2} {:>9} {:>13.2} {:>14.2} {:>12.2} {:>12.0}",
                    n as f64 * steps as f64 / wall / 1e6,
                    sim.last_stats().touching,
                    spent(|c| c.integration),
                    spent(|c| c.neighbor_search),
                    spent(|c| c.contact_forces),
                    sim.streamed_bytes_per_step() as f64 / n as f64,
                );
            }
        });
    }
}
