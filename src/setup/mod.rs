//! Everything before the first step: the initial particles of a case and
//! their checks (sizes, positions inside the box, no overlap at the start),
//! their body forces, the derived figures and start-up checks
//! (`figures`, `checks`), the coupled fluid and the layer's grid (`fluid`).

pub(crate) mod checks;
pub mod figures;
mod fill;
pub mod fluid;
pub mod precision;

use crate::case::{Case, CaseError, MaterialSpec, ParticleBlock, SizeSpec};
use crate::cells::CellGrid;
use crate::fluid::Fluid;
use crate::geometry::Vec3;
use crate::integrate::BodyForces;
use crate::layer::{LayerSettings, LayerSpec};
use crate::particles::{Particles, relaxation_time};
use crate::walls::Domain;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, LogNormal};
use rayon::prelude::*;

/// The body forces of a case: effective gravity g (1 - rho_f / rho_p) per
/// material (none on fixed ones) and Stokes drag where the fluid is
/// viscous. Fixed particles get no inverse mass (no kick moves them) and,
/// with drag, every particle its Stokes relaxation time.
pub(crate) fn body_forces(case: &Case, particles: &mut Particles) -> BodyForces {
    let fluid = &case.file.fluid;
    let gravity_vec = Vec3::from(case.file.gravity);
    let buoyant = |m: &MaterialSpec| gravity_vec * (1.0 - fluid.density.unwrap_or(0.0) / m.density);
    let gravity = case.file.material.iter().map(|m| if m.fixed { Vec3::zeros() } else { buoyant(m) }).collect();
    for k in 0..particles.len() {
        if case.file.material[particles.material[k] as usize].fixed {
            particles.inv_mass[k] = 0.0;
        }
    }
    let drag = fluid.viscosity > 0.0;
    if drag {
        for k in 0..particles.len() {
            particles.relaxation_time[k] = relaxation_time(particles.mass[k], particles.radius[k], fluid.viscosity);
        }
    }
    BodyForces { gravity, drag }
}

/// The filtration layer's grid and criteria, for cases with fields or a
/// filter (None otherwise): the coupled fluid's grid, or the grid of
/// `fluid.cell_size` in a decoupled run. `d_max` is the largest diameter, m.
pub(crate) fn layer_spec(
    case: &Case,
    domain: &Domain,
    fluid: Option<&Fluid>,
    particles: &Particles,
    d_max: f64,
) -> Result<Option<LayerSpec>, CaseError> {
    if !(case.file.output.fields || case.file.filter.is_some()) {
        return Ok(None);
    }
    let d_min = particles.radius.iter().fold(f64::INFINITY, |m, &r| m.min(2.0 * r));
    let grid = match fluid {
        Some(f) => f.grid.clone(),
        None => fluid::case_grid(case, domain, d_max)?,
    };
    let settings = LayerSettings {
        resolution: case.file.output.profile_resolution.unwrap_or(0.1 * d_min),
        window: d_max,
        cake_solid_fraction: case.file.filter.as_ref().map_or(0.3, |f| f.cake_solid_fraction),
    };
    Ok(Some(LayerSpec { grid, settings }))
}

/// Where a particle came from, for error messages: block index and index in it.
#[derive(Debug, Clone, Copy)]
struct Origin {
    block: usize,
    index: usize,
}

/// The initial particles and, if any block gives them, their angular
/// velocities (rad/s, one per particle).
pub struct Start {
    /// The particles.
    pub particles: Particles,
    /// Initial angular velocities, if some block gives them.
    pub spins: Option<Vec<Vec3>>,
}

/// Generates every block's particles and checks the start is valid.
pub fn build_particles(case: &Case, domain: &Domain) -> Result<Start, CaseError> {
    let mut particles = Particles::default();
    let mut spins = Vec::new();
    let mut spun = false;
    let mut origins = Vec::new();
    for (b, block) in case.file.particles.iter().enumerate() {
        let key = format!("particles[{b}]");
        let material = block_material(block);
        let mat_index = case.material_index(material).ok_or_else(|| {
            CaseError::new(
                format!("{key}.material"),
                format!("no material is named `{material}`"),
                format!(
                    "use one of: {}",
                    case.file.material.iter().map(|m| m.name.as_str()).collect::<Vec<_>>().join(", ")
                ),
            )
        })?;
        let density = case.file.material[mat_index].density;
        let placed = place_block(block, &key, domain)?;
        let block_spins = block_spins(block, &key, placed.len())?;
        spun |= block_spins.is_some();
        for (index, (centre, radius, velocity)) in placed.into_iter().enumerate() {
            particles.push(mat_index as u16, radius, density, centre, velocity);
            spins.push(block_spins.as_ref().map_or(Vec3::zeros(), |s| s[index]));
            origins.push(Origin { block: b, index });
        }
    }
    for (k, &origin) in origins.iter().enumerate() {
        check_inside(domain, particles.position[k], particles.radius[k], origin)?;
    }
    // A random fill places no sphere over another, through the periodic
    // faces too where its region wraps or is no longer than the period: a
    // start of one such fill alone has no pair to check.
    let one_fill = match case.file.particles.as_slice() {
        [ParticleBlock::RandomFill { region_min, region_max, .. }] => (0..3).all(|a| {
            let (length, spans) =
                (domain.max[a] - domain.min[a], region_min[a] <= domain.min[a] && region_max[a] >= domain.max[a]);
            !domain.periodic[a] || spans || region_max[a] - region_min[a] <= length
        }),
        _ => false,
    };
    if !one_fill {
        check_no_overlap(&particles, domain, &origins)?;
    }
    Ok(Start { particles, spins: spun.then_some(spins) })
}

/// The angular velocities an explicit block gives, checked against its
/// `count` positions.
fn block_spins(block: &ParticleBlock, key: &str, count: usize) -> Result<Option<Vec<Vec3>>, CaseError> {
    let ParticleBlock::Explicit { angular_velocities: Some(spins), .. } = block else {
        return Ok(None);
    };
    if spins.len() != count {
        return Err(CaseError::new(
            format!("{key}.angular_velocities"),
            format!("{} angular velocities for {count} positions", spins.len()),
            "give one angular velocity (rad/s) per position, or none",
        ));
    }
    if let Some(bad) = spins.iter().position(|w| !w.iter().all(|c| c.is_finite())) {
        return Err(CaseError::new(
            format!("{key}.angular_velocities[{bad}]"),
            "an angular velocity has a non-finite component",
            "give finite numbers in rad/s",
        ));
    }
    Ok(Some(spins.iter().map(|&w| Vec3::from(w)).collect()))
}

fn block_material(block: &ParticleBlock) -> &str {
    match block {
        ParticleBlock::Explicit { material, .. }
        | ParticleBlock::Column { material, .. }
        | ParticleBlock::Lattice { material, .. }
        | ParticleBlock::RandomFill { material, .. } => material,
    }
}

fn positive(key: String, value: f64, what: &str) -> Result<(), CaseError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CaseError::new(
            key,
            format!("{what} must be positive, got {value}"),
            format!("give a positive {what} in metres"),
        ))
    }
}

type Placed = Vec<(Vec3, f64, Vec3)>;

fn place_block(block: &ParticleBlock, key: &str, domain: &Domain) -> Result<Placed, CaseError> {
    match block {
        ParticleBlock::Explicit { diameter, positions, velocities, .. } => {
            positive(format!("{key}.diameter"), *diameter, "diameter")?;
            if let Some(v) = velocities
                && v.len() != positions.len()
            {
                return Err(CaseError::new(
                    format!("{key}.velocities"),
                    format!("{} velocities for {} positions", v.len(), positions.len()),
                    "give one velocity per position, or none",
                ));
            }
            Ok(positions
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let v = velocities.as_ref().map_or(Vec3::zeros(), |v| Vec3::from(v[i]));
                    (Vec3::from(*p), diameter / 2.0, v)
                })
                .collect())
        }
        ParticleBlock::Column { diameter, base, spacing, count, .. } => {
            positive(format!("{key}.diameter"), *diameter, "diameter")?;
            positive(format!("{key}.spacing"), *spacing, "spacing")?;
            Ok((0..*count)
                .map(|i| {
                    let centre = Vec3::from(*base) + Vec3::new(0.0, 0.0, spacing * i as f64);
                    (centre, diameter / 2.0, Vec3::zeros())
                })
                .collect())
        }
        ParticleBlock::Lattice { diameter, origin, spacing, counts, jitter, seed, .. } => {
            positive(format!("{key}.diameter"), *diameter, "diameter")?;
            positive(format!("{key}.spacing"), *spacing, "spacing")?;
            if !(jitter.is_finite() && *jitter >= 0.0) {
                return Err(CaseError::new(
                    format!("{key}.jitter"),
                    format!("jitter must be >= 0, got {jitter}"),
                    "give the lateral jitter as a fraction of the diameter, e.g. 0.05",
                ));
            }
            let mut rng = ChaCha8Rng::seed_from_u64(*seed);
            let amplitude = jitter * diameter;
            let mut placed = Vec::with_capacity(counts.iter().product());
            for k in 0..counts[2] {
                for j in 0..counts[1] {
                    for i in 0..counts[0] {
                        let mut centre = Vec3::from(*origin) + Vec3::new(i as f64, j as f64, k as f64) * *spacing;
                        if amplitude > 0.0 {
                            centre.x += rng.random_range(-amplitude..=amplitude);
                            centre.y += rng.random_range(-amplitude..=amplitude);
                        }
                        domain.wrap(&mut centre);
                        placed.push((centre, diameter / 2.0, Vec3::zeros()));
                    }
                }
            }
            Ok(placed)
        }
        ParticleBlock::RandomFill { size, region_min, region_max, count, seed, .. } => {
            let (lo, hi) = (Vec3::from(*region_min), Vec3::from(*region_max));
            // A region that spans a periodic axis wraps: no depleted layer at the seam.
            let wraps = [0, 1, 2].map(|a| {
                let spans = lo[a] <= domain.min[a] && hi[a] >= domain.max[a];
                (domain.periodic[a] && spans).then(|| domain.max[a] - domain.min[a])
            });
            fill::random_fill(size, key, lo, hi, *count, *seed, wraps)
        }
    }
}

pub(crate) fn sample_diameters(
    size: &SizeSpec,
    key: &str,
    count: usize,
    rng: &mut ChaCha8Rng,
) -> Result<Vec<f64>, CaseError> {
    let key = format!("{key}.size");
    match *size {
        SizeSpec::Monodisperse { diameter } => {
            positive(format!("{key}.diameter"), diameter, "diameter")?;
            Ok(vec![diameter; count])
        }
        SizeSpec::Uniform { min, max } => {
            positive(format!("{key}.min"), min, "diameter")?;
            positive(format!("{key}.max"), max, "diameter")?;
            if max < min {
                return Err(CaseError::new(format!("{key}.max"), "max is below min", "give min <= max"));
            }
            Ok((0..count).map(|_| if max > min { rng.random_range(min..=max) } else { min }).collect())
        }
        SizeSpec::LogNormal { median, sigma, min, max } => {
            positive(format!("{key}.median"), median, "median diameter")?;
            if !(sigma.is_finite() && sigma >= 0.0) {
                return Err(CaseError::new(
                    format!("{key}.sigma"),
                    format!("sigma must be >= 0, got {sigma}"),
                    "give the standard deviation of ln(d), e.g. 0.3",
                ));
            }
            let lo = min.unwrap_or(median / 10.0);
            let hi = max.unwrap_or(median * 10.0);
            positive(format!("{key}.min"), lo, "diameter")?;
            if !(hi >= lo && median >= lo && median <= hi) {
                return Err(CaseError::new(
                    format!("{key}.max"),
                    format!("truncation [{lo}, {hi}] does not contain the median {median}"),
                    "give min <= median <= max",
                ));
            }
            let dist = LogNormal::new(median.ln(), sigma).map_err(|e| {
                CaseError::new(format!("{key}.sigma"), format!("invalid log-normal: {e}"), "give sigma >= 0")
            })?;
            Ok((0..count)
                .map(|_| {
                    loop {
                        let d: f64 = dist.sample(rng);
                        if (lo..=hi).contains(&d) {
                            break d;
                        }
                    }
                })
                .collect())
        }
    }
}

fn check_inside(domain: &Domain, x: Vec3, r: f64, o: Origin) -> Result<(), CaseError> {
    for axis in 0..3 {
        let periodic = domain.periodic[axis];
        let lo_wall = domain.walls.iter().any(|w| w.axis == axis && w.inward > 0.0);
        let hi_wall = domain.walls.iter().any(|w| w.axis == axis && w.inward < 0.0);
        let lo = domain.min[axis] + if lo_wall { r } else { 0.0 };
        let hi = domain.max[axis] - if hi_wall { r } else { 0.0 };
        let inside = if periodic {
            x[axis] >= domain.min[axis] && x[axis] < domain.max[axis]
        } else {
            x[axis] >= lo && x[axis] <= hi
        };
        if !inside || !x[axis].is_finite() {
            let name = ["x", "y", "z"][axis];
            return Err(CaseError::new(
                format!("particles[{}]", o.block),
                format!(
                    "particle {} of the block (centre {:?} m, radius {r} m) is outside the box along {name} \
                     (its centre must lie in [{lo}, {hi}] m)",
                    o.index,
                    [x.x, x.y, x.z]
                ),
                "move the particle inside the domain, or enlarge [domain]",
            ));
        }
    }
    Ok(())
}

/// Refuses a start where two spheres overlap (through the periodic faces
/// too), naming the pair: of the particles that overlap one placed before
/// them, the first, and the first particle it overlaps. One pass over cells
/// one largest diameter wide.
fn check_no_overlap(p: &Particles, domain: &Domain, origins: &[Origin]) -> Result<(), CaseError> {
    let d_max = p.radius.iter().fold(0.0f64, |m, &r| m.max(2.0 * r));
    let lengths = domain.lengths();
    let cells = CellGrid::new(domain.min, lengths, domain.periodic, d_max.max(f64::MIN_POSITIVE), 2 * p.len() + 64);
    let sorted = cells.sort(&p.position, true);
    // The centres in cell order, so that a cell's neighbours are read from
    // contiguous memory.
    let centre: Vec<Vec3> = sorted.order.par_iter().map(|&k| p.position[k as usize]).collect();
    let radius: Vec<f64> = sorted.order.par_iter().map(|&k| p.radius[k as usize]).collect();
    let gap = |s: usize, t: usize| domain.separation(&centre[s], &centre[t], &lengths).norm() - radius[s] - radius[t];
    // Per particle (in cell order) the first earlier particle it overlaps.
    let first_overlapped = |s: usize| {
        let k = sorted.order[s];
        let mut first: Option<u32> = None;
        for &c in cells.neighbors(sorted.cell[k as usize] as usize).as_slice() {
            for t in sorted.start[c as usize] as usize..sorted.start[c as usize + 1] as usize {
                let j = sorted.order[t];
                if j < k && first.is_none_or(|f| j < f) && gap(s, t) < 0.0 {
                    first = Some(j);
                }
            }
        }
        first.map(|j| (k as usize, j as usize))
    };
    let Some((k, other)) = (0..p.len()).into_par_iter().filter_map(first_overlapped).min() else {
        return Ok(());
    };
    let gap = |k: usize, other: usize| {
        domain.separation(&p.position[k], &p.position[other], &lengths).norm() - p.radius[k] - p.radius[other]
    };
    let (a, b) = (origins[other], origins[k]);
    Err(CaseError::new(
        format!("particles[{}]", b.block),
        format!(
            "particle {} of block {} and particle {} of block {} overlap by {:.3e} m at the start",
            a.index,
            a.block,
            b.index,
            b.block,
            -gap(k, other)
        ),
        "space the particles at least one diameter apart (centre to centre)",
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::{Boundaries, DomainSpec, Face};
    use rand::Rng;

    /// The cell pass names the pair a scan of all pairs names: the first
    /// particle that overlaps an earlier one, and the first of those, with
    /// overlaps through the periodic faces, polydisperse (5:1), in two
    /// blocks; and finds none where there is none.
    #[test]
    fn overlap_check_names_the_pair_an_all_pairs_scan_names() {
        let spec = DomainSpec {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 0.8, 1.2],
            boundaries: Boundaries {
                x_min: Face::Periodic,
                x_max: Face::Periodic,
                y_min: Face::Periodic,
                y_max: Face::Periodic,
                ..Default::default()
            },
        };
        let domain = Domain::new(&spec);
        let lengths = domain.lengths();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut periodic_pairs = 0;
        for trial in 0..60 {
            let n = 5 + 3 * trial;
            let mut p = Particles::default();
            // Two spheres that touch only through the x faces.
            p.push(0, 0.01, 1.0, Vec3::new(0.997, 0.5, 0.5), Vec3::zeros());
            p.push(0, 0.02, 1.0, Vec3::new(0.02 + 0.01 * (trial % 3) as f64, 0.5, 0.5), Vec3::zeros());
            for _ in 2..n {
                let r = if rng.random_bool(0.2) { 0.05 } else { 0.01 };
                let x = Vec3::new(rng.random_range(0.0..1.0), rng.random_range(0.0..0.8), rng.random_range(0.1..1.1));
                p.push(0, r, 1.0, x, Vec3::zeros());
            }
            let origins: Vec<Origin> = (0..n).map(|k| Origin { block: k % 2, index: k / 2 }).collect();
            let overlapping = |k: usize, j: usize| {
                domain.separation(&p.position[k], &p.position[j], &lengths).norm() < p.radius[k] + p.radius[j]
            };
            let expected = (0..n).find_map(|k| (0..k).find(|&j| overlapping(k, j)).map(|j| (k, j)));
            match (check_no_overlap(&p, &domain, &origins), expected) {
                (Ok(()), None) => {}
                (Err(e), Some((k, j))) => {
                    let (a, b) = (origins[j], origins[k]);
                    let named = format!(
                        "particle {} of block {} and particle {} of block {} overlap",
                        a.index, a.block, b.index, b.block
                    );
                    assert!(e.problem.contains(&named), "trial {trial}: {} against {named}", e.problem);
                    periodic_pairs += usize::from((p.position[k] - p.position[j]).norm() > 0.5);
                }
                (got, expected) => panic!("trial {trial}: {got:?} against {expected:?}"),
            }
        }
        assert!(periodic_pairs > 0, "the test must cover a pair through the periodic faces");
    }
    /// A fill whose region is longer than a periodic axis but does not span
    /// it checks no images, so its start is checked for overlaps through
    /// the periodic faces: some seed places two spheres that overlap there,
    /// and that start is refused.
    #[test]
    fn a_fill_longer_than_its_period_is_checked_through_the_faces() {
        let mut refused = 0;
        for seed in 0..40 {
            let text = format!(
                r#"
name = "long_fill"
gravity = [0.0, 0.0, -9.81]
[domain]
min = [0.0, 0.0, 0.0]
max = [1.0, 1.0, 1.0]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "wall"
y_max = "wall"
z_min = "wall"
z_max = "wall"
[fluid]
viscosity = 1.0e-3
[[material]]
name = "m"
density = 2500.0
modulus = 1.0e7
[[particles]]
layout = "random_fill"
material = "m"
size = {{ distribution = "monodisperse", diameter = 0.4 }}
region_min = [-0.2, 0.29, 0.29]
region_max = [0.9, 0.71, 0.71]
count = 2
seed = {seed}
[run]
end_time = 1.0e-3
output_interval = 1.0e-3
"#
            );
            let case = Case::parse(&text, "long_fill").expect("valid case");
            let domain = Domain::new(&case.file.domain);
            match build_particles(&case, &domain) {
                Ok(start) => {
                    let p = &start.particles;
                    let gap = domain.separation(&p.position[0], &p.position[1], &domain.lengths()).norm() - 0.4;
                    assert!(gap >= 0.0, "seed {seed}: overlap {gap:e} m through the x faces");
                }
                Err(e) => {
                    assert!(e.problem.contains("overlap"), "seed {seed}: {}", e.problem);
                    refused += 1;
                }
            }
        }
        assert!(refused > 0, "some seed must place the two spheres across the x faces");
    }
}
