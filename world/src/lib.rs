//! The world: it integrates every UAV's rigid body, detects collisions and decides what
//! each UAV can sense.
//!
//! # Layout
//! Sans-io core (plain functions of their inputs; no bus, no clock):
//! - [`mixer`]: (f, M) ↔ four rotor thrusts, with per-rotor saturation.
//! - [`dynamics`]: the rigid-body equations of docs/model.md §2 (z up).
//! - [`integrator`]: a Lie-group integrator that keeps R on SO(3) by construction.
//! - [`fleet`]: many UAVs stepped together under zero-order-hold commands.
//! - [`collision`]: UAV spheres against each other, obstacle cells and the room's walls.
//! - [`sensing`]: what each UAV observes within its range, through a spatial index.
//! - [`clock`]: the lockstep and real-time clocks' rules: which commands apply, whom a
//!   tick waits for, what a missed deadline does.
//! - [`sim`]: the world tick by tick: observations out, commands in, physics, bookkeeping,
//!   end conditions.
//!
//! Process shell:
//! - [`registry`]: which agent flies which UAV (join handshake, liveliness).
//! - [`runtime`]: the zenoh session and the tick loop that runs the clock on the wall clock.
//! - [`record`]: `run.mcap` for Foxglove, and the live view over Foxglove's WebSocket protocol.
//! - [`cli`]: the process's arguments; `src/main.rs` is only `main`.

pub mod cli;
pub mod clock;
pub mod collision;
pub mod dynamics;
pub mod engine;
pub mod failsafe;
pub mod fleet;
pub mod integrator;
pub mod mixer;
pub mod record;
pub mod registry;
pub mod runtime;
pub mod sensing;
pub mod sim;
