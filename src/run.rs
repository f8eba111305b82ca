//! The `sedem run` driver: steps a case to its end, writing outputs at the
//! first step at or past every output time (the outputs never shorten a
//! step), checkpoints at the outputs they fall on, and a summary at the end,
//! also when a run fails or is interrupted. [`resume`] continues a run from
//! its newest checkpoint, bit for bit as if it had never stopped.

use crate::case::{Case, CaseError, OutputSpec};
use crate::checkpoint::{self, Checkpoint, CheckpointError, Resumed, RunPosition, StoredOptions};
use crate::diagnostics::{self, Snapshot};
use crate::layer::LayerDiagnostics;
use crate::output::{
    self, CheckpointRecord, FieldsWriter, LayerSeries, Outcome, OutputError, RunHistory, SeriesWriter, VtkWriter,
};
use crate::ranks::Comm;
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
    /// Replace a previous run's files in `out_dir`; on resume, accept a
    /// changed case.
    pub force: bool,
    /// Options over the case.
    pub options: RunOptions,
    /// Print progress (a bar on a terminal, plain lines otherwise).
    pub progress: bool,
    /// Set (by a Ctrl-C handler) to stop the run at the next output time,
    /// with a checkpoint and every file closed and complete.
    pub interrupt: Arc<AtomicBool>,
    /// Wall time between checkpoints besides the case's simulated interval
    /// (None: by simulated time only).
    pub checkpoint_wall: Option<Duration>,
}

/// Why a run stopped early.
#[derive(Debug)]
pub enum RunError {
    /// The case is invalid (exit code 2).
    Case(CaseError),
    /// The output folder cannot be used (exit code 2).
    Output(OutputError),
    /// No checkpoint can be written or resumed from (exit code 2).
    Checkpoint(CheckpointError),
    /// The simulation blew up (exit code 3); outputs up to then are kept,
    /// and the state at the last output before it is checkpointed (the
    /// checkpoint's time, s; None when there is none).
    Blowup(Blowup, Option<f64>),
    /// The user interrupted the run (exit code 130) at this time, s;
    /// outputs up to then are complete.
    Interrupted(f64),
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Case(e) => e.fmt(f),
            RunError::Output(e) => e.fmt(f),
            RunError::Checkpoint(e) => e.fmt(f),
            RunError::Blowup(e, _) => e.fmt(f),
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
impl From<CheckpointError> for RunError {
    fn from(e: CheckpointError) -> Self {
        RunError::Checkpoint(e)
    }
}

/// What a finished run reports.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// State at the end.
    pub last: Snapshot,
    /// Steps taken (over every resume).
    pub steps: u64,
    /// Particles at the end.
    pub particles: usize,
    /// Wall time (over every resume), s.
    pub wall: Duration,
    /// The layer at the end (cases that measure one).
    pub layer: Option<LayerDiagnostics>,
    /// Where the run was resumed from: the checkpoint's time (s), if it was.
    pub resumed_at: Option<f64>,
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

    /// Records the layer now; returns its porosity per cell.
    fn record(&mut self, sim: &Simulation) -> Result<Option<Vec<f64>>, OutputError> {
        let Some(state) = sim.measure_layer() else { return Ok(None) };
        self.series.record(&state.diagnostics)?;
        if let Some(fields) = &mut self.fields {
            fields.record(sim, &state)?;
        }
        self.last = Some(state.diagnostics);
        Ok(Some(state.porosity))
    }

    fn close(self) -> Result<Option<LayerDiagnostics>, OutputError> {
        if let Some(fields) = self.fields {
            fields.close()?;
        }
        Ok(self.last)
    }
}

/// Each output file's name and length, bytes.
type FileLengths = Vec<(String, u64)>;

/// Every file a run appends to as it goes.
struct Outputs {
    series: SeriesWriter,
    layer: Option<LayerOutput>,
    vtk: Option<VtkWriter>,
}

impl Outputs {
    fn create(dir: &Path, case: &Case, sim: &Simulation, force: bool) -> Result<Outputs, OutputError> {
        let spec = &case.file.output;
        let series = SeriesWriter::create(dir, spec.positions, spec.contacts)?;
        let grid = sim.layer().is_some() || sim.fluid().is_some();
        let vtk = if spec.vtk { Some(VtkWriter::create(dir, grid)?) } else { None };
        Ok(Outputs { series, layer: LayerOutput::create(dir, case, sim, force)?, vtk })
    }

    /// The files of a run in `dir` cut back to where they stood at
    /// `position`; every file is checked before any is cut.
    fn reopen(dir: &Path, case: &Case, sim: &Simulation, position: &RunPosition) -> Result<Outputs, OutputError> {
        output::check_lengths(dir, &position.files)?;
        if let Some(slices) = position.field_slices {
            FieldsWriter::check_slices(dir, slices as usize)?;
        }
        if let Some(frames) = position.vtk_frames {
            VtkWriter::listed_times(dir, frames as usize)?;
        }
        // The NetCDF copy is made first: it is the step that can fail on a
        // sound folder, and until it is put in place nothing is cut.
        let mut fields = match position.field_slices {
            Some(slices) => Some(FieldsWriter::reopen(dir, case, sim, slices as usize)?),
            None => None,
        };
        let csv = (|| -> Result<_, OutputError> {
            let series = SeriesWriter::reopen(dir, &position.files, position.initial_energy)?;
            let layer = match position.files.iter().find(|(name, _)| name == "layer.csv") {
                Some((_, length)) => Some(LayerSeries::reopen(dir, *length)?),
                None => None,
            };
            Ok((series, layer))
        })();
        let (series, layer_series) = match csv {
            Ok(files) => files,
            Err(e) => {
                if let Some(fields) = fields {
                    fields.abandon();
                }
                return Err(e);
            }
        };
        if let Some(fields) = &mut fields {
            fields.replace_old()?;
        }
        let layer = layer_series.map(|series| LayerOutput {
            series,
            fields,
            last: sim.measure_layer().map(|state| state.diagnostics),
        });
        let grid = sim.layer().is_some() || sim.fluid().is_some();
        let vtk = match position.vtk_frames {
            Some(frames) => Some(VtkWriter::reopen(dir, grid, frames as usize)?),
            None => None,
        };
        Ok(Outputs { series, layer, vtk })
    }

    fn record(&mut self, sim: &Simulation, measured: &Snapshot) -> Result<(), OutputError> {
        self.series.record(sim, measured)?;
        let porosity = match &mut self.layer {
            Some(layer) => layer.record(sim)?,
            None => None,
        };
        if let Some(vtk) = &mut self.vtk {
            vtk.record(sim, measured, porosity.as_deref())?;
        }
        Ok(())
    }

    /// Syncs the files to disk: their lengths (name, bytes) and the time
    /// slices of `fields.nc`.
    fn sync(&mut self) -> Result<(FileLengths, Option<u64>, Option<u64>), OutputError> {
        let mut files = self.series.sync()?;
        let mut slices = None;
        if let Some(layer) = &mut self.layer {
            files.push(layer.series.sync()?);
            if let Some(fields) = &mut layer.fields {
                fields.sync_to_disk()?;
                slices = Some(fields.slices() as u64);
            }
        }
        Ok((files, slices, self.vtk.as_ref().map(|v| v.frames() as u64)))
    }
}

/// A run in progress: the simulation, its outputs and where the loop over
/// output times stands.
struct Runner<'a> {
    case: &'a Case,
    dir: PathBuf,
    /// Held while the run goes on, so that no second run or resume takes
    /// the folder meanwhile.
    _lock: Option<RunLock>,
    options: StoredOptions,
    sim: Simulation,
    /// The files (None on the ranks other than 0 of a run on several).
    outputs: Option<Outputs>,
    /// Index k of the next output time k * output_interval.
    next_output: u64,
    /// Time of the last output written, s.
    recorded: f64,
    initial_energy: f64,
    last: Snapshot,
    /// Wall time of the run before this process took it up, s.
    wall_before: f64,
    /// Steps taken before this process took it up.
    steps_before: u64,
    /// End of the run, s.
    end: f64,
    history: RunHistory,
}

/// Runs a case to its end time (or until `settings.interrupt` is set).
pub fn run(case: &Case, settings: &RunSettings) -> Result<RunReport, RunError> {
    run_on(case, settings, Comm::serial())
}

/// Runs a case on the ranks of `comm` (see [`crate::ranks`]): every rank
/// steps its part, and rank 0 alone writes the files, of the whole system.
/// Checkpoints are written on one rank only.
pub fn run_on(case: &Case, settings: &RunSettings, comm: Comm) -> Result<RunReport, RunError> {
    let mut sim = Simulation::new_on(case, settings.options, comm)?;
    let opened = sim.as_gathered(|sim| -> Result<(RunLock, Outputs), RunError> {
        let lock = RunLock::take(&settings.out_dir)?;
        output::prepare_folder(&settings.out_dir, settings.force)?;
        Ok((lock, Outputs::create(&settings.out_dir, case, sim, settings.force)?))
    });
    let (lock, mut outputs) = agree_opened(&sim, opened, &settings.out_dir)?.unzip();
    let recorded = sim.observe(diagnostics::measure_whole, |sim, measured| -> Result<Snapshot, OutputError> {
        if let Some(outputs) = &mut outputs {
            outputs.record(sim, measured)?;
        }
        Ok(measured.clone())
    });
    let last = agree_recorded(&sim, recorded, &settings.out_dir)?;
    let last = last.unwrap_or_else(|| diagnostics::measure(&sim));
    let runner = Runner {
        case,
        dir: settings.out_dir.clone(),
        _lock: lock,
        options: StoredOptions::of(&settings.options),
        recorded: sim.time(),
        initial_energy: last.mechanical(),
        sim,
        outputs,
        next_output: 1,
        last,
        wall_before: 0.0,
        steps_before: 0,
        end: case.file.run.end_time,
        history: RunHistory { overrides: case.overrides.clone(), ..RunHistory::default() },
    };
    runner.run(settings)
}

/// Resumes the run in `settings.out_dir` from its newest valid checkpoint,
/// to the end time of `given` (the case file named on the command line) or
/// of the stored case. The output files are cut back to the checkpoint and
/// appended to; nothing is touched until the checkpoint, the case and the
/// files have all been checked.
pub fn resume(checkpoint: &Checkpoint, given: Option<&Case>, settings: &RunSettings) -> Result<RunReport, RunError> {
    resume_on(checkpoint, given, settings, Comm::serial())
}

/// [`resume`] on the ranks of `comm`, as many as the run that wrote the
/// checkpoint: each rank takes up its own state, rank 0 the files.
pub fn resume_on(
    checkpoint: &Checkpoint,
    given: Option<&Case>,
    settings: &RunSettings,
    comm: Comm,
) -> Result<RunReport, RunError> {
    let Resumed { case, end, changed } = checkpoint::case_to_resume(checkpoint, given, settings.force)?;
    let stored = checkpoint.options;
    let mut sim = Simulation::new_on(&case, stored.run_options(), comm)?;
    checkpoint.restore(&mut sim, changed.then_some(&case))?;
    let position = checkpoint.position.clone();
    // Every rank has read the checkpoint by now (building the simulation
    // agreed on its first step), so rank 0 may set passed-over files aside.
    let opened = sim.as_gathered(|sim| -> Result<(RunLock, Outputs), RunError> {
        let lock = RunLock::take(&settings.out_dir)?;
        let outputs = Outputs::reopen(&settings.out_dir, &case, sim, &position)?;
        checkpoint.set_aside_passed_over()?;
        Ok((lock, outputs))
    });
    let (lock, outputs) = agree_opened(&sim, opened, &settings.out_dir)?.unzip();
    let last = sim.observe(diagnostics::measure_whole, |_, measured| measured.clone());
    let last = last.unwrap_or_else(|| diagnostics::measure(&sim));
    let mut history = RunHistory {
        overrides: case.overrides.clone(),
        resumes: position.resumes.clone(),
        checkpoints_written: position.checkpoints_written,
        ..RunHistory::default()
    };
    history.resumes.push((checkpoint.time, checkpoint.steps));
    // The last output of a run that ended off the output grid was taken
    // at its end; an extended run still owes the output time after it.
    let interval = case.file.run.output_interval;
    let mut next_output = position.next_output;
    while next_output > 1 && (next_output - 1) as f64 * interval > position.recorded * (1.0 + 1e-12) {
        next_output -= 1;
    }
    let runner = Runner {
        case: &case,
        dir: settings.out_dir.clone(),
        _lock: lock,
        options: stored,
        sim,
        outputs,
        next_output,
        recorded: position.recorded,
        initial_energy: position.initial_energy,
        last,
        wall_before: position.wall,
        steps_before: checkpoint.steps,
        end,
        history,
    };
    runner.run(settings)
}

impl Runner<'_> {
    /// Steps to `end` (s) output by output, checkpointing on the way.
    fn run(mut self, settings: &RunSettings) -> Result<RunReport, RunError> {
        let end = self.end;
        let interval = self.case.file.run.output_interval;
        let checkpoint_interval =
            self.case.file.output.checkpoint_interval.unwrap_or(OutputSpec::OUTPUTS_PER_CHECKPOINT * interval);
        let outputs = (end / interval - 1e-9).ceil() as u64;
        let progress = Progress::new(settings.progress, outputs);
        let started = Instant::now();
        let mut last_checkpoint = Instant::now();
        let mut next_checkpoint = next_multiple(self.recorded, checkpoint_interval);
        let mut outcome = Outcome::Finished;
        while self.next_output <= outputs {
            if self.sim.any_rank(settings.interrupt.load(Ordering::Relaxed)) {
                outcome = Outcome::Interrupted;
                break;
            }
            let target = (self.next_output as f64 * interval).min(end);
            if let Err(blowup) = self.sim.advance_past(target, end) {
                return Err(self.fail(blowup, started));
            }
            // A step that passed several output times is recorded once, at
            // the time it reached.
            if self.sim.time() > self.recorded {
                self.record()?;
            }
            self.next_output += 1;
            progress.update(self.next_output - 1, &self.sim, self.sim.steps() - self.steps_before, started.elapsed());
            let wall_due = settings.checkpoint_wall.is_some_and(|w| last_checkpoint.elapsed() >= w);
            if self.sim.time() >= next_checkpoint * (1.0 - 1e-12) || wall_due {
                self.checkpoint(started)?;
                last_checkpoint = Instant::now();
                next_checkpoint = next_multiple(self.sim.time(), checkpoint_interval);
            }
        }
        // The checkpoint holds the state with its half kick still owed, as
        // the loop carries it, so a run resumed from it (extended, say)
        // continues the same sequence of operations.
        self.checkpoint(started)?;
        self.sim.synchronise();
        progress.finish();
        let layer = self.close(started, &outcome)?;
        let resumed_at = self.history.resumes.last().map(|r| r.0);
        if outcome == Outcome::Interrupted {
            return Err(RunError::Interrupted(self.sim.time()));
        }
        let (steps, wall, particles) = (self.sim.steps(), self.wall(started), self.sim.particles().len());
        Ok(RunReport { last: self.last, steps, particles, wall, layer, resumed_at })
    }

    fn wall(&self, started: Instant) -> Duration {
        Duration::from_secs_f64(self.wall_before) + started.elapsed()
    }

    /// Writes the outputs of the state now, its velocities given the kick
    /// they are owed (and taken back after).
    fn record(&mut self) -> Result<(), OutputError> {
        let t0 = Instant::now();
        let outputs = &mut self.outputs;
        let seen = self.sim.observe(diagnostics::measure_whole, |sim, measured| -> Result<_, OutputError> {
            if let Some(outputs) = outputs {
                outputs.record(sim, measured)?;
            }
            Ok(measured.clone())
        });
        if let Some(measured) = agree_recorded(&self.sim, seen, &self.dir)? {
            self.last = measured;
        }
        self.recorded = self.sim.time();
        self.sim.book_output_time(t0.elapsed());
        Ok(())
    }

    /// Where the loop and the files stand now (at the end of an output
    /// iteration, with the files synced to disk).
    fn position(&mut self, started: Instant) -> Result<RunPosition, OutputError> {
        let (files, field_slices, vtk_frames) = match &mut self.outputs {
            Some(outputs) => outputs.sync()?,
            None => (Vec::new(), None, None),
        };
        Ok(RunPosition {
            next_output: self.next_output,
            recorded: self.recorded,
            initial_energy: self.initial_energy,
            wall: self.wall(started).as_secs_f64(),
            files,
            field_slices,
            vtk_frames,
            resumes: self.history.resumes.clone(),
            checkpoints_written: self.history.checkpoints_written,
        })
    }

    /// Checkpoints the state now. A checkpoint that cannot be written
    /// (a full disk, say) is reported and the run goes on: the outputs are
    /// worth more than the checkpoint, and a resume takes the one before.
    fn checkpoint(&mut self, started: Instant) -> Result<(), OutputError> {
        let clock = Instant::now();
        let position = self.position(started)?;
        // On several ranks rank 0 writes every rank's state into one file.
        let state = checkpoint::encode_state(&self.sim);
        let states = match self.sim.ranks() {
            Some(ranks) => ranks.comm.gather(&state),
            None => Some(vec![state]),
        };
        let Some(states) = states else { return Ok(()) };
        let at = (self.sim.time(), self.sim.steps());
        match checkpoint::write_states(&self.dir, self.case, self.options, self.end, at, &position, &states) {
            Ok((path, bytes)) => {
                self.history.checkpoints_written += 1;
                let write_seconds = clock.elapsed().as_secs_f64();
                self.history.last_checkpoint =
                    Some(CheckpointRecord { path, time: self.sim.time(), bytes, write_seconds });
            }
            Err(e) => {
                self.history.checkpoints_failed += 1;
                eprintln!("warning: {e}; the run goes on without it");
            }
        }
        self.sim.book_output_time(clock.elapsed());
        Ok(())
    }

    /// Closes the files and writes the final state and the summary.
    fn close(&mut self, started: Instant, outcome: &Outcome) -> Result<Option<LayerDiagnostics>, OutputError> {
        let layer = match &mut self.outputs {
            Some(outputs) => outputs.layer.take().map(LayerOutput::close).transpose()?.flatten(),
            None => None,
        };
        let wall = self.wall(started);
        let steps = self.sim.steps();
        if let Some(ranks) = self.sim.ranks_mut() {
            ranks.agree_on_traffic(steps);
        }
        let (dir, last, history, initial_energy) = (&self.dir, &self.last, &self.history, self.initial_energy);
        let written = self.sim.as_gathered(|sim| -> Result<(), OutputError> {
            output::write_final_state(dir, sim)?;
            output::write_summary(dir, sim, last, initial_energy, wall, outcome, layer.as_ref(), history)?;
            warn_of_clamps(sim);
            Ok(())
        });
        written.transpose()?;
        Ok(layer)
    }

    /// A blow-up in the output iteration `next_output`: the last good state
    /// (at the output before) is checkpointed, then the failed state is
    /// written as the final state and the summary says why.
    fn fail(mut self, blowup: Blowup, started: Instant) -> RunError {
        let good = if self.sim.ranks().is_some() {
            None
        } else {
            match self.checkpoint_last_good_state(started) {
                Ok(time) => time,
                Err(e) => {
                    eprintln!("warning: no checkpoint of the last good state: {e}");
                    None
                }
            }
        };
        self.sim.synchronise();
        if let Some(measured) = self.sim.observe(diagnostics::measure_whole, |_, measured| measured.clone()) {
            self.last = measured;
        }
        match self.close(started, &Outcome::Failed(blowup.to_string())) {
            Err(e) => RunError::Output(e),
            Ok(_) => RunError::Blowup(blowup, good),
        }
    }

    /// Rebuilds the state at the end of the last output iteration that
    /// completed, by stepping the newest checkpoint (or the start) forward
    /// again, which gives the same state to the bit, and checkpoints it.
    /// Returns the time of the checkpoint of that state (None: there is
    /// none, the newest checkpoint being of another case).
    fn checkpoint_last_good_state(&mut self, started: Instant) -> Result<Option<f64>, RunError> {
        let failed = self.next_output;
        let mut good = Simulation::new(self.case, self.options.run_options())?;
        let mut from = 1;
        if let Ok(newest) = Checkpoint::newest(&self.dir) {
            if newest.case_text != self.case.source {
                // A forced resume's state, which only a later checkpoint
                // of this case would give.
                return Ok(None);
            }
            if newest.position.next_output >= failed {
                return Ok(Some(newest.time));
            }
            newest.restore(&mut good, None)?;
            from = newest.position.next_output;
        }
        let (interval, end) = (self.case.file.run.output_interval, self.end);
        for k in from..failed {
            let target = (k as f64 * interval).min(end);
            if good.advance_past(target, end).is_err() {
                return Ok(None);
            }
        }
        let clock = Instant::now();
        let position = RunPosition { next_output: failed, ..self.position(started)? };
        let (path, bytes) = checkpoint::write(&self.dir, self.case, self.options, self.end, &good, &position)?;
        self.history.checkpoints_written += 1;
        self.history.last_checkpoint =
            Some(CheckpointRecord { path, time: good.time(), bytes, write_seconds: clock.elapsed().as_secs_f64() });
        Ok(Some(good.time()))
    }
}

/// The lock on a run folder (`.sedem.lock`), held while a run or a resume
/// writes into it.
struct RunLock {
    _held: std::fs::File,
}

impl RunLock {
    fn take(dir: &Path) -> Result<RunLock, OutputError> {
        std::fs::create_dir_all(dir).map_err(|e| OutputError {
            path: dir.to_path_buf(),
            message: format!("cannot create the output folder: {e}"),
        })?;
        let path = dir.join(".sedem.lock");
        let file = std::fs::File::create(&path).map_err(|e| output::io_error(&path, e))?;
        file.try_lock().map_err(|_| OutputError {
            path: dir.to_path_buf(),
            message: "another sedem is running in this folder; wait for it to stop, or use another --out".into(),
        })?;
        Ok(RunLock { _held: file })
    }
}

/// What rank 0 opened (None on the other ranks), once every rank knows
/// that it could: a rank 0 that could not stops them all.
fn agree_opened<T>(sim: &Simulation, opened: Option<Result<T, RunError>>, dir: &Path) -> Result<Option<T>, RunError> {
    let failed = sim.any_rank(matches!(opened, Some(Err(_))));
    match opened {
        Some(Err(e)) => Err(e),
        _ if failed => Err(RunError::Output(stopped_by_rank_0(dir))),
        Some(Ok(opened)) => Ok(Some(opened)),
        None => Ok(None),
    }
}

/// What rank 0 recorded (None on the other ranks), once every rank knows
/// that it could.
fn agree_recorded(
    sim: &Simulation,
    recorded: Option<Result<Snapshot, OutputError>>,
    dir: &Path,
) -> Result<Option<Snapshot>, OutputError> {
    let failed = sim.any_rank(matches!(recorded, Some(Err(_))));
    match recorded {
        Some(Err(e)) => Err(e),
        _ if failed => Err(stopped_by_rank_0(dir)),
        Some(Ok(snapshot)) => Ok(Some(snapshot)),
        None => Ok(None),
    }
}

/// The error of the ranks other than 0 when rank 0 cannot write the files.
fn stopped_by_rank_0(dir: &Path) -> OutputError {
    OutputError { path: dir.to_path_buf(), message: "rank 0 could not write the outputs (it says why)".into() }
}

/// The first multiple of `interval` (s) after `time` (s).
fn next_multiple(time: f64, interval: f64) -> f64 {
    ((time / interval) * (1.0 + 1e-12)).floor().max(0.0) * interval + interval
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

    /// Reports output `k`, after `steps` steps in `wall` time.
    fn update(&self, k: u64, sim: &Simulation, steps: u64, wall: Duration) {
        let rate = steps as f64 / wall.as_secs_f64().max(1e-9);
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
