//! The edit-operation parser (`edit::parse_ops`), with the bundled library's concepts as known names.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else { return };
    let _ = pmc_concepts::edit::parse_ops(s, pmc_fuzz::known_concepts());
    let _ = pmc_concepts::edit::parse_ops(s, &[]);
});
