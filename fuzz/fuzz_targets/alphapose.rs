//! AlphaPose result JSON (`read_alphapose`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = pmc_fuzz::write("a.json", data);
    let res = pmc_io::read_alphapose(&p);
    pmc_fuzz::check_io(&res, &p);
});
