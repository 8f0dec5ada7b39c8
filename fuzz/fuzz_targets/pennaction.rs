//! Penn Action MAT-files (`read_pennaction`: the MAT header, top-level elements, zlib streams,
//! matrix sub-elements, and the checks of the variables).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = pmc_fuzz::write("p.mat", data);
    let res = pmc_io::read_pennaction(&p);
    pmc_fuzz::check_io(&res, &p);
});
