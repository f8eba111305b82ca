//! Hertz normal contact in the paper's convention.
//!
//! F = E sqrt(R*) h^(3/2) (Dyachenko 2012, eq. for f_elastic; Landau &
//! Lifshitz, Theory of Elasticity, sec. 9), with h the overlap and
//! R* = r_i r_j / (r_i + r_j), or R* = r against a wall. E is the effective
//! modulus of the case file; the textbook form F = 4/3 E* sqrt(R*) h^(3/2)
//! has E = 4/3 E*, E* = [(1 - nu_i^2)/E_i + (1 - nu_j^2)/E_j]^-1.

use super::{Lane, NormalLaw, PairSurface};

/// The Hertz law alone.
#[derive(Debug, Clone, Copy)]
pub struct Hertz;

impl NormalLaw for Hertz {
    const NAME: Option<&'static str> = None;
    const ADHESIVE: bool = false;
    const HOLDS_APART: bool = false;

    #[inline(always)]
    fn lane(c: &Lane) -> (f64, f64, f64) {
        (force(c.stiffness, c.overlap, c.sqrt_overlap), c.sqrt_radius * c.sqrt_overlap, 0.0)
    }

    fn stored(pair: &PairSurface, h: f64, _contact_root: Option<f64>) -> (f64, f64, Option<f64>) {
        let stiffness = stiffness(pair.modulus, pair.reduced_radius);
        let h_plus = h.max(0.0);
        (energy(stiffness, h_plus), force(stiffness, h_plus, h_plus.sqrt()), None)
    }
}

/// Dimensionless Hertz collision-time factor: t_c = 2.9432 h_max / v, with
/// 2.9432 = 2 B(2/5, 1/2) / (5/2) (time in contact of an undamped impact).
pub const COLLISION_TIME_FACTOR: f64 = 2.943_21;

/// Contact stiffness K = E sqrt(R*), N/m^(3/2).
#[inline(always)]
pub fn stiffness(modulus: f64, reduced_radius: f64) -> f64 {
    modulus * reduced_radius.sqrt()
}

/// Elastic force K h^(3/2), N, given h (m) and sqrt(h).
#[inline(always)]
pub fn force(stiffness: f64, overlap: f64, sqrt_overlap: f64) -> f64 {
    stiffness * overlap * sqrt_overlap
}

/// Elastic energy 2/5 K h^(5/2), J.
#[inline(always)]
pub fn energy(stiffness: f64, overlap: f64) -> f64 {
    0.4 * stiffness * overlap * overlap * overlap.sqrt()
}

/// Overlap (m) at which the contact carries `load` (N): (load / K)^(2/3).
pub fn equilibrium_overlap(stiffness: f64, load: f64) -> f64 {
    (load / stiffness).powf(2.0 / 3.0)
}

/// Largest overlap (m) of an undamped impact at closing speed `speed` (m/s)
/// between bodies of reduced mass `reduced_mass` (kg): (5 m* v^2 / 4K)^(2/5).
pub fn peak_overlap(stiffness: f64, reduced_mass: f64, speed: f64) -> f64 {
    (1.25 * reduced_mass * speed * speed / stiffness).powf(0.4)
}

/// Duration (s) of an undamped Hertz impact at closing speed `speed` (m/s).
pub fn collision_time(stiffness: f64, reduced_mass: f64, speed: f64) -> f64 {
    COLLISION_TIME_FACTOR * peak_overlap(stiffness, reduced_mass, speed) / speed
}

/// The factor c in t_c = c q^(-1/5), with q = (K/m*)^2 v the "impact
/// measure": c = 2.9432 (5/4)^(2/5).
pub fn measure_time_factor() -> f64 {
    COLLISION_TIME_FACTOR * 1.25f64.powf(0.4)
}

/// The squared impact measure q^2 whose collision time equals the half
/// period pi sqrt(m* / k) of a linear spring of stiffness `stiffness` (N/m)
/// between bodies of reduced mass 1 / `inv_reduced_mass` (kg): how the step
/// control sees a contact whose stiffness is not Hertz's at its overlap
/// (a JKR contact is stiff already at zero overlap).
pub fn linear_measure(stiffness: f64, inv_reduced_mass: f64) -> f64 {
    (measure_time_factor() / std::f64::consts::PI).powi(10) * (stiffness * inv_reduced_mass).powi(5)
}

/// Collision time (s) from the impact measure q = (K/m*)^2 v (t_c is a
/// decreasing function of q alone).
pub fn collision_time_from_measure(q: f64) -> f64 {
    measure_time_factor() * q.powf(-0.2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The factor is 2 * integral_0^1 (1 - x^(5/2))^(-1/2) dx; check it by
    /// quadrature (substitution x = 1 - s^2 removes the end singularity).
    #[test]
    fn collision_time_factor_is_the_hertz_integral() {
        let n = 200_000;
        let mut sum = 0.0;
        for k in 0..n {
            let s = (k as f64 + 0.5) / n as f64;
            let x: f64 = 1.0 - s * s;
            sum += 2.0 * s / (1.0 - x.powf(2.5)).sqrt() / n as f64;
        }
        assert!((2.0 * sum - COLLISION_TIME_FACTOR).abs() < 1e-4, "{}", 2.0 * sum);
    }

    /// A linear spring's measure maps back to its half period.
    #[test]
    fn linear_measure_gives_the_half_period() {
        let (k, inv_m): (f64, f64) = (30.0, 6.0e9);
        let t = collision_time_from_measure(linear_measure(k, inv_m).sqrt());
        assert!((t / (std::f64::consts::PI / (k * inv_m).sqrt()) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn measure_form_matches_direct_form() {
        let (k, m, v): (f64, f64, f64) = (3.5e8, 6.5e-10, 0.0136);
        let q = (k / m).powi(2) * v;
        let a = collision_time(k, m, v);
        let b = collision_time_from_measure(q);
        assert!((a - b).abs() < 1e-12 * a);
    }
}
