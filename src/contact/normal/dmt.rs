//! DMT adhesion (Derjaguin, Muller & Toporov, J. Colloid Interface Sci.
//! 53, 1975, 314-326): the Hertz force less a constant pull 2 pi w R* while
//! the bodies overlap, with w the work of adhesion (J/m^2; w = 2 gamma for
//! like surfaces of surface energy gamma); the pull-off force is 2 pi w R*.

use super::{Lane, NormalLaw, PairSurface, hertz, rising_root};
use std::f64::consts::PI;

/// DMT pull-off force 2 pi w R* (N).
#[inline(always)]
pub fn pull_off(work: f64, reduced_radius: f64) -> f64 {
    2.0 * PI * work * reduced_radius
}

/// DMT: largest overlap (m) of an undamped impact at closing speed `speed`
/// (m/s) between bodies of reduced mass `reduced_mass` (kg), with Hertz
/// stiffness K = `stiffness` (N/m^1.5) and constant pull `pull` (N) while
/// they overlap: the root of 2/5 K h^(5/2) - pull h = 1/2 m* v^2 past the
/// minimum of the left side. The pull draws the bodies in beyond Hertz's
/// peak, so the contact gets stiffer than the impact speed alone says.
pub fn peak_overlap(stiffness: f64, pull: f64, reduced_mass: f64, speed: f64) -> f64 {
    let kinetic = 0.5 * reduced_mass * speed * speed;
    let excess = |h: f64| 0.4 * stiffness * h * h * h.sqrt() - pull * h - kinetic;
    let minimum = (pull / stiffness).powf(2.0 / 3.0);
    let floor = minimum.max(hertz::peak_overlap(stiffness, reduced_mass, speed));
    rising_root(excess, minimum, floor)
}

/// The DMT law: Hertz less the constant pull 2 pi w R* while the bodies
/// overlap.
#[derive(Debug, Clone, Copy)]
pub struct Dmt;

impl NormalLaw for Dmt {
    const NAME: Option<&'static str> = Some("DMT adhesion");
    const ADHESIVE: bool = true;
    const HOLDS_APART: bool = false;

    #[inline(always)]
    fn lane(c: &Lane) -> (f64, f64, f64) {
        let pull = pull_off(c.work, c.reduced_radius);
        (hertz::force(c.stiffness, c.overlap, c.sqrt_overlap) - pull, c.sqrt_radius * c.sqrt_overlap, pull)
    }

    fn stored(pair: &PairSurface, h: f64, _contact_root: Option<f64>) -> (f64, f64, Option<f64>) {
        let stiffness = hertz::stiffness(pair.modulus, pair.reduced_radius);
        let h_plus = h.max(0.0);
        let pull = pull_off(pair.work, pair.reduced_radius);
        let hertz = hertz::force(stiffness, h_plus, h_plus.sqrt());
        (hertz::energy(stiffness, h_plus) - pull * h_plus, hertz - pull, None)
    }

    fn adhesive_collision_time(pair: &PairSurface, reduced_mass: f64, speed: f64) -> f64 {
        let stiffness = hertz::stiffness(pair.modulus, pair.reduced_radius);
        let pull = pull_off(pair.work, pair.reduced_radius);
        let peak = peak_overlap(stiffness, pull, reduced_mass, speed);
        let equivalent_speed = (0.8 * stiffness * peak * peak * peak.sqrt() / reduced_mass).sqrt();
        hertz::collision_time(stiffness, reduced_mass, equivalent_speed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The DMT peak balances the impact's energy (to 1e-12 of the larger of
    /// the kinetic energy and the pull's work, the terms that cancel).
    /// Without pull it is Hertz's peak; at zero speed it is the root of
    /// 2/5 K h^(3/2) = pull, (5 pull / 2K)^(2/3).
    #[test]
    fn dmt_peak_overlap_balances_the_impact_energy() {
        let (stiffness, mass) = (2.2e8, 6.5e-13);
        let pull = pull_off(1e-2, 2.5e-6);
        for speed in [1e-5, 1.4e-4, 1e-2] {
            let h = peak_overlap(stiffness, pull, mass, speed);
            let kinetic = 0.5 * mass * speed * speed;
            let balance = 0.4 * stiffness * h.powf(2.5) - pull * h - kinetic;
            let scale = kinetic.max(pull * h);
            assert!(balance.abs() < 1e-12 * scale, "v = {speed:e}: off by {balance:e} J of {scale:e} J");
            let hertz = hertz::peak_overlap(stiffness, mass, speed);
            assert!(h > hertz);
            let without = peak_overlap(stiffness, 0.0, mass, speed);
            assert!((without / hertz - 1.0).abs() < 1e-12, "v = {speed:e}");
        }
        let at_rest = peak_overlap(stiffness, pull, mass, 0.0);
        assert!((at_rest / (2.5 * pull / stiffness).powf(2.0 / 3.0) - 1.0).abs() < 1e-12);
    }
}
