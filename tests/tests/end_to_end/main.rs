//! The end-to-end tests, one binary (linked once): the real `world`, `agent` and `launch`
//! binaries over real zenoh sessions on loopback, and in containers. Each module is one area.

mod agent_exit;
mod batch;
mod bus;
mod compose;
mod coordination;
mod endings;
mod engines;
mod faults;
mod flood;
mod interrupt;
mod launch_faults;
mod live;
mod motion;
mod paper;
mod plot;
mod recording;
mod regressions;
mod scenarios;
mod secure;
mod shard;
mod world_killed;
