//! `swarm_common::protocol::decode::<JoinReply>` on arbitrary bytes: never panics, and whatever
//! decodes re-encodes canonically and is refused when truncated, extended, re-versioned or
//! oversized (swarm_fuzz::checks::message).
#![no_main]

use libfuzzer_sys::fuzz_target;
use swarm_common::protocol::JoinReply;

fuzz_target!(|data: &[u8]| {
    swarm_fuzz::checks::message::<JoinReply>(data);
});
