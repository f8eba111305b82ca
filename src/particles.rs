//! Particle state as a structure of arrays.
//!
//! Arrays are indexed by a slot that the neighbour search may permute to keep
//! spatial neighbours close in memory; `id` is the stable name of a particle
//! that every output uses.

use crate::contact_state::ContactState;
use crate::geometry::Vec3;
use crate::persist::{Decoder, Encoder, Persist, StateError};

/// Stokes relaxation time m / (6 pi mu r), s.
pub fn relaxation_time(mass: f64, radius: f64, viscosity: f64) -> f64 {
    mass / (6.0 * std::f64::consts::PI * viscosity * radius)
}

/// Which optional arrays a run's particles carry, fixed for the run: the
/// layout of the records that move particles between ranks (a rank with no
/// particles cannot tell it from its empty arrays).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordFormat {
    /// Centres carry a low-order part.
    pub compensated: bool,
    /// The coupling arrays are in use.
    pub coupled: bool,
    /// The rotation arrays are in use.
    pub rotates: bool,
    /// Wall contacts per particle.
    pub walls: usize,
}

/// All particles, one array per quantity.
#[derive(Debug, Clone, Default)]
pub struct Particles {
    /// Stable identifier, 0-based in case-file order.
    pub id: Vec<u32>,
    /// Index into the case's materials.
    pub material: Vec<u16>,
    /// Radius, m.
    pub radius: Vec<f64>,
    /// Mass, kg.
    pub mass: Vec<f64>,
    /// 1 / mass, 1/kg.
    pub inv_mass: Vec<f64>,
    /// Centre, m (high part; the true centre is position + position_low).
    pub position: Vec<Vec3>,
    /// Low-order part of the centre, m (|.| <= half an ulp of `position`):
    /// compensated summation keeps the increments that rounding would drop,
    /// so contact overlaps of 1e-11 m are resolved far below the ~1e-19 m
    /// spacing of doubles near 1 mm. Empty where the case keeps plain
    /// centres ([`Particles::use_plain_centres`]).
    pub position_low: Vec<Vec3>,
    /// Whether the centres are plain doubles (`position_low` empty).
    pub plain_centres: bool,
    /// Velocity, m/s.
    pub velocity: Vec<Vec3>,
    /// Speed |velocity| after the last drift, m/s (for the adaptive step).
    pub speed: Vec<f64>,
    /// Contact force, N (body forces are integrated exactly, not stored).
    pub force: Vec<Vec3>,
    /// Stokes relaxation time m / (6 pi mu r), s (infinite without drag).
    pub relaxation_time: Vec<f64>,
    /// Time of the particle's first contact, s (NaN until it has one),
    /// interpolated inside the step from the overlap and closing speed.
    pub first_contact: Vec<f64>,
    /// Coupled runs only (empty otherwise): interstitial fluid velocity at
    /// the particle for the current fluid interval, m/s.
    pub fluid_velocity: Vec<Vec3>,
    /// Coupled runs only: acceleration by the fluid's pressure gradient
    /// (and the weight-balancing body force), m/s^2.
    pub fluid_acceleration: Vec<Vec3>,
    /// Coupled runs only: drag correction factor f (the relaxation time is
    /// `relaxation_time / drag_factor`).
    pub drag_factor: Vec<f64>,
    /// Coupled runs only: momentum gained by drag since the last fluid
    /// step, N s.
    pub drag_impulse: Vec<Vec3>,
    /// Coupled runs only: whether the particle is held in a packing, its
    /// contacts rather than its drag setting its motion (updated at each
    /// fluid step, see `Simulation::update_held`).
    pub held: Vec<bool>,
    /// Coupled runs only: velocity at the last fluid step (the start of the
    /// current fluid interval), m/s.
    pub interval_start_velocity: Vec<Vec3>,
    /// Rotating runs only (empty otherwise): angular velocity, rad/s.
    pub angular_velocity: Vec<Vec3>,
    /// Rotating runs only: contact torque about the centre, N m.
    pub torque: Vec<Vec3>,
    /// Rotating runs only: 1 / moment of inertia (2/5 m r^2), 1/(kg m^2);
    /// 0 for fixed particles.
    pub inv_inertia: Vec<f64>,
    /// Coupled rotating runs only: the fluid's angular velocity (half its
    /// vorticity) at the particle, rad/s.
    pub fluid_spin: Vec<Vec3>,
    /// Runs with contact history only: each particle's contact with each
    /// wall, `wall_count` entries per particle.
    pub wall_contacts: Vec<ContactState>,
    /// Entries of `wall_contacts` per particle.
    pub wall_count: usize,
    /// Runs on several ranks: the first slots are copies (ghosts) of
    /// particles owned by lower ranks, this many of them.
    pub ghosts_below: usize,
    /// Runs on several ranks: the last slots are ghosts of particles owned
    /// by higher ranks, this many of them.
    pub ghosts_above: usize,
}

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// The slots this rank owns, integrates and reports (all of them on
    /// one rank); the others are ghosts, read by the force loop.
    pub fn owned(&self) -> std::ops::Range<usize> {
        self.ghosts_below..self.len() - self.ghosts_above
    }

    /// The layout of this run's records (call it while a particle of the
    /// run is present, or before any is removed).
    pub fn record_format(&self) -> RecordFormat {
        RecordFormat {
            compensated: !self.plain_centres,
            coupled: self.coupled(),
            rotates: self.rotates(),
            walls: self.wall_count,
        }
    }

    /// No particles, with the same arrays in use (centres, coupling,
    /// rotation, wall contacts) as `self`.
    pub fn empty_like(&self) -> Particles {
        let mut empty =
            Particles { plain_centres: self.plain_centres, wall_count: self.wall_count, ..Default::default() };
        if self.rotates() {
            empty.enable_rotation(Vec::new());
        }
        empty
    }

    /// Number of owned slots.
    pub fn owned_count(&self) -> usize {
        self.len() - self.ghosts_below - self.ghosts_above
    }

    /// Appends slot `k`'s whole state, every array in use (wall contacts
    /// included), as doubles: the record that moves a particle to another
    /// rank.
    pub fn write_record(&self, k: usize, format: &RecordFormat, out: &mut Vec<f64>) {
        let v = |out: &mut Vec<f64>, x: &Vec3| out.extend_from_slice(x.as_slice());
        out.extend_from_slice(&[self.id[k] as f64, self.material[k] as f64, self.radius[k], self.mass[k]]);
        out.extend_from_slice(&[self.inv_mass[k], self.speed[k], self.relaxation_time[k], self.first_contact[k]]);
        v(out, &self.position[k]);
        if format.compensated {
            v(out, &self.position_low[k]);
        }
        v(out, &self.velocity[k]);
        v(out, &self.force[k]);
        if format.coupled {
            v(out, &self.fluid_velocity[k]);
            v(out, &self.fluid_acceleration[k]);
            v(out, &self.drag_impulse[k]);
            v(out, &self.interval_start_velocity[k]);
            out.extend_from_slice(&[self.drag_factor[k], f64::from(u8::from(self.held[k]))]);
        }
        if format.rotates {
            v(out, &self.angular_velocity[k]);
            v(out, &self.torque[k]);
            out.push(self.inv_inertia[k]);
            if format.coupled {
                v(out, &self.fluid_spin[k]);
            }
        }
        for state in &self.wall_contacts[k * format.walls..(k + 1) * format.walls] {
            state.write_to(out);
        }
    }

    /// Appends the particle whose [`Self::write_record`] starts `record`
    /// (in the same `format`); returns the doubles read.
    pub fn push_record(&mut self, record: &[f64], format: &RecordFormat) -> usize {
        let mut at = 0;
        let mut take = |n: usize| {
            at += n;
            &record[at - n..at]
        };
        let v = |x: &[f64]| Vec3::new(x[0], x[1], x[2]);
        let head = take(8);
        self.id.push(head[0] as u32);
        self.material.push(head[1] as u16);
        self.radius.push(head[2]);
        self.mass.push(head[3]);
        self.inv_mass.push(head[4]);
        self.speed.push(head[5]);
        self.relaxation_time.push(head[6]);
        self.first_contact.push(head[7]);
        self.position.push(v(take(3)));
        if format.compensated {
            self.position_low.push(v(take(3)));
        }
        self.velocity.push(v(take(3)));
        self.force.push(v(take(3)));
        if format.coupled {
            self.fluid_velocity.push(v(take(3)));
            self.fluid_acceleration.push(v(take(3)));
            self.drag_impulse.push(v(take(3)));
            self.interval_start_velocity.push(v(take(3)));
            let tail = take(2);
            self.drag_factor.push(tail[0]);
            self.held.push(tail[1] != 0.0);
        }
        if format.rotates {
            self.angular_velocity.push(v(take(3)));
            self.torque.push(v(take(3)));
            self.inv_inertia.push(take(1)[0]);
            if format.coupled {
                self.fluid_spin.push(v(take(3)));
            }
        }
        for _ in 0..format.walls {
            self.wall_contacts.push(ContactState::read_from(take(ContactState::VALUES)));
        }
        at
    }

    /// Appends a particle of `density` (kg/m^3) at rest or moving.
    pub fn push(&mut self, material: u16, radius: f64, density: f64, position: Vec3, velocity: Vec3) {
        let mass = density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
        self.id.push(self.id.len() as u32);
        self.material.push(material);
        self.radius.push(radius);
        self.mass.push(mass);
        self.inv_mass.push(1.0 / mass);
        self.position.push(position);
        if !self.plain_centres {
            self.position_low.push(Vec3::zeros());
        }
        self.velocity.push(velocity);
        self.speed.push(velocity.norm());
        self.force.push(Vec3::zeros());
        self.relaxation_time.push(f64::INFINITY);
        self.first_contact.push(f64::NAN);
    }

    /// Adds a particle to a running simulation: as `push`, named `id`, with
    /// Stokes relaxation time `relaxation_time` (s), and an entry in every
    /// array in use (rotation, coupling, wall-contact history).
    #[allow(clippy::too_many_arguments)]
    pub fn append(
        &mut self,
        id: u32,
        material: u16,
        radius: f64,
        density: f64,
        position: Vec3,
        velocity: Vec3,
        relaxation_time: f64,
    ) {
        let format = self.record_format();
        self.append_as(&format, id, material, radius, density, position, velocity, relaxation_time);
    }

    /// [`Self::append`] with the arrays of `format` (which a rank with no
    /// particles cannot tell from its empty arrays).
    #[allow(clippy::too_many_arguments)]
    pub fn append_as(
        &mut self,
        format: &RecordFormat,
        id: u32,
        material: u16,
        radius: f64,
        density: f64,
        position: Vec3,
        velocity: Vec3,
        relaxation_time: f64,
    ) {
        let (rotates, coupled) = (format.rotates, format.coupled);
        self.push(material, radius, density, position, velocity);
        let k = self.len() - 1;
        self.id[k] = id;
        self.relaxation_time[k] = relaxation_time;
        if rotates {
            self.angular_velocity.push(Vec3::zeros());
            self.torque.push(Vec3::zeros());
            self.inv_inertia.push(self.inv_inertia_of(k));
        }
        if coupled {
            self.fluid_velocity.push(Vec3::zeros());
            self.fluid_acceleration.push(Vec3::zeros());
            self.drag_factor.push(1.0);
            self.drag_impulse.push(Vec3::zeros());
            self.held.push(false);
            self.interval_start_velocity.push(velocity);
            if rotates {
                self.fluid_spin.push(Vec3::zeros());
            }
        }
        let walls = self.wall_count;
        self.wall_contacts.extend(std::iter::repeat_n(ContactState::default(), walls));
    }

    /// Reorders every array so that new slot `k` holds old slot `order[k]`.
    pub fn permute(&mut self, order: &[u32]) {
        fn apply<T: Copy>(v: &mut Vec<T>, order: &[u32]) {
            let permuted: Vec<T> = order.iter().map(|&k| v[k as usize]).collect();
            *v = permuted;
        }
        apply(&mut self.id, order);
        apply(&mut self.material, order);
        apply(&mut self.radius, order);
        apply(&mut self.mass, order);
        apply(&mut self.inv_mass, order);
        apply(&mut self.position, order);
        if !self.plain_centres {
            apply(&mut self.position_low, order);
        }
        apply(&mut self.velocity, order);
        apply(&mut self.speed, order);
        apply(&mut self.force, order);
        apply(&mut self.relaxation_time, order);
        apply(&mut self.first_contact, order);
        if !self.fluid_velocity.is_empty() {
            apply(&mut self.fluid_velocity, order);
            apply(&mut self.fluid_acceleration, order);
            apply(&mut self.drag_factor, order);
            apply(&mut self.drag_impulse, order);
            apply(&mut self.held, order);
            apply(&mut self.interval_start_velocity, order);
        }
        if self.rotates() {
            apply(&mut self.angular_velocity, order);
            apply(&mut self.torque, order);
            apply(&mut self.inv_inertia, order);
            if !self.fluid_spin.is_empty() {
                apply(&mut self.fluid_spin, order);
            }
        }
        if self.wall_count > 0 && !self.wall_contacts.is_empty() {
            let stride = self.wall_count;
            let permuted: Vec<ContactState> = order
                .iter()
                .flat_map(|&k| self.wall_contacts[k as usize * stride..(k as usize + 1) * stride].iter().copied())
                .collect();
            self.wall_contacts = permuted;
        }
    }

    /// 1 / (2/5 m r^2) of slot `k`, 1/(kg m^2); 0 for a fixed particle.
    fn inv_inertia_of(&self, k: usize) -> f64 {
        if self.inv_mass[k] == 0.0 { 0.0 } else { 1.0 / (0.4 * self.mass[k] * self.radius[k] * self.radius[k]) }
    }

    /// Allocates the rotation arrays with the given initial angular
    /// velocities (rad/s, one per particle); fixed particles (1/m = 0) do
    /// not turn either.
    pub fn enable_rotation(&mut self, spins: Vec<Vec3>) {
        self.angular_velocity = spins;
        self.torque = vec![Vec3::zeros(); self.len()];
        self.inv_inertia = (0..self.len()).map(|k| self.inv_inertia_of(k)).collect();
        if self.coupled() {
            self.fluid_spin = vec![Vec3::zeros(); self.len()];
        }
    }

    /// Whether the particles rotate (some law applies torques, or a spin was given).
    pub fn rotates(&self) -> bool {
        !self.angular_velocity.is_empty()
    }

    /// Allocates the wall-contact history, `walls` entries per particle.
    pub fn enable_wall_history(&mut self, walls: usize) {
        self.wall_count = walls;
        self.wall_contacts = vec![ContactState::default(); walls * self.len()];
    }

    /// Allocates the coupling arrays (fluid at rest, plain Stokes drag).
    pub fn enable_coupling(&mut self) {
        let n = self.len();
        self.fluid_velocity = vec![Vec3::zeros(); n];
        self.fluid_acceleration = vec![Vec3::zeros(); n];
        self.drag_factor = vec![1.0; n];
        self.drag_impulse = vec![Vec3::zeros(); n];
        self.held = vec![false; n];
        self.interval_start_velocity = self.velocity.clone();
        if self.rotates() {
            self.fluid_spin = vec![Vec3::zeros(); n];
        }
    }

    /// Keeps the centres as plain doubles from here on: each low-order part
    /// is added into its centre and the array is freed.
    pub fn use_plain_centres(&mut self) {
        for (x, low) in self.position.iter_mut().zip(&self.position_low) {
            *x += low;
        }
        self.position_low = Vec::new();
        self.plain_centres = true;
    }

    /// The centre of slot `k`, m, both parts summed (rounded to a double).
    pub fn centre(&self, k: usize) -> Vec3 {
        self.position[k] + Particles::low_of(&self.position_low, k)
    }

    /// The low-order part of centre `k`, m (zero for plain centres).
    #[inline(always)]
    pub fn low_of(position_low: &[Vec3], k: usize) -> Vec3 {
        if position_low.is_empty() { Vec3::zeros() } else { position_low[k] }
    }

    /// Whether the coupling arrays are in use.
    pub fn coupled(&self) -> bool {
        !self.fluid_velocity.is_empty()
    }

    /// Removes the particles whose slot is flagged, keeping the others' order.
    pub fn retain(&mut self, keep: &[bool]) {
        let order: Vec<u32> = (0..self.len() as u32).filter(|&k| keep[k as usize]).collect();
        self.permute(&order);
    }

    /// Checks that every array has one entry per particle, or none where
    /// it is optional (coupling, rotation), so that no loop reads past one.
    fn check_lengths(&self) -> Result<(), StateError> {
        let n = self.len();
        let required = [
            self.material.len(),
            self.radius.len(),
            self.mass.len(),
            self.inv_mass.len(),
            self.speed.len(),
            self.relaxation_time.len(),
            self.first_contact.len(),
            self.position.len(),
            if self.plain_centres { n } else { self.position_low.len() },
            self.velocity.len(),
            self.force.len(),
        ];
        let coupling = [
            self.fluid_velocity.len(),
            self.fluid_acceleration.len(),
            self.drag_impulse.len(),
            self.interval_start_velocity.len(),
            self.drag_factor.len(),
            self.held.len(),
        ];
        let rotation = [self.angular_velocity.len(), self.torque.len(), self.inv_inertia.len()];
        let optional = |group: &[usize]| group.iter().all(|&m| m == n) || group.iter().all(|&m| m == 0);
        let spin_ok = self.fluid_spin.is_empty() || (self.fluid_spin.len() == n && self.rotates() && self.coupled());
        if required.iter().any(|&m| m != n)
            || !optional(&coupling)
            || !optional(&rotation)
            || !spin_ok
            || self.wall_contacts.len() != n * self.wall_count
        {
            return Err(StateError("the stored particle arrays differ in length".into()));
        }
        Ok(())
    }

    /// Gives a restored state the arrays that `rotates` (the contact laws
    /// apply torques) and `wall_history` (walls with contact history, if
    /// any) ask for, and recomputes the inverse inertias from the masses:
    /// a state resumed under changed laws or materials.
    pub fn conform(&mut self, rotates: bool, wall_history: Option<usize>) {
        if rotates && !self.rotates() {
            self.enable_rotation(vec![Vec3::zeros(); self.len()]);
        } else if self.rotates() {
            self.inv_inertia = (0..self.len()).map(|k| self.inv_inertia_of(k)).collect();
        }
        match wall_history {
            Some(walls) if walls != self.wall_count || self.wall_contacts.len() != walls * self.len() => {
                self.enable_wall_history(walls);
            }
            Some(_) => {}
            None => {
                self.wall_contacts.clear();
                self.wall_count = 0;
            }
        }
    }

    /// Slot of each id: `slot_of[id] = slot` (ids of lost particles map to None).
    pub fn slots_by_id(&self, id_count: usize) -> Vec<Option<usize>> {
        let mut slots = vec![None; id_count];
        for (slot, &id) in self.id.iter().enumerate() {
            slots[id as usize] = Some(slot);
        }
        slots
    }
}

impl Persist for Particles {
    fn save(&self, out: &mut Encoder) {
        out.section("particles");
        out.values(&self.id);
        out.values(&self.material);
        for v in [&self.radius, &self.mass, &self.inv_mass, &self.speed, &self.relaxation_time, &self.first_contact] {
            out.values(v);
        }
        for v in [&self.position, &self.position_low, &self.velocity, &self.force] {
            out.values(v);
        }
        for v in [&self.fluid_velocity, &self.fluid_acceleration, &self.drag_impulse, &self.interval_start_velocity] {
            out.values(v);
        }
        out.values(&self.drag_factor);
        out.values(&self.held);
        out.values(&self.angular_velocity);
        out.values(&self.torque);
        out.values(&self.inv_inertia);
        out.values(&self.fluid_spin);
        out.values(&self.wall_contacts);
        out.value(self.wall_count as u64);
        out.value(self.ghosts_below as u64);
        out.value(self.ghosts_above as u64);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("particles")?;
        input.values_into(&mut self.id)?;
        input.values_into(&mut self.material)?;
        for v in [
            &mut self.radius,
            &mut self.mass,
            &mut self.inv_mass,
            &mut self.speed,
            &mut self.relaxation_time,
            &mut self.first_contact,
        ] {
            input.values_into(v)?;
        }
        for v in [&mut self.position, &mut self.position_low, &mut self.velocity, &mut self.force] {
            input.values_into(v)?;
        }
        for v in [
            &mut self.fluid_velocity,
            &mut self.fluid_acceleration,
            &mut self.drag_impulse,
            &mut self.interval_start_velocity,
        ] {
            input.values_into(v)?;
        }
        input.values_into(&mut self.drag_factor)?;
        input.values_into(&mut self.held)?;
        input.values_into(&mut self.angular_velocity)?;
        input.values_into(&mut self.torque)?;
        input.values_into(&mut self.inv_inertia)?;
        input.values_into(&mut self.fluid_spin)?;
        input.values_into(&mut self.wall_contacts)?;
        self.wall_count = input.value::<u64>()? as usize;
        self.ghosts_below = input.value::<u64>()? as usize;
        self.ghosts_above = input.value::<u64>()? as usize;
        if self.ghosts_below + self.ghosts_above > self.id.len() {
            return Err(StateError("the stored ghost counts exceed the particles".into()));
        }
        // A case resumed under `--force` may keep its centres otherwise than
        // the run that was checkpointed.
        if self.plain_centres && !self.position_low.is_empty() {
            self.use_plain_centres();
        } else if !self.plain_centres && self.position_low.is_empty() {
            self.position_low = vec![Vec3::zeros(); self.position.len()];
        }
        self.check_lengths()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Particles come back from their encoding bit for bit; arrays of
    /// another length than the particles' are refused, not read past.
    #[test]
    fn a_restored_state_is_the_saved_one_and_short_arrays_are_refused() {
        let mut p = Particles::default();
        p.push(0, 1e-4, 2500.0, Vec3::new(1e-3, 2e-3, 3e-3), Vec3::new(0.0, 0.0, -1e-2));
        p.push(1, 2e-4, 1000.0, Vec3::new(4e-3, 2e-3, 3e-3), Vec3::zeros());
        p.enable_rotation(vec![Vec3::new(1.0, 0.0, 0.0); 2]);
        p.enable_wall_history(3);
        p.enable_coupling();
        let save = |p: &Particles| {
            let mut out = Encoder::new();
            p.save(&mut out);
            out.into_bytes()
        };
        let restore = |bytes: &[u8]| {
            let mut fresh = Particles::default();
            fresh.restore(&mut Decoder::new(bytes)).map(|()| fresh)
        };
        assert_eq!(save(&restore(&save(&p)).expect("a sound state")), save(&p));
        for cut in 0..4 {
            let mut bad = p.clone();
            match cut {
                0 => drop(bad.mass.pop()),
                1 => drop(bad.drag_factor.pop()),
                2 => drop(bad.torque.pop()),
                _ => drop(bad.wall_contacts.pop()),
            }
            assert!(restore(&save(&bad)).is_err(), "array {cut} one short");
        }
    }
}
