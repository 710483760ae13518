//! Any bytes as a model of every kind (the paper's, curved, the beams, the
//! three rods) and up to 24 calls of every mutator: no panic, no `Ok` with
//! a non-finite value anywhere, no `Err` that changed the model. The body
//! is `tube_spline::testing::fuzz::builder`, which the stable property run
//! (`crates/tube_spline/tests/fuzz_properties.rs`) also runs.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    tube_spline::testing::fuzz::builder(data);
});
