//! Whole-system measurements taken at output times: energies, contacts and
//! wall reactions. They re-evaluate the contacts from the neighbour list, so
//! the time loop carries none of this cost.

use crate::geometry::overlap;
use crate::particles::Particles;
use crate::simulation::Simulation;

/// One contact as reported in outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct ContactRecord {
    /// Id of the first particle.
    pub a: u32,
    /// Id of the second particle, or None for a wall.
    pub b: Option<u32>,
    /// Wall name when `b` is None.
    pub wall: &'static str,
    /// Overlap, m.
    pub overlap: f64,
    /// Overlap over the smaller diameter (a wall counts as larger).
    pub relative_overlap: f64,
    /// Normal force with the adhesive pull, N (positive: repulsive).
    pub force: f64,
}

/// System state at one instant.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// Simulated time, s.
    pub time: f64,
    /// Kinetic energy, translational and rotational, J.
    pub kinetic: f64,
    /// Potential energy in effective gravity, -sum m g_eff . x, J.
    pub potential: f64,
    /// Energy stored in the contacts by every law in use, J (see
    /// [`crate::contact::Stored`]).
    pub elastic: f64,
    /// Energy dissipated by drag since the start, J.
    pub dissipated: f64,
    /// Energy dissipated by the contact laws since the start, J (see
    /// [`crate::contact::ContactStats::dissipated`]).
    pub contact_dissipated: f64,
    /// Contacts (pairs counted once, walls included).
    pub contacts: Vec<ContactRecord>,
    /// Elastic force of each wall on the particles, N, by wall (outward normal sign: along the wall's inward normal).
    pub wall_forces: Vec<(&'static str, f64)>,
    /// Largest overlap over the smaller diameter.
    pub max_overlap: f64,
    /// Sum over particles of m |g_eff|, N (the weight the walls carry at rest).
    pub weight: f64,
    /// Linear momentum of the particles, sum of m v, N s.
    pub momentum: [f64; 3],
}

impl Snapshot {
    /// Kinetic + potential + stored contact energy, J.
    pub fn mechanical(&self) -> f64 {
        self.kinetic + self.potential + self.elastic
    }

    /// Energy dissipated since the start, by drag and by the contacts, J.
    pub fn total_dissipated(&self) -> f64 {
        self.dissipated + self.contact_dissipated
    }

    /// Normal force of the named wall, N.
    pub fn wall_force(&self, name: &str) -> f64 {
        self.wall_forces.iter().find(|(n, _)| *n == name).map_or(0.0, |&(_, f)| f)
    }
}

impl Snapshot {
    /// This rank's part as doubles, for [`Snapshot::merge`] on another rank.
    pub fn encode(&self, walls: &[(&'static str, f64)]) -> Vec<f64> {
        let mut out = vec![self.kinetic, self.potential, self.elastic, self.weight, self.max_overlap];
        out.extend_from_slice(&self.momentum);
        out.extend(self.wall_forces.iter().map(|w| w.1));
        for c in &self.contacts {
            let wall = walls.iter().position(|w| w.0 == c.wall).map_or(-1.0, |w| w as f64);
            let b = c.b.map_or(-1.0, |b| b as f64);
            out.extend_from_slice(&[c.a as f64, b, wall, c.overlap, c.relative_overlap, c.force]);
        }
        out
    }

    /// The whole system's snapshot from every rank's [`Snapshot::encode`]d
    /// part (sums in rank order, contacts sorted as one rank sorts them);
    /// the accumulators (time, dissipation) are `self`'s, agreed already.
    pub fn merge(&self, parts: &[Vec<f64>]) -> Snapshot {
        let walls = self.wall_forces.len();
        let mut merged = Snapshot {
            kinetic: 0.0,
            potential: 0.0,
            elastic: 0.0,
            weight: 0.0,
            max_overlap: 0.0,
            momentum: [0.0; 3],
            contacts: Vec::new(),
            wall_forces: self.wall_forces.iter().map(|w| (w.0, 0.0)).collect(),
            ..self.clone()
        };
        for part in parts {
            merged.kinetic += part[0];
            merged.potential += part[1];
            merged.elastic += part[2];
            merged.weight += part[3];
            merged.max_overlap = merged.max_overlap.max(part[4]);
            for a in 0..3 {
                merged.momentum[a] += part[5 + a];
            }
            for w in 0..walls {
                merged.wall_forces[w].1 += part[8 + w];
            }
            for c in part[8 + walls..].chunks_exact(6) {
                let wall = if c[2] >= 0.0 { self.wall_forces[c[2] as usize].0 } else { "" };
                merged.contacts.push(ContactRecord {
                    a: c[0] as u32,
                    b: (c[1] >= 0.0).then_some(c[1] as u32),
                    wall,
                    overlap: c[3],
                    relative_overlap: c[4],
                    force: c[5],
                });
            }
        }
        merged.contacts.sort_by_key(|c| (c.a, c.b.map_or(u32::MAX, |b| b)));
        merged
    }
}

/// The momentum the run conserves in a periodic box, N s: the particles'
/// Σ m v, plus (coupled) the fluid's and the momentum in transit between
/// them ([`crate::fluid::Fluid::momentum_in_transit`]); and its scale, N s,
/// Σ m |v| plus the fluid's, against which a change is measured. Reads
/// every particle of `sim` (on several ranks, the gathered view).
pub fn momentum_balance(sim: &Simulation) -> ([f64; 3], f64) {
    let p = sim.particles();
    let mut total: crate::geometry::Vec3 = p.owned().map(|k| p.velocity[k] * p.mass[k]).sum();
    let mut scale: f64 = p.owned().map(|k| p.velocity[k].norm() * p.mass[k]).sum();
    if let Some(fluid) = sim.fluid() {
        total += fluid.momentum() + fluid.momentum_in_transit(p);
        scale += fluid.momentum_scale();
    }
    ([total.x, total.y, total.z], scale)
}

/// Measures the whole system now: on several ranks (a collective call)
/// rank 0 gets every rank's part merged, the others their own part.
pub fn measure_whole(sim: &Simulation) -> Snapshot {
    let mine = measure(sim);
    let Some(ranks) = sim.ranks() else { return mine };
    match ranks.comm.gather(&mine.encode(&mine.wall_forces)) {
        Some(parts) => mine.merge(&parts),
        None => mine,
    }
}

/// Measures the simulation now (on several ranks, this rank's part).
pub fn measure(sim: &Simulation) -> Snapshot {
    let p = sim.particles();
    let table = &sim.contact().table;
    let lengths = sim.domain().lengths();
    let mut kinetic = 0.0;
    let mut potential = 0.0;
    let mut weight = 0.0;
    let mut momentum = [0.0; 3];
    // On several ranks, each measures its owned particles and the pairs
    // it computes; `measure_whole` merges the parts.
    for k in p.owned() {
        let g = sim.body().gravity[p.material[k] as usize];
        kinetic += 0.5 * p.mass[k] * p.velocity[k].norm_squared();
        if p.rotates() && p.inv_inertia[k] > 0.0 {
            kinetic += 0.5 * p.angular_velocity[k].norm_squared() / p.inv_inertia[k];
        }
        potential -= p.mass[k] * g.dot(&p.position[k]);
        weight += p.mass[k] * g.norm();
        for (a, m) in momentum.iter_mut().enumerate() {
            *m += p.mass[k] * p.velocity[k][a];
        }
    }
    let mut contacts = Vec::new();
    let mut elastic = 0.0;
    let mut wall_forces: Vec<(&'static str, f64)> = sim.domain().walls.iter().map(|w| (w.name, 0.0)).collect();
    let contact = sim.contact();
    for i in p.owned() {
        for (k, &j) in sim.neighbors().later_of(i).iter().enumerate() {
            let j = j as usize;
            let high = sim.domain().separation(&p.position[i], &p.position[j], &lengths);
            let low = Particles::low_of(&p.position_low, i) - Particles::low_of(&p.position_low, j);
            let (overlap, _) = overlap::pair_overlap(&high, &low, p.radius[i] + p.radius[j]);
            let r_star = p.radius[i] * p.radius[j] / (p.radius[i] + p.radius[j]);
            let (mi, mj) = (p.material[i], p.material[j]);
            let state = contact.pair_state(sim.neighbors(), i, k);
            let Some(held) = contact.stored(table.modulus(mi, mj), &table.surface(mi, mj), r_star, overlap, state)
            else {
                continue;
            };
            elastic += held.energy;
            contacts.push(ContactRecord {
                a: p.id[i].min(p.id[j]),
                b: Some(p.id[i].max(p.id[j])),
                wall: "",
                overlap,
                relative_overlap: overlap / (2.0 * p.radius[i].min(p.radius[j])),
                force: held.normal_force,
            });
        }
        for (w, wall) in sim.domain().walls.iter().enumerate() {
            let overlap = overlap::wall_overlap(
                wall.distance(&p.position[i]),
                Particles::low_of(&p.position_low, i)[wall.axis] * wall.inward,
                p.radius[i],
            );
            let state = p.wall_contacts.get(i * p.wall_count + w);
            let m = p.material[i];
            let surface = table.wall_surface(m);
            let Some(held) = contact.stored(table.wall_modulus(m), &surface, p.radius[i], overlap, state) else {
                continue;
            };
            elastic += held.energy;
            wall_forces[w].1 += held.normal_force;
            contacts.push(ContactRecord {
                a: p.id[i],
                b: None,
                wall: wall.name,
                overlap,
                relative_overlap: overlap / (2.0 * p.radius[i]),
                force: held.normal_force,
            });
        }
    }
    contacts.sort_by_key(|c| (c.a, c.b.map_or(u32::MAX, |b| b)));
    let max_overlap = contacts.iter().fold(0.0f64, |m, c| m.max(c.relative_overlap));
    Snapshot {
        time: sim.time(),
        kinetic,
        potential,
        elastic,
        dissipated: sim.dissipated(),
        contact_dissipated: sim.contact_dissipated(),
        contacts,
        wall_forces,
        max_overlap,
        weight,
        momentum,
    }
}
