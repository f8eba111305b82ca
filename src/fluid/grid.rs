//! The fluid grid: uniform Cartesian cells with staggered (MAC) velocities,
//! and the four node lattices (cell centres, x-, y- and z-faces) on which
//! particles deposit volume and force and from which they read velocity.
//!
//! Particles talk to every lattice through one trilinear (cloud-in-cell)
//! kernel: a hat of half-width one cell per axis, so a particle's weights
//! sum to one (volume and momentum are conserved exactly) and vary
//! continuously as it crosses a cell face. The same weights serve
//! interpolation and spreading, which makes the exchange of momentum
//! between particles and fluid exactly equal and opposite.
//! Near a wall, a node beyond the wall is folded onto its mirror inside (the
//! hat is reflected), so nothing is lost; along periodic axes nodes wrap.
//! The momentum exchange also folds an outflow face's own nodes inward
//! ([`Grid::momentum_stencil`]).

use crate::geometry::Vec3;

/// What one face of the fluid domain does.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FluidFace {
    /// Periodic (both faces of the axis).
    Periodic,
    /// No-slip, impermeable wall.
    Wall,
    /// Imposed inflow: fluid enters at this superficial speed (m/s) along
    /// the inward normal, with no tangential velocity.
    Inflow(f64),
    /// Fixed (zero dynamic) pressure; fluid leaves or enters freely with
    /// zero normal gradient of velocity.
    Outflow,
}

/// Uniform grid over a box, with the boundary behaviour of each face.
#[derive(Debug, Clone)]
pub struct Grid {
    /// Lower corner, m.
    pub origin: Vec3,
    /// Cells along x, y, z.
    pub cells: [usize; 3],
    /// Cell edge per axis, m.
    pub spacing: Vec3,
    /// Faces `[axis][0 = min, 1 = max]`.
    pub faces: [[FluidFace; 2]; 3],
}

/// Which lattice: the cell centres, or the faces normal to an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Lattice {
    /// Cell centres (porosity, pressure).
    Cells,
    /// Faces normal to axis 0, 1, 2 (velocity component along it).
    Faces(usize),
}

/// Up to eight (node, weight) pairs of a particle on a lattice.
pub type Stencil = [(u32, f64); 8];

impl Grid {
    /// Cell-centre coordinates along `axis`, m.
    pub fn centres(&self, axis: usize) -> Vec<f64> {
        (0..self.cells[axis]).map(|i| self.origin[axis] + (i as f64 + 0.5) * self.spacing[axis]).collect()
    }

    /// Whether `axis` is periodic.
    pub fn periodic(&self, axis: usize) -> bool {
        self.faces[axis][0] == FluidFace::Periodic
    }

    /// Number of cells.
    pub fn cell_count(&self) -> usize {
        self.cells[0] * self.cells[1] * self.cells[2]
    }

    /// Volume of one cell, m^3.
    pub fn cell_volume(&self) -> f64 {
        self.spacing.x * self.spacing.y * self.spacing.z
    }

    /// Nodes per axis of a lattice. Faces along a bounded axis include the
    /// two boundary faces.
    pub fn dims(&self, lattice: Lattice) -> [usize; 3] {
        let mut d = self.cells;
        if let Lattice::Faces(a) = lattice
            && !self.periodic(a)
        {
            d[a] += 1;
        }
        d
    }

    /// Number of nodes of a lattice.
    pub fn node_count(&self, lattice: Lattice) -> usize {
        let d = self.dims(lattice);
        d[0] * d[1] * d[2]
    }

    /// Flat index of node (i, j, k) of a lattice with dims `d`.
    #[inline(always)]
    pub fn index(d: [usize; 3], i: usize, j: usize, k: usize) -> usize {
        i + d[0] * (j + d[1] * k)
    }

    /// Position of node `n` of a lattice, m.
    pub fn node_position(&self, lattice: Lattice, n: usize) -> Vec3 {
        let d = self.dims(lattice);
        let idx = [n % d[0], (n / d[0]) % d[1], n / (d[0] * d[1])];
        Vec3::from_fn(|a, _| self.origin[a] + (idx[a] as f64 + self.offset(lattice, a)) * self.spacing[a])
    }

    /// Whether node `n` of a face lattice lies on a bounded face of the
    /// domain, and which (0 = min, 1 = max).
    pub fn boundary_side(&self, lattice: Lattice, n: usize) -> Option<usize> {
        let Lattice::Faces(a) = lattice else { return None };
        if self.periodic(a) {
            return None;
        }
        let d = self.dims(lattice);
        let idx = [n % d[0], (n / d[0]) % d[1], n / (d[0] * d[1])][a];
        if idx == 0 {
            Some(0)
        } else if idx == d[a] - 1 {
            Some(1)
        } else {
            None
        }
    }

    /// Offset of a lattice's nodes along `axis`, in cells (0.5: centred).
    fn offset(&self, lattice: Lattice, axis: usize) -> f64 {
        if lattice == Lattice::Faces(axis) { 0.0 } else { 0.5 }
    }

    /// The trilinear stencil of a point `x` (m) inside the domain.
    #[inline]
    pub fn stencil(&self, lattice: Lattice, x: &Vec3) -> Stencil {
        self.folded_stencil(lattice, x, false)
    }

    /// The particles' momentum kernel (drag spread, fluid velocity read):
    /// the trilinear stencil with an outflow face's own nodes folded onto
    /// the nodes a cell inside. An outflow (or filter medium) face takes its
    /// velocity from the flux through it, not from a momentum balance, so
    /// drag spread onto it would build no pressure: the cake's spheres in
    /// the half cell at the medium would lose half their resistance.
    #[inline]
    pub fn momentum_stencil(&self, lattice: Lattice, x: &Vec3) -> Stencil {
        self.folded_stencil(lattice, x, true)
    }

    /// The trilinear stencil, with outflow faces' nodes folded inward
    /// if `fold_outflow`.
    #[inline]
    fn folded_stencil(&self, lattice: Lattice, x: &Vec3, fold_outflow: bool) -> Stencil {
        let d = self.dims(lattice);
        let mut axis_nodes = [[(0usize, 0.0f64); 2]; 3];
        for a in 0..3 {
            let s = (x[a] - self.origin[a]) / self.spacing[a] - self.offset(lattice, a);
            let base = s.floor();
            let t = s - base;
            let (lo, hi) = (base as i64, base as i64 + 1);
            let n = d[a] as i64;
            let folds =
                |side: usize| fold_outflow && lattice == Lattice::Faces(a) && self.faces[a][side] == FluidFace::Outflow;
            let place = |i: i64| -> usize {
                if self.periodic(a) {
                    i.rem_euclid(n) as usize
                } else if i <= 0 && folds(0) {
                    1
                } else if i >= n - 1 && folds(1) {
                    (n - 2) as usize
                } else if i < 0 {
                    // Mirror of node -1 about the face at -0.5 (centred) or clamp (faces).
                    (-1 - i).clamp(0, n - 1) as usize
                } else if i >= n {
                    (2 * n - 1 - i).clamp(0, n - 1) as usize
                } else {
                    i as usize
                }
            };
            axis_nodes[a] = [(place(lo), 1.0 - t), (place(hi), t)];
        }
        let mut out = [(0u32, 0.0); 8];
        for (m, slot) in out.iter_mut().enumerate() {
            let (i, wi) = axis_nodes[0][m & 1];
            let (j, wj) = axis_nodes[1][(m >> 1) & 1];
            let (k, wk) = axis_nodes[2][(m >> 2) & 1];
            *slot = (Self::index(d, i, j, k) as u32, wi * wj * wk);
        }
        out
    }

    /// Control volume of node `n` of a lattice, m^3: a cell, or half a cell
    /// for a face node on a bounded face (half its hat lies outside).
    pub fn node_volume(&self, lattice: Lattice, n: usize) -> f64 {
        if self.boundary_side(lattice, n).is_some() { 0.5 * self.cell_volume() } else { self.cell_volume() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        Grid {
            origin: Vec3::new(0.0, 0.0, 0.0),
            cells: [4, 3, 5],
            spacing: Vec3::new(0.25, 1.0 / 3.0, 0.2),
            faces: [
                [FluidFace::Periodic, FluidFace::Periodic],
                [FluidFace::Wall, FluidFace::Wall],
                [FluidFace::Wall, FluidFace::Outflow],
            ],
        }
    }

    /// Weights sum to one everywhere (also next to walls and across the
    /// periodic seam), and reproduce a linear field on the interior.
    #[test]
    fn stencil_weights_sum_to_one_and_interpolate_linear_fields() {
        let g = grid();
        for lattice in [Lattice::Cells, Lattice::Faces(0), Lattice::Faces(1), Lattice::Faces(2)] {
            for &x in &[[0.01, 0.01, 0.01], [0.99, 0.5, 0.999], [0.5, 0.2, 0.5], [0.13, 0.97, 0.03]] {
                let s = g.stencil(lattice, &Vec3::from(x));
                let sum: f64 = s.iter().map(|&(_, w)| w).sum();
                assert!((sum - 1.0).abs() < 1e-15, "{lattice:?} at {x:?}: {sum}");
                assert!(s.iter().all(|&(n, _)| (n as usize) < g.node_count(lattice)));
            }
            // Linear in z on the z-face lattice inside the box.
            if lattice == Lattice::Faces(2) {
                let x = Vec3::new(0.4, 0.5, 0.53);
                let s = g.stencil(lattice, &x);
                let z: f64 = s.iter().map(|&(n, w)| w * g.node_position(lattice, n as usize).z).sum();
                assert!((z - x.z).abs() < 1e-14);
            }
        }
    }

    /// The momentum kernel hands an outflow face's weight to the face a
    /// cell inside and changes nothing elsewhere.
    #[test]
    fn momentum_stencil_folds_only_the_outflow_face() {
        let g = grid();
        let z = Lattice::Faces(2);
        let near_outlet = Vec3::new(0.4, 0.5, 0.97);
        let top = g.dims(z)[2] - 1;
        let plain = g.stencil(z, &near_outlet);
        let folded = g.momentum_stencil(z, &near_outlet);
        let on_layer = |s: &Stencil, k: usize| -> f64 {
            s.iter().filter(|&&(n, _)| (n as usize) / (g.dims(z)[0] * g.dims(z)[1]) == k).map(|&(_, w)| w).sum()
        };
        assert!((on_layer(&plain, top) - 0.85).abs() < 1e-12);
        assert_eq!(on_layer(&folded, top), 0.0);
        assert!((on_layer(&folded, top - 1) - 1.0).abs() < 1e-12);
        // The wall at z = 0 and the other lattices are left as they are.
        for (lattice, x) in
            [(z, Vec3::new(0.4, 0.5, 0.03)), (Lattice::Cells, near_outlet), (Lattice::Faces(0), near_outlet)]
        {
            assert_eq!(g.stencil(lattice, &x), g.momentum_stencil(lattice, &x));
        }
    }
}
