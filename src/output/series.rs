//! CSV time series: system figures, positions and contacts.

use super::{OutputError, io_error};
use crate::diagnostics::{self, Snapshot};
use crate::layer::LayerDiagnostics;
use crate::simulation::Simulation;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Header of `series.csv`.
pub const SERIES_HEADER: &str = "time_s,steps,dt_s,particles,contacts,kinetic_J,potential_J,elastic_J,\
drag_dissipated_J,contact_dissipated_J,energy_drift_J,max_overlap_over_d,floor_force_N,weight_N,\
momentum_x_N_s,momentum_y_N_s,momentum_z_N_s,momentum_scale_N_s";

struct Csv {
    path: PathBuf,
    out: BufWriter<File>,
}

impl Csv {
    fn create(dir: &Path, name: &str, header: &str) -> Result<Csv, OutputError> {
        let path = dir.join(name);
        let file = File::create(&path).map_err(|e| io_error(&path, e))?;
        let mut csv = Csv { path, out: BufWriter::new(file) };
        writeln!(csv.out, "{header}").map_err(|e| io_error(&csv.path, e))?;
        Ok(csv)
    }
    /// Opens a file a run wrote, cut back to its first `length` bytes, to
    /// append to.
    fn reopen(dir: &Path, name: &str, length: u64) -> Result<Csv, OutputError> {
        let path = dir.join(name);
        let file = std::fs::OpenOptions::new().write(true).open(&path).map_err(|e| io_error(&path, e))?;
        file.set_len(length).map_err(|e| io_error(&path, e))?;
        let mut out = BufWriter::new(file);
        out.seek(SeekFrom::End(0)).map_err(|e| io_error(&path, e))?;
        Ok(Csv { path, out })
    }

    fn flush(&mut self) -> Result<(), OutputError> {
        self.out.flush().map_err(|e| io_error(&self.path, e))
    }

    /// Syncs the file to disk; returns its name and length, bytes.
    fn sync(&mut self) -> Result<(String, u64), OutputError> {
        self.flush()?;
        let file = self.out.get_ref();
        file.sync_data().map_err(|e| io_error(&self.path, e))?;
        let length = file.metadata().map_err(|e| io_error(&self.path, e))?.len();
        let name = self.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        Ok((name, length))
    }
}

/// Checks that every file of `lengths` (name, bytes) in `dir` holds at
/// least that many bytes, before any is cut back.
pub fn check_lengths(dir: &Path, lengths: &[(String, u64)]) -> Result<(), OutputError> {
    for (name, length) in lengths {
        let path = dir.join(name);
        let found = std::fs::metadata(&path).map_err(|e| OutputError {
            path: path.clone(),
            message: format!(
                "cannot read it ({e}): the run folder no longer holds the files the checkpoint was written with"
            ),
        })?;
        if found.len() < *length {
            return Err(OutputError {
                path,
                message: format!(
                    "it holds {} bytes, fewer than the {length} it held at the checkpoint: the run folder was changed; \
                     start the run anew with --force",
                    found.len()
                ),
            });
        }
    }
    Ok(())
}

/// Writes the CSV files of a run, one block of rows per output time.
pub struct SeriesWriter {
    series: Csv,
    positions: Option<Csv>,
    contacts: Option<Csv>,
    initial_energy: Option<f64>,
}

impl SeriesWriter {
    /// Opens `series.csv` and, if asked, `positions.csv` and `contacts.csv` in `dir`.
    pub fn create(dir: &Path, positions: bool, contacts: bool) -> Result<SeriesWriter, OutputError> {
        Ok(SeriesWriter {
            series: Csv::create(dir, "series.csv", SERIES_HEADER)?,
            positions: positions
                .then(|| Csv::create(dir, "positions.csv", "time_s,id,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s"))
                .transpose()?,
            contacts: contacts
                .then(|| Csv::create(dir, "contacts.csv", "time_s,a,b,overlap_m,overlap_over_d,force_N"))
                .transpose()?,
            initial_energy: None,
        })
    }

    /// Reopens the CSV files of a run at the lengths (name, bytes) a
    /// checkpoint gives, whose first record had mechanical energy
    /// `initial_energy` (J).
    pub fn reopen(dir: &Path, lengths: &[(String, u64)], initial_energy: f64) -> Result<SeriesWriter, OutputError> {
        let open = |name: &str| -> Result<Option<Csv>, OutputError> {
            lengths.iter().find(|(n, _)| n == name).map(|(n, l)| Csv::reopen(dir, n, *l)).transpose()
        };
        let series = open("series.csv")?.ok_or_else(|| OutputError {
            path: dir.join("series.csv"),
            message: "the checkpoint names no series.csv".into(),
        })?;
        Ok(SeriesWriter {
            series,
            positions: open("positions.csv")?,
            contacts: open("contacts.csv")?,
            initial_energy: Some(initial_energy),
        })
    }

    /// Syncs the files to disk; returns each one's name and length, bytes.
    pub fn sync(&mut self) -> Result<Vec<(String, u64)>, OutputError> {
        let mut lengths = vec![self.series.sync()?];
        for csv in [&mut self.positions, &mut self.contacts].into_iter().flatten() {
            lengths.push(csv.sync()?);
        }
        Ok(lengths)
    }

    /// Mechanical energy at the first record, J.
    pub fn initial_energy(&self) -> Option<f64> {
        self.initial_energy
    }

    /// Appends the rows of one output time and flushes them.
    pub fn record(&mut self, sim: &Simulation, snap: &Snapshot) -> Result<(), OutputError> {
        let e0 = *self.initial_energy.get_or_insert(snap.mechanical());
        let drift = snap.mechanical() + snap.total_dissipated() - e0;
        let path = self.series.path.clone();
        let (momentum, scale) = diagnostics::momentum_balance(sim);
        writeln!(
            self.series.out,
            "{:.12e},{},{:.6e},{},{},{:.12e},{:.12e},{:.12e},{:.12e},{:.12e},{:.6e},{:.12e},{:.12e},{:.12e},\
             {:.15e},{:.15e},{:.15e},{:.6e}",
            snap.time,
            sim.steps(),
            sim.current_step(),
            sim.particles().len(),
            snap.contacts.len(),
            snap.kinetic,
            snap.potential,
            snap.elastic,
            snap.dissipated,
            snap.contact_dissipated,
            drift,
            snap.max_overlap,
            snap.wall_force("z_min"),
            snap.weight,
            momentum[0],
            momentum[1],
            momentum[2],
            scale
        )
        .map_err(|e| io_error(&path, e))?;
        self.series.flush()?;
        if let Some(csv) = &mut self.positions {
            let p = sim.particles();
            let mut order: Vec<usize> = (0..p.len()).collect();
            order.sort_by_key(|&k| p.id[k]);
            for k in order {
                let (x, v) = (p.position[k], p.velocity[k]);
                writeln!(
                    csv.out,
                    "{:.12e},{},{:.15e},{:.15e},{:.15e},{:.9e},{:.9e},{:.9e}",
                    snap.time, p.id[k], x.x, x.y, x.z, v.x, v.y, v.z
                )
                .map_err(|e| io_error(&csv.path, e))?;
            }
            csv.flush()?;
        }
        if let Some(csv) = &mut self.contacts {
            for c in &snap.contacts {
                let b = c.b.map_or(c.wall.to_string(), |b| b.to_string());
                writeln!(
                    csv.out,
                    "{:.12e},{},{},{:.12e},{:.12e},{:.12e}",
                    snap.time, c.a, b, c.overlap, c.relative_overlap, c.force
                )
                .map_err(|e| io_error(&csv.path, e))?;
            }
            csv.flush()?;
        }
        Ok(())
    }
}

/// Writes `layer.csv`: the layer diagnostics at every output time.
pub struct LayerSeries {
    csv: Csv,
}

impl LayerSeries {
    /// Opens `layer.csv` in `dir`.
    pub fn create(dir: &Path) -> Result<LayerSeries, OutputError> {
        let header: Vec<String> = LayerDiagnostics::FIELDS
            .iter()
            .map(|(name, units, _)| if *units == "1" { name.to_string() } else { format!("{name}_{units}") })
            .collect();
        Ok(LayerSeries { csv: Csv::create(dir, "layer.csv", &header.join(",").replace(' ', "_"))? })
    }

    /// Reopens `layer.csv` in `dir` at `length` bytes.
    pub fn reopen(dir: &Path, length: u64) -> Result<LayerSeries, OutputError> {
        Ok(LayerSeries { csv: Csv::reopen(dir, "layer.csv", length)? })
    }

    /// Syncs the file to disk; returns its name and length, bytes.
    pub fn sync(&mut self) -> Result<(String, u64), OutputError> {
        self.csv.sync()
    }

    /// Appends one row and flushes it.
    pub fn record(&mut self, d: &LayerDiagnostics) -> Result<(), OutputError> {
        let row: Vec<String> = d.values().iter().map(|v| format!("{v:.12e}")).collect();
        writeln!(self.csv.out, "{}", row.join(",")).map_err(|e| io_error(&self.csv.path, e))?;
        self.csv.flush()
    }
}

/// Writes `final_state.csv`: every particle, ordered by id.
pub fn write_final_state(dir: &Path, sim: &Simulation) -> Result<(), OutputError> {
    let mut csv =
        Csv::create(dir, "final_state.csv", "id,material,radius_m,x_m,y_m,z_m,vx_m_s,vy_m_s,vz_m_s,first_contact_s")?;
    let p = sim.particles();
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by_key(|&k| p.id[k]);
    for k in order {
        let (x, v) = (p.position[k], p.velocity[k]);
        writeln!(
            csv.out,
            "{},{},{:.12e},{:.15e},{:.15e},{:.15e},{:.9e},{:.9e},{:.9e},{:.12e}",
            p.id[k], p.material[k], p.radius[k], x.x, x.y, x.z, v.x, v.y, v.z, p.first_contact[k]
        )
        .map_err(|e| io_error(&csv.path, e))?;
    }
    csv.flush()
}
