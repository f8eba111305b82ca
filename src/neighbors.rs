//! Neighbour search: a Verlet list with a skin, built from cell lists.
//!
//! Each rebuild bins the particles into cells at least one cut-off wide,
//! sorts the particle arrays by cell (so neighbours are close in memory) and
//! stores, for every particle, all others within r_i + r_j + skin in one
//! compressed array. The list stays valid until some particle has moved
//! half a skin. Each particle's neighbours are stored in ascending slot
//! order, so the same array serves as a full list ([`NeighborList::of`]) and,
//! from a per-particle split on, as a half list of the later slots
//! ([`NeighborList::later_of`]) that holds each pair once for the force loop.

use crate::cells::CellGrid;
use crate::geometry::Vec3;
use crate::particles::Particles;
use crate::persist::{Decoder, Encoder, Persist, StateError};
use crate::walls::Domain;
use rayon::prelude::*;

/// Most cells of the list (each rebuild fills two arrays of one `u32` per
/// cell): a few spheres in a large box share wider cells, 128 MB at most.
const MAX_CELLS: usize = 1 << 24;

/// A run of cell-sorted slots from `first` on: the slots of cell `c` are
/// `first + start[c] .. first + start[c + 1]`.
struct Block {
    first: usize,
    start: Vec<u32>,
}

/// Verlet neighbour list over cell lists.
#[derive(Debug, Clone)]
pub struct NeighborList {
    skin: f64,
    /// Cell width at least: the largest diameter plus the skin, m.
    cut: f64,
    /// Cells at least one cut-off wide.
    cells: CellGrid,
    offsets: Vec<u32>,
    /// Per slot, where its neighbours with higher slots begin in `neighbors`.
    later: Vec<u32>,
    /// Per slot (and one past the last), the number of half-list entries of
    /// the slots before it: the index of its first pair in pair-aligned
    /// arrays such as the contact history.
    pair_starts: Vec<u32>,
    neighbors: Vec<u32>,
    /// The half list flattened: pair p joins slot `pair_first[p]` to its
    /// later neighbour `pair_second[p]`, in pair-index order, so the force
    /// loop runs over pairs without a loop per particle.
    pair_first: Vec<u32>,
    pair_second: Vec<u32>,
    /// Per slot, bit w set if wall w of the domain is within r + skin.
    wall_mask: Vec<u8>,
    /// The slots with a nonzero wall mask, ascending.
    near_walls: Vec<u32>,
    reference: Vec<Vec3>,
    /// Number of builds so far.
    pub builds: u64,
}

impl NeighborList {
    /// A list for particles up to `max_diameter` (m) with a `skin` (m).
    pub fn new(domain: &Domain, max_diameter: f64, skin: f64) -> NeighborList {
        NeighborList {
            skin,
            cut: max_diameter + skin,
            cells: CellGrid::new(domain.min, domain.lengths(), domain.periodic, max_diameter + skin, MAX_CELLS),
            offsets: vec![0],
            later: Vec::new(),
            pair_starts: vec![0],
            neighbors: Vec::new(),
            pair_first: Vec::new(),
            pair_second: Vec::new(),
            wall_mask: Vec::new(),
            near_walls: Vec::new(),
            reference: Vec::new(),
            builds: 0,
        }
    }

    /// Neighbours of slot `i`.
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        &self.neighbors[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Neighbours of slot `i` with a higher slot, ascending: every pair
    /// appears in exactly one of these lists.
    #[inline(always)]
    pub fn later_of(&self, i: usize) -> &[u32] {
        &self.neighbors[self.later[i] as usize..self.offsets[i + 1] as usize]
    }

    /// Index of slot `i`'s first pair (its first [`NeighborList::later_of`]
    /// entry) in pair-aligned arrays; slots `a..b` own the pairs
    /// `pair_start(a)..pair_start(b)`.
    #[inline(always)]
    pub fn pair_start(&self, i: usize) -> usize {
        self.pair_starts[i] as usize
    }

    /// Number of slots at the last build: every slot the list holds is
    /// below it.
    pub fn slot_count(&self) -> usize {
        self.pair_starts.len() - 1
    }

    /// Number of pairs (half-list entries).
    pub fn pair_count(&self) -> usize {
        self.pair_starts.last().map_or(0, |&n| n as usize)
    }

    /// Bit mask of the walls near slot `i` (bit w: `domain.walls[w]`).
    #[inline(always)]
    pub fn walls_of(&self, i: usize) -> u8 {
        self.wall_mask[i]
    }

    /// The pairs `pairs` (pair indices): their earlier and their later
    /// slots.
    #[inline(always)]
    pub fn pairs(&self, pairs: std::ops::Range<usize>) -> (&[u32], &[u32]) {
        (&self.pair_first[pairs.clone()], &self.pair_second[pairs])
    }

    /// The slots among `slots` that have walls near (a nonzero
    /// [`NeighborList::walls_of`]), ascending.
    pub fn near_walls(&self, slots: std::ops::Range<usize>) -> &[u32] {
        let from = self.near_walls.partition_point(|&k| (k as usize) < slots.start);
        let to = self.near_walls.partition_point(|&k| (k as usize) < slots.end);
        &self.near_walls[from..to]
    }

    /// The skin, m.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Total number of listed (i, j) entries.
    pub fn entries(&self) -> usize {
        self.neighbors.len()
    }

    /// Centres at the last build, m (empty before the first). The list is
    /// exact while no particle has moved more than half the skin from here.
    pub fn reference(&self) -> &[Vec3] {
        &self.reference
    }

    /// Sorts the particles by cell and rebuilds the list. Positions must be
    /// wrapped into the box along periodic axes.
    pub fn build(&mut self, p: &mut Particles, domain: &Domain, parallel: bool) {
        let sorted = self.cells.sort(&p.position, parallel);
        p.permute(&sorted.order);
        let sorted_cells: Vec<u32> = sorted.order.iter().map(|&k| sorted.cell[k as usize]).collect();
        let blocks = [Block { first: 0, start: sorted.start }];
        self.list(p, domain, parallel, &sorted_cells, &blocks, 0..p.len());
    }

    /// The build of a rank of a decomposed run, whose slots arrive as
    /// `[owned | ghosts below | ghosts above]` with `p.ghosts_below` and
    /// `p.ghosts_above` giving the two ghost blocks' sizes: sorts each block
    /// by cell (binning slot `k` at `bin_at[k]`), lays them out as
    /// `[ghosts below | owned | ghosts above]` and lists the owned slots'
    /// neighbours (the ghosts get none, so no pair of two ghosts is
    /// listed, and a pair with a ghost below is not in the half list).
    /// Returns the order applied: new slot `k` held old slot `order[k]`.
    pub fn build_ranked(&mut self, p: &mut Particles, domain: &Domain, parallel: bool, bin_at: &[Vec3]) -> Vec<u32> {
        let (below, above) = (p.ghosts_below, p.ghosts_above);
        let owned = p.len() - below - above;
        let ranges = [owned..owned + below, 0..owned, owned + below..p.len()];
        let mut order = Vec::with_capacity(p.len());
        let mut sorted_cells = Vec::with_capacity(p.len());
        let mut blocks = Vec::with_capacity(3);
        for range in ranges {
            let sorted = self.cells.sort(&bin_at[range.clone()], parallel);
            blocks.push(Block { first: order.len(), start: sorted.start });
            order.extend(sorted.order.iter().map(|&k| k + range.start as u32));
            sorted_cells.extend(sorted.order.iter().map(|&k| sorted.cell[k as usize]));
        }
        p.permute(&order);
        self.list(p, domain, parallel, &sorted_cells, &blocks, below..below + owned);
        order
    }

    /// Replaces the cells by cells over the box `origin .. origin +
    /// lengths`, wrapping along `periodic` (a rank's sub-box and its ghost
    /// layers).
    pub fn set_region(&mut self, origin: Vec3, lengths: Vec3, periodic: [bool; 3]) {
        self.cells = CellGrid::new(origin, lengths, periodic, self.cut, MAX_CELLS);
    }

    /// Lists the neighbours of the slots `listed` (the others get none)
    /// over the cell-sorted `blocks` of slots, ascending, each slot `k`
    /// in cell `sorted_cells[k]`.
    fn list(
        &mut self,
        p: &Particles,
        domain: &Domain,
        parallel: bool,
        sorted_cells: &[u32],
        blocks: &[Block],
        listed: std::ops::Range<usize>,
    ) {
        let lengths = domain.lengths();
        let skin = self.skin;
        let (position, radius) = (&p.position, &p.radius);
        // Each block of slots lists its neighbours into one buffer, so a
        // build allocates per block rather than per particle.
        let list_block = |block: std::ops::Range<usize>| -> (Vec<u32>, Vec<u32>) {
            let (mut out, mut ends) = (Vec::new(), Vec::with_capacity(block.len()));
            for i in block {
                if listed.contains(&i) {
                    let cells = self.cells.neighbors(sorted_cells[i] as usize);
                    for Block { first, start } in blocks {
                        for &nc in cells.as_slice() {
                            for j in start[nc as usize]..start[nc as usize + 1] {
                                let j = first + j as usize;
                                if j == i {
                                    continue;
                                }
                                let cut = radius[i] + radius[j] + skin;
                                if domain.separation(&position[i], &position[j], &lengths).norm_squared() < cut * cut {
                                    out.push(j as u32);
                                }
                            }
                        }
                    }
                }
                ends.push(out.len() as u32);
            }
            (out, ends)
        };
        const BLOCK: usize = 4096;
        let n = p.len();
        let blocks = (0..n.div_ceil(BLOCK)).map(|b| b * BLOCK..((b + 1) * BLOCK).min(n));
        let lists: Vec<(Vec<u32>, Vec<u32>)> = if parallel {
            blocks.collect::<Vec<_>>().into_par_iter().map(list_block).collect()
        } else {
            blocks.map(list_block).collect()
        };
        self.offsets.clear();
        self.offsets.push(0);
        self.later.clear();
        self.pair_starts.clear();
        self.pair_starts.push(0);
        self.pair_first.clear();
        self.pair_second.clear();
        self.neighbors.clear();
        let total: usize = lists.iter().map(|(out, _)| out.len()).sum();
        self.neighbors.reserve(total);
        self.pair_first.reserve(total / 2);
        self.pair_second.reserve(total / 2);
        let mut i = 0;
        for (out, ends) in &lists {
            let mut from = 0;
            for &end in ends {
                let l = &out[from..end as usize];
                from = end as usize;
                // Cells are visited in ascending order and slots are sorted
                // by cell, so each list is ascending and the later slots are
                // a suffix.
                let split = l.partition_point(|&j| (j as usize) < i);
                self.later.push((self.neighbors.len() + split) as u32);
                self.pair_first.extend(std::iter::repeat_n(i as u32, l.len() - split));
                self.pair_second.extend_from_slice(&l[split..]);
                self.neighbors.extend_from_slice(l);
                self.offsets.push(self.neighbors.len() as u32);
                let pairs = self.pair_starts[i] + (l.len() - split) as u32;
                self.pair_starts.push(pairs);
                i += 1;
            }
        }
        self.wall_mask.clear();
        self.wall_mask.extend(p.position.iter().zip(&p.radius).enumerate().map(|(k, (x, &r))| {
            if !listed.contains(&k) {
                return 0;
            }
            domain
                .walls
                .iter()
                .enumerate()
                .filter(|(_, w)| w.distance(x) < r + skin)
                .fold(0u8, |mask, (k, _)| mask | (1 << k))
        }));
        self.near_walls.clear();
        self.near_walls.extend((0..p.len() as u32).filter(|&k| self.wall_mask[k as usize] != 0));
        self.reference.clone_from(&p.position);
        self.builds += 1;
    }
}

impl NeighborList {
    /// Checks that a restored list is one the build could have made: every
    /// index within its arrays, so that no lookup goes out of bounds.
    fn check_structure(&self) -> Result<(), StateError> {
        let slots = self.later.len();
        let fail = || Err(StateError("the stored neighbour list is inconsistent".into()));
        if self.offsets.len() != slots + 1
            || self.pair_starts.len() != slots + 1
            || self.wall_mask.len() != slots
            || self.reference.len() != slots
            || self.offsets.first() != Some(&0)
            || self.pair_starts.first() != Some(&0)
            || self.offsets.last().map(|&o| o as usize) != Some(self.neighbors.len())
            || self.offsets.windows(2).any(|w| w[0] > w[1])
            || self.pair_starts.windows(2).any(|w| w[0] > w[1])
        {
            return fail();
        }
        for i in 0..slots {
            let (start, later, end) = (self.offsets[i], self.later[i], self.offsets[i + 1]);
            if later < start || later > end || self.pair_starts[i + 1] - self.pair_starts[i] != end - later {
                return fail();
            }
        }
        let in_range = |v: &[u32]| v.iter().all(|&j| (j as usize) < slots);
        let pairs = self.pair_count();
        if !in_range(&self.neighbors)
            || !in_range(&self.near_walls)
            || self.pair_first.len() != pairs
            || self.pair_second.len() != pairs
            || !in_range(&self.pair_first)
            || !in_range(&self.pair_second)
        {
            return fail();
        }
        Ok(())
    }
}

impl Persist for NeighborList {
    fn save(&self, out: &mut Encoder) {
        out.section("neighbors");
        for v in [&self.offsets, &self.later, &self.pair_starts, &self.neighbors, &self.pair_first, &self.pair_second] {
            out.values(v);
        }
        out.values(&self.wall_mask);
        out.values(&self.near_walls);
        out.values(&self.reference);
        out.value(self.builds);
    }

    fn restore(&mut self, input: &mut Decoder) -> Result<(), StateError> {
        input.section("neighbors")?;
        for v in [
            &mut self.offsets,
            &mut self.later,
            &mut self.pair_starts,
            &mut self.neighbors,
            &mut self.pair_first,
            &mut self.pair_second,
        ] {
            input.values_into(v)?;
        }
        input.values_into(&mut self.wall_mask)?;
        input.values_into(&mut self.near_walls)?;
        input.values_into(&mut self.reference)?;
        self.builds = input.value()?;
        self.check_structure()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::case::{Boundaries, DomainSpec, Face};
    use rand::{Rng, SeedableRng};

    /// The list must hold exactly the pairs a brute-force O(N^2) search finds,
    /// in ascending order with the later slots apart and flattened into the
    /// pair arrays in pair-index order, for a polydisperse (10:1) set in a
    /// box periodic in x and y, pairs through the periodic faces included.
    #[test]
    fn list_matches_brute_force_with_periodic_polydisperse_particles() {
        let spec = DomainSpec {
            min: [0.0, 0.0, 0.0],
            max: [1.0, 0.7, 1.3],
            boundaries: Boundaries {
                x_min: Face::Periodic,
                x_max: Face::Periodic,
                y_min: Face::Periodic,
                y_max: Face::Periodic,
                ..Default::default()
            },
        };
        let domain = Domain::new(&spec);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let mut p = Particles::default();
        for _ in 0..600 {
            let r = if rng.random_bool(0.1) { 0.05 } else { 0.005 };
            let x = Vec3::new(rng.random_range(0.0..1.0), rng.random_range(0.0..0.7), rng.random_range(0.0..1.3));
            p.push(0, r, 1.0, x, Vec3::zeros());
        }
        let skin = 0.01;
        let mut list = NeighborList::new(&domain, 0.1, skin);
        list.build(&mut p, &domain, true);
        let lengths = domain.lengths();
        let mut wrapped = 0;
        for i in 0..p.len() {
            let mut expected: Vec<u32> = (0..p.len())
                .filter(|&j| {
                    let cut = p.radius[i] + p.radius[j] + skin;
                    j != i && domain.separation(&p.position[i], &p.position[j], &lengths).norm() < cut
                })
                .map(|j| j as u32)
                .collect();
            let got = list.of(i).to_vec();
            expected.sort_unstable();
            assert_eq!(got, expected, "particle {i}");
            let later: Vec<u32> = expected.into_iter().filter(|&j| j as usize > i).collect();
            assert_eq!(list.later_of(i), later, "later neighbours of particle {i}");
            let (first, second) = list.pairs(list.pair_start(i)..list.pair_start(i + 1));
            assert!(first.iter().all(|&k| k as usize == i));
            assert_eq!(second, later, "flattened pairs of particle {i}");
            wrapped += later
                .iter()
                .filter(|&&j| {
                    let (a, b) = (p.position[i], p.position[j as usize]);
                    domain.separation(&a, &b, &lengths) != a - b
                })
                .count();
        }
        assert_eq!(list.pair_first.len(), list.pair_count());
        assert!(wrapped > 0, "the test must cover pairs through the periodic faces");

        // The list comes back from its encoding as it was; one index out of
        // range, or the half list cut short, is refused.
        let save = |list: &NeighborList| {
            let mut out = Encoder::new();
            list.save(&mut out);
            out.into_bytes()
        };
        let restored = |bytes: &[u8]| {
            let mut fresh = NeighborList::new(&domain, 0.1, skin);
            fresh.restore(&mut Decoder::new(bytes)).map(|()| fresh)
        };
        let back = restored(&save(&list)).expect("a sound list");
        assert!(back.neighbors == list.neighbors && back.pair_second == list.pair_second && back.builds == 1);
        let mut bad = list.clone();
        bad.neighbors[3] = p.len() as u32;
        assert!(restored(&save(&bad)).is_err(), "a neighbour index out of range");
        let mut bad = list.clone();
        bad.pair_first.pop();
        assert!(restored(&save(&bad)).is_err(), "a half list cut short");
        let mut bad = list.clone();
        *bad.offsets.last_mut().expect("offsets") += 1;
        assert!(restored(&save(&bad)).is_err(), "offsets past the neighbours");
    }
}
