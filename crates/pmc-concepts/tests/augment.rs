//! Synthesised training videos: labels that match the synthesiser's repetitions, determinism per
//! seed, bad options refused.

use pmc_concepts::augment::{synthetic_from_videos, SyntheticOptions};
use pmc_concepts::describe::{learn_with, LearnOptions};
use pmc_concepts::ConceptSpace;
use pmc_motion::{Labels, Sequence};
use pmc_primitives::ExtractParams;

fn videos() -> Vec<(Sequence, Labels)> {
    let cfg = pmc_sim::SimConfig {
        exercises: vec!["squat".into(), "jump_jack".into()],
        multi_fraction: 0.0,
        ..pmc_sim::SimConfig::default()
    };
    let ds = pmc_sim::simulate_dataset(6, &cfg, 9).expect("simulate");
    ds.items.iter().map(|it| (pmc_describe::features::prepare(&it.sequence).unwrap(), it.labels.clone().unwrap())).collect()
}

#[test]
fn synthetic_videos_are_labelled_by_their_own_repetitions_and_seeded() {
    let v = videos();
    let ep = ExtractParams::without_period_prior();
    let o = SyntheticOptions { videos: 5, max_count: 4, seed: 3, ..SyntheticOptions::default() };
    let a = synthetic_from_videos(&v, &ep, &o).unwrap();
    assert_eq!(a.len(), 5);
    for (s, l) in &a {
        assert_eq!(s.layout(), pmc_describe::features::LAYOUT);
        assert_eq!((l.cycles.len(), l.cycle_types.len()), (l.count, l.count));
        assert!(l.count >= 1 && l.count <= 3 * 4);
        assert!(l.cycles.windows(2).all(|w| w[0].1 <= w[1].0), "{:?}", l.cycles);
        assert!(l.cycles.iter().all(|&(a, b)| a < b && b <= s.num_frames()));
        assert!(l.cycle_types.iter().all(|c| c == "squat" || c == "jump_jack"));
        // The transcript is the run-length form of the repetition types.
        let runs: Vec<String> = l.blocks().iter().map(|(c, n)| format!("{c} x{n}")).collect();
        assert_eq!(l.transcript, runs.join(", "));
        assert!(s.source.name.starts_with("synthetic"));
    }
    // Same seed, same videos, bit for bit; another seed, other videos.
    let b = synthetic_from_videos(&v, &ep, &o).unwrap();
    assert!(a.iter().zip(&b).all(|(x, y)| x.1 == y.1 && x.0.num_frames() == y.0.num_frames()
        && (0..x.0.num_frames()).all(|t| x.0.frame(t) == y.0.frame(t))));
    let c = synthetic_from_videos(&v, &ep, &SyntheticOptions { seed: 4, ..o.clone() }).unwrap();
    assert!(a.iter().zip(&c).any(|(x, y)| x.1 != y.1 || x.0.num_frames() != y.0.num_frames()));
    // Real lead-in / lead-out motion around the synthesised part: the repetitions are the same
    // frames, shifted by the padding, and every padded video is longer or as long.
    let plain = synthetic_from_videos(&v, &ep, &SyntheticOptions { max_idle: 0, ..o.clone() }).unwrap();
    let mut shifted = 0;
    for ((ps, pl), (s, l)) in plain.iter().zip(&a) {
        assert_eq!(pl.cycle_types, l.cycle_types);
        assert!(s.num_frames() >= ps.num_frames());
        let off = l.cycles[0].0 - pl.cycles[0].0;
        shifted += (off > 0) as usize;
        for (&(x, y), &(p, q)) in l.cycles.iter().zip(&pl.cycles) {
            assert_eq!((x - off, y - off), (p, q));
            assert_eq!(s.frame(x), ps.frame(p), "a repetition's frames are the synthesised ones");
        }
    }
    let lead_ins = v.iter().filter(|(_, l)| l.cycles[0].0 >= 5).count();
    assert!(lead_ins == 0 || shifted > 0, "{lead_ins} source videos have a lead-in, none was used");
    // A library of several groups (here with few occurrences, maybe still one) gives valid,
    // labelled videos too, and the same ones for one group as the default.
    let g = synthetic_from_videos(&v, &ep, &SyntheticOptions { groups: 3, ..o.clone() }).unwrap();
    assert_eq!(g.len(), 5);
    assert!(g.iter().all(|(s, l)| l.count >= 1 && l.cycles.iter().all(|&(a, b)| a < b && b <= s.num_frames())));
    let g1 = synthetic_from_videos(&v, &ep, &SyntheticOptions { groups: 1, ..o.clone() }).unwrap();
    assert!(a.iter().zip(&g1).all(|(x, y)| x.1 == y.1 && x.0.num_frames() == y.0.num_frames()));
    // None asked for: none made (and no library learnt).
    assert!(synthetic_from_videos(&[], &ep, &SyntheticOptions::default()).unwrap().is_empty());
    let e = synthetic_from_videos(&v, &ep, &SyntheticOptions { cov_f: (0.5, 0.1), ..o }).unwrap_err().to_string();
    assert!(e.contains("cov_f"), "{e}");
}

#[test]
fn body_concepts_stand_in_for_the_learnt_ones() {
    let v = videos();
    let ep = ExtractParams::without_period_prior();
    // A squat learnt from the raw (pixel) simulated videos in the body space.
    let cfg = pmc_sim::SimConfig { exercises: vec!["squat".into()], multi_fraction: 0.0, ..pmc_sim::SimConfig::default() };
    let raw = pmc_sim::simulate_dataset(4, &cfg, 11).expect("simulate");
    let lo = LearnOptions { body_space: true, extract: ep, ..LearnOptions::default() };
    let (body, _) = learn_with(&raw, None, &lo, "test").unwrap();
    let squat = body.concepts.iter().find(|c| c.name == "squat").unwrap().clone();
    assert_eq!(squat.space, ConceptSpace::Body);
    let o = SyntheticOptions { videos: 8, max_count: 3, seed: 5, ..SyntheticOptions::default() };
    let plain = synthetic_from_videos(&v, &ep, &o).unwrap();
    let with = synthetic_from_videos(&v, &ep, &SyntheticOptions { body_concepts: vec![squat.clone()], ..o.clone() }).unwrap();
    // The same programs; the squats' motion is the body concept's, the jumping jacks' unchanged.
    let (mut squats, mut changed) = (0, 0);
    for ((ps, pl), (s, l)) in plain.iter().zip(&with) {
        assert_eq!(pl.cycle_types, l.cycle_types);
        assert!(l.cycles.iter().all(|&(a, b)| a < b && b <= s.num_frames()));
        if l.cycle_types.iter().any(|c| c == "squat") {
            squats += 1;
            changed += usize::from(s.num_frames() != ps.num_frames() || (0..s.num_frames()).any(|t| s.frame(t) != ps.frame(t)));
        } else {
            assert_eq!(s.num_frames(), ps.num_frames());
            assert!((0..s.num_frames()).all(|t| s.frame(t) == ps.frame(t)));
        }
    }
    assert!(squats > 0 && changed == squats, "{changed} of {squats} videos with squats changed");
    // A body concept the videos do not label, or one not learnt from real bodies, is refused.
    let mut lunge = squat.clone();
    lunge.name = "lunge".into();
    let e = synthetic_from_videos(&v, &ep, &SyntheticOptions { body_concepts: vec![lunge], ..o.clone() }).unwrap_err().to_string();
    assert!(e.contains("lunge") && e.contains("not labelled"), "{e}");
    let mut flat = squat;
    flat.space = ConceptSpace::Normalised;
    let e = synthetic_from_videos(&v, &ep, &SyntheticOptions { body_concepts: vec![flat], ..o }).unwrap_err().to_string();
    assert!(e.contains("real bodies"), "{e}");
}
