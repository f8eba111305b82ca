//! Normal damping laws. A law is a small type; the force loop is generic
//! over it, so the undamped case compiles to a loop without damping code.

/// A normal damping law.
pub trait NormalDamping: Sync {
    /// Whether the law needs the normal relative velocity.
    const ACTIVE: bool;
    /// Damping force (N, positive = repulsive) for a contact of stiffness
    /// K (N/m^1.5), reduced mass m* (kg), sqrt of the overlap (m^0.5),
    /// approach speed v_n (m/s, positive when closing) and pair coefficient.
    fn force(coefficient: f64, stiffness: f64, reduced_mass: f64, sqrt_overlap: f64, approach_speed: f64) -> f64;
    /// The dashpot (N s/m) of that force: force = dashpot * v_n, equal to
    /// it but for rounding.
    fn coefficient(coefficient: f64, stiffness: f64, reduced_mass: f64, sqrt_overlap: f64) -> f64;
}

/// No damping: the paper's case, where only Stokes drag dissipates.
pub struct Undamped;

impl NormalDamping for Undamped {
    const ACTIVE: bool = false;
    #[inline(always)]
    fn force(_: f64, _: f64, _: f64, _: f64, _: f64) -> f64 {
        0.0
    }
    #[inline(always)]
    fn coefficient(_: f64, _: f64, _: f64, _: f64) -> f64 {
        0.0
    }
}

/// Viscoelastic damping of Tsuji, Tanaka & Ishida (Powder Technol. 71, 1992,
/// 239–250): F_d = alpha sqrt(m* K) h^(1/4) v_n. With the Hertz spring the
/// restitution depends on alpha alone, not on impact speed; sedem computes
/// alpha from the case's restitution by [`alpha_for_restitution`] instead of
/// Tsuji's fitted table, so the requested restitution is met exactly. The
/// total normal force is not allowed to become attractive.
pub struct Viscoelastic;

impl NormalDamping for Viscoelastic {
    const ACTIVE: bool = true;
    #[inline(always)]
    fn force(alpha: f64, stiffness: f64, reduced_mass: f64, sqrt_overlap: f64, approach_speed: f64) -> f64 {
        alpha * (reduced_mass * stiffness).sqrt() * sqrt_overlap.sqrt() * approach_speed
    }
    #[inline(always)]
    fn coefficient(alpha: f64, stiffness: f64, reduced_mass: f64, sqrt_overlap: f64) -> f64 {
        // One square root, not two as in `force`: the batched full loop,
        // which alone calls this, is bound by the vector units' square
        // roots, while the one-contact loop's two run side by side.
        alpha * (reduced_mass * stiffness * sqrt_overlap).sqrt()
    }
}

/// Restitution of the dimensionless impact x'' = -x^(3/2) - alpha x^(1/4) x',
/// x(0) = 0, x'(0) = 1 (RK4), with the total force clamped at zero as the
/// force loop does, or not (`clamped = false`, Tsuji's original form).
pub fn restitution_for_alpha(alpha: f64, clamped: bool) -> f64 {
    let accel = |x: f64, v: f64| {
        let x = x.max(0.0);
        let f = x * x.sqrt() + alpha * x.sqrt().sqrt() * v;
        if clamped { -f.max(0.0) } else { -f }
    };
    let h = 2e-5;
    let (mut x, mut v) = (0.0f64, 1.0f64);
    loop {
        let (k1x, k1v) = (v, accel(x, v));
        let (k2x, k2v) = (v + 0.5 * h * k1v, accel(x + 0.5 * h * k1x, v + 0.5 * h * k1v));
        let (k3x, k3v) = (v + 0.5 * h * k2v, accel(x + 0.5 * h * k2x, v + 0.5 * h * k2v));
        let (k4x, k4v) = (v + h * k3v, accel(x + h * k3x, v + h * k3v));
        x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x);
        v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        // Separated: back at zero overlap, or the clamped force left the
        // particle coasting out with constant speed.
        if x <= 0.0 || (clamped && v < 0.0 && accel(x, v) == 0.0) {
            return -v;
        }
    }
}

/// The Tsuji coefficient alpha that gives restitution `e` in (0, 1]
/// (bisection on the monotone [`restitution_for_alpha`]).
pub fn alpha_for_restitution(e: f64) -> f64 {
    if e >= 1.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    while restitution_for_alpha(hi, true) > e {
        hi *= 2.0;
    }
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if restitution_for_alpha(mid, true) > e { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undamped_dimensionless_impact_is_elastic() {
        assert!((restitution_for_alpha(0.0, true) - 1.0).abs() < 1e-6);
    }

    /// Independent source: Tsuji et al.'s fit (as in LAMMPS `damping tsuji`)
    /// alpha_T = 1.2728 - 4.2783 e + 11.087 e^2 - 22.348 e^3 + 27.467 e^4
    /// \- 18.022 e^5 + 4.8218 e^6, written with the particle mass m = 2 m* of
    /// equal spheres, i.e. alpha = sqrt(2) alpha_T here, without the clamp.
    /// Our dimensionless impact must give back e within 1 % (the fit's
    /// accuracy) over e in [0.3, 0.9].
    #[test]
    fn unclamped_impact_reproduces_the_tsuji_fit() {
        for e in [0.3f64, 0.5, 0.7, 0.9] {
            let fit = 1.2728 - 4.2783 * e + 11.087 * e.powi(2) - 22.348 * e.powi(3) + 27.467 * e.powi(4)
                - 18.022 * e.powi(5)
                + 4.8218 * e.powi(6);
            let got = restitution_for_alpha(2f64.sqrt() * fit, false);
            assert!((got / e - 1.0).abs() < 0.01, "e = {e}: got {got}");
        }
    }
}
