//! Ground truth for loop closure and place recognition. One type, [`GroundTruth`], holds for
//! each query frame `i` the sorted list of frames `j` it matches, in one of two settings
//! ([`Setting`]): `Loop`, where queries and candidates are the frames of one sequence and
//! `(i, j)` means "frame `i` revisits frame `j`"; and `Match`, where queries (e.g. a second
//! traversal) and references (the map) are separate sets, each indexed from 0.
//!
//! Sources: a matrix image (pixel at row `i`, column `j` non-zero ⇔ match), a CSV of pairs
//! `i,j` (0-based; for `Match` query then reference), a CSV of poses `x,y[,z]` with a radius
//! (pairs with `j < i − window` and `‖p_i − p_j‖ ≤ radius`), or `aligned:TOL` for two traversals
//! of one route of `k` frames each (frame `k + q` of the sequence, or query `q`, matches first-
//! traversal frames `q − TOL ..= q + TOL`).

use std::path::{Path, PathBuf};
use std::str::FromStr;

use super::matrix::read_number_table;
use super::{extension_lower, image_dimensions, matrix_image, DatasetError, Result};

/// Whether queries and candidates are one sequence or two separate sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Setting {
    /// One sequence: frame `i` revisits earlier frame `j`; both index the same frames.
    Loop,
    /// Queries against a separate reference set (the `match` command).
    Match,
}

/// For each query frame, the sorted candidate frames it truly matches.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GroundTruth {
    /// Loop (one sequence) or Match (queries vs references).
    pub setting: Setting,
    /// Number of query frames (the sequence length in the `Loop` setting).
    pub frames: usize,
    /// Number of candidate frames (equal to `frames` in the `Loop` setting).
    pub references: usize,
    matches: Vec<Vec<usize>>,
}

impl GroundTruth {
    /// Ground truth from explicit pairs `(query, candidate)`.
    ///
    /// # Panics
    /// When a query index is not below `frames` (readers check indices before calling this).
    pub fn from_pairs(
        setting: Setting,
        frames: usize,
        references: usize,
        pairs: impl IntoIterator<Item = (usize, usize)>,
    ) -> Self {
        let mut matches = vec![Vec::new(); frames];
        for (i, j) in pairs {
            matches[i].push(j);
        }
        for list in &mut matches {
            list.sort_unstable();
            list.dedup();
        }
        let references = if setting == Setting::Loop {
            frames
        } else {
            references
        };
        GroundTruth {
            setting,
            frames,
            references,
            matches,
        }
    }

    /// True when query `i` matches candidate `j`.
    pub fn is_match(&self, i: usize, j: usize) -> bool {
        self.matches
            .get(i)
            .is_some_and(|list| list.binary_search(&j).is_ok())
    }

    /// The sorted candidates matched by query `i` (empty when out of range).
    pub fn matches(&self, i: usize) -> &[usize] {
        self.matches.get(i).map_or(&[], Vec::as_slice)
    }

    /// Number of queries with at least one match (the recall denominator).
    pub fn frames_with_match(&self) -> usize {
        self.matches.iter().filter(|m| !m.is_empty()).count()
    }

    /// Total number of matching pairs.
    pub fn positives(&self) -> usize {
        self.matches.iter().map(Vec::len).sum()
    }

    /// In the `Loop` setting, only the pairs with `j + window < i` (candidates older than the
    /// temporal window); in the `Match` setting, unchanged.
    pub fn outside_window(&self, window: usize) -> GroundTruth {
        if self.setting == Setting::Match {
            return self.clone();
        }
        let matches = self
            .matches
            .iter()
            .enumerate()
            .map(|(i, list)| list.iter().copied().filter(|&j| j + window < i).collect())
            .collect();
        GroundTruth {
            matches,
            ..self.clone()
        }
    }

    /// Writes the pairs as a CSV `query,candidate` (0-based, with a header), atomically;
    /// [`GroundTruth::from_pairs_csv`] reads it back.
    pub fn write_pairs_csv(&self, path: &Path) -> Result<()> {
        crate::atomic::write_with(path, |w: &mut dyn std::io::Write| {
            w.write_all(b"query,candidate\n")?;
            for (i, list) in self.matches.iter().enumerate() {
                for j in list {
                    writeln!(w, "{i},{j}")?;
                }
            }
            Ok(())
        })
        .map_err(|e| DatasetError::io(path, e))
    }

    /// Two traversals of `k` frames each played as one sequence of `2k`: frame `k + q`
    /// revisits frames `q − tol ..= q + tol` of the first traversal.
    pub fn aligned_loop(k: usize, tol: usize) -> GroundTruth {
        let pairs = (0..k).flat_map(|q| aligned_range(q, k, tol).map(move |j| (k + q, j)));
        GroundTruth::from_pairs(Setting::Loop, 2 * k, 2 * k, pairs)
    }

    /// Query `q` of `k` matches references `q − tol ..= q + tol` of `k`.
    pub fn aligned_match(k: usize, tol: usize) -> GroundTruth {
        let pairs = (0..k).flat_map(|q| aligned_range(q, k, tol).map(move |j| (q, j)));
        GroundTruth::from_pairs(Setting::Match, k, k, pairs)
    }

    /// Pairs from a matrix image: `queries` rows, `references` columns (square in `Loop`).
    pub fn from_matrix_image(
        path: &Path,
        setting: Setting,
        queries: usize,
        references: usize,
    ) -> Result<GroundTruth> {
        let (width, height) = image_dimensions(path)?;
        if setting == Setting::Loop && width != height {
            return Err(DatasetError::NotSquare {
                path: path.to_path_buf(),
                width,
                height,
            });
        }
        if width != references || height != queries {
            return Err(size_error(
                path,
                setting,
                queries,
                references,
                format!("{height} rows × {width} columns"),
            ));
        }
        let (width, _, values) = matrix_image(path)?;
        let pairs = values
            .iter()
            .enumerate()
            .filter(|(_, &v)| v != 0)
            .map(|(k, _)| (k / width, k % width));
        Ok(GroundTruth::from_pairs(setting, queries, references, pairs))
    }

    /// Pairs from a CSV of `i,j` lines (0-based, query then candidate).
    pub fn from_pairs_csv(
        path: &Path,
        setting: Setting,
        queries: usize,
        references: usize,
    ) -> Result<GroundTruth> {
        let table = read_number_table(path)?;
        let mut pairs = Vec::with_capacity(table.rows.len());
        for (row, &line) in table.rows.iter().zip(&table.lines) {
            let bad = |reason: String| DatasetError::MalformedCsv {
                path: path.to_path_buf(),
                line,
                reason,
            };
            let [i, j] = row.as_slice() else {
                return Err(bad(format!("{} fields; a pair has 2", row.len())));
            };
            let index = |v: f64, limit: usize, what: &str| {
                if v.fract() != 0.0 || v < 0.0 || v >= limit as f64 {
                    Err(bad(format!("{what} index {v} outside 0..{limit}")))
                } else {
                    Ok(v as usize)
                }
            };
            let (first, second) = match setting {
                Setting::Loop => ("frame", "frame"),
                Setting::Match => ("query", "reference"),
            };
            pairs.push((index(*i, queries, first)?, index(*j, references, second)?));
        }
        Ok(GroundTruth::from_pairs(setting, queries, references, pairs))
    }

    /// Revisits from a CSV of poses `x,y[,z]`, one line per frame: pairs `(i, j)` with
    /// `j + window < i` and Euclidean distance at most `radius`.
    pub fn from_poses_csv(
        path: &Path,
        frames: usize,
        radius: f64,
        window: usize,
    ) -> Result<GroundTruth> {
        let table = read_number_table(path)?;
        if let (Some(row), Some(&line)) = (table.rows.first(), table.lines.first()) {
            if !(2..=3).contains(&row.len()) {
                return Err(DatasetError::MalformedCsv {
                    path: path.to_path_buf(),
                    line,
                    reason: format!("{} fields; a pose is x,y or x,y,z", row.len()),
                });
            }
        }
        if table.rows.len() != frames {
            return Err(size_error(
                path,
                Setting::Loop,
                frames,
                frames,
                format!("{} poses", table.rows.len()),
            ));
        }
        Ok(GroundTruth::from_poses(&table.rows, radius, window))
    }

    /// Revisits from poses (any dimension): pairs with `j + window < i`, distance ≤ `radius`.
    pub fn from_poses<P: AsRef<[f64]>>(poses: &[P], radius: f64, window: usize) -> GroundTruth {
        let r2 = radius * radius;
        let mut pairs = Vec::new();
        for i in 0..poses.len() {
            for j in 0..i.saturating_sub(window) {
                let d2: f64 = poses[i]
                    .as_ref()
                    .iter()
                    .zip(poses[j].as_ref())
                    .map(|(a, b)| (a - b) * (a - b))
                    .sum();
                if d2 <= r2 {
                    pairs.push((i, j));
                }
            }
        }
        GroundTruth::from_pairs(Setting::Loop, poses.len(), poses.len(), pairs)
    }
}

fn aligned_range(q: usize, k: usize, tol: usize) -> std::ops::Range<usize> {
    q.saturating_sub(tol)..(q + tol + 1).min(k)
}

fn size_error(
    path: &Path,
    setting: Setting,
    queries: usize,
    references: usize,
    found: String,
) -> DatasetError {
    let expected = match setting {
        Setting::Loop => format!("{queries} frames"),
        Setting::Match => format!("{queries} queries × {references} references"),
    };
    DatasetError::GroundTruthSize {
        path: path.to_path_buf(),
        expected,
        found,
    }
}

/// Where ground truth comes from, as given on the command line (`--gt FILE|aligned:TOL`).
#[derive(Debug, Clone, PartialEq)]
pub enum GroundTruthSpec {
    /// A matrix image (`.bmp`, `.png`, `.pgm`, …) or a CSV of pairs or poses.
    File(PathBuf),
    /// Two traversals of one route with this frame tolerance.
    Aligned(usize),
}

impl FromStr for GroundTruthSpec {
    type Err = DatasetError;

    fn from_str(s: &str) -> Result<Self> {
        if let Some(tol) = s.strip_prefix("aligned:") {
            return tol
                .trim()
                .parse::<usize>()
                .map(GroundTruthSpec::Aligned)
                .map_err(|_| DatasetError::InvalidSpec {
                    spec: s.to_string(),
                    reason: "aligned:TOL needs a non-negative integer tolerance".to_string(),
                });
        }
        if s.is_empty() {
            return Err(DatasetError::InvalidSpec {
                spec: s.to_string(),
                reason: "empty ground-truth path".to_string(),
            });
        }
        Ok(GroundTruthSpec::File(PathBuf::from(s)))
    }
}

impl GroundTruthSpec {
    /// Loads loop-closure ground truth for a sequence of `frames`; a CSV is read as poses
    /// when `radius` is given (with `window`), as pairs otherwise.
    pub fn load_loop(
        &self,
        frames: usize,
        radius: Option<f64>,
        window: usize,
    ) -> Result<GroundTruth> {
        match self {
            GroundTruthSpec::Aligned(tol) => {
                if frames % 2 != 0 {
                    return Err(DatasetError::InvalidSpec {
                        spec: format!("aligned:{tol}"),
                        reason: format!(
                            "two traversals of equal length need an even frame count, not {frames}"
                        ),
                    });
                }
                Ok(GroundTruth::aligned_loop(frames / 2, *tol))
            }
            GroundTruthSpec::File(path) => match (extension_lower(path).as_deref(), radius) {
                (Some("csv"), Some(radius)) => {
                    GroundTruth::from_poses_csv(path, frames, radius, window)
                }
                (Some("csv"), None) => {
                    GroundTruth::from_pairs_csv(path, Setting::Loop, frames, frames)
                }
                _ => GroundTruth::from_matrix_image(path, Setting::Loop, frames, frames),
            },
        }
    }

    /// Loads place-recognition ground truth for `queries` against `references`.
    pub fn load_match(&self, queries: usize, references: usize) -> Result<GroundTruth> {
        match self {
            GroundTruthSpec::Aligned(tol) => {
                if queries != references {
                    return Err(DatasetError::InvalidSpec {
                        spec: format!("aligned:{tol}"),
                        reason: format!(
                            "aligned traversals need as many queries as references, not {queries} and {references}"
                        ),
                    });
                }
                Ok(GroundTruth::aligned_match(queries, *tol))
            }
            GroundTruthSpec::File(path) => match extension_lower(path).as_deref() {
                Some("csv") => {
                    GroundTruth::from_pairs_csv(path, Setting::Match, queries, references)
                }
                _ => GroundTruth::from_matrix_image(path, Setting::Match, queries, references),
            },
        }
    }
}
