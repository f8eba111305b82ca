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
