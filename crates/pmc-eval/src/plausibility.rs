//! Physical plausibility of motion against real clips of the same concept (issue 19's measures),
//! on common-13 sequences in a body space (the canonical frame per clip, proportions kept):
//!
//! * limb length constancy: per limb (upper arms, forearms, thighs, shanks), the coefficient of
//!   variation of its length over the clip;
//! * joint angles (elbows, knees, hips, shoulders), per frame, in degrees;
//! * shoulder width over torso length (mid-shoulder to mid-hip), medians over all the clip's
//!   frames (the other measures use only the frames where their joints were seen);
//! * the mid-hip's vertical travel (max - min) over the clip's median head-to-ankle distance
//!   (nose to mid-ankle);
//! * the share of frames with both wrists above the head (the nose).
//!
//! [`Reference`] summarises real clips (percentiles), [`judge`] checks a synthesised clip against it.

use crate::{Error, Result};
use pmc_motion::{Layout, Sequence};
use serde::Serialize;

/// Limbs as common-13 joint pairs, and their names.
pub const LIMBS: [(usize, usize, &str); 8] = [
    (1, 3, "left upper arm"),
    (2, 4, "right upper arm"),
    (3, 5, "left forearm"),
    (4, 6, "right forearm"),
    (7, 9, "left thigh"),
    (8, 10, "right thigh"),
    (9, 11, "left shank"),
    (10, 12, "right shank"),
];

/// Joint angles as common-13 triples (the angle at the middle joint), and their names.
pub const ANGLES: [(usize, usize, usize, &str); 8] = [
    (1, 3, 5, "left elbow"),
    (2, 4, 6, "right elbow"),
    (7, 9, 11, "left knee"),
    (8, 10, 12, "right knee"),
    (1, 7, 9, "left hip"),
    (2, 8, 10, "right hip"),
    (7, 1, 3, "left shoulder"),
    (8, 2, 4, "right shoulder"),
];

/// The measures of one clip.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClipMeasures {
    /// Per limb ([`LIMBS`]): coefficient of variation of its length.
    pub limb_cv: Vec<f64>,
    /// Per angle ([`ANGLES`]): its value in every frame, degrees.
    pub angles: Vec<Vec<f64>>,
    /// Median shoulder width over median torso length (medians over frames: a frame whose torso
    /// is foreshortened to nothing cannot blow it up).
    pub shoulder_torso: f64,
    /// Vertical travel of the mid-hip over the median head-to-ankle distance.
    pub hip_travel: f64,
    /// Share of frames with both wrists above the nose.
    pub wrists_up: f64,
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

fn mid(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]
}

/// Whether both wrists of a common-13 frame are above the head (the nose; y grows downwards).
fn wrists_up(f: &[[f64; 2]]) -> bool {
    f[5][1] < f[0][1] && f[6][1] < f[0][1]
}

/// A value's percentile (nearest rank) of the finite values of a slice; NaN where there are none.
pub fn percentile(v: &[f64], q: f64) -> f64 {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return f64::NAN;
    }
    s.sort_by(|a, b| a.total_cmp(b));
    s[((q * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)]
}

/// Measures a common-13 sequence (2 frames at least, every position finite). Joints with
/// confidence 0 are left out of the values they take part in (not of the shoulder width, see
/// the module's list); a value no frame can give is NaN
/// (and [`Reference`] skips it).
pub fn measure(seq: &Sequence) -> Result<ClipMeasures> {
    if seq.layout() != Layout::Common13 {
        return Err(Error::Input(format!("{}: plausibility needs the common-13 layout", seq.source.name)));
    }
    let t_n = seq.num_frames();
    if t_n < 2 {
        return Err(Error::Input(format!("{}: {t_n} frames; plausibility needs at least 2", seq.source.name)));
    }
    if seq.positions().iter().any(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(Error::Input(format!("{}: missing or non-finite positions", seq.source.name)));
    }
    // A value counts only where its joints were seen (confidence > 0): Penn Action marks the
    // points its annotators guessed with visibility 0.
    let seen = |t: usize, js: &[usize]| js.iter().all(|&j| seq.frame_conf(t)[j] > 0.0);
    let limb_cv = LIMBS
        .iter()
        .map(|&(a, b, _)| {
            let l: Vec<f64> = (0..t_n).filter(|&t| seen(t, &[a, b])).map(|t| dist(seq.get(t, a), seq.get(t, b))).collect();
            let n = l.len().max(1) as f64;
            let m = l.iter().sum::<f64>() / n;
            let sd = (l.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt();
            if l.is_empty() {
                f64::NAN
            } else if m > 1e-9 {
                sd / m
            } else {
                0.0
            }
        })
        .collect();
    let angles = ANGLES
        .iter()
        .map(|&(a, b, c, _)| {
            (0..t_n)
                .filter(|&t| seen(t, &[a, b, c]))
                .map(|t| {
                    let (p, q, r) = (seq.get(t, a), seq.get(t, b), seq.get(t, c));
                    let (u, v) = ([p[0] - q[0], p[1] - q[1]], [r[0] - q[0], r[1] - q[1]]);
                    let n = (u[0].hypot(u[1]) * v[0].hypot(v[1])).max(1e-12);
                    ((u[0] * v[0] + u[1] * v[1]) / n).clamp(-1.0, 1.0).acos().to_degrees()
                })
                .collect()
        })
        .collect();
    let (mut widths, mut torsos) = (Vec::with_capacity(t_n), Vec::with_capacity(t_n));
    let mut hips = Vec::with_capacity(t_n);
    // Head to ankles (nose to mid-ankle), whatever the body's orientation.
    let mut heights = Vec::with_capacity(t_n);
    let mut up = 0usize;
    for t in 0..t_n {
        let f = seq.frame(t);
        let sh = mid(f[1], f[2]);
        let hp = mid(f[7], f[8]);
        // Every frame, seen or not: in a side view the far shoulder is hidden in most frames,
        // and its position there (the reader's fill: interpolated, or the near shoulder's) is
        // what concepts are learnt from; frames with both shoulders seen are the oblique ones.
        widths.push(dist(f[1], f[2]));
        torsos.push(dist(sh, hp));
        if seen(t, &[7, 8]) {
            hips.push(hp[1]);
        }
        // Nose to the ankles seen (one is often hidden in a side view).
        let ankles: Vec<[f64; 2]> = [11, 12].iter().filter(|&&j| seen(t, &[j])).map(|&j| f[j]).collect();
        if seen(t, &[0]) && !ankles.is_empty() {
            let a = if ankles.len() == 2 { mid(ankles[0], ankles[1]) } else { ankles[0] };
            heights.push(dist(f[0], a));
        }
        up += usize::from(wrists_up(f));
    }
    // NaN where no frame shows the joints a value needs.
    // A body under 1 canonical unit tall (joints stacked by an annotation) gives no travel either.
    let height = Some(percentile(&heights, 0.5)).filter(|h| *h >= 1.0).unwrap_or(f64::NAN);
    let travel = if hips.is_empty() { f64::NAN } else { hips.iter().cloned().fold(f64::MIN, f64::max) - hips.iter().cloned().fold(f64::MAX, f64::min) };
    // Likewise a torso under 1 unit long (hips and shoulders stacked by an annotation).
    let torso = percentile(&torsos, 0.5);
    let shoulder_torso = if torso >= 1.0 { percentile(&widths, 0.5) / torso } else { f64::NAN };
    Ok(ClipMeasures { limb_cv, angles, shoulder_torso, hip_travel: travel / height, wrists_up: up as f64 / t_n as f64 })
}

/// What real clips of one concept look like.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Reference {
    pub clips: usize,
    /// Per limb: the 90th percentile of the clips' coefficients of variation.
    pub limb_cv_p90: Vec<f64>,
    /// Per angle: the 1st and 99th percentiles over every frame of every clip.
    pub angle_range: Vec<[f64; 2]>,
    /// The 5th and 95th percentiles of the clips' shoulder width / torso length.
    pub shoulder_torso: [f64; 2],
    /// The 10th and 90th percentiles of the clips' hip travel.
    pub hip_travel: [f64; 2],
    /// Share of clips with both wrists above the head in at least a fifth of the frames.
    pub wrists_up_clips: f64,
}

impl Reference {
    /// From the measures of real clips (at least one).
    pub fn from_clips(m: &[ClipMeasures]) -> Result<Reference> {
        if m.is_empty() {
            return Err(Error::Input("no real clips to compare with".into()));
        }
        let col = |f: &dyn Fn(&ClipMeasures) -> f64| -> Vec<f64> { m.iter().map(f).collect() };
        let limb_cv_p90 = (0..LIMBS.len()).map(|k| percentile(&col(&|c| c.limb_cv[k]), 0.9)).collect();
        let angle_range = (0..ANGLES.len())
            .map(|k| {
                let all: Vec<f64> = m.iter().flat_map(|c| c.angles[k].iter().copied()).collect();
                [percentile(&all, 0.01), percentile(&all, 0.99)]
            })
            .collect();
        let st = col(&|c| c.shoulder_torso);
        let ht = col(&|c| c.hip_travel);
        Ok(Reference {
            clips: m.len(),
            limb_cv_p90,
            angle_range,
            shoulder_torso: [percentile(&st, 0.05), percentile(&st, 0.95)],
            hip_travel: [percentile(&ht, 0.1), percentile(&ht, 0.9)],
            wrists_up_clips: m.iter().filter(|c| c.wrists_up >= 0.2).count() as f64 / m.len() as f64,
        })
    }
}

/// A synthesised clip against a [`Reference`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Verdict {
    /// Limbs whose coefficient of variation is at most the real 90th percentile (of 8).
    pub limbs_ok: usize,
    /// Share of frames x angles inside the real range.
    pub angles_inside: f64,
    /// Shoulder width / torso length inside the real 5th-95th percentiles.
    pub shoulder_torso_ok: bool,
    pub shoulder_torso: f64,
    pub hip_travel: f64,
    pub wrists_up: f64,
}

/// Judges measures against a reference.
pub fn judge(m: &ClipMeasures, r: &Reference) -> Verdict {
    let limbs_ok = m.limb_cv.iter().zip(&r.limb_cv_p90).filter(|(c, p)| c <= p).count();
    let (mut inside, mut all) = (0usize, 0usize);
    for (vals, range) in m.angles.iter().zip(&r.angle_range) {
        all += vals.len();
        inside += vals.iter().filter(|&&v| v >= range[0] && v <= range[1]).count();
    }
    Verdict {
        limbs_ok,
        angles_inside: if all > 0 { inside as f64 / all as f64 } else { 0.0 },
        shoulder_torso_ok: m.shoulder_torso >= r.shoulder_torso[0] && m.shoulder_torso <= r.shoulder_torso[1],
        shoulder_torso: m.shoulder_torso,
        hip_travel: m.hip_travel,
        wrists_up: m.wrists_up,
    }
}

/// Options of [`evaluate`].
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// Synthesised clips per concept, seeds `seed`, `seed` + 1, ...
    pub runs: usize,
    /// Repetitions per synthesised clip.
    pub count: usize,
    pub seed: u64,
    /// Synthesis options (the seed is replaced per run).
    pub synth: pmc_concepts::SynthOptions,
}

/// One concept's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ConceptResult {
    pub concept: String,
    /// The library's space for it (`normalised` or `body`).
    pub space: String,
    /// The view class of the real clips it was judged against (`None`: every view).
    pub view: Option<String>,
    pub reference: Reference,
    pub runs: usize,
    /// Mean over runs of the limbs within the real 90th percentile of length variation (of 8).
    pub limbs_ok: f64,
    /// Mean over runs of the share of angle values inside the real range.
    pub angles_inside: f64,
    /// Share of runs whose shoulder width / torso length is inside the real range.
    pub shoulder_torso_ok: f64,
    /// Mean over runs of shoulder width / torso length.
    pub shoulder_torso: f64,
    /// Mean and 10th / 90th percentiles over runs of the hip travel.
    pub hip_travel: [f64; 3],
    /// Share of synthesised repetitions with both wrists above the head in some frame.
    pub reps_wrists_up: f64,
    /// The real clips' share with both wrists above the head in at least a fifth of the frames.
    pub real_wrists_up_clips: f64,
}

/// A real clip: its concept, its camera view class where known (`side`, `front`, `back`), and
/// the sequence (common-13, body space).
pub type RealClip = (String, Option<String>, Sequence);

/// Real clips a concept's motion is judged against: those of its view where the library learnt
/// it from one view and at least 5 real clips have it, else all of the concept's.
fn reference_clips<'a>(c: &pmc_concepts::ConceptModel, real: &'a [RealClip]) -> (Vec<&'a Sequence>, Option<String>) {
    let all: Vec<&RealClip> = real.iter().filter(|(n, _, _)| n == &c.name).collect();
    if let Some(v) = &c.view {
        let same: Vec<&Sequence> = all.iter().filter(|(_, w, _)| w.as_ref() == Some(v)).map(|x| &x.2).collect();
        if same.len() >= 5 {
            return (same, Some(v.clone()));
        }
    }
    (all.into_iter().map(|x| &x.2).collect(), None)
}

/// Synthesises `concept x count` `runs` times for every concept of `lib` that `real` has clips of,
/// for each camera view it was learnt from ([`pmc_concepts::ConceptModel::split_views`]), and
/// judges each against the real clips of that view ([`reference_clips`]). Concepts without real
/// clips are left out.
pub fn evaluate(lib: &pmc_concepts::ConceptLibrary, real: &[RealClip], o: &Options) -> Result<Vec<ConceptResult>> {
    if o.runs == 0 || o.count == 0 {
        return Err(Error::Input("runs and count must be at least 1".into()));
    }
    let mut out = Vec::new();
    // A concept learnt from several camera views is judged one view at a time.
    for c in lib.concepts.iter().flat_map(|c| c.split_views()) {
        let c = &c;
        let one = pmc_concepts::ConceptLibrary {
            format: lib.format.clone(),
            layout: lib.layout,
            fps: lib.fps,
            provenance: lib.provenance.clone(),
            params: lib.params.clone(),
            concepts: vec![c.clone()],
            excluded: Vec::new(),
        };
        let (seqs, view) = reference_clips(c, real);
        let clips: Vec<ClipMeasures> = seqs.into_iter().filter_map(|s| measure(s).ok()).collect();
        if clips.is_empty() {
            continue;
        }
        let reference = Reference::from_clips(&clips)?;
        let program = pmc_concepts::Program { blocks: vec![pmc_concepts::BlockSpec { concept: c.name.clone(), count: o.count }] };
        let (mut limbs, mut angles, mut st, mut st_sum, mut travel) = (0.0, 0.0, 0usize, 0.0, Vec::new());
        let (mut reps_up, mut reps) = (0usize, 0usize);
        for r in 0..o.runs {
            let opts = pmc_concepts::SynthOptions { seed: o.seed.wrapping_add(r as u64), ..o.synth.clone() };
            let s = pmc_concepts::synthesize(&one, &program, &opts).map_err(|e| Error::Synthesis(e.to_string()))?;
            let seq = s.sequence().map_err(|e| Error::Synthesis(e.to_string()))?;
            let v = judge(&measure(&seq)?, &reference);
            limbs += v.limbs_ok as f64;
            angles += v.angles_inside;
            st += usize::from(v.shoulder_torso_ok);
            st_sum += v.shoulder_torso;
            travel.push(v.hip_travel);
            for rep in &s.repetitions {
                reps += 1;
                let up = (rep.start_frame..rep.end_frame.min(seq.num_frames())).any(|t| wrists_up(seq.frame(t)));
                reps_up += usize::from(up);
            }
        }
        let n = o.runs as f64;
        out.push(ConceptResult {
            concept: c.name.clone(),
            space: c.space.to_string(),
            view,
            runs: o.runs,
            limbs_ok: limbs / n,
            angles_inside: angles / n,
            shoulder_torso_ok: st as f64 / n,
            shoulder_torso: st_sum / n,
            hip_travel: [travel.iter().sum::<f64>() / n, percentile(&travel, 0.1), percentile(&travel, 0.9)],
            reps_wrists_up: if reps > 0 { reps_up as f64 / reps as f64 } else { 0.0 },
            real_wrists_up_clips: reference.wrists_up_clips,
            reference,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pmc_motion::CoordSpace;

    /// A standing figure (y down) whose hips drop by `dip` over the clip and whose arms go up
    /// when `arms_up`.
    fn figure(frames: usize, dip: f64, arms_up: bool) -> Sequence {
        let mut xy = Vec::new();
        for t in 0..frames {
            let d = dip * (std::f64::consts::PI * t as f64 / (frames - 1) as f64).sin();
            let wy = if arms_up { 40.0 } else { 220.0 };
            xy.extend_from_slice(&[
                [256.0, 60.0],
                [226.0, 100.0],
                [286.0, 100.0],
                [216.0, 160.0],
                [296.0, 160.0],
                [210.0, wy],
                [302.0, wy],
                [236.0, 230.0 + d],
                [276.0, 230.0 + d],
                [236.0, 340.0],
                [276.0, 340.0],
                [236.0, 460.0],
                [276.0, 460.0],
            ]);
        }
        Sequence::from_positions(Layout::Common13, xy, CoordSpace::Canonical).unwrap()
    }

    #[test]
    fn measures_travel_wrists_and_ratios() {
        let m = measure(&figure(21, 40.0, false)).unwrap();
        // Hip travel 40 over a head-to-ankle distance of 400.
        assert!((m.hip_travel - 0.1).abs() < 1e-9, "{}", m.hip_travel);
        assert_eq!(m.wrists_up, 0.0);
        // Shoulder width 60 over a torso of 130 at rest (longer as the hips drop).
        assert!(m.shoulder_torso < 60.0 / 130.0 && m.shoulder_torso > 60.0 / 170.0, "{}", m.shoulder_torso);
        // Arms keep their lengths; the thighs do not (the hips move, the knees stay).
        assert!(m.limb_cv[0] < 1e-12 && m.limb_cv[4] > 0.01);
        let up = measure(&figure(5, 0.0, true)).unwrap();
        assert_eq!(up.wrists_up, 1.0);
        // Angles: a straight leg is 180 degrees at the knee.
        assert!((up.angles[2][0] - 180.0).abs() < 1e-6);
    }

    #[test]
    fn a_clip_is_judged_against_real_ones() {
        let real: Vec<ClipMeasures> = [30.0, 40.0, 50.0].iter().map(|&d| measure(&figure(21, d, false)).unwrap()).collect();
        let r = Reference::from_clips(&real).unwrap();
        assert_eq!(r.clips, 3);
        let same = judge(&measure(&figure(21, 40.0, false)).unwrap(), &r);
        assert_eq!(same.limbs_ok, 8);
        assert!(same.angles_inside > 0.9 && same.shoulder_torso_ok);
        // Legs twice as deep: thigh lengths vary more than any real clip's.
        let deep = judge(&measure(&figure(21, 120.0, false)).unwrap(), &r);
        assert!(deep.limbs_ok < 8 && deep.angles_inside < same.angles_inside);
        assert!(Reference::from_clips(&[]).is_err());
        let bad = Sequence::from_positions(Layout::Coco17, vec![[0.0, 0.0]; 34], CoordSpace::Canonical).unwrap();
        assert!(measure(&bad).is_err());
    }
}
