//! The full loop's contact laws, computed on a batch of contacts at once.
//!
//! One contact of the full model is a long chain of square roots and
//! divisions (distance, dashpots, the springs' turn and slip limits), and
//! one contact at a time the CPU waits on that chain. The loop therefore
//! holds up to [`BATCH`] touching contacts (a few numbers each: [`Held`]),
//! then gathers what their laws read into lanes (one array per quantity) in
//! one pass ([`Batch::gather`]), runs each law over all lanes in a loop of its own, written
//! without branches so that several contacts are in flight at once (in SIMD
//! registers: [`Batch::compute`] uses AVX2 where the CPU has it), and then
//! scatters the results in the order it gathered them. Each lane does the
//! arithmetic of the one-contact-at-a-time law, operation for operation
//! (no fused multiply-add), so the forces are the same to the bit either way.

use super::Motion;
use crate::case::{RollingLaw, TangentialLaw};
use crate::contact::damping::NormalDamping;
use crate::contact::normal::{Lane, NormalLaw, jkr};
use crate::contact::{Laws, PairTable, SpringSlider, Surface, rolling, tangential};
use crate::contact_state::ContactState;
use crate::geometry::Vec3;
use crate::simd::Avx2;

/// Contacts per batch: four AVX2 registers per quantity.
pub const BATCH: usize = 16;

type Lanes = [f64; BATCH];

/// A vector quantity of the batch, one array per component.
#[derive(Debug, Clone, Copy)]
struct Lanes3 {
    x: Lanes,
    y: Lanes,
    z: Lanes,
}

impl Lanes3 {
    const ZERO: Lanes3 = Lanes3 { x: [0.0; BATCH], y: [0.0; BATCH], z: [0.0; BATCH] };

    #[inline(always)]
    fn get(&self, k: usize) -> Vec3 {
        Vec3::new(self.x[k], self.y[k], self.z[k])
    }

    #[inline(always)]
    fn set(&mut self, k: usize, v: Vec3) {
        (self.x[k], self.y[k], self.z[k]) = (v.x, v.y, v.z);
    }
}

/// A contact that the force loop found holding, before its lanes are
/// filled: a pair, or a sphere against a wall.
#[derive(Debug, Clone, Copy, Default)]
pub struct Held {
    /// Slot of the first body (the earlier particle of a pair).
    pub i: u32,
    /// Slot of the later particle of a pair (unused for a wall).
    pub j: u32,
    /// Index of the contact's state in the span's pair (or wall) states:
    /// its last one if it touched at the previous evaluation, else cleared.
    pub state: u32,
    /// Overlap, m.
    pub overlap: f64,
    /// Centre distance, m (1 for a wall).
    pub distance: f64,
    /// Separation of the centres, from the later particle to the earlier,
    /// m (a wall's inward unit normal); over `distance` it is the unit normal.
    pub separation: Vec3,
}

/// The per-particle arrays that a batch of contacts gathers from.
pub struct Bodies<'a> {
    /// Velocity as the dashpots see it, m/s.
    pub velocity: &'a [Vec3],
    /// Velocities as the springs see them.
    pub motion: &'a [Motion],
    /// Angular velocity, rad/s.
    pub spin: &'a [Vec3],
    /// 1 / moment of inertia, 1/(kg m^2).
    pub inv_inertia: &'a [f64],
    /// Radius, m.
    pub radius: &'a [f64],
    /// 1 / mass, 1/kg.
    pub inv_mass: &'a [f64],
    /// Index of the material.
    pub material: &'a [u16],
}

/// What a computed contact gives back to the loop.
#[derive(Debug, Clone, Copy)]
pub struct Outcome {
    /// Force on `i`, N.
    pub force: Vec3,
    /// Torque on `i` and on the other body, N m.
    pub torque: [Vec3; 2],
    /// Approach speed, m/s (positive when closing).
    pub approach: f64,
    /// Hertz stiffness K = E sqrt(R*), N/m^1.5.
    pub stiffness: f64,
    /// sqrt of the overlap (zero when apart), m^1/2.
    pub sqrt_overlap: f64,
    /// Normal contact stiffness 1.5 E a, N/m.
    pub normal_stiffness: f64,
    /// Work the contact's laws dissipated over the step, J.
    pub dissipated: f64,
}

/// Up to [`BATCH`] contacts, one array per quantity. Lanes at and beyond
/// `len` hold stale numbers; the laws run on them too (the arithmetic
/// cannot trap) and their results are never read.
#[derive(Debug, Clone)]
pub struct Batch {
    len: usize,
    overlap: Lanes,
    unit: Lanes3,
    velocity: Lanes3,
    drift: Lanes3,
    spin: [Lanes3; 2],
    spin_predicted: [Lanes3; 2],
    lever: [Lanes; 2],
    inv_moments: [Lanes; 2],
    reduced_radius: Lanes,
    inv_reduced_mass: Lanes,
    modulus: Lanes,
    alpha: Lanes,
    friction: Lanes,
    rolling_friction: Lanes,
    work: Lanes,
    tangential_ratio: Lanes,
    tangential_damping: Lanes,
    jkr_c: Lanes,
    jkr_b: Lanes,
    /// The tangential spring, m, and the EPSD rolling spring, N m: the
    /// contact's on entry (zero for a new contact), updated by the laws.
    spring: Lanes3,
    rolling: Lanes3,
    /// JKR: sqrt of the contact radius, m^1/2: the Newton start on entry
    /// (zero for none), the root after.
    root: Lanes,
    /// JKR: 1 / R*, 1/m.
    inv_radius: Lanes,
    /// Contact radius at the previous evaluation, m (zero for a new
    /// contact), and now.
    previous_radius: Lanes,
    contact_radius: Lanes,
    /// How long the contact lasted of the drift just taken, s: the whole
    /// step, or for a new contact the part since it began.
    duration: Lanes,
    /// Work dissipated over the step, J.
    dissipated: Lanes,
    /// The smaller diameter of the two bodies (a wall counts as larger), m.
    smaller_diameter: Lanes,
    // Results and the normal law's intermediates.
    force: Lanes3,
    torque: [Lanes3; 2],
    approach: Lanes,
    stiffness: Lanes,
    sqrt_overlap: Lanes,
    normal_stiffness: Lanes,
    dashpot: Lanes,
    load: Lanes,
    /// The tangential force, N, and the rolling torque, N m, of each lane.
    tangential: Lanes3,
    resisting: Lanes3,
    /// The tangential (m/s) and rolling (rad/s) velocities the dashpots
    /// see, for the dissipation of the slide's and the cap's fix-ups.
    tangential_damped: Lanes3,
    /// The tangential spring's advance over the step, m (for the slide's loss).
    advance: Lanes3,
    /// The rolling angle over the step, rad (for the EPSD cap's loss).
    roll_angle: Lanes3,
    rolling_damped: Lanes3,
    /// With a one-material table, whether every lane's coefficients are
    /// those of wall contacts (true) or of pairs (false), or neither yet.
    uniform_coefficients: Option<bool>,
}

impl Default for Batch {
    fn default() -> Batch {
        let (zero, zero3) = ([0.0; BATCH], Lanes3::ZERO);
        Batch {
            len: 0,
            overlap: zero,
            unit: zero3,
            velocity: zero3,
            drift: zero3,
            spin: [zero3; 2],
            spin_predicted: [zero3; 2],
            lever: [zero; 2],
            inv_moments: [zero; 2],
            reduced_radius: zero,
            inv_reduced_mass: zero,
            modulus: zero,
            alpha: zero,
            friction: zero,
            rolling_friction: zero,
            work: zero,
            tangential_ratio: zero,
            tangential_damping: zero,
            jkr_c: zero,
            jkr_b: zero,
            spring: zero3,
            rolling: zero3,
            root: zero,
            inv_radius: zero,
            previous_radius: zero,
            contact_radius: zero,
            duration: zero,
            dissipated: zero,
            smaller_diameter: zero,
            force: zero3,
            torque: [zero3; 2],
            approach: zero,
            stiffness: zero,
            sqrt_overlap: zero,
            normal_stiffness: zero,
            dashpot: zero,
            load: zero,
            tangential: zero3,
            resisting: zero3,
            tangential_damped: zero3,
            advance: zero3,
            roll_angle: zero3,
            rolling_damped: zero3,
            uniform_coefficients: None,
        }
    }
}

impl Batch {
    /// Number of contacts gathered.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Empties the batch.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Fills the lanes of the `held` contacts: pairs, or with `WALL` a
    /// sphere against a wall (no second body; the wall takes the sphere's
    /// material coefficients). Reads their bodies, their coefficients in
    /// `table` and their stored `states`.
    #[inline(always)]
    pub fn gather<const WALL: bool>(
        &mut self,
        held: &[Held],
        bodies: &Bodies<'_>,
        table: &PairTable,
        states: &[ContactState],
    ) {
        self.len = held.len();
        let n = bodies.radius.len();
        let lengths = [bodies.velocity.len(), bodies.motion.len(), bodies.spin.len(), bodies.inv_inertia.len()];
        let in_bodies =
            |c: &Held| (c.i as usize) < n && (WALL || (c.j as usize) < n) && (c.state as usize) < states.len();
        assert!(
            lengths.iter().all(|&l| l == n)
                && bodies.inv_mass.len() == n
                && bodies.material.len() == n
                && held.iter().all(in_bodies)
        );
        // SAFETY (every `get_unchecked` below): i < n, and j < n for a pair,
        // the length of every body array, and the state index is within
        // `states` (asserted above). A checked read per array and body was
        // a sixth of the gather's instructions.
        let (velocity, motion, spin, inv_inertia) = (bodies.velocity, bodies.motion, bodies.spin, bodies.inv_inertia);
        let (radius, inv_mass, material) = (bodies.radius, bodies.inv_mass, bodies.material);
        // 1 / (I + m r^2) from 1 / I: for a sphere I = 2/5 m r^2.
        const ROLLING_MOMENT: f64 = 2.0 / 7.0;
        // With one material every pair, and every wall contact, has the same
        // coefficients: they go into every lane once, not with each contact.
        let uniform = table.materials == 1;
        if uniform && self.uniform_coefficients != Some(WALL) {
            let (modulus, alpha, surface) = if WALL {
                (table.wall_modulus[0], table.wall_alpha[0], &table.wall_surface[0])
            } else {
                (table.modulus[0], table.alpha[0], &table.surface[0])
            };
            for k in 0..BATCH {
                self.set_coefficients(k, modulus, alpha, surface);
            }
            self.uniform_coefficients = Some(WALL);
        }
        for (k, c) in held.iter().enumerate() {
            let (i, h) = (c.i as usize, c.overlap);
            let (ri, mi, motion_i) =
                unsafe { (*radius.get_unchecked(i), *material.get_unchecked(i) as usize, motion.get_unchecked(i)) };
            let mut relative = unsafe { (*velocity.get_unchecked(i), motion_i.drift, *inv_mass.get_unchecked(i)) };
            self.spin[0].set(k, unsafe { *spin.get_unchecked(i) });
            self.spin_predicted[0].set(k, motion_i.spin_predicted);
            self.inv_moments[0][k] = unsafe { *inv_inertia.get_unchecked(i) } * ROLLING_MOMENT;
            let (lever, reduced_radius, smaller_radius);
            if WALL {
                // The wall is still and unturned, and takes the table's
                // wall coefficients; the contact point lies on its plane.
                self.spin[1].set(k, Vec3::zeros());
                self.spin_predicted[1].set(k, Vec3::zeros());
                self.inv_moments[1][k] = 0.0;
                (lever, reduced_radius, smaller_radius) = ([ri - h, 0.0], ri, ri);
                if !uniform {
                    self.set_coefficients(k, table.wall_modulus[mi], table.wall_alpha[mi], &table.wall_surface[mi]);
                }
            } else {
                let j = c.j as usize;
                let (rj, mj, motion_j) =
                    unsafe { (*radius.get_unchecked(j), *material.get_unchecked(j) as usize, motion.get_unchecked(j)) };
                relative.0 -= unsafe { *velocity.get_unchecked(j) };
                relative.1 -= motion_j.drift;
                relative.2 += unsafe { *inv_mass.get_unchecked(j) };
                self.spin[1].set(k, unsafe { *spin.get_unchecked(j) });
                self.spin_predicted[1].set(k, motion_j.spin_predicted);
                self.inv_moments[1][k] = unsafe { *inv_inertia.get_unchecked(j) } * ROLLING_MOMENT;
                (lever, reduced_radius, smaller_radius) =
                    ([ri - 0.5 * h, rj - 0.5 * h], ri * rj / (ri + rj), ri.min(rj));
                if !uniform {
                    let pair = mi * table.materials + mj;
                    self.set_coefficients(k, table.modulus[pair], table.alpha[pair], &table.surface[pair]);
                }
            }
            self.overlap[k] = h;
            // One division rather than three (a division costs a dozen
            // multiplications' time).
            self.unit.set(k, c.separation * (1.0 / c.distance));
            self.velocity.set(k, relative.0);
            self.drift.set(k, relative.1);
            self.inv_reduced_mass[k] = relative.2;
            self.lever[0][k] = lever[0];
            self.lever[1][k] = lever[1];
            self.reduced_radius[k] = reduced_radius;
            let state = unsafe { states.get_unchecked(c.state as usize) };
            self.spring.set(k, state.spring);
            self.rolling.set(k, state.rolling);
            self.root[k] = state.contact_root;
            self.previous_radius[k] = state.contact_root * state.contact_root;
            self.smaller_diameter[k] = 2.0 * smaller_radius;
        }
    }

    /// Sets lane `k`'s pair coefficients: modulus (Pa), damping
    /// coefficient alpha and surface coefficients.
    #[inline(always)]
    fn set_coefficients(&mut self, k: usize, modulus: f64, alpha: f64, s: &Surface) {
        self.modulus[k] = modulus;
        self.alpha[k] = alpha;
        self.friction[k] = s.friction;
        self.rolling_friction[k] = s.rolling_friction;
        self.work[k] = s.work;
        self.tangential_ratio[k] = s.tangential_ratio;
        self.tangential_damping[k] = s.tangential_damping;
        self.jkr_c[k] = s.jkr.c;
        self.jkr_b[k] = s.jkr.b;
    }

    /// Overlap (m), 1 / m* (1/kg) and smaller diameter (m) of contact `k`,
    /// as gathered, for the loop's record of it.
    #[inline(always)]
    pub fn recorded(&self, k: usize) -> (f64, f64, f64) {
        (self.overlap[k], self.inv_reduced_mass[k], self.smaller_diameter[k])
    }

    /// The results of contact `k`.
    #[inline(always)]
    pub fn outcome(&self, k: usize) -> Outcome {
        Outcome {
            force: self.force.get(k),
            torque: [self.torque[0].get(k), self.torque[1].get(k)],
            approach: self.approach[k],
            stiffness: self.stiffness[k],
            sqrt_overlap: self.sqrt_overlap[k],
            normal_stiffness: self.normal_stiffness[k],
            dissipated: self.dissipated[k],
        }
    }

    /// Writes contact `k`'s springs and the root of its contact radius
    /// into its `state`.
    #[inline(always)]
    pub fn store_state(&self, k: usize, state: &mut ContactState) {
        state.spring = self.spring.get(k);
        state.rolling = self.rolling.get(k);
        state.contact_root = self.root[k];
    }

    /// Runs the laws on every lane; `dt` (s) advances the springs; given
    /// `avx2`, the lanes run in AVX2 registers.
    pub fn compute<D: NormalDamping, Law: NormalLaw>(&mut self, laws: &Laws, dt: f64, avx2: Option<Avx2>) {
        #[cfg(target_arch = "x86_64")]
        if avx2.is_some() {
            // SAFETY: an `Avx2` exists only where detection found AVX2.
            unsafe { self.laws_avx2::<D, Law>(laws, dt) };
            return;
        }
        let _ = avx2;
        self.laws::<D, Law>(laws, dt);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn laws_avx2<D: NormalDamping, Law: NormalLaw>(&mut self, laws: &Laws, dt: f64) {
        self.laws::<D, Law>(laws, dt);
    }

    /// JKR: 1 / R* of every lane, and the Newton start of every contact
    /// ([`jkr::newton_start`]): its last root where usable, tested in
    /// the lanes; else a fresh start (a cube root, so not in the lanes),
    /// taken for the few contacts that need it, mostly new ones.
    #[inline(always)]
    fn jkr_starts(&mut self) {
        let mut fresh = LaneSet::NONE;
        for k in 0..BATCH {
            self.inv_radius[k] = 1.0 / self.reduced_radius[k];
            fresh.flag(k, !jkr::usable_guess(self.root[k], self.inv_radius[k], self.jkr_c[k]));
        }
        for k in fresh.below(self.len) {
            self.root[k] = jkr::fresh_start(self.overlap[k], self.inv_radius[k], self.jkr_c[k]);
        }
    }

    /// JKR: Newton on every lane from its start until each has converged
    /// ([`jkr::newton_step`]), a lane at a time keeping its root once
    /// converged, so each root is the one-contact-at-a-time iteration's.
    #[inline(always)]
    fn jkr_roots(&mut self) {
        // Whether each lane still iterates, as a 64-bit mask rather than a
        // bool, so that the step runs in the vector units.
        let mut active = [0u64; BATCH];
        for a in &mut active[..self.len] {
            *a = u64::MAX;
        }
        for _ in 0..jkr::NEWTON_ITERATIONS {
            let mut iterating = 0;
            for (k, active) in active.iter_mut().enumerate() {
                let (h, inv_radius) = (self.overlap[k], self.inv_radius[k]);
                let (next, converged) = jkr::newton_step(self.root[k], h, inv_radius, self.jkr_c[k]);
                self.root[k] = if *active != 0 { next } else { self.root[k] };
                *active &= u64::from(!converged).wrapping_neg();
                iterating |= *active;
            }
            if iterating == 0 {
                break;
            }
        }
    }

    /// The laws, each over all lanes.
    #[inline(always)]
    fn laws<D: NormalDamping, Law: NormalLaw>(&mut self, laws: &Laws, dt: f64) {
        if Law::HOLDS_APART {
            self.jkr_starts();
            self.jkr_roots();
        }
        self.normal::<D, Law>(dt);
        if laws.tangential == TangentialLaw::Mindlin {
            self.tangential::<D>(dt);
        }
        match laws.rolling {
            RollingLaw::Off => {}
            RollingLaw::ConstantTorque => self.rolling::<false>(laws.rolling_damping, dt),
            RollingLaw::Epsd => self.rolling::<true>(laws.rolling_damping, dt),
        }
    }

    /// The normal force of the case's law with damping, the
    /// adhesion-corrected load of the friction limits, the contact radius
    /// and how long the contact lasted of the drift of `dt` (s), and the
    /// dashpot's work over it.
    #[inline(always)]
    fn normal<D: NormalDamping, Law: NormalLaw>(&mut self, dt: f64) {
        for k in 0..BATCH {
            let (h, radius, modulus) = (self.overlap[k], self.reduced_radius[k], self.modulus[k]);
            let sqrt_r = radius.sqrt();
            let stiffness = modulus * sqrt_r;
            let sqrt_h = h.max(0.0).sqrt();
            let lane = Lane {
                overlap: h,
                sqrt_overlap: sqrt_h,
                reduced_radius: radius,
                sqrt_radius: sqrt_r,
                modulus,
                stiffness,
                work: self.work[k],
                root: self.root[k],
                inv_radius: self.inv_radius[k],
                jkr_b: self.jkr_b[k],
            };
            let (elastic, contact_radius, pull_off) = Law::lane(&lane);
            let unit = self.unit.get(k);
            let approach = -self.velocity.get(k).dot(&unit);
            // The normal dashpot coefficient, N s/m (zero without damping),
            // built on the contact radius: Tsuji's alpha sqrt(m* E a), which
            // for Hertz is alpha sqrt(m* K sqrt(h)), and which keeps a JKR
            // contact damped while it holds at a negative overlap.
            let dashpot = if D::ACTIVE {
                let (root_h, touching) =
                    if Law::HOLDS_APART { (contact_radius / sqrt_r, contact_radius > 0.0) } else { (sqrt_h, h > 0.0) };
                let c = D::coefficient(self.alpha[k], stiffness, 1.0 / self.inv_reduced_mass[k], root_h);
                if touching { c } else { 0.0 }
            } else {
                0.0
            };
            let mut normal_force = elastic + dashpot * approach;
            let load = if !Law::ADHESIVE {
                normal_force = normal_force.max(0.0);
                normal_force
            } else {
                (elastic + 2.0 * pull_off).abs()
            };
            // A new contact began part-way through the drift, when its
            // overlap was zero: h / v_n ago at the drift's closing speed.
            let drift_approach = -self.drift.get(k).dot(&unit);
            let onset = if drift_approach > 0.0 { (h.max(0.0) / drift_approach).min(dt) } else { dt };
            self.duration[k] = if self.previous_radius[k] > 0.0 { dt } else { onset };
            self.contact_radius[k] = contact_radius;
            if !Law::HOLDS_APART {
                self.root[k] = contact_radius.sqrt();
            }
            self.dissipated[k] = (normal_force - elastic) * approach * dt;
            self.force.set(k, unit * normal_force);
            self.torque[0].set(k, Vec3::zeros());
            self.torque[1].set(k, Vec3::zeros());
            self.approach[k] = approach;
            self.stiffness[k] = stiffness;
            self.sqrt_overlap[k] = sqrt_h;
            self.normal_stiffness[k] = 1.5 * modulus * contact_radius;
            self.dashpot[k] = dashpot;
            self.load[k] = load;
        }
    }

    /// The tangential spring with Coulomb slip, and its torques; `dt` (s)
    /// is the step, over which the dashpot works.
    #[inline(always)]
    fn tangential<D: NormalDamping>(&mut self, dt: f64) {
        let mut slides = LaneSet::NONE;
        for k in 0..BATCH {
            let n = self.unit.get(k);
            let lever = [self.lever[0][k], self.lever[1][k]];
            let stiffness = self.tangential_ratio[k] * self.normal_stiffness[k];
            let previous_stiffness = self.tangential_ratio[k] * 1.5 * self.modulus[k] * self.previous_radius[k];
            let (spring, stored) = tangential::rescale(&self.spring.get(k), previous_stiffness, stiffness);
            // Tsuji's tangential dashpot alpha sqrt(m* k_t): the normal one
            // scaled by sqrt(k_t / (K sqrt(h))).
            let damping = self.dashpot[k] * self.tangential_damping[k];
            let at_contact = |v: Vec3, spin: [Vec3; 2]| {
                let v = v - (spin[0] * lever[0] + spin[1] * lever[1]).cross(&n);
                v - n * n.dot(&v)
            };
            let slip = at_contact(self.drift.get(k), [self.spin[0].get(k), self.spin[1].get(k)]);
            let damped = if D::ACTIVE {
                at_contact(self.velocity.get(k), [self.spin_predicted[0].get(k), self.spin_predicted[1].get(k)])
            } else {
                Vec3::zeros()
            };
            let law = SpringSlider { stiffness, damping, limit: self.friction[k] * self.load[k] };
            let (spring, force) = tangential::stick(&spring, &n, &slip, &damped, self.duration[k], &law);
            self.spring.set(k, spring);
            self.tangential.set(k, force);
            // Lost to the stiffness change, and to the dashpot while it sticks.
            self.dissipated[k] += stored + damping * damped.norm_squared() * dt;
            self.tangential_damped.set(k, damped);
            self.advance.set(k, slip * self.duration[k]);
            slides.flag(k, tangential::slides(&force, &law));
        }
        // The limit's square root and divisions, for the contacts that slide.
        slides.fix_up(self.len, |k, take| {
            let stiffness = self.tangential_ratio[k] * self.normal_stiffness[k];
            let law = SpringSlider { stiffness, damping: 0.0, limit: self.friction[k] * self.load[k] };
            let trial = self.spring.get(k);
            let (spring, force) = tangential::slide(&self.tangential.get(k), &law);
            // The slide's loss is the work the bodies did against the spring
            // over its advance (the force going from the turned spring's to
            // the cut one's, by the trapezoid rule) less the energy the cut
            // spring stores: 1/2 k (|trial|^2 - |cut|^2 - (trial - cut).advance),
            // which is mu |F_n| times the slip in steady sliding and zero
            // where the cut is nil. The dashpot idles: its work, booked above
            // as if the contact stuck, is taken back.
            let damping = self.dashpot[k] * self.tangential_damping[k];
            let advance = self.advance.get(k);
            let slid =
                0.5 * stiffness * (trial.norm_squared() - spring.norm_squared() - (trial - spring).dot(&advance))
                    - damping * self.tangential_damped.get(k).norm_squared() * dt;
            self.spring.set(k, if take { spring } else { trial });
            self.tangential.set(k, if take { force } else { self.tangential.get(k) });
            self.dissipated[k] += if take { slid } else { 0.0 };
        });
        for k in 0..BATCH {
            let (n, force) = (self.unit.get(k), self.tangential.get(k));
            self.force.set(k, self.force.get(k) + force);
            let arm = n.cross(&force);
            self.torque[0].set(k, -arm * self.lever[0][k]);
            self.torque[1].set(k, -arm * self.lever[1][k]);
        }
    }

    /// Rolling resistance (`EPSD` or constant torque; `eta` is EPSD's
    /// dashpot ratio), added to the torques.
    #[inline(always)]
    fn rolling<const EPSD: bool>(&mut self, eta: f64, dt: f64) {
        let mut capped = LaneSet::NONE;
        for k in 0..BATCH {
            let n = self.unit.get(k);
            let (radius, mu_r) = (self.reduced_radius[k], self.rolling_friction[k]);
            let rolling_velocity = rolling::rolling_part(&(self.spin[0].get(k) - self.spin[1].get(k)), &n);
            let limit = self.rolling_limit(k);
            let resisting = if EPSD {
                let stiffness = rolling::epsd_stiffness(self.normal_stiffness[k], mu_r, radius);
                let previous_stiffness =
                    rolling::epsd_stiffness(1.5 * self.modulus[k] * self.previous_radius[k], mu_r, radius);
                let (spring, stored) = rolling::rescale(&self.rolling.get(k), previous_stiffness, stiffness);
                let inertia = 1.0 / (self.inv_moments[0][k] + self.inv_moments[1][k]);
                let damping = 2.0 * eta * (inertia * stiffness).sqrt();
                let relative = self.spin_predicted[0].get(k) - self.spin_predicted[1].get(k);
                let damped = rolling::rolling_part(&relative, &n);
                let law = SpringSlider { stiffness, damping, limit };
                self.roll_angle.set(k, rolling_velocity * self.duration[k]);
                let (spring, torque) =
                    rolling::epsd_elastic(&spring, &n, &rolling_velocity, &damped, self.duration[k], &law);
                self.rolling.set(k, spring);
                self.dissipated[k] += stored + damping * damped.norm_squared() * dt;
                self.rolling_damped.set(k, damped);
                capped.flag(k, rolling::epsd_capped(&spring, &law));
                torque
            } else {
                // Against the rolling at the full torque.
                self.dissipated[k] += limit * rolling_velocity.norm() * dt;
                rolling::constant_torque(&rolling_velocity, limit)
            };
            self.resisting.set(k, resisting);
        }
        if EPSD {
            // In a packed bed few springs are at the cap; while spheres
            // settle and roll past each other, about half are.
            capped.fix_up(self.len, |k, take| {
                let law = SpringSlider { stiffness: 0.0, damping: 0.0, limit: self.rolling_limit(k) };
                let trial = self.rolling.get(k);
                let (spring, torque) = rolling::epsd_cap(&trial, &law);
                // The cap's loss, as the slide's: the work against the spring
                // over the rolling angle (trapezoid) less what the capped
                // spring stores; the dashpot idles.
                let (mu_r, radius) = (self.rolling_friction[k], self.reduced_radius[k]);
                let stiffness = rolling::epsd_stiffness(self.normal_stiffness[k], mu_r, radius);
                let inertia = 1.0 / (self.inv_moments[0][k] + self.inv_moments[1][k]);
                let damping = 2.0 * eta * (inertia * stiffness).sqrt();
                let capped = rolling::stored(&trial, stiffness) - rolling::stored(&spring, stiffness)
                    + 0.5 * (trial - spring).dot(&self.roll_angle.get(k))
                    - damping * self.rolling_damped.get(k).norm_squared() * dt;
                self.rolling.set(k, if take { spring } else { trial });
                self.resisting.set(k, if take { torque } else { self.resisting.get(k) });
                self.dissipated[k] += if take { capped } else { 0.0 };
            });
        }
        for k in 0..BATCH {
            let resisting = self.resisting.get(k);
            self.torque[0].set(k, self.torque[0].get(k) + resisting);
            self.torque[1].set(k, self.torque[1].get(k) - resisting);
        }
    }

    /// The rolling limit mu_r R* |F_n0| of lane `k`, N m.
    #[inline(always)]
    fn rolling_limit(&self, k: usize) -> f64 {
        self.rolling_friction[k] * self.reduced_radius[k] * self.load[k]
    }
}

/// A set of lanes, one bit each: built in a law's loop over the lanes
/// (the compiler keeps it in vector registers there), so that a fix-up for
/// the few lanes that need one visits those alone.
#[derive(Clone, Copy)]
struct LaneSet(u32);

impl LaneSet {
    const NONE: LaneSet = LaneSet(0);

    /// Past this many lanes in the set, [`Self::fix_up`] runs on all lanes.
    const MANY: u32 = BATCH as u32 / 4;

    /// Applies a fix-up to the set's lanes below `len`: `fix(k, take)`
    /// computes lane `k`'s and stores it only where `take`. A few lanes are
    /// visited alone (`take` true); more than [`Self::MANY`] cost more one at
    /// a time, each a square root and a division or two, than every lane
    /// in the vector units, so then every lane is visited and `take` says
    /// whether it is in the set. Either way each taken lane gets the same
    /// numbers.
    #[inline(always)]
    fn fix_up(self, len: usize, mut fix: impl FnMut(usize, bool)) {
        let set = self.0 & ((1u64 << len) - 1) as u32;
        if set.count_ones() > Self::MANY {
            for k in 0..BATCH {
                fix(k, set >> k & 1 != 0);
            }
        } else {
            for k in LaneSet(set).below(len) {
                fix(k, true);
            }
        }
    }

    /// Adds lane `k` if `flag`.
    #[inline(always)]
    fn flag(&mut self, k: usize, flag: bool) {
        self.0 |= u32::from(flag) << k;
    }

    /// The lanes in the set below `len`, in order.
    #[inline(always)]
    fn below(self, len: usize) -> impl Iterator<Item = usize> {
        let mut bits = self.0 & ((1u64 << len) - 1) as u32;
        std::iter::from_fn(move || {
            (bits != 0).then(|| {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                k
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::AdhesionLaw;
    use crate::contact::damping::Viscoelastic;
    use crate::contact::normal::with_normal_law;

    /// A batch of contacts in every regime the laws branch on (new and
    /// continuing, sticking and sliding, springs to turn, adhesive pull).
    fn batch(laws: &Laws) -> Batch {
        let mut b = Batch::default();
        let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut vector = |scale: f64| Vec3::new(next(), next(), next()) * scale;
        b.len = BATCH;
        let jkr = jkr::JkrContact { modulus: 1e7, reduced_radius: 1.0, work: 1e-4 }.constants();
        for k in 0..BATCH {
            let radius = 5e-5 * (1.0 + vector(1.0).x);
            b.overlap[k] = 1e-7 * vector(1.0).x.abs() * (k % 4) as f64;
            b.unit.set(k, vector(1.0).normalize());
            b.velocity.set(k, vector(1e-2));
            b.reduced_radius[k] = radius;
            b.inv_reduced_mass[k] = 1e9;
            b.modulus[k] = 1e7;
            b.alpha[k] = 0.3;
            b.drift.set(k, vector(1e-2));
            for side in 0..2 {
                b.spin[side].set(k, vector(10.0));
                b.spin_predicted[side].set(k, vector(10.0));
                b.lever[side][k] = radius;
                b.inv_moments[side][k] = 1e12;
            }
            (b.friction[k], b.rolling_friction[k], b.work[k]) = (0.5, 0.1, 1e-4);
            b.tangential_ratio[k] = 0.8;
            b.tangential_damping[k] = (1.5f64 * 0.8).sqrt();
            (b.jkr_c[k], b.jkr_b[k]) = (jkr.c, jkr.b);
            // New contacts (every third) start with no spring.
            let continuing = k % 3 != 0;
            let scale = if continuing { 1.0 } else { 0.0 };
            b.spring.set(k, vector(1e-7 * (k % 5) as f64 * scale));
            b.rolling.set(k, vector(1e-11 * (k % 3) as f64 * scale));
            b.root[k] = if laws.adhesion == AdhesionLaw::Jkr && continuing { 1e-3 } else { 0.0 };
            // Continuing contacts were a little smaller or larger before.
            b.previous_radius[k] = scale * (radius * b.overlap[k]).sqrt() * (1.0 + 0.2 * vector(1.0).y);
        }
        b
    }

    /// The lanes' springs, forces and torques are the one-contact laws'
    /// (`tangential::force`, `rolling::epsd`) to the bit, whether few or
    /// many lanes slide or are at the rolling cap: both ways of
    /// [`LaneSet::fix_up`] run.
    #[test]
    fn lanes_follow_the_one_contact_laws() {
        let laws = Laws {
            tangential: TangentialLaw::Mindlin,
            rolling: RollingLaw::Epsd,
            adhesion: AdhesionLaw::Dmt,
            rolling_damping: 0.3,
        };
        let dt = 1e-7;
        let mut regimes = Vec::new();
        // Friction (and rolling friction) coefficients per lane: a large one
        // keeps a lane sticking (below its cap), a small one makes it slide.
        for (sliding, capped) in [(2, 16), (16, 2), (0, 0), (5, 5)] {
            let mut before = batch(&laws);
            for k in 0..BATCH {
                // Every lane touching and wound up, so that each can slide.
                let n = before.unit.get(k);
                before.overlap[k] = 1e-7 * (1 + k % 4) as f64;
                before.spring.set(k, n.cross(&Vec3::new(1e-7, 2e-7, 3e-7)));
                before.rolling.set(k, n.cross(&Vec3::new(3e-11, 1e-11, 2e-11)));
                before.friction[k] = if k < sliding { 1e-3 } else { 1e3 };
                // Every fourth a new contact, the others grown or shrunk.
                let a = (before.reduced_radius[k] * before.overlap[k]).sqrt();
                before.previous_radius[k] = if k % 4 == 0 { 0.0 } else { a * (0.8 + 0.1 * (k % 5) as f64) };
                before.rolling_friction[k] = if k < capped { 1e-4 } else { 1e2 };
            }
            let mut after = before.clone();
            with_normal_law!(laws.adhesion, Law => after.compute::<Viscoelastic, Law>(&laws, dt, Avx2::detect()));
            let (mut slid, mut at_cap) = (0, 0);
            for k in 0..BATCH {
                let n = before.unit.get(k);
                let lever = [before.lever[0][k], before.lever[1][k]];
                let at_contact = |v: Vec3, spin: [Vec3; 2]| {
                    let v = v - (spin[0] * lever[0] + spin[1] * lever[1]).cross(&n);
                    v - n * n.dot(&v)
                };
                let slip = at_contact(before.drift.get(k), [before.spin[0].get(k), before.spin[1].get(k)]);
                let spins = [before.spin_predicted[0].get(k), before.spin_predicted[1].get(k)];
                let damped = at_contact(before.velocity.get(k), spins);
                let sliding_law = SpringSlider {
                    stiffness: before.tangential_ratio[k] * after.normal_stiffness[k],
                    damping: after.dashpot[k] * before.tangential_damping[k],
                    limit: before.friction[k] * after.load[k],
                };
                let a_before = before.previous_radius[k];
                let before_stiffness = before.tangential_ratio[k] * 1.5 * before.modulus[k] * a_before;
                let (mut spring, _) =
                    tangential::rescale(&before.spring.get(k), before_stiffness, sliding_law.stiffness);
                // A new contact's spring runs from its onset, h / v_n ago.
                let approach = -before.drift.get(k).dot(&n);
                let onset = if approach > 0.0 { (before.overlap[k] / approach).min(dt) } else { dt };
                let duration = if a_before > 0.0 { dt } else { onset };
                assert_eq!(duration, after.duration[k]);
                let (_, sticking) = tangential::stick(&spring, &n, &slip, &damped, duration, &sliding_law);
                slid += usize::from(tangential::slides(&sticking, &sliding_law));
                let force = tangential::force(&mut spring, &n, &slip, &damped, duration, &sliding_law);
                assert_eq!(spring, after.spring.get(k), "lane {k} of {sliding} sliding");
                assert_eq!(force, after.tangential.get(k), "lane {k} of {sliding} sliding");

                let (radius, mu_r) = (before.reduced_radius[k], before.rolling_friction[k]);
                let stiffness = rolling::epsd_stiffness(after.normal_stiffness[k], mu_r, radius);
                let inertia = 1.0 / (before.inv_moments[0][k] + before.inv_moments[1][k]);
                let rolling_law = SpringSlider {
                    stiffness,
                    damping: 2.0 * laws.rolling_damping * (inertia * stiffness).sqrt(),
                    limit: mu_r * radius * after.load[k],
                };
                let rolling_velocity = rolling::rolling_part(&(before.spin[0].get(k) - before.spin[1].get(k)), &n);
                let damped = rolling::rolling_part(&(spins[0] - spins[1]), &n);
                let before_stiffness = rolling::epsd_stiffness(1.5 * before.modulus[k] * a_before, mu_r, radius);
                let (mut torque_spring, _) = rolling::rescale(&before.rolling.get(k), before_stiffness, stiffness);
                let (wound, _) =
                    rolling::epsd_elastic(&torque_spring, &n, &rolling_velocity, &damped, duration, &rolling_law);
                at_cap += usize::from(rolling::epsd_capped(&wound, &rolling_law));
                let torque = rolling::epsd(&mut torque_spring, &n, &rolling_velocity, &damped, duration, &rolling_law);
                assert_eq!(torque_spring, after.rolling.get(k), "lane {k} of {capped} capped");
                assert_eq!(torque, after.resisting.get(k), "lane {k} of {capped} capped");
            }
            regimes.push((sliding, slid, capped, at_cap));
        }
        // Each case put as many lanes in each regime as it meant to.
        for (sliding, slid, capped, at_cap) in regimes {
            assert_eq!((slid, at_cap), (sliding, capped));
        }
    }

    /// The AVX2 lanes give the scalar numbers to the bit, for every law.
    #[test]
    fn avx2_lanes_match_the_scalar_laws() {
        let Some(avx2) = Avx2::detect() else {
            return;
        };
        for adhesion in [AdhesionLaw::Off, AdhesionLaw::Dmt, AdhesionLaw::Jkr] {
            for rolling in [RollingLaw::Off, RollingLaw::ConstantTorque, RollingLaw::Epsd] {
                let laws = Laws { tangential: TangentialLaw::Mindlin, rolling, adhesion, rolling_damping: 0.3 };
                let (mut narrow, mut wide) = (batch(&laws), batch(&laws));
                with_normal_law!(adhesion, Law => narrow.compute::<Viscoelastic, Law>(&laws, 1e-7, None));
                with_normal_law!(adhesion, Law => wide.compute::<Viscoelastic, Law>(&laws, 1e-7, Some(avx2)));
                let bits = |b: &Batch, k: usize| {
                    let o = b.outcome(k);
                    let vectors = [o.force, o.torque[0], o.torque[1], b.spring.get(k), b.rolling.get(k)];
                    let scalars = [o.approach, o.stiffness, o.sqrt_overlap, o.normal_stiffness, b.root[k]];
                    let all: Vec<f64> = vectors.iter().flat_map(|v| v.iter().copied()).chain(scalars).collect();
                    assert!(all.iter().all(|x| x.is_finite()), "{adhesion:?} {rolling:?} lane {k}: {all:?}");
                    all.into_iter().map(f64::to_bits).collect::<Vec<u64>>()
                };
                for k in 0..BATCH {
                    assert_eq!(bits(&narrow, k), bits(&wide, k), "{adhesion:?} {rolling:?} lane {k}");
                }
            }
        }
    }
}
