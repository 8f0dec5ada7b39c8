//! The program parser (`Program::parse`, text and JSON forms), with the bundled library's concepts
//! as the known names and with none.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(s) = std::str::from_utf8(data) else { return };
    for known in [pmc_fuzz::known_concepts(), &[][..]] {
        if let Ok(p) = pmc_concepts::Program::parse(s, known) {
            // What parses prints back to text that parses to the same program.
            let again = pmc_concepts::Program::parse(&p.to_string(), known);
            assert!(matches!(&again, Ok(q) if *q == p) || known.is_empty(), "{s:?} -> {p} -> {again:?}");
            let _ = (p.normalised(), p.tokens(), p.to_json());
        }
    }
});
