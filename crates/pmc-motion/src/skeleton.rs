//! Skeleton layouts: joint names, limbs, and mappings between layouts through shared joint names.

use serde::{Deserialize, Serialize};

/// A keypoint layout (the order and meaning of joints in a frame).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Layout {
    /// MediaPipe BlazePose, 33 landmarks (RepCount, sports2d).
    #[serde(rename = "blazepose33")]
    BlazePose33,
    /// COCO keypoints, 17 joints.
    #[serde(rename = "coco17")]
    Coco17,
    /// OpenPose BODY_25.
    #[serde(rename = "body25")]
    Body25,
    /// Halpe-26 (AlphaPose).
    #[serde(rename = "halpe26")]
    Halpe26,
    /// The 16-joint DeepMimic humanoid.
    #[serde(rename = "deepmimic16")]
    DeepMimic16,
    /// The 13-joint subset every other layout shares (head, shoulders, elbows, wrists, hips, knees, ankles).
    #[serde(rename = "common13")]
    Common13,
    /// Penn Action's 13 annotated joints, in its order (head first, then right before left).
    ///
    /// Its `head` is a point on the head above the nose; mapped to [`Layout::Common13`] it takes
    /// the `nose` slot as it is, unshifted (the `nose` / `head` alias, as for DeepMimic's head):
    /// a shift would have to guess a head size per frame, and the common preprocessing
    /// normalises the body anyway. The same joints as `Common13` in another order, so
    /// [`Layout::from_num_joints`] never guesses it: a bare 13-joint array is `Common13`.
    #[serde(rename = "penn13")]
    Penn13,
}

const BLAZEPOSE33: [&str; 33] = [
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
    "right_eye_outer", "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder",
    "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_pinky",
    "right_pinky", "left_index", "right_index", "left_thumb", "right_thumb", "left_hip", "right_hip",
    "left_knee", "right_knee", "left_ankle", "right_ankle", "left_heel", "right_heel",
    "left_foot_index", "right_foot_index",
];
const COCO17: [&str; 17] = [
    "nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
    "right_knee", "left_ankle", "right_ankle",
];
const BODY25: [&str; 25] = [
    "nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder", "left_elbow",
    "left_wrist", "mid_hip", "right_hip", "right_knee", "right_ankle", "left_hip", "left_knee",
    "left_ankle", "right_eye", "left_eye", "right_ear", "left_ear", "left_big_toe",
    "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel",
];
const HALPE26: [&str; 26] = [
    "nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
    "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
    "right_knee", "left_ankle", "right_ankle", "head", "neck", "mid_hip", "left_big_toe",
    "right_big_toe", "left_small_toe", "right_small_toe", "left_heel", "right_heel",
];
const DEEPMIMIC16: [&str; 16] = [
    "root", "chest", "neck", "head", "right_hip", "right_knee", "right_ankle", "right_shoulder",
    "right_elbow", "right_wrist", "left_hip", "left_knee", "left_ankle", "left_shoulder",
    "left_elbow", "left_wrist",
];
const COMMON13: [&str; 13] = [
    "nose", "left_shoulder", "right_shoulder", "left_elbow", "right_elbow", "left_wrist",
    "right_wrist", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
];
const PENN13: [&str; 13] = [
    "head", "right_shoulder", "left_shoulder", "right_elbow", "left_elbow", "right_wrist",
    "left_wrist", "right_hip", "left_hip", "right_knee", "left_knee", "right_ankle", "left_ankle",
];

const BLAZEPOSE33_LIMBS: [(usize, usize); 35] = [
    (0, 1), (1, 2), (2, 3), (3, 7), (0, 4), (4, 5), (5, 6), (6, 8), (9, 10), (11, 12), (11, 13),
    (13, 15), (15, 17), (15, 19), (15, 21), (17, 19), (12, 14), (14, 16), (16, 18), (16, 20),
    (16, 22), (18, 20), (11, 23), (12, 24), (23, 24), (23, 25), (24, 26), (25, 27), (26, 28),
    (27, 29), (28, 30), (29, 31), (30, 32), (27, 31), (28, 32),
];
const COCO17_LIMBS: [(usize, usize); 18] = [
    (0, 1), (0, 2), (1, 3), (2, 4), (5, 6), (5, 7), (7, 9), (6, 8), (8, 10), (5, 11), (6, 12),
    (11, 12), (11, 13), (13, 15), (12, 14), (14, 16), (0, 5), (0, 6),
];
const BODY25_LIMBS: [(usize, usize); 24] = [
    (0, 1), (1, 2), (2, 3), (3, 4), (1, 5), (5, 6), (6, 7), (1, 8), (8, 9), (9, 10), (10, 11),
    (8, 12), (12, 13), (13, 14), (0, 15), (15, 17), (0, 16), (16, 18), (14, 19), (19, 20),
    (14, 21), (11, 22), (22, 23), (11, 24),
];
const HALPE26_LIMBS: [(usize, usize); 25] = [
    (0, 1), (0, 2), (1, 3), (2, 4), (17, 18), (18, 5), (18, 6), (5, 7), (7, 9), (6, 8), (8, 10),
    (18, 19), (19, 11), (19, 12), (11, 13), (13, 15), (12, 14), (14, 16), (15, 20), (15, 22),
    (15, 24), (16, 21), (16, 23), (16, 25), (0, 17),
];
const DEEPMIMIC16_LIMBS: [(usize, usize); 15] = [
    (0, 1), (1, 2), (2, 3), (0, 4), (4, 5), (5, 6), (2, 7), (7, 8), (8, 9), (0, 10), (10, 11),
    (11, 12), (2, 13), (13, 14), (14, 15),
];
const COMMON13_LIMBS: [(usize, usize); 14] = [
    (0, 1), (0, 2), (1, 2), (1, 3), (3, 5), (2, 4), (4, 6), (1, 7), (2, 8), (7, 8), (7, 9),
    (9, 11), (8, 10), (10, 12),
];
// The bones of COMMON13_LIMBS, on Penn's indices (the test checks they are the same bones).
const PENN13_LIMBS: [(usize, usize); 14] = [
    (0, 2), (0, 1), (2, 1), (2, 4), (4, 6), (1, 3), (3, 5), (2, 8), (1, 7), (8, 7), (8, 10),
    (10, 12), (7, 9), (9, 11),
];

/// Names that stand for the same body point in different layouts (first is canonical).
const ALIASES: [(&str, &str); 1] = [("nose", "head")];

impl Layout {
    /// Every layout, in a fixed order.
    pub const ALL: [Layout; 7] = [
        Layout::BlazePose33,
        Layout::Coco17,
        Layout::Body25,
        Layout::Halpe26,
        Layout::DeepMimic16,
        Layout::Common13,
        Layout::Penn13,
    ];

    /// The short name used in files and on the command line (`blazepose33`, `coco17`, ...).
    pub fn name(self) -> &'static str {
        match self {
            Layout::BlazePose33 => "blazepose33",
            Layout::Coco17 => "coco17",
            Layout::Body25 => "body25",
            Layout::Halpe26 => "halpe26",
            Layout::DeepMimic16 => "deepmimic16",
            Layout::Common13 => "common13",
            Layout::Penn13 => "penn13",
        }
    }

    /// A human-readable description.
    pub fn describe(self) -> &'static str {
        match self {
            Layout::BlazePose33 => "BlazePose-33 (MediaPipe)",
            Layout::Coco17 => "COCO-17",
            Layout::Body25 => "OpenPose BODY_25",
            Layout::Halpe26 => "Halpe-26 (AlphaPose)",
            Layout::DeepMimic16 => "DeepMimic humanoid (16 joints)",
            Layout::Common13 => "common 13-joint subset",
            Layout::Penn13 => "Penn Action (13 joints)",
        }
    }

    /// Parses a layout name (case-insensitive; a few spellings accepted).
    pub fn from_name(s: &str) -> Option<Layout> {
        let s = s.to_ascii_lowercase().replace(['-', '_'], "");
        Some(match s.as_str() {
            "blazepose33" | "blazepose" | "mediapipe" | "mediapipe33" => Layout::BlazePose33,
            "coco17" | "coco" => Layout::Coco17,
            "body25" | "openpose" | "openposebody25" => Layout::Body25,
            "halpe26" | "halpe" => Layout::Halpe26,
            "deepmimic16" | "deepmimic" | "humanoid" => Layout::DeepMimic16,
            "common13" | "common" => Layout::Common13,
            "penn13" | "penn" | "pennaction" => Layout::Penn13,
            _ => return None,
        })
    }

    /// The layout an array of `n` joints per frame is taken to be, where there is one. Only
    /// Penn-13 shares a count (13, with `Common13`); it is never guessed: 13 is `Common13`.
    pub fn from_num_joints(n: usize) -> Option<Layout> {
        Layout::ALL.into_iter().filter(|l| *l != Layout::Penn13).find(|l| l.num_joints() == n)
    }

    /// Joint names in order.
    pub fn joint_names(self) -> &'static [&'static str] {
        match self {
            Layout::BlazePose33 => &BLAZEPOSE33,
            Layout::Coco17 => &COCO17,
            Layout::Body25 => &BODY25,
            Layout::Halpe26 => &HALPE26,
            Layout::DeepMimic16 => &DEEPMIMIC16,
            Layout::Common13 => &COMMON13,
            Layout::Penn13 => &PENN13,
        }
    }

    /// Pairs of joint indices drawn as bones.
    pub fn limbs(self) -> &'static [(usize, usize)] {
        match self {
            Layout::BlazePose33 => &BLAZEPOSE33_LIMBS,
            Layout::Coco17 => &COCO17_LIMBS,
            Layout::Body25 => &BODY25_LIMBS,
            Layout::Halpe26 => &HALPE26_LIMBS,
            Layout::DeepMimic16 => &DEEPMIMIC16_LIMBS,
            Layout::Common13 => &COMMON13_LIMBS,
            Layout::Penn13 => &PENN13_LIMBS,
        }
    }

    pub fn num_joints(self) -> usize {
        self.joint_names().len()
    }

    /// For every joint, the index of its left-right twin (`left_x` <-> `right_x`; a joint without a
    /// twin maps to itself): the joint permutation of a left-right mirror.
    pub fn mirror_twins(self) -> Vec<usize> {
        self.joint_names()
            .iter()
            .enumerate()
            .map(|(i, n)| {
                let other = if let Some(r) = n.strip_prefix("left_") {
                    format!("right_{r}")
                } else if let Some(r) = n.strip_prefix("right_") {
                    format!("left_{r}")
                } else {
                    n.to_string()
                };
                self.joint_index(&other).unwrap_or(i)
            })
            .collect()
    }

    /// Index of a joint by name, accepting aliases (`head` for `nose` and the reverse).
    pub fn joint_index(self, name: &str) -> Option<usize> {
        let names = self.joint_names();
        if let Some(i) = names.iter().position(|n| *n == name) {
            return Some(i);
        }
        for (a, b) in ALIASES {
            let other = if name == a {
                b
            } else if name == b {
                a
            } else {
                continue;
            };
            if let Some(i) = names.iter().position(|n| *n == other) {
                return Some(i);
            }
        }
        None
    }

    /// For each joint of `target`, the index of the same joint in `self`.
    /// Fails with the names of the target joints this layout lacks.
    pub fn mapping_to(self, target: Layout) -> Result<Vec<usize>, Vec<&'static str>> {
        let mut out = Vec::with_capacity(target.num_joints());
        let mut missing = Vec::new();
        for name in target.joint_names() {
            match self.joint_index(name) {
                Some(i) => out.push(i),
                None => missing.push(*name),
            }
        }
        if missing.is_empty() {
            Ok(out)
        } else {
            Err(missing)
        }
    }

    /// Joints that mark the top of the body (head points), for measuring body height.
    pub fn head_joints(self) -> Vec<usize> {
        self.indices_of(&["nose", "head", "left_eye", "right_eye", "left_ear", "right_ear"])
    }

    /// Joints that mark the bottom of the body (ankles), for measuring body height.
    pub fn ankle_joints(self) -> Vec<usize> {
        self.indices_of(&["left_ankle", "right_ankle"])
    }

    /// Hip joints (left, right), whose midpoint is the body centre used by features.
    pub fn hip_joints(self) -> Vec<usize> {
        self.indices_of(&["left_hip", "right_hip"])
    }

    /// Shoulder joints (left, right).
    pub fn shoulder_joints(self) -> Vec<usize> {
        self.indices_of(&["left_shoulder", "right_shoulder"])
    }

    fn indices_of(self, names: &[&str]) -> Vec<usize> {
        let own = self.joint_names();
        names.iter().filter_map(|n| own.iter().position(|o| o == n)).collect()
    }
}

impl std::fmt::Display for Layout {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirror_twins_swap_left_and_right_and_are_an_involution() {
        for l in [Layout::Common13, Layout::BlazePose33, Layout::Coco17, Layout::Penn13] {
            let t = l.mirror_twins();
            assert_eq!(t.len(), l.num_joints());
            assert!((0..t.len()).all(|i| t[t[i]] == i), "{l:?}");
            let ls = l.joint_index("left_shoulder").unwrap();
            assert_eq!(t[ls], l.joint_index("right_shoulder").unwrap());
            let nose = l.joint_index("nose").unwrap();
            assert_eq!(t[nose], nose);
        }
    }

    #[test]
    fn joint_counts_are_distinct_and_limbs_in_range() {
        // Penn-13 is the one layout that shares a count (13, with Common13); it is never guessed.
        let guessable: Vec<Layout> = Layout::ALL.into_iter().filter(|l| *l != Layout::Penn13).collect();
        let mut counts: Vec<usize> = guessable.iter().map(|l| l.num_joints()).collect();
        counts.sort();
        counts.dedup();
        assert_eq!(counts.len(), guessable.len());
        for l in Layout::ALL {
            for &(a, b) in l.limbs() {
                assert!(a < l.num_joints() && b < l.num_joints() && a != b, "{l}");
            }
            assert_eq!(Layout::from_name(l.name()), Some(l));
            let guess = if l == Layout::Penn13 { Layout::Common13 } else { l };
            assert_eq!(Layout::from_num_joints(l.num_joints()), Some(guess));
        }
    }

    #[test]
    fn penn13_is_common13_reordered_with_head_on_the_nose() {
        assert_eq!(Layout::Penn13.num_joints(), 13);
        let m = Layout::Penn13.mapping_to(Layout::Common13).unwrap();
        // common13's nose is Penn's head (0); then Penn lists right before left.
        assert_eq!(m, vec![0, 2, 1, 4, 3, 6, 5, 8, 7, 10, 9, 12, 11]);
        let back = Layout::Common13.mapping_to(Layout::Penn13).unwrap();
        assert!((0..13).all(|k| m[back[k]] == k));
        // Penn's limbs are Common13's bones, index for index through the mapping.
        let mut penn: Vec<(usize, usize)> =
            Layout::Penn13.limbs().iter().map(|&(a, b)| (back[a].min(back[b]), back[a].max(back[b]))).collect();
        let mut common: Vec<(usize, usize)> = Layout::Common13.limbs().iter().map(|&(a, b)| (a.min(b), a.max(b))).collect();
        penn.sort();
        common.sort();
        assert_eq!(penn, common);
        assert_eq!(Layout::Penn13.head_joints(), vec![0]);
        assert_eq!(Layout::Penn13.hip_joints(), vec![8, 7]);
    }

    #[test]
    fn every_layout_maps_to_common13() {
        for l in Layout::ALL {
            let m = l.mapping_to(Layout::Common13).unwrap();
            assert_eq!(m.len(), 13);
        }
        // The documented COCO-17 subset of BlazePose-33.
        let m = Layout::BlazePose33.mapping_to(Layout::Coco17).unwrap();
        assert_eq!(m, vec![0, 2, 5, 7, 8, 11, 12, 13, 14, 15, 16, 23, 24, 25, 26, 27, 28]);
        // DeepMimic has no eyes: mapping to COCO fails and names what is missing.
        let err = Layout::DeepMimic16.mapping_to(Layout::Coco17).unwrap_err();
        assert!(err.contains(&"left_eye"));
    }
}
