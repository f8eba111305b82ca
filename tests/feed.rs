//! The continuous particle feed: it brings the solid volume its suspension
//! carries, places particles without overlap, and grows the cake beyond
//! the initial load.

use crate::common::{edit, simulation};
use sedem::diagnostics;

/// A laterally periodic box of 0.4 mm x 0.4 mm x 1 mm on a filter medium:
/// 100 spheres of 50 um at the start, a feed of `solid_fraction` with an
/// inflow of 5 mm/s until `until` (s), run to `end` (s).
fn feed_case(coupling: bool, solid_fraction: f64, until: f64, end: f64) -> String {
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
coupling = {coupling}
cell_size = 2.0e-4
drag = "carman_kozeny"
inflow_velocity = 5.0e-3
[fluid.boundaries]
z_max = "inflow"
[filter]
resistance = 1.0e10
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e5
restitution = 0.3
[[particles]]
layout = "random_fill"
material = "glass"
size = {{ distribution = "monodisperse", diameter = 5.0e-5 }}
region_min = [0.0, 0.0, 0.0]
region_max = [4.0e-4, 4.0e-4, 3.0e-4]
count = 100
seed = 3
[feed]
material = "glass"
size = {{ distribution = "monodisperse", diameter = 5.0e-5 }}
solid_fraction = {solid_fraction}
until = {until}
seed = 4
[run]
end_time = {end}
output_interval = 0.05
"#
    )
}

fn volume(d: f64) -> f64 {
    std::f64::consts::PI / 6.0 * d * d * d
}

/// Decoupled (the paper's pure-Stokes deposition): a feed of solid
/// fraction 0.05 for 0.15 s owes 0.05 x 5 mm/s x 0.16 mm^2 x 0.15 s =
/// 6e-12 m^3 (92 spheres). It brings that within one sphere's volume, every
/// fed sphere lands on the cake (none lost, overlaps under 1 % d), and the
/// cake grows with the mass deposited: its height over the initial load's
/// cake within 20 % of the mass ratio.
#[test]
fn feed_brings_its_solid_and_grows_the_cake() {
    let mut sim = simulation(&feed_case(false, 0.05, 0.15, 0.7));
    sim.advance_to(0.3).expect("stable");
    // The initial load alone: settled on the medium by now, and the first
    // fed spheres (in at 0.95 mm, falling at 2 mm/s) have not reached it.
    let first = sim.measure_layer().expect("a filter case measures its layer").diagnostics;
    let initial_mass = sim.particles().mass.iter().take(sim.initial_count()).sum::<f64>();
    sim.advance_to(0.7).expect("stable");
    let last = sim.measure_layer().expect("layer").diagnostics;
    let feed = sim.feed().expect("the case feeds");
    let owed = 0.05 * 5.0e-3 * 4.0e-4 * 4.0e-4 * 0.15;
    let d = 5.0e-5;
    println!(
        "fed {} spheres, {:.4e} m^3 of {owed:.4e} owed; cake {:.3e} m of {:.3e} kg at 0.3 s, {:.3e} m of {:.3e} kg \
         at 0.7 s",
        feed.fed, feed.fed_volume, first.cake_height, first.cake_mass, last.cake_height, last.cake_mass
    );
    assert!((feed.fed_volume - owed).abs() <= volume(d), "fed {:.4e} m^3 of {owed:.4e}", feed.fed_volume);
    assert_eq!(sim.particles().len(), sim.initial_count() + feed.fed, "every fed sphere is in the box");
    assert_eq!(sim.lost(), 0);
    let highest = sim.particles().position.iter().fold(0.0f64, |m, x| m.max(x.z));
    assert!(highest < last.cake_height + d, "a sphere at {highest:.3e} m has not landed on the cake");
    assert!((first.cake_mass - initial_mass).abs() < 1e-3 * initial_mass, "the initial load should have settled");
    let growth = (last.cake_height / first.cake_height) / (last.cake_mass / first.cake_mass);
    assert!((growth - 1.0).abs() < 0.2, "cake height over mass changed by {growth:.3}");
    let max_overlap = diagnostics::measure(&sim).max_overlap;
    assert!(max_overlap < 0.01, "overlap {max_overlap:.3e} d");
}

/// A fed sphere that finds no free place waits for the next insertion:
/// the feed never overlaps what is there, and the owed volume it could not
/// place stays owed.
#[test]
fn a_full_slab_makes_the_feed_wait() {
    // Solid fraction 0.3 at 5.6 mm/s entry, in still fluid where the
    // spheres slow to 2 mm/s: the slab fills faster than it clears.
    let mut sim = simulation(&feed_case(false, 0.3, 1.0, 0.1));
    sim.advance_to(0.1).expect("stable");
    let feed = sim.feed().expect("the case feeds");
    let owed = feed.owed_volume();
    println!("fed {:.4e} m^3 of {owed:.4e} owed", feed.fed_volume);
    assert!(feed.fed_volume < owed - volume(5.0e-5), "the slab should have filled");
    assert!(feed.fed > 0);
    let max_overlap = diagnostics::measure(&sim).max_overlap;
    assert!(max_overlap < 0.01, "overlap {max_overlap:.3e} d");
}

/// The feed with friction: every insertion appends spheres and rebuilds
/// the list while the initial load's contacts carry tangential springs;
/// the run goes on across every insertion, and the contacts of the bed
/// keep their springs through them.
#[test]
fn the_feed_carries_the_contact_history() {
    let text = edit(&feed_case(false, 0.05, 0.15, 0.3), "restitution = 0.3", "restitution = 0.3\nfriction = 0.5")
        + "[contact]\ntangential = \"mindlin\"\n";
    let mut sim = simulation(&text);
    sim.advance_to(0.3).expect("stable");
    let feed = sim.feed().expect("the case feeds");
    assert!(feed.fed > 10, "only {} fed", feed.fed);
    let carried = sim.contact().carry_history(sim.neighbors(), &sim.particles().id).expect("history");
    let wound = carried.contacts().filter(|c| c.2.spring.norm() > 0.0).count();
    assert!(wound > 50, "{wound} contacts with a spring");
}
