//! The state one contact carries from step to step: its tangential and
//! rolling springs, when it last touched, and (JKR) its contact radius. A
//! leaf type, so that the particles (which hold their wall contacts) and the
//! contact laws can both name it.

use crate::geometry::Vec3;

/// The state of one contact, seen from its first body (the earlier slot of
/// a pair, or the particle against a wall).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ContactState {
    /// Tangential elastic displacement of the first body relative to the
    /// second at the contact point, m (the spring force is -k_t times it).
    pub spring: Vec3,
    /// Elastic rolling torque on the first body (EPSD law), N m.
    pub rolling: Vec3,
    /// Force evaluation at which the bodies last touched (0: never).
    pub seen: u64,
    /// JKR: sqrt of the contact radius at that evaluation, m^(1/2) (the
    /// Newton start of the next).
    pub contact_root: f64,
}

impl ContactState {
    /// The same contact seen from the other body: both springs change sign.
    pub(crate) fn reversed(self) -> ContactState {
        ContactState { spring: -self.spring, rolling: -self.rolling, ..self }
    }
}

impl ContactState {
    /// Doubles in [`Self::write_to`]'s encoding.
    pub const VALUES: usize = 8;

    /// Appends the state as [`Self::VALUES`] doubles (the evaluation stamp
    /// is exact below 2^53).
    pub fn write_to(&self, out: &mut Vec<f64>) {
        out.extend_from_slice(self.spring.as_slice());
        out.extend_from_slice(self.rolling.as_slice());
        out.push(self.seen as f64);
        out.push(self.contact_root);
    }

    /// The state [`Self::write_to`] wrote at the start of `values`.
    pub fn read_from(values: &[f64]) -> ContactState {
        ContactState {
            spring: Vec3::new(values[0], values[1], values[2]),
            rolling: Vec3::new(values[3], values[4], values[5]),
            seen: values[6] as u64,
            contact_root: values[7],
        }
    }
}
