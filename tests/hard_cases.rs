//! Hard cases for numerical stability. Each must run to its end without a
//! blow-up, keep every particle, and keep overlaps small; the decoupled
//! ones must also keep their energy balance.

use crate::common::{edit, simulation_with};
use sedem::case::Case;
use sedem::diagnostics;
use sedem::simulation::{RunOptions, Simulation};

/// Largest energy imbalance allowed over a run at the automatic step, as a
/// fraction of the energy dissipated by its end. The imbalance is kinetic + potential + stored in
/// the contacts + dissipated by drag and by the contact laws, less its start
/// value: energy the run made or lost without booking it. With every loss
/// booked, what remains is the step's energy error and the springs parting
/// between evaluations: measured 1.9e-9 (stiff small spheres), 1.4e-5 (size
/// ratio 10:1), 9.0e-5 (the dropped particle) and 1.8e-4 (the spinning
/// impact with every law on) of the dissipated. A loss
/// left unbooked, or booked twice, shows as its share of the dissipated:
/// the size-ratio case's contact laws dissipate 1.0 % of it (a 1 % bound
/// would miss them), the dropped particle's impact 25 %, so 1e-3 fails a
/// bookkeeping that misses any of them.
const ENERGY_BALANCE: f64 = 1e-3;

/// Runs `text` to its end time and returns the largest overlap over the
/// smaller diameter seen at any output time, and the simulation at its end.
/// At every output time the energy balance must hold within
/// [`ENERGY_BALANCE`] of the energy dissipated by the end.
fn run_stably(text: &str) -> (f64, Simulation) {
    let (max_overlap, sim, imbalance) = run_measured(text);
    assert!(imbalance.abs() <= ENERGY_BALANCE, "energy imbalance {imbalance:.3e} of the dissipated");
    (max_overlap, sim)
}

/// [`run_stably`] without its energy bound: the largest overlap, the
/// simulation at its end, and the worst energy imbalance over the run as a
/// fraction of the energy dissipated by its end.
fn run_measured(text: &str) -> (f64, Simulation, f64) {
    let case = Case::parse(text, "hard").expect("valid case");
    let mut sim = Simulation::new(&case, RunOptions::default()).expect("valid start");
    let n = sim.particles().len();
    let e0 = diagnostics::measure(&sim).mechanical();
    let (end, interval) = (case.file.run.end_time, case.file.run.output_interval);
    let mut max_overlap = 0.0f64;
    let mut worst = 0.0f64;
    let mut k = 1;
    while sim.time() < end * (1.0 - 1e-12) {
        sim.advance_to((k as f64 * interval).min(end)).unwrap_or_else(|e| panic!("{e}"));
        let snap = diagnostics::measure(&sim);
        max_overlap = max_overlap.max(snap.max_overlap);
        let balance = snap.mechanical() + snap.total_dissipated() - e0;
        if balance.abs() > worst.abs() {
            worst = balance;
        }
        k += 1;
    }
    let last = diagnostics::measure(&sim);
    let dissipated = last.total_dissipated();
    println!(
        "{} particles, {} steps (smallest {:.3e} s): max overlap {:.3e} d; dissipated {:.3e} J by drag, {:.3e} J by \
         the contacts; worst energy imbalance {worst:.3e} J ({:.2e} of the dissipated)",
        n,
        sim.steps(),
        sim.smallest_step(),
        max_overlap,
        last.dissipated,
        last.contact_dissipated,
        worst / dissipated
    );
    assert_eq!(sim.particles().len(), n, "particles lost");
    assert!(sim.particles().position.iter().all(|x| x.iter().all(|c| c.is_finite())));
    (max_overlap, sim, worst / dissipated)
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
    assert!(run_stably(text).0 < 0.01);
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
    assert!(run_stably(text).0 < 0.01);
}

/// A particle dropped from 10 cm in air (mu = 1.8e-5 Pa s, terminal speed
/// 0.76 m/s, relaxation time 77 ms) onto a damped bed resting on the floor.
/// It reaches the bed after ~0.21 s; the run goes on to 0.3 s, and the
/// particle must then be down on the bed (its centre below 3 d, with the
/// bed's top layer at 1.5 d).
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
end_time = 0.3
output_interval = 5.0e-3
"#;
    let (max_overlap, sim) = run_stably(text);
    assert!(max_overlap < 0.01);
    let top = sim.particles().position.iter().map(|x| x.z).fold(f64::NEG_INFINITY, f64::max);
    assert!(top < 3.0e-4, "the dropped particle has not reached the bed: z = {top:e} m");
}

/// A sphere striking an adhesive, frictional bed at 0.6 m/s, obliquely and
/// spinning at 5,000 rad/s, with every law on (JKR, Mindlin, EPSD), at the
/// largest fixed step the case accepts (0.99 of the bound). The stiffest
/// modes there are the tangential spring acting through the spins (~1.7
/// times the normal frequency) and the adhesive contact drawn in at impact.
/// The struck sphere must also stay: adhesion holds it on the bed.
#[test]
fn spinning_oblique_impact_on_an_adhesive_frictional_bed_at_the_step_bound_runs_stably() {
    let text = r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [6.0006e-4, 6.0006e-4, 1.0e-3]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "periodic"
y_max = "periodic"
[fluid]
viscosity = 1.0e-3
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e9
restitution = 0.5
friction = 0.5
rolling_friction = 0.1
work_of_adhesion = 1.0e-4
[contact]
tangential = "mindlin"
rolling = "epsd"
adhesion = "jkr"
[[particles]]
layout = "lattice"
material = "glass"
diameter = 1.0e-4
origin = [5.0e-5, 5.0e-5, 5.0001e-5]
spacing = 1.0001e-4
counts = [6, 6, 2]
[[particles]]
layout = "explicit"
material = "glass"
diameter = 1.0e-4
positions = [[3.0e-4, 3.2e-4, 4.0e-4]]
velocities = [[0.3, 0.1, -0.5]]
angular_velocities = [[0.0, 5.0e3, 0.0]]
[run]
end_time = 0.03
output_interval = 1.0e-3
"#;
    let case = Case::parse(text, "hard").expect("valid case");
    let bound = Simulation::new(&case, RunOptions::default()).expect("valid start").figures().stable_step;
    let (max_overlap, sim, imbalance) = run_measured(&format!("{text}time_step = {:e}\n", 0.99 * bound));
    assert!(max_overlap < 0.01);
    // Five steps to a collision: the step's own energy error, second order
    // in the step (measured 5.7e-3 of the dissipated at the bound, 4.4e-4
    // at 0.3 of it), is bounded at 1e-2; at the automatic step (the default)
    // the balance must close as every other hard case's (measured 1.8e-4).
    assert!(imbalance.abs() < 1e-2, "energy imbalance {imbalance:.3e} of the dissipated at the bound");
    run_stably(text);
    let top = sim.particles().position.iter().map(|x| x.z).fold(f64::NEG_INFINITY, f64::max);
    assert!(top < 3.0e-4, "the struck sphere left the bed: z = {top:e} m");
}

/// Runs a coupled case to its end, checking after every fluid step that
/// particle and fluid speeds stay below `speed_bound` (m/s) and that the
/// continuity residual stays within the CG tolerance. Returns the fluid.
fn run_coupled_stably(text: &str, speed_bound: f64) -> Simulation {
    let case = Case::parse(text, "hard").expect("valid case");
    let mut sim = Simulation::new(&case, RunOptions { parallel: true, ..Default::default() }).expect("valid start");
    let n = sim.particles().len();
    let end = case.file.run.end_time;
    let dt = sim.fluid().expect("coupled").settings.time_step;
    let (mut fastest, mut fluid_fastest, mut worst_divergence) = (0.0f64, 0.0f64, 0.0f64);
    while sim.time() < end * (1.0 - 1e-12) {
        sim.advance_to((sim.time() + dt).min(end)).unwrap_or_else(|e| panic!("{e}"));
        let fluid = sim.fluid().expect("coupled");
        fastest = fastest.max(sim.particles().speed.iter().fold(0.0f64, |m, &s| m.max(s)));
        fluid_fastest = fluid_fastest.max(fluid.max_speed());
        worst_divergence = worst_divergence.max(fluid.last.relative_divergence);
        assert!(fastest < speed_bound && fluid_fastest < speed_bound, "speeds {fastest:e}, {fluid_fastest:e} m/s");
        assert!(fluid.last.relative_divergence <= fluid.settings.tolerance, "divergence {worst_divergence:e}");
    }
    let fluid = sim.fluid().expect("coupled");
    println!(
        "{n} particles, {} fluid steps of {dt:.3e} s, {} DEM steps: fastest particle {fastest:.3e} m/s, fluid \
         {fluid_fastest:.3e} m/s, worst continuity residual {worst_divergence:.3e}, max overlap {:.3e} d",
        fluid.steps,
        sim.steps(),
        diagnostics::measure(&sim).max_overlap
    );
    assert_eq!(sim.particles().len(), n, "particles lost");
    sim
}

/// A glass suspension in a viscous liquid in a closed box, coupled.
/// `d` diameter (m), `layout` the particle block, `fluid` extra keys.
fn coupled_box(side: f64, height: f64, layout: &str, fluid: &str, end: f64, interval: f64) -> String {
    format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [{side:e}, {side:e}, {height:e}]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "periodic"
y_max = "periodic"
[fluid]
viscosity = 0.05
density = 1000.0
coupling = true
{fluid}
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e6
restitution = 0.5
[[particles]]
{layout}
[run]
end_time = {end:e}
output_interval = {interval:e}
"#
    )
}

/// Flow forced through a fixed bed at porosity 0.36 (a body-centred cubic
/// stack of immobile spheres, nearest distance 1.02 d) by an imposed
/// inflow: bounded flow, continuity kept, and the pressure drop positive.
#[test]
fn flow_through_a_packed_bed_at_porosity_036_is_stable() {
    let d: f64 = 1.0e-4;
    let a = d * (2.0 * std::f64::consts::PI / 6.0 / 0.64f64).cbrt();
    let side = 8.0 * a;
    let block = |origin: f64| {
        format!(
            "layout = \"lattice\"\nmaterial = \"fixed\"\ndiameter = {d:e}\norigin = [{origin:e}, {origin:e}, \
             {z:e}]\nspacing = {a:e}\ncounts = [8, 8, 12]",
            z = origin + 2.0 * d
        )
    };
    let glass_only = coupled_box(
        side,
        16.0 * a,
        &format!("{}\n[[particles]]\n{}", block(0.25 * a), block(0.75 * a)),
        "cell_size = 2.4e-4\ndrag = \"carman_kozeny\"\ninertia = true\ninflow_velocity = 5.0e-4\n[fluid.boundaries]\nz_min = \
         \"outflow\"\nz_max = \"inflow\"",
        0.01,
        0.001,
    );
    let text = edit(
        &glass_only,
        "[[material]]\nname = \"glass\"",
        "[[material]]\nname = \"fixed\"\ndensity = 2500.0\nmodulus = 1.0e7\nfixed = true\n\n[[material]]\nname = \"glass\"",
    );
    let sim = run_coupled_stably(&text, 1.0);
    let fluid = sim.fluid().expect("coupled");
    let eps_min = fluid.porosity.iter().fold(1.0f64, |m, &e| m.min(e));
    println!("smallest cell porosity {eps_min:.3}");
    assert!(eps_min < 0.45, "the bed should be dense: porosity {eps_min}");
    let [nx, ny, nz] = fluid.grid.cells;
    let layer = |k: usize| (0..nx * ny).map(|c| fluid.pressure[c + nx * ny * k]).sum::<f64>() / (nx * ny) as f64;
    assert!(layer(nz - 1) > layer(0), "the flow must lose pressure through the bed");
}

/// Particle relaxation time 1000x below the fluid step (d = 20 um,
/// tau = 1.1e-6 s, fluid step 1.1e-3 s) in a suspension at solid
/// fraction 0.2: the implicit response keeps the exchange stable.
#[test]
fn relaxation_time_far_below_the_fluid_step_is_stable() {
    let d = 2.0e-5;
    let tau = 2500.0 * d * d / (18.0 * 0.05);
    let side = 16.0 * d;
    let layout = format!(
        "layout = \"random_fill\"\nmaterial = \"glass\"\nsize = {{ distribution = \"monodisperse\", diameter = {d:e} \
         }}\nregion_min = [0.0, 0.0, 0.0]\nregion_max = [{side:e}, {side:e}, {h:e}]\ncount = 1500\nseed = 3",
        h = 24.0 * d
    );
    let fluid = format!("cell_size = {:e}\ntime_step = {:e}", 4.0 * d, 1000.0 * tau);
    let text = coupled_box(side, 32.0 * d, &layout, &fluid, 0.05, 0.01);
    let v_t = 1500.0 * 9.81 * d * d / (18.0 * 0.05);
    run_coupled_stably(&text, 20.0 * v_t);
}

/// Cells of 1.5 d: warned at start, and the run stays stable.
#[test]
fn cells_of_one_and_a_half_diameters_are_warned_and_stable() {
    let d: f64 = 1.0e-4;
    let side = 12.0 * d;
    let layout = format!(
        "layout = \"random_fill\"\nmaterial = \"glass\"\nsize = {{ distribution = \"monodisperse\", diameter = {d:e} \
         }}\nregion_min = [0.0, 0.0, 0.0]\nregion_max = [{side:e}, {side:e}, {h:e}]\ncount = 600\nseed = 8",
        h = 18.0 * d
    );
    let text = coupled_box(side, 24.0 * d, &layout, &format!("cell_size = {:e}", 1.5 * d), 0.05, 0.005);
    let sim = run_coupled_stably(&text, 1e-2);
    let warnings = &sim.fluid().expect("coupled").warnings;
    assert!(warnings.iter().any(|w| w.contains("under 2")), "no warning about small cells: {warnings:?}");
}

/// A suspension at solid fraction 0.5 (a jittered cubic lattice of
/// spacing 1.016 d) settles onto the floor: stable, bounded, no loss.
#[test]
fn dense_suspension_at_half_solid_fraction_settles_onto_a_bed_stably() {
    let d: f64 = 1.0e-4;
    let a = d * (std::f64::consts::PI / 6.0 / 0.5f64).cbrt();
    let side = 10.0 * a;
    let layout = format!(
        "layout = \"lattice\"\nmaterial = \"glass\"\ndiameter = {d:e}\norigin = [{o:e}, {o:e}, {z:e}]\nspacing = \
         {a:e}\ncounts = [10, 10, 16]\njitter = 0.005\nseed = 2",
        o = 0.5 * a,
        z = 0.5 * a + 0.2 * d
    );
    let text = coupled_box(side, 20.0 * a, &layout, "cell_size = 4.0e-4\ndrag = \"di_felice\"", 0.1, 0.01);
    let v_t = 1500.0 * 9.81 * d * d / (18.0 * 0.05);
    run_coupled_stably(&text, 20.0 * v_t);
}

/// A bed collapsing in water stays calm in the coupled model: 512 glass
/// spheres of 50 um (E = 1e5 Pa, as `cases/sedimentation.toml`) on a
/// jittered cubic lattice of spacing 1.12 d on the floor of a closed box
/// slump into a bed of cell porosity below 1/2 whose particles are held by
/// their contacts. There the drag that a lagged exchange left explicit
/// once rang the fluid up to ~3 v_t by 0.2 s; over 0.15-0.3 s the
/// fluid must stay below 0.2 v_t and every particle below v_t (a particle
/// settling alone in still water moves at v_t).
#[test]
fn collapsing_bed_in_water_stays_calm() {
    let d: f64 = 5.0e-5;
    let a = 1.12 * d;
    let side = 8.0 * a;
    let text = format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [{side:e}, {side:e}, 1.0e-3]
[fluid]
viscosity = 1.0e-3
density = 1000.0
coupling = true
cell_size = {cell:e}
drag = "di_felice"
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e5
restitution = 0.3
[[particles]]
layout = "lattice"
material = "glass"
diameter = {d:e}
origin = [{o:e}, {o:e}, {o:e}]
spacing = {a:e}
counts = [8, 8, 8]
jitter = 0.05
seed = 5
[run]
end_time = 0.3
output_interval = 0.05
"#,
        cell = side / 2.0,
        o = 0.5 * a
    );
    let v_t = 1500.0 * 9.81 * d * d / (18.0 * 1.0e-3);
    let mut sim = simulation_with(&text, RunOptions { parallel: true, ..Default::default() });
    let dt = sim.fluid().expect("coupled").settings.time_step;
    let (mut fluid_late, mut particles_late) = (0.0f64, 0.0f64);
    while sim.time() < 0.3 - 1e-9 {
        sim.advance_to((sim.time() + dt).min(0.3)).unwrap_or_else(|e| panic!("{e}"));
        let fluid = sim.fluid().expect("coupled");
        assert!(fluid.last.relative_divergence <= fluid.settings.tolerance);
        if sim.time() > 0.15 {
            fluid_late = fluid_late.max(fluid.max_speed());
            particles_late = particles_late.max(sim.particles().velocity.iter().fold(0.0f64, |m, v| m.max(v.norm())));
        }
    }
    let eps_min = sim.fluid().expect("coupled").porosity.iter().fold(1.0f64, |m, &e| m.min(e));
    println!(
        "collapsing bed: smallest cell porosity {eps_min:.3}; over 0.15-0.3 s fluid {:.2e} v_t, particles {:.2e} v_t",
        fluid_late / v_t,
        particles_late / v_t
    );
    assert!(eps_min < 0.5, "the bed should be dense: porosity {eps_min}");
    assert!(fluid_late < 0.2 * v_t, "fluid at {:.3e} v_t in a slumping bed", fluid_late / v_t);
    assert!(particles_late < v_t, "particles at {:.3e} v_t in a slumping bed", particles_late / v_t);
}
