//! `--set` overrides and `sedem sweep`: keys over the case file, validated
//! as the file is, recorded in the outputs; a grid of variants with its
//! table.

use crate::common::{scratch, shipped_case};
use std::path::Path;
use std::process::{Command, Output};

fn sedem(args: &[&str]) -> Output {
    let mut command = Command::new(env!("CARGO_BIN_EXE_sedem"));
    command.args(args);
    if args[0] != "sweep" {
        command.arg("--quiet");
    }
    command.output().expect("the sedem binary runs")
}

fn path(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// A column case ending at 0.02 s, outputs every 1 ms.
fn column(dir: &Path) -> std::path::PathBuf {
    let case = dir.join("column.toml");
    let text = shipped_case(
        "column",
        &[("end_time", "end_time = 2.0e-2".into()), ("output_interval", "output_interval = 1.0e-3".into())],
    );
    std::fs::write(&case, text).expect("write the case");
    case
}

/// Overrides change the run (its end time and viscosity), land in
/// `summary.json` and in `fields.nc`'s attributes, and a bad one is
/// refused with exit 2, naming it.
#[test]
fn overrides_change_the_run_and_are_recorded() {
    let dir = scratch("overrides", "run");
    let case = column(&dir);
    let out = dir.join("run");
    let run = sedem(&[
        "run",
        path(&case),
        "--out",
        path(&out),
        "--set",
        "run.end_time=1e-2",
        "--set",
        "fluid.viscosity=2e-3",
        "--set",
        "output.fields=true",
        "--set",
        "fluid.cell_size=2.5e-4",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("summary")).expect("JSON");
    assert_eq!(summary["simulated_time_s"].as_f64(), Some(1e-2));
    let overrides: Vec<&str> =
        summary["overrides"].as_array().expect("a list").iter().filter_map(|v| v.as_str()).collect();
    assert_eq!(
        overrides,
        ["run.end_time=1e-2", "fluid.viscosity=2e-3", "output.fields=true", "fluid.cell_size=2.5e-4"]
    );
    let file = netcdf::open(out.join("fields.nc")).expect("fields.nc");
    let attribute = file.attribute("overrides").expect("the overrides attribute").value().expect("a value");
    assert!(format!("{attribute:?}").contains("fluid.viscosity=2e-3"), "{attribute:?}");
    let case_text = format!("{:?}", file.attribute("case").expect("case").value().expect("a value"));
    assert!(case_text.contains("viscosity = 0.002"), "the stored case is the one that ran: {case_text}");

    for (set, names) in [
        ("fluid.viscosty=2e-3", &["--set fluid.viscosty", "unknown field"][..]),
        ("material[0].density=-5", &["--set material[0].density"][..]),
        ("run.end_time", &["--set run.end_time", "KEY=VALUE"][..]),
    ] {
        let refused = sedem(&["run", path(&case), "--out", path(&dir.join("refused")), "--set", set]);
        let stderr = String::from_utf8_lossy(&refused.stderr);
        assert_eq!(refused.status.code(), Some(2), "{set}: {stderr}");
        for name in names {
            assert!(stderr.contains(name), "{set}: the message does not name `{name}`: {stderr}");
        }
        assert!(!dir.join("refused").join("series.csv").exists(), "{set}: a refused run wrote outputs");
    }
}

/// `sedem sweep` runs the grid of two axes of two values (four runs, two
/// at a time) into its own folders and writes `sweep.csv` with the values
/// and each run's figures; a longer run takes more steps, a softer one
/// fewer (the automatic step follows its longer collisions).
#[test]
fn a_sweep_runs_the_grid_and_tabulates_it() {
    let dir = scratch("overrides", "sweep");
    let case = column(&dir);
    let out = dir.join("sweep");
    let run = sedem(&[
        "sweep",
        path(&case),
        "--out",
        path(&out),
        "--set",
        "run.end_time=1e-2,2e-2",
        "--set",
        "material[0].modulus=1e9,1e11",
        "-j",
        "2",
    ]);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(run.status.success(), "{stderr}");
    assert_eq!(stderr.lines().filter(|l| l.starts_with('[')).count(), 4, "one progress line per run: {stderr}");
    let table = std::fs::read_to_string(out.join("sweep.csv")).expect("sweep.csv");
    println!("{table}");
    let rows: Vec<Vec<&str>> = table.lines().map(|l| l.split(',').collect()).collect();
    let header = &rows[0];
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no column {name}"));
    let (end, modulus, status, steps, overlap) = (
        column("run.end_time"),
        column("material[0].modulus"),
        column("status"),
        column("steps"),
        column("max_overlap_over_d"),
    );
    assert_eq!(rows.len(), 5, "a header and four runs");
    let value =
        |r: usize, c: usize| rows[r][c].parse::<f64>().unwrap_or_else(|_| panic!("row {r} column {c}: {table}"));
    for (k, row) in rows.iter().skip(1).enumerate() {
        assert_eq!(row[status], "finished");
        assert!(out.join(format!("run_{k:03}")).join("summary.json").exists());
    }
    assert_eq!((rows[1][end], rows[1][modulus], rows[2][modulus], rows[3][end]), ("1e-2", "1e9", "1e11", "2e-2"));
    assert!(value(3, steps) > value(1, steps), "the longer run took no more steps");
    assert!(value(3, steps) < value(4, steps), "the softer run took no fewer steps (its collisions are longer)");
    assert!((1..5).all(|r| value(r, overlap) >= 0.0), "{table}");

    // A variant the case file accepts but its start refuses (a fixed step
    // above the stability bound), and one the file refuses: no run starts.
    for bad in ["run.time_step=auto,1e-3", "fluid.viscosity=1e-3,-1"] {
        let refused = sedem(&["sweep", path(&case), "--out", path(&dir.join("bad")), "--set", bad]);
        assert_eq!(refused.status.code(), Some(2), "{bad}: {}", String::from_utf8_lossy(&refused.stderr));
        assert!(!dir.join("bad").join("run_000").exists(), "{bad}: a sweep with a bad variant started runs");
    }
    // The same sweep again keeps the table unless --force.
    let again = sedem(&["sweep", path(&case), "--out", path(&out), "--set", "run.end_time=1e-2"]);
    assert_eq!(again.status.code(), Some(2), "{}", String::from_utf8_lossy(&again.stderr));
    assert_eq!(std::fs::read_to_string(out.join("sweep.csv")).expect("sweep.csv"), table, "the table was replaced");
}
