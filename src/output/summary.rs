//! `summary.json`: what a run cost and how well it kept its invariants.

use super::{OutputError, io_error};
use crate::diagnostics::Snapshot;
use crate::simulation::Simulation;
use serde_json::json;
use std::path::Path;
use std::time::Duration;

/// Writes `summary.json` for a finished (or failed) run.
pub fn write_summary(
    dir: &Path,
    sim: &Simulation,
    last: &Snapshot,
    initial_energy: f64,
    wall: Duration,
    failure: Option<String>,
) -> Result<(), OutputError> {
    let c = &sim.counters;
    let secs = wall.as_secs_f64();
    let stage = |d: Duration| c.scaled(d, sim.steps).as_secs_f64();
    let value = json!({
        "case": sim.name,
        "sedem_version": env!("CARGO_PKG_VERSION"),
        "status": if failure.is_some() { "failed" } else { "finished" },
        "failure": failure,
        "simulated_time_s": sim.time,
        "wall_time_s": secs,
        "steps": sim.steps,
        "steps_per_s": sim.steps as f64 / secs.max(1e-9),
        "particle_steps_per_s": sim.steps as f64 * sim.particles.len() as f64 / secs.max(1e-9),
        "particles": sim.particles.len(),
        "particles_lost": sim.lost,
        "smallest_step_s": sim.smallest_step(),
        "at_rest_since_s": sim.at_rest_since(),
        "mean_step_s": sim.time / sim.steps.max(1) as f64,
        "step_rule": sim.figures.step_reason,
        "contact_model": sim.contact.describe(),
        "neighbor_list_builds": sim.neighbors.builds,
        "max_overlap_over_d": last.max_overlap,
        "contacts": last.contacts.len(),
        "energy_J": {
            "initial_mechanical": initial_energy,
            "final_mechanical": last.mechanical(),
            "kinetic": last.kinetic,
            "elastic": last.elastic,
            "dissipated_by_drag": last.dissipated,
            "drift": last.mechanical() + last.dissipated - initial_energy,
        },
        "floor_force_N": last.wall_force("z_min"),
        "weight_N": last.weight,
        "stage_time_s": {
            "neighbor_search": stage(c.neighbor_search),
            "contact_forces": stage(c.contact_forces),
            "integration": stage(c.integration),
            "output": c.output.as_secs_f64(),
        },
    });
    let path = dir.join("summary.json");
    let text =
        serde_json::to_string_pretty(&value).map_err(|e| OutputError { path: path.clone(), message: e.to_string() })?;
    std::fs::write(&path, text + "\n").map_err(|e| io_error(&path, e))
}
