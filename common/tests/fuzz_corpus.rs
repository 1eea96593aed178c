//! Replays every fuzz input kept in the repository (`fuzz/corpus/<target>/`, the minimised corpus,
//! and `fuzz/seeds/<target>/`, the seeds written by `fuzz/examples/seed_corpus.rs`) through the
//! same checks the fuzz targets run (`fuzz/src/checks.rs`, included here by path), on the stable
//! toolchain and without a fuzzer: CI keeps every input the fuzzer ever found interesting
//! passing. docs/fuzzing.md says how to run the fuzzers themselves.

#[path = "../../fuzz/src/checks.rs"]
mod checks;

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use swarm_common::protocol::{AgentToWorld, Hello, JoinReply, WorldToAgent};

fn fuzz_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fuzz")
}

/// The files of `dir`, sorted; fails when the folder is missing or empty.
fn files(dir: &Path) -> Vec<PathBuf> {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| {
        panic!("{} is missing ({e}): the fuzz corpus belongs in the repository (docs/fuzzing.md)", dir.display())
    });
    let mut files: Vec<PathBuf> =
        entries.map(|e| e.expect("a directory entry").path()).filter(|p| p.is_file()).collect();
    files.sort();
    assert!(
        !files.is_empty(),
        "{} is empty: the fuzz corpus belongs in the repository (docs/fuzzing.md)",
        dir.display()
    );
    files
}

/// Runs `check` on every corpus and seed input of `target` and on `extra`; returns (inputs,
/// accepted).
/// Fails naming every input whose check panicked.
fn replay(target: &str, extra: Vec<PathBuf>, check: impl Fn(&[u8]) -> bool) -> (usize, usize) {
    let mut inputs = files(&fuzz_dir().join("corpus").join(target));
    inputs.extend(files(&fuzz_dir().join("seeds").join(target)));
    inputs.extend(extra);
    let mut accepted = 0;
    let mut failed = Vec::new();
    for path in &inputs {
        let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        match catch_unwind(AssertUnwindSafe(|| check(&bytes))) {
            Ok(ok) => accepted += ok as usize,
            Err(_) => failed.push(path.display().to_string()),
        }
    }
    eprintln!("{target}: {} inputs replayed, {accepted} accepted, {} failed", inputs.len(), failed.len());
    assert!(
        failed.is_empty(),
        "{target}: these inputs fail their fuzz checks (panic messages above):\n{}",
        failed.join("\n")
    );
    (inputs.len(), accepted)
}

/// A message corpus must hold some messages of the current protocol version, or the fuzzer
/// would only ever exercise the version check.
fn message_target(target: &str, check: impl Fn(&[u8]) -> bool) {
    let (inputs, accepted) = replay(target, Vec::new(), check);
    assert!(
        accepted > 0,
        "{target}: none of its {inputs} inputs decodes with this protocol version: after a protocol change, \
         regenerate the seeds with `cargo run --manifest-path fuzz/Cargo.toml --example seed_corpus`"
    );
}

#[test]
fn decode_hello_corpus() {
    message_target("decode_hello", |b| checks::message::<Hello>(b).is_some());
}

#[test]
fn decode_join_reply_corpus() {
    message_target("decode_join_reply", |b| checks::message::<JoinReply>(b).is_some());
}

#[test]
fn decode_world_to_agent_corpus() {
    message_target("decode_world_to_agent", |b| checks::message::<WorldToAgent>(b).is_some());
}

#[test]
fn decode_agent_to_world_corpus() {
    message_target("decode_agent_to_world", |b| checks::message::<AgentToWorld>(b).is_some());
}

#[test]
fn scenario_toml_corpus() {
    // The shipped scenarios too, as they are now (the seeds hold copies from when they were written).
    let shipped =
        files(&fuzz_dir().join("../scenarios")).into_iter().filter(|p| p.extension().is_some_and(|e| e == "toml"));
    let (inputs, accepted) = replay("scenario_toml", shipped.collect(), |b| checks::scenario(b).is_some());
    assert!(accepted > 0 && accepted < inputs, "the scenario corpus holds both valid and refused files");
}
