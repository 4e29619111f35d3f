//! [`MapError`]: everything that can go wrong reading or writing a map, each naming the file.

use std::io;
use std::path::PathBuf;

/// Everything that can go wrong reading or writing a map; each message names the file.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The operating system refused to read or write the file (the cause follows in the chain).
    #[error("{}", path.display())]
    Io {
        /// The map file.
        path: PathBuf,
        /// The underlying error.
        source: io::Error,
    },
    /// The map's folder does not exist (nothing is created there).
    #[error("{}: the folder {} does not exist", path.display(), folder.display())]
    MissingFolder {
        /// The map file.
        path: PathBuf,
        /// Its folder.
        folder: PathBuf,
        /// The operating system's "not found".
        source: io::Error,
    },
    /// The file does not start with [`MAGIC`](super::MAGIC).
    #[error("{}: not an l1place map (bad magic bytes)", .0.display())]
    BadMagic(PathBuf),
    /// Written by a newer build.
    #[error("{}: map format version: found {found}, this build reads ≤ {supported}", path.display())]
    NewerVersion {
        /// The map file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// [`FORMAT_VERSION`](super::FORMAT_VERSION).
        supported: u32,
    },
    /// Version 0 was never written.
    #[error("{}: map format version 0 does not exist (corrupt header)", .0.display())]
    UnknownVersion(PathBuf),
    /// The file is shorter than its header says (an interrupted copy, a full disk).
    #[error("{}: truncated map: {found} bytes, the header says {expected}", path.display())]
    Truncated {
        /// The map file.
        path: PathBuf,
        /// Length the header states (or the minimum a header needs).
        expected: u64,
        /// Length of the file.
        found: u64,
    },
    /// The file is longer than its header says.
    #[error("{}: {found} bytes, the header says {expected}: trailing data", path.display())]
    TrailingData {
        /// The map file.
        path: PathBuf,
        /// Length the header states.
        expected: u64,
        /// Length of the file.
        found: u64,
    },
    /// The stored checksum does not match the contents.
    #[error("{}: checksum mismatch (stored {stored:08x}, computed {computed:08x}): the map is corrupt", path.display())]
    ChecksumMismatch {
        /// The map file.
        path: PathBuf,
        /// CRC-32 in the file.
        stored: u32,
        /// CRC-32 of the contents.
        computed: u32,
    },
    /// A header field claims more data than the file holds.
    #[error("{}: header claims {claimed} but only {available} bytes remain", path.display())]
    TooLarge {
        /// The map file.
        path: PathBuf,
        /// What the header claims, in words.
        claimed: String,
        /// Bytes left in the file at that point.
        available: u64,
    },
    /// A well-formed file with contents that make no sense (bad UTF-8, zero dimension, NaN).
    #[error("{}: malformed map: {reason}", path.display())]
    Malformed {
        /// The map file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
    /// A map whose parts do not fit together, refused before writing.
    #[error("{}: refusing to save an inconsistent map: {reason}", path.display())]
    Inconsistent {
        /// The destination.
        path: PathBuf,
        /// What does not fit.
        reason: String,
    },
    /// The map was built with another descriptor than the one in use.
    #[error("the map was built with descriptor {map}, this run uses {given}")]
    SpecMismatch {
        /// The map's spec.
        map: String,
        /// The spec in use.
        given: String,
    },
    /// Another process holds the map's write lock.
    #[error("{}: the map is in use by another writer{}; wait for it to finish", path.display(), holder_text(*holder))]
    Locked {
        /// The map file.
        path: PathBuf,
        /// PID of the holder, when it could be read from the lock file.
        holder: Option<u32>,
    },
    /// The map's descriptors have another length than the ones in use.
    #[error("the map holds descriptors of {map} values, this run has {given}")]
    DimensionMismatch {
        /// The map's dimension.
        map: usize,
        /// The dimension in use.
        given: usize,
    },
    /// A map that does not fit the run ([`MapError::SpecMismatch`],
    /// [`MapError::DimensionMismatch`]), with the file named.
    #[error("map {}", path.display())]
    Incompatible {
        /// The map file.
        path: PathBuf,
        /// What does not fit.
        source: Box<MapError>,
    },
}

impl MapError {
    /// `error` (a mismatch found in the map at `path`) with the file named.
    pub fn incompatible(path: &std::path::Path, error: MapError) -> MapError {
        MapError::Incompatible {
            path: path.to_path_buf(),
            source: Box::new(error),
        }
    }
}

fn holder_text(holder: Option<u32>) -> String {
    holder.map_or_else(String::new, |pid| format!(" (PID {pid})"))
}
