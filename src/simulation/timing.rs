//! Where a run's wall time goes: the stage counters, and the timer that
//! reads the clock on one step in [`SAMPLE_EVERY`] (a clock read costs as
//! much as a small step) and books its laps.

use crate::persist::{Decoder, Encoder, Persist, StateError};
use std::time::{Duration, Instant};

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
    /// twice, as in [`crate::contact::ContactStats::touching`]): the load the contact stage
    /// carried.
    pub contact_entries: u64,
    sampled_steps: u64,
}

/// One step in this many is timed.
pub(super) const SAMPLE_EVERY: u64 = 16;

impl Counters {
    /// Estimated total time of a stage over `steps` steps.
    pub fn scaled(&self, stage: Duration, steps: u64) -> Duration {
        if self.sampled_steps == 0 { Duration::ZERO } else { stage.mul_f64(steps as f64 / self.sampled_steps as f64) }
    }
}

/// The particle stages a step times.
#[derive(Debug, Clone, Copy)]
pub(super) enum Stage {
    /// Kick and drift.
    Integration,
    /// Neighbour-list check and rebuild.
    NeighborSearch,
    /// The contact force loop.
    ContactForces,
}

/// The laps of one step's stages, read only on sampled steps.
pub(super) struct StageTimer {
    last: Option<Instant>,
    laps: [Duration; 3],
}

impl StageTimer {
    /// A timer for step number `step` (it reads the clock only if that step is sampled).
    pub(super) fn start(step: u64) -> StageTimer {
        StageTimer { last: step.is_multiple_of(SAMPLE_EVERY).then(Instant::now), laps: [Duration::ZERO; 3] }
    }

    /// Ends `stage`: the time since the previous lap is its.
    pub(super) fn lap(&mut self, stage: Stage) {
        if let Some(last) = &mut self.last {
            let now = Instant::now();
            self.laps[stage as usize] += now - *last;
            *last = now;
        }
    }

    /// Books a sampled step's laps into `counters`.
    pub(super) fn book(self, counters: &mut Counters) {
        if self.last.is_some() {
            counters.integration += self.laps[Stage::Integration as usize];
            counters.neighbor_search += self.laps[Stage::NeighborSearch as usize];
            counters.contact_forces += self.laps[Stage::ContactForces as usize];
            counters.sampled_steps += 1;
        }
    }
}

impl Persist for Counters {
    fn save(&self, out: &mut Encoder) {
        out.section("counters");
        for stage in [self.neighbor_search, self.contact_forces, self.integration, self.fluid_coupling, self.output] {
            out.value(stage.as_nanos());
        }
        out.value(self.contact_entries);
        out.value(self.sampled_steps);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("counters")?;
        let mut stages = [Duration::ZERO; 5];
        for stage in &mut stages {
            *stage = Duration::from_nanos(input.value::<u128>()? as u64);
        }
        [self.neighbor_search, self.contact_forces, self.integration, self.fluid_coupling, self.output] = stages;
        self.contact_entries = input.value()?;
        self.sampled_steps = input.value()?;
        Ok(())
    }
}
