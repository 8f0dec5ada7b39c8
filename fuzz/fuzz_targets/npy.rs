//! NPY `T x J x 2|3` keypoints (`read_npy_sequence`, through `npy::parse`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = pmc_fuzz::write("k.npy", data);
    let res = pmc_io::read_npy_sequence(&p);
    pmc_fuzz::check_io(&res, &p);
});
