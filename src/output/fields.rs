//! `fields.nc`: the layer's porosity (and, coupled, the fluid) in NetCDF-4
//! under the CF-1.8 conventions (the IOOS compliance checker finds no
//! error), so that `xarray.open_dataset` reads it as is: dims `time`
//! (unlimited; CF time, seconds since a nominal origin, with the auxiliary
//! coordinate `elapsed` in plain seconds), `z`, `y`, `x` and `z_profile`,
//! each with its coordinate variable; `porosity(time, z, y, x)` on the grid,
//! `porosity_profile(time, z_profile)` in fine slabs, in coupled runs
//! `u_x`, `u_y`, `u_z` and `pressure` at cell centres, and the layer
//! diagnostics over `time`. Fields are deflated and chunked one time slice
//! per chunk; each slice is synced to disk as it is written, so the file is
//! readable during the run and holds every full slice after a failure.

use super::OutputError;
use crate::case::Case;
use crate::fluid::grid::Grid;
use crate::layer::{LayerDiagnostics, LayerState};
use crate::simulation::Simulation;
use std::path::{Path, PathBuf};

/// File name of the fields in the output folder.
pub const FIELDS_FILE: &str = "fields.nc";

/// Deflate level of the fields (1-9): 4 is near the best ratio at a
/// fraction of level 9's time.
const DEFLATE: i32 = 4;

/// CF units of `time`: CF asks for an origin, and simulated time has none,
/// so a nominal one; `elapsed` holds the same values in plain seconds.
pub const TIME_UNITS: &str = "seconds since 2000-01-01 00:00:00";

/// Appends one time slice per output time to `fields.nc`.
pub struct FieldsWriter {
    file: netcdf::FileMut,
    path: PathBuf,
    /// A reopened file not yet in place: it is written under this name
    /// until [`FieldsWriter::replace_old`].
    pending: Option<PathBuf>,
    slices: usize,
    coupled: bool,
}

/// The names of the cell-centred fluid fields, with units and meaning.
const FLUID_FIELDS: [(&str, &str, &str); 4] = [
    ("u_x", "m s-1", "interstitial fluid velocity along x"),
    ("u_y", "m s-1", "interstitial fluid velocity along y"),
    ("u_z", "m s-1", "interstitial fluid velocity along z"),
    ("pressure", "Pa", "dynamic pressure (hydrostatic part removed), zero at the outlet"),
];

impl FieldsWriter {
    /// Creates `fields.nc` in `dir` for `sim` (whose case has a layer),
    /// with its coordinates and attributes. An existing file is an error
    /// unless `force`.
    pub fn create(dir: &Path, case: &Case, sim: &Simulation, force: bool) -> Result<FieldsWriter, OutputError> {
        let path = dir.join(FIELDS_FILE);
        let fail = |e: netcdf::Error| OutputError { path: path.clone(), message: format!("cannot write NetCDF: {e}") };
        let Some(spec) = sim.layer() else {
            return Err(OutputError { path, message: "the case measures no layer (no grid)".into() });
        };
        if force && path.exists() {
            std::fs::remove_file(&path).map_err(|e| super::io_error(&path, e))?;
        }
        let mut options = netcdf::Options::NETCDF4;
        if !force {
            options |= netcdf::Options::NOCLOBBER;
        }
        let mut file = netcdf::create_with(&path, options).map_err(|e| OutputError {
            path: path.clone(),
            message: if path.exists() {
                "a previous run's fields.nc is there; pass --out with another folder, or --force to replace it".into()
            } else {
                format!("cannot create the NetCDF file: {e}")
            },
        })?;
        let coupled = sim.fluid().is_some();
        let particles = sim.particles().len() as u64;
        let history = format!("{}: sedem {} run of case `{}`", utc_now(), env!("CARGO_PKG_VERSION"), case.name);
        define(&mut file, case, sim, &spec.grid, coupled, spec.settings.resolution, particles, &history)
            .map_err(fail)?;
        file.sync().map_err(fail)?;
        Ok(FieldsWriter { file, path, pending: None, slices: 0, coupled })
    }

    /// Checks that the `fields.nc` of a run in `dir` holds at least
    /// `slices` time slices (before anything is cut back).
    pub fn check_slices(dir: &Path, slices: usize) -> Result<(), OutputError> {
        let path = dir.join(FIELDS_FILE);
        let fail = |message: String| OutputError { path: path.clone(), message };
        let old = netcdf::open(&path).map_err(|e| fail(format!("cannot open the run's NetCDF file: {e}")))?;
        let found = old.dimension("time").map_or(0, |d| d.len());
        if found < slices {
            return Err(fail(format!(
                "it holds {found} time slices, fewer than the {slices} it held at the checkpoint: the run folder \
                 was changed; start the run anew with --force"
            )));
        }
        Ok(())
    }

    /// Reopens the `fields.nc` of a run in `dir`, cut back to its first
    /// `slices` time slices, to append to. NetCDF cannot shorten a
    /// dimension, so the slices are copied into a new file with the same
    /// layout and attributes, which replaces the old one at
    /// [`FieldsWriter::replace_old`] (the old one stays whole until then,
    /// and a failed copy leaves nothing behind).
    pub fn reopen(dir: &Path, case: &Case, sim: &Simulation, slices: usize) -> Result<FieldsWriter, OutputError> {
        let partial = dir.join(format!("{FIELDS_FILE}.partial"));
        let reopened = Self::copy_slices(dir, &partial, case, sim, slices);
        if reopened.is_err() {
            let _ = std::fs::remove_file(&partial);
        }
        reopened
    }

    /// Puts a reopened file in place of the old one.
    pub fn replace_old(&mut self) -> Result<(), OutputError> {
        if let Some(partial) = self.pending.take() {
            std::fs::rename(&partial, &self.path).map_err(|e| super::io_error(&self.path, e))?;
        }
        Ok(())
    }

    /// Drops a reopened file that is not yet in place, leaving the old one.
    pub fn abandon(self) {
        if let Some(partial) = &self.pending {
            let _ = std::fs::remove_file(partial);
        }
    }

    /// Syncs the file's data to disk (the library's sync only hands it to
    /// the system).
    pub fn sync_to_disk(&mut self) -> Result<(), OutputError> {
        let fail = |e: std::io::Error| super::io_error(&self.path, e);
        let path = self.pending.as_ref().unwrap_or(&self.path);
        self.file.sync().map_err(|e| OutputError { path: path.clone(), message: format!("cannot sync: {e}") })?;
        std::fs::File::open(path).and_then(|f| f.sync_all()).map_err(fail)
    }

    fn copy_slices(
        dir: &Path,
        partial: &Path,
        case: &Case,
        sim: &Simulation,
        slices: usize,
    ) -> Result<FieldsWriter, OutputError> {
        let path = dir.join(FIELDS_FILE);
        let fail = |e: netcdf::Error| OutputError { path: path.clone(), message: format!("cannot cut back: {e}") };
        let Some(spec) = sim.layer() else {
            return Err(OutputError { path, message: "the case measures no layer (no grid)".into() });
        };
        FieldsWriter::check_slices(dir, slices)?;
        let old = netcdf::open(&path).map_err(fail)?;
        let particles = match old.attribute("particles").map(|a| a.value()) {
            Some(Ok(netcdf::AttributeValue::Ulonglong(n))) => n,
            _ => sim.particles().len() as u64,
        };
        let earlier = match old.attribute("history").map(|a| a.value()) {
            Some(Ok(netcdf::AttributeValue::Str(text))) => format!("{text}\n"),
            _ => String::new(),
        };
        let history = format!(
            "{earlier}{}: sedem {} resumed the run at slice {slices} from its checkpoint",
            utc_now(),
            env!("CARGO_PKG_VERSION")
        );
        if partial.exists() {
            std::fs::remove_file(partial).map_err(|e| super::io_error(partial, e))?;
        }
        let coupled = sim.fluid().is_some();
        let mut file = netcdf::create_with(partial, netcdf::Options::NETCDF4).map_err(fail)?;
        define(&mut file, case, sim, &spec.grid, coupled, spec.settings.resolution, particles, &history)
            .map_err(fail)?;
        for var in old.variables() {
            let dims: Vec<usize> = var.dimensions().iter().map(|d| d.len()).collect();
            if slices == 0 || var.dimensions().first().is_none_or(|d| d.name() != "time") {
                continue;
            }
            let start = vec![0; dims.len()];
            let mut count = dims.clone();
            count[0] = slices;
            let values: Vec<f64> = var.get_values((start.as_slice(), count.as_slice())).map_err(fail)?;
            let name = var.name();
            let mut target =
                file.variable_mut(&name).ok_or_else(|| fail(netcdf::Error::Str(format!("no variable `{name}`"))))?;
            target.put_values(&values, (start.as_slice(), count.as_slice())).map_err(fail)?;
        }
        file.sync().map_err(fail)?;
        // The open file is renamed later, not reopened: it stays the same
        // file, and netcdf-c's append mode probes attributes with HDF5
        // messages.
        Ok(FieldsWriter { file, path, pending: Some(partial.to_path_buf()), slices, coupled })
    }

    /// Path of the file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Time slices written.
    pub fn slices(&self) -> usize {
        self.slices
    }

    /// Appends the slice of `layer` (and the fluid of `sim` when coupled),
    /// then syncs the file.
    pub fn record(&mut self, sim: &Simulation, layer: &LayerState) -> Result<(), OutputError> {
        let t = self.slices;
        let write = |file: &mut netcdf::FileMut| -> Result<(), netcdf::Error> {
            put(file, "porosity", &layer.porosity, (t, .., .., ..))?;
            put(file, "porosity_profile", &layer.profile.porosity, (t, ..))?;
            if let (true, Some(fluid)) = (self.coupled, sim.fluid()) {
                for (a, (name, _, _)) in FLUID_FIELDS[..3].iter().enumerate() {
                    put(file, name, &fluid.cell_velocity(a), (t, .., .., ..))?;
                }
                put(file, "pressure", &fluid.pressure, (t, .., .., ..))?;
            }
            for ((name, _, _), value) in LayerDiagnostics::FIELDS.iter().zip(layer.diagnostics.values()) {
                put(file, name, &[value], t..t + 1)?;
            }
            put(file, "elapsed", &[layer.diagnostics.time], t..t + 1)?;
            file.sync()
        };
        write(&mut self.file)
            .map_err(|e| OutputError { path: self.path.clone(), message: format!("cannot append slice {t}: {e}") })?;
        self.slices += 1;
        Ok(())
    }

    /// Closes the file.
    pub fn close(self) -> Result<(), OutputError> {
        let path = self.path.clone();
        self.file.close().map_err(|e| OutputError { path, message: format!("cannot close the NetCDF file: {e}") })
    }
}

fn put<E>(file: &mut netcdf::FileMut, name: &str, values: &[f64], extents: E) -> Result<(), netcdf::Error>
where
    E: TryInto<netcdf::Extents>,
    E::Error: Into<netcdf::Error>,
{
    let mut var = file.variable_mut(name).ok_or_else(|| netcdf::Error::Str(format!("no variable `{name}`")))?;
    var.put_values(values, extents)
}

/// Declares dimensions, coordinates, variables and global attributes.
#[allow(clippy::too_many_arguments)]
fn define(
    file: &mut netcdf::FileMut,
    case: &Case,
    sim: &Simulation,
    grid: &Grid,
    coupled: bool,
    resolution: f64,
    particles: u64,
    history: &str,
) -> Result<(), netcdf::Error> {
    let [nx, ny, nz] = grid.cells;
    let profile = crate::layer::Profile::measure(sim.particles(), sim.domain(), resolution);
    file.add_unlimited_dimension("time")?;
    file.add_dimension("z", nz)?;
    file.add_dimension("y", ny)?;
    file.add_dimension("x", nx)?;
    file.add_dimension("z_profile", profile.porosity.len())?;

    for (a, (name, axis)) in [("x", "X"), ("y", "Y"), ("z", "Z")].into_iter().enumerate() {
        let centres = grid.centres(a);
        let mut var = file.add_variable::<f64>(name, &[name])?;
        var.put_attribute("units", "m")?;
        var.put_attribute("axis", axis)?;
        var.put_attribute("long_name", format!("{name} of the grid cell centre"))?;
        // Cartesian lengths in a box, not latitude and longitude.
        match axis {
            "Z" => var.put_attribute("positive", "up")?,
            _ => var.put_attribute("standard_name", format!("projection_{name}_coordinate"))?,
        };
        var.put_values(&centres, ..)?;
    }
    let mut var = file.add_variable::<f64>("z_profile", &["z_profile"])?;
    var.put_attribute("units", "m")?;
    var.put_attribute("axis", "Z")?;
    var.put_attribute("positive", "up")?;
    var.put_attribute("long_name", "height of the profile slab centre")?;
    var.put_attribute("slab_thickness_m", profile.thickness)?;
    var.put_values(&profile.centres(), ..)?;

    let grid_fields = std::iter::once(("porosity", "1", "porosity (fluid volume fraction) of the grid cell"))
        .chain(FLUID_FIELDS.iter().copied().filter(|_| coupled));
    for (name, units, long_name) in grid_fields {
        let mut var = file.add_variable::<f64>(name, &["time", "z", "y", "x"])?;
        var.set_chunking(&[1, nz, ny, nx])?;
        var.set_compression(DEFLATE, true)?;
        var.put_attribute("units", units)?;
        var.put_attribute("long_name", long_name)?;
        var.put_attribute("coordinates", "elapsed")?;
    }
    let mut var = file.add_variable::<f64>("porosity_profile", &["time", "z_profile"])?;
    var.set_chunking(&[1, profile.porosity.len()])?;
    var.set_compression(DEFLATE, true)?;
    var.put_attribute("units", "1")?;
    var.put_attribute("long_name", "horizontally averaged porosity in the slab (exact sphere-slab volumes)")?;
    var.put_attribute("coordinates", "elapsed")?;

    for (name, units, long_name) in LayerDiagnostics::FIELDS {
        let mut var = file.add_variable::<f64>(name, &["time"])?;
        var.set_chunking(&[1024])?;
        if name == "time" {
            var.put_attribute("units", TIME_UNITS)?;
            var.put_attribute("calendar", "standard")?;
            var.put_attribute("axis", "T")?;
            var.put_attribute("standard_name", "time")?;
        } else {
            var.put_attribute("units", units)?;
            var.put_attribute("coordinates", "elapsed")?;
        }
        var.put_attribute("long_name", long_name)?;
    }
    let mut var = file.add_variable::<f64>("elapsed", &["time"])?;
    var.set_chunking(&[1024])?;
    var.put_attribute("units", "s")?;
    var.put_attribute("long_name", "simulated time since the start of the run (time in plain seconds)")?;

    file.add_attribute("Conventions", "CF-1.8")?;
    file.add_attribute("history", history)?;
    file.add_attribute("title", format!("sedem run of case `{}`: filtration-layer porosity", case.name))?;
    file.add_attribute("source", format!("sedem {}", env!("CARGO_PKG_VERSION")))?;
    file.add_attribute(
        "coupling",
        if coupled { "two-way (coarse fluid grid)" } else { "decoupled (fluid at rest, pure Stokes drag)" },
    )?;
    file.add_attribute("particles", particles)?;
    file.add_attribute("viscosity_Pa_s", case.file.fluid.viscosity)?;
    file.add_attribute("cell_size_m", grid.spacing.as_slice().to_vec())?;
    file.add_attribute("profile_resolution_m", profile.thickness)?;
    if let Some(filter) = &case.file.filter {
        file.add_attribute("medium_resistance_per_m", filter.resistance)?;
        file.add_attribute("cake_solid_fraction", filter.cake_solid_fraction)?;
    }
    file.add_attribute(
        "cake_criterion",
        "cake top: highest height where the profile's solid fraction, averaged over one largest diameter, \
         reaches cake_solid_fraction",
    )?;
    file.add_attribute("case", case.source.as_str())?;
    if !case.overrides.is_empty() {
        file.add_attribute("overrides", case.overrides.join(" "))?;
    }
    Ok(())
}

/// The time now in UTC, as ISO 8601 to the second (for `history`).
fn utc_now() -> String {
    let seconds = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    let (days, rest) = ((seconds / 86_400) as i64, seconds % 86_400);
    // Days since 1970-01-01 to a civil date (Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let day_of_era = z.rem_euclid(146_097);
    let year_of_era = (day_of_era - day_of_era / 1460 + day_of_era / 36_524 - day_of_era / 146_096) / 365;
    let day_of_year = day_of_era - (365 * year_of_era + year_of_era / 4 - year_of_era / 100);
    let month_index = (5 * day_of_year + 2) / 153;
    let day = day_of_year - (153 * month_index + 2) / 5 + 1;
    let month = if month_index < 10 { month_index + 3 } else { month_index - 9 };
    let year = year_of_era + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z", rest / 3600, rest % 3600 / 60, rest % 60)
}
