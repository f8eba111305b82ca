//! Cost of the coupling: a settling suspension of 20,000 glass spheres in
//! water on a 32^3 fluid grid (closed box of 64 d, cells of 2 d, solid
//! fraction 0.04), run for 10 fluid steps on the rayon pool. Prints the
//! share of wall time in the DEM stages and in the fluid's porosity, drag
//! exchange, momentum and pressure solves, and the CG iterations per solve
//! with and without warm start, side by side in one run.
//!
//!     cargo bench --bench coupled

use sedem::case::Case;
use sedem::simulation::{RunOptions, Simulation};
use std::time::Instant;

const D: f64 = 1.0e-4;

fn scene() -> String {
    let side = 64.0 * D;
    format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [{side:e}, {side:e}, {side:e}]
[fluid]
viscosity = 1.0e-3
density = 1000.0
coupling = true
cell_size = {cell:e}
drag = "di_felice"
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e6
restitution = 0.5
[[particles]]
layout = "random_fill"
material = "glass"
size = {{ distribution = "monodisperse", diameter = {D:e} }}
region_min = [0.0, 0.0, 0.0]
region_max = [{side:e}, {side:e}, {side:e}]
count = 20000
seed = 1
[run]
end_time = 1.0
output_interval = 0.1
"#,
        cell = 2.0 * D
    )
}

fn main() {
    let case = Case::parse(&scene(), "coupled_bench").expect("the scene is valid");
    println!(
        "{:>10} {:>8} {:>9} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>9} {:>9}",
        "warm",
        "wall [s]",
        "DEM steps",
        "DEM %",
        "poros %",
        "drag %",
        "mom. %",
        "press %",
        "fluid %",
        "CG p/it",
        "CG u/it"
    );
    for warm in [true, false] {
        let mut sim = Simulation::new(&case, RunOptions { parallel: true, ..Default::default() }).expect("valid start");
        sim.set_pressure_warm_start(warm);
        let target = 10.0 * sim.fluid().expect("coupled").settings.time_step;
        let start = Instant::now();
        sim.advance_to(target).expect("stable");
        let wall = start.elapsed().as_secs_f64();
        let fluid = sim.fluid().expect("coupled");
        let c = &fluid.counters;
        let share = |d: std::time::Duration| 100.0 * d.as_secs_f64() / wall;
        let fluid_total = c.porosity + c.drag + c.momentum + c.pressure;
        let [pressure, x, y, z] = fluid.solver_stats();
        let momentum_iterations =
            (x.iterations + y.iterations + z.iterations) as f64 / (x.solves + y.solves + z.solves) as f64;
        println!(
            "{:>10} {:>8.2} {:>9} {:>7.1} {:>7.1} {:>7.1} {:>7.1} {:>7.1} {:>7.1} {:>9.1} {:>9.1}",
            if warm { "on" } else { "off" },
            wall,
            sim.steps(),
            100.0 - share(fluid_total),
            share(c.porosity),
            share(c.drag),
            share(c.momentum),
            share(c.pressure),
            share(fluid_total),
            pressure.iterations as f64 / pressure.solves as f64,
            momentum_iterations
        );
    }
    println!(
        "grid 32^3 cells, 20,000 particles; DEM % = everything outside the fluid step (neighbours, contacts, integration)"
    );
}
