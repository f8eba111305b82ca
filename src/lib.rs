//! sedem: particle sedimentation and filtration by the discrete element
//! method — Hertz spheres in a viscous fluid, verified against exact answers.
//!
//! The time step is [`simulation::Simulation::step`]; each stage has its own
//! module. All quantities are SI (m, kg, s, Pa, N, J).

#![warn(missing_docs)]

pub mod case;
pub mod cells;
pub mod checkpoint;
pub mod contact;
pub mod contact_state;
pub mod diagnostics;
pub mod feed;
pub mod fluid;
pub mod geometry;
pub mod integrate;
pub mod layer;
pub mod neighbors;
pub mod output;
pub mod particles;
pub mod persist;
pub mod ranks;
pub mod run;
pub mod setup;
pub mod simd;
pub mod simulation;
pub mod step_control;
pub mod sweep;
pub mod verify;
pub mod walls;
