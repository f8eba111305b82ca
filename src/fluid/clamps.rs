//! The coupled model's safety clamps, counted where they act: a porosity
//! floor where the drag laws and the projection divide by the porosity, and
//! the bound on the constant-pressure controller's step. Each keeps a run
//! going through a state the model does not resolve, so a run reports how
//! often each acted (`summary.json` -> `fluid.clamps`, and a warning line).

use crate::persist::{Decoder, Encoder, Persist, StateError};
use std::sync::atomic::{AtomicU64, Ordering};

/// Lowest porosity the drag laws and the projection divide by: a cell or
/// face packed fuller than this (overlapping particles) is taken at it.
pub const POROSITY_FLOOR: f64 = 1e-3;

/// The clamps, in the order of [`ClampCounts::entries`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clamp {
    /// The porosity at a particle raised to [`POROSITY_FLOOR`] for its drag law.
    DragPorosity,
    /// A face node's porosity raised to [`POROSITY_FLOOR`] in the projection.
    FacePorosity,
    /// An inflow face node's porosity raised to [`POROSITY_FLOOR`] where the
    /// superficial inflow speed is divided by it.
    InflowPorosity,
    /// The constant-pressure controller's factor target / measured bounded
    /// to [1/2, 2] for one step.
    PressureController,
}

const CLAMPS: usize = 4;

/// How often one clamp acted over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClampCount {
    /// Fluid steps in which it acted at least once.
    pub fluid_steps: u64,
    /// Times it acted in all: particles for the drag porosity, face nodes
    /// for the face porosities, steps for the controller (summed over the
    /// fluid steps).
    pub times: u64,
}

/// How often each clamp acted over a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClampCounts {
    /// [`Clamp::DragPorosity`].
    pub drag_porosity: ClampCount,
    /// [`Clamp::FacePorosity`].
    pub face_porosity: ClampCount,
    /// [`Clamp::InflowPorosity`].
    pub inflow_porosity: ClampCount,
    /// [`Clamp::PressureController`].
    pub pressure_controller: ClampCount,
}

impl ClampCounts {
    /// Each clamp's `summary.json` key, its count, and what it bounds.
    pub fn entries(&self) -> [(&'static str, ClampCount, &'static str); CLAMPS] {
        [
            ("drag_porosity", self.drag_porosity, "porosity at a particle raised to 1e-3 for its drag law"),
            ("face_porosity", self.face_porosity, "face porosity raised to 1e-3 in the projection"),
            ("inflow_porosity", self.inflow_porosity, "inflow face porosity raised to 1e-3"),
            (
                "pressure_controller",
                self.pressure_controller,
                "inflow-pressure controller's factor bounded to [1/2, 2]",
            ),
        ]
    }

    /// The warning a run prints at its end when any clamp acted (None: none did).
    pub fn warning(&self) -> Option<String> {
        let acted: Vec<String> = self
            .entries()
            .iter()
            .filter(|(_, count, _)| count.times > 0)
            .map(|(_, count, what)| format!("{what} in {} fluid steps ({} times)", count.fluid_steps, count.times))
            .collect();
        (!acted.is_empty())
            .then(|| format!("warning: the coupled model clamped: {} (summary.json: fluid.clamps)", acted.join("; ")))
    }
}

/// The running counters on the fluid. Atomic so that the `&self` paths that
/// clamp (drag factors, the projection's coefficients) can count; a clamp
/// costs a relaxed increment only when it acts.
#[derive(Debug, Default)]
pub(super) struct ClampCounter {
    times: [AtomicU64; CLAMPS],
    fluid_steps: [u64; CLAMPS],
    /// `times` when the current fluid step began.
    at_step_start: [u64; CLAMPS],
}

impl Clone for ClampCounter {
    fn clone(&self) -> Self {
        ClampCounter {
            times: std::array::from_fn(|i| AtomicU64::new(self.times[i].load(Ordering::Relaxed))),
            fluid_steps: self.fluid_steps,
            at_step_start: self.at_step_start,
        }
    }
}

impl ClampCounter {
    /// Books one action of `clamp`.
    #[inline]
    pub(super) fn acted(&self, clamp: Clamp) {
        self.times[clamp as usize].fetch_add(1, Ordering::Relaxed);
    }

    /// `eps` raised to [`POROSITY_FLOOR`], booking `clamp` when it is below
    /// (or NaN, which `f64::max` also replaces by the floor).
    #[inline]
    pub(super) fn floor_porosity(&self, eps: f64, clamp: Clamp) -> f64 {
        if eps >= POROSITY_FLOOR {
            eps
        } else {
            self.acted(clamp);
            POROSITY_FLOOR
        }
    }

    /// Times `clamp` acted since the fluid step began.
    pub(super) fn in_this_step(&self, clamp: Clamp) -> u64 {
        self.times[clamp as usize].load(Ordering::Relaxed) - self.at_step_start[clamp as usize]
    }

    /// Sets the times `clamp` acted in this fluid step (every rank's, summed).
    pub(super) fn set_in_this_step(&mut self, clamp: Clamp, times: u64) {
        *self.times[clamp as usize].get_mut() = self.at_step_start[clamp as usize] + times;
    }

    /// Closes a fluid step: each clamp that acted since the last call has
    /// one more fluid step.
    pub(super) fn end_step(&mut self) {
        for i in 0..CLAMPS {
            let times = *self.times[i].get_mut();
            if times > self.at_step_start[i] {
                self.fluid_steps[i] += 1;
            }
            self.at_step_start[i] = times;
        }
    }

    /// The counts so far.
    pub(super) fn counts(&self) -> ClampCounts {
        let count = |c: Clamp| ClampCount {
            fluid_steps: self.fluid_steps[c as usize],
            times: self.times[c as usize].load(Ordering::Relaxed),
        };
        ClampCounts {
            drag_porosity: count(Clamp::DragPorosity),
            face_porosity: count(Clamp::FacePorosity),
            inflow_porosity: count(Clamp::InflowPorosity),
            pressure_controller: count(Clamp::PressureController),
        }
    }
}

impl Persist for ClampCounter {
    fn save(&self, out: &mut Encoder) {
        out.section("clamps");
        let times: Vec<u64> = self.times.iter().map(|t| t.load(Ordering::Relaxed)).collect();
        out.values(&times);
        out.values(&self.fluid_steps);
        out.values(&self.at_step_start);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("clamps")?;
        let mut times = [0u64; CLAMPS];
        input.values_exact(&mut times, "clamp counts")?;
        for (counter, t) in self.times.iter().zip(times) {
            counter.store(t, Ordering::Relaxed);
        }
        input.values_exact(&mut self.fluid_steps, "clamp counts")?;
        input.values_exact(&mut self.at_step_start, "clamp counts")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The floor returns what `f64::max(1e-3)` does, bit for bit, and books
    /// exactly the values it changes (NaN included); a fluid step counts
    /// once however often a clamp acted in it.
    #[test]
    fn the_floor_is_max_and_counts_what_it_changes() {
        let mut counter = ClampCounter::default();
        for eps in [0.5, 1e-3, 1.0, 1e-3 - 1e-18, 0.0, -0.2, f64::NAN] {
            let floored = counter.floor_porosity(eps, Clamp::FacePorosity);
            assert_eq!(floored.to_bits(), eps.max(POROSITY_FLOOR).to_bits(), "{eps}");
        }
        counter.end_step();
        counter.end_step();
        counter.acted(Clamp::PressureController);
        counter.end_step();
        let counts = counter.counts();
        assert_eq!(counts.face_porosity, ClampCount { fluid_steps: 1, times: 4 });
        assert_eq!(counts.pressure_controller, ClampCount { fluid_steps: 1, times: 1 });
        assert_eq!(counts.drag_porosity, ClampCount::default());
        assert_eq!(counts.inflow_porosity, ClampCount::default());
        assert!(ClampCounts::default().warning().is_none());
        let warning = counts.warning().expect("a warning");
        assert!(warning.contains("in the projection in 1 fluid steps (4 times)"), "{warning}");
    }
}
