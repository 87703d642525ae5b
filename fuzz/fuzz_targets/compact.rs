//! Fuzz target `compact`: the check is [`sibap_fuzzing::compact`], shared with the
//! replay test `tests/fuzz_replay.rs`. See `fuzz/README.md`.
#![no_main]

use libfuzzer_sys::fuzz_target;

// Counts heap per thread, so the check can bound a reader's peak (spec 7.2).
#[global_allocator]
static ALLOC: sibap_fuzzing::alloc::Counting = sibap_fuzzing::alloc::Counting;

fuzz_target!(|data: &[u8]| sibap_fuzzing::compact(data));
