//! The `sedem run` driver: steps a case to its end, writing outputs at
//! every output interval and a summary at the end, also when a run fails.

use crate::case::{Case, CaseError};
use crate::diagnostics::{self, Snapshot};
use crate::output::{self, OutputError, SeriesWriter};
use crate::simulation::{Blowup, RunOptions, Simulation};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// How to run a case.
#[derive(Debug, Clone)]
pub struct RunSettings {
    /// Output folder.
    pub out_dir: PathBuf,
    /// Replace a previous run's files in `out_dir`.
    pub force: bool,
    /// Options over the case.
    pub options: RunOptions,
    /// Print progress (a bar on a terminal, plain lines otherwise).
    pub progress: bool,
}

/// Why a run stopped early.
#[derive(Debug)]
pub enum RunError {
    /// The case is invalid (exit code 2).
    Case(CaseError),
    /// The output folder cannot be used (exit code 2).
    Output(OutputError),
    /// The simulation blew up (exit code 3); outputs up to then are kept.
    Blowup(Blowup),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Case(e) => e.fmt(f),
            RunError::Output(e) => e.fmt(f),
            RunError::Blowup(e) => e.fmt(f),
        }
    }
}

impl std::error::Error for RunError {}

impl From<CaseError> for RunError {
    fn from(e: CaseError) -> Self {
        RunError::Case(e)
    }
}
impl From<OutputError> for RunError {
    fn from(e: OutputError) -> Self {
        RunError::Output(e)
    }
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// State at the end.
    pub last: Snapshot,
    /// Steps taken.
    pub steps: u64,
    /// Wall time, s.
    pub wall: Duration,
}

/// Runs a case to its end time.
pub fn run(case: &Case, settings: &RunSettings) -> Result<RunReport, RunError> {
    let mut sim = Simulation::new(case, settings.options)?;
    output::prepare_folder(&settings.out_dir, settings.force)?;
    let dir = &settings.out_dir;
    let spec = &case.file.output;
    let mut series = SeriesWriter::create(dir, spec.positions, spec.contacts)?;
    let mut last = diagnostics::measure(&sim);
    series.record(&sim, &last)?;
    let initial_energy = last.mechanical();

    let interval = case.file.run.output_interval;
    let end = case.file.run.end_time;
    let outputs = (end / interval - 1e-9).ceil() as u64;
    let progress = Progress::new(settings.progress, outputs);
    let started = Instant::now();
    for k in 1..=outputs {
        let target = (k as f64 * interval).min(end);
        if let Err(blowup) = sim.advance_to(target) {
            progress.finish();
            let failed = diagnostics::measure(&sim);
            output::write_final_state(dir, &sim)?;
            output::write_summary(dir, &sim, &failed, initial_energy, started.elapsed(), Some(blowup.to_string()))?;
            return Err(RunError::Blowup(blowup));
        }
        let t0 = Instant::now();
        last = diagnostics::measure(&sim);
        series.record(&sim, &last)?;
        sim.counters.output += t0.elapsed();
        progress.update(k, &sim, started.elapsed());
    }
    progress.finish();
    let wall = started.elapsed();
    output::write_final_state(dir, &sim)?;
    output::write_summary(dir, &sim, &last, initial_energy, wall, None)?;
    Ok(RunReport { last, steps: sim.steps, wall })
}

/// A progress bar on a terminal, a plain line per tenth of the run elsewhere.
struct Progress {
    bar: Option<ProgressBar>,
    plain: bool,
    outputs: u64,
}

impl Progress {
    fn new(enabled: bool, outputs: u64) -> Progress {
        let terminal = std::io::stderr().is_terminal();
        let bar = (enabled && terminal).then(|| {
            let bar = ProgressBar::new(outputs);
            if let Ok(style) = ProgressStyle::with_template("{bar:30} {percent:>3}%  {msg}  ETA {eta}") {
                bar.set_style(style);
            }
            bar
        });
        Progress { bar, plain: enabled && !terminal, outputs }
    }

    fn update(&self, k: u64, sim: &Simulation, wall: Duration) {
        let rate = sim.steps as f64 / wall.as_secs_f64().max(1e-9);
        let msg = format!("t = {:.4e} s  {:.3e} steps/s  dt = {:.2e} s", sim.time, rate, sim.current_step());
        if let Some(bar) = &self.bar {
            bar.set_position(k);
            bar.set_message(msg);
        } else if self.plain
            && (k * 10 / self.outputs.max(1) != (k - 1) * 10 / self.outputs.max(1) || k == self.outputs)
        {
            eprintln!("[{:>3}%] {msg}  wall {:.1} s", k * 100 / self.outputs.max(1), wall.as_secs_f64());
        }
    }

    fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}
