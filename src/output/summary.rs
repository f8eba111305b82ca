//! `summary.json`: what a run cost and how well it kept its invariants.

use super::{OutputError, io_error};
use crate::diagnostics::Snapshot;
use crate::fluid::Fluid;
use crate::fluid::linsolve::SolveStats;
use crate::layer::LayerDiagnostics;
use crate::ranks::Decomposition;
use crate::simulation::Simulation;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The coupled fluid's part of the summary: grid, steps, solver counts.
fn fluid_summary(fluid: &Fluid) -> serde_json::Value {
    let solver = |stats: &SolveStats| {
        json!({
            "solves": stats.solves,
            "iterations_per_solve": stats.iterations as f64 / stats.solves.max(1) as f64,
            "max_iterations": stats.max_iterations,
            "last_relative_residual": stats.last_residual,
            "worst_relative_residual": stats.worst_residual,
        })
    };
    let [pressure, x, y, z] = fluid.solver_stats();
    let c = &fluid.counters;
    let clamps: serde_json::Map<String, serde_json::Value> = fluid
        .clamps()
        .entries()
        .iter()
        .map(|(name, count, _)| (name.to_string(), json!({"fluid_steps": count.fluid_steps, "times": count.times})))
        .collect();
    json!({
        "cells": fluid.grid.cells,
        "cell_size_m": [fluid.grid.spacing.x, fluid.grid.spacing.y, fluid.grid.spacing.z],
        "time_step_s": fluid.settings.time_step,
        "time_step_rule": fluid.step_reason,
        "steps": fluid.steps,
        "drag_law": fluid.settings.drag.name(),
        "inertia": fluid.settings.inertia,
        "max_speed_m_s": fluid.max_speed(),
        "last_relative_divergence": fluid.last.relative_divergence,
        "pressure_solver": solver(&pressure),
        "momentum_solvers": [solver(&x), solver(&y), solver(&z)],
        "stage_time_s": {
            "porosity": c.porosity.as_secs_f64(),
            "drag_exchange": c.drag.as_secs_f64(),
            "momentum": c.momentum.as_secs_f64(),
            "pressure": c.pressure.as_secs_f64(),
        },
        "warnings": fluid.warnings,
        "clamps": clamps,
    })
}

/// A run on several ranks: the cuts, the balance and the traffic.
fn ranks_summary(r: &Decomposition) -> serde_json::Value {
    let traffic = r.traffic();
    let pair = |v: Option<[f64; 2]>| v.map(|[mean, max]| json!({"mean": mean, "max": max}));
    json!({
        "ranks": r.comm.size(),
        "grid": r.layout.counts,
        "cuts_x_m": r.layout.cuts[0],
        "cuts_y_m": r.layout.cuts[1],
        "cuts_z_m": r.layout.cuts[2],
        "imbalance_max_over_mean": {
            "last": r.imbalance.last,
            "max": r.imbalance.max,
            "mean": r.imbalance.sum / r.imbalance.rebuilds.max(1) as f64,
        },
        "rebalances": r.imbalance.rebalances,
        "messages_per_step": pair(traffic.map(|t| t.messages_per_step)),
        "bytes_per_step": pair(traffic.map(|t| t.bytes_per_step)),
        "allreduces_per_step": traffic.map(|t| t.reductions_per_step),
    })
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// It reached its end time.
    Finished,
    /// It stopped on a failure (the message).
    Failed(String),
    /// The user interrupted it (Ctrl-C).
    Interrupted,
}

/// The last checkpoint a run wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointRecord {
    /// Its file.
    pub path: PathBuf,
    /// Simulated time it holds, s.
    pub time: f64,
    /// Its size, bytes.
    pub bytes: u64,
    /// Wall time it took to write, s.
    pub write_seconds: f64,
}

/// How a run came to its end: the overrides it ran with, where it was
/// resumed, what it checkpointed.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunHistory {
    /// The `--set KEY=VALUE` overrides over the case file.
    pub overrides: Vec<String>,
    /// Each resume: the checkpoint's simulated time (s) and steps.
    pub resumes: Vec<(f64, u64)>,
    /// Checkpoints written since the start (over every resume).
    pub checkpoints_written: u64,
    /// Checkpoints that could not be written (by this process).
    pub checkpoints_failed: u64,
    /// The last of them.
    pub last_checkpoint: Option<CheckpointRecord>,
}

/// Writes `summary.json` for a finished, failed or interrupted run, with
/// the last layer diagnostics when the case measures a layer. `wall` is the
/// run's wall time over all its resumes.
#[allow(clippy::too_many_arguments)]
pub fn write_summary(
    dir: &Path,
    sim: &Simulation,
    last: &Snapshot,
    initial_energy: f64,
    wall: Duration,
    outcome: &Outcome,
    layer: Option<&LayerDiagnostics>,
    history: &RunHistory,
) -> Result<(), OutputError> {
    let (status, failure) = match outcome {
        Outcome::Finished => ("finished", None),
        Outcome::Failed(why) => ("failed", Some(why.as_str())),
        Outcome::Interrupted => ("interrupted", None),
    };
    let layer = layer.map(|d| {
        let map: serde_json::Map<String, serde_json::Value> = LayerDiagnostics::FIELDS
            .iter()
            .zip(d.values())
            .map(|((name, _, _), v)| (name.to_string(), json!(v.is_finite().then_some(v))))
            .collect();
        serde_json::Value::Object(map)
    });
    let c = sim.counters();
    let secs = wall.as_secs_f64();
    let stage = |d: Duration| c.scaled(d, sim.steps()).as_secs_f64();
    let value = json!({
        "case": sim.name(),
        "sedem_version": env!("CARGO_PKG_VERSION"),
        "status": status,
        "failure": failure,
        "simulated_time_s": sim.time(),
        "wall_time_s": secs,
        "steps": sim.steps(),
        "steps_per_s": sim.steps() as f64 / secs.max(1e-9),
        "particle_steps_per_s": sim.steps() as f64 * sim.particles().len() as f64 / secs.max(1e-9),
        "particles": sim.particles().len(),
        "particles_lost": sim.lost(),
        "feed": sim.feed().map(|f| json!({
            "particles_fed": f.fed,
            "fed_volume_m3": f.fed_volume,
            "owed_volume_m3": f.owed_volume(),
        })),
        "smallest_step_s": sim.smallest_step(),
        "at_rest_since_s": sim.at_rest_since(),
        "mean_step_s": sim.time() / sim.steps().max(1) as f64,
        "step_rule": sim.figures().step_reason,
        "contact_model": sim.contact().describe(),
        "neighbor_list_builds": sim.neighbors().builds,
        "max_overlap_over_d": last.max_overlap,
        "contacts": last.contacts.len(),
        "mean_contact_entries_per_step": c.contact_entries as f64 / sim.steps().max(1) as f64,
        "energy_J": {
            "initial_mechanical": initial_energy,
            "final_mechanical": last.mechanical(),
            "kinetic": last.kinetic,
            "elastic": last.elastic,
            "dissipated_by_drag": last.dissipated,
            "dissipated_by_contacts": last.contact_dissipated,
            "drift": last.mechanical() + last.total_dissipated() - initial_energy,
        },
        "floor_force_N": last.wall_force("z_min"),
        "weight_N": last.weight,
        "momentum_N_s": last.momentum,
        "stage_time_s": {
            "neighbor_search": stage(c.neighbor_search),
            "contact_forces": stage(c.contact_forces),
            "integration": stage(c.integration),
            "output": c.output.as_secs_f64(),
            "fluid_coupling": c.fluid_coupling.as_secs_f64(),
        },
        "fluid": sim.fluid().map(fluid_summary),
        "overrides": history.overrides,
        "resumed_from": history.resumes.iter().map(|&(t, steps)| json!({"time_s": t, "steps": steps})).collect::<Vec<_>>(),
        "checkpoints": {
            "written": history.checkpoints_written,
            "failed": history.checkpoints_failed,
            "last": history.last_checkpoint.as_ref().map(|c| json!({
                "file": c.path.display().to_string(),
                "time_s": c.time,
                "bytes": c.bytes,
                "write_time_s": c.write_seconds,
            })),
        },
        "layer": layer,
        "ranks": sim.ranks().map(ranks_summary),
    });
    let path = dir.join("summary.json");
    let text =
        serde_json::to_string_pretty(&value).map_err(|e| OutputError { path: path.clone(), message: e.to_string() })?;
    std::fs::write(&path, text + "\n").map_err(|e| io_error(&path, e))
}
