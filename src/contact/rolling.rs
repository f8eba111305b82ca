//! Rolling resistance: a torque against the relative rolling of two bodies,
//! at most mu_r R* |F_n0|. Two laws, as assessed by Ai, Chen, Rotter & Ooi
//! (Powder Technol. 206, 2011, 269-282):
//! - constant torque (their model A): the full torque whenever the bodies
//!   roll; at rest it flips sign every step (a known chatter of the model);
//! - elastic-plastic spring-dashpot, EPSD (their model C, after Iwashita &
//!   Oda 1998): a rolling spring k_r = 2.25 k_n mu_r^2 R*^2 with history,
//!   capped at the full torque, plus a dashpot 2 eta_r sqrt(I_r k_r) that is
//!   off once the spring is fully mobilised (as in LIGGGHTS `epsd`).
//!
//! Only the rolling part of the relative angular velocity counts: its
//! component along the normal (twisting) is removed.

use super::SpringSlider;
use crate::geometry::Vec3;

/// The relative angular velocity `relative` (rad/s) without its component
/// along the contact normal `unit`.
#[inline(always)]
pub fn rolling_part(relative: &Vec3, unit: &Vec3) -> Vec3 {
    relative - unit * unit.dot(relative)
}

/// Constant-torque law: the torque on the first body (N m), `limit`
/// (mu_r R* |F_n0|, N m) against the rolling angular velocity `rolling`.
#[inline(always)]
pub fn constant_torque(rolling: &Vec3, limit: f64) -> Vec3 {
    let speed = rolling.norm();
    let torque = rolling * (-limit / speed);
    if speed > 0.0 { torque } else { Vec3::zeros() }
}

/// EPSD law: the torque on the first body (N m). `spring` is the stored
/// spring torque (N m), updated: turned into the contact plane at constant
/// size, advanced by -k_r times the rolling angle over `dt` (s), capped at
/// the full torque. `law` holds k_r (N m/rad), C_r (N m s/rad, against the
/// rolling velocity `damped`, rad/s) and mu_r R* |F_n0| (N m).
#[inline(always)]
pub fn epsd(spring: &mut Vec3, unit: &Vec3, rolling: &Vec3, damped: &Vec3, dt: f64, law: &SpringSlider) -> Vec3 {
    let (m, torque) = epsd_elastic(spring, unit, rolling, damped, dt, law);
    let (m, torque) = if epsd_capped(&m, law) { epsd_cap(&m, law) } else { (m, torque) };
    *spring = m;
    torque
}

/// The first part of [`epsd`]: the spring turned and advanced, and the
/// torque (spring and dashpot) while it is below the cap. Branch-free, so
/// that a batch of contacts runs it in SIMD lanes.
#[inline(always)]
pub fn epsd_elastic(
    spring: &Vec3,
    unit: &Vec3,
    rolling: &Vec3,
    damped: &Vec3,
    dt: f64,
    law: &SpringSlider,
) -> (Vec3, Vec3) {
    let size2 = spring.norm_squared();
    let projected = spring - unit * unit.dot(spring);
    let turned2 = projected.norm_squared();
    let turn = (turned2 > 0.0) & (turned2 != size2);
    let turned = projected * (size2 / turned2).sqrt();
    let m = if turn { turned } else { projected } - rolling * (law.stiffness * dt);
    (m, m - damped * law.damping)
}

/// Whether the advanced spring `m` (N m) has reached the full torque.
#[inline(always)]
pub fn epsd_capped(m: &Vec3, law: &SpringSlider) -> bool {
    m.norm_squared() >= law.limit * law.limit
}

/// The second part of [`epsd`], for a spring at the cap: the spring and the
/// torque, both the spring `m` cut to the full torque (the dashpot is off).
#[inline(always)]
pub fn epsd_cap(m: &Vec3, law: &SpringSlider) -> (Vec3, Vec3) {
    let magnitude2 = m.norm_squared();
    let capped = m * if magnitude2 > 0.0 { law.limit / magnitude2.sqrt() } else { 0.0 };
    (capped, capped)
}

/// The EPSD spring torque `spring` (N m) of a contact whose rolling
/// stiffness went from `previous_stiffness` to `stiffness` (N m/rad) as its
/// contact radius changed, and the energy that the change took from it (J,
/// never negative): growing, the torque is kept; shrinking, the rolling
/// angle, so the torque falls with the stiffness (the tangential spring's
/// rule, [`super::tangential::rescale`]).
#[inline(always)]
pub fn rescale(spring: &Vec3, previous_stiffness: f64, stiffness: f64) -> (Vec3, f64) {
    let scale = if stiffness < previous_stiffness { stiffness / previous_stiffness } else { 1.0 };
    let scaled = spring * scale;
    (scaled, stored(spring, previous_stiffness) - stored(&scaled, stiffness))
}

/// Energy stored in an EPSD spring of torque `spring` (N m) and stiffness
/// `stiffness` (N m/rad), J (zero without stiffness).
#[inline(always)]
pub fn stored(spring: &Vec3, stiffness: f64) -> f64 {
    let energy = 0.5 * spring.norm_squared() / stiffness;
    if stiffness > 0.0 { energy } else { 0.0 }
}

/// The EPSD rolling stiffness 2.25 k_n mu_r^2 R*^2 (N m/rad) for normal
/// stiffness `normal_stiffness` (N/m).
#[inline(always)]
pub fn epsd_stiffness(normal_stiffness: f64, mu_r: f64, reduced_radius: f64) -> f64 {
    2.25 * normal_stiffness * (mu_r * reduced_radius).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The EPSD spring winds up linearly, then holds the full torque; the
    /// constant-torque law gives the full torque at once.
    #[test]
    fn epsd_spring_caps_at_the_full_torque() {
        let unit = Vec3::z();
        let rolling = Vec3::new(0.0, 1.0, 0.0);
        let mut spring = Vec3::zeros();
        let law = SpringSlider { stiffness: 10.0, damping: 0.0, limit: 1.0 };
        let t = epsd(&mut spring, &unit, &rolling, &Vec3::zeros(), 1e-3, &law);
        assert!((t.y + 1e-2).abs() < 1e-15);
        for _ in 0..200 {
            epsd(&mut spring, &unit, &rolling, &Vec3::zeros(), 1e-3, &law);
        }
        assert!((spring.y + 1.0).abs() < 1e-12);
        assert!((constant_torque(&rolling, 1.0).y + 1.0).abs() < 1e-15);
    }
}
