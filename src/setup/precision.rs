//! Whether a case's centres need a low-order part.
//!
//! A plain double centre is off by up to half an ulp of its coordinate, so
//! an overlap computed from two of them by up to an ulp. The smallest overlap that
//! a case holds for long is a sphere resting under its own buoyant weight W
//! on the stiffest contact, h = (W / (E sqrt(R*)))^(2/3) at the largest
//! modulus, R* = r on a wall (r/2 where the box has none), the least over
//! the mobile spheres and the feed's smallest. It is a typical value, not a
//! bound: contacts inside a packing, or in a bed the flow carries, hold
//! less. Where an ulp of the largest coordinate in the box is at most 1e-9
//! of that overlap, plain doubles resolve it as well as the
//! verification asks of any overlap, and the low-order part is dead weight
//! (24 B per particle, read and written every step). Elsewhere (the paper's
//! column: overlaps of 1e-11 m at coordinates of 1 mm) the centres are
//! summed compensated, as they are where no sphere rests under a weight.

use crate::case::{Case, PositionPrecision};
use crate::contact::ContactModel;
use crate::contact::normal;
use crate::integrate::BodyForces;
use crate::particles::Particles;
use crate::walls::Domain;

/// Finest share of the smallest static overlap that rounding a centre may
/// take with plain doubles.
pub const PLAIN_RESOLUTION: f64 = 1e-9;

/// The centres' precision for a run and why.
#[derive(Debug, Clone, PartialEq)]
pub struct CentrePrecision {
    /// Whether the centres carry a low-order part.
    pub compensated: bool,
    /// Smallest static overlap, m (zero where no sphere rests under a weight).
    pub smallest_overlap: f64,
    /// An ulp of the largest coordinate in the box, m: the most that the
    /// rounding of two plain centres puts into an overlap.
    pub rounding: f64,
    /// Why, in words (what `sedem check` prints).
    pub reason: String,
}

/// Half the spacing of doubles at `x`, m.
fn half_ulp(x: f64) -> f64 {
    let x = x.abs();
    if x == 0.0 { 0.0 } else { 0.5 * (f64::from_bits(x.to_bits() + 1) - x) }
}

/// Decides `run.position_precision` for the particles at the start and the
/// feed's smallest sphere.
pub(crate) fn centre_precision(
    case: &Case,
    p: &Particles,
    body: &BodyForces,
    contact: &ContactModel,
    domain: &Domain,
) -> CentrePrecision {
    let largest = (0..3).map(|a| domain.min[a].abs().max(domain.max[a].abs())).fold(0.0f64, f64::max);
    let rounding = 2.0 * half_ulp(largest);
    let modulus = contact.table.max_modulus();
    // A sphere rests on a wall (R* = r) more stiffly than on its like
    // (R* = r/2): its overlap there is the smaller.
    let reduced = |r: f64| if domain.walls.is_empty() { 0.5 * r } else { r };
    let overlap = |r: f64, weight: f64| {
        let k = normal::stiffness(modulus, reduced(r));
        if k > 0.0 { (weight / k).powf(2.0 / 3.0) } else { 0.0 }
    };
    // The mobile spheres at the start (fixed ones carry no weight of their
    // own) and the feed's smallest.
    let weight = |mass: f64, material: usize| mass * body.gravity[material].norm();
    let mut smallest_overlap = (0..p.len())
        .filter(|&k| p.inv_mass[k] > 0.0)
        .map(|k| overlap(p.radius[k], weight(p.mass[k], p.material[k] as usize)))
        .fold(f64::INFINITY, f64::min);
    if let Some(feed) = &case.file.feed
        && let Some(m) = case.material_index(&feed.material)
    {
        let r = 0.5 * feed.size.smallest();
        let mass = case.file.material[m].density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        smallest_overlap = smallest_overlap.min(overlap(r, weight(mass, m)));
    }
    if !smallest_overlap.is_finite() {
        smallest_overlap = 0.0;
    }
    let resolved = smallest_overlap > 0.0 && rounding <= PLAIN_RESOLUTION * smallest_overlap;
    let figures = format!(
        "an ulp of the largest coordinate (an overlap's rounding), {rounding:.2e} m, against {PLAIN_RESOLUTION:e} \
         of the smallest static overlap, {smallest_overlap:.2e} m"
    );
    let (compensated, reason) = match case.file.run.position_precision {
        PositionPrecision::Compensated => (true, "compensated, high + low part (run.position_precision)".to_string()),
        PositionPrecision::Plain => (false, "plain doubles (run.position_precision)".to_string()),
        PositionPrecision::Auto if resolved => (false, format!("plain doubles: {figures}")),
        PositionPrecision::Auto => (true, format!("compensated, high + low part: {figures}")),
    };
    CentrePrecision { compensated, smallest_overlap, rounding, reason }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn half_ulp_is_half_the_spacing_of_doubles() {
        assert_eq!(half_ulp(1.0), f64::EPSILON / 2.0);
        assert_eq!(half_ulp(-1.5e-3), half_ulp(1.5e-3));
        assert_eq!(half_ulp(0.0), 0.0);
    }
}
