//! Which particles are held in a packing at each fluid step: supported by
//! their contacts, which then set their motion, not their drag.

use crate::fluid::Fluid;
use crate::geometry::Vec3;
use crate::neighbors::NeighborList;
use crate::particles::Particles;
use crate::walls::Domain;

/// A touching particle becomes held when its contacts took at least this
/// share of its load over the last fluid interval (see [`support`]).
const HOLD_SUPPORT: f64 = 0.5;

/// A held particle stays held while it touches something and its contacts
/// take at least this share. The gap to [`HOLD_SUPPORT`] keeps a particle
/// whose share wavers about one threshold from switching every step.
const RELEASE_SUPPORT: f64 = 0.25;

/// Updates which particles are held for the coming fluid step (their
/// contacts, not their drag, set their motion, so the fluid charges their
/// whole drag at its new velocity, see `Fluid::exchange`), and starts the
/// next interval's contact impulse.
///
/// Held means supported: a particle resting on a floor or in a cake under
/// through-flow has contacts that take its weight and its drag, interval
/// after interval. A particle of a fluidised bed or a dense suspension
/// touches its neighbours as often, and is as slow, but its drag carries
/// it: the contacts only pass momentum between neighbours that all follow
/// the fluid, so it stays free.
pub(super) fn update_held(
    p: &mut Particles,
    neighbors: &NeighborList,
    domain: &Domain,
    gravity: &[Vec3],
    fluid: &Fluid,
) {
    let touching = touching(p, neighbors, domain);
    let interval = fluid.settings.time_step;
    for (k, &touches) in touching.iter().enumerate() {
        let share = support(p, k, gravity[p.material[k] as usize], interval);
        p.held[k] = touches && (share >= HOLD_SUPPORT || (p.held[k] && share >= RELEASE_SUPPORT));
        p.interval_start_velocity[k] = p.velocity[k];
    }
}

/// The share of particle `k`'s load that its contacts took over the fluid
/// interval of `dt` s now ending: |J_c| / (|J_d| + m dt (|g| + |a_f|)),
/// with J_d its drag impulse, g its buoyant gravity (m/s^2), a_f the fluid's
/// pressure-gradient and body-force acceleration, and the contact impulse
/// J_c = m (v - v_0) - J_d - m (g + a_f) dt from its momentum balance (v_0
/// its velocity at the interval's start). Resting on a floor in still fluid
/// the share is 1, in a cake pressed down by the flow nearly 1; drag and
/// contacts that pull against each other lower it. 0 without any load.
fn support(p: &Particles, k: usize, g: Vec3, dt: f64) -> f64 {
    let m = p.mass[k];
    let a = p.fluid_acceleration[k];
    let contact = (p.velocity[k] - p.interval_start_velocity[k]) * m - p.drag_impulse[k] - (g + a) * (m * dt);
    let load = p.drag_impulse[k].norm() + m * dt * (g.norm() + a.norm());
    if load > 0.0 { contact.norm() / load } else { 0.0 }
}

/// Whether each particle slot touches another particle or a wall.
fn touching(p: &Particles, neighbors: &NeighborList, domain: &Domain) -> Vec<bool> {
    let lengths = domain.lengths();
    (0..p.len())
        .map(|i| {
            let x = &p.position[i];
            let mask = neighbors.walls_of(i);
            let wall =
                domain.walls.iter().enumerate().any(|(w, wall)| mask & (1 << w) != 0 && wall.distance(x) < p.radius[i]);
            wall || neighbors.of(i).iter().any(|&j| {
                let j = j as usize;
                let reach = p.radius[i] + p.radius[j];
                domain.separation(x, &p.position[j], &lengths).norm_squared() < reach * reach
            })
        })
        .collect()
}
