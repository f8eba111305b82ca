//! The simulation and its time step, which reads as the algorithm:
//! integrate (first half), neighbour search, contact forces, fluid coupling
//! (none in the decoupled model: the fluid is at rest and its drag is part
//! of the exact drift), integrate (second half), step control, checks.

use crate::case::{AdhesionLaw, Case, CaseError, FluidFaceSpec, RollingLaw, TangentialLaw, TimeStepSpec};
use crate::contact::{ContactModel, ContactStats, Horizon, adhesion, closing_time, normal};
use crate::feed::Feed;
use crate::fluid::grid::{FluidFace, Grid};
use crate::fluid::{Fluid, FluidSettings, interval_velocity};
use crate::geometry::Vec3;
use crate::integrate::{BodyForces, DriftReport, Integrator};
use crate::layer::{self, LayerSettings, LayerSpec, LayerState};
use crate::neighbors::NeighborList;
use crate::particles::{Particles, relaxation_time};
use crate::setup;
use crate::step_control::{StepControl, StepPolicy};
use crate::walls::Domain;
use std::fmt;
use std::time::{Duration, Instant};

/// A run that went wrong: which particle, when, and the likely cause.
#[derive(Debug, Clone, PartialEq)]
pub struct Blowup {
    /// Id of the particle (None: the fluid solver failed).
    pub particle: Option<u32>,
    /// Simulated time, s.
    pub time: f64,
    /// What happened and what to do.
    pub cause: String,
}

impl fmt::Display for Blowup {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.particle {
            Some(id) => write!(f, "simulation failed at t = {:.9e} s on particle {id}: {}", self.time, self.cause),
            None => write!(f, "simulation failed at t = {:.9e} s in the fluid: {}", self.time, self.cause),
        }
    }
}

impl std::error::Error for Blowup {}

/// Overlap, relative to the smaller diameter, above which a run stops.
pub const RUNAWAY_OVERLAP: f64 = 0.1;

/// Wall-clock time spent in each stage. Timed on one step in
/// `SAMPLE_EVERY` (a clock read costs as much as a small step) and scaled.
#[derive(Debug, Clone, Default)]
pub struct Counters {
    /// Neighbour-list checks and rebuilds.
    pub neighbor_search: Duration,
    /// Contact force loop.
    pub contact_forces: Duration,
    /// Kicks and drift.
    pub integration: Duration,
    /// Fluid steps: porosity, drag exchange, momentum and pressure solves
    /// (timed on every fluid step; the fluid's own counters split it).
    pub fluid_coupling: Duration,
    /// Writing outputs (timed on every output).
    pub output: Duration,
    /// Touching contact entries summed over every step (a pair counts
    /// twice, as in [`ContactStats::touching`]): the load the contact stage
    /// carried.
    pub contact_entries: u64,
    sampled_steps: u64,
}

/// One step in this many is timed.
const SAMPLE_EVERY: u64 = 16;

impl Counters {
    /// Estimated total time of a stage over `steps` steps.
    pub fn scaled(&self, stage: Duration, steps: u64) -> Duration {
        if self.sampled_steps == 0 { Duration::ZERO } else { stage.mul_f64(steps as f64 / self.sampled_steps as f64) }
    }
}

/// Derived figures of a case: what `sedem check` prints.
#[derive(Debug, Clone)]
pub struct Figures {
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

/// A running simulation.
pub struct Simulation {
    /// Case name.
    pub name: String,
    /// The particles.
    pub particles: Particles,
    /// The box.
    pub domain: Domain,
    /// Contact laws.
    pub contact: ContactModel,
    /// Gravity, buoyancy and drag.
    pub body: BodyForces,
    /// Neighbour list.
    pub neighbors: NeighborList,
    /// The coupled fluid (None: decoupled, fluid at rest).
    pub fluid: Option<Fluid>,
    /// The filtration layer's grid and criteria (cases with fields or a
    /// filter).
    pub layer: Option<LayerSpec>,
    integrator: Integrator,
    step_control: StepControl,
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// Energy dissipated by drag so far, J.
    pub dissipated: f64,
    /// Energy dissipated by the contact laws so far, J.
    pub contact_dissipated: f64,
    /// Particles that left through open faces.
    pub lost: usize,
    /// Number of particles at the start (ids run 0..initial_count).
    pub initial_count: usize,
    /// Ids given so far: fed particles are named from initial_count on.
    pub next_id: u32,
    /// The continuous particle feed (None: the case has none).
    pub feed: Option<Feed>,
    /// Stage timings.
    pub counters: Counters,
    /// Derived figures.
    pub figures: Figures,
    /// The last force loop's statistics.
    pub last_stats: ContactStats,
    last_max_speed: f64,
    smallest_step: f64,
    parallel: bool,
    rest: RestDetector,
}

/// Detects that the whole system has come to rest at its equilibrium, after
/// which nothing can change (the decoupled model has no driving), so the
/// remaining time is skipped. At rest means: for `2 tau_max` on end, every
/// particle's Stokes stopping distance v tau_min stays below
/// `rest_tolerance` times the mean contact overlap (the smallest would be
/// set by grazing contacts that no tolerance resolves). The amplitude of a
/// contact oscillation is v / omega, smaller still by tau omega (~3600 for
/// the paper's column, whose overlaps then sit within ~1e-8 of equilibrium).
#[derive(Debug, Clone)]
struct RestDetector {
    /// rest_tolerance / tau_min, 1/s (0: never at rest, e.g. without drag).
    speed_per_overlap: f64,
    /// How long the system must stay slow, s.
    window: f64,
    slow_since: Option<f64>,
    since: Option<f64>,
}

impl RestDetector {
    /// `max_speed` is the largest displacement in the last step over the step, m/s.
    fn observe(&mut self, time: f64, max_speed: f64, stats: &ContactStats) {
        let mean_overlap = stats.overlap_sum / stats.touching.max(1) as f64;
        let limit = if stats.touching > 0 { self.speed_per_overlap * mean_overlap } else { 0.0 };
        if max_speed < limit {
            let start = *self.slow_since.get_or_insert(time);
            if time - start >= self.window {
                self.since = Some(time);
            }
        } else {
            self.slow_since = None;
        }
    }
}

/// Options that the command line may set over the case.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunOptions {
    /// Override the case's time step, s.
    pub time_step: Option<f64>,
    /// Use the rayon pool (the caller installs it).
    pub parallel: bool,
    /// Run a coupled case decoupled (fluid at rest), as `--no-coupling`.
    pub no_coupling: bool,
}

impl Simulation {
    /// Builds a simulation from a validated case.
    pub fn new(case: &Case, options: RunOptions) -> Result<Simulation, CaseError> {
        let domain = Domain::new(&case.file.domain);
        let start = setup::build_particles(case, &domain)?;
        let mut particles = start.particles;
        let fluid = &case.file.fluid;
        let gravity_vec = Vec3::from(case.file.gravity);
        let buoyant = |m: &crate::case::MaterialSpec| gravity_vec * (1.0 - fluid.density.unwrap_or(0.0) / m.density);
        let gravity = case.file.material.iter().map(|m| if m.fixed { Vec3::zeros() } else { buoyant(m) }).collect();
        // Fixed particles: no kick moves them (and no body force, above).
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
        let body = BodyForces { gravity, drag };
        let fed_max = case.file.feed.as_ref().map_or(0.0, |f| f.size.largest());
        let d_max = particles.radius.iter().fold(fed_max, |m, &r| m.max(2.0 * r));
        let contact = ContactModel::new(case, 0.5 * d_max);
        if contact.rotates() || start.spins.is_some() {
            let n = particles.len();
            particles.enable_rotation(start.spins.unwrap_or_else(|| vec![Vec3::zeros(); n]));
        }
        if contact.laws.any() {
            particles.enable_wall_history(domain.walls.len());
        }
        let skin = case.file.run.neighbor_skin * d_max;
        // A made JKR contact holds out to its separation distance; a list
        // rebuilt while it is stretched that far must still hold the pair.
        if contact.reach() >= skin {
            return Err(CaseError::new(
                "run.neighbor_skin",
                format!(
                    "the skin {skin:.3e} m is not beyond the JKR separation distance {:.3e} m of the most adhesive \
                     pair: a stretched contact would be lost when the neighbour list is rebuilt",
                    contact.reach()
                ),
                format!("raise run.neighbor_skin above {:.3e}", contact.reach() / d_max),
            ));
        }
        for axis in 0..3 {
            let length = domain.lengths()[axis];
            if domain.periodic[axis] && length < 2.0 * (d_max + skin) {
                return Err(CaseError::new(
                    format!("domain.max[{axis}]"),
                    format!(
                        "the periodic length {length} m is under twice the largest diameter plus skin ({} m)",
                        2.0 * (d_max + skin)
                    ),
                    "make the periodic box at least a few particle diameters wide",
                ));
            }
        }
        let figures_base = derive_figures(case, &particles, &body, &contact, &domain);
        let (policy, step, step_reason) =
            match options.time_step.map(TimeStepSpec::Fixed).unwrap_or(case.file.run.time_step) {
                TimeStepSpec::Fixed(dt) => {
                    if !(dt > 0.0 && dt.is_finite()) {
                        return Err(CaseError::new(
                            "run.time_step",
                            format!("time step {dt} s is not positive"),
                            "give a positive step",
                        ));
                    }
                    if dt > figures_base.stable_step {
                        let (time, kind) = if figures_base.adhesive_collision_time < figures_base.collision_time {
                            (figures_base.adhesive_collision_time, "adhesive")
                        } else {
                            (figures_base.collision_time, "Hertz")
                        };
                        return Err(CaseError::new(
                            "run.time_step",
                            format!(
                                "the fixed step {dt:.3e} s exceeds the stability bound {:.3e} s (a quarter of the \
                             {time:.3e} s {kind} collision time at the expected impact speed {:.3e} m/s, over \
                             {:.3} for the contacts' tangential and rolling modes)",
                                figures_base.stable_step, figures_base.impact_speed.0, figures_base.mode_factor
                            ),
                            format!("use time_step = \"auto\" or a step below {:.3e} s", figures_base.stable_step),
                        ));
                    }
                    (StepPolicy::Fixed(dt), dt, "fixed by the case".to_string())
                }
                TimeStepSpec::Named(_) => {
                    let steps = case.file.run.steps_per_collision;
                    let max_step = case.file.run.output_interval;
                    let dt = (figures_base.collision_time / steps).min(max_step);
                    let reason = format!(
                        "auto: collision time {:.3e} s / {steps} steps while contacts are active or imminent; \
                     free flight (exact) up to {max_step:.3e} s when no gap can close",
                        figures_base.collision_time
                    );
                    (StepPolicy::Auto { steps_per_collision: steps, max_step }, dt, reason)
                }
            };
        let stiffest = stiffest_measure(&particles, &contact);
        let step_control = StepControl::new(policy, stiffest, gravity_vec.norm(), skin);
        let figures = Figures { step, step_reason, ..figures_base };
        let neighbors = NeighborList::new(&domain, d_max, skin);
        let fluid = if fluid.coupling && !options.no_coupling {
            Some(coupled_fluid(case, &domain, &mut particles, &body, &figures_base, d_max)?)
        } else {
            None
        };
        let layer = if case.file.output.fields || case.file.filter.is_some() {
            let d_min = particles.radius.iter().fold(f64::INFINITY, |m, &r| m.min(2.0 * r));
            let grid = match &fluid {
                Some(f) => f.grid.clone(),
                None => case_grid(case, &domain, d_max)?,
            };
            let settings = LayerSettings {
                resolution: case.file.output.profile_resolution.unwrap_or(0.1 * d_min),
                window: d_max,
                cake_solid_fraction: case.file.filter.as_ref().map_or(0.3, |f| f.cake_solid_fraction),
            };
            Some(LayerSpec { grid, settings })
        } else {
            None
        };
        // The coupled fluid keeps moving after the particles settle.
        let rests = drag && fluid.is_none();
        let rest = RestDetector {
            speed_per_overlap: if rests { case.file.run.rest_tolerance / figures_base.relaxation_range.0 } else { 0.0 },
            window: 2.0 * figures_base.relaxation_range.1,
            slow_since: None,
            since: None,
        };
        let initial_count = particles.len();
        let feed = match &case.file.feed {
            Some(spec) => Some(Feed::new(spec, case, &domain, fluid.as_ref().map(|f| f.settings.time_step))?),
            None => None,
        };
        let mut sim = Simulation {
            name: case.name.clone(),
            particles,
            domain,
            contact,
            body,
            neighbors,
            fluid,
            layer,
            integrator: Integrator::default(),
            step_control,
            time: 0.0,
            steps: 0,
            dissipated: 0.0,
            contact_dissipated: 0.0,
            lost: 0,
            initial_count,
            next_id: initial_count as u32,
            feed,
            counters: Counters::default(),
            figures,
            last_stats: ContactStats::none(),
            last_max_speed: 0.0,
            smallest_step: f64::INFINITY,
            parallel: options.parallel,
            rest,
        };
        sim.rebuild_neighbors();
        sim.last_stats = sim.compute_forces(0.0);
        sim.last_max_speed = sim.particles.velocity.iter().fold(0.0f64, |m, v| m.max(v.norm()));
        Ok(sim)
    }

    /// One time step of at most `limit` s; returns the step taken. The
    /// velocities are synchronised with the positions when it returns.
    pub fn step(&mut self, limit: f64) -> Result<f64, Blowup> {
        let taken = self.step_owing_kick(limit);
        self.integrator.settle_kick(&mut self.particles, self.parallel);
        taken
    }

    /// One time step that leaves its closing half kick owed to the next
    /// step's opening one (see [`Integrator::defer_kick`]): the velocities
    /// lag the positions by that kick until it is settled.
    fn step_owing_kick(&mut self, limit: f64) -> Result<f64, Blowup> {
        let wanted = self.step_control.next_step(&self.last_stats, self.last_max_speed);
        let dt = wanted.min(limit);
        let timed = self.steps.is_multiple_of(SAMPLE_EVERY);
        let clock = Clock::start(timed);

        let track_speed = matches!(self.step_control.policy, StepPolicy::Auto { .. });
        let reference = self.neighbors.reference();
        let drift =
            self.integrator.kick_drift(&mut self.particles, &self.body, dt, reference, track_speed, self.parallel);
        self.time += dt;
        let t_integrate = clock.lap();

        let mut displacement = drift.max_moved;
        if displacement > 0.5 * self.neighbors.skin() {
            self.rebuild_neighbors();
            displacement = 0.0;
        }
        let t_neighbors = clock.lap();

        let mut stats = self.compute_forces(dt);
        // Pairs and walls not in the list are at least this far apart.
        let unlisted_gap = self.neighbors.skin() - 2.0 * displacement;
        let unlisted = closing_time(unlisted_gap, 2.0 * drift.max_speed, self.step_control.gravity);
        stats.min_closing_time = stats.min_closing_time.min(unlisted);
        let t_contacts = clock.lap();

        self.integrator.defer_kick(dt);

        self.steps += 1;
        self.counters.contact_entries += stats.touching as u64;
        self.dissipated += drift.dissipated;
        self.contact_dissipated += stats.dissipated;
        self.smallest_step = self.smallest_step.min(dt);
        if timed {
            self.counters.integration += t_integrate;
            self.counters.neighbor_search += t_neighbors;
            self.counters.contact_forces += t_contacts;
            self.counters.sampled_steps += 1;
        }
        self.check(&drift, &stats, dt)?;
        if self.feed.as_ref().is_none_or(|f| !f.active()) {
            self.rest.observe(self.time, drift.max_displacement / dt, &stats);
        }
        self.last_stats = stats;
        self.last_max_speed = drift.max_speed;
        Ok(dt)
    }

    /// Steps until simulated time reaches `target` (s). With a fixed step the
    /// last step is not shortened (time stops at the first step at or past
    /// it), except in coupled runs, whose particles land on every fluid step.
    pub fn advance_to(&mut self, target: f64) -> Result<(), Blowup> {
        loop {
            let mut until = self.fluid.as_ref().map_or(target, |f| f.next_exchange.min(target));
            if let Some(feed) = &self.feed
                && feed.active()
            {
                until = until.min(feed.next_time);
            }
            self.advance_particles_to(until)?;
            self.feed_particles();
            if let Some(fluid) = &mut self.fluid
                && self.time >= fluid.next_exchange * (1.0 - 1e-12)
            {
                self.time = fluid.next_exchange;
                let clock = Instant::now();
                let par = if self.parallel { faer::Par::rayon(0) } else { faer::Par::Seq };
                update_held(&mut self.particles, &self.neighbors, &self.domain, &self.body.gravity, fluid);
                fluid.exchange(&mut self.particles, par).map_err(|failure| Blowup {
                    particle: None,
                    time: self.time,
                    cause: format!(
                        "{failure}. Likely causes: too low a fluid.max_iterations, a fluid step far too large \
                         for the grid (lower fluid.time_step), or a porosity near zero in some cell (cells too small \
                         for the packing: raise fluid.cell_size)"
                    ),
                })?;
                self.integrator.invalidate();
                self.counters.fluid_coupling += clock.elapsed();
            }
            if self.time >= target * (1.0 - 1e-12) || self.rest.since.is_some() {
                return Ok(());
            }
        }
    }

    /// Inserts the particles the feed owes by now, if an insertion is due
    /// (before the fluid step at the same time, which then hands them their
    /// fluid velocity).
    fn feed_particles(&mut self) {
        let Some(feed) = &mut self.feed else { return };
        if !feed.active() || self.time < feed.next_time * (1.0 - 1e-12) {
            return;
        }
        let inflow_volume = self.fluid.as_ref().map(|f| f.inflow_volume);
        let fed = feed.place(self.time, inflow_volume, &self.particles, &self.domain);
        if fed.is_empty() {
            return;
        }
        let (material, density, velocity) = (feed.material, feed.density(), feed.entry_velocity);
        for f in fed {
            self.particles.append(self.next_id, material, f.radius, density, f.centre, velocity, f.relaxation_time);
            self.next_id += 1;
        }
        self.rebuild_neighbors();
    }

    fn advance_particles_to(&mut self, target: f64) -> Result<(), Blowup> {
        let stepped = self.step_particles_to(target);
        self.integrator.settle_kick(&mut self.particles, self.parallel);
        stepped
    }

    /// The steps of [`Self::advance_particles_to`], each but the last owing
    /// its closing kick to the next.
    fn step_particles_to(&mut self, target: f64) -> Result<(), Blowup> {
        let fixed = matches!(self.step_control.policy, StepPolicy::Fixed(_)) && self.fluid.is_none();
        while self.time < target * (1.0 - 1e-12) {
            if self.rest.since.is_some() {
                self.time = self.time.max(target);
                break;
            }
            if fixed {
                self.step_owing_kick(f64::INFINITY)?;
            } else {
                self.step_owing_kick(target - self.time)?;
                if (target - self.time).abs() <= 1e-12 * target {
                    self.time = target;
                }
            }
        }
        Ok(())
    }

    /// The filtration layer now (None when the case measures none).
    pub fn measure_layer(&self) -> Option<LayerState> {
        let spec = self.layer.as_ref()?;
        Some(layer::measure(&self.particles, &self.domain, &spec.grid, self.fluid.as_ref(), &spec.settings, self.time))
    }

    /// The step in force, s.
    pub fn current_step(&self) -> f64 {
        self.step_control.current()
    }

    /// Time from which the system was at rest and stepping stopped, s.
    pub fn at_rest_since(&self) -> Option<f64> {
        self.rest.since
    }

    /// Smallest step taken so far, s.
    pub fn smallest_step(&self) -> f64 {
        self.smallest_step
    }

    /// Whether the particle arrays are processed on the rayon pool.
    pub fn parallel(&self) -> bool {
        self.parallel
    }

    /// Contact forces (and torques) after a step of `dt` (s); springs with
    /// history advance by the drift of that step, so `dt = 0` evaluates the
    /// present state without changing it.
    pub fn compute_forces(&mut self, dt: f64) -> ContactStats {
        let auto = matches!(self.step_control.policy, StepPolicy::Auto { .. });
        // Closing times beyond four steps cannot limit the next step, which
        // at most doubles and keeps half the closing time as margin.
        let horizon = auto.then_some(Horizon { gravity: self.step_control.gravity, time: 4.0 * self.current_step() });
        self.contact.compute(
            &mut self.particles,
            &self.neighbors,
            &self.domain,
            self.time,
            0.5 * dt,
            &self.body.gravity,
            horizon,
            self.parallel,
        )
    }

    /// Rebuilds the neighbour list now: wraps the centres, drops particles
    /// that left, sorts the slots by cell and carries the contact history
    /// over (the step does this whenever a particle has moved half a skin).
    ///
    /// The carry reads the old list, whose slots name particles through the
    /// ids they had when it was built: it runs before the particles that
    /// left are removed (which shifts the later slots). Particles appended
    /// since (the feed) sit beyond the old list's slots and have no contacts
    /// in it.
    pub fn rebuild_neighbors(&mut self) {
        let carried = self.contact.carry_history(&self.neighbors, &self.particles.id);
        for x in &mut self.particles.position {
            self.domain.wrap(x);
        }
        if !self.domain.open_faces.is_empty() {
            let keep: Vec<bool> = self.particles.position.iter().map(|x| !self.domain.has_left(x)).collect();
            let leaving = keep.iter().filter(|&&k| !k).count();
            if leaving > 0 {
                self.particles.retain(&keep);
                self.lost += leaving;
            }
        }
        self.neighbors.build(&mut self.particles, &self.domain, self.parallel);
        if let Some(carried) = carried {
            self.contact.restore_history(carried, &self.neighbors, &self.particles.id, self.next_id as usize);
        }
        self.integrator.invalidate();
    }

    fn check(&self, drift: &DriftReport, stats: &ContactStats, dt: f64) -> Result<(), Blowup> {
        if let Some(slot) = drift.non_finite {
            return Err(Blowup {
                particle: Some(self.particles.id[slot]),
                time: self.time,
                cause: format!(
                    "its position or velocity is no longer finite (step {dt:.3e} s); the step is too large \
                     for the contact stiffness: use time_step = \"auto\" or a smaller fixed step"
                ),
            });
        }
        let (overlap, slot) = stats.max_overlap;
        if overlap > RUNAWAY_OVERLAP {
            return Err(Blowup {
                particle: Some(self.particles.id[slot]),
                time: self.time,
                cause: format!(
                    "runaway overlap of {:.1} % of its diameter (step {dt:.3e} s); likely causes: a step too \
                     large for the impact speed (use time_step = \"auto\" or a smaller step), or a modulus \
                     too low for the load (raise material.modulus)",
                    100.0 * overlap
                ),
            });
        }
        Ok(())
    }
}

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
fn update_held(p: &mut Particles, neighbors: &NeighborList, domain: &Domain, gravity: &[Vec3], fluid: &Fluid) {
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

/// Builds the coupled fluid of a case: the grid over the domain, the
/// fluid step and its limits, and the fluid at rest around the particles.
/// The grid of `fluid.cell_size` over the domain (round(length / cell)
/// cells per axis), with the fluid's boundary on each face; refused when a
/// cell is smaller than the largest particle (diameter `d_max`, m).
pub fn case_grid(case: &Case, domain: &Domain, d_max: f64) -> Result<Grid, CaseError> {
    let spec = &case.file.fluid;
    let wanted = spec.cell_size.unwrap_or(f64::NAN);
    let lengths = domain.lengths();
    let cells = [0, 1, 2].map(|a| ((lengths[a] / wanted).round() as usize).max(1));
    let spacing = Vec3::from_fn(|a, _| lengths[a] / cells[a] as f64);
    let h_min = spacing.min();
    if h_min < d_max {
        return Err(CaseError::new(
            "fluid.cell_size",
            format!(
                "grid cells of {h_min:.3e} m are smaller than the largest particle ({d_max:.3e} m); the \
                 volume-averaged model needs several particles per cell"
            ),
            format!("use fluid.cell_size of at least {d_max:.3e} m, ideally 3 to 5 diameters"),
        ));
    }
    let faces = [0, 1, 2].map(|axis| {
        [0, 1].map(|side| match case.file.fluid_face(axis, side) {
            FluidFaceSpec::Wall => FluidFace::Wall,
            FluidFaceSpec::Periodic => FluidFace::Periodic,
            FluidFaceSpec::Inflow => FluidFace::Inflow(case.nominal_inflow_velocity()),
            FluidFaceSpec::Outflow => FluidFace::Outflow,
        })
    });
    Ok(Grid { origin: domain.min, cells, spacing, faces })
}

fn coupled_fluid(
    case: &Case,
    domain: &Domain,
    particles: &mut Particles,
    body: &BodyForces,
    figures: &Figures,
    d_max: f64,
) -> Result<Fluid, CaseError> {
    let spec = &case.file.fluid;
    let grid = case_grid(case, domain, d_max)?;
    let h_min = grid.spacing.min();
    let mut limit = fluid_step_limit(figures, h_min);
    let inflow = case.nominal_inflow_velocity();
    if spec.inertia && inflow > 0.0 {
        let courant = 0.25 * h_min / inflow;
        if courant < limit.0 {
            limit = (courant, format!("the inflow at {inflow:.3e} m/s crosses a quarter cell (Courant limit)"));
        }
    }
    let mut warnings = Vec::new();
    if h_min < 2.0 * d_max {
        warnings.push(format!(
            "grid cells of {:.2} particle diameters are under 2: the porosity field is noisy and the drag \
             correction for the particle's own disturbance is large (fluid.cell_size >= {:.3e} m is better)",
            h_min / d_max,
            2.0 * d_max
        ));
    }
    let per_cell = particles.len() as f64 / grid.cell_count() as f64;
    if per_cell < 1.0 {
        warnings.push(format!(
            "{per_cell:.2} particles per cell on average: the porosity is a volume average over few particles"
        ));
    }
    let (time_step, step_reason) = match spec.time_step {
        TimeStepSpec::Fixed(dt) if dt > limit.0 => {
            return Err(CaseError::new(
                "fluid.time_step",
                format!("the fluid step {dt:.3e} s exceeds its limit {:.3e} s ({})", limit.0, limit.1),
                format!("use fluid.time_step = \"auto\" or a step below {:.3e} s", limit.0),
            ));
        }
        TimeStepSpec::Fixed(dt) => (dt, format!("fixed by the case (limit {:.3e} s: {})", limit.0, limit.1)),
        TimeStepSpec::Named(_) if limit.0 > case.file.run.output_interval => {
            (case.file.run.output_interval, format!("auto: the output interval (limit {:.3e} s: {})", limit.0, limit.1))
        }
        TimeStepSpec::Named(_) => (limit.0, format!("auto: {}", limit.1)),
    };
    let settings = FluidSettings {
        density: spec.density.unwrap_or(0.0),
        viscosity: spec.viscosity,
        drag: spec.drag,
        time_step,
        tolerance: spec.tolerance,
        max_iterations: spec.max_iterations,
        inertia: spec.inertia,
        warm_start: true,
        self_correction: spec.self_correction,
        medium_resistance: case.file.filter.as_ref().map_or(0.0, |f| f.resistance),
        inflow_pressure: spec.inflow_pressure,
    };
    let mut fluid = Fluid::new(grid, settings, particles, &body.gravity).map_err(|failure| {
        CaseError::new(
            "fluid.cell_size",
            format!("the grid's self-mobility could not be measured: {failure}"),
            "use cells closer to cubic",
        )
    })?;
    fluid.step_reason = step_reason;
    fluid.warnings = warnings;
    Ok(fluid)
}

/// Largest fluid step and why: a particle at the expected settling or
/// impact speed moves at most a tenth of a cell per fluid step, since it
/// sees the fluid velocity and pressure of the step's start throughout.
pub fn fluid_step_limit(figures: &Figures, cell: f64) -> (f64, String) {
    let speed = figures.impact_speed.0.max(f64::MIN_POSITIVE);
    (
        0.1 * cell / speed,
        format!("a particle at {speed:.3e} m/s ({}) crosses a tenth of a cell", figures.impact_speed.1),
    )
}

/// Slot of a smallest particle (None without particles).
fn smallest_particle(p: &Particles) -> Option<usize> {
    (0..p.len()).min_by(|&a, &b| p.radius[a].total_cmp(&p.radius[b]))
}

/// (K/m*)^2 of the stiffest pair the particles can form (a smallest
/// particle against a smallest particle or against a wall).
fn stiffest_measure(p: &Particles, contact: &ContactModel) -> f64 {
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
/// rolling modes can oscillate, at least 1 (see [`Figures::mode_factor`]).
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
    let collision = |reduced_radius: f64, reduced_mass: f64, speed: f64| match contact.laws.adhesion {
        AdhesionLaw::Dmt => {
            let stiffness = normal::stiffness(modulus, reduced_radius);
            let pull = adhesion::dmt_pull_off(work, reduced_radius);
            let peak = adhesion::dmt_peak_overlap(stiffness, pull, reduced_mass, speed);
            let equivalent_speed = (0.8 * stiffness * peak * peak * peak.sqrt() / reduced_mass).sqrt();
            normal::collision_time(stiffness, reduced_mass, equivalent_speed)
        }
        _ => {
            let jkr = adhesion::Jkr { modulus, reduced_radius, work };
            let spring = 1.5 * modulus * jkr.peak_radius(reduced_mass, speed);
            std::f64::consts::PI * (reduced_mass / spring).sqrt()
        }
    };
    collision(0.5 * r, 0.5 * m, pair_speed).min(collision(r, m, wall_speed))
}

fn derive_figures(case: &Case, p: &Particles, body: &BodyForces, contact: &ContactModel, domain: &Domain) -> Figures {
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
    Figures {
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

/// Laps of a stage clock that reads the time only on sampled steps.
struct Clock {
    last: Option<std::cell::Cell<Instant>>,
}

impl Clock {
    fn start(timed: bool) -> Clock {
        Clock { last: timed.then(|| std::cell::Cell::new(Instant::now())) }
    }
    fn lap(&self) -> Duration {
        match &self.last {
            Some(cell) => {
                let now = Instant::now();
                let d = now - cell.get();
                cell.set(now);
                d
            }
            None => Duration::ZERO,
        }
    }
}
