//! Sliding friction: a tangential spring with history, limited by Coulomb.
//!
//! The spring is Cundall & Strack's (Geotechnique 29, 1979, 47-65): the
//! tangential displacement of the contact point accumulates while the
//! contact lasts, is turned with the contact plane, and slips when the
//! spring force would exceed mu_s |F_n0|. Its stiffness is Mindlin's no-slip
//! value (J. Appl. Mech. 16, 1949, 259-268) k_t = 8 G* a, which for like
//! materials is k_t = 2 (1 - nu) / (2 - nu) k_n with k_n = 2 E* a the
//! normal contact stiffness and a the contact radius (in the paper's
//! modulus, k_n = 1.5 E a). This is LAMMPS's `tangential mindlin` law.

use super::SpringSlider;
use crate::geometry::Vec3;

/// Mindlin's ratio k_t / k_n = 2 (1 - nu) / (2 - nu) for Poisson ratio `nu`.
pub fn stiffness_ratio(nu: f64) -> f64 {
    2.0 * (1.0 - nu) / (2.0 - nu)
}

/// The tangential force on the first body (N) of a contact with unit normal
/// `unit` (pointing to the first body). `spring` is the stored displacement
/// (m), updated here: turned into the current tangent plane at constant
/// length, advanced by the tangential slip velocity `slip` (m/s) over `dt`
/// (s), and shortened to the Coulomb limit when the contact slides.
/// `law` holds k_t (N/m), eta_t (N s/m, against the tangential velocity
/// `damped`, m/s, while the contact sticks) and mu_s |F_n0| (N).
#[inline(always)]
pub fn force(spring: &mut Vec3, unit: &Vec3, slip: &Vec3, damped: &Vec3, dt: f64, law: &SpringSlider) -> Vec3 {
    let (s, f) = stick(spring, unit, slip, damped, dt, law);
    let (s, f) = if slides(&f, law) { slide(&f, law) } else { (s, f) };
    *spring = s;
    f
}

/// The first part of [`force`]: the spring turned and advanced, and the
/// force as if the contact sticks. Branch-free, so that a batch of contacts
/// runs it in SIMD lanes.
#[inline(always)]
pub fn stick(spring: &Vec3, unit: &Vec3, slip: &Vec3, damped: &Vec3, dt: f64, law: &SpringSlider) -> (Vec3, Vec3) {
    let length2 = spring.norm_squared();
    let projected = spring - unit * unit.dot(spring);
    let turned2 = projected.norm_squared();
    let turn = (turned2 > 0.0) & (turned2 != length2);
    let turned = projected * (length2 / turned2).sqrt();
    let s = if turn { turned } else { projected } + slip * dt;
    (s, -(s * law.stiffness) - damped * law.damping)
}

/// The spring `spring` (m) of a contact whose stiffness went from
/// `previous_stiffness` to `stiffness` (N/m) as its contact radius changed,
/// and the elastic energy that the change took from it (J, never negative).
/// Growing, the contact keeps its force (the displacement shrinks by the
/// stiffness ratio); shrinking, it keeps its displacement, so the force
/// falls with the radius, as Mindlin & Deresiewicz's unloading does
/// (J. Appl. Mech. 20, 1953, 327-344). A total-displacement spring kept
/// unscaled would store more energy as the contact grows, without any work
/// done on it.
#[inline(always)]
pub fn rescale(spring: &Vec3, previous_stiffness: f64, stiffness: f64) -> (Vec3, f64) {
    let scale = if stiffness > previous_stiffness { previous_stiffness / stiffness } else { 1.0 };
    let scaled = spring * scale;
    let lost = 0.5 * (previous_stiffness * spring.norm_squared() - stiffness * scaled.norm_squared());
    (scaled, lost)
}

/// Energy stored in the spring `spring` (m) of stiffness `stiffness`
/// (N/m), J.
#[inline(always)]
pub fn stored(spring: &Vec3, stiffness: f64) -> f64 {
    0.5 * stiffness * spring.norm_squared()
}

/// Whether the sticking force `f` (N) exceeds the Coulomb limit.
#[inline(always)]
pub fn slides(f: &Vec3, law: &SpringSlider) -> bool {
    f.norm_squared() > law.limit * law.limit
}

/// The second part of [`force`], for a contact that slides: the spring and
/// force from the sticking force `f` (N) cut to the limit.
///
/// The spring carries the slider's force and the dashpot idles, so the
/// spring never points against the slip (were it to keep -(f + damping) / k,
/// a stiffening contact would turn the dashpot's share into a force along
/// the slip).
#[inline(always)]
pub fn slide(f: &Vec3, law: &SpringSlider) -> (Vec3, Vec3) {
    let sliding = f * (law.limit / f.norm_squared().sqrt());
    let spring = if law.stiffness > 0.0 { -sliding / law.stiffness } else { Vec3::zeros() };
    (spring, sliding)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mindlin's k_t = 8 G* a against k_n = 2 E* a for like materials of
    /// Young's modulus Y and Poisson ratio nu: G* = G / (2 (2 - nu)) with
    /// G = Y / (2 (1 + nu)), E* = Y / (2 (1 - nu^2)).
    #[test]
    fn ratio_matches_mindlin_from_the_moduli() {
        for nu in [0.0, 0.22, 0.3, 0.5] {
            let y = 70e9;
            let g_star = y / (2.0 * (1.0 + nu)) / (2.0 * (2.0 - nu));
            let e_star = y / (2.0 * (1.0 - nu * nu));
            assert!((stiffness_ratio(nu) - 8.0 * g_star / (2.0 * e_star)).abs() < 1e-14);
        }
    }

    /// A spring loaded past the limit slides: the force equals the limit and
    /// points against the slip; the kept spring reproduces that force.
    #[test]
    fn spring_slides_at_the_coulomb_limit() {
        let unit = Vec3::z();
        let mut spring = Vec3::zeros();
        let slip = Vec3::new(1.0, 0.0, 0.0);
        let law = SpringSlider { stiffness: 1e4, damping: 0.0, limit: 2.0 };
        let f = force(&mut spring, &unit, &slip, &Vec3::zeros(), 1e-3, &law);
        assert!((f.norm() - 2.0).abs() < 1e-12 && f.x < 0.0);
        assert!((-(spring * 1e4) - f).norm() < 1e-12);
    }
}
