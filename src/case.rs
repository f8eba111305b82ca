//! Case files: the TOML schema, and its validation into a [`Case`] with clear
//! errors.
//!
//! Every value is SI (m, kg, s, Pa). Unknown keys are rejected, so a typo
//! never silently falls back to a default. Each error names the key and says
//! how to fix it; the CLI turns it into exit code 2.

use crate::fluid::drag::DragLaw;
use serde::Deserialize;
use std::fmt;
use std::path::Path;

/// A problem with a case file: which key, what is wrong, and how to fix it.
#[derive(Debug, Clone, PartialEq)]
pub struct CaseError {
    /// Dotted path of the offending key, e.g. `material[0].density`.
    pub key: String,
    /// What is wrong with it.
    pub problem: String,
    /// What the user should do instead.
    pub fix: String,
}

impl CaseError {
    /// Builds an error for `key`.
    pub fn new(key: impl Into<String>, problem: impl Into<String>, fix: impl Into<String>) -> Self {
        Self { key: key.into(), problem: problem.into(), fix: fix.into() }
    }
}

impl fmt::Display for CaseError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "case error at `{}`: {}\n  fix: {}", self.key, self.problem, self.fix)
    }
}

impl std::error::Error for CaseError {}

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
    /// Voidage correction of the drag: `stokes` (default), `di_felice`,
    /// `carman_kozeny`.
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

/// A parsed and validated case; particles are generated by `setup`.
#[derive(Debug, Clone)]
pub struct Case {
    /// Case name.
    pub name: String,
    /// The case file's text, kept for provenance in outputs.
    pub source: String,
    /// The validated contents.
    pub file: CaseFile,
}

impl Case {
    /// Reads and validates a case file.
    pub fn load(path: &Path) -> Result<Case, CaseError> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            CaseError::new(
                path.display().to_string(),
                format!("cannot read the case file: {e}"),
                "check the path and its permissions",
            )
        })?;
        let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "case".into());
        Case::parse(&text, &stem)
    }

    /// Parses and validates case text; `default_name` is used when the case
    /// has no `name`.
    pub fn parse(text: &str, default_name: &str) -> Result<Case, CaseError> {
        let file: CaseFile = toml::from_str(text).map_err(|e| syntax_error(text, &e))?;
        validate(&file)?;
        Ok(Case { name: file.name.clone().unwrap_or_else(|| default_name.to_string()), source: text.to_string(), file })
    }

    /// Superficial inflow speed the fluid starts at, m/s: `inflow_velocity`,
    /// or under `inflow_pressure` the clean medium's Darcy rate
    /// Delta p / (mu R_m), the largest the filter can pass (0 without inflow).
    pub fn nominal_inflow_velocity(&self) -> f64 {
        let fluid = &self.file.fluid;
        match (fluid.inflow_velocity, fluid.inflow_pressure, &self.file.filter) {
            (Some(q), _, _) => q,
            (None, Some(dp), Some(filter)) if filter.resistance > 0.0 => dp / (fluid.viscosity * filter.resistance),
            _ => 0.0,
        }
    }

    /// The material index of `name`.
    pub fn material_index(&self, name: &str) -> Option<usize> {
        self.file.material.iter().position(|m| m.name == name)
    }
}

fn syntax_error(text: &str, e: &toml::de::Error) -> CaseError {
    let location = e
        .span()
        .map(|span| {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}")
        })
        .unwrap_or_else(|| "case file".into());
    // The full report quotes the offending line, so the key is always named.
    let message = e
        .to_string()
        .replace("untagged enum TimeStepSpec", "time_step (\"auto\" or seconds)")
        .replace("untagged enum WallModulusSpec", "wall.modulus (Pa or \"rigid\")");
    let fix = if message.contains("unknown field") {
        "remove or correct the key; the case-file reference in README.md lists every key"
    } else if message.contains("missing field") {
        "add the key; the case-file reference in README.md says what it means"
    } else if message.contains("time_step (\"auto\" or seconds)") {
        "write time_step = \"auto\" or a step in seconds such as time_step = 1e-8"
    } else if message.contains("wall.modulus (Pa or \"rigid\")") {
        "write [wall] modulus = \"rigid\" or the wall's effective modulus in Pa, such as modulus = 1.5e11"
    } else {
        "correct the TOML at that line (see the case-file reference in README.md)"
    };
    CaseError::new(location, message, fix)
}

fn positive(key: &str, value: f64, what: &str) -> Result<(), CaseError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CaseError::new(
            key,
            format!("{what} must be a positive finite number, got {value}"),
            format!("give a positive {what} (SI units)"),
        ))
    }
}

fn finite3(key: &str, v: &[f64; 3]) -> Result<(), CaseError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(CaseError::new(key, format!("{v:?} has a non-finite component"), "give finite numbers"))
    }
}

fn validate_coupling(c: &CaseFile) -> Result<(), CaseError> {
    let fluid = &c.fluid;
    if fluid.density.is_none() {
        return Err(CaseError::new(
            "fluid.density",
            "a coupled fluid needs its density (its inertia enters every fluid step)",
            "give fluid.density in kg/m^3 (water: 1000), or set coupling = false",
        ));
    }
    positive("fluid.viscosity", fluid.viscosity, "viscosity of a coupled fluid (Pa s)")?;
    let Some(cell) = fluid.cell_size else {
        return Err(CaseError::new(
            "fluid.cell_size",
            "a coupled fluid needs the edge of its grid cells",
            "give fluid.cell_size in m, typically 3 to 5 particle diameters",
        ));
    };
    positive("fluid.cell_size", cell, "cell size (m)")?;
    if let TimeStepSpec::Fixed(dt) = fluid.time_step {
        positive("fluid.time_step", dt, "fluid time step (s)")?;
    }
    if !(fluid.tolerance > 0.0 && fluid.tolerance < 1e-2) {
        return Err(CaseError::new(
            "fluid.tolerance",
            format!("CG tolerance {} is outside (0, 1e-2)", fluid.tolerance),
            "use a relative tolerance such as 1e-10",
        ));
    }
    let mut inflow = None;
    let mut outflow = false;
    for axis in 0..3 {
        let name = ["x", "y", "z"][axis];
        for side in 0..2 {
            let key = format!("fluid.boundaries.{name}_{}", ["min", "max"][side]);
            let face = c.fluid_face(axis, side);
            let periodic = c.domain.boundaries.periodic(axis);
            if (face == FluidFaceSpec::Periodic) != periodic {
                return Err(CaseError::new(
                    key,
                    "the fluid is periodic on a face where the particles are not, or the reverse",
                    "make the fluid periodic exactly where [domain.boundaries] is",
                ));
            }
            match face {
                FluidFaceSpec::Inflow => inflow = Some(key),
                FluidFaceSpec::Outflow => outflow = true,
                _ => {}
            }
        }
    }
    let inflow_given = fluid.inflow_velocity.or(fluid.inflow_pressure);
    match (&inflow, inflow_given) {
        (Some(key), None) => {
            return Err(CaseError::new(
                "fluid.inflow_velocity",
                format!("{key} is an inflow face but neither an inflow velocity nor an inflow pressure is given"),
                "give fluid.inflow_velocity (superficial speed into the box, m/s) or fluid.inflow_pressure (Pa)",
            ));
        }
        (None, Some(_)) => {
            return Err(CaseError::new(
                if fluid.inflow_velocity.is_some() { "fluid.inflow_velocity" } else { "fluid.inflow_pressure" },
                "an inflow is given but no face is an inflow",
                "mark a face inflow in [fluid.boundaries], or remove the inflow",
            ));
        }
        (Some(key), Some(_)) => {
            if let Some(u) = fluid.inflow_velocity {
                positive("fluid.inflow_velocity", u, "inflow speed (m/s)")?;
            }
            if !outflow {
                return Err(CaseError::new(
                    key.clone(),
                    "fluid flows in but nowhere out: the incompressible pressure problem has no solution",
                    "mark a face \"outflow\" (fixed pressure) in [fluid.boundaries]",
                ));
            }
        }
        (None, None) => {}
    }
    Ok(())
}

fn validate_filter(c: &CaseFile, filter: &FilterSpec) -> Result<(), CaseError> {
    if !(filter.resistance.is_finite() && filter.resistance >= 0.0) {
        return Err(CaseError::new(
            "filter.resistance",
            format!("the medium resistance must be >= 0 1/m, got {}", filter.resistance),
            "give R_m in 1/m (filter cloths: 1e9 to 1e11), or 0 for none",
        ));
    }
    if !(filter.cake_solid_fraction > 0.0 && filter.cake_solid_fraction < 1.0) {
        return Err(CaseError::new(
            "filter.cake_solid_fraction",
            format!("the cake criterion must lie in (0, 1), got {}", filter.cake_solid_fraction),
            "use a solid fraction between the feed's and the cake's, such as 0.3",
        ));
    }
    if c.domain.boundaries.z_min != Face::Wall {
        return Err(CaseError::new(
            "domain.boundaries.z_min",
            "the filter medium is the z_min face, which must stop the particles",
            "set domain.boundaries.z_min = \"wall\" (the fluid passes it anyway), or remove [filter]",
        ));
    }
    if let Some(face) = c.fluid.boundaries.z_min
        && face != FluidFaceSpec::Outflow
    {
        return Err(CaseError::new(
            "fluid.boundaries.z_min",
            "with a [filter] the fluid leaves through z_min to the outlet",
            "remove fluid.boundaries.z_min (or set it to \"outflow\")",
        ));
    }
    Ok(())
}

/// Constant-pressure filtration (coupled or not: decoupled runs feed at the
/// clean medium's rate).
fn validate_inflow_pressure(c: &CaseFile) -> Result<(), CaseError> {
    let fluid = &c.fluid;
    if let Some(dp) = fluid.inflow_pressure {
        positive("fluid.inflow_pressure", dp, "inflow pressure above the outlet's (Pa)")?;
        if fluid.inflow_velocity.is_some() {
            return Err(CaseError::new(
                "fluid.inflow_pressure",
                "both an inflow velocity and an inflow pressure are given: the filtration is either constant-rate \
                 or constant-pressure",
                "keep inflow_velocity (constant rate) or inflow_pressure (constant pressure), not both",
            ));
        }
        if c.fluid_face(2, 1) != FluidFaceSpec::Inflow {
            return Err(CaseError::new(
                "fluid.inflow_pressure",
                "constant-pressure filtration drives the fluid in through the z_max face, which is not an inflow",
                "set fluid.boundaries.z_max = \"inflow\"",
            ));
        }
        if !c.filter.as_ref().is_some_and(|f| f.resistance > 0.0) {
            return Err(CaseError::new(
                "fluid.inflow_pressure",
                "constant-pressure filtration needs a filter medium with resistance: through a clean filter \
                 without one the inflow rate has no bound",
                "add [filter] with resistance > 0 (1/m), or drive the flow by fluid.inflow_velocity",
            ));
        }
    }
    Ok(())
}

fn validate_feed(c: &CaseFile, feed: &FeedSpec) -> Result<(), CaseError> {
    let Some(material) = c.material.iter().find(|m| m.name == feed.material) else {
        return Err(CaseError::new(
            "feed.material",
            format!("unknown material `{}`", feed.material),
            "name one of the [[material]] tables",
        ));
    };
    if material.fixed {
        return Err(CaseError::new(
            "feed.material",
            format!("material `{}` is fixed, so fed particles would hang where they enter", feed.material),
            "feed a material that is not fixed",
        ));
    }
    if !(feed.solid_fraction > 0.0 && feed.solid_fraction <= 0.3) {
        return Err(CaseError::new(
            "feed.solid_fraction",
            format!("the fed suspension's solid fraction must lie in (0, 0.3], got {}", feed.solid_fraction),
            "give the solid volume fraction of the suspension at the inlet, such as 0.1 (a random loose \
             insertion cannot place more than ~0.3)",
        ));
    }
    if !c.fluid.inflow_velocity.or(c.fluid.inflow_pressure).is_some_and(|v| v > 0.0) {
        return Err(CaseError::new(
            "fluid.inflow_velocity",
            "the feed brings solid_fraction times the inflow, but no positive inflow velocity or pressure is given",
            "set fluid.inflow_velocity (or inflow_pressure) and fluid.boundaries.z_max = \"inflow\"",
        ));
    }
    if c.fluid.boundaries.z_max != Some(FluidFaceSpec::Inflow) {
        return Err(CaseError::new(
            "fluid.boundaries.z_max",
            "the feed enters through the z_max face, which must be the fluid's inflow",
            "set fluid.boundaries.z_max = \"inflow\"",
        ));
    }
    let largest = feed.size.largest();
    let height = c.domain.max[2] - c.domain.min[2];
    let slab = feed.slab.unwrap_or(2.0 * largest);
    if !(slab >= largest && slab < 0.5 * height) {
        return Err(CaseError::new(
            "feed.slab",
            format!(
                "the insertion slab of {slab} m must hold the largest fed diameter {largest} m and be under half \
                 the box height {height} m"
            ),
            "give a slab between one largest diameter and half the box height",
        ));
    }
    if let Some(until) = feed.until {
        positive("feed.until", until, "time (s)")?;
    }
    Ok(())
}

fn validate_fields(c: &CaseFile) -> Result<(), CaseError> {
    if let Some(dz) = c.output.profile_resolution {
        positive("output.profile_resolution", dz, "profile slab thickness (m)")?;
    }
    if c.output.fields || c.filter.is_some() {
        let Some(cell) = c.fluid.cell_size else {
            return Err(CaseError::new(
                "fluid.cell_size",
                "output.fields and [filter] measure the porosity on a grid, which fluid.cell_size sets \
                 (also decoupled)",
                "give fluid.cell_size in m (3 to 5 diameters)",
            ));
        };
        positive("fluid.cell_size", cell, "cell size (m)")?;
    }
    Ok(())
}

/// Material and pair keys of one contact coefficient, the law it needs, and
/// whether that law is on.
struct Coefficient {
    key: &'static str,
    law: &'static str,
    on: bool,
    material: fn(&MaterialSpec) -> f64,
    pair: fn(&PairSpec) -> Option<f64>,
}

fn validate_wall(wall: &WallSpec) -> Result<(), CaseError> {
    let fix = "give the effective modulus a like pair of the wall material would have, in Pa as material.modulus \
               (steel: 2Y/(3(1 - nu^2)) ~ 1.5e11), write modulus = \"rigid\" for an undeformable wall, or remove \
               [wall] for walls of each particle's own material";
    match &wall.modulus {
        WallModulusSpec::Modulus(e) if !(e.is_finite() && *e > 0.0) => Err(CaseError::new(
            "wall.modulus",
            format!("the wall modulus must be a positive finite number of Pa, got {e}"),
            fix,
        )),
        WallModulusSpec::Named(name) if name != RIGID_WALL => {
            Err(CaseError::new("wall.modulus", format!("unknown wall modulus `{name}`"), fix))
        }
        _ => Ok(()),
    }
}

fn validate_contact(c: &CaseFile) -> Result<(), CaseError> {
    let contact = &c.contact;
    let coefficients = [
        Coefficient {
            key: "friction",
            law: "tangential = \"mindlin\"",
            on: contact.tangential != TangentialLaw::Off,
            material: |m| m.friction,
            pair: |p| p.friction,
        },
        Coefficient {
            key: "rolling_friction",
            law: "rolling = \"constant_torque\" or \"epsd\"",
            on: contact.rolling != RollingLaw::Off,
            material: |m| m.rolling_friction,
            pair: |p| p.rolling_friction,
        },
        Coefficient {
            key: "work_of_adhesion",
            law: "adhesion = \"dmt\" or \"jkr\"",
            on: contact.adhesion != AdhesionLaw::Off,
            material: |m| m.work_of_adhesion,
            pair: |p| p.work_of_adhesion,
        },
    ];
    for (i, m) in c.material.iter().enumerate() {
        if m.name == WALL_MATERIAL {
            return Err(CaseError::new(
                format!("material[{i}].name"),
                "`wall` is reserved: [[pair]] uses it for the domain's walls",
                "give the material another name",
            ));
        }
        if !(m.poisson_ratio > -1.0 && m.poisson_ratio <= 0.5) {
            return Err(CaseError::new(
                format!("material[{i}].poisson_ratio"),
                format!("a Poisson ratio must lie in (-1, 0.5], got {}", m.poisson_ratio),
                "give the material's Poisson ratio (glass 0.22, steel 0.3), or remove the key for 0.25",
            ));
        }
    }
    let known = |name: &str| name == WALL_MATERIAL || c.material.iter().any(|m| m.name == name);
    for (i, pair) in c.pair.iter().enumerate() {
        let [a, b] = &pair.materials;
        for name in [a, b] {
            if !known(name) {
                return Err(CaseError::new(
                    format!("pair[{i}].materials"),
                    format!("no material is named `{name}`"),
                    "name two materials of [[material]], or a material and \"wall\"",
                ));
            }
        }
        if a == WALL_MATERIAL && b == WALL_MATERIAL {
            return Err(CaseError::new(
                format!("pair[{i}].materials"),
                "walls do not touch each other",
                "pair a material with \"wall\"",
            ));
        }
        let same = |p: &PairSpec| {
            let [x, y] = &p.materials;
            (x == a && y == b) || (x == b && y == a)
        };
        if c.pair[..i].iter().any(same) {
            return Err(CaseError::new(
                format!("pair[{i}].materials"),
                format!("the pair ({a}, {b}) is given twice"),
                "merge the two [[pair]] tables",
            ));
        }
    }
    for coefficient in &coefficients {
        let mut any = false;
        let values = c
            .material
            .iter()
            .enumerate()
            .map(|(i, m)| (format!("material[{i}].{}", coefficient.key), Some((coefficient.material)(m))))
            .chain(
                c.pair
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (format!("pair[{i}].{}", coefficient.key), (coefficient.pair)(p))),
            );
        for (key, value) in values {
            let Some(value) = value else { continue };
            if !(value.is_finite() && value >= 0.0) {
                return Err(CaseError::new(
                    key,
                    format!("{} must be a finite number >= 0, got {value}", coefficient.key),
                    format!("give {} >= 0 (SI units), or remove the key", coefficient.key),
                ));
            }
            if value > 0.0 && !coefficient.on {
                return Err(CaseError::new(
                    key,
                    format!("{} is given but its law is off", coefficient.key),
                    format!("set [contact] {}, or remove the key", coefficient.law),
                ));
            }
            any |= value > 0.0;
        }
        if coefficient.on && !any {
            let law_key = coefficient.law.split(' ').next().unwrap_or(coefficient.law);
            return Err(CaseError::new(
                format!("contact.{law_key}"),
                format!("the law is on but no material or pair gives {}", coefficient.key),
                format!("give {} in the [[material]] (or [[pair]]) tables, or switch the law off", coefficient.key),
            ));
        }
    }
    if !(contact.rolling_damping.is_finite() && contact.rolling_damping >= 0.0) {
        return Err(CaseError::new(
            "contact.rolling_damping",
            format!("the EPSD damping ratio must be >= 0, got {}", contact.rolling_damping),
            "use 0.3 (Ai et al. 2011) or remove the key",
        ));
    }
    Ok(())
}

fn validate(c: &CaseFile) -> Result<(), CaseError> {
    finite3("gravity", &c.gravity)?;
    finite3("domain.min", &c.domain.min)?;
    finite3("domain.max", &c.domain.max)?;
    for axis in 0..3 {
        let name = ["x", "y", "z"][axis];
        if c.domain.max[axis] <= c.domain.min[axis] {
            return Err(CaseError::new(
                format!("domain.max[{axis}]"),
                format!("the box is empty along {name}: max {} <= min {}", c.domain.max[axis], c.domain.min[axis]),
                "make every component of domain.max larger than domain.min",
            ));
        }
        let (lo, hi) = c.domain.boundaries.axis(axis);
        if (lo == Face::Periodic) != (hi == Face::Periodic) {
            return Err(CaseError::new(
                format!("domain.boundaries.{name}_min"),
                format!("only one of the {name} faces is periodic"),
                format!("set both {name}_min and {name}_max to \"periodic\", or neither"),
            ));
        }
        if axis == 2 && lo == Face::Periodic && !c.fluid.coupling {
            return Err(CaseError::new(
                "domain.boundaries.z_min",
                "z can be periodic only with fluid coupling (the fluid's pressure then carries the \
                 suspension's weight); in the decoupled model gravity would accelerate the column forever",
                "use \"wall\" or \"open\" for z_min and z_max, or set fluid.coupling = true",
            ));
        }
    }
    if !(c.fluid.viscosity.is_finite() && c.fluid.viscosity >= 0.0) {
        return Err(CaseError::new(
            "fluid.viscosity",
            format!("viscosity must be >= 0 Pa s, got {}", c.fluid.viscosity),
            "give the dynamic viscosity in Pa s (water: 1e-3), or 0 for no drag",
        ));
    }
    if let Some(rho) = c.fluid.density {
        positive("fluid.density", rho, "fluid density (kg/m^3)")?;
    }
    if let Some(filter) = &c.filter {
        validate_filter(c, filter)?;
    }
    validate_inflow_pressure(c)?;
    if c.fluid.coupling {
        validate_coupling(c)?;
    }
    if let Some(feed) = &c.feed {
        validate_feed(c, feed)?;
    }
    validate_fields(c)?;
    if c.material.is_empty() {
        return Err(CaseError::new("material", "no material is defined", "add a [[material]] table"));
    }
    for (i, m) in c.material.iter().enumerate() {
        if c.material[..i].iter().any(|o| o.name == m.name) {
            return Err(CaseError::new(
                format!("material[{i}].name"),
                format!("material name `{}` is used twice", m.name),
                "give each material its own name",
            ));
        }
        positive(&format!("material[{i}].density"), m.density, "density (kg/m^3)")?;
        positive(&format!("material[{i}].modulus"), m.modulus, "effective modulus (Pa)")?;
        if let Some(e) = m.restitution
            && !(e > 0.0 && e <= 1.0)
        {
            return Err(CaseError::new(
                format!("material[{i}].restitution"),
                format!("restitution must lie in (0, 1], got {e}"),
                "give a coefficient of restitution such as 0.9, or remove the key for no damping",
            ));
        }
        if let Some(rho_f) = c.fluid.density
            && rho_f >= m.density
        {
            return Err(CaseError::new(
                "fluid.density",
                format!(
                    "fluid density {rho_f} is not below the density {} of material `{}`: nothing would settle",
                    m.density, m.name
                ),
                "use a fluid lighter than the particles",
            ));
        }
    }
    if let Some(wall) = &c.wall {
        validate_wall(wall)?;
    }
    validate_contact(c)?;
    if c.particles.is_empty() {
        return Err(CaseError::new("particles", "no particle block is defined", "add a [[particles]] table"));
    }
    let r = &c.run;
    positive("run.end_time", r.end_time, "end time (s)")?;
    positive("run.output_interval", r.output_interval, "output interval (s)")?;
    if r.output_interval > r.end_time {
        return Err(CaseError::new(
            "run.output_interval",
            format!("output interval {} s is longer than the run ({} s)", r.output_interval, r.end_time),
            "make output_interval at most end_time",
        ));
    }
    if let TimeStepSpec::Fixed(dt) = r.time_step {
        positive("run.time_step", dt, "time step (s)")?;
    }
    positive("run.steps_per_collision", r.steps_per_collision, "number of steps per collision")?;
    if r.steps_per_collision < 8.0 {
        return Err(CaseError::new(
            "run.steps_per_collision",
            format!("{} steps per collision cannot resolve a Hertz impact", r.steps_per_collision),
            "use at least 8 (default 40)",
        ));
    }
    positive("run.neighbor_skin", r.neighbor_skin, "neighbour skin (fraction of the largest diameter)")?;
    if !(r.rest_tolerance.is_finite() && r.rest_tolerance >= 0.0) {
        return Err(CaseError::new(
            "run.rest_tolerance",
            format!("rest tolerance must be >= 0, got {}", r.rest_tolerance),
            "give a small fraction such as 1e-5, or 0 to step to the end",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
[domain]
min = [0, 0, 0]
max = [1e-3, 1e-3, 1e-3]
[fluid]
viscosity = 1e-3
[[material]]
name = "glass"
density = 2500
modulus = 1e11
[[particles]]
layout = "column"
material = "glass"
diameter = 1e-4
base = [5e-4, 5e-4, 1e-4]
spacing = 2e-4
count = 2
[run]
end_time = 0.01
output_interval = 0.001
"#;

    #[test]
    fn minimal_case_parses_with_defaults() {
        let case = Case::parse(MINIMAL, "minimal").expect("valid");
        assert_eq!(case.name, "minimal");
        assert_eq!(case.file.run.time_step, TimeStepSpec::Named(AutoStep::Auto));
        assert_eq!(case.file.gravity, [0.0, 0.0, -9.81]);
    }

    #[test]
    fn wall_pair_modulus_follows_the_wall_material() {
        let pair =
            |wall: &str| Case::parse(&format!("{MINIMAL}{wall}"), "x").expect("valid").file.wall_pair_modulus(1e11);
        assert_eq!(pair(""), 1e11);
        assert_eq!(pair("[wall]\nmodulus = \"rigid\"\n"), 2e11);
        assert_eq!(pair("[wall]\nmodulus = 3e11\n"), 1.5e11);
        assert_eq!(pair("[wall]\nmodulus = 300000000000\n"), 1.5e11);
        let err = Case::parse(&format!("{MINIMAL}[wall]\nmodulus = \"steel\"\n"), "x").unwrap_err();
        assert_eq!(err.key, "wall.modulus");
    }

    #[test]
    fn unknown_key_in_a_tagged_block_is_rejected() {
        let text = MINIMAL.replace("count = 2", "count = 2\ncolour = \"red\"");
        let err = Case::parse(&text, "x").unwrap_err();
        assert!(err.problem.contains("unknown field"), "{err}");
    }
}
