//! Runs on several ranks: `mpirun -n P sedem ...` as child processes (MPI
//! starts once per process), checked against the same case on one rank.
//! Two or four ranks oversubscribe a small machine; these tests check
//! physics and bookkeeping, not speed.

use crate::common::scratch;
use std::path::Path;
use std::process::{Command, Output};

/// `sedem ARGS` on `ranks` ranks (without mpirun for one), one worker
/// thread each.
fn sedem_on(ranks: usize, args: &[&str]) -> Output {
    let sedem = env!("CARGO_BIN_EXE_sedem");
    let mut command = if ranks == 1 {
        Command::new(sedem)
    } else {
        let mut c = Command::new("mpirun");
        c.args(["--oversubscribe", "-n", &ranks.to_string(), sedem]);
        c
    };
    command
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .output()
        .expect("start sedem (is Open MPI installed? scripts/setup.sh installs it)")
}

/// Runs `case` (its text) on `ranks` ranks into `dir`; panics unless it succeeds.
fn run_on(ranks: usize, case: &Path, dir: &Path) {
    let (case, dir) = (case.to_str().expect("path"), dir.to_str().expect("path"));
    let out = sedem_on(ranks, &["run", case, "--out", dir, "--force", "--quiet", "--threads", "1"]);
    assert!(
        out.status.success(),
        "{ranks} ranks: {}\n{}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
}

/// The rows of `final_state.csv`: id, then the nine numbers after it.
fn final_state(dir: &Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(dir.join("final_state.csv")).expect("final_state.csv");
    text.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect()).collect()
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).expect("summary.json")).expect("json")
}

/// A weightless, drag-free cohesive gas in a box periodic in x and y, its
/// layers clear of the floor and the lid by more than it spreads:
/// 2,178 spheres (d = 50 um) on a lattice of spacing 1.05 d filling three
/// quarters of the box, streaming along x at 0.3 m/s with 0.02 m/s of
/// random motion, so that every particle crosses the cuts and the periodic
/// face while its contacts (Mindlin springs, EPSD rolling springs, JKR
/// contact radii) last across them; the empty quarter makes the cuts
/// rebalance as the cloud streams.
fn gas_case() -> (String, [f64; 3]) {
    let mass = 2500.0 * 4.0 / 3.0 * std::f64::consts::PI * 2.5e-5f64.powi(3);
    let (d, a) = (5e-5, 1.05 * 5e-5);
    let lengths = [1.2e-3, 1.2e-3, 0.6e-3];
    let n = [(lengths[0] / a) as usize, (lengths[1] / a) as usize, 6];
    let mut state = 5u64;
    let mut noise = || {
        // A fixed sequence, the same on every run (xorshift).
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let (mut positions, mut velocities) = (Vec::new(), Vec::new());
    let mut momentum = [0.0; 3];
    for i in 0..n[0] {
        for j in 0..n[1] {
            for k in 0..n[2] {
                if i >= n[0] / 2 && j >= n[1] / 2 {
                    continue;
                }
                let x = [(i as f64 + 0.5) * a, (j as f64 + 0.5) * a, (k as f64 + 3.0) * a];
                positions.push(format!("[{:e}, {:e}, {:e}]", x[0], x[1], x[2]));
                let v = [0.3 + 0.04 * noise(), 0.04 * noise(), 0.04 * noise()];
                // Written as the shortest text that parses back to the same double.
                velocities.push(format!("[{:?}, {:?}, {:?}]", v[0], v[1], v[2]));
                for a in 0..3 {
                    momentum[a] += mass * v[a];
                }
            }
        }
    }
    let text = format!(
        r#"name = "gas"
gravity = [0.0, 0.0, 0.0]
[domain]
min = [0.0, 0.0, 0.0]
max = [{}, {}, {}]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "periodic"
y_max = "periodic"
[fluid]
viscosity = 0.0
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e6
restitution = 0.5
poisson_ratio = 0.22
friction = 0.3
rolling_friction = 0.1
work_of_adhesion = 1.0e-4
[contact]
tangential = "mindlin"
rolling = "epsd"
adhesion = "jkr"
[[particles]]
layout = "explicit"
material = "glass"
diameter = {d}
positions = [{}]
velocities = [{}]
[run]
end_time = 2.0e-3
output_interval = 1.0e-3
"#,
        lengths[0],
        lengths[1],
        lengths[2],
        positions.join(", "),
        velocities.join(", ")
    );
    (text, momentum)
}

/// On 2 and 4 ranks the gas keeps every particle exactly once (the ids of
/// `final_state.csv` are 0..N in order), conserves its momentum to 1e-12 (Newton's third law holds across the cuts: each pair is computed once
/// and its reaction sent to the other rank), and follows the one-rank run
/// to 1e-9 of a diameter after 8,311 steps with 1,095 contacts at the end:
/// the contacts' springs moved with their particles (dropping the states of
/// migrating particles puts the runs 8e-2 d apart). The sums of the forces
/// differ in order from the one-rank run, so they agree to rounding, not
/// to the bit; measured 8e-14 d. The cuts rebalanced at least once.
#[test]
fn ranks_keep_every_particle_once_and_carry_its_contacts_across_the_cuts() {
    let dir = scratch("mpi", "gas");
    let case = dir.join("gas.toml");
    let (text, start) = gas_case();
    std::fs::write(&case, text).expect("write the case");
    let one = dir.join("one");
    run_on(1, &case, &one);
    let reference = final_state(&one);
    for ranks in [2, 4] {
        let out = dir.join(format!("ranks{ranks}"));
        run_on(ranks, &case, &out);
        let rows = final_state(&out);
        assert_eq!(rows.len(), reference.len(), "{ranks} ranks: particles lost or duplicated");
        assert!(rows.iter().enumerate().all(|(k, r)| r[0] == k as f64), "{ranks} ranks: ids not 0..N once each");
        let worst = rows
            .iter()
            .zip(&reference)
            .map(|(a, b)| (3..6).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max))
            .fold(0.0, f64::max);
        assert!(worst < 1e-9 * 5e-5, "{ranks} ranks: {:.3e} d from the one-rank run", worst / 5e-5);
        let s = summary(&out);
        let p: Vec<f64> = (0..3).map(|a| s["momentum_N_s"][a].as_f64().expect("momentum")).collect();
        let drift = (0..3).map(|a| (p[a] - start[a]).abs()).fold(0.0, f64::max) / start[0].abs();
        assert!(drift < 1e-12, "{ranks} ranks: momentum off the start by {drift:.3e}");
        assert_eq!(s["floor_force_N"], 0.0, "the gas must stay clear of the walls");
        assert_eq!(s["ranks"]["ranks"], ranks);
        assert!(s["ranks"]["rebalances"].as_u64().expect("rebalances") > 0, "{ranks} ranks: never rebalanced");
        assert!(s["ranks"]["imbalance_max_over_mean"]["max"].as_f64().expect("imbalance") >= 1.0);
        assert!(s["ranks"]["bytes_per_step"]["mean"].as_f64().expect("bytes") > 0.0);
        assert_eq!(s["contacts"], summary(&one)["contacts"], "{ranks} ranks: contacts at the end");
    }
}

/// The 1,000-sphere polydisperse bed of `physics::settled_polydisperse_bed_carries_its_weight`
/// (which checks it on one rank) with the modulus softened to 1e4 Pa (2.5
/// times the step; overlaps stay under 1 % of d), on 2 and 4 ranks: each
/// comes to rest (the rest detector agreed over the ranks), keeps its
/// 1,000 particles, and its floor carries the weight within 1e-6 (8e-11
/// measured on one rank).
#[test]
fn the_settled_bed_carries_its_weight_on_two_and_four_ranks() {
    let dir = scratch("mpi", "bed");
    let case = dir.join("bed.toml");
    std::fs::write(
        &case,
        r#"name = "bed"
gravity = [0.0, 0.0, -9.81]
[domain]
min = [0.0, 0.0, 0.0]
max = [2.5e-3, 2.5e-3, 1.0e-3]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
y_min = "periodic"
y_max = "periodic"
[fluid]
viscosity = 1.0e-3
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e4
restitution = 0.1
[[particles]]
layout = "random_fill"
material = "glass"
size = { distribution = "uniform", min = 8.0e-5, max = 1.2e-4 }
region_min = [0.0, 0.0, 0.0]
region_max = [2.5e-3, 2.5e-3, 0.5e-3]
count = 1000
seed = 3
[run]
end_time = 4.0
output_interval = 0.5
"#,
    )
    .expect("write the case");
    for ranks in [2, 4] {
        let out = dir.join(format!("ranks{ranks}"));
        run_on(ranks, &case, &out);
        let s = summary(&out);
        assert!(s["at_rest_since_s"].is_number(), "{ranks} ranks: the bed did not come to rest");
        assert_eq!(s["particles"], 1000, "{ranks} ranks");
        let rows = final_state(&out);
        assert!(rows.iter().enumerate().all(|(k, r)| r[0] == k as f64), "{ranks} ranks: ids not 0..N once each");
        let (floor, weight) = (s["floor_force_N"].as_f64().expect("floor"), s["weight_N"].as_f64().expect("weight"));
        let error = (floor / weight - 1.0).abs();
        assert!(error < 1e-6, "{ranks} ranks: floor reaction off weight by {error:.3e}");
    }
}

/// `sedem verify column` on 2 ranks passes and prints the one-rank tables
/// line for line (the column stands on one rank's side of the cut, the
/// other rank owns none of it: the step, the rest and every check are
/// agreed over both, to the bit).
#[test]
fn the_column_verification_passes_on_two_ranks() {
    let tables = |ranks: usize| {
        let out = sedem_on(ranks, &["verify", "column"]);
        let text = String::from_utf8_lossy(&out.stdout).into_owned();
        assert!(out.status.success(), "{ranks} ranks:\n{text}{}", String::from_utf8_lossy(&out.stderr));
        text.lines().filter(|l| !l.starts_with("wall time")).map(str::to_owned).collect::<Vec<_>>()
    };
    let (one, two) = (tables(1), tables(2));
    assert!(one.iter().any(|l| l.contains("floor contact")), "the table: {one:?}");
    assert_eq!(one, two);
}

/// A box that cannot be cut among the ranks is refused before stepping,
/// with exit code 2 and the fix: a sub-box thinner than the cut-off, and a
/// periodic axis too short for its ranks.
#[test]
fn a_box_too_small_for_its_ranks_is_refused_with_the_fix() {
    let dir = scratch("mpi", "small");
    for (name, face, width) in [("thin", "wall", 1.0e-4), ("short", "periodic", 2.0e-4)] {
        let case = dir.join(format!("{name}.toml"));
        std::fs::write(
            &case,
            format!(
                r#"name = "{name}"
gravity = [0.0, 0.0, -9.81]
[domain]
min = [0.0, 0.0, 0.0]
max = [{width:e}, 1.0e-4, 1.0e-3]
[domain.boundaries]
x_min = "{face}"
x_max = "{face}"
[fluid]
viscosity = 1.0e-3
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e7
[[particles]]
layout = "column"
material = "glass"
diameter = 5.0e-5
base = [5.0e-5, 5.0e-5, 1.0e-4]
spacing = 1.0e-4
count = 3
[run]
end_time = 1.0e-3
output_interval = 1.0e-3
"#
            ),
        )
        .expect("write the case");
        let out = dir.join(name);
        let run = sedem_on(2, &["run", case.to_str().expect("path"), "--out", out.to_str().expect("path"), "--quiet"]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(2), "{name}: {stderr}");
        assert!(stderr.contains("cannot be split among 2 ranks") && stderr.contains("fewer ranks"), "{name}: {stderr}");
        assert!(!out.join("summary.json").exists(), "{name}: nothing is written");
    }
}

/// The periodic suspension of `coupling::divergence_and_momentum` (165
/// spheres in a cube of 12 d, 4 cells a side, inertia on) on 2 and 4
/// ranks: the momentum of particles, fluid and the momentum in transit
/// between them (`series.csv`'s momentum columns, read at every fluid
/// step) stays within 1e-10 of its scale over the 25 fluid steps. The
/// fluid is replicated on every rank and the ranks' deposits summed, so
/// its steps are those of one rank.
#[test]
fn a_coupled_periodic_suspension_conserves_momentum_on_two_and_four_ranks() {
    let dir = scratch("mpi", "momentum");
    let case = dir.join("suspension.toml");
    let (d, side) = (1.0e-4, 12.0e-4);
    let text = format!(
        r#"name = "suspension"
gravity = [0.0, 0.0, -9.81]
{cube}
[fluid]
viscosity = 0.01
density = 1000.0
coupling = true
cell_size = {cell:e}
drag = "di_felice"
inertia = true
time_step = 0.002
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e6
[[particles]]
layout = "random_fill"
material = "glass"
size = {{ distribution = "uniform", min = 8.0e-5, max = 1.2e-4 }}
region_min = [0.0, 0.0, 0.0]
region_max = [{side:e}, {side:e}, {side:e}]
count = 165
seed = 11
[run]
end_time = 0.05
output_interval = 0.002
"#,
        cube = sedem::verify::coupling::periodic_cube(side),
        cell = 3.0 * d
    );
    std::fs::write(&case, text).expect("write the case");
    for ranks in [2, 4] {
        let out = dir.join(format!("ranks{ranks}"));
        run_on(ranks, &case, &out);
        let series = std::fs::read_to_string(out.join("series.csv")).expect("series.csv");
        let header: Vec<&str> = series.lines().next().expect("header").split(',').collect();
        let column = |name: &str| header.iter().position(|h| *h == name).expect("a momentum column");
        let (px, scale) = (column("momentum_x_N_s"), column("momentum_scale_N_s"));
        let rows: Vec<Vec<f64>> =
            series.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect()).collect();
        assert!(rows.len() > 20, "{ranks} ranks: {} outputs", rows.len());
        let start = &rows[0];
        let worst = rows
            .iter()
            .map(|r| {
                let change = (0..3).map(|a| (r[px + a] - start[px + a]).powi(2)).sum::<f64>().sqrt();
                change / r[scale]
            })
            .fold(0.0, f64::max);
        assert!(worst < 1e-10, "{ranks} ranks: momentum changed by {worst:.3e} of its scale");
    }
}

/// Constant-pressure filtration (`cases/cake_pressure.toml`: a fed
/// suspension builds a cake on a filter medium) on 1, 2 and 4 ranks to
/// 0.2 s: at every output the cake's porosity and its pressure drop, and
/// the bed's mean porosity, lie within 1 % of the one-rank run's. (The runs
/// sum the forces in another order, so they part at the rounding level
/// and, the settling being chaotic, visibly so after ~0.4 s; a cake's
/// figures then fluctuate by tens of per cent from output to output in
/// any run.)
#[test]
fn a_filter_cake_builds_alike_on_one_two_and_four_ranks() {
    let dir = scratch("mpi", "cake");
    let case = dir.join("cake.toml");
    let text = crate::common::shipped_case("cake_pressure", &[("end_time", "end_time = 0.2".into())]);
    std::fs::write(&case, text).expect("write the case");
    let layer = |ranks: usize| -> Vec<Vec<f64>> {
        let out = dir.join(format!("ranks{ranks}"));
        run_on(ranks, &case, &out);
        let text = std::fs::read_to_string(out.join("layer.csv")).expect("layer.csv");
        text.lines().skip(2).map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect()).collect()
    };
    let one = layer(1);
    assert!(one.iter().filter(|r| r[3].is_finite()).count() >= 6, "outputs with a cake: {one:?}");
    // mean porosity, cake porosity, pressure drop across the cake.
    let compared = [(1, "mean porosity"), (3, "cake porosity"), (6, "cake pressure drop")];
    for ranks in [2, 4] {
        let rows = layer(ranks);
        assert_eq!(rows.len(), one.len(), "{ranks} ranks: outputs");
        for (row, reference) in rows.iter().zip(&one) {
            for &(c, name) in &compared {
                // Before the cake forms its figures are NaN, in every run.
                assert_eq!(row[c].is_nan(), reference[c].is_nan(), "{ranks} ranks at t = {} s: {name}", row[0]);
                if reference[c].is_nan() {
                    continue;
                }
                let error = (row[c] / reference[c] - 1.0).abs();
                assert!(error < 0.01, "{ranks} ranks at t = {} s: {name} off by {error:.3e}", row[0]);
            }
        }
    }
}

/// A run on 2 ranks resumed on 2 ranks from its checkpoint at 1 ms (the
/// one at its end removed) ends with the same `final_state.csv` and
/// `series.csv`, to the byte, as the run made in one go: each rank's state,
/// its ghosts and contact springs included, is in the one checkpoint file
/// rank 0 writes. The checkpoint is refused on one rank, naming the ranks
/// to use.
#[test]
fn a_run_checkpointed_on_two_ranks_resumes_on_two_ranks_bit_for_bit() {
    let dir = scratch("mpi", "resume");
    let (text, _) = gas_case();
    let case = dir.join("gas.toml");
    let text =
        text.replace("output_interval = 1.0e-3", "output_interval = 5.0e-4\n[output]\ncheckpoint_interval = 1.0e-3");
    std::fs::write(&case, text).expect("write the case");
    let out = dir.join("run");
    run_on(2, &case, &out);
    let whole: Vec<Vec<u8>> =
        ["final_state.csv", "series.csv"].iter().map(|f| std::fs::read(out.join(f)).expect("an output")).collect();
    let mut checkpoints: Vec<_> = std::fs::read_dir(out.join("checkpoints"))
        .expect("checkpoints")
        .map(|e| e.expect("entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "sedem"))
        .collect();
    checkpoints.sort();
    assert_eq!(checkpoints.len(), 2, "the checkpoints at 1 ms and at the end");
    std::fs::remove_file(&checkpoints[1]).expect("remove the checkpoint at the end");
    let folder = out.to_str().expect("path");
    let on_one = sedem_on(1, &["resume", folder, "--quiet"]);
    let stderr = String::from_utf8_lossy(&on_one.stderr);
    assert!(on_one.status.code() == Some(2) && stderr.contains("mpirun -n 2"), "{stderr}");
    let resumed = sedem_on(2, &["resume", folder, "--quiet", "--threads", "1"]);
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    for (file, bytes) in ["final_state.csv", "series.csv"].iter().zip(&whole) {
        let again = std::fs::read(out.join(file)).expect("an output");
        assert!(&again == bytes, "{file} differs between the run in one go and the resumed one");
    }
}

/// Two ranks along a periodic axis only 4.4 cut-offs long (240 um, cut-off
/// 55 um): a sphere at rest near the periodic face and one streaming
/// towards it draw the cut after them as the counts rebalance. Each
/// sub-box stays two cut-offs wide, so a particle is near one face of the
/// other's sub-box only and its one ghost image is the right one: the
/// collision (restitution 0.5) comes out as on one rank, to 1e-9 of the
/// speed. (With sub-boxes narrowed to one cut-off the ghost stood at the
/// wrong image, the pair went unseen and the restitution came out 0.548.)
#[test]
fn two_ranks_along_a_short_periodic_axis_see_every_contact() {
    let dir = scratch("mpi", "seam");
    let case = dir.join("seam.toml");
    std::fs::write(
        &case,
        r#"name = "seam"
gravity = [0.0, 0.0, 0.0]
[domain]
min = [0.0, 0.0, 0.0]
max = [2.4e-4, 2.3e-4, 1.0e-3]
[domain.boundaries]
x_min = "periodic"
x_max = "periodic"
[fluid]
viscosity = 0.0
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e6
restitution = 0.5
[[particles]]
layout = "explicit"
material = "glass"
diameter = 5.0e-5
positions = [[2.15e-4, 8.5e-5, 6.0e-5], [1.0e-4, 8.5e-5, 6.0e-5]]
velocities = [[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]]
[run]
end_time = 3.0e-3
output_interval = 5.0e-4
"#,
    )
    .expect("write the case");
    let (one, two) = (dir.join("one"), dir.join("two"));
    run_on(1, &case, &one);
    run_on(2, &case, &two);
    let (a, b) = (final_state(&one), final_state(&two));
    let worst =
        a.iter().zip(&b).map(|(p, q)| (6..9).map(|c| (p[c] - q[c]).abs()).fold(0.0, f64::max)).fold(0.0, f64::max);
    assert!(worst < 1e-9 * 0.05, "2 ranks: velocities {worst:.3e} m/s from one rank's");
    let restitution = (a[0][6] - a[1][6]).abs() / 0.05;
    assert!((restitution - 0.5).abs() < 0.01, "one rank: restitution {restitution}");
    assert!(summary(&two)["ranks"]["rebalances"].as_u64().expect("rebalances") > 0, "the cut never moved");
}

/// The paper's column (`cases/column.toml`) cut along z on request
/// (`run.ranks_along_z = 2`): its stack spans the cut, so pairs, the
/// landing particles and their migration cross it. At t = 0.3 s, when the
/// undamped stack has long come to rest on its drag, the ten equilibrium
/// overlaps match the exact Hertz values within the verification's 1e-7
/// (`contacts.csv`'s last rows).
#[test]
fn the_column_cut_along_z_on_two_ranks_rests_at_the_exact_overlaps() {
    let dir = scratch("mpi", "column_z");
    let case = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join("column.toml");
    let out = dir.join("run");
    let (case, folder) = (case.to_str().expect("path"), out.to_str().expect("path"));
    let run = sedem_on(
        2,
        &[
            "run",
            case,
            "--out",
            folder,
            "--quiet",
            "--threads",
            "1",
            "--set",
            "run.ranks_along_z=2",
            "--set",
            "run.end_time=0.3",
        ],
    );
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(summary(&out)["ranks"]["grid"], serde_json::json!([1, 1, 2]));
    let text = std::fs::read_to_string(out.join("contacts.csv")).expect("contacts.csv");
    let rows: Vec<Vec<&str>> = text.lines().skip(1).map(|l| l.split(',').collect()).collect();
    let last = rows.last().expect("contacts")[0];
    let phys = sedem::verify::column::ColumnPhysics::paper();
    let mut checked = 0;
    for row in rows.iter().filter(|r| r[0] == last) {
        let a: usize = row[1].parse().expect("id");
        let k = if row[2].is_empty() || row[2] == "z_min" { 0 } else { a + 1 };
        let exact = phys.equilibrium_overlap(k);
        let overlap: f64 = row[3].parse().expect("overlap");
        let error = (overlap / exact - 1.0).abs();
        assert!(error < 1e-7, "contact {k}: overlap {overlap:e} against {exact:e}, off by {error:.3e}");
        checked += 1;
    }
    assert_eq!(checked, 10, "the floor contact and nine pairs");
}
