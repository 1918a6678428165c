//! Fuzz target: obj (the contract is fuzz/checks.rs's `obj`).
#![no_main]

#[allow(dead_code)] // each target uses one of the checks
#[path = "../checks.rs"]
mod checks;

libfuzzer_sys::fuzz_target!(|data: &[u8]| checks::obj(data));
