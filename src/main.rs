//! The `sedem` command line.
//!
//! Exit codes: 0 success, 1 a verification outside tolerance, 2 bad input
//! (case file, options, output folder), 3 a simulation that blew up, 130 a
//! run interrupted by Ctrl-C (its files closed and complete).

use clap::{Parser, Subcommand};
use sedem::case::{Case, Override};
use sedem::checkpoint::Checkpoint;
use sedem::ranks::Comm;
use sedem::run::{self, RunError, RunSettings};
use sedem::simulation::{RunOptions, Simulation};
use sedem::sweep::{self, Axis, SweepSettings};
use sedem::verify::column;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

#[derive(Parser)]
#[command(name = "sedem", version, about = "DEM sedimentation and filtration, verified against exact answers")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a case: outputs go to a folder named after the case.
    Run {
        /// The case file (TOML).
        case: PathBuf,
        /// Output folder (default: out/<case name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace a previous run's outputs in the folder (with --resume:
        /// resume although the case changed).
        #[arg(long)]
        force: bool,
        /// Continue the run in the output folder from its newest checkpoint;
        /// the case may differ only in a later `run.end_time`.
        #[arg(long)]
        resume: bool,
        /// Decoupled mode: fluid at rest, pure Stokes drag (the paper's model),
        /// whatever `fluid.coupling` says.
        #[arg(long, conflicts_with = "resume")]
        no_coupling: bool,
        /// Fixed time step in s, overriding the case.
        #[arg(long, conflicts_with = "resume")]
        dt: Option<f64>,
        /// A case key over the file, by its dotted path (repeatable), e.g.
        /// `--set fluid.viscosity=2e-3 --set material[0].modulus=1e9`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[command(flatten)]
        common: CommonFlags,
    },
    /// Run a case over a grid of values: each `--set KEY=V1,V2,...` is an
    /// axis; every combination runs in its own folder, and `sweep.csv`
    /// gathers the values and each run's figures.
    Sweep {
        /// The case file (TOML).
        case: PathBuf,
        /// A swept key and its values (repeatable; the first axis slowest).
        #[arg(long = "set", value_name = "KEY=V1,V2,...", required = true)]
        set: Vec<String>,
        /// The sweep's folder (default: out/<case name>_sweep).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace earlier runs' files in the variants' folders.
        #[arg(long)]
        force: bool,
        /// Runs at once (the worker threads are shared among them).
        #[arg(short = 'j', long, default_value_t = 1)]
        jobs: usize,
        /// Worker threads in all (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
    },
    /// Continue the run in a folder from its newest checkpoint, to the end
    /// time it was running to.
    Resume {
        /// The run's output folder.
        dir: PathBuf,
        #[command(flatten)]
        common: CommonFlags,
    },
    /// Validate a case and print its derived figures.
    Check {
        /// The case file (TOML).
        case: PathBuf,
        /// A case key over the file, as for `run`.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
    },
    /// Run a verification against exact answers.
    Verify {
        #[command(subcommand)]
        which: Verification,
    },
}

#[derive(Subcommand)]
enum Verification {
    /// The seed paper's ten-particle column, and the inviscid bounce.
    Column {
        /// Fixed time step in s (default: automatic).
        #[arg(long)]
        dt: Option<f64>,
        /// Run a range of steps and print wall time against error.
        #[arg(long)]
        sweep: bool,
    },
    /// One sphere settling on the coupled grid against Stokes' law, for
    /// cells of 3, 4 and 6 diameters (with the error and cost of each).
    Stokes,
    /// Suspensions at solid fractions 0.05-0.3 against Richardson-Zaki,
    /// with Di Felice's and with plain Stokes drag.
    Hindered,
    /// A fixed bed under imposed flow against Carman-Kozeny.
    Bed,
    /// Liquid-fluidised beds' expansion against Richardson-Zaki (Re_t = 0.1)
    /// and Garside-Al-Dibouni (Re_t = 12, at two fluid steps).
    Fluidised,
    /// Every check of the five above, a table per verification; with
    /// `--markdown`, the page docs/verification.md: one table with a row per
    /// check, its reference's source, and the command and suite test that
    /// reproduce it.
    All {
        /// Print the markdown page (progress goes to stderr).
        #[arg(long)]
        markdown: bool,
    },
}

/// Flags of `run` and `resume`.
#[derive(clap::Args)]
struct CommonFlags {
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// Also write a checkpoint every this many minutes of wall time.
    #[arg(long, value_name = "MINUTES")]
    checkpoint_wall: Option<f64>,
}

/// Sets `flag` on Ctrl-C or SIGTERM, saying `what` happens next; a second
/// one exits at once (code 130).
fn on_interrupt(flag: &Arc<AtomicBool>, what: &'static str) {
    let flag = flag.clone();
    if let Err(e) = ctrlc::set_handler(move || {
        eprintln!("\ninterrupted: {what} (Ctrl-C again to kill at once)");
        if flag.swap(true, Ordering::Relaxed) {
            std::process::exit(130);
        }
    }) {
        eprintln!("warning: no Ctrl-C handler ({e}); an interrupt kills the run at once");
    }
}

/// Particles below which the rayon pool costs more than it saves.
const PARALLEL_THRESHOLD: usize = 4096;

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Run { case, out, force, resume, no_coupling, dt, set, common } => {
            let case = match load_with(&case, &set) {
                Ok(c) => c,
                Err(code) => return code,
            };
            let dir = out.unwrap_or_else(|| PathBuf::from("out").join(&case.name));
            let particles = case.estimated_particles();
            let what = if resume {
                match newest_checkpoint(&dir) {
                    Ok(checkpoint) => What::Resume(checkpoint, Some(case)),
                    Err(code) => return code,
                }
            } else {
                What::Run(case)
            };
            run_command(what, RunFlags { dir, force, dt, no_coupling, particles, common })
        }
        Command::Resume { dir, common } => {
            let checkpoint = match newest_checkpoint(&dir) {
                Ok(c) => c,
                Err(code) => return code,
            };
            let particles = checkpoint.case().map_or(0, |case| case.estimated_particles());
            let flags = RunFlags { dir, force: false, dt: None, no_coupling: false, particles, common };
            run_command(What::Resume(checkpoint, None), flags)
        }
        Command::Check { case, set } => check_command(case, &set),
        Command::Sweep { case, set, out, force, jobs, threads } => sweep_command(case, &set, out, force, jobs, threads),
        Command::Verify { which: Verification::Column { dt, sweep } } => verify_column(dt, sweep),
        Command::Verify { which: Verification::All { markdown } } => verify_all(markdown),
        Command::Verify { which } => verify_coupled(which),
    }
}

/// The case file at `path` with the `--set` overrides `set` (exit code 2
/// on any error).
fn load_with(path: &std::path::Path, set: &[String]) -> Result<Case, ExitCode> {
    let overrides: Result<Vec<Override>, _> = set.iter().map(|s| Override::parse(s)).collect();
    Case::load(path).and_then(|case| case.with_overrides(&overrides?)).map_err(|e| {
        eprintln!("{e}");
        ExitCode::from(2)
    })
}

fn sweep_command(
    path: PathBuf,
    set: &[String],
    out: Option<PathBuf>,
    force: bool,
    jobs: usize,
    threads: Option<usize>,
) -> ExitCode {
    let case = match load_with(&path, &[]) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let axes: Result<Vec<Axis>, _> = set.iter().map(|s| Axis::parse(s)).collect();
    let axes = match axes {
        Ok(a) => a,
        Err(e) => {
            eprintln!("{e}");
            return ExitCode::from(2);
        }
    };
    let settings = SweepSettings {
        out_dir: out.unwrap_or_else(|| PathBuf::from("out").join(format!("{}_sweep", case.name))),
        force,
        jobs: jobs.max(1),
        threads: threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
        parallel_threshold: PARALLEL_THRESHOLD,
        interrupt: Arc::new(AtomicBool::new(false)),
    };
    on_interrupt(&settings.interrupt, "the runs going stop at their next output; no new one starts");
    match sweep::sweep(&case, &axes, &settings) {
        Ok(report) => {
            println!(
                "{}: {} runs, {} failed; table in {}",
                case.name,
                report.runs,
                report.failed,
                settings.out_dir.join("sweep.csv").display()
            );
            if report.interrupted {
                ExitCode::from(130)
            } else if report.failed > 0 {
                ExitCode::from(3)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(2)
        }
    }
}

/// What `run_command` does: run a case anew, or resume a run (with the case
/// file given on the command line, if any).
enum What {
    Run(Case),
    Resume(Box<Checkpoint>, Option<Case>),
}

/// The newest valid checkpoint in the run folder `dir` (exit code 2 if none).
fn newest_checkpoint(dir: &std::path::Path) -> Result<Box<Checkpoint>, ExitCode> {
    Checkpoint::newest(dir).map(Box::new).map_err(|e| {
        eprintln!("{e}");
        ExitCode::from(2)
    })
}

/// Command-line settings of `sedem run` and `sedem resume`.
struct RunFlags {
    dir: PathBuf,
    force: bool,
    dt: Option<f64>,
    no_coupling: bool,
    /// Particles at the start (the thread pool pays off from
    /// [`PARALLEL_THRESHOLD`]).
    particles: usize,
    common: CommonFlags,
}

/// Whether this process was started by `mpirun` (Open MPI, or a PMI
/// launcher): only then is MPI initialised, so a plain `sedem run` is the
/// serial program.
fn launched_by_mpirun() -> bool {
    ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK"].iter().any(|v| std::env::var_os(v).is_some())
}

/// Ranks of this run that share this machine (1 without mpirun).
fn ranks_on_this_machine() -> usize {
    std::env::var("OMPI_COMM_WORLD_LOCAL_SIZE").ok().and_then(|v| v.parse().ok()).unwrap_or(1).max(1)
}

/// Initialises MPI if this process was started by mpirun (None otherwise),
/// so that a rank that panics stops them all.
fn start_mpi() -> Result<Option<mpi::environment::Universe>, ExitCode> {
    if !launched_by_mpirun() {
        return Ok(None);
    }
    let Some((universe, _)) = mpi::initialize_with_threading(mpi::Threading::Serialized) else {
        eprintln!("MPI could not be initialised");
        return Err(ExitCode::from(2));
    };
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        default_hook(info);
        mpi::traits::Communicator::abort(&mpi::topology::SimpleCommunicator::world(), 101);
    }));
    Ok(Some(universe))
}

fn run_command(what: What, flags: RunFlags) -> ExitCode {
    let RunFlags { dir, force, dt, no_coupling, particles, common } = flags;
    // MPI stays up until this returns.
    let universe = match start_mpi() {
        Ok(u) => u,
        Err(code) => return code,
    };
    let comm = universe.as_ref().map_or_else(Comm::serial, Comm::world);
    let root = comm.is_root();
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = common.threads.unwrap_or((cores / ranks_on_this_machine()).max(1));
    let pool = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("cannot start {threads} worker threads: {e}");
            return ExitCode::from(2);
        }
    };
    let checkpoint_wall = match common.checkpoint_wall.map(|m| (m, Duration::try_from_secs_f64(60.0 * m))) {
        Some((m, Ok(wall))) if m > 0.0 => Some(wall),
        Some((m, _)) => {
            eprintln!("--checkpoint-wall must be a positive number of minutes (below 1e17), got {m}");
            return ExitCode::from(2);
        }
        None => None,
    };
    let settings = RunSettings {
        out_dir: dir,
        force,
        options: RunOptions { time_step: dt, parallel: threads > 1 && particles >= PARALLEL_THRESHOLD, no_coupling },
        progress: !common.quiet && root,
        interrupt: Arc::new(AtomicBool::new(false)),
        checkpoint_wall,
    };
    on_interrupt(&settings.interrupt, "stopping at the next output time with a checkpoint");
    let (name, result) = match &what {
        What::Run(case) => (case.name.clone(), pool.install(|| run::run_on(case, &settings, comm))),
        What::Resume(checkpoint, case) => {
            let resumed = pool.install(|| run::resume_on(checkpoint, case.as_ref(), &settings, comm));
            (settings.out_dir.display().to_string(), resumed)
        }
    };
    if !root {
        // Every rank ends alike; rank 0 says how.
        return match result {
            Ok(_) => ExitCode::SUCCESS,
            Err(RunError::Interrupted(_)) => ExitCode::from(130),
            Err(RunError::Blowup(..)) => ExitCode::from(3),
            Err(_) => ExitCode::from(2),
        };
    }
    match result {
        Ok(report) => {
            if let Some(t) = report.resumed_at {
                println!("resumed at t = {t:.6e} s from the newest checkpoint in {}", settings.out_dir.display());
            }
            println!(
                "{}: {} steps in {:.2} s ({:.3e} steps/s); max overlap h/d = {:.3e}; outputs in {}",
                name,
                report.steps,
                report.wall.as_secs_f64(),
                report.steps as f64 / report.wall.as_secs_f64().max(1e-9),
                report.last.max_overlap,
                settings.out_dir.display()
            );
            if let Some(layer) = report.layer {
                println!("{}", layer.summary_line());
            }
            ExitCode::SUCCESS
        }
        Err(e @ RunError::Interrupted(_)) => {
            eprintln!(
                "{e}; outputs up to then are complete in {0}; continue with `sedem resume {0}`",
                settings.out_dir.display()
            );
            ExitCode::from(130)
        }
        Err(e @ (RunError::Case(_) | RunError::Output(_) | RunError::Checkpoint(_))) => {
            eprintln!("{e}");
            if let (RunError::Case(_), What::Run(case)) = (&e, &what)
                && !case.overrides.is_empty()
            {
                eprintln!("  (the case with --set {})", case.overrides.join(" --set "));
            }
            ExitCode::from(2)
        }
        Err(e @ RunError::Blowup(_, good)) => {
            eprintln!("{e}\noutputs up to the failure are in {}", settings.out_dir.display());
            if let Some(t) = good {
                eprintln!(
                    "the state at t = {t:.6e} s, the last output before the failure, is the newest checkpoint: \
                     change the case (a smaller run.time_step, a stiffer material.modulus) and continue from it \
                     with `sedem run CASE --out {} --resume --force`",
                    settings.out_dir.display()
                );
            }
            ExitCode::from(3)
        }
    }
}

fn check_command(path: PathBuf, set: &[String]) -> ExitCode {
    let case = match load_with(&path, set) {
        Ok(c) => c,
        Err(code) => return code,
    };
    // The start as `sedem run` builds it, on all cores.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let options =
        RunOptions { parallel: threads > 1 && case.estimated_particles() >= PARALLEL_THRESHOLD, ..Default::default() };
    let clock = std::time::Instant::now();
    let built = match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        Ok(pool) => pool.install(|| Simulation::new(&case, options)),
        Err(_) => Simulation::new(&case, RunOptions::default()),
    };
    let start_up = clock.elapsed().as_secs_f64();
    let sim = match built {
        Ok(s) => s,
        Err(e) => {
            eprintln!("{e}");
            if !case.overrides.is_empty() {
                eprintln!("  (the case with --set {})", case.overrides.join(" --set "));
            }
            return ExitCode::from(2);
        }
    };
    let f = sim.figures();
    let end = case.file.run.end_time;
    let steps = end / f.step;
    println!("case `{}` is valid", case.name);
    println!("  particles              {}", f.particles);
    println!("  start-up               {start_up:.2} s (placement, start-up checks, first neighbour list and forces)");
    println!("  centres                {}", f.centres.reason);
    println!("  mass                   {:.4e} .. {:.4e} kg", f.mass_range.0, f.mass_range.1);
    println!("  Stokes relaxation time {:.4e} .. {:.4e} s", f.relaxation_range.0, f.relaxation_range.1);
    println!("  expected impact speed  {:.4e} m/s ({})", f.impact_speed.0, f.impact_speed.1);
    println!(
        "  Hertz collision time   {:.4e} s, stiffest contact (pairs closing at twice that speed)",
        f.collision_time
    );
    if f.adhesive_collision_time.is_finite() {
        println!(
            "  adhesive collision     {:.4e} s at that speed, drawn in by the adhesion",
            f.adhesive_collision_time
        );
    }
    println!("  fastest contact mode   {:.4} x the normal one (tangential, rolling)", f.mode_factor);
    println!(
        "  stable fixed step      < {:.4e} s (a quarter of the shorter collision time over the mode factor)",
        f.stable_step
    );
    println!("  time step              {:.4e} s: {}", f.step, f.step_reason);
    println!("  contact model          {}", sim.contact().describe());
    println!(
        "  expected cost          at most {:.3e} steps, {:.3e} particle-steps to t = {end} s \
         (auto steps are longer while no contact is near)",
        steps,
        steps * f.particles as f64
    );
    match sim.fluid() {
        None => {
            println!("  fluid                  at rest (decoupled: the paper's pure-Stokes model)");
            print_reynolds(f, None);
        }
        Some(fluid) => {
            let g = &fluid.grid;
            let d_max = 2.0 * sim.particles().radius.iter().fold(0.0f64, |m, &r| m.max(r));
            println!(
                "  fluid grid             {} x {} x {} cells of {:.3e} x {:.3e} x {:.3e} m ({:.2} largest diameters)",
                g.cells[0],
                g.cells[1],
                g.cells[2],
                g.spacing.x,
                g.spacing.y,
                g.spacing.z,
                g.spacing.min() / d_max
            );
            println!("  fluid step             {:.4e} s: {}", fluid.settings.time_step, fluid.step_reason);
            println!(
                "  DEM sub-steps          ~{:.0} per fluid step at the starting step",
                fluid.settings.time_step / f.step
            );
            println!(
                "  drag                   Stokes x {} correction ({}){}; viscous term implicit, no CFL limit \
                 without inertia",
                fluid.settings.drag.name(),
                if fluid.settings.drag.is_stokes_limit() { "creeping-flow form" } else { "with finite-Re terms" },
                if fluid.self_mobility.is_some() { ", self-induced velocity removed" } else { "" }
            );
            match fluid.settings.inflow_pressure {
                Some(dp) => println!(
                    "  inflow                 held at {dp:.4e} Pa (constant pressure), starting at the clean \
                     medium's {:.4e} m/s",
                    fluid.inflow_speed()
                ),
                None if fluid.inflow_speed() > 0.0 => {
                    println!("  inflow                 {:.4e} m/s (constant rate)", fluid.inflow_speed())
                }
                None => {}
            }
            print_reynolds(f, Some((fluid.settings.drag, fluid.settings.inertia)));
            for w in &fluid.warnings {
                println!("  warning: {w}");
            }
        }
    }
    if let Some(feed) = sim.feed() {
        println!(
            "  feed                   {:.4e} m^3/s of solid at the starting inflow, entering at {:.4e} m/s, inserted \
             every {:.4e} s{}",
            feed.rate,
            -feed.entry_velocity.z,
            feed.interval,
            if feed.until.is_finite() { format!(" until {:.4e} s", feed.until) } else { String::new() }
        );
    }
    ExitCode::SUCCESS
}

/// The particle Reynolds numbers of `sedem check`, per material, and the
/// warnings about the drag law and fluid model they call for (`coupled`:
/// the coupled fluid's law and inertia).
fn print_reynolds(f: &sedem::simulation::CaseFigures, coupled: Option<(sedem::case::DragLaw, bool)>) {
    for r in &f.reynolds {
        let bed = if r.bed.1 > 0.0 {
            format!(", {:.3e} .. {:.3e} held in a bed crossed by the inflow", r.bed.0, r.bed.1)
        } else {
            String::new()
        };
        println!(
            "  Reynolds number        {} (d {:.3e} .. {:.3e} m): rho d eps |u - v| / mu {:.3e} .. {:.3e} settling \
             alone{bed}",
            r.material, r.diameters.0, r.diameters.1, r.settling.0, r.settling.1
        );
    }
    for w in f.reynolds_warnings(coupled) {
        println!("  warning: {w}");
    }
}

fn verify_coupled(which: Verification) -> ExitCode {
    use sedem::verify::coupling;
    let pool = rayon::ThreadPoolBuilder::new().build();
    let run = || -> Result<bool, sedem::simulation::Blowup> {
        match which {
            Verification::Stokes => {
                let (table, speed) = coupling::stokes_table()?;
                println!("{table}\n{speed}");
                Ok(table.passes())
            }
            Verification::Hindered => {
                let (table, exponent) = coupling::hindered_table("di_felice", true)?;
                println!("{table}fitted exponent n = {exponent:.2} (Richardson-Zaki: 4.65)\n");
                let (stokes, plain) = coupling::hindered_table("stokes", true)?;
                println!("{stokes}fitted exponent n = {plain:.2} with plain Stokes drag (model A: 2, docs/model.md)");
                Ok(table.passes() && stokes.passes())
            }
            Verification::Bed => {
                let (check, _) = coupling::fixed_bed(true)?;
                let table =
                    sedem::verify::Table { title: "Fixed bed against Carman-Kozeny".into(), checks: vec![check] };
                println!("{table}");
                Ok(table.passes())
            }
            Verification::Fluidised => {
                let (table, run) = coupling::fluidised_table(true)?;
                println!(
                    "{table}fluid step {:.3e} s, mean porosity of the middle {:.4}, {:.1} s\n",
                    run.fluid_step,
                    run.porosity,
                    run.wall.as_secs_f64()
                );
                let (finite, runs) = coupling::finite_reynolds_fluidised_table(true)?;
                println!("{finite}");
                for run in &runs {
                    println!(
                        "fluid step {:.3e} s (r = {:.2}): mean porosity of the middle {:.4}, {:.1} s",
                        run.fluid_step,
                        run.relaxations,
                        run.porosity,
                        run.wall.as_secs_f64()
                    );
                }
                Ok(table.passes() && finite.passes())
            }
            Verification::Column { .. } => unreachable!("handled by verify_column"),
            Verification::All { .. } => unreachable!("handled by verify_all"),
        }
    };
    let outcome = match pool {
        Ok(pool) => pool.install(run),
        Err(e) => {
            eprintln!("cannot start the worker threads: {e}");
            return ExitCode::from(2);
        }
    };
    match outcome {
        Ok(ok) => verdict(ok),
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(3)
        }
    }
}

/// Prints a verification that could not run and gives its exit code.
fn report(e: column::VerifyError) -> ExitCode {
    eprintln!("{e}");
    ExitCode::from(match e {
        column::VerifyError::Case(_) => 2,
        column::VerifyError::Blowup(_) => 3,
    })
}

/// The outcome of a verification whose checks ran: 0 if all pass, else 1.
fn verdict(ok: bool) -> ExitCode {
    if ok {
        println!("all checks pass");
        ExitCode::SUCCESS
    } else {
        println!("some checks FAIL");
        ExitCode::from(1)
    }
}

fn verify_all(markdown: bool) -> ExitCode {
    use sedem::verify::page::{self, Group};
    use sedem::verify::{Check, Table};
    let pool = match rayon::ThreadPoolBuilder::new().build() {
        Ok(pool) => pool,
        Err(e) => {
            eprintln!("cannot start the worker threads: {e}");
            return ExitCode::from(2);
        }
    };
    let mut results = Vec::new();
    for (k, group) in Group::ALL.into_iter().enumerate() {
        if markdown {
            eprintln!("[{}/{}] {}", k + 1, Group::ALL.len(), group.title());
        }
        match pool.install(|| group.run()) {
            Ok(checks) => {
                if !markdown {
                    println!("{}", Table { title: group.title().into(), checks: checks.clone() });
                }
                results.push((group, checks));
            }
            Err(e) => return report(e),
        }
    }
    let ok = results.iter().all(|(_, checks)| checks.iter().all(Check::passes));
    if markdown {
        print!("{}", page::markdown(&results));
        return if ok { ExitCode::SUCCESS } else { ExitCode::from(1) };
    }
    verdict(ok)
}

fn verify_column(dt: Option<f64>, sweep: bool) -> ExitCode {
    if sweep {
        println!(
            "{:>10} {:>12} {:>10} {:>22} {:>22}",
            "step", "steps", "wall [s]", "max rel.err h (t=1s)", "rel.err landing 0"
        );
        for dt in [None, Some(1e-7), Some(5e-8), Some(2e-8), Some(1e-8)] {
            match column::run_column(dt) {
                Ok(r) => println!(
                    "{:>10} {:>12} {:>10.3} {:>22.3e} {:>22.3e}",
                    dt.map_or("auto".into(), |d| format!("{d:e}")),
                    r.steps,
                    r.wall.as_secs_f64(),
                    r.max_overlap_error,
                    r.first_landing_error
                ),
                Err(e) => return report(e),
            }
        }
        return ExitCode::SUCCESS;
    }
    let mut ok = true;
    // Under mpirun the column runs on every rank; rank 0 reports.
    let universe = match start_mpi() {
        Ok(u) => u,
        Err(code) => return code,
    };
    let comm = universe.as_ref().map_or_else(Comm::serial, Comm::world);
    let root = comm.is_root();
    match column::run_column_on(dt, comm) {
        Ok(Some(r)) => {
            println!("{}", r.table);
            println!("wall time {:.3} s\n", r.wall.as_secs_f64());
            ok &= r.table.passes();
        }
        Ok(None) => {}
        Err(e) => return if root { report(e) } else { ExitCode::FAILURE },
    }
    if !root {
        return ExitCode::SUCCESS;
    }
    match column::bounce_table(column::BOUNCES) {
        Ok(t) => {
            println!("{t}");
            ok &= t.passes();
        }
        Err(e) => return report(e),
    }
    verdict(ok)
}
