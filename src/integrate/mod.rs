//! Time integration.
//!
//! The step is a Strang splitting, kick-drift-kick: half a kick with the
//! contact force, the *exact* flow of gravity, buoyancy and Stokes drag
//! (a linear ODE) for the whole step, then the second half kick. Without
//! drag it is velocity Verlet (symplectic: an elastic bounce keeps its
//! height); with drag, free fall carries no time-step error at all, and
//! the fixed point of the map is exact force balance F_contact = -m g_eff
//! for any step, so resting overlaps do not depend on the step.
//! Within a run of steps the second half kick is owed and given in the next
//! step's drift pass, as its own add, so the numbers are unchanged.

#[cfg(target_arch = "x86_64")]
mod avx2;

use crate::geometry::Vec3;
use crate::particles::Particles;
use crate::simd::Avx2;
use rayon::prelude::*;

/// Body forces acting on every particle outside contacts.
#[derive(Debug, Clone)]
pub struct BodyForces {
    /// Effective gravity per material, g (1 - rho_f / rho_p), m/s^2.
    pub gravity: Vec<Vec3>,
    /// Whether Stokes drag acts (viscosity > 0).
    pub drag: bool,
}

/// Coefficients of the exact free flight over one step `dt` for a particle
/// with relaxation time `tau`, in the form that keeps round-off small at rest:
/// v(dt) = v decay + g_eff reach,  x(dt) = x + (v reach + g_eff settle),
/// with decay = e^(-dt/tau), reach = tau (1 - decay), settle = tau (dt - reach).
/// The position increment is summed before it is added to x, so a particle at
/// rest takes one rounding of x per step, not two of opposite large terms.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightCoefficients {
    /// e^(-dt/tau).
    pub decay: f64,
    /// tau (1 - e^(-dt/tau)), s.
    pub reach: f64,
    /// tau (dt - reach), s^2 (evaluated without cancellation).
    pub settle: f64,
}

impl FlightCoefficients {
    /// Coefficients for step `dt` (s) and relaxation time `tau` (s).
    pub fn new(dt: f64, tau: f64) -> Self {
        let s = dt / tau;
        let decay = (-s).exp();
        let reach = -tau * (-s).exp_m1();
        // dt - reach = tau (s - 1 + e^-s) = tau s^2 (1/2 - s/6 + s^2/24 - ...)
        let lag = if s < 0.1 {
            let mut term = 0.5 * s * s;
            let mut sum = term;
            for k in 3..12 {
                term *= -s / k as f64;
                sum += term;
            }
            tau * sum
        } else {
            dt - reach
        };
        FlightCoefficients { decay, reach, settle: tau * lag }
    }
}

/// What the drift learned: energy dissipated by drag, largest speed and
/// displacements, and the first particle whose state stopped being finite.
/// (Inside the parallel reduction the three maxima hold squares.)
#[derive(Debug, Clone, Copy)]
pub struct DriftReport {
    /// Work done against Stokes drag during the drift, J.
    pub dissipated: f64,
    /// Largest particle speed after the drift, m/s.
    pub max_speed: f64,
    /// Largest displacement in the step, m. At the map's fixed point it is
    /// zero, while the synchronised velocity keeps an O(dt^2/tau) offset
    /// g dt^2 / (12 tau) of the splitting, so rest is judged by this.
    pub max_displacement: f64,
    /// Largest distance of a particle from its position at the last
    /// neighbour-list build, m (infinite when the list's reference does not
    /// match the particle set). Measured here to spare the list a pass.
    pub max_moved: f64,
    /// Slot of a particle with a non-finite position or velocity.
    pub non_finite: Option<usize>,
}

impl DriftReport {
    fn none() -> Self {
        DriftReport { dissipated: 0.0, max_speed: 0.0, max_displacement: 0.0, max_moved: 0.0, non_finite: None }
    }
    fn merge(self, o: Self) -> Self {
        DriftReport {
            dissipated: self.dissipated + o.dissipated,
            max_speed: self.max_speed.max(o.max_speed),
            max_displacement: self.max_displacement.max(o.max_displacement),
            max_moved: self.max_moved.max(o.max_moved),
            non_finite: self.non_finite.or(o.non_finite),
        }
    }
}

/// The integrator's per-particle coefficients for the current step size.
#[derive(Debug, Clone)]
pub struct Integrator {
    /// Per particle, the [`FlightCoefficients`] for the current step, one
    /// array per coefficient (so that four particles' load as one vector).
    decay: Vec<f64>,
    reach: Vec<f64>,
    settle: Vec<f64>,
    /// Rotating runs with drag: e^(-dt / tau_r) per particle, with the
    /// rotational relaxation time tau_r = I / (8 pi mu r^3) = 0.3 tau.
    spin_decay: Vec<f64>,
    for_step: f64,
    /// Run the AVX2 kernels of the drift and the spin kick (same results).
    avx2: Option<Avx2>,
    /// Time (s) of the last force and torque not yet given to the
    /// velocities: the closing half kick, deferred into the next step's
    /// opening one (both use the same force), which saves a pass over the
    /// particles each step.
    owed_kick: f64,
}

impl Default for Integrator {
    /// An integrator that uses the AVX2 kernel if this CPU has it.
    fn default() -> Self {
        Integrator {
            decay: Vec::new(),
            reach: Vec::new(),
            settle: Vec::new(),
            spin_decay: Vec::new(),
            for_step: 0.0,
            avx2: Avx2::detect(),
            owed_kick: 0.0,
        }
    }
}

/// Rotational over translational Stokes relaxation time of a sphere:
/// (2/5 m r^2 / (8 pi mu r^3)) / (m / (6 pi mu r)) = 3/10.
pub const SPIN_RELAXATION_RATIO: f64 = 0.3;

impl Integrator {
    /// The same integrator restricted to its scalar kernels (`false`), or
    /// allowed the AVX2 kernels where the CPU has it (`true`): the two give
    /// the same numbers to the bit, which tests check.
    pub fn with_vector_kernels(mut self, allowed: bool) -> Self {
        self.avx2 = if allowed { Avx2::detect() } else { None };
        self
    }

    /// Marks the cached coefficients stale (after the particles were reordered).
    pub fn invalidate(&mut self) {
        self.for_step = f64::NAN;
    }

    fn prepare(&mut self, p: &Particles, body: &BodyForces, dt: f64) {
        if body.drag && (self.for_step != dt || self.decay.len() != p.len()) {
            let coupled = p.coupled();
            let flight = |k: usize| {
                let tau = if coupled { p.relaxation_time[k] / p.drag_factor[k] } else { p.relaxation_time[k] };
                FlightCoefficients::new(dt, tau)
            };
            let flights: Vec<FlightCoefficients> = (0..p.len()).map(flight).collect();
            self.decay = flights.iter().map(|c| c.decay).collect();
            self.reach = flights.iter().map(|c| c.reach).collect();
            self.settle = flights.iter().map(|c| c.settle).collect();
            self.spin_decay.clear();
            if p.rotates() {
                self.spin_decay
                    .extend(p.relaxation_time.iter().map(|&tau| (-dt / (SPIN_RELAXATION_RATIO * tau)).exp()));
            }
            self.for_step = dt;
        }
    }

    /// First half of the step: half kick with the contact force (plus the
    /// closing half kick owed from the step before), then the exact drift
    /// under body forces for `dt` (s). `reference` holds the
    /// centres at the last neighbour-list build; `track_speed` stores each
    /// particle's speed for the adaptive step (a fixed step does not use it).
    pub fn kick_drift(
        &mut self,
        p: &mut Particles,
        body: &BodyForces,
        dt: f64,
        reference: &[Vec3],
        track_speed: bool,
        parallel: bool,
    ) -> DriftReport {
        self.prepare(p, body, dt);
        let owed = std::mem::take(&mut self.owed_kick);
        let coupled = p.coupled();
        let listed = reference.len() == p.len();
        // Only the owned slots move; ghosts are refreshed by their owners.
        let owned = p.owned();
        let first = owned.start;
        let Particles {
            position, position_low, velocity, speed, drag_impulse, force, inv_mass, mass, material, ..
        } = p;
        fn cut(v: &mut [Vec3], owned: std::ops::Range<usize>) -> &mut [Vec3] {
            if v.is_empty() { v } else { &mut v[owned] }
        }
        let (position, position_low, velocity, drag_impulse) = (
            cut(position, owned.clone()),
            cut(position_low, owned.clone()),
            cut(velocity, owned.clone()),
            cut(drag_impulse, owned.clone()),
        );
        let speed = &mut speed[owned.clone()];
        let step = Drift {
            dt,
            owed,
            decay: &self.decay,
            reach: &self.reach,
            settle: &self.settle,
            avx2: self.avx2,
            gravity: &body.gravity,
            force,
            inv_mass,
            mass,
            material,
            reference: if listed { reference } else { &[] },
            fluid_velocity: &p.fluid_velocity,
            fluid_acceleration: &p.fluid_acceleration,
        };
        let run = match (body.drag, coupled, track_speed) {
            (true, true, true) => Drift::range::<true, true, true>,
            (true, true, false) => Drift::range::<true, true, false>,
            (true, false, true) => Drift::range::<true, false, true>,
            (true, false, false) => Drift::range::<true, false, false>,
            (false, _, true) => Drift::range::<false, false, true>,
            (false, _, false) => Drift::range::<false, false, false>,
        };
        let mut report = if parallel {
            // Plain centres have no low parts: every chunk gets an empty one.
            let lows: Vec<&mut [Vec3]> = if position_low.is_empty() {
                (0..position.len().div_ceil(CHUNK)).map(|_| &mut [][..]).collect()
            } else {
                position_low.chunks_mut(CHUNK).collect()
            };
            let chunks = position
                .par_chunks_mut(CHUNK)
                .zip(lows)
                .zip(velocity.par_chunks_mut(CHUNK).zip(speed.par_chunks_mut(CHUNK)));
            if coupled {
                chunks
                    .zip(drag_impulse.par_chunks_mut(CHUNK))
                    .enumerate()
                    .map(|(c, (((x, low), (v, s)), j))| run(&step, first + c * CHUNK, x, low, v, s, j))
                    .reduce(DriftReport::none, DriftReport::merge)
            } else {
                chunks
                    .enumerate()
                    .map(|(c, ((x, low), (v, s)))| run(&step, first + c * CHUNK, x, low, v, s, &mut []))
                    .reduce(DriftReport::none, DriftReport::merge)
            }
        } else {
            run(&step, first, position, position_low, velocity, speed, drag_impulse)
        };
        if p.rotates() {
            report.dissipated += self.turn(p, dt, owed, body.drag, parallel);
        }
        report.max_speed = report.max_speed.sqrt();
        report.max_displacement = report.max_displacement.sqrt();
        report.max_moved = if listed { report.max_moved.sqrt() } else { f64::INFINITY };
        if report.non_finite.is_some() {
            report.non_finite =
                p.owned().find(|&k| !p.position[k].iter().chain(p.velocity[k].iter()).all(|c| c.is_finite()));
        }
        report
    }

    /// Bytes of particle arrays that one kick-drift reads and writes per
    /// particle, each element once (the compulsory memory traffic; the
    /// arrays in use follow the case: drag, coupling, the low-order centres,
    /// the speed of the adaptive step, rotation).
    pub fn streamed_bytes(p: &Particles, body: &BodyForces, track_speed: bool, listed: bool) -> usize {
        const V: usize = std::mem::size_of::<Vec3>();
        const F: usize = std::mem::size_of::<f64>();
        // force, inv_mass, material in; velocity and centre in and out.
        let mut bytes = V + F + std::mem::size_of::<u16>() + 2 * V + 2 * V;
        if !p.plain_centres {
            bytes += 2 * V;
        }
        if body.drag {
            // mass (the dissipated work) and the flight coefficients.
            bytes += 4 * F;
        }
        if p.coupled() {
            bytes += 2 * V + 2 * V;
        }
        if track_speed {
            bytes += F;
        }
        if listed {
            bytes += V;
        }
        if p.rotates() {
            // spin in and out, torque and 1 / inertia in.
            bytes += 2 * V + V + F;
        }
        bytes
    }

    /// The owed closing kick (`owed` s) and the opening half kick of the
    /// angular velocities with the contact torque, then (with drag) the
    /// exact decay towards the fluid's spin over `dt` (s):
    /// omega_f + (omega - omega_f) e^(-dt / tau_r), the Stokes torque
    /// 8 pi mu r^3 (omega_f - omega) integrated exactly. Returns the
    /// rotational energy the drag took, J.
    fn turn(&self, p: &mut Particles, dt: f64, owed: f64, drag: bool, parallel: bool) -> f64 {
        let half = 0.5 * dt;
        let owned = p.owned();
        let Particles { angular_velocity, torque, inv_inertia, fluid_spin, .. } = p;
        // Cut to one length, so that indexing them by a slot needs no bounds
        // checks (decoupled runs have no fluid spin: it is zero).
        let n = angular_velocity.len();
        let angular_velocity = &mut angular_velocity[..owned.end];
        let (torque, inv_inertia) = (&torque[..n], &inv_inertia[..n]);
        let decay = &self.spin_decay[..if drag { n } else { 0 }];
        let fluid_spin = &fluid_spin[..if fluid_spin.len() == n { n } else { 0 }];
        let spin = Spin { torque, inv_inertia, decay, fluid_spin, owed, half, avx2: self.avx2 };
        let first = owned.start;
        let angular_velocity = &mut angular_velocity[first..];
        if parallel {
            angular_velocity
                .par_chunks_mut(CHUNK)
                .enumerate()
                .map(|(c, w)| spin.range(first + c * CHUNK, w, drag))
                .sum()
        } else {
            spin.range(first, angular_velocity, drag)
        }
    }

    /// Second half of the step, deferred: the half kick with the new
    /// contact force (and torque) over `dt / 2` is owed until the next
    /// step's opening kick or [`Integrator::settle_kick`].
    pub fn defer_kick(&mut self, dt: f64) {
        self.owed_kick = 0.5 * dt;
    }

    /// The closing half kick owed, s (0 when the velocities are
    /// synchronised).
    pub fn owed_kick(&self) -> f64 {
        self.owed_kick
    }

    /// Owes the velocities a closing kick of `half` s again (what
    /// [`Integrator::owed_kick`] returned before a settle that is taken back).
    pub fn owe_kick(&mut self, half: f64) {
        self.owed_kick = half;
    }

    /// Gives the velocities the kick they are owed, if any: they are then
    /// synchronised with the positions.
    pub fn settle_kick(&mut self, p: &mut Particles, parallel: bool) {
        let half = std::mem::take(&mut self.owed_kick);
        if half == 0.0 {
            return;
        }
        let owned = p.owned();
        if p.rotates() {
            let Particles { angular_velocity, torque, inv_inertia, .. } = &mut *p;
            let spin = angular_velocity[owned.clone()]
                .iter_mut()
                .zip(torque[owned.clone()].iter().zip(inv_inertia[owned.clone()].iter()));
            spin.for_each(|(w, (q, i))| *w += q * (i * half));
        }
        let Particles { velocity, force, inv_mass, .. } = p;
        let (velocity, force, inv_mass) = (&mut velocity[owned.clone()], &force[owned.clone()], &inv_mass[owned]);
        if parallel {
            velocity
                .par_iter_mut()
                .zip(force.par_iter().zip(inv_mass.par_iter()))
                .for_each(|(v, (f, w))| *v += f * (w * half));
        } else {
            for (v, (f, w)) in velocity.iter_mut().zip(force.iter().zip(inv_mass.iter())) {
                *v += f * (w * half);
            }
        }
    }
}

/// What [`Integrator::turn`] reads, each slice cut to the particle count
/// (`decay` to zero without drag, `fluid_spin` to zero when decoupled).
struct Spin<'a> {
    torque: &'a [Vec3],
    inv_inertia: &'a [f64],
    /// e^(-dt / tau_r) per particle.
    decay: &'a [f64],
    /// The fluid's spin at each particle, rad/s.
    fluid_spin: &'a [Vec3],
    /// The owed closing kick and the opening half kick, s.
    owed: f64,
    half: f64,
    /// The AVX2 kernel runs whole blocks of four where this is given.
    avx2: Option<Avx2>,
}

impl Spin<'_> {
    /// Kicks (and with `drag` decays) the angular velocities `w` of the
    /// slots `first..first + w.len()`: whole blocks of four in the AVX2
    /// kernel where the CPU has it (the same numbers to the bit), the rest
    /// one by one. Returns the rotational energy the drag took, J, summed
    /// as the drift sums its work (slot k into partial sum k % LANES).
    fn range(&self, first: usize, w: &mut [Vec3], drag: bool) -> f64 {
        let mut start = 0;
        let mut dissipated = [0.0; LANES];
        #[cfg(target_arch = "x86_64")]
        if self.avx2.is_some() {
            // SAFETY: an `Avx2` exists only where detection found AVX2.
            start = unsafe {
                if drag {
                    avx2::spin::<true>(self, first, w, &mut dissipated)
                } else {
                    avx2::spin::<false>(self, first, w, &mut dissipated)
                }
            };
        }
        for (k, w) in w.iter_mut().enumerate().skip(start) {
            dissipated[k % LANES] += self.update(first + k, w, drag);
        }
        (dissipated[0] + dissipated[1]) + (dissipated[2] + dissipated[3])
    }

    /// Kicks slot `k`'s angular velocity `w` (rad/s) and, with `drag`,
    /// decays it towards the fluid's spin; returns the rotational energy
    /// the decay took, 1/2 I (|w_kicked|^2 - |w|^2), J.
    #[inline(always)]
    fn update(&self, k: usize, w: &mut Vec3, drag: bool) -> f64 {
        *w += self.torque[k] * (self.inv_inertia[k] * self.owed);
        *w += self.torque[k] * (self.inv_inertia[k] * self.half);
        if drag && self.inv_inertia[k] > 0.0 {
            let spin = self.fluid_spin.get(k).copied().unwrap_or_else(Vec3::zeros);
            let kicked = *w;
            *w = spin + (kicked - spin) * self.decay[k];
            return 0.5 * (kicked.norm_squared() - w.norm_squared()) / self.inv_inertia[k];
        }
        0.0
    }
}

/// Particles per parallel task (a multiple of [`LANES`]).
const CHUNK: usize = 2048;

/// The drift's dissipation is summed in this many partial sums, particle k
/// into sum k % LANES, whichever kernel runs: four particles at a time in
/// the AVX2 kernel, one in the scalar loop, to the same bits.
pub(crate) const LANES: usize = 4;

/// The running sums and maxima of a drift (squares for the maxima).
#[derive(Debug, Clone, Copy)]
pub(crate) struct DriftSums {
    pub(crate) dissipated: [f64; LANES],
    pub(crate) max_speed2: f64,
    pub(crate) max_dx2: f64,
    pub(crate) max_moved2: f64,
    pub(crate) finite: bool,
}

impl Default for DriftSums {
    fn default() -> Self {
        DriftSums { dissipated: [0.0; LANES], max_speed2: 0.0, max_dx2: 0.0, max_moved2: 0.0, finite: true }
    }
}

/// Shared inputs of one drift.
struct Drift<'a> {
    dt: f64,
    /// Time (s) of the closing kick owed from the step before: given as
    /// its own add before the opening one, so the numbers are those of two
    /// passes to the bit.
    owed: f64,
    /// Per particle, the flight coefficients (see [`FlightCoefficients`]).
    decay: &'a [f64],
    reach: &'a [f64],
    settle: &'a [f64],
    /// The AVX2 kernel runs the plain drag drift where this is given.
    avx2: Option<Avx2>,
    gravity: &'a [Vec3],
    force: &'a [Vec3],
    inv_mass: &'a [f64],
    mass: &'a [f64],
    material: &'a [u16],
    /// Centres at the last neighbour-list build (empty: not measured), m.
    reference: &'a [Vec3],
    /// Coupled runs: fluid velocity at each particle, m/s.
    fluid_velocity: &'a [Vec3],
    /// Coupled runs: pressure-gradient acceleration, m/s^2.
    fluid_acceleration: &'a [Vec3],
}

impl Drift<'_> {
    /// Kick and drift of the slots `first..first + x.len()`. Reports the
    /// largest squared speed and displacements, and `non_finite` =
    /// Some(first) if any state in the range stopped being finite (the caller
    /// locates the particle). With `FLUID` the drag acts relative to the
    /// particle's fluid velocity u, the pressure-gradient acceleration adds
    /// to gravity, and the drag impulse (m / tau)(u dt - dx) is added to
    /// `impulse`. With `SPEED` each particle's speed is stored.
    #[allow(clippy::too_many_arguments)]
    fn range<const DRAG: bool, const FLUID: bool, const SPEED: bool>(
        &self,
        first: usize,
        x: &mut [Vec3],
        low: &mut [Vec3],
        v: &mut [Vec3],
        speed: &mut [f64],
        impulse: &mut [Vec3],
    ) -> DriftReport {
        let n = x.len();
        let span = first..first + n;
        // Equal-length slices let the compiler drop the bounds checks.
        let (v, speed) = (&mut v[..n], &mut speed[..n]);
        let compensated = !low.is_empty();
        let low = if compensated { &mut low[..n] } else { low };
        let (force, inv_mass, mass, material) = (
            &self.force[span.clone()],
            &self.inv_mass[span.clone()],
            &self.mass[span.clone()],
            &self.material[span.clone()],
        );
        let (decay, reach, settle) = if DRAG {
            (&self.decay[span.clone()], &self.reach[span.clone()], &self.settle[span.clone()])
        } else {
            (&[][..], &[][..], &[][..])
        };
        let (fluid_velocity, fluid_acceleration, impulse) = if FLUID {
            (&self.fluid_velocity[span.clone()], &self.fluid_acceleration[span.clone()], &mut impulse[..n])
        } else {
            (&[][..], &[][..], &mut impulse[..0])
        };
        let reference = if self.reference.is_empty() { &[][..] } else { &self.reference[span] };
        let half = 0.5 * self.dt;
        let mut sums = DriftSums::default();
        let mut start = 0;
        if DRAG && !FLUID && self.avx2.is_some() {
            #[cfg(target_arch = "x86_64")]
            {
                // SAFETY: an `Avx2` exists only where detection found AVX2.
                start = unsafe { avx2::drift::<SPEED>(self, first, x, low, v, speed, &mut sums) };
            }
        }
        let DriftSums { mut dissipated, mut max_speed2, mut max_dx2, mut max_moved2, mut finite } = sums;
        for k in start..n {
            let mut g = self.gravity[material[k] as usize];
            let synchronised = v[k] + force[k] * (inv_mass[k] * self.owed);
            let v0 = synchronised + force[k] * (inv_mass[k] * half);
            let (dx, v1) = if FLUID {
                let c = FlightCoefficients { decay: decay[k], reach: reach[k], settle: settle[k] };
                let u = fluid_velocity[k];
                if inv_mass[k] == 0.0 {
                    // A fixed particle stays put and only resists the flow.
                    impulse[k] += u * (self.dt * mass[k] * (1.0 - c.decay) / c.reach);
                    speed[k] = 0.0;
                    continue;
                }
                g += fluid_acceleration[k];
                let w0 = v0 - u;
                let relative = w0 * c.reach + g * c.settle;
                impulse[k] -= relative * (mass[k] * (1.0 - c.decay) / c.reach);
                (u * self.dt + relative, u + w0 * c.decay + g * c.reach)
            } else if DRAG {
                (v0 * reach[k] + g * settle[k], v0 * decay[k] + g * reach[k])
            } else {
                (v0 * self.dt + g * (half * self.dt), v0 + g * self.dt)
            };
            let x1 = if compensated {
                // Compensated (Fast2Sum) update of the centre: x + low += dx.
                let increment = dx + low[k];
                let x1 = x[k] + increment;
                low[k] = increment - (x1 - x[k]);
                x1
            } else {
                x[k] + dx
            };
            let speed2 = v1.norm_squared();
            if DRAG {
                dissipated[k % LANES] += mass[k] * (0.5 * (v0.norm_squared() - speed2) + g.dot(&dx));
            }
            finite &= (x1.x + x1.y + x1.z).is_finite() & speed2.is_finite();
            // Plain comparisons, not f64::max: a NaN is caught by `finite`,
            // and the NaN-aware max costs a blend per particle.
            max_speed2 = if speed2 > max_speed2 { speed2 } else { max_speed2 };
            let dx2 = dx.norm_squared();
            max_dx2 = if dx2 > max_dx2 { dx2 } else { max_dx2 };
            if let Some(r) = reference.get(k) {
                let moved2 = (x1 - r).norm_squared();
                max_moved2 = if moved2 > max_moved2 { moved2 } else { max_moved2 };
            }
            x[k] = x1;
            v[k] = v1;
            if SPEED {
                speed[k] = speed2.sqrt();
            }
        }
        DriftReport {
            dissipated: (dissipated[0] + dissipated[1]) + (dissipated[2] + dissipated[3]),
            max_speed: max_speed2,
            max_displacement: max_dx2,
            max_moved: max_moved2,
            non_finite: (!finite).then_some(first),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::particles::relaxation_time;

    /// The AVX2 drift (where this CPU has it) and the scalar loop give the
    /// same state and report to the bit, with two materials mixed within
    /// blocks, a range that is not a whole number of blocks, and speeds
    /// kept; with centres compensated and plain (serial and in chunks).
    #[test]
    fn vector_and_scalar_drifts_agree_to_the_bit() {
        let mut p = Particles::default();
        for k in 0..203 {
            let s = k as f64;
            let position = Vec3::new(1e-3 + 1e-5 * (s * 0.37).sin(), 2e-3 + 1e-5 * s, 1e-3 * (1.0 + (s * 0.11).cos()));
            let velocity = Vec3::new((s * 1.3).sin(), (s * 0.7).cos(), -(s * 0.05)) * 1e-2;
            p.push(u16::from(k % 5 == 0), 5e-5 * (1.0 + 0.01 * s), 2500.0, position, velocity);
            p.force[k] = Vec3::new((s * 2.1).cos(), (s * 0.3).sin(), 1.0 + (s * 0.9).sin()) * 1e-8;
            p.relaxation_time[k] = relaxation_time(p.mass[k], p.radius[k], 1e-3);
        }
        let reference: Vec<Vec3> = p.position.iter().map(|x| x * (1.0 - 1e-9)).collect();
        let body = BodyForces { gravity: vec![Vec3::new(0.0, 0.0, -5.9), Vec3::new(0.1, 0.0, -9.81)], drag: true };
        let mut plain_centres = p.clone();
        plain_centres.use_plain_centres();
        for (track_speed, start, parallel) in
            [(false, &p, false), (true, &p, false), (true, &plain_centres, false), (true, &plain_centres, true)]
        {
            let (mut scalar, mut wide) = (start.clone(), start.clone());
            let mut plain = Integrator::default().with_vector_kernels(false);
            let mut vector = Integrator::default();
            for _ in 0..3 {
                let a = plain.kick_drift(&mut scalar, &body, 1e-6, &reference, track_speed, parallel);
                let b = vector.kick_drift(&mut wide, &body, 1e-6, &reference, track_speed, parallel);
                assert_eq!(a.dissipated.to_bits(), b.dissipated.to_bits());
                assert_eq!(
                    (a.max_speed, a.max_displacement, a.max_moved),
                    (b.max_speed, b.max_displacement, b.max_moved)
                );
                assert_eq!(a.non_finite, b.non_finite);
            }
            assert_eq!(scalar.position, wide.position);
            assert_eq!(scalar.position_low, wide.position_low);
            assert_eq!(scalar.position_low.len(), if start.plain_centres { 0 } else { start.len() });
            assert_eq!(scalar.velocity, wide.velocity);
            assert_eq!(scalar.speed, wide.speed);
        }
    }

    /// The AVX2 spin kick (where this CPU has it) and the scalar loop give
    /// the same angular velocities to the bit: with and without drag,
    /// decoupled and with a fluid spin, a fixed particle (1/I = 0) in a
    /// block, and a count that is not a whole number of blocks.
    #[test]
    fn vector_and_scalar_spin_kicks_agree_to_the_bit() {
        for (drag, coupled) in [(false, false), (true, false), (true, true)] {
            let mut p = Particles::default();
            for k in 0..103 {
                let s = k as f64;
                let position = Vec3::new(1e-3 * s, 0.0, 1e-3);
                p.push(0, 5e-5 * (1.0 + 0.01 * s), 2500.0, position, Vec3::zeros());
                p.relaxation_time[k] = relaxation_time(p.mass[k], p.radius[k], 1e-3);
            }
            p.inv_mass[6] = 0.0;
            let spins = (0..p.len()).map(|k| Vec3::new((k as f64 * 0.3).sin(), 2.0, -(k as f64)) * 10.0).collect();
            p.enable_rotation(spins);
            if coupled {
                p.enable_coupling();
            }
            for k in 0..p.len() {
                let s = k as f64;
                p.torque[k] = Vec3::new((s * 1.1).cos(), (s * 0.2).sin(), 0.5) * 1e-12;
                if coupled {
                    p.fluid_spin[k] = Vec3::new(0.0, s, -1.0);
                }
            }
            let body = BodyForces { gravity: vec![Vec3::new(0.0, 0.0, -9.81)], drag };
            let (mut scalar, mut wide) = (p.clone(), p.clone());
            let mut plain = Integrator::default().with_vector_kernels(false);
            let mut vector = Integrator::default();
            for _ in 0..3 {
                let a = plain.kick_drift(&mut scalar, &body, 1e-6, &[], false, false);
                let b = vector.kick_drift(&mut wide, &body, 1e-6, &[], false, false);
                assert_eq!(a.dissipated.to_bits(), b.dissipated.to_bits(), "drag {drag}, coupled {coupled}");
                // As a run does: the closing half kick is owed to the next step's.
                plain.defer_kick(1e-6);
                vector.defer_kick(1e-6);
            }
            assert_eq!(scalar.angular_velocity, wide.angular_velocity, "drag {drag}, coupled {coupled}");
            assert_eq!(scalar.angular_velocity[6], p.angular_velocity[6], "the fixed particle kept its spin");
        }
    }

    /// The series branch (s < 0.1) must join the direct formula, and for tiny
    /// s match its leading terms: lag = tau s^2 (1/2 - s/6) to 1e-12.
    #[test]
    fn flight_coefficients_are_accurate_on_both_branches() {
        let tau = 1.4e-3;
        for s in [0.02, 0.05, 0.099, 0.1, 0.5, 3.0] {
            let c = FlightCoefficients::new(s * tau, tau);
            let direct: f64 = tau * (s - 1.0 + (-s).exp());
            assert!((c.settle / tau / direct - 1.0).abs() < 1e-10, "s = {s}");
            assert!((c.decay + c.reach / tau - 1.0).abs() < 1e-15);
        }
        for s in [1e-9, 1e-6, 1e-4] {
            let c = FlightCoefficients::new(s * tau, tau);
            let leading = tau * s * s * (0.5 - s / 6.0);
            assert!((c.settle / tau / leading - 1.0).abs() < 1e-12 + s * s, "s = {s}");
        }
    }
}
