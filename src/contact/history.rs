//! Contact history: the pairs' [`ContactState`]s beside the neighbour list,
//! and their hand-over across neighbour-list rebuilds, which permute the
//! slots and rebuild the pair list.
//!
//! A pair's state sits beside its entry in the half list
//! ([`NeighborList::later_of`]), so the force loop reads and writes it in
//! order. A contact is continuing when it was in touch at the previous force
//! evaluation (`seen`); any other state is stale and starts from zero, so
//! pairs that drift apart never need their state cleared. Only a case with a
//! tangential, rolling or adhesion law allocates any of this.

use crate::contact_state::ContactState;
use crate::neighbors::NeighborList;

/// The states of the pairs of the current neighbour list.
#[derive(Debug, Clone, Default)]
pub struct PairHistory {
    /// One per half-list entry, in the list's order.
    pub states: Vec<ContactState>,
}

/// Contacts carried over a rebuild, keyed by particle ids.
pub struct Carried {
    /// (lower id << 32 | higher id, state seen from the lower id), sorted.
    contacts: Vec<(u64, ContactState)>,
}

impl Carried {
    /// The carried contacts: (lower id, higher id, state seen from the
    /// lower id), ordered by the ids.
    pub fn contacts(&self) -> impl Iterator<Item = (u32, u32, ContactState)> + '_ {
        self.contacts.iter().map(|&(k, state)| ((k >> 32) as u32, (k & 0xffff_ffff) as u32, state))
    }

    /// Contacts given as (lower id, higher id, state seen from the lower id).
    pub fn from_contacts(contacts: Vec<(u32, u32, ContactState)>) -> Carried {
        let mut contacts: Vec<(u64, ContactState)> = contacts.into_iter().map(|(a, b, s)| (key(a, b), s)).collect();
        contacts.sort_unstable_by_key(|c| c.0);
        Carried { contacts }
    }
}

fn key(a: u32, b: u32) -> u64 {
    ((a.min(b) as u64) << 32) | a.max(b) as u64
}

impl PairHistory {
    /// The contacts touching at evaluation `last` (the latest), keyed by the
    /// ids `id` of the slots the list was built over (slots beyond the
    /// list's, appended since, have no pairs in it).
    pub fn carry(&self, neighbors: &NeighborList, id: &[u32], last: u64) -> Carried {
        let mut contacts = Vec::new();
        if !self.states.is_empty() && self.states.len() == neighbors.pair_count() {
            assert!(id.len() >= neighbors.slot_count(), "particles were removed before their contacts were carried");
            for i in 0..neighbors.slot_count() {
                let start = neighbors.pair_start(i);
                for (k, &j) in neighbors.later_of(i).iter().enumerate() {
                    let state = self.states[start + k];
                    if state.seen == last && last > 0 {
                        let (a, b) = (id[i], id[j as usize]);
                        contacts.push((key(a, b), if a < b { state } else { state.reversed() }));
                    }
                }
            }
        }
        contacts.sort_unstable_by_key(|c| c.0);
        Carried { contacts }
    }

    /// Lays the carried contacts onto the rebuilt list, whose slots hold the
    /// ids `id`; pairs that are not carried start stale.
    pub fn restore(&mut self, carried: Carried, neighbors: &NeighborList, id: &[u32], id_count: usize) {
        self.states.clear();
        self.states.resize(neighbors.pair_count(), ContactState::default());
        let mut slot_of = vec![u32::MAX; id_count];
        for (slot, &i) in id.iter().enumerate() {
            slot_of[i as usize] = slot as u32;
        }
        for (k, state) in carried.contacts {
            let (a, b) = ((k >> 32) as usize, (k & 0xffff_ffff) as usize);
            let (sa, sb) = (slot_of[a], slot_of[b]);
            if sa == u32::MAX || sb == u32::MAX {
                continue; // a particle left the box
            }
            let (first, second) = (sa.min(sb), sa.max(sb));
            let later = neighbors.later_of(first as usize);
            if let Ok(position) = later.binary_search(&second) {
                // Stored from the lower id; the first slot may hold the higher.
                let state = if sa == first { state } else { state.reversed() };
                self.states[neighbors.pair_start(first as usize) + position] = state;
            }
        }
    }
}
