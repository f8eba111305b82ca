//! The continuous particle feed of filtration cases: the inflow carries a
//! suspension of a given solid fraction in through the z_max face, so the
//! cake can grow beyond the initial load.
//!
//! The feed owes solid_fraction times the suspension volume that has come
//! in: the fluid's inflow volume in coupled runs (under a constant inflow
//! pressure the rate falls as the cake grows), the nominal inflow * area * t
//! in decoupled ones. At each insertion (every fluid step in coupled runs, else each
//! time the fed suspension moves half the slab) the particles owed are
//! placed, in the order their sizes are drawn, at random free places in the
//! slab under the face, moving with the inflow's interstitial velocity. A
//! particle that finds no free place in [`ATTEMPTS`] tries waits for the next
//! insertion: the slab is full, the feed faster than the suspension below
//! clears it, and `Feed::owed_volume` then runs ahead of `fed_volume`.

use crate::case::{Case, CaseError, FeedSpec, SizeSpec};
use crate::geometry::Vec3;
use crate::particles::{Particles, relaxation_time};
use crate::persist::{Decoder, Encoder, Persist, StateError};
use crate::setup::sample_diameters;
use crate::walls::Domain;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random places tried for one particle before it waits for the next insertion.
pub const ATTEMPTS: usize = 200;

/// The feed's state.
#[derive(Debug, Clone)]
pub struct Feed {
    /// Material index of the fed particles.
    pub material: u16,
    density: f64,
    viscosity: f64,
    size: SizeSpec,
    rng: ChaCha8Rng,
    /// Solid volume owed per second at the nominal inflow, m^3/s.
    pub rate: f64,
    /// Solid fraction of the fed suspension.
    solid_fraction: f64,
    /// Solid volume owed so far, m^3.
    owed: f64,
    /// Time and inflow volume (m^3) at the last insertion, s.
    last_insertion: (f64, f64),
    /// Lower edge of the insertion slab, m.
    slab_bottom: f64,
    /// Velocity of a fed particle as it enters, m/s.
    pub entry_velocity: Vec3,
    /// The feed stops at this time, s.
    pub until: f64,
    /// Time between insertions, s.
    pub interval: f64,
    /// Time of the next insertion, s.
    pub next_time: f64,
    /// Solid volume fed so far, m^3.
    pub fed_volume: f64,
    /// Particles fed so far.
    pub fed: usize,
    /// Diameter of the next particle to feed, m (drawn, not yet placed).
    next_diameter: f64,
    /// Whether the insertion at or after `until` has been made.
    finished: bool,
}

/// A fed particle: radius (m), centre (m), Stokes relaxation time (s).
#[derive(Debug, Clone, Copy)]
pub struct Fed {
    /// Radius, m.
    pub radius: f64,
    /// Centre, m.
    pub centre: Vec3,
    /// Stokes relaxation time m / (6 pi mu r), s (infinite without drag).
    pub relaxation_time: f64,
}

fn volume(d: f64) -> f64 {
    std::f64::consts::PI / 6.0 * d * d * d
}

impl Feed {
    /// The feed of `spec` into `domain`; `fluid_step` (s) sets the insertion
    /// interval of coupled runs.
    pub fn new(spec: &FeedSpec, case: &Case, domain: &Domain, fluid_step: Option<f64>) -> Result<Feed, CaseError> {
        let material = case.material_index(&spec.material).ok_or_else(|| {
            CaseError::new("feed.material", format!("unknown material `{}`", spec.material), "name a [[material]]")
        })?;
        let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
        let next_diameter = sample_diameters(&spec.size, "feed", 1, &mut rng)?[0];
        let inflow = case.nominal_inflow_velocity();
        let lengths = domain.lengths();
        let slab = spec.slab.unwrap_or(2.0 * spec.size.largest());
        let entry_speed = inflow / (1.0 - spec.solid_fraction);
        Ok(Feed {
            material: material as u16,
            density: case.file.material[material].density,
            viscosity: case.file.fluid.viscosity,
            size: spec.size.clone(),
            rng,
            rate: spec.solid_fraction * inflow * lengths.x * lengths.y,
            solid_fraction: spec.solid_fraction,
            owed: 0.0,
            last_insertion: (0.0, 0.0),
            slab_bottom: domain.max.z - slab,
            entry_velocity: Vec3::new(0.0, 0.0, -entry_speed),
            until: spec.until.unwrap_or(f64::INFINITY),
            interval: fluid_step.unwrap_or(0.5 * slab / entry_speed),
            next_time: fluid_step.unwrap_or(0.5 * slab / entry_speed),
            fed_volume: 0.0,
            fed: 0,
            next_diameter,
            finished: false,
        })
    }

    /// Solid volume owed by the last insertion, m^3.
    pub fn owed_volume(&self) -> f64 {
        self.owed
    }

    /// Brings the debt up to `time` (s), when `inflow_volume` (m^3) of
    /// suspension has come in (None: the nominal inflow all along). The
    /// inflow after `until` owes nothing (interpolated within the interval).
    fn accrue(&mut self, time: f64, inflow_volume: Option<f64>) {
        let volume = inflow_volume.unwrap_or(self.rate / self.solid_fraction * time);
        let (t0, v0) = self.last_insertion;
        let counted = if time <= self.until || time <= t0 {
            volume
        } else {
            v0 + (volume - v0) * ((self.until - t0) / (time - t0)).max(0.0)
        };
        if t0 <= self.until {
            self.owed = self.owed.max(self.solid_fraction * counted);
        }
        self.last_insertion = (time, volume);
    }

    /// Whether insertions remain: the first one at or after `until` still
    /// places what was owed by then.
    pub fn active(&self) -> bool {
        !self.finished
    }

    /// Places the particles owed by `time` (s), when `inflow_volume` (m^3)
    /// has come in (None: the nominal inflow), among `p`, and sets the next
    /// insertion time.
    pub fn place(
        &mut self,
        time: f64,
        inflow_volume: Option<f64>,
        mut near: Vec<(Vec3, f64)>,
        domain: &Domain,
    ) -> Vec<Fed> {
        self.accrue(time, inflow_volume);
        while self.next_time <= time * (1.0 + 1e-12) {
            self.next_time += self.interval;
        }
        self.finished = time >= self.until;
        let lengths = domain.lengths();
        let mut placed = Vec::new();
        while self.fed_volume + volume(self.next_diameter) <= self.owed {
            let r = 0.5 * self.next_diameter;
            let span = |a: usize, lo: f64, hi: f64| if domain.periodic[a] { (lo, hi) } else { (lo + r, hi - r) };
            let ranges = [
                span(0, domain.min.x, domain.max.x),
                span(1, domain.min.y, domain.max.y),
                (self.slab_bottom + r, domain.max.z - r),
            ];
            let found = (0..ATTEMPTS).find_map(|_| {
                let c = Vec3::from_fn(|a, _| self.rng.random_range(ranges[a].0..ranges[a].1));
                let free = near.iter().all(|(x, ro)| domain.separation(&c, x, &lengths).norm() >= r + ro);
                free.then_some(c)
            });
            let Some(centre) = found else { break };
            near.push((centre, r));
            let mass = self.density * volume(self.next_diameter);
            let tau = if self.viscosity > 0.0 { relaxation_time(mass, r, self.viscosity) } else { f64::INFINITY };
            placed.push(Fed { radius: r, centre, relaxation_time: tau });
            self.fed_volume += volume(self.next_diameter);
            self.fed += 1;
            // The size spec was validated by the first draw in `new`.
            self.next_diameter =
                sample_diameters(&self.size, "feed", 1, &mut self.rng).map_or(self.next_diameter, |d| d[0]);
        }
        placed
    }

    /// The centres (m) and radii (m) of the owned particles of `p` that
    /// reach into the insertion slab (or within a fed sphere of it): what
    /// [`Self::place`] keeps clear of, gathered from every rank on several.
    pub fn near_slab(&self, p: &Particles) -> Vec<(Vec3, f64)> {
        let reach = self.size.largest();
        p.owned()
            .filter(|&k| p.position[k].z + p.radius[k] + reach > self.slab_bottom)
            .map(|k| (p.position[k], p.radius[k]))
            .collect()
    }

    /// Density of the fed material, kg/m^3.
    pub fn density(&self) -> f64 {
        self.density
    }
}

impl Persist for Feed {
    /// The random stream is stored by its position: the seed comes from the
    /// case.
    fn save(&self, out: &mut Encoder) {
        out.section("feed");
        out.value(self.rng.get_word_pos());
        out.value(self.owed);
        out.value(self.last_insertion.0);
        out.value(self.last_insertion.1);
        out.value(self.next_time);
        out.value(self.fed_volume);
        out.value(self.fed as u64);
        out.value(self.next_diameter);
        out.value(self.finished);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("feed")?;
        self.rng.set_word_pos(input.value()?);
        self.owed = input.value()?;
        self.last_insertion = (input.value()?, input.value()?);
        self.next_time = input.value()?;
        self.fed_volume = input.value()?;
        self.fed = input.value::<u64>()? as usize;
        self.next_diameter = input.value()?;
        self.finished = input.value()?;
        Ok(())
    }
}
