//! The case file's schema: one struct per table, every key documented with
//! its unit and default. `deny_unknown_fields` on every table, so that a
//! misspelt key is an error, not a silent default.

use serde::Deserialize;

/// The correction f(eps, Re) of the drag over Stokes drag 3 pi mu d (u - v)
/// on the interstitial slip (its closures: `fluid::drag`). Re is always
/// rho d eps |u - v| / mu, the Reynolds number of the superficial slip; each
/// law's own definition is converted to it. The first three are the
/// creeping-flow (Stokes-limit) forms; the others are the published laws
/// with their finite-Re terms. Sources in docs/model.md ("Drag laws").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DragLaw {
    /// f = 1: single-particle Stokes drag (the paper's law), the Stokes
    /// limit of every law below.
    #[default]
    Stokes,
    /// Stokes-limit form of Di Felice (1994), Int. J. Multiphase Flow 20,
    /// 153: f = eps^(1 - chi), chi = 3.7 - 0.65 exp(-(1.5 - log10 Re)^2 / 2).
    /// It keeps Stokes' drag coefficient where Di Felice has Dallavalle's
    /// C_d: it is the full law ([`DragLaw::DiFeliceFull`]) over C_d Re / 24,
    /// 1/0.96 of it as Re -> 0, 23 % below it at Re = 1 and 48 % at Re = 10.
    DiFelice,
    /// Stokes-limit form for dense beds: Carman–Kozeny,
    /// dp/L = 180 mu U (1-eps)^2 / (eps^3 d^2), which per particle is
    /// f = 10 (1 - eps) / eps; in dilute regions the creeping limit of Wen &
    /// Yu, f = eps^-2.65. The larger of the two is taken, so the law is
    /// continuous (they meet at eps ~ 0.875). Ergun's inertial term and Wen
    /// & Yu's 1 + 0.15 Re^0.687 are left out ([`DragLaw::Gidaspow`] has both).
    CarmanKozeny,
    /// Di Felice (1994) in full: the force 1/2 C_d rho (pi d^2 / 4) U^2
    /// eps^-chi on the superficial slip U = eps |u - v|, with Dallavalle's
    /// C_d = (0.63 + 4.8 / sqrt(Re))^2, so f = (C_d Re / 24) eps^(1 - chi)
    /// (chi as for [`DragLaw::DiFelice`]). Re is Di Felice's. As
    /// CFDEMcoupling's DiFeliceDrag and MFiX-Exa's Dalla Valle C_d Re.
    DiFeliceFull,
    /// Wen & Yu (1966), Chem. Eng. Prog. Symp. Ser. 62, 100, as Gidaspow
    /// (1994) and MFiX write it: beta = 3/4 C_d rho eps (1 - eps) |u - v| /
    /// d eps^-2.65 with the Schiller–Naumann C_d = 24 / Re (1 + 0.15
    /// Re^0.687) (0.44 above Re = 1000) at Re = rho d eps |u - v| / mu, so
    /// f = (1 + 0.15 Re^0.687) eps^-2.65. As MFiX's DRAG_WEN_YU and the
    /// dilute branch of CFDEMcoupling's GidaspowDrag.
    WenYu,
    /// Gidaspow (1994): Ergun's equation for eps <= 0.8,
    /// beta = 150 (1 - eps)^2 mu / (eps d^2) + 1.75 (1 - eps) rho |u - v| / d,
    /// so f = 25/3 (1 - eps) / eps + (1.75 / 18) Re / eps, and
    /// [`DragLaw::WenYu`] above. The switch is kept as published (MFiX
    /// GIDASPOW, CFDEMcoupling GidaspowDrag): f jumps by -13 % at eps = 0.8
    /// in the Stokes limit. [`DragLaw::GidaspowBlend`] is the smooth form.
    Gidaspow,
    /// Gidaspow's two branches blended smoothly (Lu & Gidaspow 2003, MFiX
    /// GIDASPOW_BLEND and MFiX-Exa): f = (1 - w) f_Ergun + w f_WenYu,
    /// w = 1/2 + arctan(262.5 (eps - 0.8)) / pi.
    GidaspowBlend,
    /// Beetstra, van der Hoef & Kuipers (2007), AIChE J. 53, 489, eq. 17:
    /// the drag over Stokes drag on the superficial slip, F = F0 + F1 with
    /// F0 = 10 phi / eps^2 + eps^2 (1 + 1.5 sqrt(phi)) (van der Hoef et al.
    /// 2005) and F1 = 0.413 Re / (24 eps^2) (1/eps + 3 phi eps + 8.4
    /// Re^-0.343) / (1 + 10^(3 phi) Re^(-(1 + 4 phi)/2)), phi = 1 - eps, Re
    /// theirs (the superficial one); f = eps F. As OpenFOAM's Beetstra
    /// (CdRe = 24 eps F) and MFiX-Exa's BVK (18 mu eps F / d^2 per particle
    /// volume).
    Beetstra,
}

impl DragLaw {
    /// Name as in the case file.
    pub fn name(self) -> &'static str {
        match self {
            DragLaw::Stokes => "stokes",
            DragLaw::DiFelice => "di_felice",
            DragLaw::CarmanKozeny => "carman_kozeny",
            DragLaw::DiFeliceFull => "di_felice_full",
            DragLaw::WenYu => "wen_yu",
            DragLaw::Gidaspow => "gidaspow",
            DragLaw::GidaspowBlend => "gidaspow_blend",
            DragLaw::Beetstra => "beetstra",
        }
    }

    /// Whether this is a creeping-flow (Stokes-limit) form, without the
    /// growth of the drag with the Reynolds number.
    pub fn is_stokes_limit(self) -> bool {
        matches!(self, DragLaw::Stokes | DragLaw::DiFelice | DragLaw::CarmanKozeny)
    }
}

/// The porosity the drag law sees (coupled runs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DragPorosity {
    /// The cell porosity interpolated at the particle's centre with the
    /// grid's kernel.
    #[default]
    Cell,
    /// The porosity of the horizontal layer the particle sits in (a hat of
    /// half-width d along z), with the law's resistance carried over to the
    /// grid's flow: a cake's or bed's sharp top keeps its resistance.
    Layer,
}

/// The preconditioner of the pressure solve's conjugate gradient (coupled runs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum PressurePreconditioner {
    /// A geometric multigrid V-cycle on the fluid grid (`fluid::multigrid`).
    #[default]
    Multigrid,
    /// An incomplete Cholesky factor IC(0) of the matrix (Jacobi where it
    /// breaks down).
    Ic0,
}

/// What a face of the domain box does to particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Face {
    /// A fixed plane: Hertz contact with R* = r and the wall pair modulus of
    /// `[wall]` (default: a half-space of the particle's own material).
    #[default]
    Wall,
    /// Particles that cross it leave the simulation (counted as lost).
    Open,
    /// Joined to the opposite face (x and y only; both faces must say so).
    Periodic,
}

/// Boundary behaviour of the six faces of the domain box.
#[derive(Debug, Clone, Copy, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Boundaries {
    /// Face at x = min.x.
    #[serde(default)]
    pub x_min: Face,
    /// Face at x = max.x.
    #[serde(default)]
    pub x_max: Face,
    /// Face at y = min.y.
    #[serde(default)]
    pub y_min: Face,
    /// Face at y = max.y.
    #[serde(default)]
    pub y_max: Face,
    /// Face at z = min.z (the floor when gravity is along -z).
    #[serde(default)]
    pub z_min: Face,
    /// Face at z = max.z.
    #[serde(default)]
    pub z_max: Face,
}

impl Boundaries {
    /// The (min, max) faces of `axis` (0 = x, 1 = y, 2 = z).
    pub fn axis(&self, axis: usize) -> (Face, Face) {
        match axis {
            0 => (self.x_min, self.x_max),
            1 => (self.y_min, self.y_max),
            _ => (self.z_min, self.z_max),
        }
    }

    /// Whether `axis` is periodic.
    pub fn periodic(&self, axis: usize) -> bool {
        self.axis(axis).0 == Face::Periodic
    }
}

/// `[domain]`: the simulation box.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    /// Lower corner, m.
    pub min: [f64; 3],
    /// Upper corner, m.
    pub max: [f64; 3],
    /// What each face does.
    #[serde(default)]
    pub boundaries: Boundaries,
}

/// `[fluid]`: the fluid the particles move in.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidSpec {
    /// Dynamic viscosity, Pa s. Zero switches Stokes drag off (inviscid).
    pub viscosity: f64,
    /// Fluid density, kg/m^3. Given: buoyancy acts; absent: none (the paper).
    pub density: Option<f64>,
    /// Two-way coupling to a fluid grid (default false: fluid at rest, the
    /// paper's pure-Stokes model). Needs `density` and `cell_size`.
    #[serde(default)]
    pub coupling: bool,
    /// Fluid grid cell edge, m (coupled runs): each axis gets
    /// round(length / cell_size) cells.
    pub cell_size: Option<f64>,
    /// Fluid step: `"auto"` (from the coupling limits) or seconds.
    #[serde(default = "default_time_step")]
    pub time_step: TimeStepSpec,
    /// Correction of the drag over Stokes drag: the creeping-flow forms
    /// `stokes` (default), `di_felice`, `carman_kozeny`, and the laws with
    /// their finite-Reynolds terms `di_felice_full`, `wen_yu`, `gidaspow`,
    /// `gidaspow_blend`, `beetstra`.
    #[serde(default)]
    pub drag: DragLaw,
    /// Fluid inertia: convection on (true) or creeping flow (false, default).
    #[serde(default)]
    pub inertia: bool,
    /// Iteration limit of each CG solve (default 2000); a solve that does
    /// not converge within it stops the run with its residual history.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
    /// Relative tolerance of the fluid's CG solves (default 1e-10).
    #[serde(default = "default_fluid_tolerance")]
    pub tolerance: f64,
    /// Correct the drag for the particle's own disturbance of the grid
    /// velocity (default true).
    #[serde(default = "default_true")]
    pub self_correction: bool,
    /// The porosity the drag law sees: `cell` (default) or `layer`.
    #[serde(default)]
    pub drag_porosity: DragPorosity,
    /// The pressure solve's preconditioner: `multigrid` (default) or `ic0`.
    #[serde(default)]
    pub preconditioner: PressurePreconditioner,
    /// Superficial speed of the fluid entering through `inflow` faces, m/s
    /// (constant-rate filtration).
    pub inflow_velocity: Option<f64>,
    /// Pressure of the fluid entering through the z_max inflow face above
    /// the outlet's, Pa (constant-pressure filtration, instead of
    /// `inflow_velocity`): the inflow rate follows the resistance of medium
    /// and cake. Needs a `[filter]` with a positive resistance.
    pub inflow_pressure: Option<f64>,
    /// What each face does to the fluid (default: walls stay walls, open
    /// faces become outflow at fixed pressure, periodic stays periodic).
    #[serde(default)]
    pub boundaries: FluidBoundaries,
}

fn default_max_iterations() -> usize {
    2000
}
fn default_fluid_tolerance() -> f64 {
    1e-10
}
fn default_true() -> bool {
    true
}

/// What a face of the domain does to the fluid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FluidFaceSpec {
    /// No-slip, impermeable.
    Wall,
    /// Joined to the opposite face (must match the domain).
    Periodic,
    /// Fluid enters at `fluid.inflow_velocity`.
    Inflow,
    /// Fixed pressure: fluid leaves (a wall for particles that lets fluid
    /// through is a filter medium).
    Outflow,
}

/// `[fluid.boundaries]`: per-face overrides of the fluid's boundaries.
#[derive(Debug, Clone, Copy, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct FluidBoundaries {
    /// Face at x = min.x.
    pub x_min: Option<FluidFaceSpec>,
    /// Face at x = max.x.
    pub x_max: Option<FluidFaceSpec>,
    /// Face at y = min.y.
    pub y_min: Option<FluidFaceSpec>,
    /// Face at y = max.y.
    pub y_max: Option<FluidFaceSpec>,
    /// Face at z = min.z.
    pub z_min: Option<FluidFaceSpec>,
    /// Face at z = max.z.
    pub z_max: Option<FluidFaceSpec>,
}

impl FluidBoundaries {
    /// The (min, max) overrides of `axis`.
    pub fn axis(&self, axis: usize) -> (Option<FluidFaceSpec>, Option<FluidFaceSpec>) {
        match axis {
            0 => (self.x_min, self.x_max),
            1 => (self.y_min, self.y_max),
            _ => (self.z_min, self.z_max),
        }
    }
}

impl CaseFile {
    /// The fluid's behaviour on face `side` (0 = min, 1 = max) of `axis`:
    /// the override, else what the particle face implies.
    pub fn fluid_face(&self, axis: usize, side: usize) -> FluidFaceSpec {
        let (lo, hi) = self.fluid.boundaries.axis(axis);
        let given = if side == 0 { lo } else { hi };
        if (axis, side) == (2, 0) && self.filter.is_some() {
            return FluidFaceSpec::Outflow;
        }
        let (plo, phi) = self.domain.boundaries.axis(axis);
        given.unwrap_or(match if side == 0 { plo } else { phi } {
            Face::Wall => FluidFaceSpec::Wall,
            Face::Open => FluidFaceSpec::Outflow,
            Face::Periodic => FluidFaceSpec::Periodic,
        })
    }
}

/// `[[material]]`: a particle material.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// Name that particle blocks refer to.
    pub name: String,
    /// Solid density, kg/m^3.
    pub density: f64,
    /// Effective modulus E, Pa, in the paper's law F = E sqrt(R*) h^(3/2)
    /// (E = 4/3 E* of the textbook Hertz law).
    pub modulus: f64,
    /// Coefficient of normal restitution in (0, 1]. Absent or 1: undamped
    /// (the paper). Below 1: viscoelastic damping calibrated to give exactly
    /// this restitution at any impact speed.
    pub restitution: Option<f64>,
    /// Immobile particles (default false): they keep their place, a fixed
    /// bed or a filter medium of spheres, and take part in contacts and, in
    /// coupled runs, in the drag on the fluid.
    #[serde(default)]
    pub fixed: bool,
    /// Poisson ratio nu (default 0.25): sets the Mindlin tangential stiffness
    /// k_t = 2 (1 - nu) / (2 - nu) k_n.
    #[serde(default = "default_poisson_ratio")]
    pub poisson_ratio: f64,
    /// Sliding (Coulomb) friction coefficient mu_s (default 0); needs
    /// `contact.tangential`.
    #[serde(default)]
    pub friction: f64,
    /// Rolling friction coefficient mu_r, dimensionless (default 0): the
    /// rolling torque is at most mu_r R* |F_n|; needs `contact.rolling`.
    #[serde(default)]
    pub rolling_friction: f64,
    /// Work of adhesion w = 2 gamma, J/m^2 (default 0): pull-off 2 pi w R*
    /// (DMT) or 3/2 pi w R* (JKR); needs `contact.adhesion`.
    #[serde(default)]
    pub work_of_adhesion: f64,
}

fn default_poisson_ratio() -> f64 {
    0.25
}

/// The tangential law of `[contact]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TangentialLaw {
    /// No tangential force: particles do not rotate (the paper's column).
    #[default]
    Off,
    /// Mindlin no-slip stiffness with a history spring, Coulomb-limited.
    Mindlin,
}

/// The rolling-resistance law of `[contact]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RollingLaw {
    /// No rolling resistance.
    #[default]
    Off,
    /// A constant torque mu_r R* |F_n| against the relative rolling.
    ConstantTorque,
    /// Elastic-plastic spring-dashpot (EPSD).
    Epsd,
}

/// The adhesion law of `[contact]`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AdhesionLaw {
    /// No adhesion.
    #[default]
    Off,
    /// Derjaguin-Muller-Toporov: a constant pull 2 pi w R* while touching.
    Dmt,
    /// Johnson-Kendall-Roberts: contact kept until the JKR separation.
    Jkr,
}

/// `[contact]`: the laws that act besides Hertz (and the materials'
/// damping). A law that is off costs nothing.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// `"off"` (default) or `"mindlin"`.
    #[serde(default)]
    pub tangential: TangentialLaw,
    /// `"off"` (default), `"constant_torque"` or `"epsd"`.
    #[serde(default)]
    pub rolling: RollingLaw,
    /// `"off"` (default), `"dmt"` or `"jkr"`.
    #[serde(default)]
    pub adhesion: AdhesionLaw,
    /// Viscous damping ratio eta_r of the EPSD rolling dashpot (default 0.3,
    /// Ai et al. 2011).
    #[serde(default = "default_rolling_damping")]
    pub rolling_damping: f64,
}

fn default_rolling_damping() -> f64 {
    0.3
}

/// `[[pair]]`: coefficients of one material pair (or a material and the
/// walls, `"wall"`) that replace the mixing rules.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairSpec {
    /// The two material names; `"wall"` names the domain's walls.
    pub materials: [String; 2],
    /// Sliding friction coefficient.
    pub friction: Option<f64>,
    /// Rolling friction coefficient.
    pub rolling_friction: Option<f64>,
    /// Work of adhesion, J/m^2.
    pub work_of_adhesion: Option<f64>,
}

/// The name by which `[[pair]]` refers to the walls.
pub const WALL_MATERIAL: &str = "wall";

/// The one named wall modulus: an undeformable wall.
pub const RIGID_WALL: &str = "rigid";

/// `[wall]`: the material of the domain's walls (faces marked `"wall"`).
/// Absent: each particle meets a half-space of its own material.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// The walls' effective modulus E_w, Pa, in the convention of
    /// `material.modulus` (the E a like pair of the wall material would
    /// have), or `"rigid"`.
    pub modulus: WallModulusSpec,
}

/// `[wall] modulus`: a number of Pa or a name (only `"rigid"` is valid,
/// which validation checks).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum WallModulusSpec {
    /// The wall material's effective modulus E_w, Pa.
    Modulus(f64),
    /// A named wall: `"rigid"` (E_w -> infinity).
    Named(String),
}

impl CaseFile {
    /// The pair modulus, Pa, of a particle of effective modulus `particle`
    /// (Pa) against the walls: `particle` itself without `[wall]` (a
    /// half-space of the particle's own material), the harmonic mean
    /// 2 E_p E_w / (E_p + E_w) for a wall of modulus E_w, and its
    /// E_w -> infinity limit 2 E_p for a rigid wall.
    pub fn wall_pair_modulus(&self, particle: f64) -> f64 {
        match self.wall.as_ref().map(|w| &w.modulus) {
            None => particle,
            Some(WallModulusSpec::Modulus(wall)) => 2.0 * particle * wall / (particle + wall),
            Some(WallModulusSpec::Named(_)) => 2.0 * particle,
        }
    }
}

/// A particle size distribution (diameters, m).
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "distribution", rename_all = "snake_case", deny_unknown_fields)]
pub enum SizeSpec {
    /// Every particle has this diameter.
    Monodisperse {
        /// Diameter, m.
        diameter: f64,
    },
    /// Diameters uniform in [min, max].
    Uniform {
        /// Smallest diameter, m.
        min: f64,
        /// Largest diameter, m.
        max: f64,
    },
    /// ln(d) normal with median `median` and standard deviation `sigma`,
    /// truncated to [min, max] when given.
    LogNormal {
        /// Median diameter, m.
        median: f64,
        /// Standard deviation of ln(d), dimensionless.
        sigma: f64,
        /// Smallest diameter kept, m (default median / 10).
        min: Option<f64>,
        /// Largest diameter kept, m (default median * 10).
        max: Option<f64>,
    },
}

/// `[[particles]]`: one block of particles, laid out in one of four ways.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "layout", rename_all = "snake_case", deny_unknown_fields)]
pub enum ParticleBlock {
    /// Particles at given centres.
    Explicit {
        /// Material name.
        material: String,
        /// Diameter of every particle, m.
        diameter: f64,
        /// Centres, m.
        positions: Vec<[f64; 3]>,
        /// Initial velocities, m/s (default at rest).
        velocities: Option<Vec<[f64; 3]>>,
        /// Initial angular velocities, rad/s (default none).
        angular_velocities: Option<Vec<[f64; 3]>>,
    },
    /// A vertical stack: centres at `base + i * spacing * z`, i = 0..count.
    Column {
        /// Material name.
        material: String,
        /// Diameter, m.
        diameter: f64,
        /// Centre of the lowest particle, m.
        base: [f64; 3],
        /// Centre-to-centre distance, m.
        spacing: f64,
        /// Number of particles.
        count: usize,
    },
    /// A simple cubic lattice with optional random lateral jitter.
    Lattice {
        /// Material name.
        material: String,
        /// Diameter, m.
        diameter: f64,
        /// Centre of the first particle, m.
        origin: [f64; 3],
        /// Lattice spacing, m.
        spacing: f64,
        /// Particles along x, y, z.
        counts: [usize; 3],
        /// Uniform random lateral (x, y) displacement in +-jitter * diameter.
        #[serde(default)]
        jitter: f64,
        /// Seed of the jitter.
        #[serde(default)]
        seed: u64,
    },
    /// Random sequential placement without overlap inside a region (a loose
    /// fill), sizes drawn from a distribution.
    RandomFill {
        /// Material name.
        material: String,
        /// Size distribution.
        size: SizeSpec,
        /// Lower corner of the fill region, m.
        region_min: [f64; 3],
        /// Upper corner of the fill region, m.
        region_max: [f64; 3],
        /// Number of particles.
        count: usize,
        /// Seed of the placement and the sizes.
        #[serde(default)]
        seed: u64,
    },
}

/// The time step: `"auto"` or a fixed value in seconds.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(untagged)]
pub enum TimeStepSpec {
    /// A fixed step, s.
    Fixed(f64),
    /// `"auto"`: follows the contacts (see `step_control::StepControl`).
    Named(AutoStep),
}

/// The only named time step.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AutoStep {
    /// Adaptive step from the contacts present and imminent.
    Auto,
}

/// `[run]`: how long and how finely.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Simulated end time, s.
    pub end_time: f64,
    /// Interval between output rows, s.
    pub output_interval: f64,
    /// `"auto"` (default) or a fixed step in s.
    #[serde(default = "default_time_step")]
    pub time_step: TimeStepSpec,
    /// Steps per Hertz collision time in auto mode (default 40).
    #[serde(default = "default_steps_per_collision")]
    pub steps_per_collision: f64,
    /// Neighbour-list skin as a fraction of the largest diameter (default 0.1).
    #[serde(default = "default_skin")]
    pub neighbor_skin: f64,
    /// The settled system counts as at rest, and stepping stops, once every
    /// particle's Stokes stopping distance v tau stays below this fraction of
    /// the mean contact overlap for two relaxation times (default 1e-5; 0
    /// never stops). Needs drag.
    #[serde(default = "default_rest_tolerance")]
    pub rest_tolerance: f64,
    /// How the centres are summed: `"auto"` (default) keeps a low-order
    /// part only where plain doubles would not resolve the smallest static
    /// overlap to 1e-9 of itself.
    #[serde(default)]
    pub position_precision: PositionPrecision,
    /// On several MPI ranks, how many of them the box is cut into along z
    /// (default 1: full columns, cut in x and y only). The ranks must be a
    /// multiple of it.
    #[serde(default = "default_ranks_along_z")]
    pub ranks_along_z: usize,
}

fn default_ranks_along_z() -> usize {
    1
}

/// `run.position_precision`: whether each centre carries a low-order part.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionPrecision {
    /// Decided from the case (see `setup::position_precision`).
    #[default]
    Auto,
    /// High and low parts (compensated summation): 24 B more per particle,
    /// and overlaps of 1e-11 m resolved at any centre.
    Compensated,
    /// Plain doubles.
    Plain,
}

fn default_rest_tolerance() -> f64 {
    1e-5
}

fn default_time_step() -> TimeStepSpec {
    TimeStepSpec::Named(AutoStep::Auto)
}
fn default_steps_per_collision() -> f64 {
    40.0
}
fn default_skin() -> f64 {
    0.1
}

/// `[output]`: which optional files a run writes.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Write `positions.csv` (every particle at every output time).
    #[serde(default)]
    pub positions: bool,
    /// Write `contacts.csv` (every contact's overlap at every output time).
    #[serde(default)]
    pub contacts: bool,
    /// Write `fields.nc` (NetCDF-4, CF): porosity on the grid of
    /// `fluid.cell_size` (also decoupled), the fine porosity profile, in
    /// coupled runs the fluid velocity and pressure, and the layer
    /// diagnostics, one time slice per output time.
    #[serde(default)]
    pub fields: bool,
    /// Slab thickness of `porosity_profile`, m (default a tenth of the
    /// smallest diameter).
    pub profile_resolution: Option<f64>,
    /// Write ParaView frames: `vtk/particles_NNNNNN.vtu` and, where the run
    /// has a grid, `vtk/fluid_NNNNNN.vti`, with `particles.pvd` and
    /// `fluid.pvd`, one frame per output time.
    #[serde(default)]
    pub vtk: bool,
    /// Simulated time between checkpoints, s (default ten output
    /// intervals): one is written at the first output at or after each
    /// multiple of it, and at the end, on Ctrl-C and on a failure.
    pub checkpoint_interval: Option<f64>,
}

impl OutputSpec {
    /// Outputs between checkpoints when `checkpoint_interval` is not given.
    pub const OUTPUTS_PER_CHECKPOINT: f64 = 10.0;
}

/// `[filter]`: the domain's z_min face is a filter medium: a wall for the
/// particles that lets the fluid through to a fixed-pressure outlet below.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterSpec {
    /// Medium resistance R_m, 1/m (default 0): its pressure drop is
    /// mu R_m q at superficial velocity q (Darcy).
    #[serde(default)]
    pub resistance: f64,
    /// Cake-top criterion: the cake reaches up to the highest height at which
    /// the horizontally averaged solid fraction, averaged over one largest
    /// diameter, is at least this (default 0.3).
    #[serde(default = "default_cake_solid_fraction")]
    pub cake_solid_fraction: f64,
}

fn default_cake_solid_fraction() -> f64 {
    0.3
}

/// `[feed]`: particles carried in with the inflow through the z_max face at
/// a solid fraction of the fed suspension, so a filter cake can grow beyond
/// the initial load. They are placed at random free places in a slab under
/// the face, moving with the inflow.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FeedSpec {
    /// Material name.
    pub material: String,
    /// Size distribution.
    pub size: SizeSpec,
    /// Solid volume fraction of the fed suspension: the feed brings
    /// solid_fraction * fluid.inflow_velocity * (box cross-section) m^3/s
    /// (in decoupled runs too, where the fluid stays at rest).
    pub solid_fraction: f64,
    /// Thickness of the insertion slab under the z_max face, m (default two
    /// largest diameters).
    pub slab: Option<f64>,
    /// Time at which the feed stops, s (default: it runs to the end).
    pub until: Option<f64>,
    /// Seed of the sizes and places.
    #[serde(default)]
    pub seed: u64,
}

impl SizeSpec {
    /// Smallest diameter the distribution can give, m.
    pub fn smallest(&self) -> f64 {
        match *self {
            SizeSpec::Monodisperse { diameter } => diameter,
            SizeSpec::Uniform { min, .. } => min,
            SizeSpec::LogNormal { median, min, .. } => min.unwrap_or(0.1 * median),
        }
    }

    /// Largest diameter the distribution can give, m.
    pub fn largest(&self) -> f64 {
        match *self {
            SizeSpec::Monodisperse { diameter } => diameter,
            SizeSpec::Uniform { max, .. } => max,
            SizeSpec::LogNormal { median, max, .. } => max.unwrap_or(10.0 * median),
        }
    }
}

/// The case file as written.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseFile {
    /// Case name (default: the file stem); names the output folder.
    pub name: Option<String>,
    /// Free text.
    pub description: Option<String>,
    /// Gravity vector, m/s^2 (default (0, 0, -9.81)).
    #[serde(default = "default_gravity")]
    pub gravity: [f64; 3],
    /// The box.
    pub domain: DomainSpec,
    /// The fluid.
    pub fluid: FluidSpec,
    /// Materials.
    pub material: Vec<MaterialSpec>,
    /// Particle blocks.
    pub particles: Vec<ParticleBlock>,
    /// Run control.
    pub run: RunSpec,
    /// Optional outputs.
    #[serde(default)]
    pub output: OutputSpec,
    /// A filter medium on the z_min face (filtration cases).
    pub filter: Option<FilterSpec>,
    /// Contact laws beyond Hertz.
    #[serde(default)]
    pub contact: ContactSpec,
    /// Per-pair coefficients.
    #[serde(default)]
    pub pair: Vec<PairSpec>,
    /// The walls' material (default: each particle's own).
    pub wall: Option<WallSpec>,
    /// A continuous particle feed through the inflow face.
    pub feed: Option<FeedSpec>,
}

fn default_gravity() -> [f64; 3] {
    [0.0, 0.0, -9.81]
}
