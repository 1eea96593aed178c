//! The properties the fuzz targets check. They live in [`checks`], one file with no fuzzer
//! dependency, which `common/tests/fuzz_corpus.rs` includes by path: the stable test suite
//! replays the corpus through exactly the checks the fuzzer runs.

pub mod checks;
