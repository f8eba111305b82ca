//! The porosity that the drag law sees with `fluid.drag_porosity = "layer"`.
//! A cake or a bed is layered along
//! gravity (z), sharply: its top is a diameter thick, not the four cells
//! over which the grid's kernel, applied on deposit and again on sampling,
//! spreads it. So the drag law takes, for each sphere, the porosity of the
//! layer it sits in: the spheres' exact volumes in thin slabs along z,
//! spread across the columns of cells with the cell kernel's x-y weights,
//! as the cell porosity is, and read across them with a hat of half-width
//! two cells and along z with a hat of half-width one diameter about the
//! sphere's centre. The hat, not a box a diameter
//! wide, because a box sees only the sphere's own layer of a lattice whose
//! layers have gaps between them (a lattice of spacing s > d as if it were
//! s / d times as dense), while the hat sees its mean within a few per cent
//! and reaches only half a diameter beyond the top of the sphere's layer.

use super::SumOverRanks;
use super::grid::{Grid, Lattice};
use crate::geometry::Vec3;
use crate::particles::Particles;

/// Most slabs per cell height (their thickness is at most half the
/// smallest radius, up to this many).
const MOST_SLABS_PER_CELL: usize = 32;

/// Solid volume per column of cells, in horizontal slabs.
#[derive(Debug, Clone)]
pub(super) struct Columns {
    /// Columns, nx ny.
    columns: usize,
    /// Slabs per column over the grid's height.
    slabs: usize,
    /// Slab thickness, m.
    thickness: f64,
    /// Height of the grid's lower face, m.
    bottom: f64,
    /// Whether z is periodic (the slabs wrap).
    periodic: bool,
    /// Per column, `slabs + 1` values: the solid volume below each slab
    /// boundary, bottom up, m^3.
    below: Vec<f64>,
    /// Per column, `slabs + 1` values: the integral of `below` from the
    /// bottom to each slab boundary, m^4.
    below_integral: Vec<f64>,
}

/// Volume of a sphere of radius `r` below the plane at offset `t` from its
/// centre, m^3.
fn cap(r: f64, t: f64) -> f64 {
    let t = t.clamp(-r, r);
    std::f64::consts::PI * (r * r * t - t * t * t / 3.0 + 2.0 * r * r * r / 3.0)
}

/// The columns along `axis` (0 or 1) that a point at `x` (m) samples, and
/// their weights: a hat of half-width two cells, reflected at a wall and
/// wrapped along a periodic axis. Twice the deposit's width: a sphere's
/// own volume, which its slab always holds, then weighs a quarter as much
/// against its neighbours' in a dilute suspension, where a slab a diameter
/// thick holds only a few of them.
fn sampling_weights(grid: &Grid, axis: usize, x: f64) -> [(usize, f64); 4] {
    let n = grid.cells[axis] as i64;
    let s = (x - grid.origin[axis]) / grid.spacing[axis] - 0.5;
    let base = s.floor();
    let t = s - base;
    let place = |i: i64| -> usize {
        if grid.periodic(axis) {
            i.rem_euclid(n) as usize
        } else if i < 0 {
            (-1 - i).clamp(0, n - 1) as usize
        } else if i >= n {
            (2 * n - 1 - i).clamp(0, n - 1) as usize
        } else {
            i as usize
        }
    };
    let b = base as i64;
    [
        (place(b - 1), 0.25 * (1.0 - t)),
        (place(b), 0.25 * (2.0 - t)),
        (place(b + 1), 0.25 * (1.0 + t)),
        (place(b + 2), 0.25 * t),
    ]
}

/// The x-y kernel of the point `x` (m): four columns and their weights.
fn column_weights(grid: &Grid, x: &Vec3, columns: usize) -> [(usize, f64); 4] {
    // The cell stencil's entries m and m + 4 share their x-y node.
    let s = grid.stencil(Lattice::Cells, x);
    std::array::from_fn(|m| (s[m].0 as usize % columns, s[m].1 + s[m + 4].1))
}

impl Columns {
    /// Empty columns over `grid`, with slabs of at most half of
    /// `smallest_radius` (m) where the cap per cell allows.
    pub(super) fn new(grid: &Grid, smallest_radius: f64) -> Columns {
        let height = grid.spacing.z;
        // Without particles to size them (a feed-only start), the finest.
        let per_cell = if smallest_radius > 0.0 && smallest_radius.is_finite() {
            ((2.0 * height / smallest_radius).ceil() as usize).clamp(1, MOST_SLABS_PER_CELL)
        } else {
            MOST_SLABS_PER_CELL
        };
        let columns = grid.cells[0] * grid.cells[1];
        let slabs = per_cell * grid.cells[2];
        Columns {
            columns,
            slabs,
            thickness: height / per_cell as f64,
            bottom: grid.origin.z,
            periodic: grid.periodic(2),
            below: vec![0.0; columns * (slabs + 1)],
            below_integral: vec![0.0; columns * (slabs + 1)],
        }
    }

    /// Deposits the particles' volumes.
    pub(super) fn deposit(&mut self, grid: &Grid, p: &Particles, sum: SumOverRanks<'_>) {
        self.below.iter_mut().for_each(|v| *v = 0.0);
        let stride = self.slabs + 1;
        let last_slab = self.slabs as i64 - 1;
        let owned = p.owned();
        for (x, &r) in p.position[owned.clone()].iter().zip(&p.radius[owned]) {
            let weights = column_weights(grid, x, self.columns);
            let first = ((x.z - r - self.bottom) / self.thickness).floor() as i64;
            let last = ((x.z + r - self.bottom) / self.thickness).floor() as i64;
            for k in first..=last {
                let lo = self.bottom + k as f64 * self.thickness - x.z;
                let volume = cap(r, lo + self.thickness) - cap(r, lo);
                // Beyond a wall: the cap a contact presses into it stays in
                // the edge slab, so the slabs hold every sphere's volume.
                let slab = if self.periodic { k.rem_euclid(self.slabs as i64) } else { k.clamp(0, last_slab) };
                for &(column, w) in &weights {
                    self.below[column * stride + slab as usize + 1] += w * volume;
                }
            }
        }
        sum(&mut self.below);
        for (column, integral) in self.below.chunks_mut(stride).zip(self.below_integral.chunks_mut(stride)) {
            integral[0] = 0.0;
            for s in 1..stride {
                column[s] += column[s - 1];
                integral[s] = integral[s - 1] + 0.5 * self.thickness * (column[s - 1] + column[s]);
            }
        }
    }

    /// Solid volume below height `z` (m) in `column` (linear within a
    /// slab), and its integral from the grid's bottom to `z`, m^4. Along a
    /// periodic z each period adds the column's whole volume T: with n
    /// periods and y into the last, the integral is
    /// n I(L) + T L n (n - 1) / 2 + n T y + I(y).
    fn solid_below(&self, column: usize, z: f64) -> (f64, f64) {
        let range = column * (self.slabs + 1)..(column + 1) * (self.slabs + 1);
        let (values, integrals) = (&self.below[range.clone()], &self.below_integral[range]);
        let length = self.slabs as f64 * self.thickness;
        let mut t = (z - self.bottom) / self.thickness;
        let mut periods = 0.0;
        if self.periodic {
            periods = (t / self.slabs as f64).floor();
            t -= periods * self.slabs as f64;
        }
        let t = t.clamp(0.0, self.slabs as f64);
        let i = (t.floor() as usize).min(self.slabs - 1);
        let tau = t - i as f64;
        let rise = values[i + 1] - values[i];
        let solid = values[i] + tau * rise;
        let integral = integrals[i] + self.thickness * tau * (values[i] + 0.5 * tau * rise);
        let total = values[self.slabs];
        let wrapped = periods * integrals[self.slabs]
            + total * length * periods * (periods - 1.0) / 2.0
            + periods * total * t * self.thickness;
        (periods * total + solid, wrapped + integral)
    }

    /// Porosity of the layer that a sphere of radius `r` (m) at `x` (m)
    /// sits in: the solid fraction averaged with a hat of half-width 2 r
    /// about its centre along z (reflected at a wall, whose mirror image
    /// continues a layer resting on it) and over the columns of
    /// [`sampling_weights`], and the part of it that is the sphere's own
    /// volume.
    pub(super) fn porosity(&self, grid: &Grid, x: &Vec3, r: f64) -> (f64, f64) {
        let walls = (!self.periodic).then_some((self.bottom, self.bottom + self.slabs as f64 * self.thickness));
        let window = Hat { centre: x.z, half: 2.0 * r, walls };
        let (along_x, along_y) = (sampling_weights(grid, 0, x.x), sampling_weights(grid, 1, x.y));
        let deposit = column_weights(grid, x, self.columns);
        let (mut solid, mut own) = (0.0, 0.0);
        for &(j, wy) in &along_y {
            for &(i, wx) in &along_x {
                let column = i + grid.cells[0] * j;
                solid += wx * wy * window.integral(|z| self.solid_below(column, z));
                own += wx * wy * deposit.iter().filter(|&&(c, _)| c == column).map(|&(_, w)| w).sum::<f64>();
            }
        }
        let alone = window.integral(|z| (cap(r, z - x.z), cap_integral(r, z - x.z)));
        let area = grid.spacing.x * grid.spacing.y;
        (1.0 - solid / area, own * alone / area)
    }
}

/// The integral of [`cap`] from the sphere's bottom to offset `t`, m^4.
fn cap_integral(r: f64, t: f64) -> f64 {
    let u = t.clamp(-r, r);
    let within = std::f64::consts::PI
        * (0.5 * r * r * (u * u - r * r) - (u.powi(4) - r.powi(4)) / 12.0 + 2.0 * r.powi(3) * (u + r) / 3.0);
    within + cap(r, r) * (t - r).max(0.0)
}

/// A hat of half-width `half` (m) about `centre` (m), of unit integral,
/// reflected at the walls (bottom, top) if any.
struct Hat {
    centre: f64,
    half: f64,
    walls: Option<(f64, f64)>,
}

impl Hat {
    /// The hat-weighted integral of a density s, from its cumulative C and
    /// the integral of C, `cumulative(z) = (C(z), I(z))`. The part of the
    /// hat beyond a wall is folded back inside it: a hat about the mirror
    /// image of the centre, on the inner side of the wall.
    fn integral(&self, cumulative: impl Fn(f64) -> (f64, f64) + Copy) -> f64 {
        let (a, c) = (self.half, self.centre);
        let Some((bottom, top)) = self.walls else {
            return side(c, a, c - a, c, cumulative) + side(c, a, c, c + a, cumulative);
        };
        let (lo, hi) = ((c - a).max(bottom), (c + a).min(top));
        let (below, above) = (2.0 * bottom - c, 2.0 * top - c);
        side(c, a, lo, c, cumulative)
            + side(c, a, c, hi, cumulative)
            + side(below, a, bottom, (below + a).min(top), cumulative)
            + side(above, a, (above - a).max(bottom), top, cumulative)
    }
}

/// The integral over [l, h], on one side of the centre `c`, of the hat of
/// half-width `a` about `c` against dC, by parts:
/// int (1 - |z - c| / a) dC / a = ([C] -+ [(z - c) C] / a +- [I] / a) / a.
fn side(c: f64, a: f64, l: f64, h: f64, cumulative: impl Fn(f64) -> (f64, f64)) -> f64 {
    if h <= l {
        return 0.0;
    }
    let ((c_l, i_l), (c_h, i_h)) = (cumulative(l), cumulative(h));
    let moment = (h - c) * c_h - (l - c) * c_l - (i_h - i_l);
    let moment = if l >= c { moment } else { -moment };
    ((c_h - c_l) - moment / a) / a
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fluid::grid::FluidFace;
    use crate::fluid::hard_sphere_structure_factor;

    fn grid(z: FluidFace) -> Grid {
        Grid {
            origin: Vec3::new(0.0, 0.0, -1.0e-3),
            cells: [3, 2, 4],
            spacing: Vec3::new(4.0e-4, 4.0e-4, 5.0e-4),
            faces: [[FluidFace::Periodic; 2], [FluidFace::Wall; 2], [z; 2]],
        }
    }

    /// Every sphere's whole volume is in the slabs (also one pressed into
    /// the floor, and a pair across the seam of a periodic z), and a lone
    /// sphere's porosity is all its own volume: 1 - its own share, to the
    /// slabs' resolution (5 % of the share, which is 0.01 here).
    #[test]
    fn slabs_hold_the_spheres_volumes() {
        let r: f64 = 5.0e-5;
        let volume = 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
        for (z, positions) in [
            (FluidFace::Wall, [[1.0e-4, 3.0e-4, -1.0e-3 + 0.999 * r], [6.0e-4, 1.0e-4, 2.5e-4]]),
            (FluidFace::Periodic, [[1.0e-4, 3.0e-4, -1.0e-3 + 0.3 * r], [1.1e-3, 7.0e-4, 1.0e-3 - 0.2 * r]]),
        ] {
            let g = grid(z);
            let mut p = Particles::default();
            for x in positions {
                p.push(0, r, 2500.0, Vec3::from(x), Vec3::zeros());
            }
            let mut columns = Columns::new(&g, r);
            columns.deposit(&g, &p, &|_| {});
            let total: f64 = (0..columns.columns).map(|c| columns.below[c * (columns.slabs + 1) + columns.slabs]).sum();
            assert!((total / (2.0 * volume) - 1.0).abs() < 1e-12, "{z:?}: {total:e}");
            // The pair across the periodic seam is 0.5 r apart in z.
            for x in positions.iter().filter(|_| z == FluidFace::Wall) {
                let (porosity, own) = columns.porosity(&g, &Vec3::from(*x), r);
                assert!(own > 1e-3 && (1.0 - porosity - own).abs() < 0.05 * own, "{z:?} {x:?}: {porosity} {own}");
            }
        }
    }

    /// The hat sees a lattice's mean porosity: exactly for touching layers
    /// (spacing d, the hat's half-width), also those resting on a floor or
    /// under a lid (the hat's reflection continues the lattice), and within
    /// 2 % of the solid fraction for layers 0.12 d apart, where a box a
    /// diameter wide would see 12 % too much (only the sphere's own layer).
    /// Spheres in the lattice see their own volume (S(0) < 0.1).
    #[test]
    fn the_hat_sees_a_lattice_s_mean_porosity() {
        let d: f64 = 1.0e-4;
        for (spacing, z) in [(d, FluidFace::Periodic), (d, FluidFace::Wall), (1.12 * d, FluidFace::Periodic)] {
            let side = 8.0 * spacing;
            let g = Grid {
                origin: Vec3::zeros(),
                cells: [2, 2, 2],
                spacing: Vec3::repeat(0.5 * side),
                faces: [[FluidFace::Periodic; 2], [FluidFace::Periodic; 2], [z; 2]],
            };
            let mut p = Particles::default();
            for k in 0..8 {
                for j in 0..8 {
                    for i in 0..8 {
                        let x = Vec3::new(i as f64 + 0.5, j as f64 + 0.5, k as f64 + 0.5) * spacing;
                        p.push(0, 0.5 * d, 2500.0, x, Vec3::zeros());
                    }
                }
            }
            let mut columns = Columns::new(&g, 0.5 * d);
            columns.deposit(&g, &p, &|_| {});
            let phi = std::f64::consts::PI / 6.0 * (d / spacing).powi(3);
            for k in [0, 77, 300, 450, 511] {
                let (porosity, own) = columns.porosity(&g, &p.position[k], 0.5 * d);
                let seen = 1.0 - porosity;
                assert!(hard_sphere_structure_factor(seen - own) < 0.1);
                let tolerance = if spacing == d { 1e-12 } else { 0.02 };
                assert!((seen / phi - 1.0).abs() < tolerance, "spacing {spacing:e}, {z:?}, {k}: {seen} against {phi}");
            }
        }
        // Alone, a sphere sees clear fluid; in a packing its own volume.
        assert_eq!(hard_sphere_structure_factor(0.0), 1.0);
        assert!(hard_sphere_structure_factor(0.6) < 0.01);
    }
}
