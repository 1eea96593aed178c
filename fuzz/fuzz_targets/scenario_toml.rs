//! `swarm_common::scenario::Scenario::from_toml_str` on arbitrary text: never panics, every
//! refusal names a key, and every scenario it accepts keeps the promises of its docs
//! (swarm_fuzz::checks::scenario).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    swarm_fuzz::checks::scenario(data);
});
