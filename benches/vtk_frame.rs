//! The time to write one ParaView particle frame (`vtk/particles_*.vtu`,
//! appended raw binary) of the throughput scene (`cases/settle_big.toml`
//! on a lattice), and its size per particle.
//!
//!     cargo bench --bench vtk_frame -- [particles: 100k|1m] [rounds]
//!
//! The 10^6-sphere scene takes a minute or two to set up on 2 cores.

use sedem::case::Case;
use sedem::output::write_particles;
use sedem::simulation::{RunOptions, Simulation};
use std::time::Instant;

const CASE: &str = include_str!("../cases/settle_big.toml");
const SPACING: f64 = 1.1e-4;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).filter(|a| a != "--bench").collect();
    let (nx, ny, nz) = match args.first().map(String::as_str) {
        Some("1m") => (100, 100, 100),
        _ => (100, 40, 25),
    };
    let rounds: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let box_line =
        format!("max = [{:e}, {:e}, {:e}]", nx as f64 * SPACING, ny as f64 * SPACING, (nz + 2) as f64 * SPACING);
    let text = CASE
        .replace("max = [2.2e-3, 2.2e-3, 2.97e-3]", &box_line)
        .replace("counts = [20, 20, 25]", &format!("counts = [{nx}, {ny}, {nz}]"));
    let case = Case::parse(&text, "settle_big").expect("the scene is valid");
    let clock = Instant::now();
    let sim = Simulation::new(&case, RunOptions::default()).expect("valid start");
    let setup = clock.elapsed().as_secs_f64();
    let snap = sedem::diagnostics::measure(&sim);
    let dir = std::env::temp_dir().join(format!("sedem-vtk-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    let path = dir.join("particles.vtu");
    let mut times = Vec::new();
    for _ in 0..rounds {
        let clock = Instant::now();
        write_particles(&path, &sim, &snap).expect("write the frame");
        times.push(clock.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let bytes = std::fs::metadata(&path).map_or(0, |m| m.len());
    let n = sim.particles().len();
    println!("{:>9} {:>12} {:>14} {:>13} {:>13}", "N", "set-up [s]", "B/particle", "write [s]", "MB/s");
    println!(
        "{n:>9} {setup:>12.1} {:>14.1} {:>13.3} {:>13.0}",
        bytes as f64 / n as f64,
        times[times.len() / 2],
        bytes as f64 / 1e6 / times[times.len() / 2]
    );
    let _ = std::fs::remove_dir_all(&dir);
}
