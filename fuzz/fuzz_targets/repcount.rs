//! A RepCount-layout dataset folder (`read_repcount`): index.csv, keypoints_xy_u16.npy and an
//! optional detected_u8.npy packed into one input (see `pmc_fuzz`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let d = pmc_fuzz::write_repcount(data);
    let res = pmc_io::read_repcount(&d);
    pmc_fuzz::check_io(&res, &d);
});
