//! Types shared by every process of the swarm: geometry on SO(3), the grid, the
//! vehicle/controller/simulation parameters with the paper's defaults, the scenario
//! file, and the wire protocol.
//!
//! # Layout
//! - [`bus`] (feature `bus`): zenoh session settings and the telemetry init.
//! - [`controller`]: the Lee–Leok–McClamroch geometric controller on SE(3) (docs/model.md §6),
//!   flown by each agent and by the world's onboard failsafe when an agent is lost.
//! - [`geometry`]: hat/vee maps, the SO(3) exponential, orthogonality checks.
//! - [`grid`]: cells, the room and its obstacle occupancy.
//! - [`params`]: typed `[vehicle]`, `[controller]`, `[sim]`, `[sensing]`, `[policy]` tables.
//!   Every default lives here, once.
//! - [`intent`]: what a UAV broadcasts to its neighbours (claims, priority, mode).
//! - [`protocol`]: the versioned wire messages and key expressions, and the world's reports
//!   to its launcher ([`protocol::report`]: where it listens, clock started, progress).
//! - [`state`]: the rigid-body state and the thrust/moment command.
//! - [`summary`]: `summary.json`, as the world writes it and `launch` and tests read it.
//! - [`run_folder`]: the run folder's file names and formats (docs/files.md §2): the writers
//!   of `trajectory.csv`, `events.csv`, `summary.json` and `scenario.toml`, and their readers.
//! - [`secure`] (feature `bus`): secure mode's per-run credentials and access control.
//! - [`scenario`]: the TOML scenario file (docs/files.md §1), its validation and the seeded draw.
//!
//! Nothing in this crate does I/O except [`scenario::Scenario::load`], which reads a file,
//! [`run_folder`], which writes and reads a run's files, and the `bus` and `secure` modules,
//! which only the process crates enable.

#[cfg(feature = "bus")]
pub mod bus;
pub mod controller;
mod exact;
pub mod geometry;
pub mod graph;
pub mod grid;
pub mod intent;
pub mod params;
pub mod protocol;
pub mod run_folder;
pub mod scenario;
#[cfg(feature = "bus")]
pub mod secure;
pub mod state;
pub mod summary;

/// Standard gravity g [m/s²] (docs/model.md §1).
pub const GRAVITY: f64 = 9.81;
