//! The start-up checks that need more than the case file: they read the
//! particles that were built and the contact model composed for them.

use super::figures::CaseFigures;
use crate::case::{Case, CaseError, TimeStepSpec};
use crate::contact::ContactModel;
use crate::step_control::StepPolicy;
use crate::walls::Domain;

/// Refuses a neighbour skin (m) that does not reach beyond the JKR
/// separation distance: a made JKR contact holds out to it, and a list
/// rebuilt while it is stretched that far must still hold the pair.
/// `d_max` is the largest diameter, m.
pub(crate) fn check_skin(contact: &ContactModel, skin: f64, d_max: f64) -> Result<(), CaseError> {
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
    Ok(())
}

/// Refuses a periodic axis shorter than twice the largest diameter `d_max`
/// plus the skin (m): the minimum image would miss neighbours.
pub(crate) fn check_periodic(domain: &Domain, d_max: f64, skin: f64) -> Result<(), CaseError> {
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
    Ok(())
}

/// The step policy of a case (`time_step`, s, overrides the case's), the
/// step it starts with and why; a fixed step beyond the stability bound of
/// `figures` is refused.
pub(crate) fn step_policy(
    case: &Case,
    time_step: Option<f64>,
    figures: &CaseFigures,
) -> Result<(StepPolicy, f64, String), CaseError> {
    match time_step.map(TimeStepSpec::Fixed).unwrap_or(case.file.run.time_step) {
        TimeStepSpec::Fixed(dt) => {
            if !(dt > 0.0 && dt.is_finite()) {
                return Err(CaseError::new(
                    "run.time_step",
                    format!("time step {dt} s is not positive"),
                    "give a positive step",
                ));
            }
            if dt > figures.stable_step {
                let (time, kind) = if figures.adhesive_collision_time < figures.collision_time {
                    (figures.adhesive_collision_time, "adhesive")
                } else {
                    (figures.collision_time, "Hertz")
                };
                return Err(CaseError::new(
                    "run.time_step",
                    format!(
                        "the fixed step {dt:.3e} s exceeds the stability bound {:.3e} s (a quarter of the \
                         {time:.3e} s {kind} collision time at the expected impact speed {:.3e} m/s, over \
                         {:.3} for the contacts' tangential and rolling modes)",
                        figures.stable_step, figures.impact_speed.0, figures.mode_factor
                    ),
                    format!("use time_step = \"auto\" or a step below {:.3e} s", figures.stable_step),
                ));
            }
            Ok((StepPolicy::Fixed(dt), dt, "fixed by the case".to_string()))
        }
        TimeStepSpec::Named(_) => {
            let steps = case.file.run.steps_per_collision;
            let max_step = longest_step(case.file.run.end_time);
            let dt = (figures.collision_time / steps).min(max_step);
            let reason = format!(
                "auto: collision time {:.3e} s / {steps} steps while contacts are active or imminent; \
                 free flight (exact) up to {max_step:.3e} s (the power of two of seconds that covers the run) \
                 when no gap can close",
                figures.collision_time
            );
            Ok((StepPolicy::Auto { steps_per_collision: steps, max_step }, dt, reason))
        }
    }
}

/// The longest automatic step, s: the smallest power of two of seconds not
/// shorter than the run (`end_time`, s, within the 1e-9 ... 1e9 s that
/// validation allows). The steps are this halved: a dyadic grid fixed by
/// the run's length alone, never by its outputs.
pub fn longest_step(end_time: f64) -> f64 {
    let step = 2f64.powi(end_time.log2().ceil() as i32);
    if step < end_time { 2.0 * step } else { step }
}
