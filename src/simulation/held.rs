//! Which particles are held in a packing at each fluid step: their
//! contacts, not their drag, set their motion.

use crate::fluid::{Fluid, interval_velocity};
use crate::geometry::Vec3;
use crate::neighbors::NeighborList;
use crate::particles::Particles;
use crate::walls::Domain;

/// A touching particle whose mean velocity over the last fluid interval is
/// below this fraction of its still-fluid settling speed becomes held.
const HELD_SPEED: f64 = 0.1;

/// Updates which particles are held in a packing for the coming fluid step
/// (their contacts, not their drag, set their motion, so the fluid charges
/// their whole drag at its new velocity, see `Fluid::exchange`). A particle
/// becomes held when it touches a wall or another particle and its mean
/// velocity over the last interval is under `HELD_SPEED` of its settling
/// speed, and stays held until it touches nothing. Touching alone does not
/// hold: in a settling suspension particles touch in passing and follow the
/// fluid. Slowness alone does not release: a held particle's contacts rattle
/// it, and a particle flickering between held and free destabilises a cake
/// under through-flow.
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
        let settling = gravity[p.material[k] as usize].norm() * p.relaxation_time[k];
        let slow = interval_velocity(p, k, interval).norm() < HELD_SPEED * settling;
        p.held[k] = touches && (p.held[k] || slow);
    }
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
