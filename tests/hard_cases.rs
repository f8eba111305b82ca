//! Hard cases for numerical stability. Each must run to its end without a
//! blow-up, keep every particle, and keep overlaps small; its invariants
//! (largest overlap, energy balance) are printed.

use sedem::case::Case;
use sedem::diagnostics;
use sedem::simulation::{RunOptions, Simulation};

/// Runs `text` to its end time and returns the largest overlap over the
/// smaller diameter seen at any output time.
fn run_stably(text: &str) -> f64 {
    let case = Case::parse(text, "hard").expect("valid case");
    let mut sim = Simulation::new(&case, RunOptions::default()).expect("valid start");
    let n = sim.particles.len();
    let e0 = diagnostics::measure(&sim).mechanical();
    let (end, interval) = (case.file.run.end_time, case.file.run.output_interval);
    let mut max_overlap = 0.0f64;
    let mut k = 1;
    while sim.time < end * (1.0 - 1e-12) {
        sim.advance_to((k as f64 * interval).min(end)).unwrap_or_else(|e| panic!("{e}"));
        max_overlap = max_overlap.max(diagnostics::measure(&sim).max_overlap);
        k += 1;
    }
    let last = diagnostics::measure(&sim);
    let balance = last.mechanical() + last.dissipated - e0;
    println!(
        "{} particles, {} steps (smallest {:.3e} s): max overlap {:.3e} d, energy balance {:.3e} J of {:.3e} J",
        n,
        sim.steps,
        sim.smallest_step(),
        max_overlap,
        balance,
        e0.abs()
    );
    assert_eq!(sim.particles.len(), n, "particles lost");
    assert!(sim.particles.position.iter().all(|x| x.iter().all(|c| c.is_finite())));
    max_overlap
}

/// The paper's modulus with particles ten times smaller (d = 10 um): the
/// collision time falls to ~0.1 us and the Stokes relaxation time to 14 us.
#[test]
fn stiff_small_particles_settle_stably() {
    let text = r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0e-4, 1.0e-4, 1.0e-4]
[fluid]
viscosity = 1.0e-3
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e11
[[particles]]
layout = "random_fill"
material = "glass"
size = { distribution = "monodisperse", diameter = 1.0e-5 }
region_min = [0.0, 0.0, 0.0]
region_max = [1.0e-4, 1.0e-4, 3.0e-5]
count = 40
seed = 11
[run]
end_time = 2.0e-3
output_interval = 1.0e-4
"#;
    assert!(run_stably(text) < 0.01);
}

/// Size ratio 10:1: 1 mm spheres resting on the floor and 0.1 mm spheres
/// raining onto them.
#[test]
fn size_ratio_ten_to_one_runs_stably() {
    let text = r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [3.0e-3, 3.0e-3, 2.5e-3]
[fluid]
viscosity = 1.0e-3
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e9
restitution = 0.5
[[particles]]
layout = "explicit"
material = "glass"
diameter = 1.0e-3
positions = [[1.0e-3, 1.0e-3, 5.01e-4], [2.0e-3, 2.0e-3, 5.01e-4]]
[[particles]]
layout = "lattice"
material = "glass"
diameter = 1.0e-4
origin = [2.0e-4, 2.0e-4, 1.15e-3]
spacing = 2.5e-4
counts = [11, 11, 3]
jitter = 0.1
seed = 5
[run]
end_time = 0.05
output_interval = 1.0e-3
"#;
    assert!(run_stably(text) < 0.01);
}

/// A particle dropped from 10 cm in air (mu = 1.8e-5 Pa s, terminal speed
/// ~0.7 m/s) onto a damped bed resting on the floor.
#[test]
fn particle_dropped_from_ten_cm_onto_a_bed_runs_stably() {
    let text = r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [6.0e-4, 6.0e-4, 0.105]
[fluid]
viscosity = 1.8e-5
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e9
restitution = 0.3
[[particles]]
layout = "lattice"
material = "glass"
diameter = 1.0e-4
origin = [1.0e-4, 1.0e-4, 5.0001e-5]
spacing = 1.0001e-4
counts = [5, 5, 2]
[[particles]]
layout = "explicit"
material = "glass"
diameter = 1.0e-4
positions = [[3.0e-4, 3.0e-4, 0.1]]
[run]
end_time = 0.2
output_interval = 5.0e-3
"#;
    assert!(run_stably(text) < 0.01);
}
