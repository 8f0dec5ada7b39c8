//! DeepMimic motion `.txt` or `_joints3d.json` (`read_deepmimic`, default camera; the reader dispatches on content).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let p = pmc_fuzz::write("humanoid3d_x.txt", data);
    let res = pmc_io::read_deepmimic(&p, &pmc_io::Camera::default());
    pmc_fuzz::check_io(&res, &p);
});
