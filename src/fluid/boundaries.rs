//! The grid's open faces: inflow at a set rate or a held pressure, the
//! outflow through a filter medium (Darcy), and the rates through them.

use super::clamps::Clamp;
use super::grid::{FluidFace, Lattice};
use super::*;

impl Fluid {
    /// Velocity of inflow faces: the superficial speed over the face porosity.
    pub(super) fn set_inflow_velocity(&mut self) {
        for a in 0..3 {
            let lattice = Lattice::Faces(a);
            for node in 0..self.velocity[a].len() {
                if let Some(side) = self.grid.boundary_side(lattice, node)
                    && let FluidFace::Inflow(speed) = self.grid.faces[a][side]
                {
                    let inward = if side == 0 { 1.0 } else { -1.0 };
                    let eps = self.clamps.floor_porosity(self.face_porosity[a][node], Clamp::InflowPorosity);
                    self.velocity[a][node] = inward * speed / eps;
                }
            }
        }
    }

    /// Pressure on the inner side of the filter medium at outflow node `n`
    /// of lattice `b` on `side`, Pa: mu R_m times the outward superficial
    /// velocity (the outlet beyond is at zero).
    pub(super) fn medium_pressure(&self, b: usize, n: usize, side: usize) -> f64 {
        let outward = if side == 0 { -1.0 } else { 1.0 };
        let resistance = self.settings.viscosity * self.settings.medium_resistance;
        resistance * outward * self.face_porosity[b][n] * self.velocity[b][n]
    }

    /// 1 + kappa (2 / h) mu R_m on an outflow node (1 elsewhere): with the
    /// medium's pressure depending on the face velocity, the projection
    /// solves for that velocity implicitly, which divides its update by this.
    pub(super) fn medium_factor(&self, b: usize, n: usize) -> f64 {
        if self.settings.medium_resistance == 0.0 || self.components[b].unknown_of[n] != u32::MAX {
            return 1.0;
        }
        1.0 + self.kappa(b, n) * 2.0 / self.grid.spacing[b] * self.settings.viscosity * self.settings.medium_resistance
    }

    /// Mean pressure on the medium side of the outflow faces normal to
    /// `axis` on `side`, Pa (the pressure drop across the medium).
    pub fn medium_pressure_drop(&self, axis: usize, side: usize) -> f64 {
        let lattice = Lattice::Faces(axis);
        let nodes: Vec<usize> =
            (0..self.velocity[axis].len()).filter(|&n| self.grid.boundary_side(lattice, n) == Some(side)).collect();
        nodes.iter().map(|&n| self.medium_pressure(axis, n, side)).sum::<f64>() / nodes.len().max(1) as f64
    }

    /// Superficial speed of the inflow, m/s (zero without an inflow face).
    pub fn inflow_speed(&self) -> f64 {
        let speeds = self.grid.faces.iter().flatten().filter_map(|f| match f {
            FluidFace::Inflow(q) => Some(*q),
            _ => None,
        });
        speeds.fold(0.0, f64::max)
    }

    /// Volume flow in through the inflow faces, m^3/s.
    pub fn inflow_rate(&self) -> f64 {
        let mut rate = 0.0;
        for a in 0..3 {
            let cells = self.grid.cells[(a + 1) % 3] * self.grid.cells[(a + 2) % 3];
            let area = self.grid.cell_volume() / self.grid.spacing[a] * cells as f64;
            for face in &self.grid.faces[a] {
                if let FluidFace::Inflow(q) = face {
                    rate += q * area;
                }
            }
        }
        rate
    }

    /// Mean pressure of the cell layer at the z_max face, Pa: the pressure
    /// that constant-pressure filtration holds.
    pub fn inflow_pressure(&self) -> f64 {
        let [nx, ny, nz] = self.grid.cells;
        let top = &self.pressure[(nz - 1) * nx * ny..];
        top.iter().sum::<f64>() / top.len() as f64
    }

    /// Sets the inflow rate for the coming step so that the inflow pressure
    /// becomes `target` (Pa). Through medium and cake the creeping flow obeys
    /// Darcy's law, pressure proportional to rate, so the rate is scaled by
    /// target / measured, the factor bounded to [1/2, 2] per step so that a
    /// start-up transient cannot swing it.
    pub(super) fn hold_inflow_pressure(&mut self, target: f64) {
        let measured = self.inflow_pressure();
        if self.steps == 0 || measured <= 0.0 {
            return;
        }
        let ratio = target / measured;
        if !(0.5..=2.0).contains(&ratio) {
            self.clamps.acted(Clamp::PressureController);
        }
        let speed = self.inflow_speed() * ratio.clamp(0.5, 2.0);
        for face in self.grid.faces.iter_mut().flatten() {
            if let FluidFace::Inflow(q) = face {
                *q = speed;
            }
        }
    }

    /// Volume flow out through the outflow faces, m^3/s.
    pub fn outflow_rate(&self) -> f64 {
        let mut rate = 0.0;
        for a in 0..3 {
            let area = self.grid.cell_volume() / self.grid.spacing[a];
            let lattice = Lattice::Faces(a);
            for (n, u) in self.velocity[a].iter().enumerate() {
                if let Some(side) = self.grid.boundary_side(lattice, n)
                    && self.grid.faces[a][side] == FluidFace::Outflow
                {
                    let outward = if side == 0 { -1.0 } else { 1.0 };
                    rate += outward * self.face_porosity[a][n] * u * area;
                }
            }
        }
        rate
    }
}
