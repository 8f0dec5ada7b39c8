//! CSV `frame,joint,x,y[,confidence]` (`read_csv`, layout inferred).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = pmc_fuzz::write("k.csv", data);
    let res = pmc_io::read_csv(&p);
    pmc_fuzz::check_io(&res, &p);
});
