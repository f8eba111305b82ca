//! `sedem sweep`: a case run over a grid of `--set` values, each variant in
//! its own folder, with `sweep.csv` holding the values and each run's
//! summary figures.

use crate::case::{Case, CaseError, Override};
use crate::run::{self, RunError, RunReport, RunSettings};
use crate::simulation::{RunOptions, Simulation};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// One swept key and its values.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    /// Dotted key.
    pub key: String,
    /// The values, as written.
    pub values: Vec<String>,
}

impl Axis {
    /// Reads `KEY=V1,V2,...`; commas inside brackets, braces or quotes
    /// belong to a value (`gravity=[0,0,-9.81],[0,0,-1]`).
    pub fn parse(text: &str) -> Result<Axis, CaseError> {
        let first = Override::parse(text)?;
        let mut values = Vec::new();
        let (mut depth, mut quoted, mut current) = (0i32, false, String::new());
        for c in first.value.chars() {
            match c {
                '"' => quoted = !quoted,
                '[' | '{' if !quoted => depth += 1,
                ']' | '}' if !quoted => depth -= 1,
                ',' if !quoted && depth == 0 => {
                    values.push(std::mem::take(&mut current).trim().to_string());
                    continue;
                }
                _ => {}
            }
            current.push(c);
        }
        values.push(current.trim().to_string());
        if values.iter().any(String::is_empty) {
            return Err(CaseError::new(
                format!("--set {}", first.key),
                "an empty value in the list",
                "write KEY=V1,V2",
            ));
        }
        Ok(Axis { key: first.key, values })
    }
}

/// One variant of a sweep: its overrides and its validated case.
struct Variant {
    overrides: Vec<Override>,
    case: Case,
}

/// How a variant's run ended, for `sweep.csv`.
struct Outcome {
    status: &'static str,
    report: Option<RunReport>,
    wall: f64,
    message: String,
}

/// The variants of `axes` over `case`, the first axis slowest, each
/// validated (the first that is not is the error).
fn variants(case: &Case, axes: &[Axis]) -> Result<Vec<Variant>, CaseError> {
    let mut grid: Vec<Vec<Override>> = vec![Vec::new()];
    for axis in axes {
        grid = grid
            .into_iter()
            .flat_map(|prefix| {
                axis.values.iter().map(move |v| {
                    let mut next = prefix.clone();
                    next.push(Override { key: axis.key.clone(), value: v.clone() });
                    next
                })
            })
            .collect();
    }
    grid.into_iter().map(|overrides| Ok(Variant { case: case.with_overrides(&overrides)?, overrides })).collect()
}

/// How to run a sweep.
#[derive(Debug, Clone)]
pub struct SweepSettings {
    /// The sweep's folder: `run_NNN/` per variant and `sweep.csv`.
    pub out_dir: PathBuf,
    /// Replace earlier runs' files in the variants' folders.
    pub force: bool,
    /// Runs at once.
    pub jobs: usize,
    /// Worker threads in all (shared among the runs at once).
    pub threads: usize,
    /// Particles from which a run uses the thread pool.
    pub parallel_threshold: usize,
    /// Set by Ctrl-C: the runs going stop at their next output, no new one
    /// starts.
    pub interrupt: Arc<std::sync::atomic::AtomicBool>,
}

/// What a sweep did: the variants, how many failed, whether it was
/// interrupted.
#[derive(Debug, Clone, Copy)]
pub struct SweepReport {
    /// Variants in the grid.
    pub runs: usize,
    /// Runs that failed (blew up, or bad output).
    pub failed: usize,
    /// Whether Ctrl-C stopped it.
    pub interrupted: bool,
}

/// Runs every variant of `axes` over `case` and writes `sweep.csv`. Every
/// variant is validated, and its start built, before the first runs; an
/// earlier sweep's table in the folder is kept unless `force`.
pub fn sweep(case: &Case, axes: &[Axis], settings: &SweepSettings) -> Result<SweepReport, CaseError> {
    let table = settings.out_dir.join("sweep.csv");
    if table.exists() && !settings.force {
        return Err(CaseError::new(
            table.display().to_string(),
            "an earlier sweep's table is there",
            "pass --out with another folder, or --force to replace that sweep's runs",
        ));
    }
    let variants = variants(case, axes)?;
    for variant in &variants {
        if let Err(e) = Simulation::new(&variant.case, RunOptions::default()) {
            let values: Vec<String> = variant.overrides.iter().map(Override::to_string).collect();
            return Err(CaseError::new(format!("{} (with --set {})", e.key, values.join(" --set ")), e.problem, e.fix));
        }
    }
    let count = variants.len();
    let next = AtomicUsize::new(0);
    let outcomes: Mutex<Vec<Option<Outcome>>> = Mutex::new((0..count).map(|_| None).collect());
    let jobs = settings.jobs.clamp(1, count.max(1));
    let threads = (settings.threads / jobs).max(1);
    let folder = |k: usize| settings.out_dir.join(format!("run_{k:03}"));
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= count || settings.interrupt.load(Ordering::Relaxed) {
                        return;
                    }
                    let variant = &variants[k];
                    let outcome = run_variant(variant, &folder(k), threads, settings);
                    let values: Vec<String> = variant.overrides.iter().map(Override::to_string).collect();
                    eprintln!(
                        "[{}/{count}] {}: {} in {:.1} s{}",
                        k + 1,
                        values.join(" "),
                        outcome.status,
                        outcome.wall,
                        if outcome.message.is_empty() { String::new() } else { format!(" ({})", outcome.message) }
                    );
                    if let Ok(mut all) = outcomes.lock() {
                        all[k] = Some(outcome);
                    }
                }
            });
        }
    });
    let outcomes = outcomes.into_inner().unwrap_or_default();
    write_table(&settings.out_dir, axes, &variants, &outcomes, &folder)?;
    let failed = outcomes.iter().flatten().filter(|o| o.status == "failed").count();
    Ok(SweepReport { runs: count, failed, interrupted: settings.interrupt.load(Ordering::Relaxed) })
}

fn run_variant(variant: &Variant, dir: &Path, threads: usize, settings: &SweepSettings) -> Outcome {
    let clock = Instant::now();
    let particles = variant.case.estimated_particles();
    let run_settings = RunSettings {
        out_dir: dir.to_path_buf(),
        force: settings.force,
        options: RunOptions { parallel: threads > 1 && particles >= settings.parallel_threshold, ..Default::default() },
        progress: false,
        interrupt: settings.interrupt.clone(),
        checkpoint_wall: None,
    };
    let result = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| e.to_string())
        .map(|pool| pool.install(|| run::run(&variant.case, &run_settings)));
    let wall = clock.elapsed().as_secs_f64();
    match result {
        Ok(Ok(report)) => Outcome { status: "finished", report: Some(report), wall, message: String::new() },
        Ok(Err(RunError::Interrupted(_))) => {
            Outcome { status: "interrupted", report: None, wall, message: String::new() }
        }
        Ok(Err(e)) => Outcome { status: "failed", report: None, wall, message: e.to_string().replace('\n', " ") },
        Err(e) => Outcome { status: "failed", report: None, wall, message: e },
    }
}

/// Quotes a CSV field when it holds a comma, a quote or a line break.
fn csv_field(text: &str) -> String {
    if text.contains([',', '"', '\n']) { format!("\"{}\"", text.replace('"', "\"\"")) } else { text.to_string() }
}

fn write_table(
    dir: &Path,
    axes: &[Axis],
    variants: &[Variant],
    outcomes: &[Option<Outcome>],
    folder: &dyn Fn(usize) -> PathBuf,
) -> Result<(), CaseError> {
    let path = dir.join("sweep.csv");
    let fail = |e: std::io::Error| {
        CaseError::new(path.display().to_string(), format!("cannot write: {e}"), "check the folder")
    };
    std::fs::create_dir_all(dir).map_err(fail)?;
    let mut out = std::io::BufWriter::new(std::fs::File::create(&path).map_err(fail)?);
    let mut header = vec!["run".to_string(), "folder".to_string()];
    header.extend(axes.iter().map(|a| csv_field(&a.key)));
    header.extend(
        [
            "status",
            "wall_s",
            "steps",
            "particle_steps_per_s",
            "max_overlap_over_d",
            "mean_porosity",
            "pressure_drop_Pa",
            "message",
        ]
        .map(String::from),
    );
    writeln!(out, "{}", header.join(",")).map_err(fail)?;
    for (k, (variant, outcome)) in variants.iter().zip(outcomes).enumerate() {
        let mut row = vec![k.to_string(), csv_field(&folder(k).display().to_string())];
        row.extend(variant.overrides.iter().map(|o| csv_field(&o.value)));
        let number = |v: Option<f64>| v.filter(|x| x.is_finite()).map_or(String::new(), |x| format!("{x:.6e}"));
        match outcome {
            None => row.extend(["not run".to_string()].into_iter().chain(std::iter::repeat_n(String::new(), 7))),
            Some(o) => {
                let report = o.report.as_ref();
                let particles = report.map(|r| r.particles as f64);
                let steps = report.map(|r| r.steps as f64);
                row.push(o.status.to_string());
                row.push(format!("{:.3}", o.wall));
                row.push(report.map_or(String::new(), |r| r.steps.to_string()));
                row.push(number(
                    steps.zip(particles).zip(report).map(|((s, n), r)| s * n / r.wall.as_secs_f64().max(1e-9)),
                ));
                row.push(number(report.map(|r| r.last.max_overlap)));
                let layer = report.and_then(|r| r.layer.as_ref());
                row.push(number(layer.map(|l| l.mean_porosity)));
                row.push(number(layer.map(|l| l.pressure_drop)));
                row.push(csv_field(&o.message));
            }
        }
        writeln!(out, "{}", row.join(",")).map_err(fail)?;
    }
    out.flush().map_err(fail)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axes_split_on_top_level_commas_only() {
        let axis = Axis::parse("gravity=[0,0,-9.81], [0, 0, -1]").expect("an axis");
        assert_eq!(axis.values, ["[0,0,-9.81]", "[0, 0, -1]"]);
        let axis = Axis::parse("fluid.viscosity=1e-3,2e-3,4e-3").expect("an axis");
        assert_eq!((axis.key.as_str(), axis.values.len()), ("fluid.viscosity", 3));
        assert!(Axis::parse("fluid.viscosity=1e-3,,2e-3").is_err());
    }
}
