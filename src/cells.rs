//! Cubic-ish cells over a box, for every search of nearby spheres: the
//! neighbour list's rebuilds, the start's overlap check and the random
//! fill's placement.
//!
//! A cell is at least as wide as the longest distance searched, so every
//! sphere within reach of a point lies in the point's cell or one of its
//! (up to 26) face, edge and corner neighbours. Along a periodic axis the
//! neighbours wrap; the cells are numbered x fastest, then y, then z.

use crate::geometry::Vec3;
use rayon::prelude::*;

/// Most cells along one axis: boxes many thousand cut-offs long share cells
/// (the search stays exact, only slower).
const MAX_CELLS_PER_AXIS: usize = 1 << 10;

/// A regular lattice of cells over a box.
#[derive(Debug, Clone, PartialEq)]
pub struct CellGrid {
    origin: Vec3,
    width: Vec3,
    dims: [usize; 3],
    periodic: [bool; 3],
}

/// The cells next to one cell (itself included), ascending and without
/// repeats, on the stack.
#[derive(Debug, Clone, Copy)]
pub struct NeighborCells {
    cells: [u32; 27],
    len: usize,
}

impl NeighborCells {
    /// The cell indices, ascending.
    #[inline(always)]
    pub fn as_slice(&self) -> &[u32] {
        &self.cells[..self.len]
    }
}

/// Particle indices grouped by cell (a counting sort): the particles of cell
/// `c` are `order[start[c]..start[c + 1]]`, ascending within the cell.
#[derive(Debug, Clone, Default)]
pub struct CellSort {
    /// Cell of each particle, by particle index.
    pub cell: Vec<u32>,
    /// Per cell (and one past the last), where its particles begin in `order`.
    pub start: Vec<u32>,
    /// Particle indices sorted by cell.
    pub order: Vec<u32>,
}

impl CellGrid {
    /// Cells at least `min_width` (m) wide over the box `origin ..
    /// origin + lengths`, wrapping along the `periodic` axes, widened until
    /// there are at most `max_cells` (a few spheres in a large box stay
    /// small in memory).
    pub fn new(origin: Vec3, lengths: Vec3, periodic: [bool; 3], min_width: f64, max_cells: usize) -> CellGrid {
        let dims_for = |w: f64| [0, 1, 2].map(|a| ((lengths[a] / w).floor() as usize).clamp(1, MAX_CELLS_PER_AXIS));
        // Nothing to search (no spheres, zero reach): one cell per axis.
        let mut width = if min_width > 0.0 && min_width.is_finite() { min_width } else { lengths.max() };
        let mut dims = dims_for(width);
        while dims.iter().product::<usize>() > max_cells.max(1) {
            width *= 1.25;
            dims = dims_for(width);
        }
        let width = Vec3::new(lengths.x / dims[0] as f64, lengths.y / dims[1] as f64, lengths.z / dims[2] as f64);
        CellGrid { origin, width, dims, periodic }
    }

    /// Number of cells.
    pub fn count(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// The cell holding `x`; points outside the box go to the nearest
    /// boundary cell.
    #[inline(always)]
    pub fn cell_of(&self, x: &Vec3) -> usize {
        let mut c = [0usize; 3];
        for a in 0..3 {
            let k = ((x[a] - self.origin[a]) / self.width[a]).floor();
            c[a] = (k.max(0.0) as usize).min(self.dims[a] - 1);
        }
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// The cells next to cell `c`, itself included, ascending.
    #[inline(always)]
    pub fn neighbors(&self, c: usize) -> NeighborCells {
        let at = [c % self.dims[0], (c / self.dims[0]) % self.dims[1], c / (self.dims[0] * self.dims[1])];
        self.around(at, [[true; 2]; 3])
    }

    /// Along axis `a`: the index of the cells holding coordinate `x` (m),
    /// and whether the cell below and the cell above lie closer than
    /// `reach` (m).
    #[inline(always)]
    pub(crate) fn sides_within(&self, a: usize, x: f64, reach: f64) -> (usize, [bool; 2]) {
        let k = ((x - self.origin[a]) / self.width[a]).floor();
        let at = (k.max(0.0) as usize).min(self.dims[a] - 1);
        let low = self.origin[a] + at as f64 * self.width[a];
        (at, [x - low < reach, low + self.width[a] - x < reach])
    }

    /// Cells along each axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Width of a cell along each axis, m.
    pub fn width(&self) -> Vec3 {
        self.width
    }

    /// The cells at `at` and next to it along each axis: below where
    /// `sides[a][0]`, above where `sides[a][1]`.
    #[inline(always)]
    fn around(&self, at: [usize; 3], sides: [[bool; 2]; 3]) -> NeighborCells {
        let ((xs, nx), (ys, ny), (zs, nz)) =
            (self.along(0, at[0], sides[0]), self.along(1, at[1], sides[1]), self.along(2, at[2], sides[2]));
        let mut cells = NeighborCells { cells: [0; 27], len: 0 };
        for &z in &zs[..nz] {
            for &y in &ys[..ny] {
                for &x in &xs[..nx] {
                    cells.cells[cells.len] = (x + self.dims[0] * (y + self.dims[1] * z)) as u32;
                    cells.len += 1;
                }
            }
        }
        cells
    }

    /// Along axis `a`, the (wrapped) indices i - 1 (where `sides[0]`), i
    /// and i + 1 (where `sides[1]`), ascending and without repeats, and how
    /// many there are: nested loops over the three axes then visit cells in
    /// ascending order.
    #[inline(always)]
    pub(crate) fn along(&self, a: usize, i: usize, sides: [bool; 2]) -> ([usize; 3], usize) {
        let n = self.dims[a];
        let mut out = [0usize; 3];
        let mut len = 0;
        let mut push = |k: usize| {
            if !out[..len].contains(&k) {
                out[len] = k;
                len += 1;
            }
        };
        if sides[0] {
            if i > 0 {
                push(i - 1);
            } else if self.periodic[a] {
                push(n - 1);
            }
        }
        push(i);
        if sides[1] {
            if i + 1 < n {
                push(i + 1);
            } else if self.periodic[a] {
                push(0);
            }
        }
        out[..len].sort_unstable();
        (out, len)
    }

    /// Groups the points `x` by cell.
    pub fn sort(&self, x: &[Vec3], parallel: bool) -> CellSort {
        let cell: Vec<u32> = if parallel {
            x.par_iter().map(|x| self.cell_of(x) as u32).collect()
        } else {
            x.iter().map(|x| self.cell_of(x) as u32).collect()
        };
        let mut start = vec![0u32; self.count() + 1];
        for &c in &cell {
            start[c as usize + 1] += 1;
        }
        for c in 0..self.count() {
            start[c + 1] += start[c];
        }
        let mut fill = start.clone();
        let mut order = vec![0u32; x.len()];
        for (k, &c) in cell.iter().enumerate() {
            order[fill[c as usize] as usize] = k as u32;
            fill[c as usize] += 1;
        }
        CellSort { cell, start, order }
    }
}

impl CellSort {
    /// The particles of cell `c`, ascending.
    #[inline(always)]
    pub fn members(&self, c: u32) -> &[u32] {
        &self.order[self.start[c as usize] as usize..self.start[c as usize + 1] as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A zero or non-finite cut-off (a fill of no spheres) gives one cell,
    /// and a cap on the cells widens them until it holds.
    #[test]
    fn degenerate_widths_and_caps_give_few_cells() {
        let lengths = Vec3::new(1.0, 2.0, 3.0);
        for width in [0.0, f64::NAN, f64::INFINITY] {
            assert_eq!(CellGrid::new(Vec3::zeros(), lengths, [false; 3], width, 10).count(), 1, "{width}");
        }
        let capped = CellGrid::new(Vec3::zeros(), lengths, [true; 3], 1e-3, 1000);
        assert!(capped.count() <= 1000 && capped.count() > 100, "{}", capped.count());
    }

    /// The neighbour cells are exactly those within one index along every
    /// axis (wrapped where periodic), ascending, for boxes of 1, 2, 3 and
    /// more cells per axis.
    #[test]
    fn neighbour_cells_match_brute_force() {
        for dims in [[1usize, 2, 3], [4, 1, 2], [5, 3, 4]] {
            for periodic in [[false; 3], [true, true, false], [true; 3]] {
                let lengths = Vec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64);
                let grid = CellGrid::new(Vec3::zeros(), lengths, periodic, 1.0, usize::MAX);
                for c in 0..grid.count() {
                    let at = |c: usize| [c % dims[0], (c / dims[0]) % dims[1], c / (dims[0] * dims[1])];
                    let near = |a: usize, i: usize, j: usize| {
                        let d = i.abs_diff(j);
                        d <= 1 || (periodic[a] && d == dims[a] - 1)
                    };
                    let expected: Vec<u32> = (0..grid.count())
                        .filter(|&o| (0..3).all(|a| near(a, at(c)[a], at(o)[a])))
                        .map(|o| o as u32)
                        .collect();
                    assert_eq!(grid.neighbors(c).as_slice(), expected, "{dims:?} {periodic:?} cell {c}");
                }
            }
        }
    }
    /// The cells `sides_within` and `along` give for a point, as the random
    /// fill composes them.
    fn within(grid: &CellGrid, x: &Vec3, reach: f64) -> Vec<u32> {
        let mut at = [0usize; 3];
        let mut sides = [[true; 2]; 3];
        for a in 0..3 {
            (at[a], sides[a]) = grid.sides_within(a, x[a], reach);
        }
        grid.around(at, sides).as_slice().to_vec()
    }

    /// The cells within reach of a point are those of its neighbours whose
    /// gap to it is shorter than the reach along every axis (through the
    /// periodic faces too): every cell holding a point within reach is
    /// among them, and a point in a cell's middle reads only its own cell.
    #[test]
    fn cells_within_reach_are_those_closer_than_it_along_every_axis() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        for (dims, periodic) in [([5usize, 3, 4], [true, true, false]), ([1, 2, 6], [true; 3]), ([4, 4, 4], [false; 3])]
        {
            let lengths = Vec3::new(dims[0] as f64, dims[1] as f64, dims[2] as f64) * 0.3;
            let grid = CellGrid::new(Vec3::new(-1.0, 2.0, 0.5), lengths, periodic, 0.3, usize::MAX);
            for _ in 0..2000 {
                let x = Vec3::from_fn(|a, _| grid.origin[a] + rng.random_range(0.0..lengths[a]));
                let reach = rng.random_range(0.0..0.3);
                let own = grid.cell_of(&x);
                let gap = |a: usize, o: usize| {
                    let at = [o % dims[0], (o / dims[0]) % dims[1], o / (dims[0] * dims[1])][a];
                    let low = grid.origin[a] + at as f64 * grid.width[a];
                    let shifts: &[f64] = if periodic[a] { &[-1.0, 0.0, 1.0] } else { &[0.0] };
                    shifts
                        .iter()
                        .map(|s| {
                            let (lo, hi) = (low + s * lengths[a], low + grid.width[a] + s * lengths[a]);
                            (lo - x[a]).max(x[a] - hi).max(0.0)
                        })
                        .fold(f64::INFINITY, f64::min)
                };
                let expected: Vec<u32> = grid
                    .neighbors(own)
                    .as_slice()
                    .iter()
                    .copied()
                    .filter(|&o| (0..3).all(|a| gap(a, o as usize) < reach))
                    .collect();
                assert_eq!(within(&grid, &x, reach), expected, "{dims:?} {x:?} {reach}");
            }
            let middle = Vec3::from_fn(|a, _| grid.origin[a] + 0.5 * grid.width[a]);
            assert_eq!(within(&grid, &middle, 0.1), [grid.cell_of(&middle) as u32]);
        }
    }
}
