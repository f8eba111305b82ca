//! Normal contact laws: Hertz, and Hertz with adhesion (DMT, JKR), each a
//! type that owns its force, contact radius, holding test, separation
//! distance and stored energy. The case chooses one (`contact.adhesion`);
//! [`with_normal_law!`] turns that choice into the type once, and the force
//! loop is compiled for it, so a law's tests cost nothing in the others.
//!
//! Hertz is the base of every law: its functions are re-exported here.
//! The friction and rolling limits of the adhesive laws use
//! |F_ne + 2 F_pulloff|, the adhesion-corrected load (Thornton 1991;
//! LAMMPS `pair granular`).

pub mod dmt;
pub mod hertz;
pub mod jkr;

pub use dmt::Dmt;
pub use hertz::*;
pub use jkr::Jkr;

/// What a normal law reads of a pair (or a sphere and a wall).
#[derive(Debug, Clone, Copy)]
pub struct PairSurface {
    /// Pair modulus E, Pa.
    pub modulus: f64,
    /// R*, m.
    pub reduced_radius: f64,
    /// Work of adhesion w, J/m^2.
    pub work: f64,
}

/// One contact as the batched loop's normal law sees it.
#[derive(Debug, Clone, Copy)]
pub struct Lane {
    /// Overlap h, m (negative for a JKR contact held apart).
    pub overlap: f64,
    /// sqrt(max(h, 0)), m^1/2.
    pub sqrt_overlap: f64,
    /// R*, m.
    pub reduced_radius: f64,
    /// sqrt(R*), m^1/2.
    pub sqrt_radius: f64,
    /// Pair modulus E, Pa.
    pub modulus: f64,
    /// Hertz stiffness K = E sqrt(R*), N/m^1.5.
    pub stiffness: f64,
    /// Work of adhesion w, J/m^2.
    pub work: f64,
    /// JKR: sqrt of the contact radius solved for this step, m^1/2.
    pub root: f64,
    /// JKR: 1 / R*, 1/m.
    pub inv_radius: f64,
    /// JKR: the pair's constant b of [`jkr::JkrConstants`].
    pub jkr_b: f64,
}

/// A normal contact law.
pub trait NormalLaw: Send + Sync + 'static {
    /// How `sedem check` names the law beyond Hertz (None: Hertz alone).
    const NAME: Option<&'static str>;
    /// Whether the law pulls: its force may be negative, and the friction
    /// limits use the adhesion-corrected load.
    const ADHESIVE: bool;
    /// Whether a made contact holds apart (at a negative overlap): its
    /// contact radius is then solved and carried, the dashpot acts while it
    /// holds, and the step control sees the contact's stiffness at touching.
    const HOLDS_APART: bool;

    /// The elastic normal force (N, positive: repulsive), the contact
    /// radius a (m) and the pull-off force (N) of a holding contact.
    fn lane(c: &Lane) -> (f64, f64, f64);

    /// Whether a contact at overlap `h` (m) holds; `continuing`: it held at
    /// the previous evaluation. A law whose contacts are made or broken
    /// with a jump books the jump's energy (J) in `dissipated`.
    #[inline(always)]
    fn holds(h: f64, continuing: bool, pair: impl Fn() -> PairSurface, dissipated: &mut f64) -> bool {
        let _ = (continuing, pair, dissipated);
        h > 0.0
    }

    /// How far apart (m, a positive gap) a made contact of `pair` holds.
    fn separation_distance(pair: &PairSurface) -> f64 {
        let _ = pair;
        0.0
    }

    /// The energy stored (J) and the normal force (N) of a holding contact
    /// of `pair` at overlap `h` (m), and its contact radius (m) where the
    /// law solves it rather than taking sqrt(R* h); `contact_root` is the
    /// contact's carried sqrt(a), where it has history.
    fn stored(pair: &PairSurface, h: f64, contact_root: Option<f64>) -> (f64, f64, Option<f64>);

    /// Duration (s) of an undamped impact of `pair` between bodies of
    /// reduced mass `reduced_mass` (kg) closing at `speed` (m/s), drawn in
    /// by the law's pull (infinite for a law without pull: Hertz's own
    /// collision time then rules).
    fn adhesive_collision_time(pair: &PairSurface, reduced_mass: f64, speed: f64) -> f64 {
        let _ = (pair, reduced_mass, speed);
        f64::INFINITY
    }
}

/// Evaluates `$body` with `$law` the type of the normal law that the
/// case's `contact.adhesion` (`$choice`, a [`crate::case::AdhesionLaw`])
/// names: the one place a new law is added to the dispatch.
macro_rules! with_normal_law {
    ($choice:expr, $law:ident => $body:expr) => {
        match $choice {
            crate::case::AdhesionLaw::Off => {
                type $law = crate::contact::normal::Hertz;
                $body
            }
            crate::case::AdhesionLaw::Dmt => {
                type $law = crate::contact::normal::Dmt;
                $body
            }
            crate::case::AdhesionLaw::Jkr => {
                type $law = crate::contact::normal::Jkr;
                $body
            }
        }
    };
}
pub(crate) use with_normal_law;

/// The root of `f` above `low`, where `f` rises from below zero through
/// it, by bisection from a bracket found by doubling from `start` (> 0).
pub(crate) fn rising_root(f: impl Fn(f64) -> f64, low: f64, start: f64) -> f64 {
    let (mut lo, mut hi) = (low, start.max(low));
    if !(hi > 0.0 && hi.is_finite()) {
        return hi;
    }
    while f(hi) <= 0.0 && hi.is_finite() {
        (lo, hi) = (hi, 2.0 * hi);
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 { hi = mid } else { lo = mid }
    }
    hi
}
