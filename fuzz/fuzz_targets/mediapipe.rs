//! MediaPipe BlazePose JSON (`read_mediapipe_json`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = pmc_fuzz::write("m.json", data);
    let res = pmc_io::read_mediapipe_json(&p);
    pmc_fuzz::check_io(&res, &p);
});
