//! Run outputs, written into one folder per run:
//! - `series.csv`: system figures at every output time;
//! - `positions.csv`, `contacts.csv`: per particle / per contact (opt-in);
//! - `final_state.csv`: every particle at the end;
//! - `summary.json`: wall time, steps, throughput, energies, stage timings;
//! - `layer.csv`, `fields.nc`: the filtration layer's diagnostics and its
//!   porosity fields (NetCDF), in cases that measure a layer;
//! - `particles.pvd`, `fluid.pvd`, `vtk/`: ParaView frames (opt-in);
//! - `checkpoints/`: the newest two checkpoints ([`crate::checkpoint`]).
//!
//! Rows and slices are flushed as they are written, so an interrupted run
//! keeps what it wrote.

mod fields;
mod series;
mod summary;
mod vtk;

pub use fields::{FIELDS_FILE, FieldsWriter};
pub use series::{LayerSeries, SeriesWriter, check_lengths, write_final_state};
pub use summary::{CheckpointRecord, Outcome, RunHistory, write_summary};
pub use vtk::{VTK_FOLDER, VtkWriter, write_fluid, write_particles};

use std::io;
use std::path::{Path, PathBuf};

/// Files that mark a folder as holding a previous run.
const RUN_FILES: [&str; 9] = [
    "series.csv",
    "positions.csv",
    "contacts.csv",
    "final_state.csv",
    "summary.json",
    "layer.csv",
    "fields.nc",
    "particles.pvd",
    crate::checkpoint::FOLDER,
];

/// An output folder problem, reported with exit code 2.
#[derive(Debug)]
pub struct OutputError {
    /// Folder or file.
    pub path: PathBuf,
    /// What went wrong and what to do.
    pub message: String,
}

impl std::fmt::Display for OutputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "output error at {}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for OutputError {}

/// Creates the output folder; refuses one that holds a previous run's files
/// unless `force`, so results are never overwritten by accident.
pub fn prepare_folder(dir: &Path, force: bool) -> Result<(), OutputError> {
    if !force && let Some(existing) = RUN_FILES.iter().map(|f| dir.join(f)).find(|f| f.exists()) {
        return Err(OutputError {
            path: existing,
            message: "a previous run's output is there; pass --out with another folder, or --force to replace it"
                .into(),
        });
    }
    // A replaced run's checkpoints would otherwise be resumed in place of
    // the new run's, and its frames be listed beside the new ones.
    if force {
        for folder in [crate::checkpoint::FOLDER, VTK_FOLDER] {
            let path = dir.join(folder);
            if path.is_dir() {
                std::fs::remove_dir_all(&path).map_err(|e| io_error(&path, e))?;
            }
        }
        for file in ["particles.pvd", "fluid.pvd"] {
            let path = dir.join(file);
            if path.exists() {
                std::fs::remove_file(&path).map_err(|e| io_error(&path, e))?;
            }
        }
    }
    std::fs::create_dir_all(dir).map_err(|e| OutputError {
        path: dir.to_path_buf(),
        message: format!("cannot create the output folder: {e}"),
    })?;
    Ok(())
}

/// Wraps an I/O error with its path.
pub fn io_error(path: &Path, e: io::Error) -> OutputError {
    OutputError { path: path.to_path_buf(), message: format!("cannot write: {e}") }
}
