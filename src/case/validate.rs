//! Validation of a parsed case file: every check names the key, the problem
//! and the fix.

use super::*;

fn positive(key: &str, value: f64, what: &str) -> Result<(), CaseError> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(CaseError::new(
            key,
            format!("{what} must be a positive finite number, got {value}"),
            format!("give a positive {what} (SI units)"),
        ))
    }
}

fn finite3(key: &str, v: &[f64; 3]) -> Result<(), CaseError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(CaseError::new(key, format!("{v:?} has a non-finite component"), "give finite numbers"))
    }
}

fn validate_coupling(c: &CaseFile) -> Result<(), CaseError> {
    let fluid = &c.fluid;
    if fluid.density.is_none() {
        return Err(CaseError::new(
            "fluid.density",
            "a coupled fluid needs its density (its inertia enters every fluid step)",
            "give fluid.density in kg/m^3 (water: 1000), or set coupling = false",
        ));
    }
    positive("fluid.viscosity", fluid.viscosity, "viscosity of a coupled fluid (Pa s)")?;
    let Some(cell) = fluid.cell_size else {
        return Err(CaseError::new(
            "fluid.cell_size",
            "a coupled fluid needs the edge of its grid cells",
            "give fluid.cell_size in m, typically 3 to 5 particle diameters",
        ));
    };
    positive("fluid.cell_size", cell, "cell size (m)")?;
    if let TimeStepSpec::Fixed(dt) = fluid.time_step {
        positive("fluid.time_step", dt, "fluid time step (s)")?;
    }
    if !(fluid.tolerance > 0.0 && fluid.tolerance < 1e-2) {
        return Err(CaseError::new(
            "fluid.tolerance",
            format!("CG tolerance {} is outside (0, 1e-2)", fluid.tolerance),
            "use a relative tolerance such as 1e-10",
        ));
    }
    let mut inflow = None;
    let mut outflow = false;
    for axis in 0..3 {
        let name = ["x", "y", "z"][axis];
        for side in 0..2 {
            let key = format!("fluid.boundaries.{name}_{}", ["min", "max"][side]);
            let face = c.fluid_face(axis, side);
            let periodic = c.domain.boundaries.periodic(axis);
            if (face == FluidFaceSpec::Periodic) != periodic {
                return Err(CaseError::new(
                    key,
                    "the fluid is periodic on a face where the particles are not, or the reverse",
                    "make the fluid periodic exactly where [domain.boundaries] is",
                ));
            }
            match face {
                FluidFaceSpec::Inflow => inflow = Some(key),
                FluidFaceSpec::Outflow => outflow = true,
                _ => {}
            }
        }
    }
    let inflow_given = fluid.inflow_velocity.or(fluid.inflow_pressure);
    match (&inflow, inflow_given) {
        (Some(key), None) => {
            return Err(CaseError::new(
                "fluid.inflow_velocity",
                format!("{key} is an inflow face but neither an inflow velocity nor an inflow pressure is given"),
                "give fluid.inflow_velocity (superficial speed into the box, m/s) or fluid.inflow_pressure (Pa)",
            ));
        }
        (None, Some(_)) => {
            return Err(CaseError::new(
                if fluid.inflow_velocity.is_some() { "fluid.inflow_velocity" } else { "fluid.inflow_pressure" },
                "an inflow is given but no face is an inflow",
                "mark a face inflow in [fluid.boundaries], or remove the inflow",
            ));
        }
        (Some(key), Some(_)) => {
            if let Some(u) = fluid.inflow_velocity {
                positive("fluid.inflow_velocity", u, "inflow speed (m/s)")?;
            }
            if !outflow {
                return Err(CaseError::new(
                    key.clone(),
                    "fluid flows in but nowhere out: the incompressible pressure problem has no solution",
                    "mark a face \"outflow\" (fixed pressure) in [fluid.boundaries]",
                ));
            }
        }
        (None, None) => {}
    }
    Ok(())
}

fn validate_filter(c: &CaseFile, filter: &FilterSpec) -> Result<(), CaseError> {
    if !(filter.resistance.is_finite() && filter.resistance >= 0.0) {
        return Err(CaseError::new(
            "filter.resistance",
            format!("the medium resistance must be >= 0 1/m, got {}", filter.resistance),
            "give R_m in 1/m (filter cloths: 1e9 to 1e11), or 0 for none",
        ));
    }
    if !(filter.cake_solid_fraction > 0.0 && filter.cake_solid_fraction < 1.0) {
        return Err(CaseError::new(
            "filter.cake_solid_fraction",
            format!("the cake criterion must lie in (0, 1), got {}", filter.cake_solid_fraction),
            "use a solid fraction between the feed's and the cake's, such as 0.3",
        ));
    }
    if c.domain.boundaries.z_min != Face::Wall {
        return Err(CaseError::new(
            "domain.boundaries.z_min",
            "the filter medium is the z_min face, which must stop the particles",
            "set domain.boundaries.z_min = \"wall\" (the fluid passes it anyway), or remove [filter]",
        ));
    }
    if let Some(face) = c.fluid.boundaries.z_min
        && face != FluidFaceSpec::Outflow
    {
        return Err(CaseError::new(
            "fluid.boundaries.z_min",
            "with a [filter] the fluid leaves through z_min to the outlet",
            "remove fluid.boundaries.z_min (or set it to \"outflow\")",
        ));
    }
    Ok(())
}

/// Constant-pressure filtration (coupled or not: decoupled runs feed at the
/// clean medium's rate).
fn validate_inflow_pressure(c: &CaseFile) -> Result<(), CaseError> {
    let fluid = &c.fluid;
    if let Some(dp) = fluid.inflow_pressure {
        positive("fluid.inflow_pressure", dp, "inflow pressure above the outlet's (Pa)")?;
        if fluid.inflow_velocity.is_some() {
            return Err(CaseError::new(
                "fluid.inflow_pressure",
                "both an inflow velocity and an inflow pressure are given: the filtration is either constant-rate \
                 or constant-pressure",
                "keep inflow_velocity (constant rate) or inflow_pressure (constant pressure), not both",
            ));
        }
        if c.fluid_face(2, 1) != FluidFaceSpec::Inflow {
            return Err(CaseError::new(
                "fluid.inflow_pressure",
                "constant-pressure filtration drives the fluid in through the z_max face, which is not an inflow",
                "set fluid.boundaries.z_max = \"inflow\"",
            ));
        }
        if !c.filter.as_ref().is_some_and(|f| f.resistance > 0.0) {
            return Err(CaseError::new(
                "fluid.inflow_pressure",
                "constant-pressure filtration needs a filter medium with resistance: through a clean filter \
                 without one the inflow rate has no bound",
                "add [filter] with resistance > 0 (1/m), or drive the flow by fluid.inflow_velocity",
            ));
        }
    }
    Ok(())
}

fn validate_feed(c: &CaseFile, feed: &FeedSpec) -> Result<(), CaseError> {
    let Some(material) = c.material.iter().find(|m| m.name == feed.material) else {
        return Err(CaseError::new(
            "feed.material",
            format!("unknown material `{}`", feed.material),
            "name one of the [[material]] tables",
        ));
    };
    if material.fixed {
        return Err(CaseError::new(
            "feed.material",
            format!("material `{}` is fixed, so fed particles would hang where they enter", feed.material),
            "feed a material that is not fixed",
        ));
    }
    if !(feed.solid_fraction > 0.0 && feed.solid_fraction <= 0.3) {
        return Err(CaseError::new(
            "feed.solid_fraction",
            format!("the fed suspension's solid fraction must lie in (0, 0.3], got {}", feed.solid_fraction),
            "give the solid volume fraction of the suspension at the inlet, such as 0.1 (a random loose \
             insertion cannot place more than ~0.3)",
        ));
    }
    if !c.fluid.inflow_velocity.or(c.fluid.inflow_pressure).is_some_and(|v| v > 0.0) {
        return Err(CaseError::new(
            "fluid.inflow_velocity",
            "the feed brings solid_fraction times the inflow, but no positive inflow velocity or pressure is given",
            "set fluid.inflow_velocity (or inflow_pressure) and fluid.boundaries.z_max = \"inflow\"",
        ));
    }
    if c.fluid.boundaries.z_max != Some(FluidFaceSpec::Inflow) {
        return Err(CaseError::new(
            "fluid.boundaries.z_max",
            "the feed enters through the z_max face, which must be the fluid's inflow",
            "set fluid.boundaries.z_max = \"inflow\"",
        ));
    }
    let largest = feed.size.largest();
    let height = c.domain.max[2] - c.domain.min[2];
    let slab = feed.slab.unwrap_or(2.0 * largest);
    if !(slab >= largest && slab < 0.5 * height) {
        return Err(CaseError::new(
            "feed.slab",
            format!(
                "the insertion slab of {slab} m must hold the largest fed diameter {largest} m and be under half \
                 the box height {height} m"
            ),
            "give a slab between one largest diameter and half the box height",
        ));
    }
    if let Some(until) = feed.until {
        positive("feed.until", until, "time (s)")?;
    }
    Ok(())
}

fn validate_fields(c: &CaseFile) -> Result<(), CaseError> {
    if let Some(interval) = c.output.checkpoint_interval {
        positive("output.checkpoint_interval", interval, "simulated time between checkpoints (s)")?;
    }
    if let Some(dz) = c.output.profile_resolution {
        positive("output.profile_resolution", dz, "profile slab thickness (m)")?;
    }
    if c.output.fields || c.filter.is_some() {
        let Some(cell) = c.fluid.cell_size else {
            return Err(CaseError::new(
                "fluid.cell_size",
                "output.fields and [filter] measure the porosity on a grid, which fluid.cell_size sets \
                 (also decoupled)",
                "give fluid.cell_size in m (3 to 5 diameters)",
            ));
        };
        positive("fluid.cell_size", cell, "cell size (m)")?;
    }
    Ok(())
}

/// Material and pair keys of one contact coefficient, the law it needs, and
/// whether that law is on.
struct Coefficient {
    key: &'static str,
    law: &'static str,
    on: bool,
    material: fn(&MaterialSpec) -> f64,
    pair: fn(&PairSpec) -> Option<f64>,
}

fn validate_wall(wall: &WallSpec) -> Result<(), CaseError> {
    let fix = "give the effective modulus a like pair of the wall material would have, in Pa as material.modulus \
               (steel: 2Y/(3(1 - nu^2)) ~ 1.5e11), write modulus = \"rigid\" for an undeformable wall, or remove \
               [wall] for walls of each particle's own material";
    match &wall.modulus {
        WallModulusSpec::Modulus(e) if !(e.is_finite() && *e > 0.0) => Err(CaseError::new(
            "wall.modulus",
            format!("the wall modulus must be a positive finite number of Pa, got {e}"),
            fix,
        )),
        WallModulusSpec::Named(name) if name != RIGID_WALL => {
            Err(CaseError::new("wall.modulus", format!("unknown wall modulus `{name}`"), fix))
        }
        _ => Ok(()),
    }
}

fn validate_contact(c: &CaseFile) -> Result<(), CaseError> {
    let contact = &c.contact;
    let coefficients = [
        Coefficient {
            key: "friction",
            law: "tangential = \"mindlin\"",
            on: contact.tangential != TangentialLaw::Off,
            material: |m| m.friction,
            pair: |p| p.friction,
        },
        Coefficient {
            key: "rolling_friction",
            law: "rolling = \"constant_torque\" or \"epsd\"",
            on: contact.rolling != RollingLaw::Off,
            material: |m| m.rolling_friction,
            pair: |p| p.rolling_friction,
        },
        Coefficient {
            key: "work_of_adhesion",
            law: "adhesion = \"dmt\" or \"jkr\"",
            on: contact.adhesion != AdhesionLaw::Off,
            material: |m| m.work_of_adhesion,
            pair: |p| p.work_of_adhesion,
        },
    ];
    for (i, m) in c.material.iter().enumerate() {
        if m.name == WALL_MATERIAL {
            return Err(CaseError::new(
                format!("material[{i}].name"),
                "`wall` is reserved: [[pair]] uses it for the domain's walls",
                "give the material another name",
            ));
        }
        if !(m.poisson_ratio > -1.0 && m.poisson_ratio <= 0.5) {
            return Err(CaseError::new(
                format!("material[{i}].poisson_ratio"),
                format!("a Poisson ratio must lie in (-1, 0.5], got {}", m.poisson_ratio),
                "give the material's Poisson ratio (glass 0.22, steel 0.3), or remove the key for 0.25",
            ));
        }
    }
    let known = |name: &str| name == WALL_MATERIAL || c.material.iter().any(|m| m.name == name);
    for (i, pair) in c.pair.iter().enumerate() {
        let [a, b] = &pair.materials;
        for name in [a, b] {
            if !known(name) {
                return Err(CaseError::new(
                    format!("pair[{i}].materials"),
                    format!("no material is named `{name}`"),
                    "name two materials of [[material]], or a material and \"wall\"",
                ));
            }
        }
        if a == WALL_MATERIAL && b == WALL_MATERIAL {
            return Err(CaseError::new(
                format!("pair[{i}].materials"),
                "walls do not touch each other",
                "pair a material with \"wall\"",
            ));
        }
        let same = |p: &PairSpec| {
            let [x, y] = &p.materials;
            (x == a && y == b) || (x == b && y == a)
        };
        if c.pair[..i].iter().any(same) {
            return Err(CaseError::new(
                format!("pair[{i}].materials"),
                format!("the pair ({a}, {b}) is given twice"),
                "merge the two [[pair]] tables",
            ));
        }
    }
    for coefficient in &coefficients {
        let mut any = false;
        let values = c
            .material
            .iter()
            .enumerate()
            .map(|(i, m)| (format!("material[{i}].{}", coefficient.key), Some((coefficient.material)(m))))
            .chain(
                c.pair
                    .iter()
                    .enumerate()
                    .map(|(i, p)| (format!("pair[{i}].{}", coefficient.key), (coefficient.pair)(p))),
            );
        for (key, value) in values {
            let Some(value) = value else { continue };
            if !(value.is_finite() && value >= 0.0) {
                return Err(CaseError::new(
                    key,
                    format!("{} must be a finite number >= 0, got {value}", coefficient.key),
                    format!("give {} >= 0 (SI units), or remove the key", coefficient.key),
                ));
            }
            if value > 0.0 && !coefficient.on {
                return Err(CaseError::new(
                    key,
                    format!("{} is given but its law is off", coefficient.key),
                    format!("set [contact] {}, or remove the key", coefficient.law),
                ));
            }
            any |= value > 0.0;
        }
        if coefficient.on && !any {
            let law_key = coefficient.law.split(' ').next().unwrap_or(coefficient.law);
            return Err(CaseError::new(
                format!("contact.{law_key}"),
                format!("the law is on but no material or pair gives {}", coefficient.key),
                format!("give {} in the [[material]] (or [[pair]]) tables, or switch the law off", coefficient.key),
            ));
        }
    }
    if !(contact.rolling_damping.is_finite() && contact.rolling_damping >= 0.0) {
        return Err(CaseError::new(
            "contact.rolling_damping",
            format!("the EPSD damping ratio must be >= 0, got {}", contact.rolling_damping),
            "use 0.3 (Ai et al. 2011) or remove the key",
        ));
    }
    Ok(())
}

pub(super) fn validate(c: &CaseFile) -> Result<(), CaseError> {
    finite3("gravity", &c.gravity)?;
    finite3("domain.min", &c.domain.min)?;
    finite3("domain.max", &c.domain.max)?;
    for axis in 0..3 {
        let name = ["x", "y", "z"][axis];
        if c.domain.max[axis] <= c.domain.min[axis] {
            return Err(CaseError::new(
                format!("domain.max[{axis}]"),
                format!("the box is empty along {name}: max {} <= min {}", c.domain.max[axis], c.domain.min[axis]),
                "make every component of domain.max larger than domain.min",
            ));
        }
        let (lo, hi) = c.domain.boundaries.axis(axis);
        if (lo == Face::Periodic) != (hi == Face::Periodic) {
            return Err(CaseError::new(
                format!("domain.boundaries.{name}_min"),
                format!("only one of the {name} faces is periodic"),
                format!("set both {name}_min and {name}_max to \"periodic\", or neither"),
            ));
        }
        if axis == 2 && lo == Face::Periodic && !c.fluid.coupling {
            return Err(CaseError::new(
                "domain.boundaries.z_min",
                "z can be periodic only with fluid coupling (the fluid's pressure then carries the \
                 suspension's weight); in the decoupled model gravity would accelerate the column forever",
                "use \"wall\" or \"open\" for z_min and z_max, or set fluid.coupling = true",
            ));
        }
    }
    if !(c.fluid.viscosity.is_finite() && c.fluid.viscosity >= 0.0) {
        return Err(CaseError::new(
            "fluid.viscosity",
            format!("viscosity must be >= 0 Pa s, got {}", c.fluid.viscosity),
            "give the dynamic viscosity in Pa s (water: 1e-3), or 0 for no drag",
        ));
    }
    if let Some(rho) = c.fluid.density {
        positive("fluid.density", rho, "fluid density (kg/m^3)")?;
    }
    if let Some(filter) = &c.filter {
        validate_filter(c, filter)?;
    }
    validate_inflow_pressure(c)?;
    if c.fluid.coupling {
        validate_coupling(c)?;
    }
    if let Some(feed) = &c.feed {
        validate_feed(c, feed)?;
    }
    validate_fields(c)?;
    if c.material.is_empty() {
        return Err(CaseError::new("material", "no material is defined", "add a [[material]] table"));
    }
    for (i, m) in c.material.iter().enumerate() {
        if c.material[..i].iter().any(|o| o.name == m.name) {
            return Err(CaseError::new(
                format!("material[{i}].name"),
                format!("material name `{}` is used twice", m.name),
                "give each material its own name",
            ));
        }
        positive(&format!("material[{i}].density"), m.density, "density (kg/m^3)")?;
        positive(&format!("material[{i}].modulus"), m.modulus, "effective modulus (Pa)")?;
        if let Some(e) = m.restitution
            && !(e > 0.0 && e <= 1.0)
        {
            return Err(CaseError::new(
                format!("material[{i}].restitution"),
                format!("restitution must lie in (0, 1], got {e}"),
                "give a coefficient of restitution such as 0.9, or remove the key for no damping",
            ));
        }
        if let Some(rho_f) = c.fluid.density
            && rho_f >= m.density
        {
            return Err(CaseError::new(
                "fluid.density",
                format!(
                    "fluid density {rho_f} is not below the density {} of material `{}`: nothing would settle",
                    m.density, m.name
                ),
                "use a fluid lighter than the particles",
            ));
        }
    }
    if let Some(wall) = &c.wall {
        validate_wall(wall)?;
    }
    validate_contact(c)?;
    if c.particles.is_empty() {
        return Err(CaseError::new("particles", "no particle block is defined", "add a [[particles]] table"));
    }
    let r = &c.run;
    positive("run.end_time", r.end_time, "end time (s)")?;
    // The automatic step's dyadic grid spans the run: beyond these bounds
    // its powers of two leave the normal floating-point range.
    if !(1e-9..=1e9).contains(&r.end_time) {
        return Err(CaseError::new(
            "run.end_time",
            format!("end time {} s is outside 1e-9 ... 1e9 s", r.end_time),
            "give an end time between 1e-9 s and 1e9 s",
        ));
    }
    positive("run.output_interval", r.output_interval, "output interval (s)")?;
    if r.output_interval > r.end_time {
        return Err(CaseError::new(
            "run.output_interval",
            format!("output interval {} s is longer than the run ({} s)", r.output_interval, r.end_time),
            "make output_interval at most end_time",
        ));
    }
    if let TimeStepSpec::Fixed(dt) = r.time_step {
        positive("run.time_step", dt, "time step (s)")?;
    }
    positive("run.steps_per_collision", r.steps_per_collision, "number of steps per collision")?;
    if r.steps_per_collision < 8.0 {
        return Err(CaseError::new(
            "run.steps_per_collision",
            format!("{} steps per collision cannot resolve a Hertz impact", r.steps_per_collision),
            "use at least 8 (default 40)",
        ));
    }
    positive("run.neighbor_skin", r.neighbor_skin, "neighbour skin (fraction of the largest diameter)")?;
    if !(r.rest_tolerance.is_finite() && r.rest_tolerance >= 0.0) {
        return Err(CaseError::new(
            "run.rest_tolerance",
            format!("rest tolerance must be >= 0, got {}", r.rest_tolerance),
            "give a small fraction such as 1e-5, or 0 to step to the end",
        ));
    }
    if r.ranks_along_z == 0 {
        return Err(CaseError::new(
            "run.ranks_along_z",
            "the ranks along z must be at least 1",
            "give 1 (full columns, the default) or the number of layers of ranks along z",
        ));
    }
    Ok(())
}
