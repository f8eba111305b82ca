//! JKR adhesion (Johnson, Kendall & Roberts, Proc. R. Soc. A 324, 1971,
//! 301-313): with E* = 3E/4 (the paper's modulus E), contact radius a and
//! overlap delta = a^2 / R* - sqrt(2 pi w a / E*), the force is
//! F = 4 E* a^3 / (3 R*) - sqrt(8 pi w E* a^3). The pull-off force is
//! 3/2 pi w R*; a contact, once made at delta = 0, holds down to the
//! negative overlap delta_c = -a0^2 / (2 6^(1/3) R*), a0^3 = 9 pi w R*^2 / (2 E*).
//! LAMMPS's `jkr` normal law has the same force; it breaks a contact at
//! the pull-off force, where sedem holds it to delta_c.

use super::{Lane, NormalLaw, PairSurface, rising_root};
use std::f64::consts::PI;

/// JKR pull-off force 3/2 pi w R* (N).
#[inline(always)]
pub fn pull_off(work: f64, reduced_radius: f64) -> f64 {
    1.5 * PI * work * reduced_radius
}

/// The constants of a JKR pair law with modulus E and work w:
/// c = sqrt(8 pi w / (3 E)) (m^1/2) and b = sqrt(6 pi w E) (N / m^1.5).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JkrConstants {
    /// sqrt(2 pi w / E*), m^(1/2).
    pub c: f64,
    /// sqrt(8 pi w E*), N / m^(3/2).
    pub b: f64,
}

/// sqrt(a) (m^1/2) at overlap `h` (m) with 1 / R* = `inv_radius` (1/m) and
/// `c` of [`JkrConstants`]: Newton on s^4 / R - c s - h = 0 from
/// [`newton_start`]`(guess)`, by [`newton_step`] until it converges.
#[inline(always)]
pub fn root_of_radius(h: f64, inv_radius: f64, c: f64, guess: f64) -> f64 {
    let mut s = newton_start(h, inv_radius, c, guess);
    for _ in 0..NEWTON_ITERATIONS {
        let converged;
        (s, converged) = newton_step(s, h, inv_radius, c);
        if converged {
            break;
        }
    }
    s
}

/// Most Newton steps [`root_of_radius`] takes.
pub const NEWTON_ITERATIONS: usize = 60;

/// The Newton start for [`root_of_radius`]: `guess` (a nearby root such as
/// the last step's; 0: none) if it lies on the stable branch, else a start
/// above the root. The function is convex, so from above the iterates fall
/// monotonically onto the root, and from below the first overshoots above it.
#[inline(always)]
pub fn newton_start(h: f64, inv_radius: f64, c: f64, guess: f64) -> f64 {
    if usable_guess(guess, inv_radius, c) { guess } else { fresh_start(h, inv_radius, c) }
}

/// Whether `guess` lies on the stable branch, so [`newton_start`] keeps it.
#[inline(always)]
pub fn usable_guess(guess: f64, inv_radius: f64, c: f64) -> bool {
    // `&`, not `&&`: no branch, so that a batch tests its lanes at once.
    (guess > 0.0) & (4.0 * guess * guess * guess * inv_radius > c)
}

/// [`newton_start`] without a usable guess: a start above the root.
#[inline(always)]
pub fn fresh_start(h: f64, inv_radius: f64, c: f64) -> f64 {
    (2.0 * h.abs() / inv_radius).sqrt().sqrt() + (2.0 * c / inv_radius).cbrt()
}

/// One Newton step from `s` for [`root_of_radius`]: the next iterate and
/// whether it has converged. Quadratic convergence: a step below 1e-8 of s
/// leaves an error near 1e-16.
#[inline(always)]
pub fn newton_step(s: f64, h: f64, inv_radius: f64, c: f64) -> (f64, bool) {
    let s3 = s * s * s;
    let f = s3 * s * inv_radius - c * s - h;
    let slope = 4.0 * s3 * inv_radius - c;
    let step = f / slope;
    let next = s - step;
    (next, step.abs() <= 1e-8 * next || step.is_nan())
}

/// JKR force (N, positive = repulsive) from s = sqrt(a): E s^6 / R* - b s^3.
#[inline(always)]
pub fn force_of_root(s: f64, modulus: f64, inv_radius: f64, b: f64) -> f64 {
    let s3 = s * s * s;
    modulus * s3 * s3 * inv_radius - b * s3
}

/// The JKR contact of a pair: modulus `modulus` (the paper's E, Pa), R*
/// (m) and w (J/m^2).
#[derive(Debug, Clone, Copy)]
pub struct JkrContact {
    /// E = 4/3 E*, Pa.
    pub modulus: f64,
    /// R*, m.
    pub reduced_radius: f64,
    /// w, J/m^2.
    pub work: f64,
}

impl JkrContact {
    /// The JKR contact of a pair.
    pub fn of(pair: &PairSurface) -> JkrContact {
        JkrContact { modulus: pair.modulus, reduced_radius: pair.reduced_radius, work: pair.work }
    }

    /// sqrt(2 pi w / E*), m^(1/2).
    fn c(&self) -> f64 {
        (8.0 * PI * self.work / (3.0 * self.modulus)).sqrt()
    }

    /// Overlap (m) at contact radius `a` (m).
    pub fn overlap(&self, a: f64) -> f64 {
        a * a / self.reduced_radius - self.c() * a.sqrt()
    }

    /// Contact radius (m) at overlap `h` (m) on the stable branch (h above
    /// the separation overlap): Newton on s^4 / R - c s - h = 0, s = sqrt(a),
    /// from a start above the root, where the convex function makes every
    /// iterate fall monotonically onto it.
    pub fn contact_radius(&self, h: f64) -> f64 {
        self.contact_radius_near(h, 0.0)
    }

    /// [`JkrContact::contact_radius`] from a nearby radius `guess` (m; 0: none),
    /// such as the contact's at the previous step: Newton from a start left
    /// of the root overshoots once to the right, then falls monotonically.
    pub fn contact_radius_near(&self, h: f64, guess: f64) -> f64 {
        let root = root_of_radius(h, 1.0 / self.reduced_radius, self.c(), guess.sqrt());
        root * root
    }

    /// The constants of the pair's force law that do not depend on R*.
    pub fn constants(&self) -> JkrConstants {
        JkrConstants { c: self.c(), b: (6.0 * PI * self.work * self.modulus).sqrt() }
    }

    /// Normal force (N, positive = repulsive) at contact radius `a` (m):
    /// E a^3 / R* - sqrt(6 pi w E a^3).
    pub fn force(&self, a: f64) -> f64 {
        let a3 = a * a * a;
        self.modulus * a3 / self.reduced_radius - (6.0 * PI * self.work * self.modulus * a3).sqrt()
    }

    /// Contact radius at zero load a0 (m): a0^3 = 9 pi w R*^2 / (2 E*).
    pub fn zero_load_radius(&self) -> f64 {
        (6.0 * PI * self.work * self.reduced_radius.powi(2) / self.modulus).cbrt()
    }

    /// The overlap at which a made contact breaks, delta_c < 0 (m).
    pub fn separation_overlap(&self) -> f64 {
        -self.zero_load_radius().powi(2) / (2.0 * 6f64.cbrt() * self.reduced_radius)
    }

    /// An antiderivative of F(a) delta'(a) da, the work (J) the contact
    /// force does along the branch: in closed form, as F(a) and delta'(a)
    /// are sums of powers of a.
    fn work_integral(&self, a: f64) -> f64 {
        let (r, c) = (self.reduced_radius, self.c());
        let a_coef = self.modulus / r;
        let b_coef = (6.0 * PI * self.work * self.modulus).sqrt();
        // F delta' = (A a^3 - B a^1.5)(2a / R - c a^-0.5 / 2)
        0.4 * a_coef / r * a.powi(5) - (0.5 * a_coef * c + 2.0 * b_coef / r) * (2.0 / 7.0) * a.powf(3.5)
            + 0.25 * b_coef * c * a * a
    }

    /// Contact radius (m) at zero overlap, where a contact is made: (R* c)^(2/3).
    fn touching_radius(&self) -> f64 {
        (self.reduced_radius * self.c()).powf(2.0 / 3.0)
    }

    /// Energy stored in a contact of radius `a` (m) on the JKR branch, J:
    /// elastic less surface energy, zero when apart (the branch meets the
    /// apart state at a = 0), so that F = dU/dh along the branch.
    pub fn potential(&self, a: f64) -> f64 {
        self.work_integral(a)
    }

    /// The potential (J, negative) at which a contact is made at zero
    /// overlap, `potential` at the touching radius: the jump from apart
    /// onto the branch loses its negative.
    pub fn making_energy(&self) -> f64 {
        self.work_integral(self.touching_radius())
    }

    /// Energy lost (J) when a made contact breaks at its separation
    /// overlap: `potential` at the breaking radius a0 / 36^(1/3).
    pub fn breaking_energy(&self) -> f64 {
        self.work_integral(self.zero_load_radius() / 36f64.cbrt())
    }

    /// Work (J) needed to pull a made contact apart from zero overlap to
    /// its separation: the energy an impact loses to the JKR loop.
    pub fn separation_work(&self) -> f64 {
        let a_break = self.zero_load_radius() / 36f64.cbrt();
        -(self.work_integral(self.touching_radius()) - self.work_integral(a_break))
    }

    /// Largest contact radius (m) of an undamped impact made at zero
    /// overlap with closing speed `speed` (m/s) between bodies of reduced
    /// mass `reduced_mass` (kg): where the work done against the contact
    /// since it was made equals 1/2 m* v^2, past the zero-load radius (the
    /// adhesion first draws the bodies in).
    pub fn peak_radius(&self, reduced_mass: f64, speed: f64) -> f64 {
        let kinetic = 0.5 * reduced_mass * speed * speed;
        let made = self.work_integral(self.touching_radius());
        let a0 = self.zero_load_radius();
        rising_root(|a| self.work_integral(a) - made - kinetic, a0, 2.0 * a0)
    }

    /// Impact speed (m/s) below which a pair of reduced mass `reduced_mass`
    /// (kg) sticks when nothing else dissipates: 1/2 m* v^2 = separation work.
    pub fn sticking_speed(&self, reduced_mass: f64) -> f64 {
        (2.0 * self.separation_work() / reduced_mass).sqrt()
    }
}

/// The JKR law: a made contact holds down to its separation overlap, its
/// contact radius solved by Newton and carried from step to step.
#[derive(Debug, Clone, Copy)]
pub struct Jkr;

impl NormalLaw for Jkr {
    const NAME: Option<&'static str> = Some("JKR adhesion");
    const ADHESIVE: bool = true;
    const HOLDS_APART: bool = true;

    #[inline(always)]
    fn lane(c: &Lane) -> (f64, f64, f64) {
        let force = force_of_root(c.root, c.modulus, c.inv_radius, c.jkr_b);
        (force, c.root * c.root, pull_off(c.work, c.reduced_radius))
    }

    #[inline(always)]
    fn holds(h: f64, continuing: bool, pair: impl Fn() -> PairSurface, dissipated: &mut f64) -> bool {
        let contact = || JkrContact::of(&pair());
        let holds = h > 0.0 || (continuing && h > contact().separation_overlap());
        if holds != continuing {
            let jkr = contact();
            *dissipated += if holds { -jkr.making_energy() } else { jkr.breaking_energy() };
        }
        holds
    }

    fn separation_distance(pair: &PairSurface) -> f64 {
        -JkrContact::of(pair).separation_overlap()
    }

    fn stored(pair: &PairSurface, h: f64, contact_root: Option<f64>) -> (f64, f64, Option<f64>) {
        let jkr = JkrContact::of(pair);
        let a = contact_root.map_or_else(|| jkr.contact_radius(h), |root| root * root);
        (jkr.potential(a), jkr.force(a), Some(a))
    }

    fn adhesive_collision_time(pair: &PairSurface, reduced_mass: f64, speed: f64) -> f64 {
        let spring = 1.5 * pair.modulus * JkrContact::of(pair).peak_radius(reduced_mass, speed);
        PI * (reduced_mass / spring).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact() -> JkrContact {
        JkrContact { modulus: 4.0e7, reduced_radius: 2.5e-5, work: 0.05 }
    }

    /// The Newton solve inverts delta(a) on the stable branch, and without
    /// adhesion the law falls back to Hertz E sqrt(R) h^1.5.
    #[test]
    fn contact_radius_inverts_the_overlap() {
        let jkr = contact();
        let hc = jkr.separation_overlap();
        for h in [0.99 * hc, 0.5 * hc, 0.0, -3.0 * hc, -50.0 * hc] {
            let a = jkr.contact_radius(h);
            assert!((jkr.overlap(a) - h).abs() < 1e-12 * hc.abs(), "h = {h:e}");
            for guess in [0.5 * a, 0.99 * a, 1.01 * a, 3.0 * a] {
                let near = jkr.contact_radius_near(h, guess);
                assert!((near / a - 1.0).abs() < 1e-12, "h = {h:e} from {guess:e}");
            }
        }
        let hertz = JkrContact { work: 0.0, ..jkr };
        let h: f64 = 1e-7;
        let expected = hertz.modulus * hertz.reduced_radius.sqrt() * h.powf(1.5);
        assert!((hertz.force(hertz.contact_radius(h)) / expected - 1.0).abs() < 1e-12);
    }

    /// The smallest force along the branch is minus the pull-off force
    /// 3/2 pi w R* (scan of a), and it lies between delta_c and 0.
    #[test]
    fn jkr_force_minimum_is_the_pull_off_force() {
        let jkr = contact();
        let a0 = jkr.zero_load_radius();
        let a_break = a0 / 36f64.cbrt();
        let min = (0..=200_000)
            .map(|k| a_break + (a0 - a_break) * k as f64 / 200_000.0)
            .map(|a| jkr.force(a))
            .fold(f64::INFINITY, f64::min);
        let pull_off = pull_off(jkr.work, jkr.reduced_radius);
        assert!((min / -pull_off - 1.0).abs() < 1e-8, "{min:e} vs {pull_off:e}");
        assert!((jkr.force(a0)).abs() < 1e-12 * pull_off);
        assert!(jkr.overlap(a_break) < 0.0 && (jkr.overlap(a_break) / jkr.separation_overlap() - 1.0).abs() < 1e-12);
    }

    /// The JKR peak radius: the trapezoid integral of F over the overlap
    /// from the made contact (zero overlap) to its peak equals the impact's
    /// kinetic energy (to the quadrature's 1e-6), and the peak lies past
    /// the zero-load radius even at zero speed.
    #[test]
    fn jkr_peak_radius_balances_the_impact_energy() {
        let jkr = contact();
        let mass = 6.5e-10;
        for speed in [0.0, 1e-3, 1e-1] {
            let peak = jkr.peak_radius(mass, speed);
            assert!(peak > jkr.zero_load_radius());
            let made = jkr.contact_radius(0.0);
            let n = 400_000;
            let mut work = 0.0;
            for k in 0..n {
                let (a1, a2) =
                    (made + (peak - made) * k as f64 / n as f64, made + (peak - made) * (k + 1) as f64 / n as f64);
                work += 0.5 * (jkr.force(a1) + jkr.force(a2)) * (jkr.overlap(a2) - jkr.overlap(a1));
            }
            let kinetic = 0.5 * mass * speed * speed;
            let scale = kinetic.max(jkr.separation_work());
            assert!((work - kinetic).abs() < 1e-6 * scale, "v = {speed:e}: {work:e} J against {kinetic:e} J");
        }
    }

    /// The closed-form separation work equals the trapezoid integral of -F
    /// over the overlap from delta_c to 0.
    #[test]
    fn separation_work_matches_quadrature() {
        let jkr = contact();
        let a_break = jkr.zero_load_radius() / 36f64.cbrt();
        let a_zero = jkr.contact_radius(0.0);
        let n = 400_000;
        let mut work = 0.0;
        for k in 0..n {
            let (a1, a2) = (
                a_break + (a_zero - a_break) * k as f64 / n as f64,
                a_break + (a_zero - a_break) * (k + 1) as f64 / n as f64,
            );
            work -= 0.5 * (jkr.force(a1) + jkr.force(a2)) * (jkr.overlap(a2) - jkr.overlap(a1));
        }
        assert!((work / jkr.separation_work() - 1.0).abs() < 1e-6, "{work:e} vs {:e}", jkr.separation_work());
    }
}
