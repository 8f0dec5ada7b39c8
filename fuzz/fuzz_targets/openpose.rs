//! An OpenPose output folder (`read_openpose` on a directory of `*_keypoints.json` frames); the
//! input's frames are separated by the byte 0x1E (see `pmc_fuzz`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let d = pmc_fuzz::write_openpose(data);
    let res = pmc_io::read_openpose(&d);
    pmc_fuzz::check_io(&res, &d);
});
