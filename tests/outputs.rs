//! Outputs never steer a run: a run's final state does not depend on how
//! often, or what, it writes.

use crate::common::{replace_lines, scratch, shipped_case};
use std::path::Path;
use std::process::Command;

/// Runs `text` with `sedem run` in `dir/label`; returns `final_state.csv`'s
/// bytes and `series.csv`'s number of rows.
fn final_state(dir: &Path, label: &str, text: &str) -> (Vec<u8>, usize) {
    let case = dir.join(format!("{label}.toml"));
    std::fs::write(&case, text).expect("write the case");
    let out = dir.join(label);
    let status = Command::new(env!("CARGO_BIN_EXE_sedem"))
        .arg("run")
        .arg(&case)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .status()
        .expect("start the sedem binary");
    assert!(status.success(), "{label}: sedem run failed");
    let rows = std::fs::read_to_string(out.join("series.csv")).expect("series.csv").lines().count() - 1;
    (std::fs::read(out.join("final_state.csv")).expect("final_state.csv"), rows)
}

/// Runs the case `name` to `end` (s) at output intervals `interval` and a
/// third of it, the second also with the per-particle and per-contact
/// outputs switched (on where the case has them off) and `extra` edits,
/// and asserts that the final states are the same to the byte.
fn assert_output_invariant(name: &str, end: f64, interval: f64, extra: &[(&str, String)]) {
    let dir = scratch("outputs", name);
    let base =
        [("end_time", format!("end_time = {end:e}")), ("output_interval", format!("output_interval = {interval:e}"))];
    let coarse = shipped_case(name, &base);
    let mut fine_edits = vec![base[0].clone(), ("output_interval", format!("output_interval = {:e}", interval / 3.0))];
    fine_edits.extend_from_slice(extra);
    let mut fine = shipped_case(name, &fine_edits);
    for key in ["positions", "contacts"] {
        if fine.lines().any(|l| l.starts_with(key)) {
            fine = replace_lines(&fine, key, &format!("{key} = true"));
        } else if fine.contains("[output]") {
            fine = fine.replacen("[output]", &format!("[output]\n{key} = true"), 1);
        } else {
            fine += &format!("[output]\n{key} = true\n");
        }
    }
    let (a, rows_a) = final_state(&dir, "coarse", &coarse);
    let (b, rows_b) = final_state(&dir, "fine", &fine);
    println!("{name}: {rows_a} and {rows_b} output rows, final states of {} and {} bytes", a.len(), b.len());
    assert!(rows_b > 2 * rows_a, "{name}: the finer run wrote {rows_b} rows against {rows_a}");
    assert!(a == b, "{name}: the final state changed with the outputs");
}

/// The paper's column with the automatic step, to 0.06 s (its landings
/// and bounces) at outputs every 1e-3 s and every 3.3e-4 s, the second
/// also writing positions and contacts: the same final state to the byte.
/// Landing every step on an output time moved a landing by 4.4 us and the
/// state at 0.06 s by 4.7e-8 m.
#[test]
fn the_column_s_final_state_does_not_depend_on_its_outputs() {
    assert_output_invariant("column", 0.06, 1.0e-3, &[]);
}

/// The cohesive bed (Hertz–Mindlin, EPSD rolling, DMT adhesion, damped
/// contacts, automatic step) for 0.1 s of pouring, outputs every 0.01 s and
/// every 3.3e-3 s: the same final state to the byte.
#[test]
fn a_damped_cohesive_bed_s_final_state_does_not_depend_on_its_outputs() {
    assert_output_invariant("cohesive_bed", 0.1, 0.01, &[]);
}

/// `cake_growth.toml` (coupled, with the feed) for 0.1 s at outputs every
/// 0.025 s and every 8.3e-3 s, the second without `fields.nc`: the same
/// final state to the byte (the automatic fluid step no longer takes the
/// output interval as a limit, and the particle steps land only on fluid
/// steps and feed insertions).
#[test]
fn the_growing_cake_s_final_state_does_not_depend_on_its_outputs() {
    assert_output_invariant("cake_growth", 0.1, 0.025, &[("fields", "fields = false".to_string())]);
}

/// Every bit of the state the next step reads, of the simulation stepped
/// to `end` (s) with `advance_past` at outputs every `interval` (s), each
/// output read through `with_synchronised`: time, steps, centres (both
/// parts), velocities and spins.
fn stepped_state(text: &str, end: f64, interval: f64) -> Vec<u64> {
    let mut sim = crate::common::simulation(text);
    let mut k = 1;
    loop {
        let target = (k as f64 * interval).min(end);
        sim.advance_past(target, end).expect("stable");
        let kinetic = sim.with_synchronised(|sim| sedem::diagnostics::measure(sim).kinetic);
        assert!(kinetic.is_finite());
        if target >= end {
            break;
        }
        k += 1;
    }
    sim.synchronise();
    let p = sim.particles();
    let vectors = [&p.position, &p.position_low, &p.velocity, &p.angular_velocity];
    let mut bits = vec![sim.time().to_bits(), sim.steps()];
    bits.extend(vectors.iter().flat_map(|v| v.iter().flat_map(|x| x.iter().map(|c| c.to_bits()))));
    bits
}

/// The cohesive bed (spins, rolling springs, adhesion) to 0.05 s, in the
/// process, at outputs every 7.7 ms and every 1 ms: every bit of the
/// centres (both parts of the compensated sum), velocities and spins is
/// the same, as are the time and the number of steps. `final_state.csv`
/// prints 16 digits; this compares the numbers themselves.
#[test]
fn looking_at_the_state_changes_no_bit_of_it() {
    let text = shipped_case("cohesive_bed", &[("end_time", "end_time = 5.0e-2".to_string())]);
    let (a, b) = (stepped_state(&text, 0.05, 7.7e-3), stepped_state(&text, 0.05, 1.0e-3));
    println!("{} numbers compared", a.len());
    assert!(a.len() > 1000);
    assert!(a == b, "the state changed with the output times");
}
