//! The seed paper's column (`cases/column.toml`) against exact answers:
//! equilibrium overlaps, landing times, and the inviscid bounce.

use super::{Check, Table, edit};
use crate::case::{Case, CaseError};
use crate::contact::normal;
use crate::diagnostics::{self, Snapshot};
use crate::ranks::Comm;
use crate::simulation::{Blowup, RunOptions, Simulation};
use std::time::{Duration, Instant};

/// The paper's case, as shipped in `cases/column.toml`.
pub const COLUMN_CASE: &str = include_str!("../../cases/column.toml");

/// Why a verification could not be run.
#[derive(Debug)]
pub enum VerifyError {
    /// The case (or a `--dt`) was refused.
    Case(CaseError),
    /// The simulation failed.
    Blowup(Blowup),
}

impl std::fmt::Display for VerifyError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            VerifyError::Case(e) => e.fmt(f),
            VerifyError::Blowup(e) => e.fmt(f),
        }
    }
}

impl From<CaseError> for VerifyError {
    fn from(e: CaseError) -> Self {
        VerifyError::Case(e)
    }
}
impl From<Blowup> for VerifyError {
    fn from(e: Blowup) -> Self {
        VerifyError::Blowup(e)
    }
}

/// Tolerance on equilibrium overlaps at t = 1 s (the paper claims 1e-3).
pub const OVERLAP_TOLERANCE: f64 = 1e-7;
/// Tolerance on particle 0's first floor contact (exact Stokes fall).
pub const FIRST_LANDING_TOLERANCE: f64 = 1e-6;
/// Tolerance of later landings against the perfectly inelastic estimate,
/// which ignores that the stack below still bounces.
pub const LATER_LANDING_TOLERANCE: f64 = 5e-3;
/// Bounces of the inviscid bounce check.
pub const BOUNCES: usize = 50;
/// Tolerance on every apex height over 50 inviscid bounces, relative to
/// the first apex (and on the first apex against the release height).
pub const BOUNCE_TOLERANCE: f64 = 1e-6;
/// Steps per collision for the bounce check: velocity Verlet's energy error
/// per Hertz impact falls steeply with the step and depends on where in a
/// step the contact begins. The bounces repeat, so that error adds up over
/// 50 of them: the farthest apex of the worst release height of
/// [`BOUNCE_LIFTS`] is off by 2.5e-4 at the default 40, 5.6e-6 at 200 and
/// 1.1e-7 at 500, which 1e-6 needs.
pub const BOUNCE_STEPS_PER_COLLISION: f64 = 500.0;

/// Steps per collision of the automatic step when a case does not say
/// (`[run] steps_per_collision`): the bounce's reported setting.
pub const DEFAULT_STEPS_PER_COLLISION: f64 = 40.0;

/// Physical figures of the paper's particles.
#[derive(Debug, Clone, Copy)]
pub struct ColumnPhysics {
    /// Radius, m.
    pub radius: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Effective modulus, Pa.
    pub modulus: f64,
    /// |g|, m/s^2.
    pub gravity: f64,
    /// Stokes relaxation time, s.
    pub tau: f64,
    /// Terminal velocity, m/s.
    pub terminal: f64,
}

impl ColumnPhysics {
    /// Figures from the shipped case.
    pub fn paper() -> ColumnPhysics {
        let (radius, rho, modulus, gravity, mu) = (5e-5, 2500.0, 1e11, 9.81, 1e-3);
        let mass = rho * 4.0 / 3.0 * std::f64::consts::PI * radius * radius * radius;
        let tau = mass / (6.0 * std::f64::consts::PI * mu * radius);
        ColumnPhysics { radius, mass, modulus, gravity, tau, terminal: gravity * tau }
    }

    /// Exact overlap (m) of pair k (between particles k-1 and k, k = 1..9),
    /// which carries 10 - k particles; k = 0 is the floor contact (10).
    pub fn equilibrium_overlap(&self, k: usize) -> f64 {
        let (load, reduced_radius) = if k == 0 {
            (10.0 * self.mass * self.gravity, self.radius)
        } else {
            ((10 - k) as f64 * self.mass * self.gravity, self.radius / 2.0)
        };
        normal::equilibrium_overlap(normal::stiffness(self.modulus, reduced_radius), load)
    }

    /// Time (s) to fall `distance` (m) from rest under Stokes drag:
    /// solves v_t (t - tau (1 - e^(-t/tau))) = distance by Newton.
    pub fn fall_time(&self, distance: f64) -> f64 {
        let mut t = distance / self.terminal + self.tau;
        for _ in 0..50 {
            let f = self.terminal * (t + self.tau * (-t / self.tau).exp_m1()) - distance;
            let df = self.terminal * (1.0 - (-t / self.tau).exp());
            t -= f / df;
        }
        t
    }
}

/// The column verification and its cost.
#[derive(Debug, Clone)]
pub struct ColumnRun {
    /// Overlap and landing checks.
    pub table: Table,
    /// Steps taken.
    pub steps: u64,
    /// Wall time of the run.
    pub wall: Duration,
    /// Largest relative error over the ten equilibrium overlaps.
    pub max_overlap_error: f64,
    /// Relative error of particle 0's landing time.
    pub first_landing_error: f64,
}

/// Runs the column to t = 1 s with the case's automatic step or `dt` (s).
pub fn run_column(dt: Option<f64>) -> Result<ColumnRun, VerifyError> {
    let run = run_column_on(dt, Comm::serial())?;
    Ok(run.expect("one rank reports"))
}

/// [`run_column`] on the ranks of `comm`: rank 0 returns the run (the
/// others None).
pub fn run_column_on(dt: Option<f64>, comm: Comm) -> Result<Option<ColumnRun>, VerifyError> {
    let case = Case::parse(COLUMN_CASE, "column")?;
    let mut sim = Simulation::new_on(&case, RunOptions { time_step: dt, ..Default::default() }, comm)?;
    let started = Instant::now();
    sim.advance_to(case.file.run.end_time)?;
    let wall = started.elapsed();
    Ok(sim.observe(diagnostics::measure_whole, |sim, snap| column_checks(sim, snap, dt, wall)))
}

/// The checks of the column `sim` has run, measured as `snap`.
fn column_checks(sim: &Simulation, snap: &Snapshot, dt: Option<f64>, wall: Duration) -> ColumnRun {
    let phys = ColumnPhysics::paper();
    let d = 2.0 * phys.radius;
    let mut checks = Vec::new();
    let overlap_of =
        |a: u32, b: Option<u32>| snap.contacts.iter().find(|c| c.a == a && c.b == b).map_or(0.0, |c| c.overlap);
    checks.push(Check {
        quantity: "floor contact h/d".into(),
        analytic: phys.equilibrium_overlap(0) / d,
        simulated: overlap_of(0, None) / d,
        tolerance: Some(OVERLAP_TOLERANCE),
    });
    for k in 1..10u32 {
        checks.push(Check {
            quantity: format!("pair {}-{} h/d", k - 1, k),
            analytic: phys.equilibrium_overlap(k as usize) / d,
            simulated: overlap_of(k - 1, Some(k)) / d,
            tolerance: Some(OVERLAP_TOLERANCE),
        });
    }
    let max_overlap_error = checks.iter().fold(0.0f64, |m, c| m.max(c.relative_error()));
    let slots = sim.particles().slots_by_id(sim.initial_count());
    for (k, slot) in slots.iter().enumerate().take(10) {
        // Particle k starts at 0.1 + 0.2 k mm and touches the stack below
        // (at rest, perfectly inelastic) when its centre is at 0.05 + 0.1 k mm.
        let fall = 0.05e-3 + 0.1e-3 * k as f64;
        let landed = slot.map_or(f64::NAN, |s| sim.particles().first_contact[s]);
        checks.push(Check {
            quantity: if k == 0 {
                "landing of particle 0 (exact), s".into()
            } else {
                format!("landing of particle {k} (inelastic est.), s")
            },
            analytic: phys.fall_time(fall),
            simulated: landed,
            tolerance: Some(if k == 0 { FIRST_LANDING_TOLERANCE } else { LATER_LANDING_TOLERANCE }),
        });
    }
    let first_landing_error = checks[10].relative_error();
    let table = Table {
        title: format!(
            "column (cases/column.toml) at t = {} s, {} steps, step {}",
            sim.time(),
            sim.steps(),
            dt.map_or("auto".to_string(), |dt| format!("{dt:e} s"))
        ),
        checks,
    };
    ColumnRun { table, steps: sim.steps(), wall, max_overlap_error, first_landing_error }
}

/// One particle of the paper's column released 0.05 mm above the floor
/// with mu = 0 (no drag) bouncing elastically, and the apex of each bounce.
#[derive(Debug, Clone)]
pub struct Bounce {
    /// Steps per Hertz collision time of the automatic step.
    pub steps_per_collision: f64,
    /// Steps taken.
    pub steps: u64,
    /// Release height of the centre, m.
    pub release: f64,
    /// Apex height of the centre after each bounce, m, in order.
    pub apexes: Vec<f64>,
}

impl Bounce {
    /// The bounce k (1-based) whose apex lies farthest from the first, and
    /// apex k / apex 1 there: 1 for an exact energy balance.
    pub fn largest_drift(&self) -> (usize, f64) {
        let first = self.apexes[0];
        let (k, apex) =
            self.apexes.iter().enumerate().fold((0, first), |(k, a), (j, &b)| {
                if (b - first).abs() > (a - first).abs() { (j, b) } else { (k, a) }
            });
        (k + 1, apex / first)
    }
}

/// The inviscid bounce: one paper particle released `lift` (m) above 0.05
/// mm over the floor with mu = 0, run for `bounces` bounces at
/// `steps_per_collision` (None: the case's default). Apexes are exact:
/// between contacts the flight is integrated exactly, so z + v_z^2 / 2g
/// right after separation is the apex.
pub fn bounce(bounces: usize, steps_per_collision: Option<f64>, lift: f64) -> Result<Bounce, VerifyError> {
    let mut case_text = COLUMN_CASE.to_string();
    let base = "base = [5.0e-4, 5.0e-4, 1.0e-4]";
    case_text = edit(&case_text, base, &format!("base = [5.0e-4, 5.0e-4, {:e}]", 1.0e-4 + lift));
    if let Some(steps) = steps_per_collision {
        let auto = "time_step = \"auto\"";
        case_text = edit(&case_text, auto, &format!("{auto}\nsteps_per_collision = {steps}"));
    }
    for (from, to) in [
        ("viscosity = 1.0e-3", "viscosity = 0.0"),
        ("count = 10", "count = 1"),
        ("positions = true", "positions = false"),
        ("contacts = true", "contacts = false"),
    ] {
        case_text = edit(&case_text, from, to);
    }
    let case = Case::parse(&case_text, "bounce")?;
    let mut sim = Simulation::new(&case, RunOptions::default())?;
    let g = ColumnPhysics::paper().gravity;
    let release = sim.particles().position[0].z;
    let mut apexes = Vec::with_capacity(bounces);
    let mut touching = false;
    while apexes.len() < bounces.max(1) {
        sim.step(f64::INFINITY)?;
        let now = sim.last_stats().touching > 0;
        if touching && !now {
            let (z, vz) = (sim.particles().position[0].z, sim.particles().velocity[0].z);
            apexes.push(z + vz * vz / (2.0 * g));
        }
        touching = now;
    }
    Ok(Bounce { steps_per_collision: case.file.run.steps_per_collision, steps: sim.steps(), release, apexes })
}

/// The checks of one bounce run: the first apex against the release
/// height, and the apex farthest from the first against it, each within
/// `tolerance` (None: reported, not checked).
pub fn bounce_checks(run: &Bounce, tolerance: Option<f64>) -> [Check; 2] {
    let (k, drift) = run.largest_drift();
    let setting = format!("{} steps/collision", run.steps_per_collision);
    [
        Check {
            quantity: format!("first apex / release height, {setting}"),
            analytic: 1.0,
            simulated: run.apexes[0] / run.release,
            tolerance,
        },
        Check {
            quantity: format!("farthest apex of {} / apex 1 (apex {k}), {setting}", run.apexes.len()),
            analytic: 1.0,
            simulated: drift,
            tolerance,
        },
    ]
}

/// Release heights of the bounce, above 0.05 mm: each bounce repeats the
/// one before, so where in a step the contact begins (which sets the
/// step's energy error) is the same every bounce and the errors add up;
/// 0.2 um shifts the landing by ~6 us, thousands of contact steps, so the
/// heights sample that phase.
const BOUNCE_LIFTS: [f64; 8] = [0.0, 2e-7, 4e-7, 6e-7, 8e-7, 1e-6, 1.2e-6, 1.4e-6];

/// [`bounce`] from each of [`BOUNCE_LIFTS`]: the run whose farthest apex
/// lies farthest from its first.
pub fn worst_bounce(bounces: usize, steps_per_collision: Option<f64>) -> Result<Bounce, VerifyError> {
    let mut worst: Option<Bounce> = None;
    for lift in BOUNCE_LIFTS {
        let run = bounce(bounces, steps_per_collision, lift)?;
        let off = |b: &Bounce| (b.largest_drift().1 - 1.0).abs().max((b.apexes[0] / b.release - 1.0).abs());
        if worst.as_ref().is_none_or(|w| off(&run) > off(w)) {
            worst = Some(run);
        }
    }
    Ok(worst.expect("at least one release height"))
}

/// `sedem verify column`'s bounce table: `bounces` bounces at
/// [`BOUNCE_STEPS_PER_COLLISION`], checked within [`BOUNCE_TOLERANCE`], and
/// at the default automatic step, reported.
pub fn bounce_table(bounces: usize) -> Result<Table, VerifyError> {
    let fine = worst_bounce(bounces, Some(BOUNCE_STEPS_PER_COLLISION))?;
    let default = worst_bounce(bounces, None)?;
    let mut checks = bounce_checks(&fine, Some(BOUNCE_TOLERANCE)).to_vec();
    checks.extend(bounce_checks(&default, None));
    Ok(Table {
        title: format!(
            "inviscid bounce (mu = 0) on the floor, {bounces} bounces: {} steps per collision checked ({} steps), \
             {} (the default) reported ({} steps)",
            fine.steps_per_collision, fine.steps, default.steps_per_collision, default.steps
        ),
        checks,
    })
}
