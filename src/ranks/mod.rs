//! A run on several ranks: the box is cut among them in x and y
//! ([`layout`]); each rank owns the particles in its sub-box, integrates
//! them, and holds copies (ghosts) of the others' particles within a
//! neighbour cut-off plus skin of it, refreshed every step.
//!
//! A pair of particles on two ranks is computed once, by the lower of the
//! two ranks, which sends the reaction back to the owner of its ghost (a
//! half list with Newton's third law across ranks, as LAMMPS's
//! `newton on`), so every pair and its history live on one rank and the
//! contact statistics sum exactly. The slots of a rank are laid out as
//! `[ghosts of lower ranks | owned | ghosts of higher ranks]`: the
//! neighbour list's half list (later slots) then holds exactly the pairs
//! this rank computes, and the force loop runs unchanged.
//!
//! At a neighbour rebuild, decided together: the cuts are rebalanced when
//! the particle counts drift apart, particles that left their sub-box move
//! to their new owner with every contact state they carry, and the ghosts
//! are chosen afresh. See `docs/architecture.md`.

pub mod comm;
pub mod layout;

use crate::contact_state::ContactState;
use crate::geometry::Vec3;
use crate::particles::{Particles, RecordFormat};
use crate::persist::{Decoder, Encoder, Persist, StateError};
use crate::walls::Domain;
pub use comm::{Comm, Traffic};
pub use layout::Layout;
use std::collections::HashMap;

/// The counts drift apart enough to rebalance at a rebuild when the
/// largest exceeds the mean by this factor (LAMMPS's `fix balance` threshold).
const REBALANCE_ABOVE: f64 = 1.05;

/// How evenly the particles were spread, max / mean owned particles.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Imbalance {
    /// At the last rebuild.
    pub last: f64,
    /// The largest seen at a rebuild.
    pub max: f64,
    /// Summed over rebuilds (for the mean).
    pub sum: f64,
    /// Rebuilds measured.
    pub rebuilds: u64,
    /// Rebalances made.
    pub rebalances: u64,
}

/// One rank's part of a decomposed run.
#[derive(Debug)]
pub struct Decomposition {
    /// The ranks.
    pub comm: Comm,
    /// The cuts.
    pub layout: Layout,
    format: RecordFormat,
    /// The other ranks within a ghost reach, ascending.
    partners: Vec<usize>,
    /// Per partner, the owned slots sent to it as ghosts, in message order.
    send: Vec<Vec<u32>>,
    /// Per partner, the ghost slots its messages fill, in message order.
    receive: Vec<Vec<u32>>,
    /// The particle balance.
    pub imbalance: Imbalance,
    agreed: Option<AgreedTraffic>,
}

/// What the ranks sent per step, over the run so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AgreedTraffic {
    /// Point-to-point messages a rank sent per step: mean and largest over the ranks.
    pub messages_per_step: [f64; 2],
    /// Their payload per step, bytes: mean and largest over the ranks.
    pub bytes_per_step: [f64; 2],
    /// All-reduce calls per step.
    pub reductions_per_step: f64,
}

/// Contacts keyed by ids, as a rebuild carries them: (lower id, higher id,
/// state seen from the lower id).
pub type Contacts = Vec<(u32, u32, ContactState)>;

impl Decomposition {
    /// The decomposition of `domain` among `comm`'s ranks, `along_z` of
    /// them along z, for particles of the run's `format`, with ghost reach
    /// `reach` (m) and largest diameter `max_diameter` (m).
    pub fn new(
        comm: Comm,
        domain: &Domain,
        along_z: usize,
        format: RecordFormat,
        reach: f64,
        max_diameter: f64,
    ) -> Result<Decomposition, String> {
        let layout = Layout::new(domain, comm.size(), along_z, reach, max_diameter)?;
        let partners = layout.neighbours(comm.rank());
        Ok(Decomposition {
            comm,
            layout,
            format,
            partners,
            send: Vec::new(),
            receive: Vec::new(),
            imbalance: Imbalance::default(),
            agreed: None,
        })
    }

    /// This rank.
    pub fn rank(&self) -> usize {
        self.comm.rank()
    }

    /// The layout of this run's particle records.
    pub fn format(&self) -> RecordFormat {
        self.format
    }

    /// Every rank's `spheres` (centre, m; radius, m), on every rank, in rank
    /// order.
    pub fn all_gather_spheres(&self, spheres: &[(Vec3, f64)]) -> Vec<(Vec3, f64)> {
        let mine: Vec<f64> = spheres.iter().flat_map(|(x, r)| [x.x, x.y, x.z, *r]).collect();
        let mut all = self.comm.gather(&mine).map(|parts| parts.concat()).unwrap_or_default();
        self.comm.broadcast(&mut all);
        all.chunks_exact(4).map(|c| (Vec3::new(c[0], c[1], c[2]), c[3])).collect()
    }

    /// Keeps the particles this rank owns (every rank built them all).
    pub fn keep_owned(&self, p: &mut Particles) {
        let keep: Vec<bool> = p.position.iter().map(|x| self.layout.owner(x) == self.rank()).collect();
        p.retain(&keep);
    }

    /// Removes the ghosts, keeping the owned slots in order.
    pub fn strip_ghosts(&self, p: &mut Particles) {
        if p.ghosts_below + p.ghosts_above > 0 {
            let order: Vec<u32> = (p.owned().start as u32..p.owned().end as u32).collect();
            p.permute(&order);
            p.ghosts_below = 0;
            p.ghosts_above = 0;
        }
    }

    /// At a rebuild, on owned slots only (ghosts stripped): measures the
    /// balance and rebalances the cuts if it drifted; returns the number of
    /// particles that left through open faces on every rank together,
    /// given this rank's `leaving`.
    pub fn balance(&mut self, p: &Particles, leaving: usize) -> usize {
        let n = p.len() as f64;
        let mut most = [n];
        self.comm.max(&mut most);
        let mut totals = [n, leaving as f64];
        self.comm.sum(&mut totals);
        let mean = totals[0] / self.comm.size() as f64;
        let ratio = if mean > 0.0 { most[0] / mean } else { 1.0 };
        let b = &mut self.imbalance;
        b.last = ratio;
        b.max = b.max.max(ratio);
        b.sum += ratio;
        b.rebuilds += 1;
        if ratio > REBALANCE_ABOVE {
            let bins = [0, 1, 2].map(|a| self.layout.bins(a));
            let first = [0, bins[0], bins[0] + bins[1]];
            let mut h = vec![0.0; bins.iter().sum()];
            for x in &p.position {
                for a in (0..3).filter(|&a| bins[a] > 0) {
                    h[first[a] + self.layout.bin(a, x[a])] += 1.0;
                }
            }
            self.comm.sum(&mut h);
            let histogram = [0, 1, 2].map(|a| h[first[a]..first[a] + bins[a]].to_vec());
            let before = self.layout.cuts.clone();
            self.layout.rebalance(&histogram);
            if self.layout.cuts != before {
                self.imbalance.rebalances += 1;
                self.partners = self.layout.neighbours(self.rank());
            }
        }
        totals[1] as usize
    }

    /// Sends the owned particles that now lie in another rank's sub-box to
    /// it, with the contacts they anchor (those of `contacts` whose owned
    /// particle here is the one leaving), and takes in those sent here.
    /// Returns the contacts now here. Ghosts must be stripped.
    pub fn migrate(&self, p: &mut Particles, contacts: Contacts) -> Result<Contacts, String> {
        let me = self.rank();
        let owners: Vec<usize> = p.position.iter().map(|x| self.layout.owner(x)).collect();
        let mut outgoing: Vec<Vec<f64>> = vec![Vec::new(); self.partners.len()];
        let slot_of_partner = |rank: usize| self.partners.binary_search(&rank).ok();
        let mut counts = vec![0usize; self.partners.len()];
        let mut bodies: Vec<Vec<f64>> = vec![Vec::new(); self.partners.len()];
        for (k, &owner) in owners.iter().enumerate() {
            if owner == me {
                continue;
            }
            let Some(to) = slot_of_partner(owner) else {
                return Err(format!(
                    "particle {} moved from rank {me} to rank {owner}, which is not next to it",
                    p.id[k]
                ));
            };
            counts[to] += 1;
            p.write_record(k, &self.format, &mut bodies[to]);
        }
        let index: HashMap<u32, usize> = p.id.iter().enumerate().map(|(k, &id)| (id, k)).collect();
        let mut kept = Vec::new();
        let mut anchored: Vec<Vec<f64>> = vec![Vec::new(); self.partners.len()];
        for (a, b, state) in contacts {
            // The pair was computed here, so one of the two is owned here.
            let anchor = index.get(&a).or(index.get(&b)).copied();
            match anchor.map(|k| owners[k]) {
                Some(owner) if owner != me => {
                    if let Some(to) = slot_of_partner(owner) {
                        let out = &mut anchored[to];
                        out.extend_from_slice(&[a as f64, b as f64]);
                        state.write_to(out);
                    }
                }
                Some(_) => kept.push((a, b, state)),
                None => {}
            }
        }
        for (k, out) in outgoing.iter_mut().enumerate() {
            out.push(counts[k] as f64);
            out.append(&mut bodies[k]);
            out.append(&mut anchored[k]);
        }
        let keep: Vec<bool> = owners.iter().map(|&o| o == me).collect();
        p.retain(&keep);
        for message in self.comm.exchange(&self.partners, &outgoing) {
            let count = message[0] as usize;
            let mut at = 1;
            for _ in 0..count {
                at += p.push_record(&message[at..], &self.format);
            }
            kept.extend(read_contacts(&message[at..]));
        }
        Ok(kept)
    }

    /// Chooses the ghosts afresh: sends each partner a record of every
    /// owned particle within a ghost reach of its sub-box, appends the
    /// records received, lower ranks' then higher ranks', and returns where
    /// each slot should be binned (the ghosts at their images nearest this
    /// sub-box) with the owner of each slot. Call on owned slots only.
    pub fn gather_ghosts(&mut self, p: &mut Particles) -> (Vec<Vec3>, Vec<usize>) {
        let me = self.rank();
        self.send = self
            .partners
            .iter()
            .map(|&s| (0..p.len() as u32).filter(|&k| self.layout.near(s, &p.position[k as usize])).collect())
            .collect();
        let outgoing: Vec<Vec<f64>> = self
            .send
            .iter()
            .map(|slots| {
                let mut out = Vec::new();
                for &k in slots {
                    p.write_record(k as usize, &self.format, &mut out);
                }
                out
            })
            .collect();
        let received = self.comm.exchange(&self.partners, &outgoing);
        let owned = p.len();
        let mut owner = vec![me; owned];
        self.receive = vec![Vec::new(); self.partners.len()];
        let (mut below, mut above) = (0, 0);
        // Lower partners first: their ghosts go below the owned slots.
        for pass in [true, false] {
            for (k, message) in received.iter().enumerate() {
                if (self.partners[k] < me) != pass {
                    continue;
                }
                let mut at = 0;
                while at < message.len() {
                    self.receive[k].push(p.len() as u32);
                    owner.push(self.partners[k]);
                    at += p.push_record(&message[at..], &self.format);
                    if pass {
                        below += 1;
                    } else {
                        above += 1;
                    }
                }
            }
        }
        let bin_at = (0..p.len())
            .map(|k| if k < owned { p.position[k] } else { self.layout.local_image(me, &p.position[k]) })
            .collect();
        // The neighbour build lays the blocks out; it is told their sizes
        // through these counts, over the appended order [owned | below | above].
        p.ghosts_below = below;
        p.ghosts_above = above;
        (bin_at, owner)
    }

    /// Follows the neighbour build's reordering of the slots: new slot `k`
    /// holds old slot `order[k]`.
    pub fn renumber(&mut self, order: &[u32]) {
        let mut new_of = vec![0u32; order.len()];
        for (k, &old) in order.iter().enumerate() {
            new_of[old as usize] = k as u32;
        }
        for list in self.send.iter_mut().chain(self.receive.iter_mut()) {
            for slot in list.iter_mut() {
                *slot = new_of[*slot as usize];
            }
        }
    }

    /// Sends each contact to the rank that computes it (the lower of its
    /// particles' owners, `owner` of the slots holding ids `id`); returns
    /// the contacts this rank computes.
    pub fn route_contacts(&self, contacts: Contacts, id: &[u32], owner: &[usize]) -> Contacts {
        let me = self.rank();
        let owner_of: HashMap<u32, usize> = id.iter().zip(owner).map(|(&i, &o)| (i, o)).collect();
        let mut kept = Vec::new();
        let mut outgoing: Vec<Vec<f64>> = vec![Vec::new(); self.partners.len()];
        for (a, b, state) in contacts {
            let (Some(&oa), Some(&ob)) = (owner_of.get(&a), owner_of.get(&b)) else { continue };
            let computes = oa.min(ob);
            if computes == me {
                kept.push((a, b, state));
            } else if let Ok(to) = self.partners.binary_search(&computes) {
                outgoing[to].extend_from_slice(&[a as f64, b as f64]);
                state.write_to(&mut outgoing[to]);
            }
        }
        for message in self.comm.exchange(&self.partners, &outgoing) {
            kept.extend(read_contacts(&message));
        }
        kept.sort_unstable_by_key(|&(a, b, _)| (a, b));
        kept
    }

    /// Refreshes every ghost from its owner: centre, velocity, speed,
    /// contact force and (rotating runs) spin and torque, as they are after
    /// the owner's drift.
    pub fn refresh_ghosts(&self, p: &mut Particles) {
        let f = &self.format;
        let outgoing: Vec<Vec<f64>> = self
            .send
            .iter()
            .map(|slots| {
                let mut out = Vec::with_capacity(slots.len() * dynamic_len(f));
                for &k in slots {
                    let k = k as usize;
                    out.extend_from_slice(p.position[k].as_slice());
                    if f.compensated {
                        out.extend_from_slice(p.position_low[k].as_slice());
                    }
                    out.extend_from_slice(p.velocity[k].as_slice());
                    out.push(p.speed[k]);
                    out.extend_from_slice(p.force[k].as_slice());
                    if f.rotates {
                        out.extend_from_slice(p.angular_velocity[k].as_slice());
                        out.extend_from_slice(p.torque[k].as_slice());
                    }
                }
                out
            })
            .collect();
        let received = self.comm.exchange(&self.partners, &outgoing);
        let v = |m: &[f64], at: usize| Vec3::new(m[at], m[at + 1], m[at + 2]);
        for (slots, message) in self.receive.iter().zip(&received) {
            let mut at = 0;
            for &k in slots {
                let k = k as usize;
                p.position[k] = v(message, at);
                at += 3;
                if f.compensated {
                    p.position_low[k] = v(message, at);
                    at += 3;
                }
                p.velocity[k] = v(message, at);
                p.speed[k] = message[at + 3];
                p.force[k] = v(message, at + 4);
                at += 7;
                if f.rotates {
                    p.angular_velocity[k] = v(message, at);
                    p.torque[k] = v(message, at + 3);
                    at += 6;
                }
            }
        }
    }

    /// Sends the forces (and torques, and first-contact times) that this
    /// rank's pairs put on the ghosts of higher ranks back to their owners,
    /// and adds those the lower ranks' pairs put on this rank's particles.
    pub fn return_ghost_forces(&self, p: &mut Particles) {
        let me = self.rank();
        let rotates = self.format.rotates;
        let outgoing: Vec<Vec<f64>> = self
            .receive
            .iter()
            .zip(&self.partners)
            .map(|(slots, &s)| {
                let mut out = Vec::new();
                if s > me {
                    for &k in slots {
                        let k = k as usize;
                        out.extend_from_slice(p.force[k].as_slice());
                        if rotates {
                            out.extend_from_slice(p.torque[k].as_slice());
                        }
                        out.push(p.first_contact[k]);
                    }
                }
                out
            })
            .collect();
        let received = self.comm.exchange(&self.partners, &outgoing);
        let v = |m: &[f64], at: usize| Vec3::new(m[at], m[at + 1], m[at + 2]);
        for ((slots, message), &s) in self.send.iter().zip(&received).zip(&self.partners) {
            if s > me {
                continue;
            }
            let mut at = 0;
            for &k in slots {
                let k = k as usize;
                p.force[k] += v(message, at);
                at += 3;
                if rotates {
                    p.torque[k] += v(message, at);
                    at += 3;
                }
                let began = message[at];
                at += 1;
                if !began.is_nan() && (p.first_contact[k].is_nan() || began < p.first_contact[k]) {
                    p.first_contact[k] = began;
                }
            }
        }
    }

    /// Every rank's owned particles' records, on rank 0, sorted by id, as
    /// one [`Particles`] (None on the other ranks).
    pub fn gather_particles(&self, p: &Particles, like: &Particles) -> Option<Particles> {
        let mut mine = Vec::new();
        for k in p.owned() {
            p.write_record(k, &self.format, &mut mine);
        }
        let all = self.comm.gather(&mine)?;
        let mut gathered = like.clone();
        gathered.ghosts_below = 0;
        gathered.ghosts_above = 0;
        for message in all {
            let mut at = 0;
            while at < message.len() {
                at += gathered.push_record(&message[at..], &self.format);
            }
        }
        let mut order: Vec<u32> = (0..gathered.len() as u32).collect();
        order.sort_unstable_by_key(|&k| gathered.id[k as usize]);
        gathered.permute(&order);
        Some(gathered)
    }

    /// Agrees on the traffic per step over `steps` steps over the ranks (a
    /// collective call): afterwards [`Self::traffic`] gives the mean and the
    /// largest.
    pub fn agree_on_traffic(&mut self, steps: u64) {
        let t = self.comm.traffic();
        let steps = steps.max(1) as f64;
        let mine = [t.messages as f64 / steps, t.bytes as f64 / steps, t.reductions as f64 / steps];
        let mut mean = mine;
        self.comm.sum(&mut mean);
        let mut most = mine;
        self.comm.max(&mut most);
        let size = self.comm.size() as f64;
        self.agreed = Some(AgreedTraffic {
            messages_per_step: [mean[0] / size, most[0]],
            bytes_per_step: [mean[1] / size, most[1]],
            reductions_per_step: mean[2] / size,
        });
    }

    /// The traffic agreed on last (None before [`Self::agree_on_traffic`]).
    pub fn traffic(&self) -> Option<AgreedTraffic> {
        self.agreed
    }
}

impl Persist for Decomposition {
    /// The cuts, the partners, the ghost lists, the balance and the traffic
    /// so far: what the next step reads, and what the summary reports.
    fn save(&self, out: &mut Encoder) {
        out.section("ranks");
        out.value(self.comm.size() as u64);
        for cuts in &self.layout.cuts {
            out.values(cuts);
        }
        let partners: Vec<u64> = self.partners.iter().map(|&p| p as u64).collect();
        out.values(&partners);
        for list in self.send.iter().chain(&self.receive) {
            out.values(list);
        }
        let b = &self.imbalance;
        out.values(&[b.last, b.max, b.sum]);
        out.values(&[b.rebuilds, b.rebalances]);
        let t = self.comm.traffic();
        out.values(&[t.messages, t.bytes, t.reductions, t.reduced_values]);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("ranks")?;
        if input.value::<u64>()? as usize != self.comm.size() {
            return Err(StateError("the checkpoint was written on another number of ranks".into()));
        }
        let cuts = [input.values::<f64>()?, input.values::<f64>()?, input.values::<f64>()?];
        if (0..3).any(|a| cuts[a].len() != self.layout.cuts[a].len()) {
            return Err(StateError("the stored cuts do not fit this decomposition".into()));
        }
        self.layout.cuts = cuts;
        self.partners = input.values::<u64>()?.into_iter().map(|p| p as usize).collect();
        if self.partners.iter().any(|&p| p >= self.comm.size() || p == self.rank()) {
            return Err(StateError("the stored partner ranks are out of range".into()));
        }
        let lists = (0..2 * self.partners.len()).map(|_| input.values::<u32>()).collect::<Result<Vec<_>, _>>()?;
        let (send, receive) = lists.split_at(self.partners.len());
        self.send = send.to_vec();
        self.receive = receive.to_vec();
        let [last, max, sum] = input.values::<f64>()?[..] else {
            return Err(StateError("the stored balance is incomplete".into()));
        };
        let [rebuilds, rebalances] = input.values::<u64>()?[..] else {
            return Err(StateError("the stored balance is incomplete".into()));
        };
        self.imbalance = Imbalance { last, max, sum, rebuilds, rebalances };
        let [messages, bytes, reductions, reduced_values] = input.values::<u64>()?[..] else {
            return Err(StateError("the stored traffic is incomplete".into()));
        };
        self.comm.set_traffic(Traffic { messages, bytes, reductions, reduced_values });
        Ok(())
    }
}

impl Decomposition {
    /// Checks that the ghost lists of a restored rank name slots of `p`.
    pub fn check_slots(&self, p: &Particles) -> Result<(), StateError> {
        let n = p.len() as u32;
        if self.send.iter().chain(&self.receive).flatten().any(|&k| k >= n) {
            return Err(StateError("the stored ghost lists name slots beyond the particles".into()));
        }
        Ok(())
    }
}

/// Doubles per ghost in a refresh.
fn dynamic_len(f: &RecordFormat) -> usize {
    3 + if f.compensated { 3 } else { 0 } + 7 + if f.rotates { 6 } else { 0 }
}

/// The contacts of a message: (a, b, state) records to its end.
fn read_contacts(message: &[f64]) -> impl Iterator<Item = (u32, u32, ContactState)> + '_ {
    message.chunks_exact(2 + ContactState::VALUES).map(|c| (c[0] as u32, c[1] as u32, ContactState::read_from(&c[2..])))
}
