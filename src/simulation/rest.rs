//! The rest detector: a decoupled run whose particles have come to rest at
//! their equilibrium skips its remaining time.

use crate::contact::ContactStats;
use crate::persist::{Decoder, Encoder, Persist, StateError};

/// Detects that the whole system has come to rest at its equilibrium, after
/// which nothing can change (the decoupled model has no driving), so the
/// remaining time is skipped. At rest means: for `2 tau_max` on end, every
/// particle's Stokes stopping distance v tau_min stays below
/// `rest_tolerance` times the mean contact overlap (the smallest would be
/// set by grazing contacts that no tolerance resolves). The amplitude of a
/// contact oscillation is v / omega, smaller still by tau omega (~3600 for
/// the paper's column, whose overlaps then sit within ~1e-8 of equilibrium).
#[derive(Debug, Clone)]
pub(super) struct RestDetector {
    /// rest_tolerance / tau_min, 1/s (0: never at rest, e.g. without drag).
    speed_per_overlap: f64,
    /// How long the system must stay slow, s.
    window: f64,
    slow_since: Option<f64>,
    /// Time from which the system was at rest, s.
    pub(super) since: Option<f64>,
}

impl RestDetector {
    /// A detector for a run whose Stokes relaxation times span
    /// `relaxation_range` (s), judged to `rest_tolerance`; one that never
    /// fires unless `rests` (a run with drag and no coupled fluid, which
    /// keeps moving after the particles settle).
    pub(super) fn new(rests: bool, rest_tolerance: f64, relaxation_range: (f64, f64)) -> RestDetector {
        RestDetector {
            speed_per_overlap: if rests { rest_tolerance / relaxation_range.0 } else { 0.0 },
            window: 2.0 * relaxation_range.1,
            slow_since: None,
            since: None,
        }
    }

    /// `max_speed` is the largest displacement in the last step over the step, m/s.
    pub(super) fn observe(&mut self, time: f64, max_speed: f64, stats: &ContactStats) {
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

impl Persist for RestDetector {
    fn save(&self, out: &mut Encoder) {
        out.section("rest");
        out.option(self.slow_since);
        out.option(self.since);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("rest")?;
        self.slow_since = input.option()?;
        self.since = input.option()?;
        Ok(())
    }
}
