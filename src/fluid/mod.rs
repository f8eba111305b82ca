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
//! diagonal (a particle held in a packing resists as m f dt / tau). The
//! drag so charged ahead is booked and refunded in the next step against
//! the impulse the particles really took, so the exchange stays exactly
//! momentum-conserving ([`Fluid::momentum_in_transit`]).

// The lattice loops index several parallel arrays (velocity, porosity,
// response...) by component and node.
#![allow(clippy::needless_range_loop)]

pub mod drag;
pub mod grid;
pub mod linsolve;

use crate::geometry::Vec3;
use crate::particles::Particles;
use drag::DragLaw;
use faer::Par;
use grid::{FluidFace, Grid, Lattice, Stencil};
use linsolve::{CgSolver, SolveFailure, SolveStats, SpdMatrix};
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
    /// zero; `benches/coupled.rs` compares the two).
    pub warm_start: bool,
    /// Correct the drag for the particle's own disturbance of the grid
    /// velocity (the self-induced velocity, see [`SelfMobility`]).
    pub self_correction: bool,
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

/// One velocity component's predictor system.
#[derive(Debug, Clone)]
struct Component {
    /// Lattice node of each unknown.
    unknowns: Vec<u32>,
    /// Unknown of each lattice node (`u32::MAX`: fixed or outflow node).
    unknown_of: Vec<u32>,
    /// The matrix; its values are `viscous` plus the inertia and particle
    /// response on the diagonal.
    matrix: SpdMatrix,
    viscous: Vec<f64>,
    /// For each unknown, the boundary nodes whose value enters its
    /// viscous term, with coefficient (dt mu V / h^2, kg/s).
    known: Vec<Vec<(u32, f64)>>,
    /// For each outflow node, the unknown it copies (zero normal gradient).
    outflow_source: Vec<(u32, u32)>,
    /// Per lattice node: whether the projection moves it (unknowns and
    /// outflow nodes; not walls or inflow faces).
    projected: Vec<bool>,
    solver: CgSolver,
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
    /// Force per unit volume on fluid and particles alike that balances
    /// the suspension's weight along periodic axes, N/m^3.
    pub body_force: Vec3,
    /// The grid's self-mobility (None: no self-correction).
    pub self_mobility: Option<SelfMobility>,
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
}

/// A particle's stencils on the four lattices.
struct Stencils {
    cells: Stencil,
    faces: [Stencil; 3],
}

fn stencils(grid: &Grid, x: &Vec3) -> Stencils {
    Stencils {
        cells: grid.stencil(Lattice::Cells, x),
        faces: [0, 1, 2].map(|a| grid.momentum_stencil(Lattice::Faces(a), x)),
    }
}

#[inline]
fn sample(stencil: &Stencil, field: &[f64]) -> f64 {
    stencil.iter().map(|&(n, w)| w * field[n as usize]).sum()
}

#[inline]
fn deposit(stencil: &Stencil, field: &mut [f64], amount: f64) {
    for &(n, w) in stencil {
        field[n as usize] += w * amount;
    }
}

/// Porosity of each cell of `grid` from the particles alone (the coupled
/// fluid's kernel: solid volume is conserved to round-off).
pub fn cell_porosity(grid: &Grid, p: &Particles) -> Vec<f64> {
    let mut solid = vec![0.0; grid.cell_count()];
    for k in 0..p.len() {
        deposit(&grid.stencil(Lattice::Cells, &p.position[k]), &mut solid, volume(p.radius[k]));
    }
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

fn volume(r: f64) -> f64 {
    4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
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
            face_porosity: nodes.map(|n| vec![1.0; n]),
            previous_face_porosity: nodes.map(|n| vec![1.0; n]),
            response: nodes.map(|n| vec![0.0; n]),
            held_response: nodes.map(|n| vec![0.0; n]),
            held_momentum: nodes.map(|n| vec![0.0; n]),
            advance: nodes.map(|n| vec![0.0; n]),
            body_force,
            self_mobility,
            components,
            pressure_matrix,
            // Half the tolerance, so the continuity residual measured after the
            // velocity update (its round-off included) stays within it.
            pressure_solver: CgSolver::new("pressure", 0.5 * settings.tolerance, true, settings.max_iterations),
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
            settings,
            grid,
        };
        fluid.set_inflow_velocity();
        particles.enable_coupling();
        fluid.deposit_porosity(particles);
        fluid.previous_porosity.clone_from(&fluid.porosity);
        fluid.previous_face_porosity.clone_from(&fluid.face_porosity);
        fluid.hand_to_particles(particles);
        Ok(fluid)
    }

    /// Builds the predictor system of velocity component `a`.
    fn component(grid: &Grid, settings: &FluidSettings, a: usize) -> Component {
        let lattice = Lattice::Faces(a);
        let d = grid.dims(lattice);
        let n = grid.node_count(lattice);
        let mut unknown_of = vec![u32::MAX; n];
        let mut unknowns = Vec::new();
        for node in 0..n {
            if grid.boundary_side(lattice, node).is_none() {
                unknown_of[node] = unknowns.len() as u32;
                unknowns.push(node as u32);
            }
        }
        let c = |b: usize| settings.time_step * settings.viscosity * grid.cell_volume() / grid.spacing[b].powi(2);
        // (row, column or None for the diagonal, value) and known couplings.
        let mut entries: Vec<(usize, usize, f64)> = Vec::new();
        let mut known = vec![Vec::new(); unknowns.len()];
        for (row, &node) in unknowns.iter().enumerate() {
            let node = node as usize;
            let idx = [node % d[0], (node / d[0]) % d[1], node / (d[0] * d[1])];
            for b in 0..3 {
                for step in [-1i64, 1] {
                    let target = idx[b] as i64 + step;
                    let coefficient = c(b);
                    if grid.periodic(b) {
                        let mut j = idx;
                        j[b] = target.rem_euclid(d[b] as i64) as usize;
                        let other = Grid::index(d, j[0], j[1], j[2]);
                        if other != node {
                            entries.push((row, row, coefficient));
                            entries.push((row, unknown_of[other] as usize, -coefficient));
                        }
                        continue;
                    }
                    if (0..d[b] as i64).contains(&target) {
                        let mut j = idx;
                        j[b] = target as usize;
                        let other = Grid::index(d, j[0], j[1], j[2]);
                        entries.push((row, row, coefficient));
                        match unknown_of[other] {
                            u32::MAX => {
                                let side = usize::from(step > 0);
                                if grid.faces[a][side] == FluidFace::Outflow {
                                    // Zero normal gradient: the coupling cancels.
                                    entries.push((row, row, -coefficient));
                                } else {
                                    known[row].push((other as u32, coefficient));
                                }
                            }
                            u => entries.push((row, u as usize, -coefficient)),
                        }
                    } else {
                        // Ghost beyond a bounded face, tangential to it.
                        let side = usize::from(step > 0);
                        if grid.faces[b][side] != FluidFace::Outflow {
                            entries.push((row, row, 2.0 * coefficient));
                        }
                    }
                }
            }
        }
        let size = unknowns.len();
        let mut pattern: Vec<Vec<usize>> = (0..size).map(|i| vec![i]).collect();
        for &(r, col, _) in &entries {
            pattern[r].push(col);
        }
        let mut matrix = SpdMatrix::with_pattern(size, |i| pattern[i].clone());
        for &(r, col, v) in &entries {
            let k = matrix.entry(r, col);
            matrix.values_mut()[k] += v;
        }
        let viscous = matrix.values_mut().to_vec();
        let mut outflow_source = Vec::new();
        for node in 0..n {
            if let Some(side) = grid.boundary_side(lattice, node)
                && grid.faces[a][side] == FluidFace::Outflow
            {
                let stride = [1, d[0], d[0] * d[1]][a];
                let inner = if side == 0 { node + stride } else { node - stride };
                if unknown_of[inner] != u32::MAX {
                    outflow_source.push((node as u32, unknown_of[inner]));
                }
            }
        }
        let mut projected: Vec<bool> = unknown_of.iter().map(|&u| u != u32::MAX).collect();
        for &(node, _) in &outflow_source {
            projected[node as usize] = true;
        }
        Component {
            unknowns,
            unknown_of,
            matrix,
            viscous,
            known,
            projected,
            outflow_source,
            solver: CgSolver::new(
                ["x-momentum", "y-momentum", "z-momentum"][a],
                settings.tolerance,
                false,
                settings.max_iterations,
            ),
        }
    }

    /// The pressure matrix's pattern: each cell and its face neighbours.
    fn pressure_pattern(grid: &Grid) -> SpdMatrix {
        let d = grid.cells;
        SpdMatrix::with_pattern(grid.cell_count(), |c| {
            let idx = [c % d[0], (c / d[0]) % d[1], c / (d[0] * d[1])];
            let mut cols = vec![c];
            for b in 0..3 {
                for step in [-1i64, 1] {
                    let t = idx[b] as i64 + step;
                    let t = if grid.periodic(b) { t.rem_euclid(d[b] as i64) } else { t };
                    if (0..d[b] as i64).contains(&t) {
                        let mut j = idx;
                        j[b] = t as usize;
                        cols.push(Grid::index(d, j[0], j[1], j[2]));
                    }
                }
            }
            cols
        })
    }

    /// Velocity of inflow faces: the superficial speed over the face porosity.
    fn set_inflow_velocity(&mut self) {
        for a in 0..3 {
            let lattice = Lattice::Faces(a);
            for node in 0..self.velocity[a].len() {
                if let Some(side) = self.grid.boundary_side(lattice, node)
                    && let FluidFace::Inflow(speed) = self.grid.faces[a][side]
                {
                    let inward = if side == 0 { 1.0 } else { -1.0 };
                    self.velocity[a][node] = inward * speed / self.face_porosity[a][node].max(1e-3);
                }
            }
        }
    }

    fn deposit_porosity(&mut self, p: &Particles) {
        self.porosity = cell_porosity(&self.grid, p);
        for f in &mut self.face_porosity {
            f.iter_mut().for_each(|e| *e = 0.0);
        }
        for k in 0..p.len() {
            let v = volume(p.radius[k]);
            for a in 0..3 {
                deposit(&self.grid.stencil(Lattice::Faces(a), &p.position[k]), &mut self.face_porosity[a], v);
            }
        }
        for a in 0..3 {
            let lattice = Lattice::Faces(a);
            for (n, e) in self.face_porosity[a].iter_mut().enumerate() {
                *e = 1.0 - *e / self.grid.node_volume(lattice, n);
            }
        }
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

    /// Momentum booked but not yet delivered, N s: what the implicit
    /// particle response took from the fluid ahead of the particles, and the
    /// pressure impulse the particles will receive in the coming interval.
    /// Particles + fluid + this is what the exchange conserves.
    pub fn momentum_in_transit(&self, p: &Particles) -> Vec3 {
        let ahead = Vec3::from_fn(|a, _| self.advance[a].iter().sum());
        let pending: Vec3 = (0..p.len()).map(|k| p.fluid_acceleration[k] * p.mass[k]).sum::<Vec3>()
            - self.body_force * (0..p.len()).map(|k| volume(p.radius[k])).sum::<f64>();
        ahead + pending * self.settings.time_step
    }

    /// The fluid step at the end of an interval: takes the particles' drag
    /// impulses, advances the fluid, and hands the particles their fluid
    /// velocity, pressure force and drag factor for the next interval.
    /// `p.held` says which particles are held in a packing (their contacts,
    /// not their drag, set their motion over the coming step).
    pub fn exchange(&mut self, p: &mut Particles, par: Par) -> Result<ExchangeReport, SolveFailure> {
        let dt = self.settings.time_step;
        let clock = Instant::now();
        std::mem::swap(&mut self.previous_porosity, &mut self.porosity);
        std::mem::swap(&mut self.previous_face_porosity, &mut self.face_porosity);
        self.deposit_porosity(p);
        if let Some(target) = self.settings.inflow_pressure {
            self.hold_inflow_pressure(target);
        }
        self.set_inflow_velocity();
        let t_porosity = clock.elapsed();

        // Momentum the particles took (spread back), and their response.
        let mut taken: [Vec<f64>; 3] = self.velocity.clone().map(|v| vec![0.0; v.len()]);
        for field in self.response.iter_mut().chain(&mut self.held_response).chain(&mut self.held_momentum) {
            field.iter_mut().for_each(|b| *b = 0.0);
        }
        for k in 0..p.len() {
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
            let is_held = p.inv_mass[k] == 0.0 || p.held[k];
            let response = p.mass[k] * if is_held { rate } else { -(-rate).exp_m1() };
            for a in 0..3 {
                deposit(&s.faces[a], &mut taken[a], p.drag_impulse[k][a]);
                deposit(&s.faces[a], &mut self.response[a], response);
                if is_held {
                    deposit(&s.faces[a], &mut self.held_response[a], response);
                    deposit(&s.faces[a], &mut self.held_momentum[a], response * mean_velocity[a]);
                }
            }
            p.drag_impulse[k] = Vec3::zeros();
        }
        let t_drag = clock.elapsed() - t_porosity;

        let old_velocity = self.velocity.clone();
        self.predict(&taken, par)?;
        let t_momentum = clock.elapsed() - t_porosity - t_drag;
        self.project(par)?;
        let t_pressure = clock.elapsed() - t_porosity - t_drag - t_momentum;
        for a in 0..3 {
            for (n, adv) in self.advance[a].iter_mut().enumerate() {
                *adv = if self.components[a].unknown_of[n] == u32::MAX {
                    0.0
                } else {
                    let free = self.response[a][n] - self.held_response[a][n];
                    self.response[a][n] * self.velocity[a][n] - free * old_velocity[a][n] - self.held_momentum[a][n]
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
        self.counters.porosity += t_porosity;
        self.counters.drag += t_drag + (clock.elapsed() - t_porosity - t_drag - t_momentum - t_pressure);
        self.counters.momentum += t_momentum;
        self.counters.pressure += t_pressure;
        self.steps += 1;
        self.next_exchange += dt;
        Ok(self.last)
    }

    /// Drag factor of particle `k` for the coming interval: the case's law
    /// at the local porosity and slip, against the undisturbed velocity
    /// (self-induced velocity removed, as screened by the neighbours).
    fn drag_factor(&self, p: &Particles, k: usize, s: &Stencils) -> f64 {
        let eps = sample(&s.cells, &self.porosity).clamp(1e-3, 1.0);
        let law = self.settings.drag;
        let d = 2.0 * p.radius[k];
        let slip = p.fluid_velocity[k] - p.velocity[k];
        let re = if law.needs_reynolds() {
            self.settings.density * d * eps * slip.norm() / self.settings.viscosity
        } else {
            0.0
        };
        let f = law.factor(eps, re);
        let Some(mobility) = &self.self_mobility else { return f };
        let alpha = mobility.alpha_per_diameter(&s.faces, &slip) * d;
        // The trilinear kernel's width per axis is h / sqrt(6); the Brinkman
        // length of the neighbours' drag is l = d / sqrt(18 f (1 - eps)).
        // Only the neighbours screen: the particle's own deposit is taken out.
        let own = volume(p.radius[k]) * s.cells.iter().map(|&(_, w)| w * w).sum::<f64>() / self.grid.cell_volume();
        let neighbours = (1.0 - eps - own).max(0.0);
        let sigma = self.grid.cell_volume().cbrt() / 6f64.sqrt();
        let screen = screening(sigma * (18.0 * f * neighbours).sqrt() / d);
        f / (1.0 - screen * alpha * f).max(0.5)
    }

    /// Momentum predictor: (F' + B) u* - dt mu V L u* = F u + B_free u +
    /// sum(B_held v) - taken + advance + dt eps V (body force - grad p_old).
    /// The coming step's drag is charged now, at the new velocity, and
    /// refunded (`advance`) when the next step subtracts the impulse the
    /// particles really took: for a free particle, which follows the fluid,
    /// its change B (u* - u); for a held one, which stays, all of it,
    /// B (u* - v), v its mean velocity over the last interval. Charging a held particle only the change would leave the
    /// drag of the old velocity explicit: in a bed, where B dominates, that
    /// makes u_new = v + (u - u_old), an undamped oscillation of period six
    /// steps, which the particles' lag made grow until the bed blew up. Keeping the old
    /// pressure gradient here (incremental pressure correction) makes a
    /// steady state the exact discrete steady flow, whatever the step; the
    /// non-incremental form would smear the pressure over sqrt(dt mu / rho).
    fn predict(&mut self, taken: &[Vec<f64>; 3], par: Par) -> Result<(), SolveFailure> {
        let (rho, dt) = (self.settings.density, self.settings.time_step);
        for a in 0..3 {
            let lattice = Lattice::Faces(a);
            let gradient: Vec<f64> = (0..self.velocity[a].len()).map(|n| self.pressure_gradient(a, n)).collect();
            let convection = if self.settings.inertia { self.convection(a) } else { Vec::new() };
            let comp = &mut self.components[a];
            let size = comp.unknowns.len();
            let mut rhs = vec![0.0; size];
            let mut x = vec![0.0; size];
            comp.matrix.values_mut().copy_from_slice(&comp.viscous);
            for (row, &node) in comp.unknowns.iter().enumerate() {
                let n = node as usize;
                let v = self.grid.node_volume(lattice, n);
                let inertia_new = rho * self.face_porosity[a][n] * v;
                let inertia_old = rho * self.previous_face_porosity[a][n] * v;
                let b = self.response[a][n];
                let diag = comp.matrix.diagonal_entry(row);
                comp.matrix.values_mut()[diag] += inertia_new + b;
                let u = self.velocity[a][n];
                let eps = self.face_porosity[a][n];
                let free = b - self.held_response[a][n];
                rhs[row] = (inertia_old + free) * u + self.held_momentum[a][n] - taken[a][n]
                    + self.advance[a][n]
                    + dt * eps * v * (self.body_force[a] - gradient[n])
                    - convection.get(n).map_or(0.0, |c| dt * rho * v * c)
                    + comp.known[row].iter().map(|&(m, c)| c * self.velocity[a][m as usize]).sum::<f64>();
                x[row] = u;
            }
            for (n, t) in taken[a].iter().enumerate() {
                if comp.unknown_of[n] == u32::MAX {
                    self.boundary_impulse[a] -= t;
                }
            }
            comp.solver.solve(&comp.matrix, &rhs, &mut x, par)?;
            for (row, &node) in comp.unknowns.iter().enumerate() {
                self.velocity[a][node as usize] = x[row];
            }
            for &(node, source) in &comp.outflow_source {
                self.velocity[a][node as usize] = x[source as usize];
            }
        }
        Ok(())
    }

    /// Convective term div(eps u u_a) at each node of lattice `a` (m/s^2,
    /// zero on boundary nodes): first-order upwind fluxes through the faces
    /// of the node's control volume. In flux form every face's flux leaves
    /// one node and enters its neighbour, so momentum is conserved.
    fn convection(&self, a: usize) -> Vec<f64> {
        let lattice = Lattice::Faces(a);
        let d = self.grid.dims(lattice);
        let flux = |b: usize, m: usize| self.face_porosity[b][m] * self.velocity[b][m];
        let wrap = |b: usize, i: i64, dims: [usize; 3]| -> Option<usize> {
            if self.grid.periodic(b) {
                Some(i.rem_euclid(dims[b] as i64) as usize)
            } else {
                (0..dims[b] as i64).contains(&i).then_some(i as usize)
            }
        };
        let mut out = vec![0.0; self.velocity[a].len()];
        for (n, c) in out.iter_mut().enumerate() {
            if self.components[a].unknown_of[n] == u32::MAX {
                continue;
            }
            let idx = [n % d[0], (n / d[0]) % d[1], n / (d[0] * d[1])];
            let mut total = 0.0;
            for b in 0..3 {
                let h = self.grid.spacing[b];
                for side in [0i64, 1] {
                    let step = 2 * side - 1;
                    // The neighbour node across this face of the control volume.
                    let neighbour = wrap(b, idx[b] as i64 + step, d).map(|i| {
                        let mut j = idx;
                        j[b] = i;
                        Grid::index(d, j[0], j[1], j[2])
                    });
                    // Volume flux eps u_b through the face.
                    let mass = if b == a {
                        neighbour.map_or(0.0, |m| 0.5 * (flux(a, n) + flux(a, m)))
                    } else {
                        let bd = self.grid.dims(Lattice::Faces(b));
                        let face_index = wrap(b, idx[b] as i64 + side, bd);
                        let mut sum = 0.0;
                        for cell in [idx[a] as i64 - 1, idx[a] as i64] {
                            if let (Some(fi), Some(ci)) = (face_index, wrap(a, cell, bd)) {
                                let mut j = idx;
                                j[b] = fi;
                                j[a] = ci;
                                sum += 0.5 * flux(b, Grid::index(bd, j[0], j[1], j[2]));
                            }
                        }
                        sum
                    };
                    let outward = mass * step as f64;
                    let upwind = if outward >= 0.0 {
                        self.velocity[a][n]
                    } else {
                        match neighbour {
                            Some(m) => self.velocity[a][m],
                            None if self.grid.faces[b][side as usize] == FluidFace::Outflow => self.velocity[a][n],
                            None => 0.0,
                        }
                    };
                    total += outward * upwind / h;
                }
            }
            *c = total;
        }
        out
    }

    /// Coefficient kappa = dt eps^2 V / (F + B) of a face node (m^3 s / kg):
    /// eps u changes by -kappa grad p in the projection.
    fn kappa(&self, a: usize, n: usize) -> f64 {
        let v = self.grid.node_volume(Lattice::Faces(a), n);
        let eps = self.face_porosity[a][n];
        let response = if self.components[a].unknown_of[n] == u32::MAX { 0.0 } else { self.response[a][n] };
        self.settings.time_step * eps * eps * v / (self.settings.density * eps * v + response)
    }

    /// The face nodes of cell `c` along axis `b`: (minus face, plus face).
    fn cell_faces(&self, c: usize, b: usize) -> (usize, usize) {
        let d = self.grid.cells;
        let fd = self.grid.dims(Lattice::Faces(b));
        let idx = [c % d[0], (c / d[0]) % d[1], c / (d[0] * d[1])];
        let mut plus = idx;
        plus[b] += 1;
        if self.grid.periodic(b) {
            plus[b] %= d[b];
        }
        (Grid::index(fd, idx[0], idx[1], idx[2]), Grid::index(fd, plus[0], plus[1], plus[2]))
    }

    /// The cells on the minus and plus side of face node `n` of lattice `b`.
    fn face_cells(&self, b: usize, n: usize) -> (Option<usize>, Option<usize>) {
        let d = self.grid.cells;
        let fd = self.grid.dims(Lattice::Faces(b));
        let idx = [n % fd[0], (n / fd[0]) % fd[1], n / (fd[0] * fd[1])];
        let cell = |i: i64| -> Option<usize> {
            let i = if self.grid.periodic(b) { i.rem_euclid(d[b] as i64) } else { i };
            (0..d[b] as i64).contains(&i).then(|| {
                let mut j = idx;
                j[b] = i as usize;
                Grid::index(d, j[0], j[1], j[2])
            })
        };
        (cell(idx[b] as i64 - 1), cell(idx[b] as i64))
    }

    /// Whether the projection moves face node `n` of lattice `b` (all but
    /// walls and inflow faces).
    fn projected(&self, b: usize, n: usize) -> bool {
        self.components[b].projected[n]
    }

    /// Pressure gradient on face node `n` of lattice `b`, Pa/m (zero on
    /// walls and inflow faces, where the normal velocity is imposed). On an
    /// outflow face it is taken across the half cell to the face pressure.
    fn pressure_gradient(&self, b: usize, n: usize) -> f64 {
        self.gradient_to_face(b, n, |side| self.medium_pressure(b, n, side))
    }

    /// As [`Self::pressure_gradient`] with the face pressure `face(side)` on
    /// outflow faces.
    fn gradient_to_face(&self, b: usize, n: usize, face: impl Fn(usize) -> f64) -> f64 {
        let h = self.grid.spacing[b];
        match self.face_cells(b, n) {
            (Some(m), Some(q)) => (self.pressure[q] - self.pressure[m]) / h,
            (None, Some(q)) if self.grid.faces[b][0] == FluidFace::Outflow => (self.pressure[q] - face(0)) / (0.5 * h),
            (Some(m), None) if self.grid.faces[b][1] == FluidFace::Outflow => (face(1) - self.pressure[m]) / (0.5 * h),
            _ => 0.0,
        }
    }

    /// Pressure on the inner side of the filter medium at outflow node `n`
    /// of lattice `b` on `side`, Pa: mu R_m times the outward superficial
    /// velocity (the outlet beyond is at zero).
    fn medium_pressure(&self, b: usize, n: usize, side: usize) -> f64 {
        let outward = if side == 0 { -1.0 } else { 1.0 };
        let resistance = self.settings.viscosity * self.settings.medium_resistance;
        resistance * outward * self.face_porosity[b][n] * self.velocity[b][n]
    }

    /// 1 + kappa (2 / h) mu R_m on an outflow node (1 elsewhere): with the
    /// medium's pressure depending on the face velocity, the projection
    /// solves for that velocity implicitly, which divides its update by this.
    fn medium_factor(&self, b: usize, n: usize) -> f64 {
        if self.settings.medium_resistance == 0.0 || self.components[b].unknown_of[n] != u32::MAX {
            return 1.0;
        }
        1.0 + self.kappa(b, n) * 2.0 / self.grid.spacing[b] * self.settings.viscosity * self.settings.medium_resistance
    }

    /// Mean pressure on the medium side of the outflow faces normal to
    /// `axis` on `side`, Pa (the pressure drop across the medium).
    pub fn medium_pressure_drop(&self, axis: usize, side: usize) -> f64 {
        let lattice = Lattice::Faces(axis);
        let nodes: Vec<usize> =
            (0..self.velocity[axis].len()).filter(|&n| self.grid.boundary_side(lattice, n) == Some(side)).collect();
        nodes.iter().map(|&n| self.medium_pressure(axis, n, side)).sum::<f64>() / nodes.len().max(1) as f64
    }

    /// Horizontal mean of the pressure at height `z` (m) above the grid's
    /// origin, linear between cell-centre layers, Pa.
    pub fn mean_pressure_at(&self, z: f64) -> f64 {
        let [nx, ny, nz] = self.grid.cells;
        let layer = |k: usize| self.pressure[k * nx * ny..(k + 1) * nx * ny].iter().sum::<f64>() / (nx * ny) as f64;
        let s = ((z - self.grid.origin.z) / self.grid.spacing.z - 0.5).clamp(0.0, (nz - 1) as f64);
        let k = (s.floor() as usize).min(nz.saturating_sub(2));
        if nz == 1 {
            return layer(0);
        }
        let w = s - k as f64;
        (1.0 - w) * layer(k) + w * layer(k + 1)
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

    /// Divergence of eps u per cell plus the porosity change rate, 1/s.
    fn continuity_residual(&self) -> Vec<f64> {
        let dt = self.settings.time_step;
        (0..self.grid.cell_count())
            .map(|c| {
                let mut div = (self.porosity[c] - self.previous_porosity[c]) / dt;
                for b in 0..3 {
                    let (m, q) = self.cell_faces(c, b);
                    let flux = |n: usize| self.face_porosity[b][n] * self.velocity[b][n];
                    div += (flux(q) - flux(m)) / self.grid.spacing[b];
                }
                div
            })
            .collect()
    }

    /// Projection: -div(kappa grad p) = -(div(eps u*) + d eps/dt), then
    /// eps u = eps u* - kappa grad p.
    fn project(&mut self, par: Par) -> Result<(), SolveFailure> {
        let cells = self.grid.cell_count();
        let mut values = vec![0.0; self.pressure_matrix.values_mut().len()];
        for c in 0..cells {
            for b in 0..3 {
                let h2 = self.grid.spacing[b].powi(2);
                let (m, q) = self.cell_faces(c, b);
                for (face, other) in [(m, self.face_cells(b, m).0), (q, self.face_cells(b, q).1)] {
                    let kappa = self.kappa(b, face) / h2;
                    match other {
                        Some(o) => {
                            values[self.pressure_matrix.diagonal_entry(c)] += kappa;
                            values[self.pressure_matrix.entry(c, o)] -= kappa;
                        }
                        None => {
                            let side = usize::from(face == q);
                            if self.grid.faces[b][side] == FluidFace::Outflow {
                                values[self.pressure_matrix.diagonal_entry(c)] +=
                                    2.0 * kappa / self.medium_factor(b, face);
                            }
                        }
                    }
                }
            }
        }
        // Take the old pressure gradient back out with the projection's own
        // coefficient, then project with the whole new pressure: in a
        // steady state the two cancel and u* is the answer.
        for b in 0..3 {
            for n in 0..self.velocity[b].len() {
                if self.projected(b, n) {
                    let factor = self.medium_factor(b, n);
                    if factor > 1.0 {
                        // A medium's face pressure follows the face velocity,
                        // which the predictor's copy has replaced: that node
                        // is projected in full, implicitly in its velocity.
                        self.velocity[b][n] /= factor;
                        continue;
                    }
                    let eps = self.face_porosity[b][n].max(1e-3);
                    self.velocity[b][n] += self.kappa(b, n) / eps * self.pressure_gradient(b, n);
                }
            }
        }
        let residual = self.continuity_residual();
        let before = residual.iter().map(|r| r * r).sum::<f64>().sqrt();
        let mut rhs: Vec<f64> = residual.iter().map(|r| -r).collect();
        if !self.anchored {
            // Closed or periodic: p is fixed up to a constant, which cell 0
            // anchors (A_00 doubled keeps every exact solution of the
            // consistent system); the mean of the rhs is round-off.
            let mean = rhs.iter().sum::<f64>() / cells as f64;
            rhs.iter_mut().for_each(|r| *r -= mean);
            values[self.pressure_matrix.diagonal_entry(0)] *= 2.0;
        }
        self.pressure_matrix.values_mut().copy_from_slice(&values);
        let mut p = if self.settings.warm_start { self.pressure.clone() } else { vec![0.0; cells] };
        self.pressure_solver.solve(&self.pressure_matrix, &rhs, &mut p, par)?;
        self.pressure = p;
        for b in 0..3 {
            for n in 0..self.velocity[b].len() {
                if self.projected(b, n) {
                    let eps = self.face_porosity[b][n].max(1e-3);
                    // The medium's share of the gradient is in the factor.
                    let gradient = self.gradient_to_face(b, n, |_| 0.0);
                    self.velocity[b][n] -= self.kappa(b, n) / (eps * self.medium_factor(b, n)) * gradient;
                }
            }
        }
        self.outflow_volume += self.settings.time_step * self.outflow_rate();
        self.inflow_volume += self.settings.time_step * self.inflow_rate();
        let residual = self.continuity_residual();
        let divergence = residual.iter().fold(0.0f64, |m, r| m.max(r.abs()));
        let after = residual.iter().map(|r| r * r).sum::<f64>().sqrt();
        let max_speed = self.velocity.iter().flatten().fold(0.0f64, |m, u| m.max(u.abs()));
        self.last =
            ExchangeReport { divergence, relative_divergence: after / before.max(f64::MIN_POSITIVE), max_speed };
        Ok(())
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

    /// Fluid velocity, pressure-gradient acceleration and drag factor at
    /// each particle for the coming interval.
    fn hand_to_particles(&self, p: &mut Particles) {
        for k in 0..p.len() {
            let s = stencils(&self.grid, &p.position[k]);
            let u = Vec3::from_fn(|a, _| sample(&s.faces[a], &self.velocity[a]));
            // With the face porosity's weights (not folded): the fluid's
            // eps grad p and the spheres' V grad p then sum to grad p.
            let gradient = Vec3::from_fn(|a, _| {
                let share = self.grid.stencil(Lattice::Faces(a), &p.position[k]);
                share.iter().map(|&(n, w)| w * self.pressure_gradient(a, n as usize)).sum::<f64>()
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

    /// Superficial speed of the inflow, m/s (zero without an inflow face).
    pub fn inflow_speed(&self) -> f64 {
        let speeds = self.grid.faces.iter().flatten().filter_map(|f| match f {
            FluidFace::Inflow(q) => Some(*q),
            _ => None,
        });
        speeds.fold(0.0, f64::max)
    }

    /// Volume flow in through the inflow faces, m^3/s.
    pub fn inflow_rate(&self) -> f64 {
        let mut rate = 0.0;
        for a in 0..3 {
            let cells = self.grid.cells[(a + 1) % 3] * self.grid.cells[(a + 2) % 3];
            let area = self.grid.cell_volume() / self.grid.spacing[a] * cells as f64;
            for face in &self.grid.faces[a] {
                if let FluidFace::Inflow(q) = face {
                    rate += q * area;
                }
            }
        }
        rate
    }

    /// Mean pressure of the cell layer at the z_max face, Pa: the pressure
    /// that constant-pressure filtration holds.
    pub fn inflow_pressure(&self) -> f64 {
        let [nx, ny, nz] = self.grid.cells;
        let top = &self.pressure[(nz - 1) * nx * ny..];
        top.iter().sum::<f64>() / top.len() as f64
    }

    /// Sets the inflow rate for the coming step so that the inflow pressure
    /// becomes `target` (Pa). Through medium and cake the creeping flow obeys
    /// Darcy's law, pressure proportional to rate, so the rate is scaled by
    /// target / measured, the factor bounded to [1/2, 2] per step so that a
    /// start-up transient cannot swing it.
    fn hold_inflow_pressure(&mut self, target: f64) {
        let measured = self.inflow_pressure();
        if self.steps == 0 || measured <= 0.0 {
            return;
        }
        let speed = self.inflow_speed() * (target / measured).clamp(0.5, 2.0);
        for face in self.grid.faces.iter_mut().flatten() {
            if let FluidFace::Inflow(q) = face {
                *q = speed;
            }
        }
    }

    /// Volume flow out through the outflow faces, m^3/s.
    pub fn outflow_rate(&self) -> f64 {
        let mut rate = 0.0;
        for a in 0..3 {
            let area = self.grid.cell_volume() / self.grid.spacing[a];
            let lattice = Lattice::Faces(a);
            for (n, u) in self.velocity[a].iter().enumerate() {
                if let Some(side) = self.grid.boundary_side(lattice, n)
                    && self.grid.faces[a][side] == FluidFace::Outflow
                {
                    let outward = if side == 0 { -1.0 } else { 1.0 };
                    rate += outward * self.face_porosity[a][n] * u * area;
                }
            }
        }
        rate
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
}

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
fn screening(x: f64) -> f64 {
    1.0 / (1.0 + std::f64::consts::PI.sqrt() * x + 2.0 * x * x)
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
