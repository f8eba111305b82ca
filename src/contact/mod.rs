//! Contact forces between spheres and between spheres and walls.
//!
//! A contact model is composed from small laws (`normal`, `damping`; the
//! tangential, rolling and adhesion laws join here). The force loop is
//! generic over the damping law and over whether the step control needs
//! contact statistics, and the [`ContactModel`] picks the instance once per
//! step, so a law that is off is not in the loop.

pub mod damping;
pub mod normal;
pub mod overlap;

use crate::case::Case;
use crate::neighbors::NeighborList;
use crate::particles::{Particles, Vec3};
use crate::walls::Domain;
use damping::{NormalDamping, Undamped, Viscoelastic};
use rayon::prelude::*;

/// Pair coefficients by material pair.
#[derive(Debug, Clone)]
pub struct PairTable {
    materials: usize,
    /// Effective modulus of each material pair, Pa (harmonic mean of the two
    /// materials' moduli, which is exact for the paper's E between like
    /// materials); a wall takes the particle's own modulus.
    modulus: Vec<f64>,
    /// Damping coefficient alpha of each pair (restitution sqrt(e_i e_j)).
    alpha: Vec<f64>,
    /// Modulus against a wall, per material, Pa.
    wall_modulus: Vec<f64>,
    /// Damping coefficient against a wall, per material.
    wall_alpha: Vec<f64>,
}

impl PairTable {
    /// Builds the table from the case's materials.
    pub fn new(case: &Case) -> PairTable {
        let mats = &case.file.material;
        let n = mats.len();
        let restitution: Vec<f64> = mats.iter().map(|m| m.restitution.unwrap_or(1.0)).collect();
        let mut modulus = vec![0.0; n * n];
        let mut alpha = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let (ea, eb) = (mats[a].modulus, mats[b].modulus);
                modulus[a * n + b] = 2.0 * ea * eb / (ea + eb);
                alpha[a * n + b] = damping::alpha_for_restitution((restitution[a] * restitution[b]).sqrt());
            }
        }
        let wall_alpha = restitution.iter().map(|&e| damping::alpha_for_restitution(e)).collect();
        PairTable { materials: n, modulus, alpha, wall_modulus: mats.iter().map(|m| m.modulus).collect(), wall_alpha }
    }

    /// Pair modulus of materials `a`, `b`, Pa.
    #[inline(always)]
    pub fn modulus(&self, a: u16, b: u16) -> f64 {
        self.modulus[a as usize * self.materials + b as usize]
    }

    /// Wall modulus of material `a`, Pa.
    #[inline(always)]
    pub fn wall_modulus(&self, a: u16) -> f64 {
        self.wall_modulus[a as usize]
    }

    /// Whether any pair is damped.
    pub fn damped(&self) -> bool {
        self.alpha.iter().chain(&self.wall_alpha).any(|&a| a > 0.0)
    }

    /// Largest pair or wall modulus, Pa.
    pub fn max_modulus(&self) -> f64 {
        self.modulus.iter().chain(&self.wall_modulus).fold(0.0, |m, &e| m.max(e))
    }
}

/// What the force loop learned about the contacts, for step control and
/// failure detection.
#[derive(Debug, Clone, Copy)]
pub struct ContactStats {
    /// Number of touching (particle, neighbour-or-wall) entries; pair contacts
    /// count twice, once from each side.
    pub touching: usize,
    /// Largest squared impact measure (adaptive step only) q^2 = (K/m*)^4 v_eff^2 over the
    /// contacts, where v_eff^2 = v_n^2 + 2 U / m* (closing speed plus stored
    /// elastic energy): the shortest collision time now in progress is
    /// `normal::collision_time_from_measure(q)`.
    pub impact_measure: f64,
    /// Sum of the overlaps of the touching entries, m.
    pub overlap_sum: f64,
    /// Smallest time in which a listed pair, or a sphere and a wall, that do
    /// not touch could close their gap at their relative speed plus what
    /// gravity can add ([`closing_time`]), s; only pairs that could close
    /// within the [`Horizon`] are timed (adaptive step only; infinite if none).
    pub min_closing_time: f64,
    /// Largest overlap relative to the smaller diameter, and its slot.
    pub max_overlap: (f64, usize),
}

impl ContactStats {
    /// No contact seen.
    pub fn none() -> Self {
        ContactStats {
            touching: 0,
            impact_measure: 0.0,
            overlap_sum: 0.0,
            min_closing_time: f64::INFINITY,
            max_overlap: (0.0, usize::MAX),
        }
    }
    fn merge(self, o: Self) -> Self {
        ContactStats {
            touching: self.touching + o.touching,
            impact_measure: self.impact_measure.max(o.impact_measure),
            overlap_sum: self.overlap_sum + o.overlap_sum,
            min_closing_time: self.min_closing_time.min(o.min_closing_time),
            max_overlap: if o.max_overlap.0 > self.max_overlap.0 { o.max_overlap } else { self.max_overlap },
        }
    }
}

/// The composed contact model of a case.
#[derive(Debug, Clone)]
pub struct ContactModel {
    /// Coefficients by material pair.
    pub table: PairTable,
    damping: DampingLaw,
    /// The new forces are written here, then swapped with the particles'.
    next_force: Vec<Vec3>,
}

#[derive(Debug, Clone, Copy)]
enum DampingLaw {
    Undamped,
    Viscoelastic,
}

impl ContactModel {
    /// Composes the model of a case: damping only if a material asks for it.
    pub fn new(case: &Case) -> ContactModel {
        let table = PairTable::new(case);
        let damping = if table.damped() { DampingLaw::Viscoelastic } else { DampingLaw::Undamped };
        ContactModel { table, damping, next_force: Vec::new() }
    }

    /// Human-readable list of the laws in use.
    pub fn describe(&self) -> String {
        match self.damping {
            DampingLaw::Undamped => "Hertz normal (undamped)".into(),
            DampingLaw::Viscoelastic => "Hertz normal + Tsuji viscoelastic damping".into(),
        }
    }

    /// Computes every particle's contact force into `particles.force`.
    /// `time` (s) stamps first contacts. Given a `horizon` the loop also
    /// measures the closing times and impact measure that the adaptive step
    /// needs; `parallel` runs on the rayon pool.
    ///
    /// Velocity-dependent laws see each velocity as it will be after the
    /// coming half kick of `half_step` (s), predicted with the previous
    /// force, less the scheme's rest velocity -g_eff dt^2 / (12 tau) (the
    /// synchronised velocity at its exact fixed point; `gravity` is g_eff per
    /// material). The drift carries gravity, so right after it a resting
    /// particle seems to move at ~g dt against its support; a damping law fed
    /// that velocity would carry part of the weight, and the elastic contacts
    /// (the floor) would carry less than the weight by ~(damping rate) dt / 2.
    #[allow(clippy::too_many_arguments)]
    pub fn compute(
        &mut self,
        particles: &mut Particles,
        neighbors: &NeighborList,
        domain: &Domain,
        time: f64,
        half_step: f64,
        gravity: &[Vec3],
        horizon: Option<Horizon>,
        parallel: bool,
    ) -> ContactStats {
        let track_gaps = horizon.is_some();
        let horizon = horizon.unwrap_or(Horizon { gravity: 0.0, time: 0.0 });
        let kernel = match (self.damping, track_gaps) {
            (DampingLaw::Undamped, false) => forces::<Undamped, false>,
            (DampingLaw::Undamped, true) => forces::<Undamped, true>,
            (DampingLaw::Viscoelastic, false) => forces::<Viscoelastic, false>,
            (DampingLaw::Viscoelastic, true) => forces::<Viscoelastic, true>,
        };
        let mut next = std::mem::take(&mut self.next_force);
        next.resize(particles.len(), Vec3::zeros());
        let step = Step { time, half_step, gravity, horizon };
        let stats = kernel(&self.table, particles, &mut next, neighbors, domain, step, parallel);
        std::mem::swap(&mut particles.force, &mut next);
        self.next_force = next;
        stats
    }
}

/// One touching contact, seen from particle `i`.
struct Touch {
    /// Overlap, m.
    overlap: f64,
    /// Unit normal pointing from the other body to `i`.
    unit: Vec3,
    /// Velocity of `i` relative to the other body, m/s.
    relative_velocity: Vec3,
    /// R*, m.
    reduced_radius: f64,
    /// 1 / m*, 1/kg.
    inv_reduced_mass: f64,
    /// Pair modulus, Pa.
    modulus: f64,
    /// Pair damping coefficient.
    alpha: f64,
    /// Smaller diameter of the two (a wall counts as larger), m.
    smaller_diameter: f64,
}

/// Force on `i` from one contact; records the contact in `stats` (the
/// impact measure only for the adaptive step) and stamps the particle's
/// first contact time.
#[inline(always)]
fn contact_force<D: NormalDamping, const ADAPTIVE: bool>(
    c: &Touch,
    i: usize,
    time: f64,
    stats: &mut ContactStats,
    first: &mut f64,
) -> Vec3 {
    let k = normal::stiffness(c.modulus, c.reduced_radius);
    let sqrt_h = c.overlap.sqrt();
    let approach = -c.relative_velocity.dot(&c.unit);
    let mut magnitude = normal::force(k, c.overlap, sqrt_h);
    if D::ACTIVE {
        magnitude = (magnitude + D::force(c.alpha, k, 1.0 / c.inv_reduced_mass, sqrt_h, approach)).max(0.0);
    }
    let k_over_m = k * c.inv_reduced_mass;
    let v_eff2 = approach * approach + 0.8 * k_over_m * c.overlap * c.overlap * sqrt_h;
    let k_over_m2 = k_over_m * k_over_m;
    stats.touching += 1;
    stats.overlap_sum += c.overlap;
    stats.impact_measure = stats.impact_measure.max(k_over_m2 * k_over_m2 * v_eff2);
    if c.overlap > stats.max_overlap.0 * c.smaller_diameter {
        stats.max_overlap = (c.overlap / c.smaller_diameter, i);
    }
    if first.is_nan() {
        // The contact began inside the last step: back off at the closing speed.
        *first = time - if approach > 0.0 { c.overlap / approach } else { 0.0 };
    }
    c.unit * magnitude
}

/// Per-step inputs of the force loop.
#[derive(Debug, Clone, Copy)]
struct Step<'a> {
    /// Time stamped on first contacts, s.
    time: f64,
    /// Half the step, s, for the velocity prediction of damping laws.
    half_step: f64,
    /// Effective gravity per material, m/s^2, for the rest velocity.
    gravity: &'a [Vec3],
    /// Look-ahead of the adaptive step.
    horizon: Horizon,
}

fn forces<D: NormalDamping, const TRACK_GAPS: bool>(
    table: &PairTable,
    p: &mut Particles,
    out: &mut [Vec3],
    neighbors: &NeighborList,
    domain: &Domain,
    step: Step<'_>,
    parallel: bool,
) -> ContactStats {
    let lengths = domain.lengths();
    let Step { time, half_step, gravity, horizon } = step;
    let Particles {
        position,
        position_low,
        velocity,
        speed,
        radius,
        inv_mass,
        material,
        relaxation_time,
        force,
        first_contact,
        ..
    } = p;
    let (position, position_low, velocity, speed, radius, inv_mass, material, relaxation_time, force) =
        (&*position, &*position_low, &*velocity, &*speed, &*radius, &*inv_mass, &*material, &*relaxation_time, &*force);
    // dt^2 / 12 = half^2 / 3; the rest velocity is -g dt^2 / (12 tau).
    let rest_factor = half_step * half_step / 3.0;
    let predicted = |k: usize| {
        if D::ACTIVE {
            velocity[k]
                + force[k] * (inv_mass[k] * half_step)
                + gravity[material[k] as usize] * (rest_factor / relaxation_time[k])
        } else {
            velocity[k]
        }
    };
    let kernel = |i: usize, f_out: &mut Vec3, first: &mut f64, stats: &mut ContactStats| {
        let stats = &mut *stats;
        let mut f = Vec3::zeros();
        let (xi, ri, wi, mi) = (position[i], radius[i], inv_mass[i], material[i]);
        let vi = predicted(i);
        let speed_i = speed[i];
        for &j in neighbors.of(i) {
            let j = j as usize;
            let n = domain.separation(&xi, &position[j], &lengths);
            let rsum = ri + radius[j];
            let dist2 = n.norm_squared();
            if dist2 >= rsum * rsum {
                if TRACK_GAPS {
                    // Cheap screen: can this pair close within the horizon at all?
                    let reach =
                        rsum + (speed_i + speed[j]) * horizon.time + horizon.gravity * horizon.time * horizon.time;
                    if dist2 < reach * reach {
                        let t = closing_time(dist2.sqrt() - rsum, (vi - velocity[j]).norm(), horizon.gravity);
                        stats.min_closing_time = stats.min_closing_time.min(t);
                    }
                }
                continue;
            }
            let (h, dist) = overlap::pair_overlap(&n, &(position_low[i] - position_low[j]), rsum, dist2);
            if h <= 0.0 {
                continue;
            }
            let touch = Touch {
                overlap: h,
                unit: n / dist,
                relative_velocity: vi - predicted(j),
                reduced_radius: ri * radius[j] / rsum,
                inv_reduced_mass: wi + inv_mass[j],
                modulus: table.modulus(mi, material[j]),
                alpha: table.alpha[mi as usize * table.materials + material[j] as usize],
                smaller_diameter: 2.0 * ri.min(radius[j]),
            };
            f += contact_force::<D, TRACK_GAPS>(&touch, i, time, stats, first);
        }
        let mut near_walls = neighbors.walls_of(i);
        while near_walls != 0 {
            let wall = &domain.walls[near_walls.trailing_zeros() as usize];
            near_walls &= near_walls - 1;
            let gap = -overlap::wall_overlap(wall.distance(&xi), position_low[i][wall.axis] * wall.inward, ri);
            if gap >= 0.0 {
                if TRACK_GAPS {
                    let t = closing_time(gap, speed_i, 0.5 * horizon.gravity);
                    stats.min_closing_time = stats.min_closing_time.min(t);
                }
                continue;
            }
            let mut unit = Vec3::zeros();
            unit[wall.axis] = wall.inward;
            let touch = Touch {
                overlap: -gap,
                unit,
                relative_velocity: vi,
                reduced_radius: ri,
                inv_reduced_mass: wi,
                modulus: table.wall_modulus(mi),
                alpha: table.wall_alpha[mi as usize],
                smaller_diameter: 2.0 * ri,
            };
            f += contact_force::<D, TRACK_GAPS>(&touch, i, time, stats, first);
        }
        *f_out = f;
    };
    let range = |first: usize, forces: &mut [Vec3], firsts: &mut [f64]| {
        let mut stats = ContactStats::none();
        for (k, (f, t)) in forces.iter_mut().zip(firsts.iter_mut()).enumerate() {
            kernel(first + k, f, t, &mut stats);
        }
        stats
    };
    if parallel {
        out.par_chunks_mut(CHUNK)
            .zip(first_contact.par_chunks_mut(CHUNK))
            .enumerate()
            .map(|(c, (f, t))| range(c * CHUNK, f, t))
            .reduce(ContactStats::none, ContactStats::merge)
    } else {
        range(0, out, first_contact)
    }
}

/// How far ahead the adaptive step looks for contacts about to begin.
#[derive(Debug, Clone, Copy)]
pub struct Horizon {
    /// Largest |g_eff|, m/s^2.
    pub gravity: f64,
    /// Closing times beyond this are not needed, s.
    pub time: f64,
}

/// Shortest time (s) in which a gap (m) can close: the largest T with
/// speed T + accel T^2 <= gap, the bound on the approach of two bodies that
/// move apart at `speed` (m/s) and each gain at most g T under gravity and
/// drag (accel = g for a pair, g / 2 for a wall). Cancellation-free root.
#[inline(always)]
pub fn closing_time(gap: f64, speed: f64, accel: f64) -> f64 {
    let root = (speed * speed + 4.0 * accel * gap).sqrt();
    if speed + root > 0.0 { 2.0 * gap / (speed + root) } else { f64::INFINITY }
}

/// Particles per parallel task.
const CHUNK: usize = 1024;
