//! The evaluation sets of the keyframe studies: the synthetic world (place labels),
//! rtabmap-corridor (its ground-truth matrix) and Nordland summer + winter (`aligned:2`), each
//! as GIST descriptors cached under `$STUDY_CACHE` (default /tmp/keyframe-cache), the
//! traversal each frame belongs to, and its ground truth with the coverage it defines.

use anyhow::{bail, Context, Result};
use l1place::datasets::{
    load_frames, parse_sources, read_matrix, write_npy, FeatureMatrix, GroundTruth,
    GroundTruthSpec, Orientation, Source, SyntheticConfig,
};
use l1place::features::{BaseSpec, DescriptorSpec};
use l1place::tasks::keyframes::{ground_truth_coverage, place_coverage};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What a set's coverage is measured against.
pub enum Truth {
    /// One place label per frame (the synthetic world).
    Places(Vec<usize>),
    /// A loop ground truth (rtabmap-corridor, Nordland).
    Loops(GroundTruth),
}

impl Truth {
    /// The coverage of the kept frames: [`place_coverage`] or [`ground_truth_coverage`].
    pub fn coverage(&self, kept: &[bool]) -> f64 {
        match self {
            Truth::Places(p) => place_coverage(kept, p),
            Truth::Loops(t) => ground_truth_coverage(kept, t),
        }
    }
}

/// One set: its descriptors, the traversal index of each frame (0 for a single traversal)
/// and its truth.
pub struct Set {
    /// GIST descriptors, one per frame in played order.
    pub descriptors: Vec<Vec<f64>>,
    /// The traversal each frame belongs to (not every study reads it).
    #[allow(dead_code)]
    pub part: Vec<usize>,
    /// The ground truth.
    pub truth: Truth,
}

/// The descriptor cache folder (`$STUDY_CACHE`, default /tmp/keyframe-cache), created.
pub fn cache_dir() -> Result<PathBuf> {
    let cache = PathBuf::from(
        std::env::var("STUDY_CACHE").unwrap_or_else(|_| "/tmp/keyframe-cache".into()),
    );
    std::fs::create_dir_all(&cache).with_context(|| format!("cache folder {}", cache.display()))?;
    Ok(cache)
}

/// The descriptors in `file` if it holds them, else `load()`'s, written there.
fn cached(file: &Path, load: impl FnOnce() -> Result<Vec<Vec<f64>>>) -> Result<Vec<Vec<f64>>> {
    if let Ok(m) = read_matrix(file, Orientation::RowPerFrame) {
        return Ok((0..m.cols).map(|k| m.column(k).to_vec()).collect());
    }
    let d = load()?;
    let matrix = FeatureMatrix {
        rows: d.first().map_or(0, Vec::len),
        cols: d.len(),
        data: d.concat(),
    };
    write_npy(file, &matrix, Orientation::RowPerFrame)
        .with_context(|| format!("descriptor cache {}", file.display()))?;
    Ok(d)
}

/// The set `name` (synthetic, corridor or nordland) from the datasets folder `root`.
pub fn load(name: &str, root: &Path, cache: &Path) -> Result<Set> {
    let file = cache.join(format!("{name}-gist.npy"));
    let describe = |source: &Source| {
        let started = Instant::now();
        let frames = load_frames(
            source,
            DescriptorSpec::Base(BaseSpec::Gist),
            &SyntheticConfig::default(),
            false,
            &|_, _| {},
        )
        .with_context(|| format!("the frames of {name}"))?;
        eprintln!(
            "{name}: described in {:.0} s",
            started.elapsed().as_secs_f64()
        );
        Ok::<_, anyhow::Error>(frames)
    };
    let single = |descriptors: Vec<Vec<f64>>, truth| Set {
        part: vec![0; descriptors.len()],
        descriptors,
        truth,
    };
    Ok(match name {
        "synthetic" => {
            let frames = describe(&Source::Synthetic)?;
            let Some(world) = frames.world.as_ref() else {
                bail!("the synthetic source gave no world");
            };
            let place = world.place.clone();
            single(frames.descriptors, Truth::Places(place))
        }
        "corridor" => {
            let dir = root.join("rtabmap-corridor");
            let gt = dir.join("ground_truth.bmp");
            let source =
                parse_sources(&[dir.display().to_string()])?.excluding(std::slice::from_ref(&gt));
            let d = cached(&file, || Ok(describe(&source)?.descriptors))?;
            let truth = GroundTruthSpec::File(gt.clone())
                .load_loop(d.len(), None, 0)
                .with_context(|| format!("ground truth {}", gt.display()))?;
            single(d, Truth::Loops(truth))
        }
        "nordland" => {
            let dir = root.join("nordland");
            let source = parse_sources(&[
                dir.join("summer").display().to_string(),
                dir.join("winter").display().to_string(),
            ])?;
            let d = cached(&file, || Ok(describe(&source)?.descriptors))?;
            let half = d.len() / 2;
            Set {
                part: (0..d.len()).map(|i| usize::from(i >= half)).collect(),
                truth: Truth::Loops(GroundTruth::aligned_loop(half, 2)),
                descriptors: d,
            }
        }
        other => bail!("unknown set {other}: synthetic, corridor or nordland"),
    })
}

/// The comma-separated values of one command-line argument, parsed (the studies' grids).
#[allow(dead_code)]
pub fn values<T: std::str::FromStr>(arg: &str) -> Result<Vec<T>>
where
    T::Err: std::fmt::Display,
{
    arg.split(',')
        .map(|s| {
            s.parse()
                .map_err(|e| anyhow::anyhow!("{s:?} in {arg:?}: {e}"))
        })
        .collect()
}

/// Argument `i` of the command line, or an error naming what it should hold.
#[allow(dead_code)]
pub fn arg<'a>(args: &'a [String], i: usize, what: &str) -> Result<&'a str> {
    match args.get(i) {
        Some(a) => Ok(a),
        None => bail!("argument {i} is missing: {what}"),
    }
}
