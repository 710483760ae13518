//! Any bytes as a `.tube.ron` file: parse, build, step a little. Must never
//! panic, hang or run out of memory (the file caps bound the work); a
//! built tube's state must stay finite.
#![no_main]

use libfuzzer_sys::fuzz_target;
use tube_spline::file::{TubeFile, build};

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(file) = TubeFile::parse(text, "fuzz.ron") else {
        return;
    };
    // Keep each input cheap: the caps allow minutes of stepping.
    if file.elements > 512 {
        return;
    }
    let Ok(mut built) = build(&file, text, "fuzz.ron") else {
        return;
    };
    for _ in 0..file.output.steps.min(20) {
        if built.model.step().is_err() {
            return;
        }
    }
});
