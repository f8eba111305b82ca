//! Contact forces between spheres and between spheres and walls.
//!
//! A contact model is composed from small laws: `normal` (Hertz),
//! `damping`, `tangential` (sliding friction), `rolling` and `adhesion`.
//! The force loop is generic over the damping law, over whether the step
//! control needs contact statistics, and over whether any law with history
//! (tangential, rolling, adhesion) is on; the [`ContactModel`] picks the
//! instance once per step. A case without those laws runs the loop of the
//! paper's model, which stores no contact history and no rotation. The full
//! loop gathers its touching contacts into batches (`rough`) and runs each
//! law that is on over a batch in a loop of its own; a law that is off has
//! no loop.

pub mod adhesion;
pub mod damping;
pub mod history;
pub mod normal;
pub mod rolling;
mod rough;
pub mod tangential;

use crate::case::{AdhesionLaw, Case, RollingLaw, TangentialLaw, WALL_MATERIAL};
use crate::contact_state::ContactState;
use crate::geometry::Vec3;
use crate::geometry::overlap;
use crate::neighbors::NeighborList;
use crate::particles::Particles;
use crate::simd::Avx2;
use crate::walls::{Domain, Wall};
use damping::{NormalDamping, Undamped, Viscoelastic};
use history::{Carried, PairHistory};
use rayon::prelude::*;
use rough::{BATCH, Batch, Held};

/// A spring in series with a slider and in parallel with a dashpot: the
/// coefficients of the tangential and EPSD rolling laws for one contact.
#[derive(Debug, Clone, Copy)]
pub struct SpringSlider {
    /// Spring stiffness (N/m, or N m/rad for rolling).
    pub stiffness: f64,
    /// Dashpot coefficient (N s/m, or N m s/rad), acting while the contact sticks.
    pub damping: f64,
    /// Largest force (N) or torque (N m) the slider passes on.
    pub limit: f64,
}

/// Surface coefficients of a material pair (or a material and the walls).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Surface {
    /// Sliding friction coefficient mu_s.
    pub friction: f64,
    /// Rolling friction coefficient mu_r.
    pub rolling_friction: f64,
    /// Work of adhesion w, J/m^2.
    pub work: f64,
    /// Mindlin's k_t / k_n.
    pub tangential_ratio: f64,
    /// sqrt(1.5 k_t / k_n): the tangential dashpot over the normal one.
    pub tangential_damping: f64,
    /// The JKR constants of the pair (with its modulus).
    pub jkr: adhesion::JkrConstants,
}

impl Surface {
    fn with_ratio(friction: f64, rolling_friction: f64, work: f64, tangential_ratio: f64) -> Surface {
        let tangential_damping = (1.5 * tangential_ratio).sqrt();
        Surface { friction, rolling_friction, work, tangential_ratio, tangential_damping, jkr: Default::default() }
    }
}

/// Pair coefficients by material pair.
#[derive(Debug, Clone)]
pub struct PairTable {
    materials: usize,
    /// Effective modulus of each material pair, Pa (harmonic mean of the two
    /// materials' moduli, which is exact for the paper's E between like
    /// materials).
    modulus: Vec<f64>,
    /// Damping coefficient alpha of each pair (restitution sqrt(e_i e_j)).
    alpha: Vec<f64>,
    /// Modulus against a wall, per material, Pa: the harmonic mean with the
    /// case's wall modulus (the material's own by default, twice it for a
    /// rigid wall).
    wall_modulus: Vec<f64>,
    /// Damping coefficient against a wall, per material.
    wall_alpha: Vec<f64>,
    /// Surface coefficients of each material pair.
    surface: Vec<Surface>,
    /// Surface coefficients against the walls, per material.
    wall_surface: Vec<Surface>,
}

impl PairTable {
    /// Builds the table from the case's materials.
    pub fn new(case: &Case) -> PairTable {
        let mats = &case.file.material;
        let n = mats.len();
        let restitution: Vec<f64> = mats.iter().map(|m| m.restitution.unwrap_or(1.0)).collect();
        // The calibration integrates an impact (~0.6 s), and like materials
        // and their walls share a restitution: one per distinct value.
        let mut calibrated: Vec<(f64, f64)> = Vec::new();
        let mut alpha_for = |e: f64| match calibrated.iter().find(|c| c.0 == e) {
            Some(&(_, alpha)) => alpha,
            None => {
                let alpha = damping::alpha_for_restitution(e);
                calibrated.push((e, alpha));
                alpha
            }
        };
        let mut modulus = vec![0.0; n * n];
        let mut alpha = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let (ea, eb) = (mats[a].modulus, mats[b].modulus);
                modulus[a * n + b] = 2.0 * ea * eb / (ea + eb);
                alpha[a * n + b] = alpha_for((restitution[a] * restitution[b]).sqrt());
            }
        }
        let wall_alpha = restitution.iter().map(|&e| alpha_for(e)).collect();
        // Mixing rules: geometric means of the coefficients (as LAMMPS's
        // granular pair style mixes them), Mindlin's ratio of the mean
        // Poisson ratio; a wall takes the material's own values.
        let own = |m: &crate::case::MaterialSpec| {
            let ratio = tangential::stiffness_ratio(m.poisson_ratio);
            Surface::with_ratio(m.friction, m.rolling_friction, m.work_of_adhesion, ratio)
        };
        let mut surface = vec![Surface::default(); n * n];
        for a in 0..n {
            for b in 0..n {
                let (x, y) = (own(&mats[a]), own(&mats[b]));
                surface[a * n + b] = Surface::with_ratio(
                    (x.friction * y.friction).sqrt(),
                    (x.rolling_friction * y.rolling_friction).sqrt(),
                    (x.work * y.work).sqrt(),
                    tangential::stiffness_ratio(0.5 * (mats[a].poisson_ratio + mats[b].poisson_ratio)),
                );
            }
        }
        let mut wall_surface: Vec<Surface> = mats.iter().map(own).collect();
        for pair in &case.file.pair {
            let index = |name: &str| mats.iter().position(|m| m.name == name);
            let set = |s: &mut Surface| {
                s.friction = pair.friction.unwrap_or(s.friction);
                s.rolling_friction = pair.rolling_friction.unwrap_or(s.rolling_friction);
                s.work = pair.work_of_adhesion.unwrap_or(s.work);
            };
            let [x, y] = &pair.materials;
            match (index(x), index(y)) {
                (Some(a), Some(b)) => {
                    set(&mut surface[a * n + b]);
                    surface[b * n + a] = surface[a * n + b];
                }
                (Some(a), None) | (None, Some(a)) if x == WALL_MATERIAL || y == WALL_MATERIAL => {
                    set(&mut wall_surface[a])
                }
                _ => {}
            }
        }
        let constants = |s: &mut Surface, modulus: f64| {
            s.jkr = adhesion::Jkr { modulus, reduced_radius: 1.0, work: s.work }.constants();
        };
        for (s, &e) in surface.iter_mut().zip(&modulus) {
            constants(s, e);
        }
        // `[wall]`: the wall pair's modulus (default the material's own).
        let wall_modulus: Vec<f64> = mats.iter().map(|m| case.file.wall_pair_modulus(m.modulus)).collect();
        for (s, &e) in wall_surface.iter_mut().zip(&wall_modulus) {
            constants(s, e);
        }
        PairTable { materials: n, modulus, alpha, wall_modulus, wall_alpha, surface, wall_surface }
    }

    /// Surface coefficients of materials `a`, `b`.
    #[inline(always)]
    pub fn surface(&self, a: u16, b: u16) -> Surface {
        self.surface[a as usize * self.materials + b as usize]
    }

    /// Surface coefficients of material `a` against the walls.
    #[inline(always)]
    pub fn wall_surface(&self, a: u16) -> Surface {
        self.wall_surface[a as usize]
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

    /// Largest pair or wall Mindlin ratio k_t / k_n.
    pub fn max_tangential_ratio(&self) -> f64 {
        self.surface.iter().chain(&self.wall_surface).fold(0.0, |m, s| m.max(s.tangential_ratio))
    }

    /// Largest pair or wall rolling friction coefficient mu_r.
    pub fn max_rolling_friction(&self) -> f64 {
        self.surface.iter().chain(&self.wall_surface).fold(0.0, |m, s| m.max(s.rolling_friction))
    }

    /// Largest pair or wall work of adhesion, J/m^2.
    pub fn max_work(&self) -> f64 {
        self.surface.iter().chain(&self.wall_surface).fold(0.0, |m, s| m.max(s.work))
    }
}

/// What the force loop learned about the contacts, for step control and
/// failure detection.
#[derive(Debug, Clone, Copy)]
pub struct ContactStats {
    /// Number of touching (particle, neighbour-or-wall) entries; pair contacts
    /// count twice, once from each side (and their overlaps twice in
    /// `overlap_sum`), so the mean overlap weighs both particles of a pair.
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
    /// Work the contact laws dissipated over the step, J: the dashpots,
    /// sliding and the rolling cap, the springs' losses as the contacts
    /// change size, and the JKR loop (made at zero overlap, broken at the
    /// separation overlap).
    pub dissipated: f64,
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
            dissipated: 0.0,
        }
    }
    fn merge(self, o: Self) -> Self {
        ContactStats {
            touching: self.touching + o.touching,
            impact_measure: self.impact_measure.max(o.impact_measure),
            overlap_sum: self.overlap_sum + o.overlap_sum,
            min_closing_time: self.min_closing_time.min(o.min_closing_time),
            max_overlap: if o.max_overlap.0 > self.max_overlap.0 { o.max_overlap } else { self.max_overlap },
            dissipated: self.dissipated + o.dissipated,
        }
    }
}

/// What one contact holds, as the outputs report it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stored {
    /// Energy stored by its laws, J: the normal law's potential (Hertz,
    /// less the DMT pull's work, or JKR's elastic less surface energy) and
    /// the tangential and rolling springs'.
    pub energy: f64,
    /// Normal force with the adhesive pull, N (positive: repulsive).
    pub normal_force: f64,
}

/// The laws beyond Hertz and damping, as the case chose them.
#[derive(Debug, Clone, Copy)]
pub struct Laws {
    /// Sliding friction law.
    pub tangential: TangentialLaw,
    /// Rolling resistance law.
    pub rolling: RollingLaw,
    /// Adhesion law.
    pub adhesion: AdhesionLaw,
    /// EPSD dashpot ratio eta_r.
    pub rolling_damping: f64,
}

impl Laws {
    /// Whether some law needs contact history (and the full force loop).
    pub fn any(&self) -> bool {
        self.tangential != TangentialLaw::Off || self.rolling != RollingLaw::Off || self.adhesion != AdhesionLaw::Off
    }
}

/// The composed contact model of a case.
#[derive(Debug, Clone)]
pub struct ContactModel {
    /// Coefficients by material pair.
    pub table: PairTable,
    damping: DampingLaw,
    /// Tangential, rolling and adhesion laws.
    pub laws: Laws,
    /// States of the listed pairs (empty without history laws).
    history: PairHistory,
    /// Force evaluations so far; contact states are stamped with it.
    evaluation: u64,
    /// How far beyond touching a made contact can hold (JKR), m.
    reach: f64,
    /// The new forces are written here, then swapped with the particles'.
    next_force: Vec<Vec3>,
    /// The new torques (rotating runs), swapped likewise.
    next_torque: Vec<Vec3>,
    /// Scratch of damped loops: each particle's velocity as the dashpots
    /// see it (see [`ContactModel::compute`]).
    predicted: Vec<Vec3>,
    /// Scratch of the full loop: each particle's [`Motion`].
    motion: Vec<Motion>,
    /// Per task of the force loop, its scratch lists (kept to reuse their
    /// allocations).
    scratch: Vec<Scratch>,
    /// The full loop's laws run in AVX2 registers where this is given.
    avx2: Option<Avx2>,
}

#[derive(Debug, Clone, Copy)]
enum DampingLaw {
    Undamped,
    Viscoelastic,
}

impl ContactModel {
    /// Composes the model of a case: damping only if a material asks for it;
    /// `max_radius` (m) bounds the JKR separation distance.
    pub fn new(case: &Case, max_radius: f64) -> ContactModel {
        let table = PairTable::new(case);
        let damping = if table.damped() { DampingLaw::Viscoelastic } else { DampingLaw::Undamped };
        let spec = &case.file.contact;
        let laws = Laws {
            tangential: spec.tangential,
            rolling: spec.rolling,
            adhesion: spec.adhesion,
            rolling_damping: spec.rolling_damping,
        };
        let reach = if laws.adhesion == AdhesionLaw::Jkr {
            let surfaces =
                table.surface.iter().zip(&table.modulus).chain(table.wall_surface.iter().zip(&table.wall_modulus));
            surfaces
                .map(|(s, &e)| {
                    -adhesion::Jkr { modulus: e, reduced_radius: max_radius, work: s.work }.separation_overlap()
                })
                .fold(0.0, f64::max)
        } else {
            0.0
        };
        ContactModel {
            table,
            damping,
            laws,
            history: PairHistory::default(),
            evaluation: 0,
            reach,
            next_force: Vec::new(),
            next_torque: Vec::new(),
            predicted: Vec::new(),
            motion: Vec::new(),
            scratch: Vec::new(),
            avx2: Avx2::detect(),
        }
    }

    /// How far apart (m, a positive gap) a made contact can still hold: the
    /// largest JKR separation distance of the case's pairs and walls (zero
    /// without JKR).
    pub fn reach(&self) -> f64 {
        self.reach
    }

    /// Whether contacts exert torques, so the particles must rotate.
    pub fn rotates(&self) -> bool {
        self.laws.any()
    }

    /// Human-readable list of the laws in use.
    pub fn describe(&self) -> String {
        let mut laws = vec![match self.damping {
            DampingLaw::Undamped => "Hertz normal (undamped)",
            DampingLaw::Viscoelastic => "Hertz normal + Tsuji viscoelastic damping",
        }];
        match self.laws.adhesion {
            AdhesionLaw::Off => {}
            AdhesionLaw::Dmt => laws.push("DMT adhesion"),
            AdhesionLaw::Jkr => laws.push("JKR adhesion"),
        }
        if self.laws.tangential == TangentialLaw::Mindlin {
            laws.push("Mindlin tangential spring with Coulomb slip");
        }
        match self.laws.rolling {
            RollingLaw::Off => {}
            RollingLaw::ConstantTorque => laws.push("constant-torque rolling resistance"),
            RollingLaw::Epsd => laws.push("EPSD rolling resistance"),
        }
        laws.join(" + ")
    }

    /// The contacts that touch now, keyed by particle ids, to be laid onto
    /// the list after a rebuild ([`ContactModel::restore_history`]).
    pub fn carry_history(&self, neighbors: &NeighborList, id: &[u32]) -> Option<Carried> {
        self.laws.any().then(|| self.history.carry(neighbors, id, self.evaluation))
    }

    /// The state of the pair of slot `i` and its `k`-th later neighbour
    /// ([`NeighborList::later_of`]), if the laws keep history.
    pub fn pair_state(&self, neighbors: &NeighborList, i: usize, k: usize) -> Option<&ContactState> {
        self.history.states.get(neighbors.pair_start(i) + k)
    }

    /// The energy stored in one contact and its normal force, or None when
    /// it does not hold: a pair or wall contact of `modulus` (Pa), surface
    /// coefficients `surface`, R* (m) and overlap `h` (m), with its `state`
    /// where the laws keep history (a contact holds when it held at the
    /// latest force evaluation, so a JKR contact also at a negative
    /// overlap).
    pub fn stored(
        &self,
        modulus: f64,
        surface: &Surface,
        reduced_radius: f64,
        h: f64,
        state: Option<&ContactState>,
    ) -> Option<Stored> {
        let state = state.filter(|_| self.laws.any());
        let holds = match state {
            Some(s) => s.seen == self.evaluation && self.evaluation > 0,
            None => h > 0.0,
        };
        if !holds {
            return None;
        }
        let stiffness = normal::stiffness(modulus, reduced_radius);
        let h_plus = h.max(0.0);
        let (mut energy, normal_force, contact_radius) = match self.laws.adhesion {
            AdhesionLaw::Off => {
                (normal::energy(stiffness, h_plus), normal::force(stiffness, h_plus, h_plus.sqrt()), None)
            }
            AdhesionLaw::Dmt => {
                let pull = adhesion::dmt_pull_off(surface.work, reduced_radius);
                let hertz = normal::force(stiffness, h_plus, h_plus.sqrt());
                (normal::energy(stiffness, h_plus) - pull * h_plus, hertz - pull, None)
            }
            AdhesionLaw::Jkr => {
                let jkr = adhesion::Jkr { modulus, reduced_radius, work: surface.work };
                let a = state.map_or_else(|| jkr.contact_radius(h), |s| s.contact_root * s.contact_root);
                (jkr.potential(a), jkr.force(a), Some(a))
            }
        };
        if let Some(s) = state {
            let a = contact_radius.unwrap_or_else(|| (reduced_radius * h_plus).sqrt());
            let normal_stiffness = 1.5 * modulus * a;
            if self.laws.tangential == TangentialLaw::Mindlin {
                energy += tangential::stored(&s.spring, surface.tangential_ratio * normal_stiffness);
            }
            if self.laws.rolling == RollingLaw::Epsd {
                let k_r = rolling::epsd_stiffness(normal_stiffness, surface.rolling_friction, reduced_radius);
                energy += rolling::stored(&s.rolling, k_r);
            }
        }
        Some(Stored { energy, normal_force })
    }

    /// Lays carried contacts onto a rebuilt list whose slots hold `id`.
    pub fn restore_history(&mut self, carried: Carried, neighbors: &NeighborList, id: &[u32], id_count: usize) {
        self.history.restore(carried, neighbors, id, id_count);
    }

    /// Computes every particle's contact force into `particles.force` (and
    /// torque into `particles.torque` in rotating runs).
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
    /// Springs with history advance by the displacement of the drift just
    /// taken (2 `half_step` long): the mean velocity over it.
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
        let full = self.laws.any();
        let kernel = match (self.damping, track_gaps, full) {
            (DampingLaw::Undamped, false, false) => forces::<Undamped, false, false>,
            (DampingLaw::Undamped, true, false) => forces::<Undamped, true, false>,
            (DampingLaw::Viscoelastic, false, false) => forces::<Viscoelastic, false, false>,
            (DampingLaw::Viscoelastic, true, false) => forces::<Viscoelastic, true, false>,
            (DampingLaw::Undamped, false, true) => forces::<Undamped, false, true>,
            (DampingLaw::Undamped, true, true) => forces::<Undamped, true, true>,
            (DampingLaw::Viscoelastic, false, true) => forces::<Viscoelastic, false, true>,
            (DampingLaw::Viscoelastic, true, true) => forces::<Viscoelastic, true, true>,
        };
        self.evaluation += 1;
        if full && self.history.states.len() != neighbors.pair_count() {
            // First evaluation: no contact has history yet.
            self.history.states = vec![ContactState::default(); neighbors.pair_count()];
        }
        let mut next = std::mem::take(&mut self.next_force);
        next.resize(particles.len(), Vec3::zeros());
        let mut next_torque = std::mem::take(&mut self.next_torque);
        next_torque.resize(if full { particles.len() } else { 0 }, Vec3::zeros());
        let step = Step {
            time,
            half_step,
            gravity,
            horizon,
            parallel,
            laws: self.laws,
            evaluation: self.evaluation,
            reach: self.reach,
            avx2: self.avx2,
        };
        let out = Out {
            force: &mut next,
            torque: &mut next_torque,
            pairs: &mut self.history.states,
            predicted: &mut self.predicted,
            motion: &mut self.motion,
        };
        let stats = kernel(&self.table, particles, out, &mut self.scratch, neighbors, domain, step);
        std::mem::swap(&mut particles.force, &mut next);
        self.next_force = next;
        if full {
            std::mem::swap(&mut particles.torque, &mut next_torque);
        }
        self.next_torque = next_torque;
        stats
    }
}

/// Where the force loop writes.
struct Out<'a> {
    force: &'a mut [Vec3],
    torque: &'a mut [Vec3],
    pairs: &'a mut [ContactState],
    predicted: &'a mut Vec<Vec3>,
    motion: &'a mut Vec<Motion>,
}

/// A particle's velocities as the full loop's springs see them, computed
/// once per step rather than at each of its contacts.
#[derive(Debug, Clone, Copy, Default)]
struct Motion {
    /// Mean velocity over the last drift, m/s (for the springs).
    drift: Vec3,
    /// Angular velocity after the coming half kick, rad/s.
    spin_predicted: Vec3,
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

/// Force on `i` from one contact, which counts as `sides` touching entries
/// (2 for a pair, seen from both particles; 1 for a wall); records the
/// contact in `stats` (the impact measure only for the adaptive step), and
/// the dashpot's work over the step `dt` (s).
/// Returns the force and the approach speed (m/s, positive when closing).
#[inline(always)]
fn contact_force<D: NormalDamping, const ADAPTIVE: bool>(
    c: &Touch,
    sides: usize,
    i: usize,
    dt: f64,
    stats: &mut ContactStats,
) -> (Vec3, f64) {
    let k = normal::stiffness(c.modulus, c.reduced_radius);
    let sqrt_h = c.overlap.sqrt();
    let approach = -c.relative_velocity.dot(&c.unit);
    let mut magnitude = normal::force(k, c.overlap, sqrt_h);
    if D::ACTIVE {
        let elastic = magnitude;
        magnitude = (magnitude + D::force(c.alpha, k, 1.0 / c.inv_reduced_mass, sqrt_h, approach)).max(0.0);
        stats.dissipated += (magnitude - elastic) * approach * dt;
    }
    let seen = Measured {
        overlap: c.overlap,
        stiffness: k,
        sqrt_overlap: sqrt_h,
        approach,
        inv_reduced_mass: c.inv_reduced_mass,
        smaller_diameter: c.smaller_diameter,
    };
    record::<ADAPTIVE>(&seen, sides, i, stats);
    (c.unit * magnitude, approach)
}

/// What [`record`] learns from one touching contact.
struct Measured {
    /// Overlap, m.
    overlap: f64,
    /// Hertz stiffness K, N/m^1.5.
    stiffness: f64,
    /// sqrt of the overlap (zero when apart), m^1/2.
    sqrt_overlap: f64,
    /// Approach speed, m/s (positive when closing).
    approach: f64,
    /// 1 / m*, 1/kg.
    inv_reduced_mass: f64,
    /// Smaller diameter of the two (a wall counts as larger), m.
    smaller_diameter: f64,
}

/// Records a touching contact, which counts as `sides` entries, of slot `i` in `stats`.
#[inline(always)]
fn record<const ADAPTIVE: bool>(c: &Measured, sides: usize, i: usize, stats: &mut ContactStats) {
    let h = c.overlap.max(0.0);
    stats.touching += sides;
    stats.overlap_sum += sides as f64 * h;
    if ADAPTIVE {
        let k_over_m = c.stiffness * c.inv_reduced_mass;
        let v_eff2 = c.approach * c.approach + 0.8 * k_over_m * h * h * c.sqrt_overlap;
        let k_over_m2 = k_over_m * k_over_m;
        stats.impact_measure = stats.impact_measure.max(k_over_m2 * k_over_m2 * v_eff2);
    }
    if h > stats.max_overlap.0 * c.smaller_diameter {
        stats.max_overlap = (h / c.smaller_diameter, i);
    }
}

/// Stamps a first contact time on a particle that had none: the contact
/// began inside the last step, so back off from `time` (s) at the closing
/// speed.
#[inline(always)]
fn stamp_first_contact(first: &mut f64, time: f64, overlap: f64, approach: f64) {
    if first.is_nan() {
        *first = time - if approach > 0.0 { overlap.max(0.0) / approach } else { 0.0 };
    }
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
    /// Whether to run on the rayon pool.
    parallel: bool,
    /// The laws beyond Hertz.
    laws: Laws,
    /// This force evaluation's stamp.
    evaluation: u64,
    /// JKR reach beyond touching, m.
    reach: f64,
    /// The full loop's laws run in AVX2 registers where this is given.
    avx2: Option<Avx2>,
}

/// The minimum-image separation of [`Domain::separation`] with the periodic
/// axes folded into constants (a closed axis never wraps: half = infinity,
/// length = 0), so the pair loop does not consult the domain. Subtracting a
/// zero shift is exact, so the result is the same to the bit.
#[derive(Debug, Clone, Copy)]
struct MinImage {
    half: [f64; 3],
    length: [f64; 3],
}

impl MinImage {
    fn new(domain: &Domain) -> MinImage {
        let lengths = domain.lengths();
        let wrap = |a: usize| if domain.periodic[a] { (0.5 * lengths[a], lengths[a]) } else { (f64::INFINITY, 0.0) };
        let (x, y, z) = (wrap(0), wrap(1), wrap(2));
        MinImage { half: [x.0, y.0, z.0], length: [x.1, y.1, z.1] }
    }

    /// Written as selects, not branches: the pair screen runs it on every
    /// listed pair, and which of them wrap has no pattern a branch predictor
    /// could learn.
    #[inline(always)]
    fn separation(&self, a: &Vec3, b: &Vec3) -> Vec3 {
        let mut d = a - b;
        for axis in 0..3 {
            let up = if d[axis] > self.half[axis] { self.length[axis] } else { 0.0 };
            let down = if d[axis] < -self.half[axis] { self.length[axis] } else { 0.0 };
            d[axis] = (d[axis] - up) + down;
        }
        d
    }
}

/// A reaction that a task owes to a slot outside its span: the force and
/// torque on the pair's later particle and the time the contact began,
/// should the later particle have no first contact yet.
#[derive(Debug, Clone, Copy)]
struct Reaction {
    slot: u32,
    force: Vec3,
    torque: Vec3,
    began: f64,
}

/// One task's lists, refilled at every force evaluation.
#[derive(Debug, Clone, Default)]
struct Scratch {
    /// The reactions the task owes to slots outside its span.
    spill: Vec<Reaction>,
    /// Indices (within the span's pairs) of the pairs the screen found
    /// close enough to compute.
    hits: Vec<u32>,
    /// Adaptive step: indices of the pairs apart whose gap may close
    /// within the horizon.
    gaps: Vec<u32>,
}

/// The consecutive slots `start..start + force.len()` whose pairs with later
/// slots one task computes. Each pair is computed once, from its earlier
/// slot, and its reaction goes straight to the later slot when that is in the
/// span, else to its scratch's `spill`, which is applied once all tasks are
/// done: so tasks never write the same slot. The full loop also owns the span's torques,
/// the states of its pairs (from pair `pair_start` on) and of its wall
/// contacts.
struct Span<'a> {
    start: usize,
    force: &'a mut [Vec3],
    first_contact: &'a mut [f64],
    scratch: &'a mut Scratch,
    torque: &'a mut [Vec3],
    pair_start: usize,
    pairs: &'a mut [ContactState],
    walls: &'a mut [ContactState],
}

/// Everything the force loop reads.
struct Loop<'a> {
    table: &'a PairTable,
    neighbors: &'a NeighborList,
    walls: &'a [Wall],
    image: MinImage,
    position: &'a [Vec3],
    position_low: &'a [Vec3],
    velocity: &'a [Vec3],
    speed: &'a [f64],
    radius: &'a [f64],
    inv_mass: &'a [f64],
    material: &'a [u16],
    /// Rotating runs: angular velocities (rad/s) and 1 / moments of inertia.
    spin: &'a [Vec3],
    inv_inertia: &'a [f64],
    /// Damped loops: each particle's velocity as the dashpots see it, m/s.
    predicted: &'a [Vec3],
    /// Full loop: each particle's [`Motion`] for this step.
    motion: &'a [Motion],
    step: Step<'a>,
}

impl Loop<'_> {
    /// Velocity of slot `k` as damping laws see it (see [`ContactModel::compute`]).
    #[inline(always)]
    fn predicted<D: NormalDamping>(&self, k: usize) -> Vec3 {
        if D::ACTIVE { self.predicted[k] } else { self.velocity[k] }
    }

    /// Forces of the span's slots and their reactions: the [`Self::screen`]
    /// of its pairs, then the pairs it listed, in pair order, then the
    /// gaps it listed, then the walls. A slot's own pair forces are summed
    /// apart and added once, after the reactions of the earlier slots, then
    /// its walls' force.
    fn run<D: NormalDamping, const TRACK_GAPS: bool, const FULL: bool>(&self, span: Span<'_>) -> ContactStats {
        span.force.fill(Vec3::zeros());
        span.torque.fill(Vec3::zeros());
        span.scratch.spill.clear();
        let mut stats = ContactStats::none();
        let mut span = span;
        let slots = span.start..span.start + span.force.len();
        let first_pair = self.neighbors.pair_start(slots.start);
        let (firsts, seconds) = self.neighbors.pairs(first_pair..self.neighbors.pair_start(slots.end));
        let (hits, gaps) = self.screen::<TRACK_GAPS, FULL>(firsts, seconds, span.scratch);
        // The pairs write into the span, which holds the list.
        let listed = std::mem::take(&mut span.scratch.hits);
        // The slot whose pair forces are being summed, and their sum.
        let mut owner = Owner::none();
        let mut pending = Pending::default();
        for &p in &listed[..hits] {
            let p = p as usize;
            let (i, j) = (firsts[p] as usize, seconds[p] as usize);
            // Formed again: cheaper for the few listed pairs than storing
            // every screened pair's separation.
            let n = self.image.separation(&self.position[i], &self.position[j]);
            let rsum = self.radius[i] + self.radius[j];
            if FULL {
                self.rough_pair::<D, TRACK_GAPS>(
                    &mut span,
                    &mut pending,
                    &mut owner,
                    i,
                    j,
                    first_pair + p,
                    &n,
                    rsum,
                    &mut stats,
                );
            } else {
                let f = self.pair::<D, TRACK_GAPS>(&mut span, i, j, &n, rsum, &mut stats);
                owner.add(&mut span, i, f);
            }
        }
        if FULL {
            self.flush_held::<D, TRACK_GAPS, false>(&mut span, &mut pending, &mut owner, &mut stats);
        }
        span.scratch.hits = listed;
        if TRACK_GAPS {
            for &p in &span.scratch.gaps[..gaps] {
                let p = p as usize;
                let (i, j) = (firsts[p] as usize, seconds[p] as usize);
                let n = self.image.separation(&self.position[i], &self.position[j]);
                self.gap::<D>(i, j, self.radius[i] + self.radius[j], n.norm_squared(), &mut stats);
            }
        }
        owner.finish(&mut span);
        for &i in self.neighbors.near_walls(slots.clone()) {
            let i = i as usize;
            if FULL {
                self.rough_walls::<D, TRACK_GAPS>(&mut span, &mut pending, &mut owner, i, &mut stats);
            } else {
                let f = self.on_walls::<D, TRACK_GAPS>(&mut span, i, &mut stats);
                span.force[i - slots.start] += f;
            }
        }
        if FULL {
            self.flush_held::<D, TRACK_GAPS, true>(&mut span, &mut pending, &mut owner, &mut stats);
            owner.finish(&mut span);
        }
        stats
    }

    /// The screen of the span's pairs, the hot loop: one pass over the
    /// flattened half list, with no loop per particle and no branch on the
    /// outcome, which has no pattern a predictor could learn. It lists the
    /// pairs close enough to compute (touching, or within the JKR reach) in
    /// `scratch.hits`, and with the adaptive step the others whose gap may
    /// close within the horizon in `scratch.gaps`; returns the two counts.
    #[inline(never)]
    fn screen<const TRACK_GAPS: bool, const FULL: bool>(
        &self,
        firsts: &[u32],
        seconds: &[u32],
        scratch: &mut Scratch,
    ) -> (usize, usize) {
        let horizon = self.step.horizon;
        let travel = horizon.gravity * horizon.time * horizon.time;
        let extra = if FULL { self.step.reach } else { 0.0 };
        if scratch.hits.len() < firsts.len() {
            scratch.hits.resize(firsts.len(), 0);
        }
        if TRACK_GAPS && scratch.gaps.len() < firsts.len() {
            scratch.gaps.resize(firsts.len(), 0);
        }
        // The list was built over exactly these slots, so every slot in it
        // is below their count: checked once here rather than at each of
        // the loop's four reads (a compare and a branch each, a good part
        // of the screen's instructions).
        let (position, radius) = (self.position, self.radius);
        assert!(self.neighbors.slot_count() == position.len() && radius.len() == position.len());
        let (mut hits, mut gaps) = (0, 0);
        for (p, (&i, &j)) in firsts.iter().zip(seconds).enumerate() {
            let (i, j) = (i as usize, j as usize);
            // SAFETY: i, j < slot_count = position.len() = radius.len() (asserted above).
            let (xi, xj, ri, rj) = unsafe {
                (position.get_unchecked(i), position.get_unchecked(j), radius.get_unchecked(i), radius.get_unchecked(j))
            };
            let n = self.image.separation(xi, xj);
            let rsum = ri + rj;
            let dist2 = n.norm_squared();
            let cut = rsum + extra;
            let close = dist2 < cut * cut;
            // SAFETY: hits <= p < firsts.len() <= scratch.hits.len() (resized above).
            unsafe { *scratch.hits.get_unchecked_mut(hits) = p as u32 };
            hits += usize::from(close);
            if TRACK_GAPS {
                let reach = rsum + (self.speed[i] + self.speed[j]) * horizon.time + travel;
                scratch.gaps[gaps] = p as u32;
                gaps += usize::from(!close && dist2 < reach * reach);
            }
        }
        (hits, gaps)
    }

    /// Adds the reaction (`force`, `torque`) on the later slot `j`: at once
    /// when it is in the span, else as a spill.
    #[inline(always)]
    fn react(&self, span: &mut Span<'_>, j: usize, force: Vec3, torque: Vec3, h: f64, approach: f64) {
        let time = self.step.time;
        // j > i >= start, so j is in the span unless it lies beyond.
        let local = j - span.start;
        if local < span.force.len() {
            span.force[local] -= force;
            if !span.torque.is_empty() {
                span.torque[local] += torque;
            }
            stamp_first_contact(&mut span.first_contact[local], time, h, approach);
        } else {
            let mut began = f64::NAN;
            stamp_first_contact(&mut began, time, h, approach);
            span.scratch.spill.push(Reaction { slot: j as u32, force, torque, began });
        }
    }

    /// Force on `i` from the later slot `j` at separation `n` (m), whose
    /// centres are closer than `rsum` (m), with the reaction on `j`.
    #[allow(clippy::too_many_arguments)]
    #[inline(never)]
    fn pair<D: NormalDamping, const TRACK_GAPS: bool>(
        &self,
        span: &mut Span<'_>,
        i: usize,
        j: usize,
        n: &Vec3,
        rsum: f64,
        stats: &mut ContactStats,
    ) -> Vec3 {
        let (h, dist) = overlap::pair_overlap(n, &(self.position_low[i] - self.position_low[j]), rsum);
        if h <= 0.0 {
            return Vec3::zeros();
        }
        let touch = self.pair_touch(i, j, n, h, dist, rsum, self.predicted::<D>(i) - self.predicted::<D>(j));
        let (fij, approach) = contact_force::<D, TRACK_GAPS>(&touch, 2, i, 2.0 * self.step.half_step, stats);
        stamp_first_contact(&mut span.first_contact[i - span.start], self.step.time, h, approach);
        self.react(span, j, fij, Vec3::zeros(), h, approach);
        fij
    }

    /// The [`Touch`] of the pair `i`, `j` at overlap `h` and distance `dist`
    /// (m), whose velocities as the dashpots see them differ by `relative_velocity`.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn pair_touch(&self, i: usize, j: usize, n: &Vec3, h: f64, dist: f64, rsum: f64, relative_velocity: Vec3) -> Touch {
        let (ri, rj, mi, mj) = (self.radius[i], self.radius[j], self.material[i], self.material[j]);
        Touch {
            overlap: h,
            unit: n / dist,
            relative_velocity,
            reduced_radius: ri * rj / rsum,
            inv_reduced_mass: self.inv_mass[i] + self.inv_mass[j],
            modulus: self.table.modulus(mi, mj),
            alpha: self.table.alpha[mi as usize * self.table.materials + mj as usize],
            smaller_diameter: 2.0 * ri.min(rj),
        }
    }

    /// Whether a contact of overlap `h` (m) holds: touching, or a JKR
    /// contact made before (`continuing`) that has not yet reached its
    /// separation overlap, for the pair `modulus` (Pa), R* (m) and work of
    /// adhesion (J/m^2) that `coefficients` gives (only asked for then).
    /// A JKR contact that is made or broken books the energy of the jump
    /// between the apart state and the branch in `stats`.
    #[inline(always)]
    fn holds(
        &self,
        h: f64,
        continuing: bool,
        coefficients: impl Fn() -> adhesion::Jkr,
        stats: &mut ContactStats,
    ) -> bool {
        if self.step.laws.adhesion != AdhesionLaw::Jkr {
            return h > 0.0;
        }
        let holds = h > 0.0 || (continuing && h > coefficients().separation_overlap());
        if holds != continuing {
            let jkr = coefficients();
            stats.dissipated += if holds { -jkr.making_energy() } else { jkr.breaking_energy() };
        }
        holds
    }

    /// The full loop's pair `i`, `j` (pair index `index`), near or in
    /// contact: held for the batch if it holds (gathered and computed when
    /// the batch is full), else timed as a gap.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rough_pair<D: NormalDamping, const TRACK_GAPS: bool>(
        &self,
        span: &mut Span<'_>,
        pending: &mut Pending,
        owner: &mut Owner,
        i: usize,
        j: usize,
        index: usize,
        n: &Vec3,
        rsum: f64,
        stats: &mut ContactStats,
    ) {
        let (h, dist) = overlap::pair_overlap(n, &(self.position_low[i] - self.position_low[j]), rsum);
        let state = index - span.pair_start;
        let continuing = span.pairs[state].seen + 1 == self.step.evaluation;
        let coefficients = || {
            let (mi, mj) = (self.material[i], self.material[j]);
            let reduced_radius = self.radius[i] * self.radius[j] / rsum;
            adhesion::Jkr { modulus: self.table.modulus(mi, mj), reduced_radius, work: self.table.surface(mi, mj).work }
        };
        let holds = self.holds(h, continuing, coefficients, stats);
        if !holds {
            // Apart, and not a made contact that holds beyond touching.
            if TRACK_GAPS && (h < 0.0 || !continuing) {
                self.gap::<D>(i, j, rsum, n.norm_squared(), stats);
            }
            return;
        }
        if !continuing {
            span.pairs[state] = ContactState::default();
        }
        let held = Held { i: i as u32, j: j as u32, state: state as u32, overlap: h, distance: dist, separation: *n };
        if pending.hold(held) {
            self.flush_held::<D, TRACK_GAPS, false>(span, pending, owner, stats);
        }
    }

    /// Fills the batch's lanes from the held contacts (against a wall if
    /// `WALL`, else pairs), then [`Self::flush`]es it.
    #[inline(never)]
    fn flush_held<D: NormalDamping, const TRACK_GAPS: bool, const WALL: bool>(
        &self,
        span: &mut Span<'_>,
        pending: &mut Pending,
        owner: &mut Owner,
        stats: &mut ContactStats,
    ) {
        let count = pending.held_count;
        if count == 0 {
            return;
        }
        let bodies = rough::Bodies {
            velocity: if D::ACTIVE { self.predicted } else { self.velocity },
            motion: self.motion,
            spin: self.spin,
            inv_inertia: self.inv_inertia,
            radius: self.radius,
            inv_mass: self.inv_mass,
            material: self.material,
        };
        let (held, states) = (&pending.held[..count], if WALL { &*span.walls } else { &*span.pairs });
        pending.batch.gather::<WALL>(held, &bodies, self.table, states);
        pending.held_count = 0;
        self.flush::<D, TRACK_GAPS, WALL>(span, pending, owner, stats);
    }

    /// Computes the gathered contacts (against a wall if `WALL`, else
    /// pairs) and applies them in the order they were held: records,
    /// contact states, torques, first contacts, reactions, and the forces
    /// summed per slot in `owner`.
    #[inline(never)]
    fn flush<D: NormalDamping, const TRACK_GAPS: bool, const WALL: bool>(
        &self,
        span: &mut Span<'_>,
        pending: &mut Pending,
        owner: &mut Owner,
        stats: &mut ContactStats,
    ) {
        let laws = &self.step.laws;
        let batch = &mut pending.batch;
        batch.compute::<D>(laws, 2.0 * self.step.half_step, self.step.avx2);
        // A pair is two touching entries, one from each particle.
        let sides = if WALL { 1 } else { 2 };
        for (k, c) in pending.held[..batch.len()].iter().enumerate() {
            let out = batch.outcome(k);
            let (h, inv_reduced_mass, smaller_diameter) = batch.recorded(k);
            let seen = Measured {
                overlap: h,
                stiffness: out.stiffness,
                sqrt_overlap: out.sqrt_overlap,
                approach: out.approach,
                inv_reduced_mass,
                smaller_diameter,
            };
            let i = c.i as usize;
            record::<TRACK_GAPS>(&seen, sides, i, stats);
            if TRACK_GAPS && laws.adhesion == AdhesionLaw::Jkr {
                let linear = normal::linear_measure(out.normal_stiffness, inv_reduced_mass);
                stats.impact_measure = stats.impact_measure.max(linear);
            }
            let state = if WALL { &mut span.walls[c.state as usize] } else { &mut span.pairs[c.state as usize] };
            batch.store_state(k, state);
            stats.dissipated += out.dissipated;
            state.seen = self.step.evaluation;
            let local = i - span.start;
            stamp_first_contact(&mut span.first_contact[local], self.step.time, h, out.approach);
            span.torque[local] += out.torque[0];
            if !WALL {
                self.react(span, c.j as usize, out.force, out.torque[1], h, out.approach);
            }
            owner.add(span, i, out.force);
        }
        batch.clear();
    }

    /// Times the closing of the gap between `i` and `j`, whose centres are
    /// `dist2.sqrt()` apart (m), more than `rsum` (m).
    #[inline(never)]
    fn gap<D: NormalDamping>(&self, i: usize, j: usize, rsum: f64, dist2: f64, stats: &mut ContactStats) {
        let horizon = self.step.horizon;
        // Cheap screen: can this pair close within the horizon at all?
        let reach =
            rsum + (self.speed[i] + self.speed[j]) * horizon.time + horizon.gravity * horizon.time * horizon.time;
        if dist2 < reach * reach {
            // Each side sees its own velocity after the coming kick against
            // the other's current one; the faster view bounds the closing.
            let mut closing = (self.predicted::<D>(i) - self.velocity[j]).norm();
            if D::ACTIVE {
                closing = closing.max((self.predicted::<D>(j) - self.velocity[i]).norm());
            }
            let t = closing_time(dist2.sqrt() - rsum, closing, horizon.gravity);
            stats.min_closing_time = stats.min_closing_time.min(t);
        }
    }

    /// Visits the walls near slot `i` that it touches or is within
    /// `reach` (m) of, with their gaps (m, negative when overlapping); times
    /// the others as gaps.
    #[inline(always)]
    fn each_wall<const TRACK_GAPS: bool>(
        &self,
        i: usize,
        reach: f64,
        stats: &mut ContactStats,
        mut visit: impl FnMut(usize, f64, &mut ContactStats),
    ) {
        let (xi, ri) = (self.position[i], self.radius[i]);
        let mut near = self.neighbors.walls_of(i);
        while near != 0 {
            let w = near.trailing_zeros() as usize;
            let wall = &self.walls[w];
            near &= near - 1;
            let gap = -overlap::wall_overlap(wall.distance(&xi), self.position_low[i][wall.axis] * wall.inward, ri);
            if gap >= reach {
                if TRACK_GAPS {
                    let t = closing_time(gap, self.speed[i], 0.5 * self.step.horizon.gravity);
                    stats.min_closing_time = stats.min_closing_time.min(t);
                }
                continue;
            }
            visit(w, gap, stats);
        }
    }

    /// The [`Touch`] of slot `i` and wall `w` at `gap` (m).
    #[inline(always)]
    fn wall_touch<D: NormalDamping>(&self, i: usize, w: usize, gap: f64) -> Touch {
        let (mi, ri) = (self.material[i], self.radius[i]);
        Touch {
            overlap: -gap,
            unit: self.walls[w].normal(),
            relative_velocity: self.predicted::<D>(i),
            reduced_radius: ri,
            inv_reduced_mass: self.inv_mass[i],
            modulus: self.table.wall_modulus(mi),
            alpha: self.table.wall_alpha[mi as usize],
            smaller_diameter: 2.0 * ri,
        }
    }

    /// Force on `i` from the walls it touches.
    #[inline(never)]
    fn on_walls<D: NormalDamping, const TRACK_GAPS: bool>(
        &self,
        span: &mut Span<'_>,
        i: usize,
        stats: &mut ContactStats,
    ) -> Vec3 {
        let k = i - span.start;
        let mut f = Vec3::zeros();
        self.each_wall::<TRACK_GAPS>(i, 0.0, stats, |w, gap, stats| {
            let touch = self.wall_touch::<D>(i, w, gap);
            let (fw, approach) = contact_force::<D, TRACK_GAPS>(&touch, 1, i, 2.0 * self.step.half_step, stats);
            f += fw;
            stamp_first_contact(&mut span.first_contact[k], self.step.time, -gap, approach);
        });
        f
    }

    /// The full loop's wall contacts of `i`: held for the batch as
    /// [`Self::rough_pair`] holds pairs.
    #[inline(never)]
    fn rough_walls<D: NormalDamping, const TRACK_GAPS: bool>(
        &self,
        span: &mut Span<'_>,
        pending: &mut Pending,
        owner: &mut Owner,
        i: usize,
        stats: &mut ContactStats,
    ) {
        let k = i - span.start;
        self.each_wall::<TRACK_GAPS>(i, self.step.reach, stats, |w, gap, stats| {
            let state = k * self.walls.len() + w;
            let continuing = span.walls[state].seen + 1 == self.step.evaluation;
            let coefficients = || {
                let (modulus, work) =
                    (self.table.wall_modulus(self.material[i]), self.table.wall_surface(self.material[i]).work);
                adhesion::Jkr { modulus, reduced_radius: self.radius[i], work }
            };
            let holds = self.holds(-gap, continuing, coefficients, stats);
            if !holds {
                if TRACK_GAPS && gap > 0.0 {
                    let t = closing_time(gap, self.speed[i], 0.5 * self.step.horizon.gravity);
                    stats.min_closing_time = stats.min_closing_time.min(t);
                }
                return;
            }
            if !continuing {
                span.walls[state] = ContactState::default();
            }
            // A wall is a pair at unit distance along its normal, with no body beyond.
            let held = Held {
                i: i as u32,
                j: u32::MAX,
                state: state as u32,
                overlap: -gap,
                distance: 1.0,
                separation: self.walls[w].normal(),
            };
            if pending.hold(held) {
                self.flush_held::<D, TRACK_GAPS, true>(span, pending, owner, stats);
            }
        });
    }
}

/// Contacts of the full loop held for [`rough::Batch`].
#[derive(Debug, Clone, Default)]
struct Pending {
    batch: Batch,
    /// Contacts found holding, in the order found: the loop finds them
    /// cheaply, one at a time, and the batch gathers their lanes in one pass
    /// ([`Batch::gather`]) and applies their results in this order.
    held: [Held; BATCH],
    /// How many of `held` are in use.
    held_count: usize,
}

impl Pending {
    /// Holds a contact; true when the batch is full.
    #[inline(always)]
    fn hold(&mut self, held: Held) -> bool {
        self.held[self.held_count] = held;
        self.held_count += 1;
        self.held_count == BATCH
    }
}

/// The slot whose own contact forces are being summed, and their sum: the
/// sum is added to the slot's force once, when the next slot begins.
struct Owner {
    slot: usize,
    sum: Vec3,
}

impl Owner {
    fn none() -> Owner {
        Owner { slot: usize::MAX, sum: Vec3::zeros() }
    }

    /// Adds the force `f` (N) on slot `i`.
    #[inline(always)]
    fn add(&mut self, span: &mut Span<'_>, i: usize, f: Vec3) {
        if i != self.slot {
            self.finish(span);
            self.slot = i;
        }
        self.sum += f;
    }

    /// Adds the sum to its slot and starts afresh.
    #[inline(always)]
    fn finish(&mut self, span: &mut Span<'_>) {
        if self.slot != usize::MAX {
            span.force[self.slot - span.start] += self.sum;
        }
        *self = Owner::none();
    }
}

/// What the per-particle pass before the force loop reads: the state of
/// every particle, each slice cut to the particle count (the rotational
/// ones to zero when the laws do not turn the particles).
struct Kinematics<'a> {
    velocity: &'a [Vec3],
    force: &'a [Vec3],
    inv_mass: &'a [f64],
    material: &'a [u16],
    relaxation_time: &'a [f64],
    spin: &'a [Vec3],
    torque: &'a [Vec3],
    inv_inertia: &'a [f64],
    /// Effective gravity per material, m/s^2.
    gravity: &'a [Vec3],
    /// Half the step, s.
    kick: f64,
    /// dt^2 / 12, s^2.
    rest_factor: f64,
}

impl Kinematics<'_> {
    /// Fills slot `k`'s velocity as the dashpots see it and its
    /// [`Motion`], where asked for.
    #[inline(always)]
    fn fill(&self, k: usize, predicted: Option<&mut Vec3>, motion: Option<&mut Motion>) {
        let rest = self.rest_factor / self.relaxation_time[k];
        let gravity = self.gravity[self.material[k] as usize];
        if let Some(u) = predicted {
            *u = self.velocity[k] + self.force[k] * (self.inv_mass[k] * self.kick) + gravity * rest;
        }
        if let Some(m) = motion {
            *m = Motion {
                drift: self.velocity[k] - gravity * (self.kick - rest),
                spin_predicted: self.spin[k] + self.torque[k] * (self.inv_inertia[k] * self.kick),
            };
        }
    }
}

fn forces<D: NormalDamping, const TRACK_GAPS: bool, const FULL: bool>(
    table: &PairTable,
    p: &mut Particles,
    out: Out<'_>,
    scratch: &mut Vec<Scratch>,
    neighbors: &NeighborList,
    domain: &Domain,
    step: Step<'_>,
) -> ContactStats {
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
        angular_velocity,
        inv_inertia,
        torque,
        wall_contacts,
        ..
    } = p;
    let Out { force: out, torque: out_torque, pairs, predicted, motion } = out;
    let n = velocity.len();
    let spinning = if FULL { n } else { 0 };
    // Every slice cut to one length, so that indexing them by a slot needs
    // no bounds checks: this pass streams every particle's state.
    let kinematics = Kinematics {
        velocity: &velocity[..n],
        force: &force[..n],
        inv_mass: &inv_mass[..n],
        material: &material[..n],
        relaxation_time: &relaxation_time[..n],
        spin: &angular_velocity[..spinning],
        torque: &torque[..spinning],
        inv_inertia: &inv_inertia[..spinning],
        gravity: step.gravity,
        kick: step.half_step,
        // dt^2 / 12 = half^2 / 3: the rest velocity is -g dt^2 / (12 tau).
        rest_factor: step.half_step * step.half_step / 3.0,
    };
    // Once per particle rather than at each of its contacts (a dense bed
    // has three or more per particle), in one pass when both are needed.
    if D::ACTIVE {
        predicted.resize(n, Vec3::zeros());
    }
    if FULL {
        motion.resize(n, Motion::default());
    }
    let (predicted, motion) = (&mut predicted[..if D::ACTIVE { n } else { 0 }], &mut motion[..spinning]);
    if step.parallel {
        match (D::ACTIVE, FULL) {
            (true, true) => predicted
                .par_iter_mut()
                .zip(motion.par_iter_mut())
                .enumerate()
                .for_each(|(k, (u, m))| kinematics.fill(k, Some(u), Some(m))),
            (true, false) => predicted.par_iter_mut().enumerate().for_each(|(k, u)| kinematics.fill(k, Some(u), None)),
            (false, true) => motion.par_iter_mut().enumerate().for_each(|(k, m)| kinematics.fill(k, None, Some(m))),
            (false, false) => {}
        }
    } else {
        for k in 0..n {
            kinematics.fill(k, predicted.get_mut(k), motion.get_mut(k));
        }
    }
    let (velocity, inv_mass, material, angular_velocity, inv_inertia) =
        (kinematics.velocity, kinematics.inv_mass, kinematics.material, kinematics.spin, kinematics.inv_inertia);
    let run = Loop {
        table,
        neighbors,
        walls: &domain.walls,
        image: MinImage::new(domain),
        position,
        position_low,
        velocity,
        speed,
        radius,
        inv_mass,
        material,
        spin: angular_velocity,
        inv_inertia,
        predicted,
        motion,
        step,
    };
    let walls = domain.walls.len();
    let stats = if step.parallel {
        let n = out.len();
        let tasks = n.div_ceil(CHUNK).max(1);
        scratch.resize_with(tasks, Scratch::default);
        let mut spans = Vec::with_capacity(tasks);
        let (mut rest_f, mut rest_t, mut rest_s) = (&mut *out, &mut first_contact[..], &mut scratch[..]);
        let (mut rest_q, mut rest_p, mut rest_w) = (&mut *out_torque, &mut *pairs, &mut wall_contacts[..]);
        for t in 0..tasks {
            let len = CHUNK.min(rest_f.len());
            let (f, rf) = std::mem::take(&mut rest_f).split_at_mut(len);
            let (c, rt) = std::mem::take(&mut rest_t).split_at_mut(len);
            let (s, rs) = std::mem::take(&mut rest_s).split_first_mut().expect("one scratch per task");
            let start = t * CHUNK;
            let (q, rq, pr, rp, w, rw);
            if FULL {
                (q, rq) = std::mem::take(&mut rest_q).split_at_mut(len);
                let pair_len = neighbors.pair_start(start + len) - neighbors.pair_start(start);
                (pr, rp) = std::mem::take(&mut rest_p).split_at_mut(pair_len);
                (w, rw) = std::mem::take(&mut rest_w).split_at_mut(len * walls);
            } else {
                (q, rq, pr, rp, w, rw) = (&mut [][..], &mut [][..], &mut [][..], &mut [][..], &mut [][..], &mut [][..]);
            }
            spans.push(Span {
                start,
                force: f,
                first_contact: c,
                scratch: s,
                torque: q,
                pair_start: neighbors.pair_start(start),
                pairs: pr,
                walls: w,
            });
            (rest_f, rest_t, rest_s) = (rf, rt, rs);
            if FULL {
                (rest_q, rest_p, rest_w) = (rq, rp, rw);
            }
        }
        spans
            .into_par_iter()
            .map(|span| run.run::<D, TRACK_GAPS, FULL>(span))
            .reduce(ContactStats::none, ContactStats::merge)
    } else {
        scratch.resize_with(1, Scratch::default);
        let span = Span {
            start: 0,
            force: out,
            first_contact,
            scratch: &mut scratch[0],
            torque: out_torque,
            pair_start: 0,
            pairs,
            walls: wall_contacts,
        };
        run.run::<D, TRACK_GAPS, FULL>(span)
    };
    for r in scratch.iter().flat_map(|s| &s.spill) {
        out[r.slot as usize] -= r.force;
        if FULL {
            out_torque[r.slot as usize] += r.torque;
        }
        if first_contact[r.slot as usize].is_nan() {
            first_contact[r.slot as usize] = r.began;
        }
    }
    stats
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
    if gap <= 0.0 {
        // Touching already (a body placed on another at rest would
        // otherwise give 0 / 0).
        return 0.0;
    }
    let root = (speed * speed + 4.0 * accel * gap).sqrt();
    if speed + root > 0.0 { 2.0 * gap / (speed + root) } else { f64::INFINITY }
}

/// Particles per parallel task.
const CHUNK: usize = 1024;
