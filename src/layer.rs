//! The filtration layer (a filter cake, or a sediment bed): the porosity
//! field on the grid, the exact horizontally averaged porosity profile, and
//! the cake diagnostics written at every output time.
//!
//! The profile divides the box into horizontal slabs and adds each sphere's
//! exact volume between each slab's planes, pi (r^2 t - t^3 / 3) between the
//! plane offsets t from its centre, so it resolves the wall oscillation of a
//! packing near the medium at slabs of d/10, and it sums to the particles'
//! volume exactly (periodic images are the same sphere, and the cap that a
//! contact overlap presses into the floor or the top is kept in the edge
//! slab).

use crate::fluid::{Fluid, cell_porosity, grid::Grid};
use crate::particles::Particles;
use crate::walls::Domain;

/// The horizontally averaged porosity in slabs of equal thickness.
#[derive(Debug, Clone)]
pub struct Profile {
    /// Height of the lowest slab's bottom, m.
    pub bottom: f64,
    /// Slab thickness, m.
    pub thickness: f64,
    /// Porosity of each slab, bottom up.
    pub porosity: Vec<f64>,
    /// Horizontal area of the box, m^2.
    pub area: f64,
}

impl Profile {
    /// Exact profile of the particles in `domain` with slabs of at most
    /// `resolution` (m) (the box height is divided evenly).
    pub fn measure(p: &Particles, domain: &Domain, resolution: f64) -> Profile {
        let lengths = domain.lengths();
        let slabs = ((lengths.z / resolution).ceil() as usize).max(1);
        let thickness = lengths.z / slabs as f64;
        let bottom = domain.min.z;
        let area = lengths.x * lengths.y;
        let mut solid = vec![0.0; slabs];
        // Volume of a sphere of radius r below offset t from its centre.
        let below = |r: f64, t: f64| {
            let t = t.clamp(-r, r);
            std::f64::consts::PI * (r * r * t - t * t * t / 3.0 + 2.0 * r * r * r / 3.0)
        };
        for (x, &r) in p.position.iter().zip(&p.radius) {
            let first = (((x.z - r - bottom) / thickness).floor().max(0.0) as usize).min(slabs - 1);
            let last = (((x.z + r - bottom) / thickness).floor().max(0.0) as usize).min(slabs - 1);
            for (k, s) in solid.iter_mut().enumerate().take(last + 1).skip(first) {
                // A sphere pressed into the floor or the top by its contact
                // overlap keeps that cap in the edge slab: the profile holds
                // the particles' whole volume.
                let lo = if k == 0 { -r } else { bottom + k as f64 * thickness - x.z };
                let hi = if k + 1 == slabs { r } else { bottom + (k + 1) as f64 * thickness - x.z };
                *s += below(r, hi) - below(r, lo);
            }
        }
        let slab_volume = area * thickness;
        Profile { bottom, thickness, porosity: solid.iter().map(|v| 1.0 - v / slab_volume).collect(), area }
    }

    /// Slab centres, m.
    pub fn centres(&self) -> Vec<f64> {
        (0..self.porosity.len()).map(|k| self.bottom + (k as f64 + 0.5) * self.thickness).collect()
    }

    /// Solid volume in the profile, m^3.
    pub fn solid_volume(&self) -> f64 {
        self.porosity.iter().map(|e| (1.0 - e) * self.area * self.thickness).sum()
    }
}

/// The layer's figures at one output time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LayerDiagnostics {
    /// Simulated time, s.
    pub time: f64,
    /// Volume-weighted mean porosity over the grid cells.
    pub mean_porosity: f64,
    /// Cake (bed) height above the medium (the z_min face), m: the highest
    /// height at which the profile's solid fraction, averaged over one
    /// largest diameter, reaches the cake criterion (0 when none does).
    pub cake_height: f64,
    /// Mean porosity of the cake between the medium and its top (NaN
    /// without a cake).
    pub cake_porosity: f64,
    /// Mass of the mobile particles whose centres lie in the cake, kg.
    pub cake_mass: f64,
    /// Dynamic pressure drop to the outlet from one cell above the cake top,
    /// Pa (coupled runs; NaN decoupled): the drag of the cake's top spheres
    /// is spread over the face nodes up to a cell above them, so the grid's
    /// pressure has taken the whole cake there. The suspension in that cell
    /// adds its buoyant weight, (1 - eps) (rho_s - rho) g h, ~0.3 Pa at a
    /// tenth solid fraction in cells of 0.2 mm.
    pub pressure_drop: f64,
    /// Its part across the cake, Pa.
    pub cake_pressure_drop: f64,
    /// Its part across the filter medium, mu R_m q, Pa.
    pub medium_pressure_drop: f64,
    /// Superficial filtrate velocity through the medium, m/s (coupled).
    pub filtrate_velocity: f64,
    /// Filtrate volume that has left through the outlet, m^3 (coupled).
    pub filtrate_volume: f64,
}

impl LayerDiagnostics {
    /// The closing line of a run: the porosities and the cake, and where
    /// the run has a coupled fluid its pressure drops and filtrate (a
    /// decoupled run has none, and prints none).
    pub fn summary_line(&self) -> String {
        let mut line = format!(
            "layer at t = {:.4e} s: mean porosity {:.12}; cake height {:.4e} m, porosity {:.4}",
            self.time, self.mean_porosity, self.cake_height, self.cake_porosity
        );
        if self.pressure_drop.is_finite() {
            line += &format!(
                "; pressure drop {:.4e} Pa (cake {:.4e}, medium {:.4e}); filtrate {:.4e} m^3",
                self.pressure_drop, self.cake_pressure_drop, self.medium_pressure_drop, self.filtrate_volume
            );
        }
        line
    }

    /// Names, units and descriptions of the figures, in [`Self::values`] order.
    pub const FIELDS: [(&'static str, &'static str, &'static str); 10] = [
        ("time", "s", "simulated time"),
        ("mean_porosity", "1", "volume-weighted mean porosity over the grid"),
        ("cake_height", "m", "cake height above the filter medium"),
        ("cake_porosity", "1", "mean porosity of the cake"),
        ("cake_mass", "kg", "mass of the particles in the cake"),
        ("pressure_drop", "Pa", "pressure drop from one cell above the cake top to the outlet"),
        ("cake_pressure_drop", "Pa", "pressure drop across the cake"),
        ("medium_pressure_drop", "Pa", "pressure drop across the filter medium"),
        ("filtrate_velocity", "m s-1", "superficial filtrate velocity through the medium"),
        ("filtrate_volume", "m3", "filtrate volume that left through the outlet"),
    ];

    /// The figures in [`Self::FIELDS`] order.
    pub fn values(&self) -> [f64; 10] {
        [
            self.time,
            self.mean_porosity,
            self.cake_height,
            self.cake_porosity,
            self.cake_mass,
            self.pressure_drop,
            self.cake_pressure_drop,
            self.medium_pressure_drop,
            self.filtrate_velocity,
            self.filtrate_volume,
        ]
    }
}

/// Everything the layer output records at one time.
#[derive(Debug, Clone)]
pub struct LayerState {
    /// Porosity per grid cell (x fastest, then y, then z).
    pub porosity: Vec<f64>,
    /// The fine profile.
    pub profile: Profile,
    /// The figures.
    pub diagnostics: LayerDiagnostics,
}

/// How the layer is measured.
#[derive(Debug, Clone, Copy)]
pub struct LayerSettings {
    /// Profile slab thickness, m.
    pub resolution: f64,
    /// Averaging window of the cake criterion (the largest diameter), m.
    pub window: f64,
    /// Solid fraction that marks the cake.
    pub cake_solid_fraction: f64,
}

/// Where and how a run measures its layer.
#[derive(Debug, Clone)]
pub struct LayerSpec {
    /// The grid of the porosity field (the coupled fluid's, or that of
    /// `fluid.cell_size` in decoupled runs).
    pub grid: Grid,
    /// Profile and cake criteria.
    pub settings: LayerSettings,
}

/// Measures the layer of the particles in `domain` at `time` on `grid`, with
/// the coupled `fluid` for the pressures and the filtrate.
pub fn measure(
    p: &Particles,
    domain: &Domain,
    grid: &Grid,
    fluid: Option<&Fluid>,
    settings: &LayerSettings,
    time: f64,
) -> LayerState {
    let porosity = cell_porosity(grid, p);
    let mean_porosity = porosity.iter().sum::<f64>() / porosity.len() as f64;
    let profile = Profile::measure(p, domain, settings.resolution);
    let cake_top = cake_top(&profile, settings);
    let cake_height = cake_top - domain.min.z;
    let below: f64 = profile
        .porosity
        .iter()
        .enumerate()
        .filter(|&(k, _)| profile.bottom + (k as f64 + 0.5) * profile.thickness < cake_top)
        .map(|(_, e)| 1.0 - e)
        .sum::<f64>()
        * profile.thickness;
    let cake_porosity = if cake_height > 0.0 { 1.0 - below / cake_height } else { f64::NAN };
    let cake_mass = p
        .position
        .iter()
        .zip(p.mass.iter().zip(&p.inv_mass))
        .filter(|(x, (_, w))| x.z < cake_top && **w > 0.0)
        .map(|(_, (m, _))| m)
        .sum();
    let mut diagnostics = LayerDiagnostics {
        time,
        mean_porosity,
        cake_height,
        cake_porosity,
        cake_mass,
        pressure_drop: f64::NAN,
        cake_pressure_drop: f64::NAN,
        medium_pressure_drop: f64::NAN,
        filtrate_velocity: f64::NAN,
        filtrate_volume: f64::NAN,
    };
    if let Some(fluid) = fluid {
        let total = fluid.mean_pressure_at(cake_top + grid.spacing.z);
        let medium = fluid.medium_pressure_drop(2, 0);
        diagnostics.pressure_drop = total;
        diagnostics.medium_pressure_drop = medium;
        diagnostics.cake_pressure_drop = total - medium;
        diagnostics.filtrate_velocity = fluid.outflow_rate() / profile.area;
        diagnostics.filtrate_volume = fluid.outflow_volume;
    }
    LayerState { porosity, profile, diagnostics }
}

/// Height of the cake top, m: the top of the highest slab whose solid
/// fraction averaged over the window reaches the criterion (the bottom of
/// the profile when none does).
fn cake_top(profile: &Profile, settings: &LayerSettings) -> f64 {
    let n = profile.porosity.len();
    let half = (0.5 * settings.window / profile.thickness).round() as usize;
    let mut top = None;
    for k in (0..n).rev() {
        let (lo, hi) = (k.saturating_sub(half), (k + half).min(n - 1));
        let solid = profile.porosity[lo..=hi].iter().map(|e| 1.0 - e).sum::<f64>() / (hi - lo + 1) as f64;
        if solid >= settings.cake_solid_fraction {
            top = Some(k);
            break;
        }
    }
    top.map_or(profile.bottom, |k| profile.bottom + (k + 1) as f64 * profile.thickness)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::{Boundaries, DomainSpec, Face};
    use crate::geometry::Vec3;

    fn domain() -> Domain {
        let boundaries = Boundaries {
            x_min: Face::Periodic,
            x_max: Face::Periodic,
            y_min: Face::Periodic,
            y_max: Face::Periodic,
            ..Default::default()
        };
        Domain::new(&DomainSpec { min: [0.0; 3], max: [1e-3, 1e-3, 2e-3], boundaries })
    }

    /// A decoupled run's closing line names no pressure or filtrate (it has
    /// none); a coupled run's names both.
    #[test]
    fn the_closing_line_prints_only_what_the_model_has() {
        let decoupled = LayerDiagnostics {
            time: 0.1,
            mean_porosity: 0.7,
            cake_height: 1e-4,
            cake_porosity: 0.4,
            cake_mass: 1e-9,
            pressure_drop: f64::NAN,
            cake_pressure_drop: f64::NAN,
            medium_pressure_drop: f64::NAN,
            filtrate_velocity: f64::NAN,
            filtrate_volume: f64::NAN,
        };
        let line = decoupled.summary_line();
        assert!(!line.contains("NaN") && !line.contains("pressure") && line.contains("cake height"), "{line}");
        let coupled = LayerDiagnostics {
            pressure_drop: 12.0,
            cake_pressure_drop: 2.0,
            medium_pressure_drop: 10.0,
            filtrate_velocity: 1e-3,
            filtrate_volume: 1e-9,
            ..decoupled
        };
        let line = coupled.summary_line();
        assert!(
            line.contains("pressure drop 1.2000e1 Pa (cake 2.0000e0, medium 1.0000e1); filtrate 1.0000e-9 m^3"),
            "{line}"
        );
    }

    /// Slab volumes are exact: a sphere cut by any slab planes sums to
    /// 4/3 pi r^3 to round-off, and a slab through its centre of thickness
    /// 2a holds pi (2 a r^2 - 2 a^3 / 3).
    #[test]
    fn slab_volumes_are_exact() {
        let mut p = Particles::default();
        let r = 1.3e-4;
        for z in [3.1e-4, 7.77e-4, 1.5e-3] {
            p.push(0, r, 2500.0, Vec3::new(5e-4, 5e-4, z), Vec3::zeros());
        }
        let profile = Profile::measure(&p, &domain(), 1.7e-5);
        let total = 3.0 * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        assert!((profile.solid_volume() / total - 1.0).abs() < 1e-12);
        let mut one = Particles::default();
        let thickness = 2e-3 / 100.0;
        one.push(0, r, 2500.0, Vec3::new(5e-4, 5e-4, 50.5 * thickness), Vec3::zeros());
        let profile = Profile::measure(&one, &domain(), thickness);
        let a = 0.5 * thickness;
        let slab = std::f64::consts::PI * (2.0 * a * r * r - 2.0 * a.powi(3) / 3.0);
        let solid = (1.0 - profile.porosity[50]) * profile.area * profile.thickness;
        assert!((solid / slab - 1.0).abs() < 1e-12, "{solid} vs {slab}");
    }
}
