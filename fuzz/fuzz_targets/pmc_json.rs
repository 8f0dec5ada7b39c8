//! The pmc sequence JSON (`read_sequence_json`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = pmc_fuzz::write("s.json", data);
    let res = pmc_io::read_sequence_json(&p);
    pmc_fuzz::check_io(&res, &p);
});
