//! The stable counterpart of the cargo-fuzz targets `program`, `edit_ops`, `library` and `model`
//! (`fuzz/`, docs/fuzzing.md): the program parser, the edit-operation parser, concept library
//! loading and description model loading on a few thousand seeded mutants of real inputs (the
//! bundled library and model, real RepCount transcripts where `../shared/data` is present). Each
//! must return `Ok` or `Err`, never panic. Deterministic: the same mutants every run.

use pmc_concepts::{edit::parse_ops, ConceptLibrary, Program};
use std::path::PathBuf;

/// xorshift64*: a tiny deterministic generator.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const NUMBERS: &[&str] = &[
    "0", "-1", "1", "-0", "1e308", "1e999", "NaN", "4294967296", "18446744073709551616", "9223372036854775807",
    "99999999999999999999999", "0.5", "1e-320", "1000", "1001", "20", "0.05", "0.049", "null", "[]", "\"x\"",
];
const BYTES: &[u8] = b"{}[],:\";x*X 0123456789-._\n\t\xc3\x97\xff";

/// One mutation at a position in `range` (the whole input by default).
fn mutate_in(b: &mut Vec<u8>, rng: &mut Rng, range: std::ops::Range<usize>) {
    if b.is_empty() || range.is_empty() {
        b.push(BYTES[rng.below(BYTES.len())]);
        return;
    }
    let i = range.start + rng.below(range.len().min(b.len() - range.start));
    match rng.below(7) {
        0 => b[i] ^= 1 << rng.below(8),
        1 => b.truncate(i),
        2 => b.insert(i, BYTES[rng.below(BYTES.len())]),
        3 => {
            let n = rng.below(16).min(b.len() - i);
            b.drain(i..i + n);
        }
        4 | 5 => {
            let Some(s) = (i..b.len()).find(|&k| b[k].is_ascii_digit()) else { return };
            let e = (s..b.len()).find(|&k| !matches!(b[k], b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+')).unwrap_or(b.len());
            b.splice(s..e, NUMBERS[rng.below(NUMBERS.len())].bytes());
        }
        _ => {
            let n = rng.below(64).min(b.len() - i);
            let chunk: Vec<u8> = b[i..i + n].to_vec();
            let at = rng.below(b.len() + 1);
            b.splice(at..at, chunk);
        }
    }
}

fn mutant(seed: &[u8], rng: &mut Rng) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(4) {
        let n = b.len();
        mutate_in(&mut b, rng, 0..n);
    }
    b
}

fn repo(rel: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..").join(rel)
}

fn bundled() -> (String, Vec<String>) {
    let s = std::fs::read_to_string(repo("models/default/concepts.json")).unwrap();
    let names = ConceptLibrary::from_json(&s).unwrap().names();
    (s, names)
}

/// Real transcripts (`squat x4, jump_jack x6`) of the RepCount index files, where present.
fn real_transcripts() -> Vec<String> {
    let mut out = Vec::new();
    for split in ["repcount_dev", "repcount_dev_mix"] {
        let p = repo("../shared/data").join(split).join("index.csv");
        let Ok(text) = std::fs::read_to_string(&p) else {
            eprintln!("skipped: {} not found (../shared/data is absent in this checkout)", p.display());
            continue;
        };
        // The transcript is the last field (quoted when it holds commas).
        out.extend(text.lines().skip(1).take(20).filter_map(|l| {
            let t = l.rsplit_once(",\"").map(|(_, t)| t.trim_end_matches('"')).or_else(|| l.rsplit_once(',').map(|(_, t)| t))?;
            Some(t.to_string())
        }));
    }
    out
}

#[test]
fn mutated_programs_and_edit_ops_never_panic() {
    let (_, known) = bundled();
    let mut programs: Vec<String> = [
        "jump_jack x5; squat x3",
        "squat x 2, push_up*3",
        "squatx3",
        "jump_jack \u{d7}4;",
        "  situp X12 ; pull_up x1000",
        r#"{"blocks": [{"concept": "squat", "count": 3}, {"concept": "jump_jack", "count": 1}]}"#,
        r#"[{"concept": "push_up", "count": 2}]"#,
    ]
    .map(String::from)
    .into();
    programs.extend(real_transcripts());
    let ops = ["count 1 8; delete 2", "insert 1 squat x2", "replace 1 squat; speed 1 1.5", "speed 2 20; insert 3 jump_jack x1000"];
    let mut rng = Rng(0x2545_F491_4F6C_DD1D);
    let empty: Vec<String> = Vec::new();
    for m in 0..3000 {
        let seed = if m % 3 == 2 { ops[rng.below(ops.len())].as_bytes() } else { programs[rng.below(programs.len())].as_bytes() };
        let b = mutant(seed, &mut rng);
        let s = String::from_utf8_lossy(&b);
        for k in [&known, &empty] {
            if let Ok(p) = Program::parse(&s, k) {
                // What parses prints back to text that parses to the same program.
                if !k.is_empty() {
                    match Program::parse(&p.to_string(), k) {
                        Ok(again) => assert_eq!(again, p, "{s:?}"),
                        Err(e) => panic!("{s:?} parsed as {p}, which does not parse back: {e}"),
                    }
                }
            }
            let _ = parse_ops(&s, k);
        }
    }
}

#[test]
fn mutated_concept_libraries_never_panic() {
    let (text, _) = bundled();
    let v: serde_json::Value = serde_json::from_str(&text).unwrap();
    // The bundled library and a two-concept cut of it (faster to parse, same structure).
    let mut small = v.clone();
    small["concepts"].as_array_mut().unwrap().truncate(2);
    let seeds = [text.into_bytes(), serde_json::to_vec(&small).unwrap()];
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    for m in 0..400 {
        let b = mutant(&seeds[(m % 4 != 0) as usize], &mut rng);
        let Ok(s) = std::str::from_utf8(&b) else { continue };
        if let Ok(lib) = ConceptLibrary::from_json(s) {
            let _ = lib.mirrored();
            let _ = lib.report_table();
        }
    }
}

#[test]
fn mutated_description_models_never_panic() {
    let config = std::fs::read(repo("models/default/config.json")).unwrap();
    let weights = std::fs::read(repo("models/default/model.safetensors")).unwrap();
    // safetensors: u64 LE header length, then the JSON header; mutate it more often than the data.
    let header_end = 8 + u64::from_le_bytes(weights[..8].try_into().unwrap()) as usize;
    let mut rng = Rng(0xD1B5_4A32_D192_ED03);
    for m in 0..150 {
        let (c, w) = if m % 2 == 0 {
            (mutant(&config, &mut rng), weights.clone())
        } else {
            let mut w = weights.clone();
            for _ in 0..1 + rng.below(3) {
                let r = if rng.below(4) == 0 { 0..w.len() } else { 0..header_end.min(w.len()) };
                mutate_in(&mut w, &mut rng, r);
            }
            (config.clone(), w)
        };
        let Ok(c) = std::str::from_utf8(&c) else { continue };
        let _ = pmc_describe::Model::from_bytes(c, &w);
    }
}
