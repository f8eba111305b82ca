//! `fields.nc`: the NetCDF round trip (Rust and xarray), xarray as a client
//! of a `sedem run`, and the output folder's faults (an existing file, a
//! folder that cannot be written, a run that fails mid-way).
//!
//! The xarray checks run `tests/xarray_check.py` with python3, which needs
//! xarray and netCDF4 (`.ci/run` installs them); without them these tests
//! fail, naming what is missing.

use crate::common::edit;
use crate::common::scratch;
use sedem::case::Case;
use sedem::layer::LayerDiagnostics;
use sedem::output::{self, FieldsWriter};
use sedem::simulation::{RunOptions, Simulation};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

/// A small coupled constant-rate filtration: 150 glass spheres carried by
/// 2 mm/s of water onto a medium (R_m = 1e9 1/m), 2 x 2 x 5 cells.
const FILTRATION: &str = r#"
name = "small_filtration"
gravity = [0.0, 0.0, -9.81]

[domain]
min = [0.0, 0.0, 0.0]
max = [4.0e-4, 4.0e-4, 1.0e-3]

[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "periodic"
y_max = "periodic"
z_min = "wall"
z_max = "wall"

[fluid]
viscosity = 1.0e-3
density = 1000.0
coupling = true
cell_size = 2.0e-4
drag = "carman_kozeny"
inflow_velocity = 2.0e-3

[fluid.boundaries]
z_max = "inflow"

[filter]
resistance = 1.0e9

[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e5
restitution = 0.3

[[particles]]
layout = "random_fill"
material = "glass"
size = { distribution = "monodisperse", diameter = 5.0e-5 }
region_min = [0.0, 0.0, 3.0e-5]
region_max = [4.0e-4, 4.0e-4, 9.5e-4]
count = 150
seed = 11

[output]
fields = true

[run]
end_time = 0.02
output_interval = 0.005
"#;

fn sedem(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_sedem")).args(args).output().expect("the sedem binary runs")
}

/// Runs the xarray check on `dir`; fails with python's report.
fn xarray_check(dir: &Path, printed_mean: f64, expected: Option<&Path>) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/xarray_check.py");
    let mut cmd = Command::new("python3");
    cmd.arg(&script).arg(dir).arg(format!("{printed_mean:e}"));
    if let Some(e) = expected {
        cmd.arg(e);
    }
    let out = cmd.output().expect("python3 runs (install it, with `pip install xarray netCDF4`)");
    assert!(
        out.status.success(),
        "xarray check failed (needs `pip install xarray netCDF4`):\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Every variable written by the writer is read back identical by the
/// netcdf crate, and by xarray.
#[test]
fn netcdf_round_trip_is_exact_in_rust_and_in_xarray() {
    let dir = scratch("fields", "round-trip");
    let case = Case::parse(FILTRATION, "small_filtration").expect("valid case");
    let mut sim = Simulation::new(&case, RunOptions::default()).expect("valid start");
    let mut writer = FieldsWriter::create(&dir, &case, &sim, false).expect("create fields.nc");
    let mut written: BTreeMap<String, Vec<f64>> = BTreeMap::new();
    for k in 0..=3 {
        if k > 0 {
            sim.advance_to(k as f64 * 0.005).expect("stable");
        }
        let layer = sim.measure_layer().expect("the case measures a layer");
        writer.record(&sim, &layer).expect("append a slice");
        let fluid = sim.fluid().expect("coupled");
        let mut add = |name: &str, values: &[f64]| written.entry(name.into()).or_default().extend_from_slice(values);
        add("porosity", &layer.porosity);
        add("porosity_profile", &layer.profile.porosity);
        for (a, name) in ["u_x", "u_y", "u_z"].iter().enumerate() {
            add(name, &fluid.cell_velocity(a));
        }
        add("pressure", &fluid.pressure);
        for ((name, _, _), v) in LayerDiagnostics::FIELDS.iter().zip(layer.diagnostics.values()) {
            add(name, &[v]);
        }
        add("elapsed", &[layer.diagnostics.time]);
        if k == 0 {
            let grid = &sim.layer().expect("layer").grid;
            for (a, name) in ["x", "y", "z"].iter().enumerate() {
                add(name, &grid.centres(a));
            }
            add("z_profile", &layer.profile.centres());
        }
    }
    assert_eq!(writer.slices(), 4);
    writer.close().expect("close");
    output::write_final_state(&dir, &sim).expect("final state");

    let file = netcdf::open(dir.join("fields.nc")).expect("reopen");
    assert_eq!(file.dimension_len("time"), Some(4));
    for (name, values) in &written {
        let var = file.variable(name).unwrap_or_else(|| panic!("variable {name} missing"));
        let back: Vec<f64> = var.get_values(..).expect("read");
        assert_eq!(back.len(), values.len(), "{name}");
        for (i, (b, w)) in back.iter().zip(values).enumerate() {
            assert!(b == w || (b.is_nan() && w.is_nan()), "{name}[{i}]: read {b}, wrote {w}");
        }
    }
    assert_eq!(file.variables().count(), written.len(), "every variable is compared");
    let expected = dir.join("expected.json");
    let json: BTreeMap<&String, Vec<Option<f64>>> =
        written.iter().map(|(k, v)| (k, v.iter().map(|x| x.is_finite().then_some(*x)).collect())).collect();
    std::fs::write(&expected, serde_json::to_string(&json).expect("json")).expect("write json");
    let mean = *written["mean_porosity"].last().expect("slices");
    xarray_check(&dir, mean, Some(&expected));
}

/// A `sedem run` writes fields.nc that xarray opens as is, with the mean
/// porosity sedem printed; a second run into the folder is refused (exit 2)
/// unless --force.
#[test]
fn xarray_opens_a_run_and_existing_files_are_never_overwritten() {
    let dir = scratch("fields", "run");
    let case = dir.join("small_filtration.toml");
    std::fs::write(&case, FILTRATION).expect("write case");
    let out = dir.join("out");
    let (case_arg, out_arg) = (case.to_str().expect("utf-8"), out.to_str().expect("utf-8"));
    let first = sedem(&["run", case_arg, "--out", out_arg, "--quiet"]);
    let stdout = String::from_utf8_lossy(&first.stdout);
    assert!(first.status.success(), "{stdout}{}", String::from_utf8_lossy(&first.stderr));
    let printed: f64 = stdout
        .split("mean porosity ")
        .nth(1)
        .and_then(|s| s.split(';').next())
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or_else(|| panic!("no mean porosity printed in: {stdout}"));
    xarray_check(&out, printed, None);

    let before = std::fs::read(out.join("fields.nc")).expect("fields.nc");
    let second = sedem(&["run", case_arg, "--out", out_arg, "--quiet"]);
    assert_eq!(second.status.code(), Some(2));
    let err = String::from_utf8_lossy(&second.stderr);
    assert!(err.contains("--force"), "{err}");
    assert_eq!(std::fs::read(out.join("fields.nc")).expect("kept"), before, "the old file is untouched");
    let forced = sedem(&["run", case_arg, "--out", out_arg, "--quiet", "--force"]);
    assert!(forced.status.success(), "{}", String::from_utf8_lossy(&forced.stderr));
}

/// An output folder that cannot be created is a clear error, exit 2.
#[test]
fn an_unwritable_output_folder_is_refused() {
    let dir = scratch("fields", "unwritable");
    let case = dir.join("small_filtration.toml");
    std::fs::write(&case, FILTRATION).expect("write case");
    let blocker = dir.join("a_file");
    std::fs::write(&blocker, "not a folder").expect("write");
    let out = blocker.join("out");
    let run = sedem(&["run", case.to_str().expect("utf-8"), "--out", out.to_str().expect("utf-8"), "--quiet"]);
    assert_eq!(run.status.code(), Some(2));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("cannot create the output folder"), "{err}");
}

/// A run that blows up mid-way leaves fields.nc valid, with every slice up
/// to the failure (exit 3).
#[test]
fn a_run_that_fails_mid_way_leaves_a_valid_file() {
    let dir = scratch("fields", "failure");
    // A modulus far too low for the load: the bed's overlaps run away once
    // the particles have landed, after the first outputs.
    let text = edit(&edit(FILTRATION, "modulus = 1.0e5", "modulus = 3.0"), "end_time = 0.02", "end_time = 0.5");
    let case = dir.join("soft.toml");
    std::fs::write(&case, text).expect("write case");
    let out = dir.join("out");
    let run = sedem(&["run", case.to_str().expect("utf-8"), "--out", out.to_str().expect("utf-8"), "--quiet"]);
    assert_eq!(run.status.code(), Some(3), "{}", String::from_utf8_lossy(&run.stderr));
    let file = netcdf::open(out.join("fields.nc")).expect("the file is valid after the failure");
    let slices = file.dimension_len("time").expect("time");
    assert!(slices >= 2, "slices before the failure: {slices}");
    let porosity: Vec<f64> = file.variable("porosity").expect("porosity").get_values(..).expect("read");
    assert_eq!(porosity.len(), slices * 2 * 2 * 5);
    assert!(porosity.iter().all(|e| e.is_finite() && *e > 0.0 && *e <= 1.0));
}

/// Ctrl-C (SIGINT) stops a run at the next output time with every file
/// closed: exit 130, status "interrupted", fields.nc valid.
#[test]
fn an_interrupt_closes_the_files_cleanly() {
    let dir = scratch("fields", "interrupt");
    let case = dir.join("long.toml");
    std::fs::write(&case, edit(FILTRATION, "end_time = 0.02", "end_time = 100.0")).expect("write case");
    let out = dir.join("out");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sedem"))
        .args(["run", case.to_str().expect("utf-8"), "--out", out.to_str().expect("utf-8"), "--quiet"])
        .spawn()
        .expect("start sedem");
    std::thread::sleep(std::time::Duration::from_secs(2));
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill");
    assert!(kill.success());
    let status = child.wait().expect("wait");
    assert_eq!(status.code(), Some(130));
    let summary = std::fs::read_to_string(out.join("summary.json")).expect("summary");
    assert!(summary.contains("\"status\": \"interrupted\""), "{summary}");
    let file = netcdf::open(out.join("fields.nc")).expect("valid after the interrupt");
    assert!(file.dimension_len("time").expect("time") >= 1);
}

/// The number of CF errors (high-priority checks failed) the IOOS
/// compliance checker reports on `file` under `cf:1.8`, and of warnings.
fn cf_findings(file: &Path, report: &Path) -> (usize, usize) {
    let run = Command::new("compliance-checker")
        .args(["--test=cf:1.8", "-f", "json", "-o"])
        .arg(report)
        .arg(file)
        .output()
        .expect("compliance-checker runs (bash scripts/setup.sh installs it)");
    let text = std::fs::read_to_string(report)
        .unwrap_or_else(|e| panic!("no report ({e}): {}", String::from_utf8_lossy(&run.stderr)));
    let value: serde_json::Value = serde_json::from_str(&text).expect("a JSON report");
    let failed = |list: &str| {
        value["cf:1.8"][list]
            .as_array()
            .expect("a list of checks")
            .iter()
            .filter(|check| check["value"][0].as_f64() < check["value"][1].as_f64())
            .inspect(|check| println!("{list}: {} {}", check["name"], check["msgs"]))
            .count()
    };
    (failed("high_priorities"), failed("medium_priorities"))
}

/// `fields.nc` of a coupled and of a decoupled run passes the IOOS
/// compliance checker under CF-1.8 with no error (and no warning).
#[test]
fn fields_nc_is_cf_clean_by_the_compliance_checker() {
    let dir = scratch("fields", "cf");
    let case = dir.join("small_filtration.toml");
    std::fs::write(&case, FILTRATION).expect("write case");
    for (label, extra) in [("coupled", None), ("decoupled", Some("--no-coupling"))] {
        let out = dir.join(label);
        let mut args = vec!["run", case.to_str().expect("utf-8"), "--out", out.to_str().expect("utf-8"), "--quiet"];
        args.extend(extra);
        let run = sedem(&args);
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        let (errors, warnings) = cf_findings(&out.join("fields.nc"), &dir.join(format!("{label}.json")));
        println!("{label}: {errors} CF errors, {warnings} warnings");
        assert_eq!(errors, 0, "{label}: the compliance checker found errors");
        assert_eq!(warnings, 0, "{label}: the compliance checker found warnings");
    }
}

/// `[output] vtk = true` on `cake_growth` (coupled, fed) to 0.05 s: VTK's
/// own XML readers (tests/vtk_check.py) read every frame the collections
/// list, at the output times, and the last holds final_state.csv and the
/// porosity and pressure of fields.nc's last slice.
#[test]
fn paraview_frames_read_back_with_vtk_as_the_other_outputs() {
    let dir = scratch("fields", "vtk");
    let text = crate::common::shipped_case(
        "cake_growth",
        &[("end_time", "end_time = 5.0e-2".into()), ("fields", "fields = true\nvtk = true".into())],
    );
    let case = dir.join("cake.toml");
    std::fs::write(&case, text).expect("write case");
    let out = dir.join("out");
    let run = sedem(&["run", case.to_str().expect("utf-8"), "--out", out.to_str().expect("utf-8"), "--quiet"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/vtk_check.py");
    let check = Command::new("python3").arg(&script).arg(&out).output().expect("python3 runs");
    let report = String::from_utf8_lossy(&check.stdout);
    assert!(check.status.success(), "{report}{}", String::from_utf8_lossy(&check.stderr));
    println!("{report}");
    // A forced rerun without frames leaves none of the old ones.
    let rerun = sedem(&[
        "run",
        case.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
        "--quiet",
        "--force",
        "--set",
        "output.vtk=false",
    ]);
    assert!(rerun.status.success(), "{}", String::from_utf8_lossy(&rerun.stderr));
    for old in ["particles.pvd", "fluid.pvd", "vtk"] {
        assert!(!out.join(old).exists(), "{old} of the replaced run is left");
    }
}
