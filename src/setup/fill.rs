//! Random sequential addition of spheres into a box region.

use super::{Placed, sample_diameters};
use crate::case::{CaseError, SizeSpec};
use crate::cells::CellGrid;
use crate::geometry::Vec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Random sequential addition: large particles first, each at the first of
/// up to `ATTEMPTS` uniform positions where it overlaps nothing placed.
/// Along an axis with `wraps[a] = Some(L)` the region is periodic of length
/// L (centres anywhere, images checked).
pub(super) fn random_fill(
    size: &SizeSpec,
    key: &str,
    lo: Vec3,
    hi: Vec3,
    count: usize,
    seed: u64,
    wraps: [Option<f64>; 3],
) -> Result<Placed, CaseError> {
    const ATTEMPTS: usize = 20_000;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut diameters = sample_diameters(size, key, count, &mut rng)?;
    if count == 0 {
        return Ok(Vec::new());
    }
    diameters.sort_by(|a, b| b.total_cmp(a));
    let d_max = diameters[0];
    for axis in 0..3 {
        if hi[axis] - lo[axis] < d_max {
            return Err(CaseError::new(
                format!("{key}.region_max"),
                format!("the fill region is thinner than the largest diameter {d_max} m along axis {axis}"),
                "enlarge the region",
            ));
        }
    }
    let mut placed = FillCells::new(lo, hi, wraps, d_max, count);
    let draw = |rng: &mut ChaCha8Rng, r: f64| {
        Vec3::from_fn(|a, _| match wraps[a] {
            Some(_) => rng.random_range(lo[a]..hi[a]),
            None => rng.random_range(lo[a] + r..=hi[a] - r),
        })
    };
    for (n, d) in diameters.into_iter().enumerate() {
        let r = d / 2.0;
        let mut found = None;
        for _ in 0..ATTEMPTS {
            let c = draw(&mut rng, r);
            let near = placed.neighbourhood(&c, r);
            placed.prefetch(&near);
            if placed.is_free(&near, &c, r) {
                found = Some(c);
                break;
            }
        }
        let c = found.ok_or_else(|| {
            CaseError::new(
                format!("{key}.count"),
                format!("could place only {n} of {count} particles without overlap in the fill region"),
                "lower count or enlarge region_min..region_max (random loose fills reach a solid fraction of ~0.3)",
            )
        })?;
        placed.insert(c, r);
    }
    Ok(placed.spheres.into_iter().map(|(c, r)| (c, r, Vec3::zeros())).collect())
}

/// The cells an attempt reads, by their indices along the axes.
struct Neighbourhood {
    own: [usize; 3],
    cells: [[usize; 3]; 27],
    count: usize,
}

/// Spheres a cell of the fill keeps inline.
const SLOTS: usize = 8;

/// Steps of the 16-bit fixed-point copies: a cell's width and the largest
/// radius are 65,535 steps.
const STEPS: f64 = 65_535.0;

/// The inline spheres of one cell as lanes, one cache line: centres in
/// steps of the cell's width from its lower corner, radii in steps of the
/// largest radius (at least 1, so that 0 marks an empty slot).
#[derive(Clone, Copy)]
#[repr(C, align(64))]
struct Slots {
    centre: [[u16; SLOTS]; 3],
    radius: [u16; SLOTS],
}

/// The spheres a random fill has placed, in cells at least one largest
/// diameter wide. Each cell keeps up to `SLOTS` spheres inline as 16-bit
/// copies, so the test of an attempt reads one cache line per cell and
/// screens a cell's slots at once in f32; a near miss within the copies'
/// error is decided again on the f64 centres, so the fill is the same as
/// with f64 alone. An attempt reads only the cells within its own radius
/// plus the largest of its centre. Spheres beyond a full cell's slots go to
/// a per-cell overflow list.
struct FillCells {
    cells: CellGrid,
    lo: Vec3,
    wraps: [Option<f64>; 3],
    /// Largest radius placed, m.
    r_max: f64,
    /// Per axis, each cell's lower corner relative to `lo`, m.
    corner: [Vec<f32>; 3],
    /// Per axis, one step of the centres' copies, m.
    step: [f32; 3],
    /// One step of the radii's copies, m.
    radius_step: f32,
    /// Per cell, its inline spheres.
    inline: Vec<Slots>,
    /// Per cell, the index in `spheres` of each inline entry.
    inline_index: Vec<[u32; SLOTS]>,
    /// Per cell, the number of inline entries.
    filled: Vec<u8>,
    /// Per cell, the first overflow sphere (`NONE` when none).
    overflow: Vec<u32>,
    /// Per sphere, the next overflow sphere of its cell.
    next: Vec<u32>,
    /// Centre and radius of every sphere placed, m.
    spheres: Vec<(Vec3, f64)>,
    /// Bound on the error of a distance computed from the copies, m.
    slack: f32,
}

impl FillCells {
    const NONE: u32 = u32::MAX;

    fn new(lo: Vec3, hi: Vec3, wraps: [Option<f64>; 3], d_max: f64, count: usize) -> FillCells {
        // Along a wrapping axis the cells span one period from `lo`.
        let lengths = Vec3::from_fn(|a, _| wraps[a].unwrap_or(hi[a] - lo[a]));
        let cells = CellGrid::new(lo, lengths, wraps.map(|w| w.is_some()), d_max, 2 * count + 64);
        let n = cells.count();
        let (dims, width) = (cells.dims(), cells.width());
        let r_max = d_max / 2.0;
        // f32 keeps 24 bits: coordinates up to `scale` carry 6e-8 relative
        // error each, a difference or a periodic shift a few times that.
        // The fixed-point copies add half a step per axis and per radius.
        let scale = (hi - lo).abs().max().max(lengths.max()) + d_max;
        let quantised = 0.5 * 3f64.sqrt() * width.max() / STEPS + r_max / STEPS;
        FillCells {
            cells,
            lo,
            wraps,
            r_max,
            corner: [0, 1, 2].map(|a| (0..dims[a]).map(|i| (i as f64 * width[a]) as f32).collect()),
            step: [0, 1, 2].map(|a| (width[a] / STEPS) as f32),
            radius_step: (r_max / STEPS) as f32,
            inline: vec![Slots { centre: [[0; SLOTS]; 3], radius: [0; SLOTS] }; n],
            inline_index: vec![[0; SLOTS]; n],
            filled: vec![0; n],
            overflow: vec![FillCells::NONE; n],
            next: Vec::with_capacity(count),
            spheres: Vec::with_capacity(count),
            slack: (1e-6 * scale + 1.01 * quantised) as f32,
        }
    }

    /// `x` folded into the cells' period along the wrapping axes.
    fn folded(&self, x: &Vec3) -> Vec3 {
        Vec3::from_fn(|a, _| match self.wraps[a] {
            Some(length) => self.lo[a] + (x[a] - self.lo[a]).rem_euclid(length),
            None => x[a],
        })
    }

    /// Whether a sphere of radius `r` at `c` overlaps sphere `k`, through
    /// the periodic faces too.
    fn overlaps(&self, c: &Vec3, r: f64, k: usize) -> bool {
        let (other, ro) = self.spheres[k];
        // Per axis the nearest image: the norm grows with every component,
        // so this is the least distance over the images.
        let gap = Vec3::from_fn(|a, _| {
            let direct = c[a] - other[a];
            match self.wraps[a] {
                Some(length) => [c[a] - length - other[a], c[a] + length - other[a]]
                    .into_iter()
                    .fold(direct, |best, v| if v.abs() < best.abs() { v } else { best }),
                None => direct,
            }
        });
        gap.norm() < r + ro
    }

    /// The cells a sphere of radius `r` at `c` may overlap a placed sphere
    /// in.
    fn neighbourhood(&self, c: &Vec3, r: f64) -> Neighbourhood {
        let folded = self.folded(c);
        // No sphere beyond r + r_max of the centre can overlap it; the
        // margin covers the rounding of the distances to the cell faces.
        let reach = (r + self.r_max) * (1.0 + 1e-9) + f64::from(self.slack);
        let mut own = [0usize; 3];
        let mut axes = [([0usize; 3], 0usize); 3];
        for a in 0..3 {
            let (at, sides) = self.cells.sides_within(a, folded[a], reach);
            own[a] = at;
            axes[a] = self.cells.along(a, at, sides);
        }
        let mut near = Neighbourhood { own, cells: [[0; 3]; 27], count: 0 };
        for &z in &axes[2].0[..axes[2].1] {
            for &y in &axes[1].0[..axes[1].1] {
                for &x in &axes[0].0[..axes[0].1] {
                    near.cells[near.count] = [x, y, z];
                    near.count += 1;
                }
            }
        }
        near
    }

    fn index(&self, at: [usize; 3]) -> usize {
        let dims = self.cells.dims();
        at[0] + dims[0] * (at[1] + dims[1] * at[2])
    }

    /// Asks for the cache lines of a neighbourhood's cells: the attempts
    /// land anywhere in the region, so their cells are seldom in cache.
    fn prefetch(&self, near: &Neighbourhood) {
        #[cfg(target_arch = "x86_64")]
        for &at in &near.cells[..near.count] {
            let line = std::ptr::from_ref(&self.inline[self.index(at)]).cast::<i8>();
            use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
            // SAFETY: SSE is part of x86_64, and a prefetch never faults,
            // whatever the address.
            unsafe { _mm_prefetch::<_MM_HINT_T0>(line) };
        }
    }

    /// Whether a sphere of radius `r` at `c` (in the cells `near`) overlaps
    /// no placed sphere nor any periodic image of one. The attempt's own
    /// cell goes first: an overlap is likeliest there.
    fn is_free(&self, near: &Neighbourhood, c: &Vec3, r: f64) -> bool {
        let local = [0, 1, 2].map(|a| (c[a] - self.lo[a]) as f32);
        let own = near.own;
        self.free_in(own, self.index(own), &local, c, r)
            && near.cells[..near.count].iter().all(|&at| at == own || self.free_in(at, self.index(at), &local, c, r))
    }

    /// Whether the sphere overlaps none of the spheres of `cell` (at `at`
    /// along the axes); `local` is its centre relative to the region's
    /// corner in f32.
    #[inline(always)]
    fn free_in(&self, at: [usize; 3], cell: usize, local: &[f32; 3], c: &Vec3, r: f64) -> bool {
        // Along an axis that does not wrap the period is 0, and the image
        // term is the direct distance again.
        let period = self.wraps.map(|w| w.unwrap_or(0.0) as f32);
        let corner = [0, 1, 2].map(|a| self.corner[a][at[a]]);
        let (rf, slots) = (r as f32, &self.inline[cell]);
        // Every slot at once, branch-free: the lanes whose screened
        // distance does not rule out contact.
        let mut d2 = [0.0f32; SLOTS];
        let mut near = 0u32;
        for (l, d2) in d2.iter_mut().enumerate() {
            for a in 0..3 {
                let x = corner[a] + f32::from(slots.centre[a][l]) * self.step[a];
                let d = (local[a] - x).abs();
                let d = d.min((d - period[a]).abs());
                *d2 += d * d;
            }
            let surely_apart = rf + f32::from(slots.radius[l]) * self.radius_step + self.slack;
            near |= u32::from(*d2 < surely_apart * surely_apart && slots.radius[l] != 0) << l;
        }
        // Inside the band of the copies' error around contact, the f64
        // centres decide.
        while near != 0 {
            let l = near.trailing_zeros() as usize;
            near &= near - 1;
            let surely_overlapping = (rf + f32::from(slots.radius[l]) * self.radius_step - self.slack).max(0.0);
            if d2[l] < surely_overlapping * surely_overlapping
                || self.overlaps(c, r, self.inline_index[cell][l] as usize)
            {
                return false;
            }
        }
        if slots.radius[SLOTS - 1] == 0 {
            return true;
        }
        let mut k = self.overflow[cell];
        while k != FillCells::NONE {
            if self.overlaps(c, r, k as usize) {
                return false;
            }
            k = self.next[k as usize];
        }
        true
    }

    fn insert(&mut self, c: Vec3, r: f64) {
        let folded = self.folded(&c);
        let cell = self.cells.cell_of(&folded);
        let k = self.spheres.len() as u32;
        let filled = self.filled[cell] as usize;
        if filled < SLOTS {
            let (dims, width) = (self.cells.dims(), self.cells.width());
            let at = [cell % dims[0], (cell / dims[0]) % dims[1], cell / (dims[0] * dims[1])];
            let in_steps = |value: f64| (value * STEPS).round().clamp(0.0, STEPS) as u16;
            let slots = &mut self.inline[cell];
            for a in 0..3 {
                let from_corner = folded[a] - self.lo[a] - at[a] as f64 * width[a];
                slots.centre[a][filled] = in_steps(from_corner / width[a]);
            }
            slots.radius[filled] = in_steps(r / self.r_max).max(1);
            self.inline_index[cell][filled] = k;
            self.filled[cell] += 1;
            self.next.push(FillCells::NONE);
        } else {
            self.next.push(self.overflow[cell]);
            self.overflow[cell] = k;
        }
        self.spheres.push((c, r));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The fill one attempt at a time against every sphere placed and every
    /// periodic image: what `random_fill` must place, bit for bit.
    fn brute_force(size: &SizeSpec, lo: Vec3, hi: Vec3, count: usize, seed: u64, wraps: [Option<f64>; 3]) -> Placed {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut diameters = sample_diameters(size, "test", count, &mut rng).expect("valid sizes");
        diameters.sort_by(|a, b| b.total_cmp(a));
        let mut placed: Placed = Vec::new();
        for d in diameters {
            let r = d / 2.0;
            for _ in 0..20_000 {
                let c = Vec3::from_fn(|a, _| match wraps[a] {
                    Some(_) => rng.random_range(lo[a]..hi[a]),
                    None => rng.random_range(lo[a] + r..=hi[a] - r),
                });
                let mut images = vec![c];
                for (a, wrap) in wraps.iter().enumerate() {
                    if let Some(length) = wrap {
                        for y in images.clone() {
                            for sign in [-1.0, 1.0] {
                                let mut z = y;
                                z[a] += sign * length;
                                images.push(z);
                            }
                        }
                    }
                }
                if images.iter().all(|image| placed.iter().all(|(other, ro, _)| (image - other).norm() >= r + ro)) {
                    placed.push((c, r, Vec3::zeros()));
                    break;
                }
            }
        }
        placed
    }

    /// A fill of no spheres places none (its cells are one per axis).
    #[test]
    fn empty_fill_places_nothing() {
        let size = SizeSpec::Monodisperse { diameter: 1.0 };
        let placed = random_fill(&size, "test", Vec3::zeros(), Vec3::new(3.0, 3.0, 3.0), 0, 1, [None; 3]);
        assert_eq!(placed.expect("valid"), Vec::new());
    }

    /// Dense polydisperse fills, periodic along x and y and closed: sizes
    /// 4:1 at a solid fraction ~0.28, and 10:1 at ~0.21, whose
    /// cells of the largest diameter hold more small spheres than their
    /// inline slots. The same spheres at the same centres as the brute
    /// force, so neither the cells, the f32 screening nor the overflow of
    /// full cells changes a placement.
    #[test]
    fn fill_is_the_brute_force_fill_bit_for_bit() {
        let (lo, hi) = (Vec3::new(-1.0, 0.0, 2.0), Vec3::new(15.0, 12.0, 12.0));
        let sizes = [
            (SizeSpec::LogNormal { median: 1.0, sigma: 0.35, min: Some(0.5), max: Some(2.0) }, 600),
            (SizeSpec::LogNormal { median: 0.4, sigma: 0.5, min: Some(0.2), max: Some(2.0) }, 4000),
        ];
        for (size, count) in sizes {
            for wraps in [[Some(16.0), Some(12.0), None], [None; 3]] {
                let fast = random_fill(&size, "test", lo, hi, count, 11, wraps).expect("fits");
                let slow = brute_force(&size, lo, hi, count, 11, wraps);
                assert_eq!(fast.len(), count);
                assert_eq!(fast, slow, "{size:?}, wraps {wraps:?}");
                let solid: f64 = fast.iter().map(|(_, r, _)| 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)).sum();
                assert!(solid / 1920.0 > 0.2, "solid fraction {}", solid / 1920.0);
                let d_max = 2.0 * fast[0].1;
                let cells = FillCells::new(lo, hi, wraps, d_max, count).cells;
                let mut held = vec![0; cells.count()];
                fast.iter().for_each(|(c, _, _)| held[cells.cell_of(c)] += 1);
                let fullest = held.into_iter().max().unwrap_or(0);
                if count == 4000 {
                    assert!(fullest > SLOTS, "a cell must overflow: {fullest}");
                }
            }
        }
    }
}
