//! ParaView output (`[output] vtk = true`): per output time
//! `vtk/particles_NNNNNN.vtu` (the particles as vertices, ordered by id,
//! with id, diameter, material, velocity, angular velocity, contact force,
//! coordination number and first-contact time) and, where the run has a
//! grid, `vtk/fluid_NNNNNN.vti` (porosity, and coupled the interstitial
//! velocity and the pressure, at cell centres); `particles.pvd` and
//! `fluid.pvd` list the frames at their simulated times. The arrays are
//! raw little-endian binary in the files' appended sections, so that a
//! frame of 10^6 particles is one sequential write.

use super::{OutputError, io_error};
use crate::diagnostics::Snapshot;
use crate::geometry::Vec3;
use crate::simulation::Simulation;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Folder of the frames in the output folder.
pub const VTK_FOLDER: &str = "vtk";

/// One array of a frame: its VTK type name, components and raw bytes.
struct Array {
    name: &'static str,
    kind: &'static str,
    components: usize,
    bytes: Vec<u8>,
}

fn floats(name: &'static str, values: impl Iterator<Item = f64>) -> Array {
    Array { name, kind: "Float64", components: 1, bytes: values.flat_map(f64::to_le_bytes).collect() }
}

fn vectors(name: &'static str, values: impl Iterator<Item = Vec3>) -> Array {
    let bytes = values.flat_map(|v| [v.x, v.y, v.z]).flat_map(f64::to_le_bytes).collect();
    Array { name, kind: "Float64", components: 3, bytes }
}

fn integers(name: &'static str, kind: &'static str, bytes: Vec<u8>) -> Array {
    Array { name, kind, components: 1, bytes }
}

/// Writes a VTK XML file: `head` (the opening elements up to the data
/// arrays' section), the arrays' declarations with their offsets in the
/// appended section, `tail`, then the appended section itself.
fn write_xml(path: &Path, head: &str, sections: &[(&str, &[Array])], tail: &str) -> Result<(), OutputError> {
    let mut xml = String::from(head);
    let mut offset = 0usize;
    for (section, arrays) in sections {
        xml.push_str(&format!("      <{section}>\n"));
        for a in arrays.iter() {
            xml.push_str(&format!(
                "        <DataArray type=\"{}\" Name=\"{}\" NumberOfComponents=\"{}\" format=\"appended\" offset=\"{offset}\"/>\n",
                a.kind, a.name, a.components
            ));
            offset += 8 + a.bytes.len();
        }
        let name = section.split_whitespace().next().unwrap_or(section);
        xml.push_str(&format!("      </{name}>\n"));
    }
    xml.push_str(tail);
    xml.push_str("  <AppendedData encoding=\"raw\">\n_");
    let file = std::fs::File::create(path).map_err(|e| io_error(path, e))?;
    let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
    let write = |out: &mut std::io::BufWriter<std::fs::File>| -> std::io::Result<()> {
        out.write_all(xml.as_bytes())?;
        for (_, arrays) in sections {
            for a in arrays.iter() {
                out.write_all(&(a.bytes.len() as u64).to_le_bytes())?;
                out.write_all(&a.bytes)?;
            }
        }
        out.write_all(b"\n  </AppendedData>\n</VTKFile>\n")?;
        out.flush()
    };
    write(&mut out).map_err(|e| io_error(path, e))
}

const HEADER: &str = "<?xml version=\"1.0\"?>\n";

/// Writes the particles of `sim` (ordered by id) to `path`, with the
/// contacts of `snap` for the coordination numbers.
pub fn write_particles(path: &Path, sim: &Simulation, snap: &Snapshot) -> Result<(), OutputError> {
    let p = sim.particles();
    let n = p.len();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by_key(|&k| p.id[k]);
    let id_count = p.id.iter().map(|&i| i as usize + 1).max().unwrap_or(0);
    let mut coordination = vec![0i32; id_count];
    for c in &snap.contacts {
        coordination[c.a as usize] += 1;
        if let Some(b) = c.b {
            coordination[b as usize] += 1;
        }
    }
    let spin = |k: usize| if p.rotates() { p.angular_velocity[k] } else { Vec3::zeros() };
    let points = vectors("Points", order.iter().map(|&k| p.position[k]));
    let data = [
        integers("id", "UInt32", order.iter().flat_map(|&k| p.id[k].to_le_bytes()).collect()),
        floats("diameter", order.iter().map(|&k| 2.0 * p.radius[k])),
        integers("material", "UInt16", order.iter().flat_map(|&k| p.material[k].to_le_bytes()).collect()),
        vectors("velocity", order.iter().map(|&k| p.velocity[k])),
        vectors("angular_velocity", order.iter().map(|&k| spin(k))),
        vectors("contact_force", order.iter().map(|&k| p.force[k])),
        integers(
            "coordination",
            "Int32",
            order.iter().flat_map(|&k| coordination[p.id[k] as usize].to_le_bytes()).collect(),
        ),
        floats("first_contact", order.iter().map(|&k| p.first_contact[k])),
    ];
    let cells = [
        integers("connectivity", "Int64", (0..n as i64).flat_map(i64::to_le_bytes).collect()),
        integers("offsets", "Int64", (1..=n as i64).flat_map(i64::to_le_bytes).collect()),
        integers("types", "UInt8", vec![1u8; n]),
    ];
    let head = format!(
        "{HEADER}<VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  \
         <UnstructuredGrid>\n    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">\n"
    );
    let tail = "    </Piece>\n  </UnstructuredGrid>\n";
    write_xml(path, &head, &[("Points", &[points]), ("Cells", &cells), ("PointData", &data)], tail)
}

/// Writes the grid fields of `sim` to `path`: the layer's `porosity` (per
/// cell) where it measures one, else the coupled fluid's.
pub fn write_fluid(path: &Path, sim: &Simulation, porosity: Option<&[f64]>) -> Result<(), OutputError> {
    let (grid, porosity) = match (sim.layer(), sim.fluid(), porosity) {
        (Some(spec), _, Some(porosity)) => (&spec.grid, porosity),
        (_, Some(fluid), _) => (&fluid.grid, fluid.porosity.as_slice()),
        _ => return Ok(()),
    };
    let [nx, ny, nz] = grid.cells;
    let mut data = vec![floats("porosity", porosity.iter().copied())];
    if let Some(fluid) = sim.fluid() {
        let [ux, uy, uz] = [0, 1, 2].map(|a| fluid.cell_velocity(a));
        data.push(vectors("velocity", (0..ux.len()).map(|c| Vec3::new(ux[c], uy[c], uz[c]))));
        data.push(floats("pressure", fluid.pressure.iter().copied()));
    }
    let (o, h) = (grid.origin, grid.spacing);
    let head = format!(
        "{HEADER}<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n  \
         <ImageData WholeExtent=\"0 {nx} 0 {ny} 0 {nz}\" Origin=\"{:e} {:e} {:e}\" Spacing=\"{:e} {:e} {:e}\">\n    \
         <Piece Extent=\"0 {nx} 0 {ny} 0 {nz}\">\n",
        o.x, o.y, o.z, h.x, h.y, h.z
    );
    let tail = "    </Piece>\n  </ImageData>\n";
    write_xml(path, &head, &[("CellData Scalars=\"porosity\"", &data)], tail)
}

/// The frames of a run and their `.pvd` collections.
pub struct VtkWriter {
    dir: PathBuf,
    /// Simulated time of each frame, s.
    times: Vec<f64>,
    fluid: bool,
}

impl VtkWriter {
    /// Starts the frames of a run in `dir` (`fluid`: whether it has a grid).
    pub fn create(dir: &Path, fluid: bool) -> Result<VtkWriter, OutputError> {
        let folder = dir.join(VTK_FOLDER);
        std::fs::create_dir_all(&folder).map_err(|e| io_error(&folder, e))?;
        Ok(VtkWriter { dir: dir.to_path_buf(), times: Vec::new(), fluid })
    }

    /// The frame times `particles.pvd` in `dir` lists, checked to be at
    /// least `frames` (before a resume cuts anything).
    pub fn listed_times(dir: &Path, frames: usize) -> Result<Vec<f64>, OutputError> {
        let pvd = dir.join("particles.pvd");
        let text = std::fs::read_to_string(&pvd).map_err(|e| OutputError {
            path: pvd.clone(),
            message: format!("cannot read it ({e}): the run folder no longer holds the frames of its checkpoint"),
        })?;
        let times: Vec<f64> =
            text.lines().filter_map(|l| l.split("timestep=\"").nth(1)?.split('"').next()?.parse().ok()).collect();
        if times.len() < frames {
            return Err(OutputError {
                path: pvd,
                message: format!("it lists {} frames, fewer than the {frames} of the checkpoint", times.len()),
            });
        }
        Ok(times)
    }

    /// Takes up the first `frames` frames of a run in `dir` (a resume);
    /// every later frame file is removed.
    pub fn reopen(dir: &Path, fluid: bool, frames: usize) -> Result<VtkWriter, OutputError> {
        let times = Self::listed_times(dir, frames)?;
        let writer = VtkWriter { dir: dir.to_path_buf(), times: times[..frames].to_vec(), fluid };
        let folder = dir.join(VTK_FOLDER);
        for entry in std::fs::read_dir(&folder).map_err(|e| io_error(&folder, e))?.filter_map(Result::ok) {
            let name = entry.file_name().to_string_lossy().into_owned();
            let index = name.split(['_', '.']).nth(1).and_then(|k| k.parse::<usize>().ok());
            if index.is_some_and(|k| k >= frames) {
                std::fs::remove_file(entry.path()).map_err(|e| io_error(&entry.path(), e))?;
            }
        }
        writer.write_collections()?;
        Ok(writer)
    }

    /// Frames written.
    pub fn frames(&self) -> usize {
        self.times.len()
    }

    fn frame(&self, kind: &str, k: usize) -> PathBuf {
        self.dir.join(VTK_FOLDER).join(format!("{kind}_{k:06}.{}", if kind == "fluid" { "vti" } else { "vtu" }))
    }

    /// Writes the frame of the state now and updates the collections.
    pub fn record(&mut self, sim: &Simulation, snap: &Snapshot, porosity: Option<&[f64]>) -> Result<(), OutputError> {
        let k = self.times.len();
        write_particles(&self.frame("particles", k), sim, snap)?;
        if self.fluid {
            write_fluid(&self.frame("fluid", k), sim, porosity)?;
        }
        self.times.push(sim.time());
        self.write_collections()
    }

    /// Rewrites `particles.pvd` (and `fluid.pvd`) through a temporary file,
    /// so that ParaView never reads half of one.
    fn write_collections(&self) -> Result<(), OutputError> {
        let kinds: &[&str] = if self.fluid { &["particles", "fluid"] } else { &["particles"] };
        for kind in kinds {
            let mut xml = format!(
                "{HEADER}<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n"
            );
            for (k, t) in self.times.iter().enumerate() {
                let file = self.frame(kind, k);
                let name = file.strip_prefix(&self.dir).unwrap_or(&file).display().to_string();
                xml.push_str(&format!("    <DataSet timestep=\"{t:.17e}\" group=\"\" part=\"0\" file=\"{name}\"/>\n"));
            }
            xml.push_str("  </Collection>\n</VTKFile>\n");
            let path = self.dir.join(format!("{kind}.pvd"));
            let partial = self.dir.join(format!(".{kind}.pvd.partial"));
            std::fs::write(&partial, xml).map_err(|e| io_error(&partial, e))?;
            std::fs::rename(&partial, &path).map_err(|e| io_error(&path, e))?;
        }
        Ok(())
    }
}
