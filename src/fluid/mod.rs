//! The coupled fluid: volume-averaged incompressible flow on a coarse
//! staggered grid, two-way coupled to the particles (unresolved CFD-DEM).
//!
//! One fluid step of `time_step` s, after the particles have sub-stepped
//! through it ([`Fluid::exchange`]):
//! 1. porosity: the particles' volumes deposited on the cells and faces;
//! 2. the momentum the particles took from the fluid by drag is spread back,
//!    with the same weights that interpolate the fluid velocity to them;
//! 3. predictor: implicit viscosity and implicit particle response, one
//!    faer CG solve per velocity component;
//! 4. projection: div(eps grad p) assembled on a fixed pattern and solved
//!    with faer's preconditioned, warm-started CG, so that
//!    d eps/dt + div(eps u) = 0 holds to the solver tolerance;
//! 5. the particles get the new fluid velocity, pressure-gradient force and
//!    drag factor for the next interval.
//!
//! Drag is stiff when the particle relaxation time tau is far below the
//! fluid step. The particles integrate it exactly (exponential flow), and
//! the fluid treats their response implicitly: over a step dt a particle's
//! drag impulse grows with the fluid velocity at the rate
//! B = m (1 - e^(-dt f / tau)) <= m, which the predictor carries on its
//! diagonal (a particle held in a packing resists as m f dt / tau). A free
//! particle also hands the pressure-gradient force it feels on to the fluid
//! through its drag, which the projection takes implicitly. What is so
//! charged ahead is booked and refunded in the next step against the
//! impulse the particles really took, so the exchange stays exactly
//! momentum-conserving ([`Fluid::momentum_in_transit`]).

// The lattice loops index several parallel arrays (velocity, porosity,
// response...) by component and node.
#![allow(clippy::needless_range_loop)]

mod boundaries;
pub mod clamps;
mod columns;
mod coupling;
pub mod drag;
pub mod grid;
pub mod linsolve;
pub mod multigrid;
mod predictor;
mod projection;
mod self_mobility;

pub use crate::case::{DragPorosity, PressurePreconditioner};
use crate::geometry::Vec3;
use crate::particles::Particles;
use crate::persist::{Decoder, Encoder, Persist, StateError};
use clamps::{Clamp, ClampCounter, ClampCounts};
use columns::Columns;
pub use coupling::{cell_porosity, interval_velocity};

/// Adds a rank's deposits on the grid over every rank of a run, in place
/// (a no-op on one rank).
pub type SumOverRanks<'a> = &'a dyn Fn(&mut [f64]);

/// Sums several fields over the ranks in one call (one message of them all).
fn sum_together(fields: &mut [&mut Vec<f64>], sum: SumOverRanks<'_>) {
    let mut all: Vec<f64> = fields.iter().flat_map(|f| f.iter().copied()).collect();
    sum(&mut all);
    let mut at = 0;
    for f in fields.iter_mut() {
        let n = f.len();
        f.copy_from_slice(&all[at..at + n]);
        at += n;
    }
}
use coupling::{deposit, is_held, stencils, volume};
use drag::DragLaw;
use faer::Par;
use grid::{FluidFace, Grid, Lattice};
use linsolve::{CgSolver, Preconditioning, SolveFailure, SolveStats, SpdMatrix};
use multigrid::Multigrid;
use predictor::Component;
pub use self_mobility::SelfMobility;
pub use self_mobility::hard_sphere_structure_factor;
use std::time::{Duration, Instant};

/// Settings of the fluid from the case.
#[derive(Debug, Clone)]
pub struct FluidSettings {
    /// Density, kg/m^3.
    pub density: f64,
    /// Dynamic viscosity, Pa s.
    pub viscosity: f64,
    /// Voidage correction of the drag.
    pub drag: DragLaw,
    /// Fluid step, s.
    pub time_step: f64,
    /// Relative CG tolerance of every solve.
    pub tolerance: f64,
    /// Iteration limit of every solve.
    pub max_iterations: usize,
    /// Fluid inertia (convection, explicit first-order upwind in flux form);
    /// off for creeping flow.
    pub inertia: bool,
    /// Start each pressure solve from the previous pressure (else from
    /// zero).
    pub warm_start: bool,
    /// Correct the drag for the particle's own disturbance of the grid
    /// velocity (the self-induced velocity, see [`SelfMobility`]).
    pub self_correction: bool,
    /// The porosity the drag law sees.
    pub drag_porosity: DragPorosity,
    /// The preconditioner of the pressure solve.
    pub preconditioner: PressurePreconditioner,
    /// Resistance R_m of a filter medium on every outflow face, 1/m (zero:
    /// none): the face pressure is mu R_m q above the outlet's for an
    /// outward superficial velocity q (Darcy), so the medium's pressure drop
    /// is mu R_m q.
    pub medium_resistance: f64,
    /// Constant-pressure filtration: the pressure (Pa, above the outlet's)
    /// held in the cell layer at the inflow face by adjusting the inflow
    /// rate each fluid step (None: the inflow rate is fixed).
    pub inflow_pressure: Option<f64>,
}

/// Wall-clock time in each part of the fluid step.
#[derive(Debug, Clone, Default)]
pub struct FluidCounters {
    /// Porosity deposition.
    pub porosity: Duration,
    /// Drag factors and momentum spreading, interpolation back.
    pub drag: Duration,
    /// Momentum predictor (viscous solves).
    pub momentum: Duration,
    /// Pressure assembly and solve.
    pub pressure: Duration,
}

/// What a fluid step measured.
#[derive(Debug, Clone, Copy, Default)]
pub struct ExchangeReport {
    /// Largest |div(eps u) + d eps/dt| over the cells after the projection, 1/s.
    pub divergence: f64,
    /// Its 2-norm over the cells relative to that before the projection
    /// (what the CG tolerance bounds).
    pub relative_divergence: f64,
    /// Largest fluid speed, m/s.
    pub max_speed: f64,
}

/// The fluid state and its solvers.
#[derive(Debug, Clone)]
pub struct Fluid {
    /// The grid.
    pub grid: Grid,
    /// Settings.
    pub settings: FluidSettings,
    /// Interstitial velocity on each face lattice, m/s.
    pub velocity: [Vec<f64>; 3],
    /// Dynamic pressure per cell (hydrostatic part removed), Pa.
    pub pressure: Vec<f64>,
    /// Porosity per cell.
    pub porosity: Vec<f64>,
    previous_porosity: Vec<f64>,
    /// The spheres' volumes in thin slabs per column of cells, for the
    /// porosity that the drag law sees (`fluid.drag_porosity = "layer"`).
    columns: Option<Columns>,
    face_porosity: [Vec<f64>; 3],
    previous_face_porosity: [Vec<f64>; 3],
    /// Particle response B per face node for the coming step, kg.
    response: [Vec<f64>; 3],
    /// The part of `response` from held particles (in a packing or fixed), kg.
    held_response: [Vec<f64>; 3],
    /// Sum of B v over the held particles at each face node (v their mean
    /// velocity over the last interval), N s.
    held_momentum: [Vec<f64>; 3],
    /// Momentum taken ahead by the implicit response, per face node, N s.
    advance: [Vec<f64>; 3],
    /// Volume of the free particles at each face node times the share of a
    /// steady force on them that their drag hands on to the fluid over one
    /// step, m^3 (see [`Fluid::kappa`]).
    pressure_share: [Vec<f64>; 3],
    /// Pressure gradient on the face nodes whose normal velocity is imposed
    /// (walls, inflow faces), Pa/m, from their own momentum balance (zero
    /// on the other nodes; see [`Fluid::hold_boundary_nodes`]).
    boundary_gradient: [Vec<f64>; 3],
    /// Force per unit volume on fluid and particles alike that balances
    /// the suspension's weight along periodic axes, N/m^3.
    pub body_force: Vec3,
    /// The grid's self-mobility (None: no self-correction).
    pub self_mobility: Option<SelfMobility>,
    /// Solid fraction per cell of the held and fixed particles (with the
    /// self-correction only: they screen it).
    held_solid: Vec<f64>,
    components: [Component; 3],
    pressure_matrix: SpdMatrix,
    pressure_solver: CgSolver,
    /// Whether the pressure is fixed somewhere (an outflow face); else it
    /// is anchored in cell 0.
    anchored: bool,
    /// Time of the next exchange, s.
    pub next_exchange: f64,
    /// Fluid steps taken.
    pub steps: u64,
    /// Momentum the exchange gave to fixed boundary nodes (walls, inflow), N s.
    pub boundary_impulse: Vec3,
    /// Fluid volume that has left through outflow faces (the filtrate), m^3.
    pub outflow_volume: f64,
    /// Volume of fluid (suspension) that came in through the inflow faces, m^3.
    pub inflow_volume: f64,
    /// Stage timings.
    pub counters: FluidCounters,
    /// The last step's report.
    pub last: ExchangeReport,
    /// Why the fluid step is what it is (for `sedem check`).
    pub step_reason: String,
    /// Warnings about the grid (cells small or sparsely filled).
    pub warnings: Vec<String>,
    /// How often each safety clamp acted.
    clamps: ClampCounter,
}

impl Fluid {
    /// A fluid at rest on `grid` around `particles`, whose coupling arrays
    /// are filled for the first interval. `gravity` is g_eff per material.
    /// Fails only if the self-mobility's calibration solve fails.
    pub fn new(
        grid: Grid,
        settings: FluidSettings,
        particles: &mut Particles,
        gravity: &[Vec3],
    ) -> Result<Fluid, SolveFailure> {
        let nodes = [0, 1, 2].map(|a| grid.node_count(Lattice::Faces(a)));
        let cells = grid.cell_count();
        let components = [0, 1, 2].map(|a| Self::component(&grid, &settings, a));
        let pressure_matrix = Self::pressure_pattern(&grid);
        let pressure_preconditioning = match settings.preconditioner {
            PressurePreconditioner::Multigrid => {
                Preconditioning::Multigrid(Box::new(Multigrid::new(Self::pressure_structure(&grid))))
            }
            PressurePreconditioner::Ic0 => Preconditioning::IncompleteCholesky,
        };
        let anchored = grid.faces.iter().flatten().any(|f| *f == FluidFace::Outflow);
        let box_volume = grid.cell_volume() * cells as f64;
        let weight: Vec3 =
            (0..particles.len()).map(|k| gravity[particles.material[k] as usize] * particles.mass[k]).sum();
        let body_force = Vec3::from_fn(|a, _| if grid.periodic(a) { -weight[a] / box_volume } else { 0.0 });
        let self_mobility = if settings.self_correction { Some(SelfMobility::measure(grid.spacing)?) } else { None };
        let mut fluid = Fluid {
            velocity: nodes.map(|n| vec![0.0; n]),
            pressure: vec![0.0; cells],
            porosity: vec![1.0; cells],
            previous_porosity: vec![1.0; cells],
            columns: (settings.drag_porosity == DragPorosity::Layer)
                .then(|| Columns::new(&grid, particles.radius.iter().copied().fold(f64::INFINITY, f64::min))),
            face_porosity: nodes.map(|n| vec![1.0; n]),
            previous_face_porosity: nodes.map(|n| vec![1.0; n]),
            response: nodes.map(|n| vec![0.0; n]),
            held_response: nodes.map(|n| vec![0.0; n]),
            held_momentum: nodes.map(|n| vec![0.0; n]),
            advance: nodes.map(|n| vec![0.0; n]),
            pressure_share: nodes.map(|n| vec![0.0; n]),
            boundary_gradient: nodes.map(|n| vec![0.0; n]),
            body_force,
            held_solid: if self_mobility.is_some() { vec![0.0; cells] } else { Vec::new() },
            self_mobility,
            components,
            pressure_matrix,
            // Half the tolerance, so the continuity residual measured after the
            // velocity update (its round-off included) stays within it.
            pressure_solver: CgSolver::new(
                "pressure",
                0.5 * settings.tolerance,
                pressure_preconditioning,
                settings.max_iterations,
            ),
            anchored,
            next_exchange: settings.time_step,
            steps: 0,
            boundary_impulse: Vec3::zeros(),
            outflow_volume: 0.0,
            inflow_volume: 0.0,
            counters: FluidCounters::default(),
            last: ExchangeReport::default(),
            step_reason: String::new(),
            warnings: Vec::new(),
            clamps: ClampCounter::default(),
            settings,
            grid,
        };
        fluid.set_inflow_velocity();
        particles.enable_coupling();
        fluid.deposit_porosity(particles, &|_| {});
        fluid.previous_porosity.clone_from(&fluid.porosity);
        fluid.previous_face_porosity.clone_from(&fluid.face_porosity);
        fluid.hand_to_particles(particles);
        Ok(fluid)
    }

    /// Total solid volume on the cells, m^3 (equals the particles' volume).
    pub fn solid_volume(&self) -> f64 {
        self.porosity.iter().map(|e| (1.0 - e) * self.grid.cell_volume()).sum()
    }

    /// Fluid momentum, N s: rho eps V u summed over each face lattice.
    pub fn momentum(&self) -> Vec3 {
        Vec3::from_fn(|a, _| {
            let lattice = Lattice::Faces(a);
            (0..self.velocity[a].len())
                .map(|n| {
                    self.settings.density
                        * self.face_porosity[a][n]
                        * self.grid.node_volume(lattice, n)
                        * self.velocity[a][n]
                })
                .sum()
        })
    }

    /// Sum of |rho eps V u| over the face nodes, N s (a scale for momentum errors).
    pub fn momentum_scale(&self) -> f64 {
        (0..3)
            .map(|a| {
                let lattice = Lattice::Faces(a);
                (0..self.velocity[a].len())
                    .map(|n| {
                        (self.settings.density
                            * self.face_porosity[a][n]
                            * self.grid.node_volume(lattice, n)
                            * self.velocity[a][n])
                            .abs()
                    })
                    .sum::<f64>()
            })
            .sum()
    }

    /// The fluid step at the end of an interval: takes the particles' drag
    /// impulses, advances the fluid, and hands the particles their fluid
    /// velocity, pressure force and drag factor for the next interval.
    /// `p.held` says which particles are held in a packing (their contacts,
    /// not their drag, set their motion over the coming step).
    pub fn exchange(&mut self, p: &mut Particles, par: Par) -> Result<ExchangeReport, SolveFailure> {
        self.exchange_over_ranks(p, par, &|_| {})
    }

    /// [`Self::exchange`] of one rank of a run on several, whose fluid is
    /// replicated on every rank: each rank deposits its owned particles'
    /// porosity and drag on the grid, `sum` adds the deposits over the
    /// ranks (the same sums on every rank), and every rank then takes the
    /// same fluid step and hands its own particles their share.
    pub fn exchange_over_ranks(
        &mut self,
        p: &mut Particles,
        par: Par,
        sum: SumOverRanks<'_>,
    ) -> Result<ExchangeReport, SolveFailure> {
        let dt = self.settings.time_step;
        let clock = Instant::now();
        std::mem::swap(&mut self.previous_porosity, &mut self.porosity);
        std::mem::swap(&mut self.previous_face_porosity, &mut self.face_porosity);
        self.deposit_porosity(p, sum);
        if let Some(target) = self.settings.inflow_pressure {
            self.hold_inflow_pressure(target);
        }
        self.set_inflow_velocity();
        let t_porosity = clock.elapsed();

        // Momentum the particles took (spread back), and their response.
        let mut taken: [Vec<f64>; 3] = self.velocity.clone().map(|v| vec![0.0; v.len()]);
        // The part of it that held particles took.
        let mut held_taken = taken.clone();
        for field in self
            .response
            .iter_mut()
            .chain(&mut self.pressure_share)
            .chain(&mut self.held_response)
            .chain(&mut self.held_momentum)
        {
            field.iter_mut().for_each(|b| *b = 0.0);
        }
        for k in p.owned() {
            let s = stencils(&self.grid, &p.position[k]);
            let mean_velocity = interval_velocity(p, k, dt);
            let factor = self.drag_factor(p, k, &s);
            p.drag_factor[k] = factor;
            // A free particle's drag impulse grows with the fluid velocity
            // as m (1 - e^(-dt f / tau)) (it follows the fluid); a fixed one,
            // or one held in a packing by its contacts, resists it as
            // m f dt / tau. Taking too little here would hand the rest back
            // explicitly, unstable in beds; too much only slows transients.
            let rate = dt * factor / p.relaxation_time[k];
            let is_held = is_held(p, k);
            let response = p.mass[k] * if is_held { rate } else { -(-rate).exp_m1() };
            // A free particle relaxes to a steady extra force F over the step
            // and hands F dt (1 - (1 - e^(-rate)) / rate) of its impulse on to
            // the fluid through its drag (rate / 2 as rate -> 0, where the
            // quotient loses its digits); a held one hands it to its contacts.
            let handed = if rate < 1e-6 { 0.5 * rate } else { 1.0 + (-rate).exp_m1() / rate };
            let share = if is_held { 0.0 } else { volume(p.radius[k]) * handed };
            for a in 0..3 {
                deposit(&s.faces[a], &mut self.pressure_share[a], share);
                deposit(&s.faces[a], &mut taken[a], p.drag_impulse[k][a]);
                deposit(&s.faces[a], &mut self.response[a], response);
                if is_held {
                    deposit(&s.faces[a], &mut held_taken[a], p.drag_impulse[k][a]);
                    deposit(&s.faces[a], &mut self.held_response[a], response);
                    deposit(&s.faces[a], &mut self.held_momentum[a], response * mean_velocity[a]);
                }
            }
            p.drag_impulse[k] = Vec3::zeros();
        }
        {
            let mut deposits: Vec<&mut Vec<f64>> = taken.iter_mut().chain(held_taken.iter_mut()).collect();
            deposits.extend(self.pressure_share.iter_mut());
            deposits.extend(self.response.iter_mut());
            deposits.extend(self.held_response.iter_mut());
            deposits.extend(self.held_momentum.iter_mut());
            sum_together(&mut deposits, sum);
        }
        let t_drag = clock.elapsed() - t_porosity;

        let old_velocity = self.velocity.clone();
        self.predict(&taken, par)?;
        let t_momentum = clock.elapsed() - t_porosity - t_drag;
        let gradient_before = self.unknown_gradients();
        self.project(par)?;
        let gradient_after = self.unknown_gradients();
        self.hold_boundary_nodes(&taken, &held_taken);
        let t_pressure = clock.elapsed() - t_porosity - t_drag - t_momentum;
        for a in 0..3 {
            for (n, adv) in self.advance[a].iter_mut().enumerate() {
                *adv = if self.components[a].unknown_of[n] == u32::MAX {
                    0.0
                } else {
                    let free = self.response[a][n] - self.held_response[a][n];
                    // The projection moved the fluid by the free particles'
                    // share of the pressure change before their drag brings
                    // it: booked like the response, refunded when it comes.
                    let pressure = self.pressure_share[a][n] * (gradient_after[a][n] - gradient_before[a][n]);
                    self.response[a][n] * self.velocity[a][n] - free * old_velocity[a][n] - self.held_momentum[a][n]
                        + dt * pressure
                };
            }
        }
        if self.settings.inertia {
            let courant = (0..3)
                .map(|a| self.velocity[a].iter().fold(0.0f64, |m, u| m.max(u.abs())) * dt / self.grid.spacing[a])
                .fold(0.0, f64::max);
            if courant > 1.0 {
                return Err(SolveFailure {
                    system: "convection",
                    history: Vec::new(),
                    reason: format!("the Courant number reached {courant:.2} (above 1) with inertia on"),
                });
            }
        }
        self.hand_to_particles(p);
        // The drag's floor acts per particle, so on several ranks each saw
        // its own; the grid's clamps act alike on every rank.
        let mut drag_clamps = [self.clamps.in_this_step(Clamp::DragPorosity) as f64];
        sum(&mut drag_clamps);
        self.clamps.set_in_this_step(Clamp::DragPorosity, drag_clamps[0] as u64);
        self.counters.porosity += t_porosity;
        self.counters.drag += t_drag + (clock.elapsed() - t_porosity - t_drag - t_momentum - t_pressure);
        self.counters.momentum += t_momentum;
        self.counters.pressure += t_pressure;
        self.clamps.end_step();
        self.steps += 1;
        self.next_exchange += dt;
        Ok(self.last)
    }

    /// Pressure gradient on every face node whose velocity is an unknown
    /// of the predictor (0 elsewhere), Pa/m.
    fn unknown_gradients(&self) -> [Vec<f64>; 3] {
        [0, 1, 2].map(|a| {
            (0..self.velocity[a].len())
                .map(|n| if self.components[a].unknown_of[n] == u32::MAX { 0.0 } else { self.pressure_gradient(a, n) })
                .collect()
        })
    }

    /// Cell-centred interstitial velocity component `a` (the mean of the
    /// cell's two faces), m/s.
    pub fn cell_velocity(&self, a: usize) -> Vec<f64> {
        (0..self.grid.cell_count())
            .map(|c| {
                let (m, q) = self.cell_faces(c, a);
                0.5 * (self.velocity[a][m] + self.velocity[a][q])
            })
            .collect()
    }

    /// Solver statistics: pressure, then x-, y-, z-momentum.
    pub fn solver_stats(&self) -> [SolveStats; 4] {
        [
            self.pressure_solver.stats,
            self.components[0].solver.stats,
            self.components[1].solver.stats,
            self.components[2].solver.stats,
        ]
    }

    /// Largest fluid speed, m/s.
    pub fn max_speed(&self) -> f64 {
        self.velocity.iter().flatten().fold(0.0f64, |m, u| m.max(u.abs()))
    }

    /// How often each safety clamp has acted so far.
    pub fn clamps(&self) -> ClampCounts {
        self.clamps.counts()
    }
}

impl Persist for Fluid {
    /// The fields and everything booked between exchanges; the grid's
    /// matrices and the self-mobility come from the case. The inflow faces'
    /// speeds are stored: a constant-pressure inflow changes them.
    fn save(&self, out: &mut Encoder) {
        out.section("fluid");
        for field in self.velocity.iter() {
            out.values(field);
        }
        for field in [&self.pressure, &self.porosity, &self.previous_porosity, &self.held_solid] {
            out.values(field);
        }
        let face_fields = [
            &self.face_porosity,
            &self.previous_face_porosity,
            &self.response,
            &self.held_response,
            &self.held_momentum,
            &self.advance,
            &self.pressure_share,
            &self.boundary_gradient,
        ];
        for field in face_fields.into_iter().flatten() {
            out.values(field);
        }
        let inflow: Vec<f64> = self
            .grid
            .faces
            .iter()
            .flatten()
            .map(|face| if let FluidFace::Inflow(q) = face { *q } else { f64::NAN })
            .collect();
        out.values(&inflow);
        out.value(self.next_exchange);
        out.value(self.steps);
        out.value(self.boundary_impulse);
        out.value(self.outflow_volume);
        out.value(self.inflow_volume);
        out.value(self.last.divergence);
        out.value(self.last.relative_divergence);
        out.value(self.last.max_speed);
        self.pressure_solver.stats.save(out);
        for component in &self.components {
            component.solver.stats.save(out);
        }
        let c = &self.counters;
        for stage in [c.porosity, c.drag, c.momentum, c.pressure] {
            out.value(stage.as_nanos());
        }
        self.clamps.save(out);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("fluid")?;
        for (a, field) in self.velocity.iter_mut().enumerate() {
            input.values_exact(field, &format!("fluid velocity on the faces normal to axis {a}"))?;
        }
        input.values_exact(&mut self.pressure, "pressure field")?;
        input.values_exact(&mut self.porosity, "porosity field")?;
        input.values_exact(&mut self.previous_porosity, "porosity field")?;
        input.values_exact(&mut self.held_solid, "held solid fraction field")?;
        let face_fields = [
            &mut self.face_porosity,
            &mut self.previous_face_porosity,
            &mut self.response,
            &mut self.held_response,
            &mut self.held_momentum,
            &mut self.advance,
            &mut self.pressure_share,
            &mut self.boundary_gradient,
        ];
        for field in face_fields.into_iter().flatten() {
            input.values_exact(field, "face field")?;
        }
        let mut inflow = [0.0; 6];
        input.values_exact(&mut inflow, "inflow speeds")?;
        for (face, q) in self.grid.faces.iter_mut().flatten().zip(inflow) {
            if let FluidFace::Inflow(speed) = face {
                *speed = q;
            }
        }
        self.next_exchange = input.value()?;
        self.steps = input.value()?;
        self.boundary_impulse = input.value()?;
        self.outflow_volume = input.value()?;
        self.inflow_volume = input.value()?;
        self.last = ExchangeReport {
            divergence: input.value()?,
            relative_divergence: input.value()?,
            max_speed: input.value()?,
        };
        self.pressure_solver.stats.restore(input)?;
        for component in &mut self.components {
            component.solver.stats.restore(input)?;
        }
        let mut stages = [Duration::ZERO; 4];
        for stage in &mut stages {
            *stage = Duration::from_nanos(input.value::<u128>()? as u64);
        }
        let [porosity, drag, momentum, pressure] = stages;
        self.counters = FluidCounters { porosity, drag, momentum, pressure };
        self.clamps.restore(input)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In a uniform shear u = (gamma z, 0, 0) plus a solid-body rotation
    /// about z, u += Omega (-y, x, 0), the fluid spin is (0, gamma / 2, Omega)
    /// everywhere away from the walls (to round-off: the fields are linear).
    #[test]
    fn spin_is_half_the_vorticity_of_linear_flows() {
        let grid = Grid {
            origin: Vec3::zeros(),
            cells: [6, 6, 6],
            spacing: Vec3::new(1e-3, 1e-3, 1e-3),
            faces: [[FluidFace::Wall; 2]; 3],
        };
        let settings = FluidSettings {
            density: 1000.0,
            viscosity: 1e-3,
            drag: DragLaw::Stokes,
            time_step: 1e-3,
            tolerance: 1e-10,
            max_iterations: 100,
            inertia: false,
            warm_start: true,
            self_correction: false,
            drag_porosity: DragPorosity::Cell,
            preconditioner: PressurePreconditioner::default(),
            medium_resistance: 0.0,
            inflow_pressure: None,
        };
        let mut fluid = Fluid::new(grid, settings, &mut Particles::default(), &[]).expect("fluid");
        let (gamma, omega) = (3.0, 5.0);
        for a in 0..3 {
            for n in 0..fluid.velocity[a].len() {
                let x = fluid.grid.node_position(Lattice::Faces(a), n);
                fluid.velocity[a][n] = [gamma * x.z - omega * x.y, omega * x.x, 0.0][a];
            }
        }
        let spin = fluid.spin_at(&Vec3::new(2.6e-3, 3.1e-3, 2.9e-3));
        assert!((spin - Vec3::new(0.0, 0.5 * gamma, omega)).norm() < 1e-9, "{spin:?}");
    }
}
