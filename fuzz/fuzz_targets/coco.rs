//! COCO keypoint annotations (`read_coco`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = pmc_fuzz::write("c.json", data);
    let res = pmc_io::read_coco(&p);
    pmc_fuzz::check_io(&res, &p);
});
