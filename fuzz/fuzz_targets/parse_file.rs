//! Any bytes as a `.tube.ron` file: parse, build, step a little. No panic,
//! hang or exhausted memory (the file caps bound the work); a built tube is
//! finite and a step finite or changing nothing. The body is
//! `tube_spline::testing::fuzz::parse_file`, which the stable property run
//! (`crates/tube_spline/tests/fuzz_properties.rs`) also runs.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| tube_spline::testing::fuzz::parse_file(data));
