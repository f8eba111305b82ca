//! The self-induced-velocity correction: how much of the grid velocity at a
//! particle is its own disturbance, from the grid's measured Green's
//! function, screened by the neighbours around it.

use super::grid::{FluidFace, Grid, Lattice, Stencil};
use super::linsolve::SolveFailure;
use super::*;
use crate::geometry::Vec3;
use crate::particles::Particles;
use faer::Par;

/// The grid's self-mobility: a particle of diameter d that pushes on the
/// fluid with force F sees its own disturbance u_self = alpha F / (3 pi mu d)
/// at its centre (spread and interpolated with the trilinear kernel; steady
/// Stokes flow on the grid), which would make it settle too fast by ~alpha
/// (~15-30 % at cells of 3 d). The drag is therefore taken against the
/// undisturbed velocity, as point-particle methods do:
/// F = 3 pi mu d f_e (u - v) with f_e = f / (1 - alpha f), which makes the
/// steady drag 3 pi mu d f (u_undisturbed - v). (The particle's own
/// pressure disturbance also reaches it through -V_p grad p, but scaled by
/// V_p / h^3, under 0.5 % at cells of 3 d: left uncorrected.)
///
/// alpha depends on where the particle sits in its cell: it is a
/// quadratic form sum_mn w_m w_n G(n - m) of the particle's stencil weights
/// with the grid's Green's function G between stencil nodes. G is measured
/// once per case, for each component, by one steady solve with a unit
/// force on a node of a periodic grid of 12^3 of the case's cells, plus
/// Hasimoto's periodic-image term 2.8373 / (6 pi mu L) (Hasimoto 1959,
/// J. Fluid Mech. 5, 317), so alpha is that of an unbounded fluid.
#[derive(Debug, Clone, Default)]
pub struct SelfMobility {
    /// 3 pi mu G(delta) per component and offset delta in {-1, 0, 1}^3
    /// (index (dx + 1) + 3 (dy + 1) + 9 (dz + 1)), 1/m.
    green: [[f64; 27]; 3],
}

impl SelfMobility {
    /// Measures the Green's function of a grid of cells `spacing` (m).
    pub fn measure(spacing: Vec3) -> Result<SelfMobility, SolveFailure> {
        const N: usize = 12;
        let (viscosity, time_step) = (1.0, 1.0);
        // Quasi-steady: the diffusion time rho h^2 / mu is 1e-6 of the step.
        let density = 1e-6 * viscosity * time_step / spacing.max().powi(2);
        let grid = Grid { origin: Vec3::zeros(), cells: [N; 3], spacing, faces: [[FluidFace::Periodic; 2]; 3] };
        let settings = FluidSettings {
            density,
            viscosity,
            drag: DragLaw::Stokes,
            time_step,
            tolerance: 1e-13,
            max_iterations: 2000,
            inertia: false,
            warm_start: true,
            self_correction: false,
            medium_resistance: 0.0,
            inflow_pressure: None,
        };
        let box_volume = grid.cell_volume() * (N * N * N) as f64;
        let hasimoto = 2.8373 / (6.0 * std::f64::consts::PI * viscosity * box_volume.cbrt());
        let mut green = [[0.0; 27]; 3];
        for (a, table) in green.iter_mut().enumerate() {
            let mut fluid = Fluid::new(grid.clone(), settings.clone(), &mut Particles::default(), &[])?;
            let d = grid.dims(Lattice::Faces(a));
            let centre = Grid::index(d, N / 2, N / 2, N / 2);
            // The particle took momentum 1 N s along a, so the fluid gets -1;
            // a uniform force returns it and keeps the mean flow at rest.
            let mut taken = fluid.velocity.clone().map(|v| vec![0.0; v.len()]);
            taken[a][centre] = 1.0;
            fluid.body_force[a] = 1.0 / (time_step * box_volume);
            fluid.predict(&taken, Par::Seq)?;
            fluid.project(Par::Seq)?;
            for (o, g) in table.iter_mut().enumerate() {
                let (dx, dy, dz) = (o % 3, (o / 3) % 3, o / 9);
                let node = Grid::index(d, N / 2 + dx - 1, N / 2 + dy - 1, N / 2 + dz - 1);
                // u = -M F dt with F = 1 N s / dt on the fluid. Hasimoto's
                // term is one constant for the kernel as a whole, so it adds
                // to every weight pair (the weights sum to one).
                let mobility = -fluid.velocity[a][node] * time_step + hasimoto;
                *g = 3.0 * std::f64::consts::PI * viscosity * mobility;
            }
        }
        Ok(SelfMobility { green })
    }

    /// alpha / d (1/m) of a particle with these face stencils. Each
    /// component has its own (the particle sits differently on each face
    /// lattice); the drag factor is one number per particle, so they are
    /// weighted by the squares of the slip components (equally without slip).
    pub fn alpha_per_diameter(&self, faces: &[Stencil; 3], slip: &Vec3) -> f64 {
        let norm = slip.norm_squared();
        let weights = if norm > 0.0 { slip.component_mul(slip) / norm } else { Vec3::repeat(1.0 / 3.0) };
        let mut alpha = 0.0;
        for (a, stencil) in faces.iter().enumerate() {
            for (m, &(_, wm)) in stencil.iter().enumerate() {
                for (n, &(_, wn)) in stencil.iter().enumerate() {
                    let delta = |bit: usize| ((n >> bit) & 1) + 1 - ((m >> bit) & 1);
                    alpha += weights[a] * wm * wn * self.green[a][delta(0) + 3 * delta(1) + 9 * delta(2)];
                }
            }
        }
        alpha
    }
}

/// Screening of the self-mobility by the neighbours' drag, which resists
/// the disturbance over the Brinkman length l (Koch & Shaqfeh 1991 find
/// such screening in sedimenting suspensions, too). For a Gaussian kernel
/// of width sigma the factor is S(x) = 1 - sqrt(pi) x e^(x^2) erfc(x),
/// x = sigma / l; this Pade form keeps its first-order and large-x terms
/// (1 - sqrt(pi) x, 1 / (2 x^2)). A lone particle keeps the full
/// correction; at solid fractions above ~0.05 little of it remains.
pub(super) fn screening(x: f64) -> f64 {
    1.0 / (1.0 + std::f64::consts::PI.sqrt() * x + 2.0 * x * x)
}
