//! The verification page, `docs/verification.md`: every check of `sedem
//! verify column|stokes|hindered|bed|fluidised` in one markdown table, with the
//! source of its reference and the command and suite test that reproduce
//! it. `sedem verify all --markdown` prints it.
//!
//! A row's static part (check, reference, tolerance, command, test) is an
//! [`Entry`], known without running anything; its numbers come from the
//! [`Check`] that the verification returns. The suite holds the page to
//! both: the static columns of every row, and the whole rows of the
//! verifications its tests run.

use super::column::{
    self, BOUNCE_STEPS_PER_COLLISION, BOUNCE_TOLERANCE, BOUNCES, DEFAULT_STEPS_PER_COLLISION, VerifyError,
};
use super::coupling::{
    self, BED_TOLERANCE, FLUID_STEP_TOLERANCE, FLUIDISED_TOLERANCE, HINDERED_TOLERANCE, RICHARDSON_ZAKI_EXPONENT,
    STOKES_TOLERANCE,
};
use super::{Check, Table};

/// The page's path in the repository.
pub const PATH: &str = "docs/verification.md";

/// The page's text above its table.
pub const INTRO: &str = "# Verification\n\
\n\
Every check of sedem against an exact or published answer, one row each, as `sedem verify all --markdown` \
prints it (this page is that output; regenerate it with `cargo run --release -- verify all --markdown > \
docs/verification.md`, under a minute on 2 cores). The column is `cases/column.toml` to t = 1 s at the \
automatic step; the coupled checks are glass spheres, of 0.1 mm in a viscous liquid (μ = 0.05 Pa s, Re ~ 1e-3) \
and in water for the fluidised bed.\n";

/// The table's header and separator lines.
pub const HEADER: &str = "| check | reference (source) | reference value | sedem | rel. error | tolerance | result | \
command | suite test |\n|---|---|---|---|---|---|---|---|---|\n";

/// The page's text below its table.
pub const NOTES: &str = "\n\
rel. error is \\|sedem / reference − 1\\|; a row with result \"report\" shows a value without holding it to a \
tolerance. A suite test runs with `cargo test --release --test suite TEST`; it checks the same values as the \
command, and its row on this page.\n";

/// The verifications, in the page's order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Group {
    /// The paper's column: equilibrium overlaps and landing times.
    Column,
    /// The inviscid bounce.
    Bounce,
    /// One sphere against Stokes–Hasimoto.
    Stokes,
    /// Suspensions against Richardson–Zaki.
    Hindered,
    /// A fixed bed against Carman–Kozeny.
    Bed,
    /// A liquid-fluidised bed at Re_t = 0.1 against Richardson–Zaki.
    FluidisedLowRe,
    /// A liquid-fluidised bed at Re_t = 12 against Garside–Al-Dibouni, at two
    /// fluid steps.
    FluidisedFiniteRe,
}

/// The static part of one row.
#[derive(Debug, Clone, PartialEq)]
pub struct Entry {
    /// What is checked.
    pub check: String,
    /// The reference and its source.
    pub reference: String,
    /// The tolerance on |sedem / reference - 1| (None: reported).
    pub tolerance: Option<f64>,
    /// The command that prints it.
    pub command: &'static str,
    /// The suite test that checks it.
    pub test: &'static str,
}

impl Group {
    /// Every group, in the page's order.
    pub const ALL: [Group; 7] = [
        Group::Column,
        Group::Bounce,
        Group::Stokes,
        Group::Hindered,
        Group::Bed,
        Group::FluidisedLowRe,
        Group::FluidisedFiniteRe,
    ];

    /// The title of the group's text table.
    pub fn title(self) -> &'static str {
        match self {
            Group::Column => "column (cases/column.toml) at t = 1 s, automatic step",
            Group::Bounce => "inviscid bounce (mu = 0) on the floor",
            Group::Stokes => "one sphere settling in a periodic box against Stokes-Hasimoto",
            Group::Hindered => "hindered settling, Di Felice drag, against Richardson-Zaki",
            Group::Bed => "fixed bed against Carman-Kozeny",
            Group::FluidisedLowRe => "liquid-fluidised bed at Re_t = 0.1 against Richardson-Zaki",
            Group::FluidisedFiniteRe => "liquid-fluidised bed at Re_t = 12 against Garside-Al-Dibouni",
        }
    }

    /// The command and the suite test of the group.
    fn reproduced_by(self) -> (&'static str, &'static str) {
        match self {
            Group::Column => ("sedem verify column", "physics::column_matches_exact_equilibrium_and_landing_times"),
            Group::Bounce => ("sedem verify column", "physics::inviscid_bounce_keeps_its_apex_height"),
            Group::Stokes => ("sedem verify stokes", "coupling::single_particle_settles_at_the_stokes_velocity"),
            Group::Hindered => {
                ("sedem verify hindered", "coupling::hindered_settling_follows_richardson_zaki_with_di_felice_drag")
            }
            Group::Bed => ("sedem verify bed", "coupling::fixed_bed_pressure_drop_matches_carman_kozeny"),
            Group::FluidisedLowRe => {
                ("sedem verify fluidised", "coupling::fluidised_bed_at_low_reynolds_number_expands_as_richardson_zaki")
            }
            Group::FluidisedFiniteRe => (
                "sedem verify fluidised",
                "coupling::fluidised_bed_at_finite_reynolds_number_expands_as_garside_al_dibouni_at_two_fluid_steps",
            ),
        }
    }

    /// The static part of the group's rows, in order.
    pub fn entries(self) -> Vec<Entry> {
        let (command, test) = self.reproduced_by();
        let entry = |check: String, reference: String, tolerance: Option<f64>| Entry {
            check,
            reference,
            tolerance,
            command,
            test,
        };
        let hertz = "(Hertz 1882; the case of Dyachenko 2012)";
        match self {
            Group::Column => {
                let mut rows = vec![entry(
                    "floor contact h/d".into(),
                    format!(
                        "Hertz overlap (F / (E √R*))^(2/3) at rest under the weight F of 10 particles, R* = r {hertz}"
                    ),
                    Some(column::OVERLAP_TOLERANCE),
                )];
                for k in 1..10 {
                    rows.push(entry(
                        format!("pair {}-{k} h/d", k - 1),
                        format!(
                            "Hertz overlap at rest under the weight of the {} above, R* = r/2 {hertz}",
                            if k == 9 { "1 particle".to_string() } else { format!("{} particles", 10 - k) }
                        ),
                        Some(column::OVERLAP_TOLERANCE),
                    ));
                }
                rows.push(entry(
                    "landing of particle 0, s".into(),
                    "exact Stokes fall of 0.05 mm from rest, v_t (t − τ (1 − e^(−t/τ))) (Stokes 1851)".into(),
                    Some(column::FIRST_LANDING_TOLERANCE),
                ));
                for k in 1..10 {
                    rows.push(entry(
                        format!("landing of particle {k}, s"),
                        format!(
                            "Stokes fall of {:.2} mm onto the stack below at rest (Stokes 1851; an estimate: the \
                             stack still bounces)",
                            0.05 + 0.1 * k as f64
                        ),
                        Some(column::LATER_LANDING_TOLERANCE),
                    ));
                }
                rows
            }
            Group::Bounce => {
                let mut rows = Vec::new();
                for (steps, tolerance) in
                    [(BOUNCE_STEPS_PER_COLLISION, Some(BOUNCE_TOLERANCE)), (DEFAULT_STEPS_PER_COLLISION, None)]
                {
                    let setting = if tolerance.is_some() {
                        format!("{steps} steps per collision, the worst of 8 release heights")
                    } else {
                        format!("{steps} steps per collision (the default), the worst of 8 release heights")
                    };
                    rows.push(entry(
                        format!("inviscid bounce, {setting}: first apex / release height"),
                        "energy conservation at μ = 0: the apex is the release height".into(),
                        tolerance,
                    ));
                    rows.push(entry(
                        format!("inviscid bounce, {setting}: the apex of {BOUNCES} farthest from the first / apex 1"),
                        "energy conservation at μ = 0: every apex is the first".into(),
                        tolerance,
                    ));
                }
                rows
            }
            Group::Stokes => coupling::STOKES_CELLS
                .iter()
                .map(|cells| {
                    entry(
                        format!("one sphere's settling speed, cells of {cells} d, m/s"),
                        "Stokes (1851) v_t with Hasimoto's (1959) periodic-box factor 1 − 2.8373 a/L + 4.19 (a/L)³"
                            .into(),
                        Some(STOKES_TOLERANCE),
                    )
                })
                .collect(),
            Group::Hindered => {
                let mut rows: Vec<Entry> = coupling::FRACTIONS
                    .iter()
                    .map(|phi| {
                        entry(
                            format!("hindered settling speed, solid fraction {phi}, m/s"),
                            format!(
                                "Richardson–Zaki (1954) v_t ε^{RICHARDSON_ZAKI_EXPONENT} in the periodic box of 24 d: \
                                 × (1 − 2.8373 (a/L) f S(0)), f = ε^(2 − {RICHARDSON_ZAKI_EXPONENT}), S(0) of hard \
                                 spheres (Hasimoto 1959; Percus–Yevick)"
                            ),
                            Some(HINDERED_TOLERANCE),
                        )
                    })
                    .collect();
                rows.push(entry(
                    "fitted exponent n of v / v_t = ε^n, the box's retardation taken out".into(),
                    format!("Richardson–Zaki (1954): n = {RICHARDSON_ZAKI_EXPONENT} for Re_p < 0.2"),
                    None,
                ));
                rows
            }
            Group::Bed => vec![entry(
                "fixed bed's pressure gradient (simple cubic, ε = 1 − π/6), Pa/m".into(),
                "Carman–Kozeny 180 μ U (1 − ε)² / (ε³ d²) at the measured ε (Kozeny 1927; Carman 1937)".into(),
                Some(BED_TOLERANCE),
            )],
            Group::FluidisedLowRe => {
                let reference = format!(
                    "the imposed inflow U, set for ε = 0.55 by Richardson–Zaki (1954) U = v_t ε^n, \
                     n = {RICHARDSON_ZAKI_EXPONENT} for Re_t < 0.2"
                );
                vec![
                    entry(
                        "fluidised bed at Re_t = 0.1 (r = Δt_f f / τ ≈ 100): v_t ε^n at the mean porosity ε of the \
                         bed's middle over 80–140 d / v_t, m/s"
                            .into(),
                        reference.clone(),
                        Some(FLUIDISED_TOLERANCE),
                    ),
                    entry("the same at the worst sample of the window, m/s".into(), reference, None),
                ]
            }
            Group::FluidisedFiniteRe => {
                let reference = "the imposed inflow U, set for ε = 0.55 by Richardson–Zaki's U = v_t ε^n with Garside \
                                 & Al-Dibouni's (1977) n: (5.1 − n) / (n − 2.7) = 0.1 Re_t^0.9, v_t of Schiller–Naumann's \
                                 drag"
                    .to_string();
                let worst = |step: &str| {
                    format!(
                        "fluidised bed at Re_t = 12, Wen–Yu drag, {step}: v_t ε^n at the worst sample of the middle's \
                         porosity ε over 80–110 d / v_t, m/s"
                    )
                };
                vec![
                    entry(worst("automatic fluid step"), reference.clone(), Some(FLUIDISED_TOLERANCE)),
                    entry(worst("half the fluid step"), reference, Some(FLUIDISED_TOLERANCE)),
                    entry(
                        "fluidised bed at Re_t = 12: mean porosity of the middle at half the fluid step".into(),
                        "the same at the automatic fluid step".into(),
                        Some(FLUID_STEP_TOLERANCE),
                    ),
                ]
            }
        }
    }

    /// Runs the group's verification and returns its checks, in the order
    /// of [`Self::entries`].
    pub fn run(self) -> Result<Vec<Check>, VerifyError> {
        Ok(match self {
            Group::Column => column::run_column(None)?.table.checks,
            Group::Bounce => column::bounce_table(BOUNCES)?.checks,
            Group::Stokes => coupling::stokes_table()?.0.checks,
            Group::Hindered => {
                let (table, exponent) = coupling::hindered_table("di_felice", true)?;
                hindered_checks(&table, exponent)
            }
            Group::Bed => vec![coupling::fixed_bed(true)?.0],
            Group::FluidisedLowRe => coupling::fluidised_table(true)?.0.checks,
            Group::FluidisedFiniteRe => coupling::finite_reynolds_fluidised_table(true)?.0.checks,
        })
    }
}

/// The hindered group's checks: the speeds of `table` and the fitted
/// `exponent`, reported against Richardson–Zaki's.
pub fn hindered_checks(table: &Table, exponent: f64) -> Vec<Check> {
    let mut checks = table.checks.clone();
    checks.push(Check {
        quantity: "fitted exponent n".into(),
        analytic: RICHARDSON_ZAKI_EXPONENT,
        simulated: exponent,
        tolerance: None,
    });
    checks
}

/// A tolerance as the page writes it.
fn tolerance_cell(tolerance: Option<f64>) -> String {
    tolerance.map_or("–".to_string(), |t| format!("{t:e}"))
}

/// The static cells of a row, in the page's columns: check, reference,
/// tolerance, command, test.
pub fn static_cells(entry: &Entry) -> [String; 5] {
    [
        entry.check.clone(),
        entry.reference.clone(),
        tolerance_cell(entry.tolerance),
        format!("`{}`", entry.command),
        format!("`{}`", entry.test),
    ]
}

/// The markdown rows of `group` with the numbers of `checks` (as
/// [`Group::run`] returns them). Panics if the checks do not match the
/// group's entries in number or tolerance: the page would then describe
/// other checks than those run.
pub fn rows(group: Group, checks: &[Check]) -> Vec<String> {
    let entries = group.entries();
    assert_eq!(entries.len(), checks.len(), "{group:?}: {} entries for {} checks", entries.len(), checks.len());
    entries
        .iter()
        .zip(checks)
        .map(|(entry, check)| {
            assert_eq!(entry.tolerance, check.tolerance, "{group:?}: `{}` against `{}`", entry.check, check.quantity);
            let [name, reference, tolerance, command, test] = static_cells(entry);
            format!(
                "| {name} | {reference} | {:.8e} | {:.8e} | {:.2e} | {tolerance} | {} | {command} | {test} |",
                check.analytic,
                check.simulated,
                check.relative_error(),
                check.verdict()
            )
        })
        .collect()
}

/// The whole page from every group's checks.
pub fn markdown(results: &[(Group, Vec<Check>)]) -> String {
    let mut page = format!("{INTRO}\n{HEADER}");
    for (group, checks) in results {
        for row in rows(*group, checks) {
            page.push_str(&row);
            page.push('\n');
        }
    }
    page.push_str(NOTES);
    page
}
