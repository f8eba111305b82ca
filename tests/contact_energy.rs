//! Energy of contacts with the full model: no impact gains energy, at the
//! largest accepted fixed step or at the automatic one, and the energy
//! balance (kinetic + potential + stored in the contacts + dissipated by
//! drag and by the contact laws) holds over a whole run.

use crate::common::simulation;
use sedem::case::Case;
use sedem::diagnostics;
use sedem::simulation::Simulation;

/// Diameter of the spheres, m.
const D: f64 = 1.0e-3;

/// Two equal undamped frictional (mu_s = 10: they stick) glass spheres of
/// Poisson ratio `nu` in free space, each at 0.1 m/s towards the other,
/// offset sideways by half a diameter, with the extra `[run]` keys `run`.
fn oblique_pair(nu: f64, run: &str) -> String {
    let dx = (1.0f64 - 0.25).sqrt() * D + 1e-5;
    format!(
        r#"
gravity = [0.0, 0.0, 0.0]
[domain]
min = [0.0, 0.0, 0.0]
max = [0.01, 0.01, 0.01]
[fluid]
viscosity = 0.0
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e9
poisson_ratio = {nu}
friction = 10.0
[contact]
tangential = "mindlin"
[[particles]]
layout = "explicit"
material = "glass"
diameter = {D:e}
positions = [[{x0:e}, 5.0e-3, 5.0e-3], [{x1:e}, 5.5e-3, 5.0e-3]]
velocities = [[0.1, 0.0, 0.0], [-0.1, 0.0, 0.0]]
[run]
end_time = 2.0e-4
output_interval = 2.0e-4
{run}
"#,
        x0 = 5.0e-3 - 0.5 * dx,
        x1 = 5.0e-3 + 0.5 * dx,
    )
}

/// The case's `run.end_time`, s.
fn end_time(text: &str) -> f64 {
    Case::parse(text, "energy").expect("valid case").file.run.end_time
}

/// Kinetic energy, translational and rotational, J.
fn kinetic(sim: &Simulation) -> f64 {
    diagnostics::measure(sim).kinetic
}

/// Two spheres closing at twice the expected impact speed, their
/// tangential spring oscillating through the spins faster than the normal
/// mode (sqrt(3.5 k_t / k_n) = 1.73 times at nu = 0.25, 2.14 at -0.9): at
/// 0.99 of the printed stable step the impact must not gain energy. Those
/// contacts are undamped and stick throughout, so the converged impact
/// keeps all but the spring's losses to its changing stiffness:
/// after / before <= 1 (tolerance 1e-12, the rounding of the sums).
#[test]
fn no_oblique_impact_gains_energy_at_the_stable_step() {
    for nu in [0.25, -0.5, -0.9] {
        let bound = simulation(&oblique_pair(nu, "")).figures().stable_step;
        let mut sim = simulation(&oblique_pair(nu, &format!("time_step = {:e}", 0.99 * bound)));
        let before = kinetic(&sim);
        sim.advance_to(2.0e-4).expect("stable");
        assert!(diagnostics::measure(&sim).contacts.is_empty(), "the spheres should have parted");
        let ratio = kinetic(&sim) / before;
        println!("nu = {nu}: stable step {bound:.3e} s, kinetic energy after / before {ratio:.6}");
        assert!(ratio <= 1.0 + 1e-12, "nu = {nu}: the impact gained {:.3e} of its energy", ratio - 1.0);
    }
}

/// An undamped glass sphere (d = 1 mm) hitting the floor at 0.1 m/s
/// obliquely, at tan(theta) = `tangent` of its tangential to normal speed,
/// with friction `mu`, in free space otherwise.
fn oblique_landing(tangent: f64, mu: f64) -> String {
    let v = 0.1;
    let (vt, vn) = (v * tangent / (1.0 + tangent * tangent).sqrt(), v / (1.0 + tangent * tangent).sqrt());
    format!(
        r#"
gravity = [0.0, 0.0, 0.0]
[domain]
min = [0.0, 0.0, 0.0]
max = [0.2, 0.01, 0.01]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
[fluid]
viscosity = 0.0
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e9
poisson_ratio = 0.25
friction = {mu}
[contact]
tangential = "mindlin"
[[particles]]
layout = "explicit"
material = "glass"
diameter = {D:e}
positions = [[0.01, 5.0e-3, {z:e}]]
velocities = [[{vt:e}, 0.0, {vn:e}]]
[run]
end_time = {end:e}
output_interval = {end:e}
"#,
        z = 0.5 * D + 2e-6,
        vn = -vn,
        end = 4e-6 / vn + 1e-4,
    )
}

/// A fully sticking (mu_s = 1000) undamped sphere landing at any angle
/// (tan(theta) from 0.1 to 8) at the automatic step: the spring starts
/// from the moment of contact and keeps its force as the contact grows, so
/// the impact cannot gain energy (after / before <= 1, tolerance 1e-12 for
/// the rounding of the sums); what it loses is booked as dissipated by the
/// contact. The balance holds within 3e-3 of the impact energy: the spring
/// energy left at the last evaluation that touched (its contact radius is
/// small but not zero then) is lost when the sphere parts between two
/// evaluations, unbooked (measured 2.3e-3 at most here, at 40 and at 160
/// steps per collision alike).
#[test]
fn no_sticking_landing_gains_energy_at_the_automatic_step() {
    let mut worst: f64 = 0.0;
    for tangent in [0.1, 0.3, 0.6, 1.0, 1.5, 2.0, 3.0, 5.0, 8.0] {
        let mut sim = simulation(&oblique_landing(tangent, 1000.0));
        let before = kinetic(&sim);
        sim.advance_to(end_time(&oblique_landing(tangent, 1000.0))).expect("stable");
        let last = diagnostics::measure(&sim);
        assert!(last.contacts.is_empty(), "tan {tangent}: the sphere should have left the floor");
        let ratio = last.kinetic / before;
        let balance = (last.kinetic + last.contact_dissipated - before) / before;
        println!("tan(theta) = {tangent}: after / before {ratio:.6}, balance {balance:.2e}");
        worst = worst.max(ratio);
        assert!(ratio <= 1.0 + 1e-12, "tan {tangent}: the landing gained {:.3e} of its energy", ratio - 1.0);
        assert!(balance.abs() < 3e-3, "tan {tangent}: the booked dissipation misses {balance:.3e} of the energy");
    }
    println!("largest after / before {worst:.6}");
}

/// A damped (restitution 0.5), frictional, rolling-resistant, adhesive
/// (`adhesion`) pile of 60 glass spheres settling in water onto the floor:
/// kinetic + potential + stored in the contacts + dissipated by drag and by
/// the contact laws stays at its start value. The worst departure over the
/// run, at every output time, is held under 1 % of the energy dissipated
/// by the end (the unbooked part: springs parting between evaluations, and
/// the step's error).
fn pile(adhesion: &str) -> String {
    format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [4.0e-4, 4.0e-4, 1.0e-3]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "periodic"
y_max = "periodic"
[fluid]
viscosity = 1.0e-3
density = 1000.0
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e5
restitution = 0.5
poisson_ratio = 0.22
friction = 0.3
rolling_friction = 0.1
work_of_adhesion = 1.0e-4
[contact]
tangential = "mindlin"
rolling = "epsd"
adhesion = "{adhesion}"
[[particles]]
layout = "random_fill"
material = "glass"
size = {{ distribution = "monodisperse", diameter = 5.0e-5 }}
region_min = [0.0, 0.0, 0.0]
region_max = [4.0e-4, 4.0e-4, 4.0e-4]
count = 60
seed = 2
[run]
end_time = 0.15
output_interval = 0.005
"#
    )
}

#[test]
fn a_damped_frictional_adhesive_pile_keeps_its_energy_balance() {
    for adhesion in ["dmt", "jkr"] {
        let mut sim = simulation(&pile(adhesion));
        let start = diagnostics::measure(&sim).mechanical();
        let mut worst: f64 = 0.0;
        for k in 1..=30 {
            sim.advance_to(k as f64 * 0.005).expect("stable");
            let now = diagnostics::measure(&sim);
            worst = worst.max((now.mechanical() + now.total_dissipated() - start).abs());
        }
        let last = diagnostics::measure(&sim);
        println!(
            "{adhesion}: dissipated {:.3e} J by drag, {:.3e} J by the contacts; worst imbalance {worst:.3e} J \
             ({:.2e} of the dissipated)",
            last.dissipated,
            last.contact_dissipated,
            worst / last.total_dissipated()
        );
        assert!(last.contact_dissipated > 0.0 && last.contacts.len() > 60, "{adhesion}: the pile should have settled");
        assert!(worst < 1e-2 * last.total_dissipated(), "{adhesion}: imbalance {worst:.3e} J");
    }
}
