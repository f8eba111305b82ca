//! The integration tests, one module per file, in one binary: the harness
//! then runs any two tests at once (the long bed and cake runs beside the
//! short ones), and the crate is linked once.
//!
//!     cargo test --release --test suite [module::test name filter]

mod bad_input;
mod checkpoints;
mod common;
mod contact_energy;
mod coupling;
mod drag;
mod feed;
mod fields;
mod friction;
mod hard_cases;
mod history;
mod layer;
mod mpi;
mod outputs;
mod overrides;
mod physics;
mod scale;
mod verification_page;
mod wall_material;
