//! The simulation and its time step, which reads as the algorithm.
//!
//! One particle step ([`Simulation::step`]) runs these stages in order:
//! 1. kick-drift: the opening half kick with the contact force, then the
//!    exact flow of gravity, buoyancy and Stokes drag over the step
//!    (`integrate`);
//! 2. neighbour update: the list is rebuilt once a particle has moved half
//!    a skin (`neighbors`, with the contact history carried over);
//! 3. contact forces: the force loop of the case's contact laws
//!    (`contact`), and the closing time of pairs not in the list;
//! 4. kick: the closing half kick, owed to the next step's opening one;
//! 5. checks: non-finite states and runaway overlaps stop the run; the rest
//!    detector watches for equilibrium.
//!
//! [`Simulation::advance_to`] steps the particles to the next event, then
//! runs the events due: the feed's insertions, then the fluid exchange
//! (none in the decoupled model: the fluid is at rest and its drag is part
//! of the exact drift).

mod held;
mod rest;
mod timing;

pub use crate::setup::figures::CaseFigures;
pub use timing::Counters;

use crate::case::{Case, CaseError};
use crate::contact::history::Carried;
use crate::contact::{ContactModel, ContactStats, Horizon, closing_time};
use crate::feed::Feed;
use crate::fluid::Fluid;
use crate::geometry::Vec3;
use crate::integrate::{BodyForces, DriftReport, Integrator};
use crate::layer::{self, LayerSpec, LayerState};
use crate::neighbors::NeighborList;
use crate::particles::Particles;
use crate::persist::{Decoder, Encoder, Persist, StateError};
use crate::ranks::{Comm, Contacts, Decomposition};
use crate::setup::figures::{derive_figures, stiffest_measure};
use crate::setup::{self, checks};
use crate::step_control::{StepControl, StepPolicy};
use crate::walls::Domain;
use rest::RestDetector;
use std::fmt;
use std::time::{Duration, Instant};
use timing::{Stage, StageTimer};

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

/// Whether simulated time `time` (s) has reached `target` (s), to the
/// round-off of the sums that carried it there.
fn reached(time: f64, target: f64) -> bool {
    time >= target * (1.0 - 1e-12)
}

/// A running simulation.
pub struct Simulation {
    name: String,
    particles: Particles,
    domain: Domain,
    contact: ContactModel,
    body: BodyForces,
    neighbors: NeighborList,
    fluid: Option<Fluid>,
    layer: Option<LayerSpec>,
    integrator: Integrator,
    step_control: StepControl,
    time: f64,
    steps: u64,
    dissipated: f64,
    contact_dissipated: f64,
    lost: usize,
    initial_count: usize,
    next_id: u32,
    feed: Option<Feed>,
    counters: Counters,
    figures: CaseFigures,
    last_stats: ContactStats,
    last_max_speed: f64,
    smallest_step: f64,
    parallel: bool,
    rest: RestDetector,
    /// Runs on several ranks: this rank's part (None on one rank).
    ranks: Option<Box<Decomposition>>,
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
    /// Builds a simulation from a validated case: the particles and their
    /// body forces, the contact model, the start-up checks and figures, the
    /// step control, the coupled fluid, the layer and the feed; then the
    /// first neighbour list and forces.
    pub fn new(case: &Case, options: RunOptions) -> Result<Simulation, CaseError> {
        Simulation::new_on(case, options, Comm::serial())
    }

    /// As [`Simulation::new`], for the ranks of `comm`: on more than one,
    /// every rank builds the same start and keeps the particles of its
    /// sub-box (see [`crate::ranks`]).
    pub fn new_on(case: &Case, options: RunOptions, comm: Comm) -> Result<Simulation, CaseError> {
        let domain = Domain::new(&case.file.domain);
        let start = setup::build_particles(case, &domain)?;
        let mut particles = start.particles;
        let body = setup::body_forces(case, &mut particles);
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
        checks::check_skin(&contact, skin, d_max)?;
        checks::check_periodic(&domain, d_max, skin)?;
        let start_figures = derive_figures(case, &particles, &body, &contact, &domain);
        let (policy, step, step_reason) = checks::step_policy(case, options.time_step, &start_figures)?;
        let gravity = Vec3::from(case.file.gravity).norm();
        let step_control = StepControl::new(policy, stiffest_measure(&particles, &contact), gravity, skin);
        let figures = CaseFigures { step, step_reason, ..start_figures };
        if !figures.centres.compensated {
            particles.use_plain_centres();
        }
        let neighbors = NeighborList::new(&domain, d_max, skin);
        let fluid = if case.file.fluid.coupling && !options.no_coupling {
            Some(setup::fluid::coupled_fluid(case, &domain, &mut particles, &body, &figures, d_max)?)
        } else {
            None
        };
        let layer = setup::layer_spec(case, &domain, fluid.as_ref(), &particles, d_max)?;
        let rest =
            RestDetector::new(body.drag && fluid.is_none(), case.file.run.rest_tolerance, figures.relaxation_range);
        let initial_count = particles.len();
        let ranks = if comm.size() > 1 {
            let along_z = case.file.run.ranks_along_z;
            let ranks = Decomposition::new(comm, &domain, along_z, particles.record_format(), d_max + skin, d_max)
                .map_err(|why| CaseError::new("domain", why, "see the message"))?;
            ranks.keep_owned(&mut particles);
            Some(Box::new(ranks))
        } else {
            None
        };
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
            ranks,
        };
        sim.rebuild_neighbors();
        let mut stats = sim.compute_forces(0.0);
        let owned = sim.particles.owned();
        let speed = sim.particles.velocity[owned].iter().fold(0.0f64, |m, v| m.max(v.norm()));
        let mut start =
            DriftReport { dissipated: 0.0, max_speed: speed, max_displacement: 0.0, max_moved: 0.0, non_finite: None };
        sim.agree_on_step(&mut start, &mut stats, Ok(()))
            .map_err(|b| CaseError::new("particles", b.cause, "see the message"))?;
        sim.last_stats = stats;
        sim.last_max_speed = start.max_speed;
        Ok(sim)
    }

    /// One time step of at most `limit` s; returns the step taken. The
    /// velocities are synchronised with the positions when it returns.
    pub fn step(&mut self, limit: f64) -> Result<f64, Blowup> {
        let taken = self.step_owing_kick(limit);
        self.integrator.settle_kick(&mut self.particles, self.parallel);
        taken
    }

    /// One time step, stage by stage (see the module doc), that leaves its
    /// closing half kick owed to the next step's opening one (see
    /// [`Integrator::defer_kick`]): the velocities lag the positions by that
    /// kick until it is settled.
    fn step_owing_kick(&mut self, limit: f64) -> Result<f64, Blowup> {
        let dt = self.step_control.next_step(&self.last_stats, self.last_max_speed).min(limit);
        let mut timer = StageTimer::start(self.steps);
        let mut drift = self.kick_drift(dt);
        timer.lap(Stage::Integration);
        if self.agree_on_moves(&mut drift) {
            // A state no longer finite somewhere: stop before a rebuild
            // would move the particle, or a migration misplace it.
            let checked = self.check(&drift, &ContactStats::none(), dt);
            self.agree_on_step(&mut drift, &mut ContactStats::none(), checked)?;
        }
        let moved = self.update_neighbors(&drift);
        timer.lap(Stage::NeighborSearch);
        let mut stats = self.contact_forces(dt, &drift, moved);
        timer.lap(Stage::ContactForces);
        self.integrator.defer_kick(dt);
        let checked = self.check(&drift, &stats, dt);
        self.agree_on_step(&mut drift, &mut stats, checked)?;
        timer.book(&mut self.counters);
        self.book(dt, &drift, &stats);
        if self.feed.as_ref().is_none_or(|f| !f.active()) {
            self.rest.observe(self.time, drift.max_displacement / dt, &stats);
        }
        self.last_stats = stats;
        self.last_max_speed = drift.max_speed;
        Ok(dt)
    }

    /// Stage 1: the opening half kick and the exact drift over `dt` (s).
    fn kick_drift(&mut self, dt: f64) -> DriftReport {
        let track_speed = matches!(self.step_control.policy, StepPolicy::Auto { .. });
        let reference = self.neighbors.reference();
        let drift =
            self.integrator.kick_drift(&mut self.particles, &self.body, dt, reference, track_speed, self.parallel);
        self.time += dt;
        drift
    }

    /// On several ranks: the largest move since the last rebuild over
    /// every rank, so that all of them rebuild together. Returns whether
    /// some rank's state is no longer finite.
    fn agree_on_moves(&mut self, drift: &mut DriftReport) -> bool {
        let Some(ranks) = &self.ranks else { return drift.non_finite.is_some() };
        let mut moved = [drift.max_moved, f64::from(u8::from(drift.non_finite.is_some()))];
        ranks.comm.max(&mut moved);
        drift.max_moved = moved[0];
        moved[1] > 0.0
    }

    /// Stage 2: rebuilds the neighbour list once a particle has moved half a
    /// skin (on several ranks, else refreshes the ghosts from their
    /// owners); returns how far (m) a particle has moved since the list in
    /// force was built.
    fn update_neighbors(&mut self, drift: &DriftReport) -> f64 {
        if drift.max_moved > 0.5 * self.neighbors.skin() {
            self.rebuild_neighbors();
            return 0.0;
        }
        if let Some(ranks) = &self.ranks {
            ranks.refresh_ghosts(&mut self.particles);
        }
        drift.max_moved
    }

    /// On several ranks: the step's statistics over every rank (so that
    /// every rank takes the same next step and stops at the same one), and
    /// the first failure of any rank, which every rank then reports.
    fn agree_on_step(
        &mut self,
        drift: &mut DriftReport,
        stats: &mut ContactStats,
        checked: Result<(), Blowup>,
    ) -> Result<(), Blowup> {
        let Some(ranks) = &self.ranks else { return checked };
        let size = ranks.comm.size();
        let failed = if checked.is_err() { (size - ranks.rank()) as f64 } else { 0.0 };
        let mut most = [
            drift.max_speed,
            drift.max_displacement,
            stats.impact_measure,
            -stats.min_closing_time,
            stats.max_overlap.0,
            failed,
        ];
        ranks.comm.max(&mut most);
        let mut sums = [stats.touching as f64, stats.overlap_sum, stats.dissipated, drift.dissipated];
        ranks.comm.sum(&mut sums);
        if most[5] > 0.0 {
            let culprit = size - most[5] as usize;
            let mut text = match &checked {
                Err(b) if culprit == ranks.rank() => format!("{}\n{}", b.particle.map_or(-1, |id| id as i64), b.cause),
                _ => String::new(),
            };
            ranks.comm.broadcast_text(&mut text, culprit);
            let (id, cause) = text.split_once('\n').unwrap_or(("-1", ""));
            return Err(Blowup {
                particle: id.parse::<u32>().ok(),
                time: self.time,
                cause: format!("{cause} (on rank {culprit})"),
            });
        }
        drift.max_speed = most[0];
        drift.max_displacement = most[1];
        stats.impact_measure = most[2];
        stats.min_closing_time = -most[3];
        if most[4] > stats.max_overlap.0 {
            stats.max_overlap = (most[4], usize::MAX);
        }
        stats.touching = sums[0] as usize;
        stats.overlap_sum = sums[1];
        stats.dissipated = sums[2];
        drift.dissipated = sums[3];
        Ok(())
    }

    /// Stage 3: the contact forces after the step `dt` (s), and the
    /// shortest time in which pairs and walls outside the list (at least a
    /// skin less twice `moved` (m) apart) could close.
    fn contact_forces(&mut self, dt: f64, drift: &DriftReport, moved: f64) -> ContactStats {
        let mut stats = self.compute_forces(dt);
        let unlisted_gap = self.neighbors.skin() - 2.0 * moved;
        let unlisted = closing_time(unlisted_gap, 2.0 * drift.max_speed, self.step_control.gravity);
        stats.min_closing_time = stats.min_closing_time.min(unlisted);
        stats
    }

    /// Books a step of `dt` (s): its count, dissipation and contact load.
    fn book(&mut self, dt: f64, drift: &DriftReport, stats: &ContactStats) {
        self.steps += 1;
        self.counters.contact_entries += stats.touching as u64;
        self.dissipated += drift.dissipated;
        self.contact_dissipated += stats.dissipated;
        self.smallest_step = self.smallest_step.min(dt);
    }

    /// Steps until simulated time reaches `target` (s). With a fixed step the
    /// last step is not shortened (time stops at the first step at or past
    /// it), except in coupled runs, whose particles land on every fluid step.
    pub fn advance_to(&mut self, target: f64) -> Result<(), Blowup> {
        loop {
            let until = self.next_event(target);
            self.advance_particles_to(until)?;
            self.feed_particles();
            self.exchange_with_fluid()?;
            if reached(self.time, target) || self.rest.since.is_some() {
                return Ok(());
            }
        }
    }

    /// Steps until simulated time is at or past `target` (s) without
    /// shortening a step for it: the steps land only on what the physics
    /// asks for (fluid exchanges, feed insertions) and on `end` (s), where
    /// the run stops. So where a run looks at its state never changes its
    /// trajectory. Between those events the closing half kick stays owed:
    /// read the state through [`Self::with_synchronised`].
    pub fn advance_past(&mut self, target: f64, end: f64) -> Result<(), Blowup> {
        while !reached(self.time, target) && self.rest.since.is_none() {
            let until = self.next_event(end);
            self.step_particles_toward(until, target)?;
            if reached(self.time, until) {
                self.integrator.settle_kick(&mut self.particles, self.parallel);
                self.feed_particles();
                self.exchange_with_fluid()?;
            }
        }
        if self.rest.since.is_some() {
            self.integrator.settle_kick(&mut self.particles, self.parallel);
            self.time = self.time.max(target.min(end));
        }
        Ok(())
    }

    /// Calls `look` on the state with the velocities given the closing kick
    /// they are owed (synchronised with the positions), then takes the kick
    /// back out, bit for bit: an output that looks at the state leaves the
    /// run as it was.
    pub fn with_synchronised<R>(&mut self, look: impl FnOnce(&Simulation) -> R) -> R {
        let owed = self.integrator.owed_kick();
        if owed == 0.0 {
            return look(self);
        }
        let velocity = self.particles.velocity.clone();
        let spin = self.particles.angular_velocity.clone();
        self.integrator.settle_kick(&mut self.particles, self.parallel);
        let seen = look(self);
        self.particles.velocity = velocity;
        self.particles.angular_velocity = spin;
        self.integrator.owe_kick(owed);
        seen
    }

    /// Calls `look` on the whole system, synchronised as by
    /// [`Self::with_synchronised`], with what `measure` made of it: on one
    /// rank the simulation itself; on several (a collective call), every
    /// rank runs `measure` on its part and rank 0 calls `look` on itself
    /// with every rank's particles in its place, sorted by id (the others
    /// return None). `diagnostics::measure_whole` is the measure whose
    /// parts rank 0 merges.
    pub fn observe<M, R>(
        &mut self,
        measure: impl FnOnce(&Simulation) -> M,
        look: impl FnOnce(&Simulation, &M) -> R,
    ) -> Option<R> {
        let owed = self.integrator.owed_kick();
        let velocity = self.particles.velocity.clone();
        let spin = self.particles.angular_velocity.clone();
        self.integrator.settle_kick(&mut self.particles, self.parallel);
        let measured = measure(self);
        let seen = self.as_gathered(|sim| look(sim, &measured));
        if owed != 0.0 {
            self.particles.velocity = velocity;
            self.particles.angular_velocity = spin;
            self.integrator.owe_kick(owed);
        }
        seen
    }

    /// Calls `look` on the whole system as it stands: on several ranks
    /// (a collective call), rank 0 calls it on itself with every rank's
    /// particles in its place, sorted by id, and the others return None.
    pub fn as_gathered<R>(&mut self, look: impl FnOnce(&Simulation) -> R) -> Option<R> {
        let Some(ranks) = &self.ranks else { return Some(look(self)) };
        let gathered = ranks.gather_particles(&self.particles, &Particles { ..self.particles.empty_like() })?;
        let local = std::mem::replace(&mut self.particles, gathered);
        let seen = look(self);
        self.particles = local;
        Some(seen)
    }

    /// On several ranks: the decomposition (None on one rank).
    pub fn ranks(&self) -> Option<&Decomposition> {
        self.ranks.as_deref()
    }

    /// On several ranks: the decomposition, to change (None on one rank).
    pub fn ranks_mut(&mut self) -> Option<&mut Decomposition> {
        self.ranks.as_deref_mut()
    }

    /// Whether this rank writes the outputs (always on one rank).
    pub fn is_root(&self) -> bool {
        self.ranks.as_ref().is_none_or(|r| r.comm.is_root())
    }

    /// On several ranks, whether any rank's `flag` is set (a collective
    /// call); on one, the flag.
    pub fn any_rank(&self, flag: bool) -> bool {
        let Some(ranks) = &self.ranks else { return flag };
        let mut v = [f64::from(u8::from(flag))];
        ranks.comm.max(&mut v);
        v[0] > 0.0
    }

    /// Gives the velocities the closing kick they are owed (the end of a
    /// run, or before changing the state by hand).
    pub fn synchronise(&mut self) {
        self.integrator.settle_kick(&mut self.particles, self.parallel);
    }

    /// The time (s) the particles step to next: `target`, or an earlier
    /// fluid exchange or feed insertion.
    fn next_event(&self, target: f64) -> f64 {
        let mut until = self.fluid.as_ref().map_or(target, |f| f.next_exchange.min(target));
        if let Some(feed) = &self.feed
            && feed.active()
        {
            until = until.min(feed.next_time);
        }
        until
    }

    /// Inserts the particles the feed owes by now, if an insertion is due
    /// (before the fluid step at the same time, which then hands them their
    /// fluid velocity).
    fn feed_particles(&mut self) {
        let Some(feed) = &mut self.feed else { return };
        if !feed.active() || !reached(self.time, feed.next_time) {
            return;
        }
        let inflow_volume = self.fluid.as_ref().map(|f| f.inflow_volume);
        let mut near = feed.near_slab(&self.particles);
        if let Some(ranks) = &self.ranks {
            near = ranks.all_gather_spheres(&near);
        }
        // Every rank places the same particles; each keeps those in its sub-box.
        let fed = feed.place(self.time, inflow_volume, near, &self.domain);
        if fed.is_empty() {
            return;
        }
        let carried = self.contact.carry_history(&self.neighbors, &self.particles.id);
        let format = self.particles.record_format();
        let (material, density, velocity) = (feed.material, feed.density(), feed.entry_velocity);
        if let Some(ranks) = &self.ranks {
            ranks.strip_ghosts(&mut self.particles);
        }
        for f in fed {
            let here = self.ranks.as_ref().is_none_or(|r| r.layout.owner(&f.centre) == r.rank());
            if here {
                let format = self.ranks.as_ref().map_or(format, |r| r.format());
                self.particles.append_as(
                    &format,
                    self.next_id,
                    material,
                    f.radius,
                    density,
                    f.centre,
                    velocity,
                    f.relaxation_time,
                );
            }
            self.next_id += 1;
        }
        self.relist(carried);
    }

    /// The fluid step, if one is due: which particles are held, then the
    /// exchange of porosity, drag and velocity with the fluid.
    fn exchange_with_fluid(&mut self) -> Result<(), Blowup> {
        let Some(fluid) = &mut self.fluid else { return Ok(()) };
        if !reached(self.time, fluid.next_exchange) {
            return Ok(());
        }
        self.time = fluid.next_exchange;
        let clock = Instant::now();
        // On several ranks every rank's copy of the fluid must stay the same
        // to the bit, so its solves take the sequential reductions.
        let par = if self.parallel && self.ranks.is_none() { faer::Par::rayon(0) } else { faer::Par::Seq };
        held::update_held(&mut self.particles, &self.neighbors, &self.domain, &self.body.gravity, fluid);
        let ranks = self.ranks.as_deref();
        let sum = |field: &mut [f64]| {
            if let Some(ranks) = ranks {
                ranks.comm.sum(field);
            }
        };
        fluid.exchange_over_ranks(&mut self.particles, par, &sum).map_err(|failure| Blowup {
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
        Ok(())
    }

    fn advance_particles_to(&mut self, target: f64) -> Result<(), Blowup> {
        let stepped = self.step_particles_toward(target, target);
        if stepped.is_ok() && self.rest.since.is_some() {
            self.time = self.time.max(target);
        }
        self.integrator.settle_kick(&mut self.particles, self.parallel);
        stepped
    }

    /// Steps toward `until` (s), the last step landing on it (a fixed step
    /// of a decoupled run is not shortened), each step owing its closing
    /// kick to the next; stops early once the time reaches `stop` (s, at
    /// most `until`) or the system is at rest.
    fn step_particles_toward(&mut self, until: f64, stop: f64) -> Result<(), Blowup> {
        let fixed = matches!(self.step_control.policy, StepPolicy::Fixed(_)) && self.fluid.is_none();
        while !reached(self.time, until) && !reached(self.time, stop) && self.rest.since.is_none() {
            self.step_owing_kick(if fixed { f64::INFINITY } else { until - self.time })?;
            if !fixed && (until - self.time).abs() <= 1e-12 * until {
                self.time = until;
            }
        }
        Ok(())
    }

    /// Contact forces (and torques) after a step of `dt` (s); springs with
    /// history advance by the drift of that step, so `dt = 0` evaluates the
    /// present state without advancing them (it counts as an evaluation for
    /// the contacts' history, and stamps first contacts).
    pub fn compute_forces(&mut self, dt: f64) -> ContactStats {
        let auto = matches!(self.step_control.policy, StepPolicy::Auto { .. });
        // Closing times beyond four steps cannot limit the next step, which
        // at most doubles and keeps half the closing time as margin.
        let horizon = auto.then_some(Horizon { gravity: self.step_control.gravity, time: 4.0 * self.current_step() });
        let stats = self.contact.compute(
            &mut self.particles,
            &self.neighbors,
            &self.domain,
            self.time,
            0.5 * dt,
            &self.body.gravity,
            horizon,
            self.parallel,
        );
        // On several ranks, the reactions this rank's pairs put on other
        // ranks' particles go to their owners (each rank's statistics stay
        // its own; the step agrees on them).
        if let Some(ranks) = &self.ranks {
            ranks.return_ghost_forces(&mut self.particles);
        }
        stats
    }

    /// Rebuilds the neighbour list now: wraps the centres, drops particles
    /// that left, sorts the slots by cell and carries the contact history
    /// over (the step does this whenever a particle has moved half a skin).
    ///
    /// The carry reads the old list, whose slots name particles through the
    /// ids they had when it was built: it runs before the particles that
    /// left are removed (which shifts the later slots). Particles appended
    /// since (the feed) sit beyond the old list's slots and have no
    /// contacts in it.
    fn rebuild_neighbors(&mut self) {
        let carried = self.contact.carry_history(&self.neighbors, &self.particles.id);
        self.relist(carried);
    }

    /// Changes the particles by hand between steps, then rebuilds the
    /// neighbour list with the contact history carried over, as the step
    /// does. `change` may move the particles, set their velocities and spins
    /// and reorder their slots ([`Particles::permute`]); it may not add,
    /// remove or rename particles (the ids must stay a permutation of the
    /// ones before). The forces stay those of the old state until
    /// [`Self::compute_forces`] runs.
    ///
    /// # Panics
    /// If `change` added, removed or renamed a particle.
    pub fn rearrange(&mut self, change: impl FnOnce(&mut Particles)) {
        let carried = self.contact.carry_history(&self.neighbors, &self.particles.id);
        let mut before = self.particles.id.clone();
        change(&mut self.particles);
        let mut after = self.particles.id.clone();
        before.sort_unstable();
        after.sort_unstable();
        assert!(before == after, "a rearrangement may move and reorder the particles, not add, remove or rename them");
        self.relist(carried);
    }

    /// The rebuild after the history was carried (see [`Self::rebuild_neighbors`]).
    fn relist(&mut self, carried: Option<Carried>) {
        if self.ranks.is_some() {
            return self.relist_ranked(carried);
        }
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

    /// The rebuild of a rank: ghosts dropped, centres wrapped, particles
    /// that left through open faces dropped, the cuts rebalanced, the
    /// particles that left the sub-box and their contacts moved to their
    /// new owners, ghosts chosen afresh, the list built and each contact
    /// laid onto the rank that computes it.
    fn relist_ranked(&mut self, carried: Option<Carried>) {
        let Some(ranks) = &mut self.ranks else { return };
        let p = &mut self.particles;
        ranks.strip_ghosts(p);
        for x in &mut p.position {
            self.domain.wrap(x);
        }
        let keep: Vec<bool> = p.position.iter().map(|x| !self.domain.has_left(x)).collect();
        let leaving = keep.iter().filter(|&&k| !k).count();
        if leaving > 0 {
            p.retain(&keep);
        }
        self.lost += ranks.balance(p, leaving);
        let (origin, lengths, periodic) = ranks.layout.region(ranks.rank(), &self.domain);
        self.neighbors.set_region(origin, lengths, periodic);
        let contacts: Contacts = carried.map(|c| c.contacts().collect()).unwrap_or_default();
        let contacts = match ranks.migrate(p, contacts) {
            Ok(c) => c,
            Err(why) => {
                eprintln!("sedem: rank {}: {why}", ranks.rank());
                ranks.comm.abort(1);
            }
        };
        let (bin_at, owner) = ranks.gather_ghosts(p);
        let contacts = ranks.route_contacts(contacts, &p.id, &owner);
        let order = self.neighbors.build_ranked(p, &self.domain, self.parallel, &bin_at);
        ranks.renumber(&order);
        if self.contact.laws.any() {
            let carried = Carried::from_contacts(contacts);
            self.contact.restore_history(carried, &self.neighbors, &self.particles.id, self.next_id as usize);
        }
        self.integrator.invalidate();
    }

    /// Sets the effective gravity (m/s^2) of material `material`: a load
    /// changed in the middle of a run. The automatic step then looks ahead
    /// with the larger of the case's gravity and this one.
    pub fn set_effective_gravity(&mut self, material: usize, gravity: Vec3) {
        self.body.gravity[material] = gravity;
        self.step_control.gravity = self.step_control.gravity.max(gravity.norm());
    }

    /// Books wall time spent writing outputs.
    pub fn book_output_time(&mut self, elapsed: Duration) {
        self.counters.output += elapsed;
    }

    /// Stage 5: stops the run on a non-finite state or a runaway overlap.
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

    /// The filtration layer now (None when the case measures none).
    pub fn measure_layer(&self) -> Option<LayerState> {
        let spec = self.layer.as_ref()?;
        Some(layer::measure(&self.particles, &self.domain, &spec.grid, self.fluid.as_ref(), &spec.settings, self.time))
    }

    /// Case name.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The particles.
    pub fn particles(&self) -> &Particles {
        &self.particles
    }

    /// The box.
    pub fn domain(&self) -> &Domain {
        &self.domain
    }

    /// The contact laws.
    pub fn contact(&self) -> &ContactModel {
        &self.contact
    }

    /// Gravity, buoyancy and drag.
    pub fn body(&self) -> &BodyForces {
        &self.body
    }

    /// Bytes of arrays that one step reads and writes in its kick-drift and
    /// its contact forces, each element once, at the present particles and
    /// listed pairs (the neighbour rebuilds and the fluid come on top).
    pub fn streamed_bytes_per_step(&self) -> usize {
        let track_speed = matches!(self.step_control.policy, StepPolicy::Auto { .. });
        let listed = self.neighbors.reference().len() == self.particles.len();
        self.particles.len() * Integrator::streamed_bytes(&self.particles, &self.body, track_speed, listed)
            + self.contact.streamed_bytes(&self.particles, &self.neighbors, track_speed)
    }

    /// The neighbour list.
    pub fn neighbors(&self) -> &NeighborList {
        &self.neighbors
    }

    /// The coupled fluid (None: decoupled, fluid at rest).
    pub fn fluid(&self) -> Option<&Fluid> {
        self.fluid.as_ref()
    }

    /// The filtration layer's grid and criteria (cases with fields or a filter).
    pub fn layer(&self) -> Option<&LayerSpec> {
        self.layer.as_ref()
    }

    /// The continuous particle feed (None: the case has none).
    pub fn feed(&self) -> Option<&Feed> {
        self.feed.as_ref()
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Steps taken.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Energy dissipated by drag so far, J.
    pub fn dissipated(&self) -> f64 {
        self.dissipated
    }

    /// Energy dissipated by the contact laws so far, J.
    pub fn contact_dissipated(&self) -> f64 {
        self.contact_dissipated
    }

    /// Particles that left through open faces.
    pub fn lost(&self) -> usize {
        self.lost
    }

    /// Number of particles at the start (ids run 0..initial_count; fed
    /// particles are named from it on).
    pub fn initial_count(&self) -> usize {
        self.initial_count
    }

    /// Stage timings.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The case's derived figures (what `sedem check` prints).
    pub fn figures(&self) -> &CaseFigures {
        &self.figures
    }

    /// The last force loop's statistics.
    pub fn last_stats(&self) -> &ContactStats {
        &self.last_stats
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
}

impl Persist for Simulation {
    /// Everything the next step reads: the particles, the neighbour list
    /// and contact history, the step controller, the owed half kick, the
    /// rest detector, the fluid and the feed, and the run's accumulators.
    fn save(&self, out: &mut Encoder) {
        out.section("simulation");
        out.value(self.time);
        out.value(self.steps);
        out.value(self.dissipated);
        out.value(self.contact_dissipated);
        out.value(self.lost as u64);
        out.value(self.next_id);
        out.value(self.last_max_speed);
        out.value(self.smallest_step);
        out.value(self.integrator.owed_kick());
        out.values(&self.body.gravity);
        self.last_stats.save(out);
        self.particles.save(out);
        self.neighbors.save(out);
        self.contact.save(out);
        self.step_control.save(out);
        self.rest.save(out);
        self.counters.save(out);
        out.value(self.fluid.is_some());
        if let Some(fluid) = &self.fluid {
            fluid.save(out);
        }
        out.value(self.feed.is_some());
        if let Some(feed) = &self.feed {
            feed.save(out);
        }
        out.value(self.ranks.is_some());
        if let Some(ranks) = &self.ranks {
            ranks.save(out);
        }
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("simulation")?;
        self.time = input.value()?;
        self.steps = input.value()?;
        self.dissipated = input.value()?;
        self.contact_dissipated = input.value()?;
        self.lost = input.value::<u64>()? as usize;
        self.next_id = input.value()?;
        self.last_max_speed = input.value()?;
        self.smallest_step = input.value()?;
        self.integrator.owe_kick(input.value()?);
        self.integrator.invalidate();
        input.values_exact(&mut self.body.gravity, "gravity per material")?;
        self.last_stats.restore(input)?;
        self.particles.restore(input)?;
        self.neighbors.restore(input)?;
        self.contact.restore(input)?;
        self.step_control.restore(input)?;
        self.rest.restore(input)?;
        self.counters.restore(input)?;
        let coupled = input.value::<bool>()?;
        match (&mut self.fluid, coupled) {
            (Some(fluid), true) => fluid.restore(input)?,
            (None, false) => {}
            (Some(_), false) => {
                return Err(StateError("the checkpoint is of a decoupled run and this run is coupled".into()));
            }
            (None, true) => {
                return Err(StateError("the checkpoint is of a coupled run and this run is decoupled".into()));
            }
        }
        let fed = input.value::<bool>()?;
        match (&mut self.feed, fed) {
            (Some(feed), true) => feed.restore(input)?,
            (None, false) => {}
            _ => return Err(StateError("the checkpoint and this case differ in having a [feed]".into())),
        }
        let ranked = input.value::<bool>()?;
        match (&mut self.ranks, ranked) {
            (Some(ranks), true) => {
                ranks.restore(input)?;
                ranks.check_slots(&self.particles)?;
                let (origin, lengths, periodic) = ranks.layout.region(ranks.rank(), &self.domain);
                self.neighbors.set_region(origin, lengths, periodic);
            }
            (None, false) => {}
            _ => return Err(StateError("the checkpoint and this run differ in running on several ranks".into())),
        }
        let pairs = self.neighbors.pair_count();
        if self.neighbors.slot_count() > self.particles.len()
            || self.particles.id.iter().any(|&id| id >= self.next_id)
            || self.particles.material.iter().any(|&m| m as usize >= self.body.gravity.len())
            || !(self.contact.history_len() == 0 || self.contact.history_len() == pairs)
        {
            return Err(StateError(
                "the stored neighbour list, ids or materials do not fit the stored particles".into(),
            ));
        }
        Ok(())
    }
}

impl Simulation {
    /// Restores the state of a run of another version of `case` (a forced
    /// resume), then takes from `case` what it determines: the step
    /// control, gravity and buoyancy, each particle's mass, inertia and
    /// relaxation time from its material, and the arrays its contact laws
    /// keep. The positions, velocities, contacts and fluid fields stay
    /// those of the run.
    pub fn restore_under(&mut self, case: &Case, input: &mut Decoder) -> Result<(), StateError> {
        let step_control = self.step_control.clone();
        self.restore(input)?;
        self.step_control = step_control;
        let p = &mut self.particles;
        for k in 0..p.len() {
            let density = case.file.material[p.material[k] as usize].density;
            p.mass[k] = density * 4.0 / 3.0 * std::f64::consts::PI * p.radius[k].powi(3);
            p.inv_mass[k] = 1.0 / p.mass[k];
        }
        self.body = setup::body_forces(case, p);
        let wall_history = self.contact.laws.any().then_some(self.domain.walls.len());
        p.conform(self.contact.rotates(), wall_history);
        self.integrator.invalidate();
        self.last_stats = ContactStats::none();
        self.last_stats = self.compute_forces(0.0);
        Ok(())
    }
}
