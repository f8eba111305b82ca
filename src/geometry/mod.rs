//! Vectors and sphere geometry: the types every other module builds on.

pub mod overlap;

use nalgebra::Vector3;

/// Three-vector of f64 (m, m/s or N depending on the array).
pub type Vec3 = Vector3<f64>;
