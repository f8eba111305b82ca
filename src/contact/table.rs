//! The pair table: each material pair's modulus, damping and surface
//! coefficients (and each material's against the walls), mixed once from
//! the case's materials.

use super::normal::jkr;
use super::{damping, tangential};
use crate::case::{Case, WALL_MATERIAL};

/// Surface coefficients of a material pair (or a material and the walls).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Surface {
    /// Sliding friction coefficient mu_s.
    pub friction: f64,
    /// Rolling friction coefficient mu_r.
    pub rolling_friction: f64,
    /// Work of adhesion w, J/m^2.
    pub work: f64,
    /// Mindlin's k_t / k_n.
    pub tangential_ratio: f64,
    /// sqrt(1.5 k_t / k_n): the tangential dashpot over the normal one.
    pub tangential_damping: f64,
    /// The JKR constants of the pair (with its modulus).
    pub jkr: jkr::JkrConstants,
}

impl Surface {
    fn with_ratio(friction: f64, rolling_friction: f64, work: f64, tangential_ratio: f64) -> Surface {
        let tangential_damping = (1.5 * tangential_ratio).sqrt();
        Surface { friction, rolling_friction, work, tangential_ratio, tangential_damping, jkr: Default::default() }
    }
}

/// Pair coefficients by material pair.
#[derive(Debug, Clone)]
pub struct PairTable {
    pub(super) materials: usize,
    /// Effective modulus of each material pair, Pa (harmonic mean of the two
    /// materials' moduli, which is exact for the paper's E between like
    /// materials).
    pub(super) modulus: Vec<f64>,
    /// Damping coefficient alpha of each pair (restitution sqrt(e_i e_j)).
    pub(super) alpha: Vec<f64>,
    /// Modulus against a wall, per material, Pa: the harmonic mean with the
    /// case's wall modulus (the material's own by default, twice it for a
    /// rigid wall).
    pub(super) wall_modulus: Vec<f64>,
    /// Damping coefficient against a wall, per material.
    pub(super) wall_alpha: Vec<f64>,
    /// Surface coefficients of each material pair.
    pub(super) surface: Vec<Surface>,
    /// Surface coefficients against the walls, per material.
    pub(super) wall_surface: Vec<Surface>,
}

impl PairTable {
    /// Builds the table from the case's materials.
    pub fn new(case: &Case) -> PairTable {
        let mats = &case.file.material;
        let n = mats.len();
        let restitution: Vec<f64> = mats.iter().map(|m| m.restitution.unwrap_or(1.0)).collect();
        // The calibration integrates an impact (~0.6 s), and like materials
        // and their walls share a restitution: one per distinct value.
        let mut calibrated: Vec<(f64, f64)> = Vec::new();
        let mut alpha_for = |e: f64| match calibrated.iter().find(|c| c.0 == e) {
            Some(&(_, alpha)) => alpha,
            None => {
                let alpha = damping::alpha_for_restitution(e);
                calibrated.push((e, alpha));
                alpha
            }
        };
        let mut modulus = vec![0.0; n * n];
        let mut alpha = vec![0.0; n * n];
        for a in 0..n {
            for b in 0..n {
                let (ea, eb) = (mats[a].modulus, mats[b].modulus);
                modulus[a * n + b] = 2.0 * ea * eb / (ea + eb);
                alpha[a * n + b] = alpha_for((restitution[a] * restitution[b]).sqrt());
            }
        }
        let wall_alpha = restitution.iter().map(|&e| alpha_for(e)).collect();
        // Mixing rules: geometric means of the coefficients (as LAMMPS's
        // granular pair style mixes them), Mindlin's ratio of the mean
        // Poisson ratio; a wall takes the material's own values.
        let own = |m: &crate::case::MaterialSpec| {
            let ratio = tangential::stiffness_ratio(m.poisson_ratio);
            Surface::with_ratio(m.friction, m.rolling_friction, m.work_of_adhesion, ratio)
        };
        let mut surface = vec![Surface::default(); n * n];
        for a in 0..n {
            for b in 0..n {
                let (x, y) = (own(&mats[a]), own(&mats[b]));
                surface[a * n + b] = Surface::with_ratio(
                    (x.friction * y.friction).sqrt(),
                    (x.rolling_friction * y.rolling_friction).sqrt(),
                    (x.work * y.work).sqrt(),
                    tangential::stiffness_ratio(0.5 * (mats[a].poisson_ratio + mats[b].poisson_ratio)),
                );
            }
        }
        let mut wall_surface: Vec<Surface> = mats.iter().map(own).collect();
        for pair in &case.file.pair {
            let index = |name: &str| mats.iter().position(|m| m.name == name);
            let set = |s: &mut Surface| {
                s.friction = pair.friction.unwrap_or(s.friction);
                s.rolling_friction = pair.rolling_friction.unwrap_or(s.rolling_friction);
                s.work = pair.work_of_adhesion.unwrap_or(s.work);
            };
            let [x, y] = &pair.materials;
            match (index(x), index(y)) {
                (Some(a), Some(b)) => {
                    set(&mut surface[a * n + b]);
                    surface[b * n + a] = surface[a * n + b];
                }
                (Some(a), None) | (None, Some(a)) if x == WALL_MATERIAL || y == WALL_MATERIAL => {
                    set(&mut wall_surface[a])
                }
                _ => {}
            }
        }
        let constants = |s: &mut Surface, modulus: f64| {
            s.jkr = jkr::JkrContact { modulus, reduced_radius: 1.0, work: s.work }.constants();
        };
        for (s, &e) in surface.iter_mut().zip(&modulus) {
            constants(s, e);
        }
        // `[wall]`: the wall pair's modulus (default the material's own).
        let wall_modulus: Vec<f64> = mats.iter().map(|m| case.file.wall_pair_modulus(m.modulus)).collect();
        for (s, &e) in wall_surface.iter_mut().zip(&wall_modulus) {
            constants(s, e);
        }
        PairTable { materials: n, modulus, alpha, wall_modulus, wall_alpha, surface, wall_surface }
    }

    /// Surface coefficients of materials `a`, `b`.
    #[inline(always)]
    pub fn surface(&self, a: u16, b: u16) -> Surface {
        self.surface[a as usize * self.materials + b as usize]
    }

    /// Surface coefficients of material `a` against the walls.
    #[inline(always)]
    pub fn wall_surface(&self, a: u16) -> Surface {
        self.wall_surface[a as usize]
    }

    /// Pair modulus of materials `a`, `b`, Pa.
    #[inline(always)]
    pub fn modulus(&self, a: u16, b: u16) -> f64 {
        self.modulus[a as usize * self.materials + b as usize]
    }

    /// Wall modulus of material `a`, Pa.
    #[inline(always)]
    pub fn wall_modulus(&self, a: u16) -> f64 {
        self.wall_modulus[a as usize]
    }

    /// Whether any pair is damped.
    pub fn damped(&self) -> bool {
        self.alpha.iter().chain(&self.wall_alpha).any(|&a| a > 0.0)
    }

    /// Largest pair or wall modulus, Pa.
    pub fn max_modulus(&self) -> f64 {
        self.modulus.iter().chain(&self.wall_modulus).fold(0.0, |m, &e| m.max(e))
    }

    /// Largest pair or wall Mindlin ratio k_t / k_n.
    pub fn max_tangential_ratio(&self) -> f64 {
        self.surface.iter().chain(&self.wall_surface).fold(0.0, |m, s| m.max(s.tangential_ratio))
    }

    /// Largest pair or wall rolling friction coefficient mu_r.
    pub fn max_rolling_friction(&self) -> f64 {
        self.surface.iter().chain(&self.wall_surface).fold(0.0, |m, s| m.max(s.rolling_friction))
    }

    /// Largest pair or wall work of adhesion, J/m^2.
    pub fn max_work(&self) -> f64 {
        self.surface.iter().chain(&self.wall_surface).fold(0.0, |m, s| m.max(s.work))
    }
}
