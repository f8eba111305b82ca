//! Checkpoints: a run's whole state on disk, from which it resumes exactly.
//!
//! A checkpoint holds the case text (and its CRC-32), the sedem version, the
//! command-line options that change the run, where the run loop and its
//! output files stood, and the simulation's state ([`crate::persist`]). It
//! is written to a temporary file, synced, renamed into
//! `checkpoints/checkpoint-<steps>.sedem` and the folder synced, so a crash
//! leaves either the old set or the new one; the two newest are kept. The
//! file starts with a magic, the format version, the payload's length and
//! its CRC-32, so a truncated or corrupt file is refused, not half read.

use crate::case::{Case, CaseError};
use crate::persist::{Decoder, Encoder, Persist, StateError};
use crate::simulation::{RunOptions, Simulation};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Folder of the checkpoints in a run folder.
pub const FOLDER: &str = "checkpoints";

/// Version of the file layout; a sedem that reads another refuses it.
pub const FORMAT_VERSION: u32 = 2;

/// Checkpoints kept in a run folder (the newest ones).
const KEEP: usize = 2;

const MAGIC: [u8; 8] = *b"SEDEMCKP";
const HEADER_BYTES: usize = 8 + 4 + 8 + 4;

/// A checkpoint that cannot be written or used (exit code 2).
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointError {
    /// File or folder.
    pub path: PathBuf,
    /// What is wrong and what to do.
    pub message: String,
}

impl std::fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "checkpoint error at {}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for CheckpointError {}

/// Where the run loop and its outputs stood when a checkpoint was taken.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunPosition {
    /// Index of the next output time (the k of k * output_interval).
    pub next_output: u64,
    /// Simulated time of the last output written, s.
    pub recorded: f64,
    /// Mechanical energy at the first output, J.
    pub initial_energy: f64,
    /// Wall time the run has taken so far, s.
    pub wall: f64,
    /// Each CSV output file and its length, bytes.
    pub files: Vec<(String, u64)>,
    /// Time slices in `fields.nc` (None: no fields).
    pub field_slices: Option<u64>,
    /// ParaView frames written (None: no VTK output).
    pub vtk_frames: Option<u64>,
    /// Each earlier resume: simulated time (s) and steps it resumed at.
    pub resumes: Vec<(f64, u64)>,
    /// Checkpoints written before this one (over every resume).
    pub checkpoints_written: u64,
}

/// Options of the command line that change the trajectory, kept so that a
/// resumed run uses the same.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StoredOptions {
    /// `--dt`: the fixed step over the case's, s.
    pub time_step: Option<f64>,
    /// `--no-coupling`.
    pub no_coupling: bool,
    /// Whether the steps ran on the thread pool. Its results do not depend
    /// on the number of threads, but differ in the last bits from the
    /// serial loops', so a resumed run takes the same path.
    pub parallel: bool,
}

impl StoredOptions {
    /// The options a run used.
    pub fn of(options: &RunOptions) -> StoredOptions {
        StoredOptions { time_step: options.time_step, no_coupling: options.no_coupling, parallel: options.parallel }
    }

    /// The run options to continue with.
    pub fn run_options(&self) -> RunOptions {
        RunOptions { time_step: self.time_step, no_coupling: self.no_coupling, parallel: self.parallel }
    }
}

/// A checkpoint read back from disk.
#[derive(Debug, Clone)]
pub struct Checkpoint {
    /// Its file.
    pub path: PathBuf,
    /// The sedem version that wrote it.
    pub sedem_version: String,
    /// Case name.
    pub case_name: String,
    /// The case file's text.
    pub case_text: String,
    /// Its CRC-32.
    pub case_crc: u32,
    /// The `--set` overrides it was made with (the text holds them).
    pub overrides: Vec<String>,
    /// Command-line options of the run.
    pub options: StoredOptions,
    /// End time of the run, s (the case's, or a larger one it was
    /// extended to).
    pub end_time: f64,
    /// Simulated time, s.
    pub time: f64,
    /// Steps taken.
    pub steps: u64,
    /// The run loop and its outputs.
    pub position: RunPosition,
    /// Newer checkpoint files that could not be used (see [`Self::newest`]).
    pub passed_over: Vec<PathBuf>,
    /// Each rank's state, one for a run on one rank.
    states: Vec<Vec<u8>>,
    payload_bytes: usize,
}

fn encode_position(out: &mut Encoder, position: &RunPosition) {
    out.section("run");
    out.value(position.next_output);
    out.value(position.recorded);
    out.value(position.initial_energy);
    out.value(position.wall);
    out.value(position.files.len() as u64);
    for (name, length) in &position.files {
        out.str(name);
        out.value(*length);
    }
    out.option(position.field_slices);
    out.option(position.vtk_frames);
    let (times, steps): (Vec<f64>, Vec<u64>) = position.resumes.iter().copied().unzip();
    out.values(&times);
    out.values(&steps);
    out.value(position.checkpoints_written);
}

fn decode_position(input: &mut Decoder) -> Result<RunPosition, StateError> {
    input.section("run")?;
    let next_output = input.value()?;
    let recorded = input.value()?;
    let initial_energy = input.value()?;
    let wall = input.value()?;
    let count = input.value::<u64>()?;
    let mut files = Vec::new();
    for _ in 0..count {
        files.push((input.str()?, input.value()?));
    }
    let field_slices = input.option()?;
    let vtk_frames = input.option()?;
    let times: Vec<f64> = input.values()?;
    let steps: Vec<u64> = input.values()?;
    let checkpoints_written = input.value()?;
    Ok(RunPosition {
        next_output,
        recorded,
        initial_energy,
        wall,
        files,
        field_slices,
        vtk_frames,
        resumes: times.into_iter().zip(steps).collect(),
        checkpoints_written,
    })
}

/// Writes a checkpoint of `sim` into `dir/checkpoints`, atomically, and
/// removes all but the newest two. Returns its path and size (bytes).
pub fn write(
    dir: &Path,
    case: &Case,
    options: StoredOptions,
    end_time: f64,
    sim: &Simulation,
    position: &RunPosition,
) -> Result<(PathBuf, u64), CheckpointError> {
    let state = encode_state(sim);
    write_states(dir, case, options, end_time, (sim.time(), sim.steps()), position, &[state])
}

/// The state of `sim` (one rank's, on several) as a checkpoint stores it.
pub fn encode_state(sim: &Simulation) -> Vec<u8> {
    let mut out = Encoder::new();
    sim.save(&mut out);
    out.into_bytes()
}

/// [`write`] of a run on `states.len()` ranks, rank k's state
/// ([`encode_state`]) in `states[k]`, at `(time, steps)` (s, steps).
pub fn write_states(
    dir: &Path,
    case: &Case,
    options: StoredOptions,
    end_time: f64,
    (time, steps): (f64, u64),
    position: &RunPosition,
    states: &[Vec<u8>],
) -> Result<(PathBuf, u64), CheckpointError> {
    let folder = dir.join(FOLDER);
    let fail = |path: &Path, e: std::io::Error| CheckpointError {
        path: path.to_path_buf(),
        message: format!("cannot write the checkpoint: {e} (check the disk space and permissions)"),
    };
    std::fs::create_dir_all(&folder).map_err(|e| fail(&folder, e))?;
    let mut out = Encoder::new();
    out.section("checkpoint");
    out.str(env!("CARGO_PKG_VERSION"));
    out.str(&case.name);
    out.str(&case.source);
    out.value(crc32fast::hash(case.source.as_bytes()));
    out.str(&case.overrides.join("\n"));
    out.option(options.time_step);
    out.value(options.no_coupling);
    out.value(options.parallel);
    out.value(end_time);
    out.value(time);
    out.value(steps);
    encode_position(&mut out, position);
    out.value(states.len() as u64);
    for state in states {
        out.values(state);
    }
    let payload = out.into_bytes();

    let temporary = folder.join(".checkpoint.partial");
    // Twenty digits hold any step count, so the names sort as the steps.
    let path = folder.join(format!("checkpoint-{steps:020}.sedem"));
    let mut file = File::create(&temporary).map_err(|e| fail(&temporary, e))?;
    let mut header = Vec::with_capacity(HEADER_BYTES);
    header.extend_from_slice(&MAGIC);
    header.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    header.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    header.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    let written = file.write_all(&header).and_then(|()| file.write_all(&payload)).and_then(|()| file.sync_all());
    drop(file);
    if let Err(e) = written {
        let _ = std::fs::remove_file(&temporary);
        return Err(fail(&temporary, e));
    }
    std::fs::rename(&temporary, &path).map_err(|e| fail(&path, e))?;
    File::open(&folder).and_then(|f| f.sync_all()).map_err(|e| fail(&folder, e))?;
    for old in listed(&folder).into_iter().skip(KEEP) {
        std::fs::remove_file(&old).map_err(|e| fail(&old, e))?;
    }
    Ok((path, (HEADER_BYTES + payload.len()) as u64))
}

/// The checkpoint files in `folder`, newest (most steps) first.
fn listed(folder: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(folder) else { return Vec::new() };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("checkpoint-") && n.ends_with(".sedem"))
        })
        .collect();
    files.sort();
    files.reverse();
    files
}

impl Checkpoint {
    /// Reads and checks one checkpoint file.
    pub fn read(path: &Path) -> Result<Checkpoint, CheckpointError> {
        let fail = |message: String| CheckpointError { path: path.to_path_buf(), message };
        let mut bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read it: {e}")))?;
        if bytes.len() < HEADER_BYTES || bytes[..8] != MAGIC {
            return Err(fail("not a sedem checkpoint (no header)".into()));
        }
        let word = |range: std::ops::Range<usize>| bytes[range].iter().rev().fold(0u64, |v, &b| (v << 8) | b as u64);
        let version = word(8..12) as u32;
        if version != FORMAT_VERSION {
            return Err(fail(format!(
                "written in checkpoint format {version}; this sedem {} reads format {FORMAT_VERSION}: resume \
                 with the sedem version that wrote it",
                env!("CARGO_PKG_VERSION")
            )));
        }
        let length = word(12..20);
        let crc = word(20..24) as u32;
        bytes.drain(..HEADER_BYTES);
        let payload = bytes;
        if payload.len() as u64 != length {
            return Err(fail(format!(
                "truncated: {} of its {length} bytes are there; resume from an older checkpoint, or run again",
                payload.len()
            )));
        }
        if crc32fast::hash(&payload) != crc {
            return Err(fail("corrupt: its checksum does not match; resume from an older checkpoint".into()));
        }
        let mut input = Decoder::new(&payload);
        let decoded = (|| -> Result<_, StateError> {
            input.section("checkpoint")?;
            let sedem_version = input.str()?;
            let case_name = input.str()?;
            let case_text = input.str()?;
            let case_crc = input.value()?;
            let overrides = input.str()?;
            let options =
                StoredOptions { time_step: input.option()?, no_coupling: input.value()?, parallel: input.value()? };
            let times = [input.value()?, input.value()?];
            let steps = input.value()?;
            let position = decode_position(&mut input)?;
            let ranks = input.value::<u64>()?;
            let states = (0..ranks).map(|_| input.values::<u8>()).collect::<Result<Vec<_>, _>>()?;
            Ok(((sedem_version, case_name, case_text, case_crc, overrides), options, times, steps, position, states))
        })();
        let (
            (sedem_version, case_name, case_text, case_crc, overrides),
            options,
            [end_time, time],
            steps,
            position,
            states,
        ) = decoded.map_err(|e| fail(format!("unreadable: {e}")))?;
        if !input.finished() {
            return Err(fail("unreadable: bytes are left over after the states".into()));
        }
        if crc32fast::hash(case_text.as_bytes()) != case_crc {
            return Err(fail("corrupt: the stored case does not match its checksum".into()));
        }
        if sedem_version != env!("CARGO_PKG_VERSION") {
            return Err(fail(format!(
                "written by sedem {sedem_version}; this is sedem {}: resume with sedem {sedem_version}",
                env!("CARGO_PKG_VERSION")
            )));
        }
        Ok(Checkpoint {
            path: path.to_path_buf(),
            sedem_version,
            case_name,
            case_text,
            case_crc,
            overrides: overrides.lines().map(str::to_string).collect(),
            options,
            end_time,
            time,
            steps,
            position,
            passed_over: Vec::new(),
            states,
            payload_bytes: payload.len(),
        })
    }

    /// The newest valid checkpoint of the run in `dir`. A newer file that
    /// cannot be used is reported on stderr and passed over.
    pub fn newest(dir: &Path) -> Result<Checkpoint, CheckpointError> {
        if !dir.is_dir() {
            return Err(CheckpointError {
                path: dir.to_path_buf(),
                message: "no such run folder: give the folder a run wrote (its --out), or start the run anew".into(),
            });
        }
        let folder = dir.join(FOLDER);
        let files = listed(&folder);
        if files.is_empty() {
            return Err(CheckpointError {
                path: folder,
                message: "the run folder holds no checkpoint: the run stopped before its first one; start it \
                          anew (`sedem run CASE --force`, without --resume)"
                    .into(),
            });
        }
        let mut problems = Vec::new();
        for file in &files {
            match Checkpoint::read(file) {
                Ok(mut checkpoint) => {
                    for problem in &problems {
                        eprintln!("warning: passed over a newer {problem}");
                    }
                    checkpoint.passed_over = files.iter().take_while(|f| *f != file).cloned().collect();
                    return Ok(checkpoint);
                }
                Err(e) => problems.push(e.to_string()),
            }
        }
        Err(CheckpointError { path: folder, message: format!("no usable checkpoint:\n  {}", problems.join("\n  ")) })
    }

    /// The case it was written for.
    pub fn case(&self) -> Result<Case, CheckpointError> {
        let case = Case::parse(&self.case_text, &self.case_name).map_err(|e| CheckpointError {
            path: self.path.clone(),
            message: format!("its stored case no longer validates ({e}); resume with the sedem that wrote it"),
        })?;
        Ok(Case { overrides: self.overrides.clone(), ..case })
    }

    /// Restores the stored state into `sim`, built from the same case, or
    /// with `changed` from that case changed (a forced resume: see
    /// [`Simulation::restore_under`]).
    pub fn restore(&self, sim: &mut Simulation, changed: Option<&Case>) -> Result<(), CheckpointError> {
        let (rank, ranks) = sim.ranks().map_or((0, 1), |r| (r.rank(), r.comm.size()));
        if self.states.len() != ranks {
            return Err(CheckpointError {
                path: self.path.clone(),
                message: format!(
                    "it holds a run on {} rank(s) and this run has {ranks}: resume it with {}",
                    self.states.len(),
                    if self.states.len() == 1 {
                        "one rank (without mpirun)".to_string()
                    } else {
                        format!("mpirun -n {}", self.states.len())
                    }
                ),
            });
        }
        let mut input = Decoder::new(&self.states[rank]);
        let restored = match changed {
            Some(case) => sim.restore_under(case, &mut input),
            None => sim.restore(&mut input),
        };
        let restored = restored.and_then(|()| {
            if input.finished() { Ok(()) } else { Err(StateError("bytes are left over after the state".into())) }
        });
        restored.map_err(|e| CheckpointError {
            path: self.path.clone(),
            message: format!("its state does not fit this case: {e}"),
        })
    }

    /// Size of the file, bytes.
    pub fn size(&self) -> usize {
        HEADER_BYTES + self.payload_bytes
    }

    /// Ranks of the run it holds.
    pub fn ranks(&self) -> usize {
        self.states.len()
    }

    /// Renames the newer files that could not be used to `*.corrupt`, out
    /// of the checkpoints a later resume or the pruning counts, and kept
    /// for inspection.
    pub fn set_aside_passed_over(&self) -> Result<(), CheckpointError> {
        for file in &self.passed_over {
            let aside = file.with_extension("sedem.corrupt");
            std::fs::rename(file, &aside).map_err(|e| CheckpointError {
                path: file.clone(),
                message: format!("cannot set the unusable checkpoint aside: {e}"),
            })?;
        }
        Ok(())
    }
}

/// What a resumed run is built from.
#[derive(Debug, Clone)]
pub struct Resumed {
    /// The case: the stored one, or under `--force` the changed one.
    pub case: Case,
    /// The end time it runs to, s.
    pub end: f64,
    /// Whether the case differs from the stored one (a forced resume).
    pub changed: bool,
}

/// What a resumed run is built from: the stored case, to the end time of
/// `given` (the case file named on the command line) or else the stored
/// run's. Any other difference from `given` is refused, naming the keys,
/// unless `force`, which takes the given case as it is. The stored case
/// keeps its own end time for the build: the automatic steps follow it.
pub fn case_to_resume(checkpoint: &Checkpoint, given: Option<&Case>, force: bool) -> Result<Resumed, CaseError> {
    let stored = checkpoint.case().map_err(|e| CaseError::new("case", e.message, "start the run anew"))?;
    let Some(given) = given else { return Ok(Resumed { case: stored, end: checkpoint.end_time, changed: false }) };
    let end = given.file.run.end_time;
    // A fixed step may pass the end time it stops at.
    if end < checkpoint.time && end < checkpoint.end_time {
        return Err(CaseError::new(
            "run.end_time",
            format!("{end} s is before the checkpoint at {:.9e} s", checkpoint.time),
            "give an end time at or after the checkpoint's to resume, or start the run anew with --force",
        ));
    }
    let changed = changed_keys(&stored.source, &given.source);
    if changed.is_empty() {
        return Ok(Resumed { case: stored, end, changed: false });
    }
    let files: Vec<&String> = changed.iter().filter(|k| FILE_KEYS.contains(&k.as_str())).collect();
    if !files.is_empty() {
        return Err(CaseError::new(
            files.iter().map(|k| k.as_str()).collect::<Vec<_>>().join(", "),
            "these keys choose the run's output files, which a resume continues as they are",
            "restore them (also with --force), or start the run anew with --force and without --resume",
        ));
    }
    if force {
        return Ok(Resumed { case: given.clone(), end, changed: true });
    }
    Err(CaseError::new(
        changed.join(", "),
        "the case differs from the one the checkpoint was written for (only run.end_time and \
         output.checkpoint_interval may change)",
        "restore those keys, or pass --force to resume with the changed case (the run is then no longer one \
         run of one case)",
    ))
}

/// The keys that choose which output files a run writes: a resume, even a
/// forced one, keeps them.
const FILE_KEYS: [&str; 4] = ["output.positions", "output.contacts", "output.fields", "output.vtk"];

/// The keys a resume may change without `--force`: neither the trajectory
/// nor the set of output files depends on them.
const FREE_KEYS: [&str; 2] = ["run.end_time", "output.checkpoint_interval"];

/// The dotted keys whose values differ between two case texts (both
/// valid TOML), the [`FREE_KEYS`] left out.
pub fn changed_keys(stored: &str, given: &str) -> Vec<String> {
    let flat = |text: &str| {
        let mut keys = BTreeMap::new();
        if let Ok(table) = text.parse::<toml::Table>() {
            flatten("", &toml::Value::Table(table), &mut keys);
        }
        keys
    };
    let (a, b) = (flat(stored), flat(given));
    let mut changed: Vec<String> = a
        .keys()
        .chain(b.keys())
        .filter(|k| a.get(*k) != b.get(*k) && !FREE_KEYS.contains(&k.as_str()))
        .cloned()
        .collect();
    changed.sort();
    changed.dedup();
    changed
}

fn flatten(prefix: &str, value: &toml::Value, keys: &mut BTreeMap<String, toml::Value>) {
    match value {
        toml::Value::Table(table) => {
            for (key, value) in table {
                let name = if prefix.is_empty() { key.clone() } else { format!("{prefix}.{key}") };
                flatten(&name, value, keys);
            }
        }
        toml::Value::Array(items) if items.iter().all(|v| v.is_table()) && !items.is_empty() => {
            for (i, item) in items.iter().enumerate() {
                flatten(&format!("{prefix}[{i}]"), item, keys);
            }
        }
        other => {
            keys.insert(prefix.to_string(), other.clone());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changed_keys_name_what_differs_and_leave_out_the_end_time() {
        let a = "[run]\nend_time = 1.0\noutput_interval = 0.1\n[[material]]\nname = \"a\"\ndensity = 2500.0\n";
        let b = "[run]\nend_time = 2.0\noutput_interval = 1e-1\n[[material]]\nname = \"a\"\ndensity = 2600.0\n\
                 [fluid]\nviscosity = 1e-3\n";
        assert_eq!(changed_keys(a, b), vec!["fluid.viscosity".to_string(), "material[0].density".to_string()]);
        assert!(changed_keys(a, a).is_empty());
    }
}
