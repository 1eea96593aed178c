//! One UAV's onboard software: its local map, its A* planner, the paper's coordination
//! rules and the geometric controller.
//!
//! # Layout
//! Sans-io core (plain functions of their inputs; no bus, no clock):
//! - [`controller`]: the Lee–Leok–McClamroch geometric controller on SE(3) (docs/model.md §6); it
//!   lives in `swarm_common::controller` because the world's failsafe flies it too.
//! - [`astar`]: 6-connected A* over the grid with a Manhattan heuristic.
//! - [`local_map`]: obstacles remembered once sensed, unknown cells assumed free.
//! - [`prediction`]: a neighbour's next cell from its observed moves.
//! - [`coordination`]: priorities, claims, waits and the stalemate rule
//!   (docs/coordination.md §5–§7).
//! - [`motion`]: continuous motion: the cells held ahead and the smooth reference flown
//!   through them (docs/coordination.md §11, docs/model.md §7).
//! - [`velocity_filter`]: the low-pass on a noisy velocity estimate (docs/model.md §10).
//! - [`onboard`]: all of the above as one function: observation in, command out.
//!
//! Process shell:
//! - [`runtime`]: the join handshake and the observation → command loop over zenoh.
//! - [`cli`]: the process's arguments; `src/main.rs` is only `main`.

pub mod astar;
pub mod cli;
pub use swarm_common::controller;
pub mod coordination;
pub mod local_map;
pub mod motion;
pub mod onboard;
pub mod prediction;
pub mod runtime;
pub mod velocity_filter;
