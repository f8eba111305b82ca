//! Everything before the first step: the initial particles of a case and
//! their checks (sizes, positions inside the box, no overlap at the start),
//! their body forces, the derived figures and start-up checks
//! (`figures`, `checks`), the coupled fluid and the layer's grid (`fluid`).

pub(crate) mod checks;
pub mod figures;
pub mod fluid;

use crate::case::{Case, CaseError, MaterialSpec, ParticleBlock, SizeSpec};
use crate::fluid::Fluid;
use crate::geometry::Vec3;
use crate::integrate::BodyForces;
use crate::layer::{LayerSettings, LayerSpec};
use crate::particles::{Particles, relaxation_time};
use crate::walls::Domain;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, LogNormal};
use std::collections::HashMap;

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
    check_no_overlap(&particles, domain, &origins)?;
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
            random_fill(size, key, lo, hi, *count, *seed, wraps)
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

/// Random sequential addition: large particles first, each at the first of
/// up to `ATTEMPTS` uniform positions where it overlaps nothing placed.
/// Random sequential placement. Along an axis with `wraps[a] = Some(L)`
/// the region is periodic of length L (centres anywhere, images checked).
fn random_fill(
    size: &SizeSpec,
    key: &str,
    lo: Vec3,
    hi: Vec3,
    count: usize,
    seed: u64,
    wraps: [Option<f64>; 3],
) -> Result<Placed, CaseError> {
    const ATTEMPTS: usize = 20_000;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut diameters = sample_diameters(size, key, count, &mut rng)?;
    diameters.sort_by(|a, b| b.total_cmp(a));
    let d_max = diameters.first().copied().unwrap_or(0.0);
    for axis in 0..3 {
        if hi[axis] - lo[axis] < d_max {
            return Err(CaseError::new(
                format!("{key}.region_max"),
                format!("the fill region is thinner than the largest diameter {d_max} m along axis {axis}"),
                "enlarge the region",
            ));
        }
    }
    let mut grid = SpatialHash::new(d_max);
    let mut placed: Placed = Vec::with_capacity(count);
    for (n, d) in diameters.into_iter().enumerate() {
        let r = d / 2.0;
        let mut found = None;
        for _ in 0..ATTEMPTS {
            let c = Vec3::from_fn(|a, _| match wraps[a] {
                Some(_) => rng.random_range(lo[a]..hi[a]),
                None => rng.random_range(lo[a] + r..=hi[a] - r),
            });
            let free = periodic_images(&c, &wraps).iter().all(|image| {
                grid.nearby(image).all(|k| {
                    let (other, ro, _) = placed[k];
                    (image - other).norm() >= r + ro
                })
            });
            if free {
                found = Some(c);
                break;
            }
        }
        let c = found.ok_or_else(|| {
            CaseError::new(
                format!("{key}.count"),
                format!("could place only {n} of {count} particles without overlap in the fill region"),
                "lower count or enlarge region_min..region_max (random loose fills reach a solid fraction of ~0.3)",
            )
        })?;
        grid.insert(&c, placed.len());
        placed.push((c, r, Vec3::zeros()));
    }
    Ok(placed)
}

/// `x` and its images one period away along the wrapping axes.
fn periodic_images(x: &Vec3, wraps: &[Option<f64>; 3]) -> Vec<Vec3> {
    let mut images = vec![*x];
    for (a, wrap) in wraps.iter().enumerate() {
        if let Some(length) = wrap {
            let shifted: Vec<Vec3> = images
                .iter()
                .flat_map(|y| {
                    [-1.0, 1.0].map(|sign| {
                        let mut z = *y;
                        z[a] += sign * length;
                        z
                    })
                })
                .collect();
            images.extend(shifted);
        }
    }
    images
}

/// A hash of cubic cells for start-up overlap checks (not the time loop's
/// neighbour search, which is `neighbors::NeighborList`).
struct SpatialHash {
    cell: f64,
    cells: HashMap<[i64; 3], Vec<usize>>,
}

impl SpatialHash {
    fn new(cell: f64) -> Self {
        Self { cell, cells: HashMap::new() }
    }
    fn key(&self, x: &Vec3) -> [i64; 3] {
        [0, 1, 2].map(|a| (x[a] / self.cell).floor() as i64)
    }
    fn insert(&mut self, x: &Vec3, k: usize) {
        self.cells.entry(self.key(x)).or_default().push(k);
    }
    fn nearby(&self, x: &Vec3) -> impl Iterator<Item = usize> + '_ {
        let [i, j, k] = self.key(x);
        (-1..=1).flat_map(move |a| {
            (-1..=1).flat_map(move |b| {
                (-1..=1).flat_map(move |c| self.cells.get(&[i + a, j + b, k + c]).into_iter().flatten().copied())
            })
        })
    }
}

fn check_inside(domain: &Domain, x: Vec3, r: f64, o: Origin) -> Result<(), CaseError> {
    let key = format!("particles[{}]", o.block);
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
                key,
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

fn check_no_overlap(p: &Particles, domain: &Domain, origins: &[Origin]) -> Result<(), CaseError> {
    let d_max = p.radius.iter().fold(0.0f64, |m, &r| m.max(2.0 * r));
    let mut grid = SpatialHash::new(d_max.max(f64::MIN_POSITIVE));
    let lengths = domain.lengths();
    let any_periodic = domain.periodic.iter().any(|&b| b);
    for k in 0..p.len() {
        let x = p.position[k];
        let check = |candidate: &Vec3| -> Result<(), CaseError> {
            for other in grid.nearby(candidate) {
                let gap = domain.separation(&x, &p.position[other], &lengths).norm() - p.radius[k] - p.radius[other];
                if gap < 0.0 {
                    let (a, b) = (origins[other], origins[k]);
                    return Err(CaseError::new(
                        format!("particles[{}]", b.block),
                        format!(
                            "particle {} of block {} and particle {} of block {} overlap by {:.3e} m at the start",
                            a.index, a.block, b.index, b.block, -gap
                        ),
                        "space the particles at least one diameter apart (centre to centre)",
                    ));
                }
            }
            Ok(())
        };
        check(&x)?;
        if any_periodic {
            for sx in [-1.0, 0.0, 1.0] {
                for sy in [-1.0, 0.0, 1.0] {
                    for sz in [-1.0, 0.0, 1.0] {
                        let shift = Vec3::new(
                            if domain.periodic[0] { sx * lengths.x } else { 0.0 },
                            if domain.periodic[1] { sy * lengths.y } else { 0.0 },
                            if domain.periodic[2] { sz * lengths.z } else { 0.0 },
                        );
                        if shift != Vec3::zeros() {
                            check(&(x + shift))?;
                        }
                    }
                }
            }
        }
        grid.insert(&x, k);
    }
    Ok(())
}
