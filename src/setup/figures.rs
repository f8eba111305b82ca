//! The figures a case implies before its first step (what `sedem check`
//! prints): the expected impact speed, the collision times of the stiffest
//! contacts, the contact modes' factor and the largest stable fixed step.

use crate::case::{AdhesionLaw, Case, RollingLaw, TangentialLaw};
use crate::contact::ContactModel;
use crate::contact::normal::with_normal_law;
use crate::contact::normal::{self, NormalLaw, PairSurface};
use crate::integrate::BodyForces;
use crate::particles::Particles;
use crate::walls::Domain;

/// Derived figures of a case: what `sedem check` prints.
#[derive(Debug, Clone)]
pub struct CaseFigures {
    /// Number of particles.
    pub particles: usize,
    /// Smallest and largest mass, kg.
    pub mass_range: (f64, f64),
    /// Smallest and largest Stokes relaxation time, s (infinite without drag).
    pub relaxation_range: (f64, f64),
    /// Largest expected particle speed at impact, m/s, and how it was
    /// found: a sphere meets a wall at this speed, two spheres close at up
    /// to twice it.
    pub impact_speed: (f64, &'static str),
    /// Hertz collision time of the stiffest contact at its closing speed
    /// (a smallest pair at twice the impact speed, or a smallest sphere on
    /// a wall at it), s.
    pub collision_time: f64,
    /// With adhesion, the collision time of the stiffest contact at that
    /// speed drawn in by the adhesive pull, shorter than Hertz's (s;
    /// infinite without adhesion).
    pub adhesive_collision_time: f64,
    /// How much faster than the normal mode a contact's fastest mode
    /// oscillates (at least 1): the tangential spring acting through the
    /// spins, sqrt(3.5 k_t / k_n), and the EPSD rolling spring, sqrt(k_r /
    /// I_r) over sqrt(k_n / m*).
    pub mode_factor: f64,
    /// Largest stable fixed step: a quarter of the shorter collision time
    /// over the mode factor, s.
    pub stable_step: f64,
    /// The step the run starts with (auto) or keeps (fixed), s.
    pub step: f64,
    /// Why that step.
    pub step_reason: String,
}

/// Slot of a smallest particle (None without particles).
fn smallest_particle(p: &Particles) -> Option<usize> {
    (0..p.len()).min_by(|&a, &b| p.radius[a].total_cmp(&p.radius[b]))
}

/// (K/m*)^2 of the stiffest pair the particles can form (a smallest
/// particle against a smallest particle or against a wall).
pub(crate) fn stiffest_measure(p: &Particles, contact: &ContactModel) -> f64 {
    let (pair, wall) = stiffest_measures(p, contact);
    pair.max(wall)
}

/// (K/m*)^2 of a smallest particle against a smallest particle, and
/// against a wall, at the largest modulus (zeros without particles).
fn stiffest_measures(p: &Particles, contact: &ContactModel) -> (f64, f64) {
    let Some(k) = smallest_particle(p) else {
        return (0.0, 0.0);
    };
    let modulus = contact.table.max_modulus();
    let pair = normal::stiffness(modulus, 0.5 * p.radius[k]) * 2.0 * p.inv_mass[k];
    let wall = normal::stiffness(modulus, p.radius[k]) * p.inv_mass[k];
    (pair.powi(2), wall.powi(2))
}

/// How much faster than a contact's normal mode its tangential and
/// rolling modes can oscillate, at least 1 (see [`CaseFigures::mode_factor`]).
/// Tangential: the contact point of two spheres moves against the spring
/// with the inverse mass 1/m_i + 1/m_j + r_i^2/I_i + r_j^2/I_j = 3.5 / m*
/// (I = 2/5 m r^2, as against a wall), so omega_t^2 / omega_n^2 =
/// 3.5 k_t / k_n: 1.73 at nu = 0.25, 2.14 at nu = -0.9. EPSD rolling: the
/// spring 2.25 k_n mu_r^2 R*^2 turns a sphere on a wall, its spin free
/// when the tangential spring slides or is off, at omega_r^2 / omega_n^2 =
/// 2.25 mu_r^2 r^2 m / I = 5.625 mu_r^2, the largest over sphere pairs.
/// With both springs the two modes couple; the sum of the squares bounds
/// the highest (the trace of the coupled stiffness over inertia).
fn mode_factor(contact: &ContactModel) -> f64 {
    let laws = &contact.laws;
    let tangential =
        if laws.tangential == TangentialLaw::Mindlin { 3.5 * contact.table.max_tangential_ratio() } else { 0.0 };
    let rolling =
        if laws.rolling == RollingLaw::Epsd { 5.625 * contact.table.max_rolling_friction().powi(2) } else { 0.0 };
    (tangential + rolling).sqrt().max(1.0)
}

/// Collision time (s) of the stiffest adhesive impact at closing speed
/// `speed` (m/s): a smallest particle against another or a wall, at the
/// largest modulus and work of adhesion, from the stiffness at the peak of
/// an undamped impact that the pull draws in beyond Hertz's (infinite
/// without adhesion). DMT: the Hertz impact with the same peak overlap;
/// JKR: the half period of the linear spring 1.5 E a at the peak contact
/// radius a, as the step control sees a JKR contact.
fn adhesive_collision_time(p: &Particles, contact: &ContactModel, pair_speed: f64, wall_speed: f64) -> f64 {
    let work = contact.table.max_work();
    let adhesive = work > 0.0 && contact.laws.adhesion != AdhesionLaw::Off;
    let Some(k) = smallest_particle(p).filter(|_| adhesive) else {
        return f64::INFINITY;
    };
    let modulus = contact.table.max_modulus();
    // (R*, m*) of a smallest pair and of a smallest particle on a wall.
    let (r, m) = (p.radius[k], p.mass[k]);
    let collision = |reduced_radius: f64, reduced_mass: f64, speed: f64| {
        let pair = PairSurface { modulus, reduced_radius, work };
        with_normal_law!(contact.laws.adhesion, Law => Law::adhesive_collision_time(&pair, reduced_mass, speed))
    };
    collision(0.5 * r, 0.5 * m, pair_speed).min(collision(r, m, wall_speed))
}

/// The figures of a case at its start (the step and its reason are left
/// empty: [`super::checks::step_policy`] gives them, and the simulation
/// fills them in).
pub(crate) fn derive_figures(
    case: &Case,
    p: &Particles,
    body: &BodyForces,
    contact: &ContactModel,
    domain: &Domain,
) -> CaseFigures {
    let range = |v: &[f64]| v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)));
    let mass_range = range(&p.mass);
    let relaxation_range = range(&p.relaxation_time);
    let v_initial = p.velocity.iter().fold(0.0f64, |m, v| m.max(v.norm()));
    let g = body.gravity.iter().fold(0.0f64, |m, g| m.max(g.norm()));
    let fluid = &case.file.fluid;
    let carried = if fluid.coupling { case.nominal_inflow_velocity().abs() } else { 0.0 };
    let impact_speed = if body.drag && carried > 0.0 {
        (
            relaxation_range.1 * g + carried + v_initial,
            "terminal settling speed of the largest particle plus the inflow",
        )
    } else if body.drag {
        (relaxation_range.1 * g + v_initial, "terminal settling speed of the largest particle")
    } else {
        let height = domain.lengths().z;
        ((2.0 * g * height).sqrt() + v_initial, "free fall over the box height (no drag)")
    };
    // Two spheres close at up to twice the speed of either.
    let (pair_speed, wall_speed) = (2.0 * impact_speed.0, impact_speed.0);
    let (pair, wall) = stiffest_measures(p, contact);
    let hertz = |measure: f64, speed: f64| {
        if speed > 0.0 && measure > 0.0 { normal::collision_time_from_measure(measure * speed) } else { f64::INFINITY }
    };
    let collision_time = hertz(pair, pair_speed).min(hertz(wall, wall_speed));
    let adhesive_collision_time = adhesive_collision_time(p, contact, pair_speed, wall_speed);
    let mode_factor = mode_factor(contact);
    let stable_step = (collision_time.min(adhesive_collision_time) / (4.0 * mode_factor)).min(case.file.run.end_time);
    CaseFigures {
        particles: p.len(),
        mass_range,
        relaxation_range,
        impact_speed,
        collision_time,
        adhesive_collision_time,
        mode_factor,
        stable_step,
        step: 0.0,
        step_reason: String::new(),
    }
}
