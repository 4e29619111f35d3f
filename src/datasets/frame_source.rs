//! What a map frame came from, so that a map knows what it holds: a file (or one row of a
//! feature matrix, or one frame of the synthetic world) named by its path and a 64-bit XXH3
//! hash of its content, or the caller's id (`stream`, Python), or unknown (maps written before
//! format version 4). A frame offered again with the same source is already in the map
//! ([`SourceIndex::find`]); an unknown source never matches anything.

use std::collections::HashMap;
use std::fmt;
use std::path::Path;

/// Where one processed frame came from.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Default)]
pub enum FrameSource {
    /// Not recorded (a map from before format version 4, or a frame without an id).
    #[default]
    Unknown,
    /// A file, a matrix row (`PATH#ROW`) or a synthetic frame, and the XXH3-64 of its content.
    Content {
        /// The path (absolute where it could be resolved), with `#ROW` for a matrix row.
        path: String,
        /// XXH3-64 of the file's bytes, or of the row's values.
        hash: u64,
    },
    /// The id the caller gave the frame.
    Caller(String),
}

impl FrameSource {
    /// The source of an image file: its absolute path (as given when it cannot be resolved)
    /// and the hash of its bytes.
    pub fn of_file(path: &Path) -> std::io::Result<FrameSource> {
        let bytes = std::fs::read(path)?;
        let resolved = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
        Ok(FrameSource::Content {
            path: resolved.display().to_string(),
            hash: xxhash_rust::xxh3::xxh3_64(&bytes),
        })
    }

    /// The source of descriptor values named `path` (a matrix row `FILE#k`, a synthetic frame):
    /// the hash of their bits.
    pub fn of_values(path: String, values: &[f64]) -> FrameSource {
        let mut hasher = xxhash_rust::xxh3::Xxh3::new();
        for v in values {
            hasher.update(&v.to_bits().to_le_bytes());
        }
        FrameSource::Content {
            path,
            hash: hasher.digest(),
        }
    }

    /// Whether the source is recorded.
    pub fn is_known(&self) -> bool {
        !matches!(self, FrameSource::Unknown)
    }
}

impl fmt::Display for FrameSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameSource::Unknown => write!(f, "an unknown source"),
            FrameSource::Content { path, hash } => write!(f, "{path} (content {hash:016x})"),
            FrameSource::Caller(id) => write!(f, "id {id:?}"),
        }
    }
}

/// The known sources of a map's frames, for asking whether a frame is already there.
#[derive(Debug, Clone, Default)]
pub struct SourceIndex {
    frames: HashMap<FrameSource, usize>,
}

impl SourceIndex {
    /// The index of `sources` (entry k is frame k's; unknown entries are left out).
    pub fn new(sources: &[FrameSource]) -> SourceIndex {
        let mut index = SourceIndex::default();
        for (frame, source) in sources.iter().enumerate() {
            index.insert(source.clone(), frame);
        }
        index
    }

    /// Records that frame `frame` came from `source` (an unknown source is not recorded; the
    /// first frame of a source stays the one found).
    pub fn insert(&mut self, source: FrameSource, frame: usize) {
        if source.is_known() {
            self.frames.entry(source).or_insert(frame);
        }
    }

    /// The frame that came from `source`, if any (never for an unknown source).
    pub fn find(&self, source: &FrameSource) -> Option<usize> {
        if source.is_known() {
            self.frames.get(source).copied()
        } else {
            None
        }
    }

    /// Number of known sources.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// Whether no source is known.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }
}
