//! The world: it integrates every UAV's rigid body, detects collisions and decides what
//! each UAV can sense.
//!
//! # Layout
//! Sans-io cores (plain functions of their inputs; no bus, no clock):
//! - [`physics`]: the mixer, the rigid-body dynamics, the Lie-group integrator, the fleet
//!   stepped under zero-order hold, collisions, and the spatial hash they search.
//! - [`air`]: wind and gusts, the airframe's drag, the rotor wake of a UAV above another.
//! - [`sim`]: the world tick by tick: sensing, observations out, commands in, physics, the
//!   failsafe, per-UAV books, the containment check and tracking errors, end conditions.
//! - [`clock`]: the lockstep and real-time clocks' rules: which commands apply, whom a
//!   tick waits for, what a missed deadline does.
//! - [`engine`]: what both engines (the bus world and `launch run --engine inproc`) do the same
//!   way: take a command, write the run's files, build the summary.
//! - [`driver`]: the one tick loop both engines run, over a [`driver::Transport`]: publish the
//!   observations, gather commands until the clock has them or the deadline passes, integrate,
//!   write, report; the wall clock's deadlines are kept here.
//!
//! Process shell:
//! - [`runtime`]: the zenoh session, the join handshake and liveliness ([`runtime::registry`]),
//!   as the bus world's transport.
//! - [`record`]: `run.mcap` for Foxglove, and the live view over Foxglove's WebSocket protocol.
//! - [`cli`]: the process's arguments; `src/main.rs` is only `main`.
//!
//! The run folder's files (`trajectory.csv`, `events.csv`, `summary.json`) are owned by
//! `swarm_common::run_folder`.

pub mod air;
pub mod cli;
pub mod clock;
pub mod driver;
pub mod engine;
pub mod physics;
pub mod record;
pub mod runtime;
pub mod sim;
