//! The `sedem run` driver: steps a case to its end, writing outputs at the
//! first step at or past every output time (the outputs never shorten a
//! step) and a summary at the end, also when a run fails.

use crate::case::{Case, CaseError};
use crate::diagnostics::{self, Snapshot};
use crate::layer::LayerDiagnostics;
use crate::output::{self, FieldsWriter, LayerSeries, Outcome, OutputError, SeriesWriter};
use crate::simulation::{Blowup, RunOptions, Simulation};
use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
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
    /// Set (by a Ctrl-C handler) to stop the run at the next output time,
    /// with every file closed and complete.
    pub interrupt: Arc<AtomicBool>,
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
    /// The user interrupted the run (exit code 130) at this time, s;
    /// outputs up to then are complete.
    Interrupted(f64),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Case(e) => e.fmt(f),
            RunError::Output(e) => e.fmt(f),
            RunError::Blowup(e) => e.fmt(f),
            RunError::Interrupted(t) => write!(f, "interrupted at t = {t:.6e} s"),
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
    /// The layer at the end (cases that measure one).
    pub layer: Option<LayerDiagnostics>,
}

/// The layer's outputs: `layer.csv` and, if asked, `fields.nc`.
struct LayerOutput {
    series: LayerSeries,
    fields: Option<FieldsWriter>,
    last: Option<LayerDiagnostics>,
}

impl LayerOutput {
    fn create(dir: &Path, case: &Case, sim: &Simulation, force: bool) -> Result<Option<LayerOutput>, OutputError> {
        if sim.layer().is_none() {
            return Ok(None);
        }
        let fields = if case.file.output.fields { Some(FieldsWriter::create(dir, case, sim, force)?) } else { None };
        Ok(Some(LayerOutput { series: LayerSeries::create(dir)?, fields, last: None }))
    }

    fn record(&mut self, sim: &Simulation) -> Result<(), OutputError> {
        let Some(state) = sim.measure_layer() else { return Ok(()) };
        self.series.record(&state.diagnostics)?;
        if let Some(fields) = &mut self.fields {
            fields.record(sim, &state)?;
        }
        self.last = Some(state.diagnostics);
        Ok(())
    }

    fn close(self) -> Result<Option<LayerDiagnostics>, OutputError> {
        if let Some(fields) = self.fields {
            fields.close()?;
        }
        Ok(self.last)
    }
}

/// Runs a case to its end time (or until `settings.interrupt` is set).
pub fn run(case: &Case, settings: &RunSettings) -> Result<RunReport, RunError> {
    let mut sim = Simulation::new(case, settings.options)?;
    output::prepare_folder(&settings.out_dir, settings.force)?;
    let dir = &settings.out_dir;
    let spec = &case.file.output;
    let mut series = SeriesWriter::create(dir, spec.positions, spec.contacts)?;
    let mut layer = LayerOutput::create(dir, case, &sim, settings.force)?;
    let mut last = diagnostics::measure(&sim);
    series.record(&sim, &last)?;
    if let Some(layer) = &mut layer {
        layer.record(&sim)?;
    }
    let initial_energy = last.mechanical();
    let mut recorded = sim.time();

    let interval = case.file.run.output_interval;
    let end = case.file.run.end_time;
    let outputs = (end / interval - 1e-9).ceil() as u64;
    let progress = Progress::new(settings.progress, outputs);
    let started = Instant::now();
    let mut outcome = Outcome::Finished;
    for k in 1..=outputs {
        if settings.interrupt.load(Ordering::Relaxed) {
            outcome = Outcome::Interrupted;
            break;
        }
        let target = (k as f64 * interval).min(end);
        if let Err(blowup) = sim.advance_past(target, end) {
            sim.synchronise();
            last = diagnostics::measure(&sim);
            outcome = Outcome::Failed(blowup.to_string());
            progress.finish();
            let layer = layer.map(LayerOutput::close).transpose()?.flatten();
            output::write_final_state(dir, &sim)?;
            output::write_summary(dir, &sim, &last, initial_energy, started.elapsed(), &outcome, layer.as_ref())?;
            warn_of_clamps(&sim);
            return Err(RunError::Blowup(blowup));
        }
        // A step that passed several output times is recorded once, at
        // the time it reached.
        if sim.time() > recorded {
            let t0 = Instant::now();
            let measured = sim.with_synchronised(|sim| -> Result<_, OutputError> {
                let measured = diagnostics::measure(sim);
                series.record(sim, &measured)?;
                if let Some(layer) = &mut layer {
                    layer.record(sim)?;
                }
                Ok(measured)
            })?;
            last = measured;
            recorded = sim.time();
            sim.book_output_time(t0.elapsed());
        }
        progress.update(k, &sim, started.elapsed());
    }
    sim.synchronise();
    progress.finish();
    let wall = started.elapsed();
    let layer = layer.map(LayerOutput::close).transpose()?.flatten();
    output::write_final_state(dir, &sim)?;
    output::write_summary(dir, &sim, &last, initial_energy, wall, &outcome, layer.as_ref())?;
    warn_of_clamps(&sim);
    if outcome == Outcome::Interrupted {
        return Err(RunError::Interrupted(sim.time()));
    }
    Ok(RunReport { last, steps: sim.steps(), wall, layer })
}

/// A line on stderr when a safety clamp of the coupled model acted: the run
/// went through states the model does not resolve, and its figures there are
/// the clamp's, not the physics'.
fn warn_of_clamps(sim: &Simulation) {
    if let Some(warning) = sim.fluid().and_then(|f| f.clamps().warning()) {
        eprintln!("{warning}");
    }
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
        let rate = sim.steps() as f64 / wall.as_secs_f64().max(1e-9);
        let msg = format!("t = {:.4e} s  {:.3e} steps/s  dt = {:.2e} s", sim.time(), rate, sim.current_step());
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
