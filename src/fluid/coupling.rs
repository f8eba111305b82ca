//! The particles' side of the coupling: porosity deposited on cells and
//! faces, the drag factor at each particle, the fluid velocity, spin and
//! pressure-gradient force handed to the particles, and the momentum the
//! drag has in transit between them.

use super::clamps::{Clamp, POROSITY_FLOOR};
use super::grid::{Grid, Lattice, Stencil};
use super::self_mobility::{hard_sphere_structure_factor, screening};
use super::*;
use crate::geometry::Vec3;
use crate::particles::Particles;

/// A particle's stencils on the four lattices.
pub(super) struct Stencils {
    pub(super) cells: Stencil,
    pub(super) faces: [Stencil; 3],
}

pub(super) fn stencils(grid: &Grid, x: &Vec3) -> Stencils {
    Stencils {
        cells: grid.stencil(Lattice::Cells, x),
        faces: [0, 1, 2].map(|a| grid.momentum_stencil(Lattice::Faces(a), x)),
    }
}

#[inline]
pub(super) fn sample(stencil: &Stencil, field: &[f64]) -> f64 {
    stencil.iter().map(|&(n, w)| w * field[n as usize]).sum()
}

#[inline]
pub(super) fn deposit(stencil: &Stencil, field: &mut [f64], amount: f64) {
    for &(n, w) in stencil {
        field[n as usize] += w * amount;
    }
}

/// Porosity of each cell of `grid` from the particles alone (the coupled
/// fluid's kernel: solid volume is conserved to round-off).
pub fn cell_porosity(grid: &Grid, p: &Particles) -> Vec<f64> {
    cell_porosity_over_ranks(grid, p, &|_| {})
}

/// [`cell_porosity`] of the owned particles of every rank, their solid
/// volumes summed by `sum`.
pub(super) fn cell_porosity_over_ranks(grid: &Grid, p: &Particles, sum: SumOverRanks<'_>) -> Vec<f64> {
    let mut solid = vec![0.0; grid.cell_count()];
    for k in p.owned() {
        deposit(&grid.stencil(Lattice::Cells, &p.position[k]), &mut solid, volume(p.radius[k]));
    }
    sum(&mut solid);
    let cell_volume = grid.cell_volume();
    solid.iter().map(|v| 1.0 - v / cell_volume).collect()
}

/// Mean velocity of particle `k` over the fluid interval of `dt` s now
/// ending, m/s: from its drag impulse J = (m f / tau) (u dt - dx) against
/// the fluid velocity u it saw. Steadier than its velocity now, which its
/// contacts may be rattling.
pub fn interval_velocity(p: &Particles, k: usize, dt: f64) -> Vec3 {
    p.fluid_velocity[k] - p.drag_impulse[k] * (p.relaxation_time[k] / (p.drag_factor[k] * p.mass[k] * dt))
}

/// Whether particle `k` is held in a packing or fixed: its contacts, not
/// its drag, set its motion, so its drag grows with the fluid velocity.
#[inline]
pub(super) fn is_held(p: &Particles, k: usize) -> bool {
    p.inv_mass[k] == 0.0 || p.held[k]
}

pub(super) fn volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
}

impl Fluid {
    pub(super) fn deposit_porosity(&mut self, p: &Particles, sum: SumOverRanks<'_>) {
        self.porosity = cell_porosity_over_ranks(&self.grid, p, sum);
        if self.self_mobility.is_some() {
            self.held_solid.iter_mut().for_each(|s| *s = 0.0);
            for k in p.owned().filter(|&k| is_held(p, k)) {
                deposit(&self.grid.stencil(Lattice::Cells, &p.position[k]), &mut self.held_solid, volume(p.radius[k]));
            }
            sum(&mut self.held_solid);
            let cell_volume = self.grid.cell_volume();
            self.held_solid.iter_mut().for_each(|s| *s /= cell_volume);
        }
        if let Some(columns) = &mut self.columns {
            columns.deposit(&self.grid, p, sum);
        }
        for f in &mut self.face_porosity {
            f.iter_mut().for_each(|e| *e = 0.0);
        }
        for k in p.owned() {
            let v = volume(p.radius[k]);
            for a in 0..3 {
                deposit(&self.grid.stencil(Lattice::Faces(a), &p.position[k]), &mut self.face_porosity[a], v);
            }
        }
        for a in 0..3 {
            sum(&mut self.face_porosity[a]);
            let lattice = Lattice::Faces(a);
            for (n, e) in self.face_porosity[a].iter_mut().enumerate() {
                *e = 1.0 - *e / self.grid.node_volume(lattice, n);
            }
        }
    }

    /// Drag factor of particle `k` for the coming interval: the case's law
    /// at the local porosity and slip (with `fluid.drag_porosity = "layer"`
    /// the porosity of the layer the particle sits in, as a resistance to
    /// the grid's flow, [`Self::resolution_factor`]), against the
    /// undisturbed velocity (self-induced velocity removed, as screened by
    /// the held neighbours and by the hole the free ones leave around the
    /// particle).
    pub(super) fn drag_factor(&self, p: &Particles, k: usize, s: &Stencils) -> f64 {
        let law = self.settings.drag;
        let d = 2.0 * p.radius[k];
        let slip = p.fluid_velocity[k] - p.velocity[k];
        let layer = self.columns.as_ref().map(|columns| {
            let (layer, own_share) = columns.porosity(&self.grid, &p.position[k], p.radius[k]);
            let alone = hard_sphere_structure_factor(1.0 - layer - own_share);
            (layer + alone * own_share, alone)
        });
        let eps = layer.map_or_else(|| sample(&s.cells, &self.porosity), |(eps, _)| eps);
        if eps < POROSITY_FLOOR {
            self.clamps.acted(Clamp::DragPorosity);
        }
        let eps = eps.clamp(POROSITY_FLOOR, 1.0);
        let resolution = layer.map_or(1.0, |(_, alone)| self.resolution_factor(p, k, &s.faces, &slip, eps, alone));
        let re = if law.needs_reynolds() {
            self.settings.density * d * eps * slip.norm() / self.settings.viscosity
        } else {
            0.0
        };
        let mut f = law.factor(eps, re) * resolution;
        let Some(mobility) = &self.self_mobility else { return f };
        let alpha = mobility.alpha_per_diameter(&s.faces, &slip) * d;
        // Held or fixed neighbours screen by their drag, which grows with the
        // disturbance: the Brinkman length l = d / sqrt(18 f phi_held), over
        // the trilinear kernel's width h / sqrt(6) per axis. A free
        // neighbour's steady drag is its weight whatever the disturbance, so
        // free neighbours screen only by their absence: the hole they leave
        // around the particle. The particle's own deposit is taken out.
        let own = volume(p.radius[k]) * s.cells.iter().map(|&(_, w)| w * w).sum::<f64>() / self.grid.cell_volume();
        let solid = 1.0 - sample(&s.cells, &self.porosity);
        let held = sample(&s.cells, &self.held_solid);
        let (held, free) = if is_held(p, k) { (held - own, solid - held) } else { (held, solid - held - own) };
        let sigma = self.grid.cell_volume().cbrt() / 6f64.sqrt();
        // Where the grid's own response outweighs the particle's drag
        // (alpha f >= 1) no factor undoes it; the factor stops at 10 f, and
        // the particle settles too fast by S alpha f - 0.9 beyond.
        let denominator = |f: f64| {
            let screen = screening(sigma * (18.0 * f * held.max(0.0)).sqrt() / d) * hard_sphere_structure_factor(free);
            (1.0 - screen * alpha * f).max(0.1)
        };
        let mut below = denominator(f);
        if !law.is_stokes_limit() {
            // A law's Re is that of the undisturbed slip, the sampled slip
            // over the denominator (f_e (u - v) = f (u_undisturbed - v)),
            // which itself depends on f: a fixed point, contracting by
            // S alpha f / (1 - S alpha f) d ln f / d ln Re (< 0.5 for a lone
            // sphere), converged to round-off in a few passes.
            for _ in 0..50 {
                let next = law.factor(eps, re / below) * resolution;
                let settled = (next - f).abs() <= 1e-13 * f;
                f = next;
                below = denominator(f);
                if settled {
                    break;
                }
            }
        }
        f / below
    }

    /// The grid's share of particle `k`'s resistance at porosity `eps`: the
    /// law's f(eps) is a resistance to the interstitial flow U / eps of the
    /// particle's own porosity, whose drag sets the pressure gradient
    /// through a fluid of porosity eps (model A: dp/L = n F / eps). The
    /// grid gives the particle the superficial flux over the face porosity
    /// of its stencil, and divides the drag it spreads by the same, both
    /// the harmonic mean eps_h of the face porosity over the stencil where
    /// the flux is uniform. Scaling f by (eps_h / eps)^2 makes the
    /// particle's resistance to the superficial flow, and its share of the
    /// pressure drop, those of its own porosity: next to a cake's top,
    /// where eps_h blends the cake with the suspension, the cake keeps the
    /// Carman–Kozeny resistance. eps_h leaves out the share `alone` of the
    /// particle's own deposit, as eps does. One number per particle: the
    /// components are weighted by the squares of the slip's (equally
    /// without slip).
    fn resolution_factor(
        &self,
        p: &Particles,
        k: usize,
        faces: &[Stencil; 3],
        slip: &Vec3,
        eps: f64,
        alone: f64,
    ) -> f64 {
        let norm = slip.norm_squared();
        let weights = if norm > 0.0 { slip.component_mul(slip) / norm } else { Vec3::repeat(1.0 / 3.0) };
        let v = volume(p.radius[k]);
        (0..3)
            .map(|a| {
                let lattice = Lattice::Faces(a);
                let deposit = self.grid.stencil(lattice, &p.position[k]);
                let inverse: f64 = faces[a]
                    .iter()
                    .map(|&(n, w)| {
                        let own: f64 = deposit.iter().filter(|&&(m, _)| m == n).map(|&(_, d)| d).sum();
                        let seen = self.face_porosity[a][n as usize]
                            + alone * v * own / self.grid.node_volume(lattice, n as usize);
                        w / seen.max(POROSITY_FLOOR)
                    })
                    .sum();
                weights[a] / (inverse * eps).powi(2)
            })
            .sum()
    }

    /// Fluid velocity, pressure-gradient acceleration and drag factor at
    /// each particle for the coming interval.
    pub(super) fn hand_to_particles(&self, p: &mut Particles) {
        for k in p.owned() {
            let s = stencils(&self.grid, &p.position[k]);
            let u = Vec3::from_fn(|a, _| sample(&s.faces[a], &self.velocity[a]));
            // With the face porosity's weights (not folded): the fluid's
            // eps grad p and the spheres' V grad p then sum to grad p.
            let gradient = Vec3::from_fn(|a, _| {
                let share = self.grid.stencil(Lattice::Faces(a), &p.position[k]);
                share.iter().map(|&(n, w)| w * self.particle_gradient(a, n as usize)).sum::<f64>()
            });
            let v = volume(p.radius[k]);
            p.fluid_velocity[k] = u;
            if !p.fluid_spin.is_empty() {
                p.fluid_spin[k] = self.spin_at(&p.position[k]);
            }
            p.fluid_acceleration[k] = (self.body_force - gradient) * (v * p.inv_mass[k]);
            if self.steps == 0 {
                p.drag_factor[k] = self.drag_factor(p, k, &s);
            }
        }
    }

    /// The fluid's angular velocity at `x` (m): half the curl of the
    /// interpolated velocity, rad/s, each derivative a central difference
    /// over one cell of the (trilinear) interpolant, so a linear field's is
    /// exact. It drives the particles' rotational Stokes drag.
    pub fn spin_at(&self, x: &Vec3) -> Vec3 {
        let derivative = |component: usize, along: usize| {
            let mut offset = Vec3::zeros();
            offset[along] = 0.5 * self.grid.spacing[along];
            let at = |y: Vec3| sample(&self.grid.stencil(Lattice::Faces(component), &y), &self.velocity[component]);
            (at(x + offset) - at(x - offset)) / self.grid.spacing[along]
        };
        0.5 * Vec3::new(
            derivative(2, 1) - derivative(1, 2),
            derivative(0, 2) - derivative(2, 0),
            derivative(1, 0) - derivative(0, 1),
        )
    }

    /// Momentum booked but not yet delivered, N s: what the implicit
    /// particle response (and the free particles' share of the pressure
    /// change) took from the fluid ahead of the particles, and the
    /// pressure impulse the particles will receive in the coming interval.
    /// Particles + fluid + this is what the exchange conserves.
    pub fn momentum_in_transit(&self, p: &Particles) -> Vec3 {
        let ahead = Vec3::from_fn(|a, _| self.advance[a].iter().sum());
        let pending: Vec3 = (0..p.len()).map(|k| p.fluid_acceleration[k] * p.mass[k]).sum::<Vec3>()
            - self.body_force * (0..p.len()).map(|k| volume(p.radius[k])).sum::<f64>();
        ahead + pending * self.settings.time_step
    }
}
