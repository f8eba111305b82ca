//! Drag at finite Reynolds number: the laws with their finite-Re terms in a
//! coupled fixed bed against their published pressure drops, a lone sphere
//! against Di Felice's single-sphere drag, and the Reynolds numbers and
//! warnings of `sedem check`.

use crate::common::scratch;
use sedem::verify::coupling::{self, D, FLUID_DENSITY, WATER_VISCOSITY};
use std::f64::consts::PI;
use std::path::Path;
use std::process::Command;

/// Superficial Reynolds number rho d U / mu of the finite-Re bed: Ergun's
/// inertial term is 0.45 of the viscous one there (porosity 0.476).
const BED_REYNOLDS: f64 = 20.0;

/// Tolerance of the bed's pressure gradient against each law's published
/// form: the Carman–Kozeny bed of `sedem verify bed` is within 0.2 % (the
/// porosity's interpolation and the screened self-correction), as are these
/// (0.19–0.23 %).
const BED_LAW_TOLERANCE: f64 = 0.01;

/// A coupled fixed bed (simple cubic, porosity 0.476, cells of 4 d) crossed
/// by water at Re = rho d U / mu = 20 has the pressure gradient of the law
/// it is given, as each source writes it, within 1 %:
/// `gidaspow` (its Ergun branch) that of Ergun's equation
/// 150 mu U (1-eps)^2 / (eps^3 d^2) + 1.75 rho U^2 (1-eps) / (eps^3 d);
/// `beetstra` 18 mu (1-eps) F U / (eps d^2) with F Beetstra et al.'s eq. 17
/// (the drag over 3 pi mu d U, U superficial);
/// `di_felice_full` n F_d / eps with Di Felice's F_d = C_d rho pi d^2 U^2
/// eps^-chi / 8 (n particles per volume; model A: eps dp/dz balances n F_d).
/// The Stokes-limit `carman_kozeny` misses Ergun by -17 % here.
#[test]
fn finite_reynolds_bed_has_each_laws_published_pressure_drop() {
    let bed = |law: &str| coupling::finite_reynolds_bed(law, BED_REYNOLDS).expect("stable");
    let re = BED_REYNOLDS;
    let (gradient, eps, speed) = bed("gidaspow");
    let phi = 1.0 - eps;
    let ergun = 150.0 * WATER_VISCOSITY * speed * phi * phi / (eps.powi(3) * D * D)
        + 1.75 * FLUID_DENSITY * speed * speed * phi / (eps.powi(3) * D);
    let error = gradient / ergun - 1.0;
    println!("gidaspow against Ergun at porosity {eps:.4}: {error:+.3e}");
    assert!(error.abs() < BED_LAW_TOLERANCE, "gidaspow against Ergun: {error:+.3e}");

    let (gradient, eps, speed) = bed("beetstra");
    let phi = 1.0 - eps;
    let big_f = 10.0 * phi / (eps * eps)
        + eps * eps * (1.0 + 1.5 * phi.sqrt())
        + 0.413 * re / (24.0 * eps * eps) * (1.0 / eps + 3.0 * phi * eps + 8.4 * re.powf(-0.343))
            / (1.0 + 10f64.powf(3.0 * phi) * re.powf(-(1.0 + 4.0 * phi) / 2.0));
    let beetstra = 18.0 * WATER_VISCOSITY * phi * big_f * speed / (eps * D * D);
    let error = gradient / beetstra - 1.0;
    println!("beetstra against Beetstra et al. (F = {big_f:.4}): {error:+.3e}");
    assert!(error.abs() < BED_LAW_TOLERANCE, "beetstra: {error:+.3e}");

    let (gradient, eps, speed) = bed("di_felice_full");
    let phi = 1.0 - eps;
    let cd = (0.63 + 4.8 / re.sqrt()).powi(2);
    let chi = 3.7 - 0.65 * (-(1.5 - re.log10()).powi(2) / 2.0).exp();
    let force = cd * FLUID_DENSITY * PI * D * D * speed * speed * eps.powf(-chi) / 8.0;
    let di_felice = phi / (PI / 6.0 * D.powi(3)) * force / eps;
    let error = gradient / di_felice - 1.0;
    println!("di_felice_full against Di Felice (C_d = {cd:.4}, chi = {chi:.4}): {error:+.3e}");
    assert!(error.abs() < BED_LAW_TOLERANCE, "di_felice_full: {error:+.3e}");

    let (gradient, eps, speed) = bed("carman_kozeny");
    let stokes_limit = gradient / ergun_of(eps, speed) - 1.0;
    println!("carman_kozeny (Stokes-limit form) against Ergun: {stokes_limit:+.3e}");
    assert!(stokes_limit < -0.1, "the bed is not inertial enough to tell the laws apart: {stokes_limit:+.3e}");
}

/// Ergun's pressure gradient (Pa/m) at porosity `eps` and superficial speed
/// `speed` (m/s) in the bed's water.
fn ergun_of(eps: f64, speed: f64) -> f64 {
    let phi = 1.0 - eps;
    150.0 * WATER_VISCOSITY * speed * phi * phi / (eps.powi(3) * D * D)
        + 1.75 * FLUID_DENSITY * speed * speed * phi / (eps.powi(3) * D)
}

/// One 0.1 mm glass sphere in water (Re = 0.69) in a periodic box of 12 d
/// with cells of 3 d and `di_felice_full` settles at Di Felice's
/// single-sphere speed, 3 pi mu d s (C_d Re / 24) = W with Dallavalle's C_d
/// at eps = 1, less the periodic box's backflow (Hasimoto 1959), which the
/// creeping grid flow carries: v_Stokes (2.8373 a/L - 4.19 (a/L)^3). Within
/// 3 %: the self-correction takes the particle's disturbance on the grid as
/// steady, which at a cell Reynolds number of 2 it is not quite (Stokes'
/// law in the same box settles 0.9 % slow); measured -1.5 %.
#[test]
fn lone_sphere_settles_at_di_felice_single_sphere_speed() {
    let side = 12.0 * D;
    let centre = 0.5 * side + 0.1 * D;
    let text = format!(
        r#"{cube}
[fluid]
viscosity = {WATER_VISCOSITY:e}
density = {FLUID_DENSITY:e}
coupling = true
cell_size = {cell:e}
drag = "di_felice_full"
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e9
[[particles]]
layout = "explicit"
material = "glass"
diameter = {D:e}
positions = [[{centre:e}, {centre:e}, {centre:e}]]
[run]
end_time = 4.5
output_interval = 0.02
"#,
        cube = coupling::periodic_cube(side),
        cell = 3.0 * D
    );
    let mut sim = crate::common::simulation(&text);
    let weight = (2500.0 - FLUID_DENSITY) * 9.81 * PI / 6.0 * D.powi(3);
    let nu = WATER_VISCOSITY / FLUID_DENSITY;
    let drag = |s: f64| 3.0 * PI * WATER_VISCOSITY * D * s * (0.63 * (D * s / nu).sqrt() + 4.8).powi(2) / 24.0;
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if drag(mid) > weight { hi = mid } else { lo = mid }
    }
    let a_over_l = 0.5 * D / side;
    let stokes = weight / (3.0 * PI * WATER_VISCOSITY * D);
    let expected = lo - stokes * (2.8373 * a_over_l - 4.19 * a_over_l.powi(3));
    // The fluid is steady after ~2 L^2 / nu (2.9 s); the particle's speed
    // varies with its place in its cell, so it is averaged.
    sim.advance_to(2.9).expect("stable");
    let samples = 80;
    let mut sum = 0.0;
    for k in 1..=samples {
        sim.advance_to(2.9 + 1.6 * k as f64 / samples as f64).expect("stable");
        sum -= sim.particles().velocity[0].z;
    }
    let error = sum / samples as f64 / expected - 1.0;
    println!("Re {:.3}: settling speed error {error:+.3e}", D * lo / nu);
    assert!(error.abs() < 0.03, "error {error:+.3e}");
}

/// What `sedem check` prints for the case file `path`, run in `dir`.
fn check(dir: &Path, path: &Path) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_sedem"))
        .current_dir(dir)
        .args(["check", path.to_str().expect("a UTF-8 path")])
        .output()
        .expect("start the sedem binary");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", String::from_utf8_lossy(&out.stderr));
    stdout
}

/// One 0.3 mm glass sphere in water, coupled, with `fluid` lines added.
fn coarse_sphere_case(fluid: &str) -> String {
    let d = 3.0e-4;
    let side = 12.0 * d;
    format!(
        r#"{cube}
[fluid]
viscosity = 1.0e-3
density = 1000.0
coupling = true
cell_size = {cell:e}
{fluid}
[[material]]
name = "glass"
density = 2500.0
modulus = 1.0e9
[[particles]]
layout = "explicit"
material = "glass"
diameter = {d:e}
positions = [[1.8e-3, 1.8e-3, 1.8e-3]]
[run]
end_time = 0.1
output_interval = 0.01
"#,
        cube = coupling::periodic_cube(side),
        cell = 3.0 * d
    )
}

/// A 0.3 mm glass sphere in water settles at Re = 12.06 (Schiller–Naumann:
/// Re (1 + 0.15 Re^0.687) = 22.07, its Re at the Stokes speed 7.36 cm/s).
/// `sedem check` prints that Re and warns that the Stokes-limit
/// `di_felice` and creeping flow (`inertia = false`) do not fit it; with
/// `di_felice_full` and `inertia = true` it warns of neither.
#[test]
fn check_warns_of_creeping_flow_laws_at_finite_reynolds() {
    let dir = scratch("drag", "finite_reynolds");
    let path = dir.join("case.toml");
    std::fs::write(&path, coarse_sphere_case("drag = \"di_felice\"")).expect("write the case");
    let out = check(&dir, &path);
    assert!(out.contains("Reynolds number        glass (d 3.000e-4 .. 3.000e-4 m)"), "{out}");
    assert!(out.contains("1.206e1 .. 1.206e1 settling alone"), "{out}");
    assert!(out.contains("warning: fluid.drag = \"di_felice\" is a creeping-flow (Stokes-limit) form"), "{out}");
    assert!(out.contains("warning: fluid.inertia = false takes the flow as creeping"), "{out}");

    std::fs::write(&path, coarse_sphere_case("drag = \"di_felice_full\"\ninertia = true")).expect("write the case");
    let out = check(&dir, &path);
    assert!(out.contains("1.206e1 .. 1.206e1 settling alone"), "{out}");
    assert!(!out.contains("creeping"), "{out}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The shipped creeping cases (50 um glass in water: Re 0.099 settling, 0.25
/// through the filtration's cake) print their Reynolds numbers and no
/// warning about them.
#[test]
fn shipped_creeping_cases_check_without_reynolds_warnings() {
    let cases = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases");
    for (name, line) in [
        ("sedimentation.toml", "9.915e-2 .. 9.915e-2 settling alone"),
        ("filtration.toml", "9.915e-2 .. 9.915e-2 settling alone, 2.500e-1 .. 2.500e-1 held in a bed"),
    ] {
        let out = check(&cases, &cases.join(name));
        assert!(out.contains(line), "{name}:\n{out}");
        assert!(!out.contains("creeping-flow (Stokes-limit) form, but"), "{name}:\n{out}");
        assert!(!out.contains("takes the flow as creeping"), "{name}:\n{out}");
    }
}
