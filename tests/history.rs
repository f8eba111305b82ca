//! Contact history across neighbour-list rebuilds that remove or add
//! particles: every surviving contact keeps its own springs, to the bit.

use crate::common::simulation;
use sedem::contact_state::ContactState;
use sedem::simulation::Simulation;

/// Diameter of the spheres, m: a power of two, so that centres one
/// diameter apart touch exactly (the start may not overlap).
const D: f64 = 1.0 / 1024.0;

/// A column of five frictional, adhesive (DMT) glass spheres stacked along
/// z one diameter apart, each faster downwards than the one below it and
/// spinning about x at its own rate, in a box periodic in x and y whose
/// floor is open: the spheres collide, stick, wind their tangential and
/// rolling springs, and the column falls out through the floor, its lowest
/// sphere leaving while it touches the next.
fn column() -> Simulation {
    let positions: Vec<String> = (0..5).map(|k| format!("[0.004, 0.004, {:e}]", 0.003 + k as f64 * D)).collect();
    let velocities: Vec<String> = (0..5).map(|k| format!("[0.0, 0.0, {:e}]", -0.02 * k as f64)).collect();
    let spins: Vec<String> = (0..5).map(|k| format!("[{:e}, 0.0, 0.0]", 40.0 * (k as f64 - 2.0))).collect();
    let text = format!(
        r#"
[domain]
min = [0.0, 0.0, 0.0]
max = [0.008, 0.008, 0.012]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "periodic"
y_max = "periodic"
z_min = "open"
[fluid]
viscosity = 0.0
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e8
restitution = 0.3
friction = 0.5
rolling_friction = 0.1
work_of_adhesion = 0.5
[contact]
tangential = "mindlin"
rolling = "epsd"
adhesion = "dmt"
[[particles]]
layout = "explicit"
material = "glass"
diameter = {D:e}
positions = [{}]
velocities = [{}]
angular_velocities = [{}]
[run]
end_time = 0.1
output_interval = 0.01
"#,
        positions.join(", "),
        velocities.join(", "),
        spins.join(", ")
    );
    simulation(&text)
}

/// The touching contacts as (lower id, higher id, state seen from the
/// lower id), ordered by the ids.
fn carried(sim: &Simulation) -> Vec<(u32, u32, ContactState)> {
    let carried = sim.contact().carry_history(sim.neighbors(), &sim.particles().id).expect("the case has history laws");
    carried.contacts().collect()
}

/// The bits of a contact's springs and stamp.
fn bits(c: &(u32, u32, ContactState)) -> (u32, u32, [u64; 8]) {
    let s = &c.2;
    let v = [s.spring.x, s.spring.y, s.spring.z, s.rolling.x, s.rolling.y, s.rolling.z, s.contact_root];
    let mut out = [0u64; 8];
    for (o, x) in out.iter_mut().zip(v) {
        *o = x.to_bits();
    }
    out[7] = s.seen;
    (c.0, c.1, out)
}

/// The column sticks together while it falls: every neighbouring pair
/// touches with wound springs before the floor is reached.
fn stuck_column() -> Simulation {
    let mut sim = column();
    sim.advance_to(0.01).expect("stable");
    let contacts = carried(&sim);
    assert_eq!(contacts.len(), 4, "the five spheres should stick in a column: {contacts:?}");
    assert!(contacts.iter().all(|c| c.2.spring.norm() > 0.0 && c.2.rolling.norm() > 0.0), "{contacts:?}");
    sim
}

/// A sphere removed from a slot that is not the last leaves every other
/// contact's springs as they were, to the bit, keyed to the same pair of
/// particles.
#[test]
fn removing_a_sphere_keeps_its_neighbours_springs() {
    let mut sim = stuck_column();
    // The first slot: removing it shifts every later slot.
    let slot = 0;
    let removed = sim.particles().id[slot];
    let last = sim.particles().len() - 1;
    let before: Vec<_> = carried(&sim).iter().filter(|c| c.0 != removed && c.1 != removed).map(bits).collect();
    assert!(!before.is_empty());
    sim.rearrange(|p| p.position[slot].z = -D);
    assert_eq!(sim.lost(), 1);
    assert!(!sim.particles().id.contains(&removed));
    let after: Vec<_> = carried(&sim).iter().map(bits).collect();
    assert_eq!(after, before, "sphere {removed} removed from slot {slot} of {}", last + 1);
}

/// The column falls out through the open floor one sphere at a time, each
/// leaving while it still touches the sphere above: the run carries the
/// history across every removal and ends with the box empty.
#[test]
fn spheres_leaving_in_contact_through_an_open_face() {
    let mut sim = stuck_column();
    let mut left_in_contact = 0;
    while !sim.particles().is_empty() && sim.time() < 0.1 {
        let touching_before = carried(&sim);
        let ids_before = sim.particles().id.clone();
        sim.step(1.0).expect("stable");
        for id in ids_before.iter().filter(|id| !sim.particles().id.contains(id)) {
            left_in_contact += usize::from(touching_before.iter().any(|c| c.0 == *id || c.1 == *id));
        }
    }
    assert_eq!(sim.lost(), 5, "every sphere should have left by t = {} s", sim.time());
    assert!(left_in_contact >= 3, "only {left_in_contact} spheres left while in contact");
}
