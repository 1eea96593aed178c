//! The physics, sans-io: plain functions of their inputs, no bus, no clock.
//!
//! - [`mixer`]: (f, M) ↔ four rotor thrusts, with per-rotor saturation (docs/model.md §3).
//! - [`dynamics`]: the rigid-body equations (docs/model.md §2, z up).
//! - [`integrator`]: a Lie-group integrator that keeps R on SO(3) by construction (docs/model.md §5).
//! - [`fleet`]: many UAVs stepped together under zero-order-hold commands.
//! - [`collision`]: UAV spheres against each other, obstacle cells and the room's walls (docs/model.md §4).
//! - [`neighbour_grid`]: the spatial hash collision and sensing search.

pub mod collision;
pub mod dynamics;
pub mod fleet;
pub mod integrator;
pub mod mixer;
pub mod neighbour_grid;
