//! Description model loading (`Model::from_bytes`: config JSON + safetensors weights, packed as in
//! `pmc_fuzz`).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (config, weights) = pmc_fuzz::take_part(data);
    let Ok(config) = std::str::from_utf8(config) else { return };
    let _ = pmc_describe::Model::from_bytes(config, weights);
});
