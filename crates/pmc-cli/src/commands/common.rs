//! Options and helpers shared by several subcommands.

use anyhow::{anyhow, Result};
use pmc_io::Format;
use pmc_motion::Dataset;
use std::path::Path;

/// Parses a `--format` value.
pub fn parse_format(s: &str) -> Result<Format, String> {
    Format::from_name(s).ok_or_else(|| format!("unknown format '{s}' (known: {})", Format::NAMES.join(", ")))
}

/// Reads a video file as BlazePose-33 keypoints (pmc-pose; needs ffmpeg) with `opts`.
pub fn read_video(path: &Path, opts: &pmc_pose::PoseOptions) -> Result<Dataset> {
    let sequence = pmc_pose::read_video_keypoints(path, opts)?;
    Ok(Dataset { items: vec![pmc_motion::Item { sequence, labels: None }] })
}

/// Reads an input path with the given format (videos, by extension, through `pmc pose`'s defaults).
pub fn read(path: &Path, format: Format) -> Result<Dataset> {
    if format == Format::Auto && pmc_pose::is_video_path(path) {
        return read_video(path, &pmc_pose::PoseOptions::default());
    }
    let ds = pmc_io::read_input(path, format)?;
    if ds.is_empty() {
        return Err(anyhow!("{}: no sequences found", path.display()));
    }
    Ok(ds)
}

/// Parses a layout name (`blazepose33`, `coco17`, `body25`, `halpe26`, `deepmimic16`, `common13`).
pub fn parse_layout(s: &str) -> Result<pmc_motion::Layout, String> {
    pmc_motion::Layout::from_name(s).ok_or_else(|| {
        let known: Vec<&str> = pmc_motion::Layout::ALL.iter().map(|l| l.name()).collect();
        format!("unknown layout '{s}' (known: {})", known.join(", "))
    })
}

/// Parses a camera projection (`ortho` or `persp`).
pub fn parse_projection(s: &str) -> Result<pmc_io::Projection, String> {
    pmc_io::Projection::from_name(s).ok_or_else(|| format!("unknown camera '{s}' (use ortho or persp)"))
}

/// The camera that projects DeepMimic 3D clips to 2D; flatten into any command that reads input.
#[derive(clap::Args, Clone, Debug)]
#[command(next_help_heading = "DeepMimic camera")]
pub struct CameraArgs {
    /// Projection of DeepMimic clips: ortho or persp.
    #[arg(long = "camera", default_value = "persp", value_parser = parse_projection)]
    pub projection: pmc_io::Projection,
    /// Camera azimuth in degrees (0 = front view, 90 = the humanoid's right side).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub azimuth: f64,
    /// Camera elevation in degrees (positive looks down from above; -90..90).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub elevation: f64,
    /// Camera distance from the clip's mean root position, in metres.
    #[arg(long = "camera-distance", default_value_t = 4.0)]
    pub distance: f64,
}

impl CameraArgs {
    /// The validated camera.
    pub fn camera(&self) -> Result<pmc_io::Camera> {
        let c = pmc_io::Camera {
            projection: self.projection,
            azimuth_deg: self.azimuth,
            elevation_deg: self.elevation,
            distance_m: self.distance,
        };
        c.validate().map_err(|e| anyhow!("--camera: {e}"))?;
        Ok(c)
    }
}

/// Reads an input path with the given format and reader options.
pub fn read_with(path: &Path, format: Format, opts: &pmc_io::ReadOptions) -> Result<Dataset> {
    if format == Format::Auto && pmc_pose::is_video_path(path) {
        return read_video(path, &pmc_pose::PoseOptions::default());
    }
    let ds = pmc_io::read_input_with(path, format, opts)?;
    if ds.is_empty() {
        return Err(anyhow!("{}: no sequences found", path.display()));
    }
    Ok(ds)
}

/// Default of `--max-frames`: 1,000,000 frames, 9 h 15 min of motion at 30 fps. A frame of 33
/// joints takes 660 bytes in memory (16 per position, 4 per confidence; 260 for the 13 joints
/// a concept library synthesises), so a sequence at the limit takes at most about 0.66 GB.
pub const DEFAULT_MAX_FRAMES: u64 = 1_000_000;

/// The limit on the frames a command makes, checked before the work starts; flatten into every
/// command that makes motion of a size the user asks for.
#[derive(clap::Args, Clone, Copy, Debug)]
pub struct FrameLimit {
    /// Most frames the command may make, in all (refused before any work; a frame of 33 joints
    /// takes 660 bytes of memory).
    #[arg(long = "max-frames", value_name = "N", default_value_t = DEFAULT_MAX_FRAMES)]
    pub max_frames: u64,
}

impl FrameLimit {
    /// Refuses when `makes` (`"the program makes"`) more than the limit: `frames` exactly, or
    /// `about` that many (an estimate from the mean durations, made before the random draws).
    pub fn check(&self, makes: &str, frames: f64, about: bool) -> Result<()> {
        if frames > self.max_frames as f64 {
            return Err(anyhow!(
                "{makes} {}{} frames, more than the limit of {} (raise it with --max-frames)",
                if about { "about " } else { "" },
                thousands(frames),
                thousands(self.max_frames as f64)
            ));
        }
        Ok(())
    }
}

/// A count option of at most `MAX` (a guard against runaway work and memory: a typo of a few
/// zeros is refused at once, before any work, instead of running for hours).
pub fn at_most<const MAX: usize>(s: &str) -> Result<usize, String> {
    let n: usize = s.trim().parse().map_err(|_| format!("'{s}': expected a whole number"))?;
    if n > MAX {
        return Err(format!("{n} is more than the limit of {}", thousands(MAX as f64)));
    }
    Ok(n)
}

/// A number in [0, 1] (a weight or a fraction).
pub fn unit_interval(s: &str) -> Result<f64, String> {
    let x: f64 = s.trim().parse().map_err(|_| format!("'{s}': expected a number"))?;
    if !(0.0..=1.0).contains(&x) {
        return Err(format!("{x} is not between 0 and 1"));
    }
    Ok(x)
}

/// `n` rounded, with thousands separators (`3,000,100,000`).
pub fn thousands(n: f64) -> String {
    if !n.is_finite() || n >= 1e20 {
        return format!("{n:.3e}");
    }
    let digits = format!("{:.0}", n.max(0.0));
    let mut out = String::new();
    for (i, c) in digits.chars().enumerate() {
        if i > 0 && (digits.len() - i) % 3 == 0 {
            out.push(',');
        }
        out.push(c);
    }
    out
}

/// `--shard K/N`: this run's share of a dataset's sequences (K of N, 1-based).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub k: u64,
    pub n: u64,
}

impl Shard {
    /// Parses `K/N` with 1 <= K <= N.
    pub fn parse(s: &str) -> Result<Shard, String> {
        let (k, n) = s.split_once('/').ok_or_else(|| format!("'{s}': expected K/N, e.g. 3/8 (shard 3 of 8)"))?;
        let k: u64 = k.trim().parse().map_err(|_| format!("'{s}': K must be a whole number"))?;
        let n: u64 = n.trim().parse().map_err(|_| format!("'{s}': N must be a whole number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("'{s}': need 1 <= K <= N (shards are numbered from 1)"));
        }
        Ok(Shard { k, n })
    }

    /// Whether the sequence named `name` is in this shard: FNV-1a (64 bit) of the name's UTF-8
    /// bytes, mod N, equals K - 1. Stable across runs, machines and versions, and reproducible
    /// by other tools.
    pub fn contains(&self, name: &str) -> bool {
        fnv1a64(name.as_bytes()) % self.n == self.k - 1
    }
}

/// FNV-1a, 64 bit (offset basis 0xcbf29ce484222325, prime 0x100000001b3).
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// Keeps the items of `ds` in `shard` (all without one); says how many were kept on stderr.
pub fn shard_dataset(mut ds: Dataset, shard: Option<Shard>, path: &Path) -> Dataset {
    if let Some(s) = shard {
        let all = ds.len();
        ds.items.retain(|i| s.contains(&i.sequence.source.name));
        eprintln!("pmc: shard {}/{} of {}: {} of {all} sequences", s.k, s.n, path.display(), ds.len());
    }
    ds
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a64_reference_values() {
        // The published FNV-1a 64 test vectors.
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
        assert_eq!(fnv1a64(b"foobar"), 0x85944171f73967e8);
    }

    #[test]
    fn shard_values() {
        assert_eq!(Shard::parse("1/1"), Ok(Shard { k: 1, n: 1 }));
        assert_eq!(Shard::parse("3/8"), Ok(Shard { k: 3, n: 8 }));
        for bad in ["0/3", "4/3", "1/0", "3", "a/b", "-1/3", "1/3/4"] {
            assert!(Shard::parse(bad).is_err(), "{bad}");
        }
        assert_eq!(thousands(3_000_100_000.0), "3,000,100,000");
        assert_eq!(thousands(999.0), "999");
        assert_eq!(thousands(1000.0), "1,000");
    }
}
