//! The domain box: rigid wall planes, open faces and lateral periodicity.

use crate::case::{DomainSpec, Face};
use crate::geometry::Vec3;

/// One rigid plane of the box. A sphere touches it when its centre is closer
/// than its radius; the wall counts as a sphere of infinite radius (R* = r).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wall {
    /// Axis of the plane's normal (0 = x, 1 = y, 2 = z).
    pub axis: usize,
    /// +1 for a min face (normal points into the box along +axis), -1 for a max face.
    pub inward: f64,
    /// Plane coordinate, m.
    pub coordinate: f64,
    /// Name used in outputs: `x_min`, ..., `z_max`.
    pub name: &'static str,
}

impl Wall {
    /// Signed distance from the plane to the centre `x`, m (positive inside).
    #[inline(always)]
    pub fn distance(&self, x: &Vec3) -> f64 {
        (x[self.axis] - self.coordinate) * self.inward
    }

    /// Unit normal pointing into the box.
    #[inline(always)]
    pub fn normal(&self) -> Vec3 {
        let mut unit = Vec3::zeros();
        unit[self.axis] = self.inward;
        unit
    }
}

/// The box and its boundary behaviour.
#[derive(Debug, Clone)]
pub struct Domain {
    /// Lower corner, m.
    pub min: Vec3,
    /// Upper corner, m.
    pub max: Vec3,
    /// Whether x, y, z are periodic.
    pub periodic: [bool; 3],
    /// The rigid planes (faces marked `wall`).
    pub walls: Vec<Wall>,
    /// Faces marked `open`, as planes: a centre beyond one leaves the run.
    pub open_faces: Vec<Wall>,
}

const FACE_NAMES: [[&str; 2]; 3] = [["x_min", "x_max"], ["y_min", "y_max"], ["z_min", "z_max"]];

impl Domain {
    /// Builds the domain of a validated case.
    pub fn new(spec: &DomainSpec) -> Domain {
        let min = Vec3::from(spec.min);
        let max = Vec3::from(spec.max);
        let mut walls = Vec::new();
        let mut open_faces = Vec::new();
        let mut periodic = [false; 3];
        for axis in 0..3 {
            let (lo, hi) = spec.boundaries.axis(axis);
            periodic[axis] = lo == Face::Periodic;
            for (face, inward, coordinate, name) in
                [(lo, 1.0, min[axis], FACE_NAMES[axis][0]), (hi, -1.0, max[axis], FACE_NAMES[axis][1])]
            {
                let plane = Wall { axis, inward, coordinate, name };
                match face {
                    Face::Wall => walls.push(plane),
                    Face::Open => open_faces.push(plane),
                    Face::Periodic => {}
                }
            }
        }
        Domain { min, max, periodic, walls, open_faces }
    }

    /// Box edge lengths, m.
    pub fn lengths(&self) -> Vec3 {
        self.max - self.min
    }

    /// The shortest vector from `b` to `a` under the periodic images, m,
    /// for centres inside the box or at most half a box outside it (true
    /// between neighbour-list rebuilds, which wrap the centres).
    #[inline(always)]
    pub fn separation(&self, a: &Vec3, b: &Vec3, lengths: &Vec3) -> Vec3 {
        let mut d = a - b;
        for axis in 0..3 {
            if self.periodic[axis] {
                let half = 0.5 * lengths[axis];
                if d[axis] > half {
                    d[axis] -= lengths[axis];
                } else if d[axis] < -half {
                    d[axis] += lengths[axis];
                }
            }
        }
        d
    }

    /// Maps a centre back into the box along periodic axes.
    pub fn wrap(&self, x: &mut Vec3) {
        for axis in 0..3 {
            if self.periodic[axis] {
                let l = self.max[axis] - self.min[axis];
                x[axis] = self.min[axis] + (x[axis] - self.min[axis]).rem_euclid(l);
            }
        }
    }

    /// Whether a centre has left the box through an open face.
    pub fn has_left(&self, x: &Vec3) -> bool {
        self.open_faces.iter().any(|f| f.distance(x) < 0.0)
    }
}
