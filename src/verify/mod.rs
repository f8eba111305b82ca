//! Verification against exact answers: `sedem verify ...` prints a table of
//! analytic value, simulated value, relative error, tolerance and verdict.

pub mod column;
pub mod coupling;
pub mod page;

use std::fmt;

/// `text` with every `from` replaced by `to`. The texts edited here are
/// built in, so a missing `from` is a fault of this crate: it panics
/// rather than run a scene other than the one described.
fn edit(text: &str, from: &str, to: &str) -> String {
    assert!(text.contains(from), "the built-in case has no `{from}` to replace");
    text.replace(from, to)
}

/// One checked quantity.
#[derive(Debug, Clone)]
pub struct Check {
    /// What is compared.
    pub quantity: String,
    /// Exact value.
    pub analytic: f64,
    /// Simulated value.
    pub simulated: f64,
    /// Largest allowed |simulated / analytic - 1|; None for a value that is
    /// reported, not checked.
    pub tolerance: Option<f64>,
}

impl Check {
    /// |simulated / analytic - 1|.
    pub fn relative_error(&self) -> f64 {
        (self.simulated / self.analytic - 1.0).abs()
    }

    /// Whether the error is within tolerance (NaN fails); a reported value
    /// always passes.
    pub fn passes(&self) -> bool {
        self.tolerance.is_none_or(|tolerance| self.relative_error() <= tolerance)
    }

    /// "pass", "FAIL", or "report" for a value without a tolerance.
    pub fn verdict(&self) -> &'static str {
        match (self.tolerance, self.passes()) {
            (None, _) => "report",
            (Some(_), true) => "pass",
            (Some(_), false) => "FAIL",
        }
    }
}

/// A verification table.
#[derive(Debug, Clone, Default)]
pub struct Table {
    /// Title line.
    pub title: String,
    /// The checks.
    pub checks: Vec<Check>,
}

impl Table {
    /// Whether every check passes.
    pub fn passes(&self) -> bool {
        self.checks.iter().all(Check::passes)
    }
}

impl fmt::Display for Table {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let width = self.checks.iter().map(|c| c.quantity.chars().count()).fold(36, usize::max);
        writeln!(f, "{}", self.title)?;
        writeln!(
            f,
            "{:<width$} {:>15} {:>15} {:>10} {:>9}  result",
            "quantity", "analytic", "simulated", "rel.error", "tolerance"
        )?;
        for c in &self.checks {
            let tolerance = c.tolerance.map_or("-".to_string(), |t| format!("{t:.1e}"));
            writeln!(
                f,
                "{:<width$} {:>15.8e} {:>15.8e} {:>10.2e} {:>9}  {}",
                c.quantity,
                c.analytic,
                c.simulated,
                c.relative_error(),
                tolerance,
                c.verdict()
            )?;
        }
        Ok(())
    }
}
