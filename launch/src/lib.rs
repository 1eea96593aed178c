//! `launch`: the command users type. It runs scenarios (`launch run`, on either engine),
//! batches of random scenarios, figures, benchmarks, and the single processes of a run
//! spread over machines (`launch world`, `launch agent`, `launch router`).
//!
//! # Layout
//! Running one scenario:
//! - [`run`]: `launch run`: checks the input, then runs the bus engine (a world process and one
//!   agent process per UAV, through [`children`]) or the in-process engine ([`inproc`]), and
//!   prints the summary ([`report`]).
//! - [`inproc`]: the in-process engine: the world's tick and every agent's onboard logic in one
//!   process, through the wire's encoding; the same files as the bus engine.
//! - [`faults`]: fault injection (`--lose-agent UAV@TICK`).
//! - [`motion`]: `--motion stop|continuous`, over the scenario file's `[motion] kind`.
//! - [`children`]: the child processes, their logs, and the guarantee that none outlives launch.
//! - [`salvage`]: the summary rebuilt from a world that died mid-run.
//!
//! Many runs and what they show:
//! - [`batch`]: `launch batch`: UAV counts × seeds, several at a time; tables and a plot.
//! - [`plot`]: `launch plot`: the paper's figures from a run folder.
//! - [`bench`]: `launch bench`: the tick round trip beside a bare zenoh loop, start-up, memory.
//!
//! Runs across machines:
//! - [`credentials`]: `launch credentials`: a secure run's certificates and per-UAV logins, and
//!   with `--compose` the compose file of a secure run in containers.
//! - [`router`]: `launch router`: a bare zenoh router that several runs or machines share.
//!
//! `src/main.rs` only parses the command line and calls these.

pub mod batch;
pub mod bench;
pub mod children;
pub mod credentials;
pub mod faults;
pub mod inproc;
pub mod motion;
pub mod plot;
pub mod report;
pub mod router;
pub mod run;
pub mod salvage;
