//! The filtration layer of a settled bed (decoupled): a monodisperse
//! frictionless bed packs at random close packing, and its fine porosity
//! profile shows the wall oscillation at the medium.

use crate::common::simulation;
use sedem::layer::LayerState;

const D: f64 = 5.0e-5;

/// 800 glass spheres (d = 50 um) settle in water onto the floor of a
/// laterally periodic 8 d x 8 d box (decoupled), 0.6 s, in a fluid of
/// `viscosity` (Pa s) for `time` (s); `laws` adds material keys and a
/// `[contact]` table (empty: frictionless).
fn settled_bed(seed: u64, laws: &str, viscosity: f64, time: f64) -> LayerState {
    let text = format!(
        r#"
gravity = [0.0, 0.0, -9.81]
[domain]
min = [0.0, 0.0, 0.0]
max = [4.0e-4, 4.0e-4, 1.0e-3]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "periodic"
y_max = "periodic"
[fluid]
viscosity = {viscosity:e}
density = 1000.0
cell_size = 1.0e-4
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e5
restitution = 0.3
{laws}
[[particles]]
layout = "random_fill"
material = "glass"
size = {{ distribution = "monodisperse", diameter = 5.0e-5 }}
region_min = [0.0, 0.0, 0.0]
region_max = [4.0e-4, 4.0e-4, 1.0e-3]
count = 800
seed = {seed}
[output]
fields = true
[run]
end_time = {time}
output_interval = {interval}
"#,
        interval = time / 3.0
    );
    let mut sim = simulation(&text);
    sim.advance_to(time).expect("stable");
    sim.measure_layer().expect("layer")
}

/// Mean porosity of the profile between 3 d above the floor and 2 d below
/// the bed top.
fn bulk_porosity(bed: &LayerState) -> f64 {
    let top = bed.diagnostics.cake_height;
    let band: Vec<f64> = (bed.profile.centres().iter().zip(&bed.profile.porosity))
        .filter(|(z, _)| **z > 3.0 * D && **z < top - 2.0 * D)
        .map(|(_, e)| *e)
        .collect();
    band.iter().sum::<f64>() / band.len() as f64
}

/// Bulk porosity between 3 d above the floor and 2 d below the bed top:
/// within 0.36-0.40 (random close packing of frictionless spheres is
/// 0.36), as the mean of three independent beds (one 8 d box holds ~2 d
/// of bulk per diameter of height: single beds scatter by +-0.003).
/// Near the floor the profile oscillates with period ~d: eps -> 1 at the
/// wall, a minimum near d/2 (the first layer's centres), a maximum near d.
#[test]
fn settled_frictionless_bed_packs_randomly_close_with_the_wall_oscillation() {
    let beds: Vec<LayerState> = std::thread::scope(|s| {
        // The first three seeds whose random fill places all 800 spheres.
        let runs: Vec<_> =
            [1, 2, 5].map(|seed| s.spawn(move || settled_bed(seed, "", 1.0e-3, 0.6))).into_iter().collect();
        runs.into_iter().map(|r| r.join().expect("bed run")).collect()
    });
    let mut bulk = Vec::new();
    for bed in &beds {
        let top = bed.diagnostics.cake_height;
        assert!(top > 8.0 * D && top < 12.0 * D, "bed height {:.2} d", top / D);
        let profile = &bed.profile;
        let z = profile.centres();
        bulk.push(bulk_porosity(bed));

        // The wall oscillation over the first 1.5 d.
        let at = |h: f64| profile.porosity[((h / profile.thickness) as usize).min(profile.porosity.len() - 1)];
        assert!(profile.porosity[0] > 0.8, "eps at the wall {:.3}", profile.porosity[0]);
        let (min_z, min_eps) = z
            .iter()
            .zip(&profile.porosity)
            .filter(|(z, _)| **z < 0.8 * D)
            .fold((0.0, 1.0), |(bz, be), (z, e)| if *e < be { (*z, *e) } else { (bz, be) });
        assert!((min_z / D - 0.5).abs() < 0.15 && min_eps < 0.3, "first minimum {min_eps:.3} at {:.2} d", min_z / D);
        let (max_z, max_eps) = z
            .iter()
            .zip(&profile.porosity)
            .filter(|(z, _)| **z > 0.7 * D && **z < 1.3 * D)
            .fold((0.0, 0.0), |(bz, be), (z, e)| if *e > be { (*z, *e) } else { (bz, be) });
        assert!((max_z / D - 1.0).abs() < 0.2 && max_eps > 0.42, "first maximum {max_eps:.3} at {:.2} d", max_z / D);
        assert!(max_eps > at(2.5 * D) - 0.05, "the oscillation decays away from the wall");
    }
    let mean = bulk.iter().sum::<f64>() / bulk.len() as f64;
    println!("bulk porosity of the beds: {bulk:.4?}, mean {mean:.4}");
    assert!((0.36..=0.40).contains(&mean), "bulk porosity {mean:.4} (beds {bulk:.4?})");
}

/// Sliding friction mu_s = 0.3 loosens a bed from random close packing
/// (0.36) to ~0.40-0.44: frictional spheres jam between the random loose
/// packing limit, solid fraction 0.555 (Onoda & Liniger, Phys. Rev. Lett.
/// 64, 1990, 2727), and ~0.60 at mu_s ~ 0.3 (Silbert, Soft Matter 6, 2010,
/// 2918); adhesion on top of it loosens the bed further (DMT, w = 1e-4
/// J/m^2: a pull-off of ~8 buoyant weights). The three beds settle alike,
/// faster than above (mu = 2e-4 Pa s, 0.15 s) to keep the test short (the
/// frictional bed gives the same porosity within 0.001 at the slower
/// settling above); one bed each (single beds scatter by +-0.003, the steps
/// are 0.02 and more). Friction: 0.40-0.44, each step at least 0.02 looser.
#[test]
fn friction_and_adhesion_loosen_the_bed() {
    const FRICTION: &str = "friction = 0.3\n[contact]\ntangential = \"mindlin\"";
    const ADHESION: &str =
        "friction = 0.3\nwork_of_adhesion = 1e-4\n[contact]\ntangential = \"mindlin\"\nadhesion = \"dmt\"";
    let beds: Vec<LayerState> = std::thread::scope(|s| {
        let runs: Vec<_> = ["", FRICTION, ADHESION]
            .map(|laws| s.spawn(move || settled_bed(1, laws, 2.0e-4, 0.15)))
            .into_iter()
            .collect();
        runs.into_iter().map(|r| r.join().expect("bed run")).collect()
    });
    let [plain, friction, adhesion] = [0, 1, 2].map(|k| bulk_porosity(&beds[k]));
    println!(
        "bulk porosity: frictionless {plain:.4}; mu_s = 0.3: {friction:.4}; mu_s = 0.3 + DMT w = 1e-4 J/m^2: {adhesion:.4}"
    );
    assert!((0.40..=0.44).contains(&friction), "frictional bed porosity {friction:.4}");
    assert!(friction > plain + 0.02, "friction must loosen the frictionless bed ({plain:.4})");
    assert!(adhesion > friction + 0.02, "adhesion must loosen the frictional bed: {adhesion:.4}");
}
