//! Concept library loading (`ConceptLibrary::from_json`: parse and validate); a library that loads
//! is mirrored, listed and reported, as `pmc concepts show` and synthesis do.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else { return };
    if let Ok(lib) = pmc_concepts::ConceptLibrary::from_json(s) {
        let _ = lib.mirrored();
        let _ = lib.report_table();
        for n in lib.names() {
            let _ = lib.get(&n);
        }
    }
});
