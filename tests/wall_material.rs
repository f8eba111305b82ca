//! The walls' material (`[wall] modulus`): a sphere resting on the floor
//! sits at the Hertz overlap of its wall pair modulus. Each test states its
//! tolerance and why.

use crate::common::simulation;
use sedem::diagnostics;
use std::f64::consts::PI;

/// Radius (m), density (kg/m^3), effective modulus (Pa) of the sphere, |g|.
const RADIUS: f64 = 5.0e-5;
const DENSITY: f64 = 2500.0;
const MODULUS: f64 = 1.0e11;
const GRAVITY: f64 = 9.81;

/// One 0.1 mm sphere of E = 1e11 Pa released just touching the floor of a
/// 1 mm box in water (decoupled, no buoyancy, undamped: only the drag,
/// tau = 1.4 ms, settles it), with `wall` appended to the case. Returns the
/// floor overlap (m) at rest and the wall pair modulus (Pa) of the table.
fn resting_floor_overlap(wall: &str) -> (f64, f64) {
    let text = format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0e-3, 1.0e-3, 1.0e-3]
[fluid]
viscosity = 1.0e-3
[[material]]
name = "glass"
density = {DENSITY:e}
modulus = {MODULUS:e}
[[particles]]
layout = "explicit"
material = "glass"
diameter = {:e}
positions = [[5.0e-4, 5.0e-4, {RADIUS:e}]]
[run]
end_time = 0.2
output_interval = 0.01
{wall}
"#,
        2.0 * RADIUS
    );
    let mut sim = simulation(&text);
    sim.advance_to(0.2).expect("stable");
    let rest = sim.at_rest_since().expect("the sphere comes to rest");
    let snap = diagnostics::measure(&sim);
    let floor = snap.contacts.iter().find(|c| c.b.is_none() && c.wall == "z_min").expect("a floor contact");
    assert_eq!(snap.contacts.len(), 1, "only the floor touches");
    println!("{wall:?}: at rest from {rest} s after {} steps, floor overlap {:e} m", sim.steps(), floor.overlap);
    let table = &sim.contact().table;
    // The step bound follows the wall modulus (it is the stiffest pair here).
    assert_eq!(table.max_modulus(), table.wall_modulus(0).max(MODULUS));
    (floor.overlap, table.wall_modulus(0))
}

/// Exact Hertz overlap (m) of the sphere's weight on a wall pair modulus
/// `e` (Pa), R* = r: m g = e sqrt(r) h^(3/2).
fn hertz_overlap(e: f64) -> f64 {
    let weight = DENSITY * 4.0 / 3.0 * PI * RADIUS.powi(3) * GRAVITY;
    (weight / (e * RADIUS.sqrt())).powf(2.0 / 3.0)
}

/// Relative error of `simulated` against `exact`.
fn error(simulated: f64, exact: f64) -> f64 {
    (simulated / exact - 1.0).abs()
}

/// Tolerance of a resting overlap: the paper column's 1e-7 (its floor
/// contact has the same sphere and modulus). The drag damps the Hertz
/// oscillation to rest (`rest_tolerance` 1e-5 of the stopping distance v tau
/// leaves an amplitude ~1e-5 / (omega tau) ~ 5e-9 of h), and compensated
/// positions keep the ~7e-12 m overlap to ~1e-9 of itself.
const TOLERANCE: f64 = 1e-7;

/// A rigid floor takes the E_w -> infinity limit 2E of the wall pair
/// modulus: the sphere rests at the Hertz overlap (m g / (2E sqrt(r)))^(2/3),
/// 2^(-2/3) of its overlap on the default floor of its own material
/// (E_pair = E), each within 1e-7, their ratio within 2e-7; also with a
/// contact law on (the full model's contact path).
#[test]
fn sphere_on_a_rigid_floor_rests_at_the_hertz_overlap_of_twice_its_modulus() {
    let (own, own_modulus) = resting_floor_overlap("");
    let (rigid, rigid_modulus) = resting_floor_overlap("[wall]\nmodulus = \"rigid\"");
    assert_eq!(own_modulus, MODULUS);
    assert_eq!(rigid_modulus, 2.0 * MODULUS);
    // The full model's batched contacts (a law on) take the same wall modulus.
    let (frictional, _) = resting_floor_overlap(
        "[wall]\nmodulus = \"rigid\"\n[contact]\ntangential = \"mindlin\"\n\
         [[pair]]\nmaterials = [\"glass\", \"wall\"]\nfriction = 0.3",
    );
    let frictional_error = error(frictional, hertz_overlap(2.0 * MODULUS));
    println!("rigid floor, Mindlin friction on: h {frictional:e} m, rel. error {frictional_error:.3e}");
    assert!(frictional_error < TOLERANCE, "rigid floor with friction off by {frictional_error:.3e}");
    let (own_error, rigid_error) = (error(own, hertz_overlap(MODULUS)), error(rigid, hertz_overlap(2.0 * MODULUS)));
    let ratio_error = error(rigid / own, 2f64.powf(-2.0 / 3.0));
    println!(
        "own floor: h {own:e} m, rel. error {own_error:.3e}; rigid floor: h {rigid:e} m, rel. error \
         {rigid_error:.3e}; ratio {:.12} (2^-2/3 = {:.12}), rel. error {ratio_error:.3e}",
        rigid / own,
        2f64.powf(-2.0 / 3.0)
    );
    assert!(own_error < TOLERANCE, "own-material floor off by {own_error:.3e}");
    assert!(rigid_error < TOLERANCE, "rigid floor off by {rigid_error:.3e}");
    assert!(ratio_error < 2.0 * TOLERANCE, "ratio off by {ratio_error:.3e}");
}

/// A wall of modulus E_w = 3e11 Pa against the sphere's E = 1e11 Pa takes
/// the harmonic mean 2 E E_w / (E + E_w) = 1.5e11 Pa: the sphere rests at
/// that Hertz overlap within 1e-7.
#[test]
fn sphere_on_a_stiffer_wall_rests_at_the_harmonic_mean_overlap() {
    let wall = 3.0e11;
    let (h, modulus) = resting_floor_overlap(&format!("[wall]\nmodulus = {wall:e}"));
    let pair = 2.0 * MODULUS * wall / (MODULUS + wall);
    assert!(error(modulus, pair) < 1e-15, "wall pair modulus {modulus:e} Pa, expected {pair:e} Pa");
    let e = error(h, hertz_overlap(pair));
    println!("E_w {wall:e} Pa: pair {modulus:e} Pa, h {h:e} m, exact {:e} m, rel. error {e:.3e}", hertz_overlap(pair));
    assert!(e < TOLERANCE, "overlap off by {e:.3e}");
}
