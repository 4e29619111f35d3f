//! The persistent place map: a loop detector's [`MapState`] with the descriptor spec, one id per
//! stored frame and the parameters that produced it, in a versioned, checksummed binary file
//! that is written atomically and read without trusting a single byte of it.
//!
//! Layout (all integers little-endian; `str` is a `u32` byte length followed by UTF-8):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `L1PLMAP\0` |
//! | 8 | 4 | format version `u32` ([`FORMAT_VERSION`]) |
//! | 12 | 8 | total file length in bytes, checksum included (`u64`) |
//! | 20 | 4 + s | descriptor spec (`str`, e.g. `thumb:8x6`) |
//! | … | 8 × 5 | dimension n, frames processed, first frame, columns m, pending p (`u64`) |
//! | … | Σ(4 + len) | m + p frame ids (`str` each): columns first, then pending, oldest first |
//! | … | 4 + j | the settings that produced the map (`str`, JSON of `LoopSettings`) |
//! | … | 8·n·(m + p) | payload: the m columns (column-major), then the p pending descriptors, `f64` |
//! | … | 8 + Σ | (version ≥ 2) evidence history: count h (`u64`), then h sparse vectors |
//! | … | 8 + 8·e | (version ≥ 3) explained shares of the history's frames: count e (`u64`), then e `f64` |
//! | … | 8 + Σ | (version ≥ 4) frame sources: count s ≤ frames (`u64`), then s sources (frame k's is entry k) |
//! | end − 4 | 4 | CRC-32 (IEEE) of every byte before it |
//!
//! A sparse vector is its length, its count of non-zeros k (`u64` each) and k pairs of index
//! (`u64`) and value (`f64`). A source ([`FrameSource`]) is a tag byte: 0 unknown, 1 content
//! (`str` path, `u64` hash), 2 caller id (`str`); frames past the stored list are unknown.
//!
//! **Append segments.** Behind that base, [`MapAppender`] adds what changed since the last save
//! without rewriting the file: each segment is the magic `L1PLSEG\0`, a body length (`u64`),
//! the body — frames, first frame, new columns c, new ids k, pending p, history h (`u64` each),
//! the k new ids, the c new columns, then the p pending descriptors and h history vectors that
//! replace the previous ones, (version ≥ 3) the explained shares as in the base and (version ≥
//! 4) the sources of the frames since the last save, as in the base — and a CRC-32 of the
//! segment. A file of an older version is never appended to: its first save rewrites it whole. A segment cut short by a crash
//! (its stated length runs past the end of the file) was never committed and is ignored; the
//! next writer truncates it. Anything else after the base is an error. A full save
//! ([`PlaceMap::save`]) writes the base alone again.
//!
//! Reading checks, in order: the magic, the version, the stored length against the file's
//! length ([`MapError::Truncated`] / [`MapError::TrailingData`]), the checksum over the whole
//! file (so a flipped byte anywhere after the version is a [`MapError::ChecksumMismatch`]), and
//! only then parses, comparing every claimed size with the bytes that remain before allocating
//! ([`MapError::TooLarge`]). The payload is written with one bulk write and read with one read
//! straight into the final `f64` buffer, so a loaded map costs its raw descriptor bytes plus
//! the ids.
//!
//! **One writer per map.** [`MapLock`] is an advisory lock on a sidecar file `.NAME.lock`
//! beside the map, holding the holder's PID; a second writer is refused at once
//! ([`MapError::Locked`]) and a crashed holder's lock is released by the operating system.
//! Every successful save removes the temporaries `.NAME.tmpPID` that a killed writer left.

use super::frame_source::FrameSource;
use crate::features::DescriptorSpec;
use std::borrow::Cow;
use std::fs::{File, OpenOptions};
use std::io::{self, BufReader, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Everything a detector needs to continue where it stopped.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MapState {
    /// Descriptor length n.
    pub dimension: usize,
    /// Frames processed so far.
    pub frames: usize,
    /// Frame index of the first dictionary column.
    pub first_frame: usize,
    /// Dictionary columns (unit norm), column-major, n values each.
    pub columns: Vec<f64>,
    /// Descriptors of the frames still inside the temporal window, oldest first.
    pub pending: Vec<Vec<f64>>,
    /// Evidence of the last frames for the sequence score, oldest first, each as long as the
    /// dictionary was at that frame (empty for maps of format version 1).
    pub history: Vec<Vec<f64>>,
    /// Explained share `1 − ‖e‖₁/‖α‖₁` of the frames of `history`, oldest first (what the
    /// explained decision averages; empty for maps before format version 3).
    pub explained: Vec<f64>,
}

/// The first eight bytes of every map file.
pub const MAGIC: [u8; 8] = *b"L1PLMAP\0";
/// The first eight bytes of every append segment.
pub const SEGMENT_MAGIC: [u8; 8] = *b"L1PLSEG\0";
/// The format version this build writes, and the newest it reads.
pub const FORMAT_VERSION: u32 = 4;
/// Bytes before the spec: magic, version, total length.
const PREFIX: u64 = 8 + 4 + 8;
/// Smallest possible file: prefix, empty spec, five counts, empty settings, checksum.
const MIN_LENGTH: u64 = PREFIX + 4 + 5 * 8 + 4 + 4;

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
    /// The file does not start with [`MAGIC`].
    #[error("{}: not an l1place map (bad magic bytes)", .0.display())]
    BadMagic(PathBuf),
    /// Written by a newer build.
    #[error("{}: map format version: found {found}, this build reads ≤ {supported}", path.display())]
    NewerVersion {
        /// The map file.
        path: PathBuf,
        /// Version in the file.
        found: u32,
        /// [`FORMAT_VERSION`].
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
}

/// A loop detector's map with what is needed to trust and continue it.
#[derive(Debug, Clone, PartialEq)]
pub struct PlaceMap {
    /// The descriptor spec that produced the descriptors (`DescriptorSpec`'s string form).
    pub spec: String,
    /// One id per stored frame (file names or caller ids): columns first, then pending.
    pub ids: Vec<String>,
    /// The detector settings that produced the map, as JSON (informational).
    pub settings_json: String,
    /// The detector's state.
    pub state: MapState,
    /// Where each processed frame came from (entry k is frame k's; frames past the list, and
    /// every frame of a map before format version 4, are unknown).
    pub sources: Vec<FrameSource>,
}

impl PlaceMap {
    /// Number of stored frames (dictionary columns plus pending descriptors).
    pub fn stored(&self) -> usize {
        self.state.columns.len() / self.state.dimension.max(1) + self.state.pending.len()
    }

    /// The id of frame `frame` (a global frame index), if the map stores it.
    pub fn id_of(&self, frame: usize) -> Option<&str> {
        frame
            .checked_sub(self.state.first_frame)
            .and_then(|k| self.ids.get(k))
            .map(String::as_str)
    }

    /// Checks that the map was built with `spec` (case and blanks ignored).
    pub fn check_spec(&self, spec: &DescriptorSpec) -> Result<(), MapError> {
        let same = match self.spec.parse::<DescriptorSpec>() {
            Ok(stored) => stored == *spec,
            Err(_) => false,
        };
        if same {
            Ok(())
        } else {
            Err(MapError::SpecMismatch {
                map: self.spec.clone(),
                given: spec.to_string(),
            })
        }
    }

    /// Checks that the map's descriptors have `dimension` values.
    pub fn check_dimension(&self, dimension: usize) -> Result<(), MapError> {
        if self.state.dimension == dimension {
            Ok(())
        } else {
            Err(MapError::DimensionMismatch {
                map: self.state.dimension,
                given: dimension,
            })
        }
    }

    /// Why the parts do not fit together, if they do not.
    pub fn inconsistency(&self) -> Option<String> {
        let n = self.state.dimension;
        if n == 0 {
            return Some("dimension 0".into());
        }
        if self.state.columns.len() % n != 0 {
            return Some(format!(
                "{} column values is not a multiple of the dimension {n}",
                self.state.columns.len()
            ));
        }
        if let Some(k) = self.state.pending.iter().position(|p| p.len() != n) {
            return Some(format!(
                "pending descriptor {k} has {} values, not {n}",
                self.state.pending[k].len()
            ));
        }
        if self.ids.len() != self.stored() {
            return Some(format!(
                "{} ids for {} stored frames",
                self.ids.len(),
                self.stored()
            ));
        }
        if self.ids.iter().any(|id| id.len() > u32::MAX as usize)
            || self.spec.len() > u32::MAX as usize
            || self.settings_json.len() > u32::MAX as usize
        {
            return Some("a string longer than 4 GiB".into());
        }
        if self.sources.len() > self.state.frames {
            return Some(format!(
                "{} frame sources for {} frames",
                self.sources.len(),
                self.state.frames
            ));
        }
        let columns = self.state.columns.len() / n;
        if let Some(k) = self.state.history.iter().position(|h| h.len() > columns) {
            return Some(format!(
                "history entry {k} has {} values for {columns} columns",
                self.state.history[k].len()
            ));
        }
        None
    }

    /// Writes the map to `path` atomically (temporary file, fsync, rename): an interrupted save
    /// leaves the previous file intact. Afterwards the temporaries of killed writers of this
    /// map are removed.
    pub fn save(&self, path: &Path) -> Result<(), MapError> {
        self.save_base(path).map(|_| ())
    }

    /// [`PlaceMap::save`], returning the length of the file written.
    fn save_base(&self, path: &Path) -> Result<u64, MapError> {
        if let Some(reason) = self.inconsistency() {
            return Err(MapError::Inconsistent {
                path: path.to_path_buf(),
                reason,
            });
        }
        let state = &self.state;
        let payload_bytes = 8 * (state.columns.len() + state.pending.len() * state.dimension);
        let mut header = Vec::with_capacity(
            256 + self.spec.len()
                + self.settings_json.len()
                + self.ids.iter().map(|s| 4 + s.len()).sum::<usize>(),
        );
        header.extend_from_slice(&MAGIC);
        header.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        header.extend_from_slice(&0u64.to_le_bytes()); // total length, patched below
        put_str(&mut header, &self.spec);
        for count in [
            state.dimension,
            state.frames,
            state.first_frame,
            state.columns.len() / state.dimension,
            state.pending.len(),
        ] {
            put_u64(&mut header, count);
        }
        for id in &self.ids {
            put_str(&mut header, id);
        }
        put_str(&mut header, &self.settings_json);
        let mut history = Vec::new();
        put_u64(&mut history, state.history.len());
        for entry in &state.history {
            put_sparse(&mut history, entry);
        }
        put_floats(&mut history, &state.explained);
        put_sources(&mut history, &self.sources);
        let total = (header.len() + payload_bytes + history.len() + 4) as u64;
        header[12..20].copy_from_slice(&total.to_le_bytes());

        let columns = le_bytes(&state.columns);
        let pending: Vec<f64> = state.pending.concat();
        let pending = le_bytes(&pending);
        let mut crc = crc32fast::Hasher::new();
        crc.update(&header);
        crc.update(&columns);
        crc.update(&pending);
        crc.update(&history);
        let checksum = crc.finalize();
        crate::atomic::write_with(path, |w| {
            w.write_all(&header)?;
            w.write_all(&columns)?;
            w.write_all(&pending)?;
            w.write_all(&history)?;
            w.write_all(&checksum.to_le_bytes())
        })
        .map_err(|source| MapError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        remove_stale_temporaries(path);
        Ok(total)
    }

    /// [`PlaceMap::load`] when `path` exists, `None` when it does not (a map not yet saved).
    pub fn open(path: &Path) -> Result<Option<PlaceMap>, MapError> {
        match std::fs::metadata(path) {
            Ok(_) => PlaceMap::load(path).map(Some),
            Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
            Err(source) => Err(MapError::Io {
                path: path.to_path_buf(),
                source,
            }),
        }
    }

    /// Reads and verifies a map with its append segments. Never panics and never allocates
    /// more than the file's size, whatever the file holds.
    pub fn load(path: &Path) -> Result<PlaceMap, MapError> {
        load_with_end(path).map(|(map, _, _)| map)
    }
}

/// Loads a map and returns it with the length of its committed part (base and complete
/// segments; a torn last segment lies beyond it) and its format version.
fn load_with_end(path: &Path) -> Result<(PlaceMap, u64, u32), MapError> {
    let io_err = |source| MapError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = File::open(path).map_err(io_err)?;
    let found = file.metadata().map_err(io_err)?.len();

    let mut prefix = [0u8; PREFIX as usize];
    let got = read_up_to(&mut file, &mut prefix).map_err(io_err)?;
    let magic_len = got.min(MAGIC.len());
    if prefix[..magic_len] != MAGIC[..magic_len] {
        return Err(MapError::BadMagic(path.to_path_buf()));
    }
    if (got as u64) < PREFIX {
        return Err(MapError::Truncated {
            path: path.to_path_buf(),
            expected: MIN_LENGTH,
            found,
        });
    }
    let version = u32::from_le_bytes(prefix[8..12].try_into().unwrap_or_default());
    if version == 0 {
        return Err(MapError::UnknownVersion(path.to_path_buf()));
    }
    if version > FORMAT_VERSION {
        return Err(MapError::NewerVersion {
            path: path.to_path_buf(),
            found: version,
            supported: FORMAT_VERSION,
        });
    }
    let expected = u64::from_le_bytes(prefix[12..20].try_into().unwrap_or_default());
    if found < expected.max(MIN_LENGTH) {
        return Err(MapError::Truncated {
            path: path.to_path_buf(),
            expected: expected.max(MIN_LENGTH),
            found,
        });
    }
    if found > expected && version < 2 {
        return Err(MapError::TrailingData {
            path: path.to_path_buf(),
            expected,
            found,
        });
    }

    // Checksum over everything before the base's last four bytes, in fixed-size chunks.
    file.seek(SeekFrom::Start(0)).map_err(io_err)?;
    let body = expected - 4;
    let mut crc = crc32fast::Hasher::new();
    let mut chunk = vec![0u8; body.min(1 << 16) as usize];
    let mut left = body;
    while left > 0 {
        let take = left.min(chunk.len() as u64) as usize;
        file.read_exact(&mut chunk[..take]).map_err(io_err)?;
        crc.update(&chunk[..take]);
        left -= take as u64;
    }
    let mut stored = [0u8; 4];
    file.read_exact(&mut stored).map_err(io_err)?;
    let stored = u32::from_le_bytes(stored);
    let computed = crc.finalize();
    if stored != computed {
        return Err(MapError::ChecksumMismatch {
            path: path.to_path_buf(),
            stored,
            computed,
        });
    }
    drop(chunk);

    file.seek(SeekFrom::Start(PREFIX)).map_err(io_err)?;
    let mut reader = Fields {
        inner: BufReader::with_capacity(1 << 16, file),
        left: body - PREFIX,
        path,
    };
    let mut map = reader.parse(version)?;
    let mut file = reader.inner;
    file.seek(SeekFrom::Start(expected)).map_err(io_err)?;
    let end = read_segments(&mut file, path, expected, found, &mut map, version)?;
    if let Some(reason) = map.inconsistency() {
        return Err(MapError::Malformed {
            path: path.to_path_buf(),
            reason,
        });
    }
    Ok((map, end, version))
}

/// Applies the complete segments between `start` and `found` to `map`; returns where the
/// committed part ends (before a torn last segment, if any).
fn read_segments(
    file: &mut BufReader<File>,
    path: &Path,
    start: u64,
    found: u64,
    map: &mut PlaceMap,
    version: u32,
) -> Result<u64, MapError> {
    let io_err = |source| MapError::Io {
        path: path.to_path_buf(),
        source,
    };
    let trailing = |at: u64| MapError::TrailingData {
        path: path.to_path_buf(),
        expected: at,
        found,
    };
    let mut at = start;
    while at < found {
        let left = found - at;
        let mut head = [0u8; 16];
        let take = left.min(16) as usize;
        file.read_exact(&mut head[..take]).map_err(io_err)?;
        let magic = take.min(SEGMENT_MAGIC.len());
        if head[..magic] != SEGMENT_MAGIC[..magic] {
            return Err(trailing(at));
        }
        if take < 16 {
            return Ok(at); // torn inside the segment header
        }
        let length = u64::from_le_bytes(head[8..16].try_into().unwrap_or_default());
        let Some(size) = length.checked_add(20).filter(|&size| size <= left) else {
            return Ok(at); // torn: the segment runs past the end of the file
        };
        let mut body = vec![0u8; length as usize + 4];
        file.read_exact(&mut body).map_err(io_err)?;
        let (body, stored) = body.split_at(length as usize);
        let stored = u32::from_le_bytes(stored.try_into().unwrap_or_default());
        let mut crc = crc32fast::Hasher::new();
        crc.update(&head);
        crc.update(body);
        let computed = crc.finalize();
        if stored != computed {
            return Err(MapError::ChecksumMismatch {
                path: path.to_path_buf(),
                stored,
                computed,
            });
        }
        let mut fields = Fields {
            inner: body,
            left: length,
            path,
        };
        fields.apply_segment(map, version)?;
        at += size;
    }
    Ok(at)
}

/// What changed since the last save, borrowed from the detector: the input of one append
/// segment ([`MapAppender::append`]).
#[derive(Debug, Clone, Copy)]
pub struct MapDelta<'a> {
    /// Frames processed so far.
    pub frames: usize,
    /// Frame index of the first dictionary column.
    pub first_frame: usize,
    /// Dictionary columns added since the last save, column-major.
    pub new_columns: &'a [f64],
    /// Ids of the frames stored since the last save.
    pub new_ids: &'a [String],
    /// The frames inside the temporal window now (they replace the stored ones).
    pub pending: &'a [Vec<f64>],
    /// The evidence history now (it replaces the stored one).
    pub history: &'a [Vec<f64>],
    /// The explained shares of the history's frames now (they replace the stored ones).
    pub explained: &'a [f64],
    /// Sources of the frames since the last save (they follow the stored ones).
    pub new_sources: &'a [FrameSource],
}

/// A map file held by one writer: the lock, and what the file holds, so that saves can append
/// only what changed ([`MapAppender::append`]) and a final save compacts the file
/// ([`MapAppender::save`]).
#[derive(Debug)]
pub struct MapAppender {
    path: PathBuf,
    _lock: MapLock,
    /// Committed length of the file, `None` before its first save.
    end: Option<u64>,
    /// Dictionary columns in the file.
    columns: usize,
    /// Frame ids in the file.
    ids: usize,
    /// Descriptor length of the map in the file.
    dimension: usize,
    /// Frame sources in the file.
    sources: usize,
    /// Format version of the file (segments are appended only to files of this build's).
    version: u32,
}

impl MapAppender {
    /// Locks `path` for writing and loads it when it exists (a torn last segment is dropped).
    pub fn open(path: &Path) -> Result<(MapAppender, Option<PlaceMap>), MapError> {
        let lock = MapLock::acquire(path)?;
        let loaded = match std::fs::metadata(path) {
            Ok(_) => Some(load_with_end(path)?),
            Err(e) if e.kind() == io::ErrorKind::NotFound => None,
            Err(source) => {
                return Err(MapError::Io {
                    path: path.to_path_buf(),
                    source,
                })
            }
        };
        let mut appender = MapAppender {
            path: path.to_path_buf(),
            _lock: lock,
            end: None,
            columns: 0,
            ids: 0,
            dimension: 0,
            sources: 0,
            version: FORMAT_VERSION,
        };
        let map = loaded.map(|(map, end, version)| {
            appender.end = Some(end);
            appender.version = version;
            appender.note(&map);
            map
        });
        Ok((appender, map))
    }

    /// The map file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn note(&mut self, map: &PlaceMap) {
        self.dimension = map.state.dimension;
        self.columns = map.state.columns.len() / map.state.dimension.max(1);
        self.ids = map.ids.len();
        self.sources = map.sources.len();
    }

    /// Dictionary columns and frame ids the file holds (what a delta starts after).
    pub fn saved(&self) -> (usize, usize) {
        (self.columns, self.ids)
    }

    /// Frame sources the file holds (what a delta's sources follow).
    pub fn saved_sources(&self) -> usize {
        self.sources
    }

    /// Whether the file exists in this build's format, so that [`MapAppender::append`] can
    /// add to it (an older file is rewritten whole by its first save).
    pub fn can_append(&self) -> bool {
        self.end.is_some() && self.version == FORMAT_VERSION
    }

    /// Writes the whole map atomically (compacting any segments).
    pub fn save(&mut self, map: &PlaceMap) -> Result<(), MapError> {
        let end = map.save_base(&self.path)?;
        self.end = Some(end);
        self.version = FORMAT_VERSION;
        self.note(map);
        Ok(())
    }

    /// Appends one segment with what changed and syncs it; a crash while appending leaves the
    /// previous contents, which the next load reads.
    pub fn append(&mut self, delta: &MapDelta<'_>) -> Result<(), MapError> {
        let Some(end) = self.end.filter(|_| self.version == FORMAT_VERSION) else {
            return Err(MapError::Inconsistent {
                path: self.path.clone(),
                reason: "nothing to append to: the map was never saved".into(),
            });
        };
        let n = self.dimension.max(1);
        let bad = |reason: String| MapError::Inconsistent {
            path: self.path.clone(),
            reason,
        };
        if delta.new_columns.len() % n != 0 {
            return Err(bad(format!(
                "{} new column values for dimension {n}",
                delta.new_columns.len()
            )));
        }
        if let Some(k) = delta.pending.iter().position(|p| p.len() != n) {
            return Err(bad(format!("pending descriptor {k} is not of length {n}")));
        }
        let new_columns = delta.new_columns.len() / n;
        let mut body = Vec::with_capacity(64 + 8 * delta.new_columns.len());
        for count in [
            delta.frames,
            delta.first_frame,
            new_columns,
            delta.new_ids.len(),
            delta.pending.len(),
            delta.history.len(),
        ] {
            put_u64(&mut body, count);
        }
        for id in delta.new_ids {
            put_str(&mut body, id);
        }
        body.extend_from_slice(&le_bytes(delta.new_columns));
        for p in delta.pending {
            body.extend_from_slice(&le_bytes(p));
        }
        for h in delta.history {
            put_sparse(&mut body, h);
        }
        put_floats(&mut body, delta.explained);
        put_sources(&mut body, delta.new_sources);
        let mut segment = Vec::with_capacity(body.len() + 20);
        segment.extend_from_slice(&SEGMENT_MAGIC);
        put_u64(&mut segment, body.len());
        segment.extend_from_slice(&body);
        let checksum = crc32fast::hash(&segment);
        segment.extend_from_slice(&checksum.to_le_bytes());
        let io_err = |source| MapError::Io {
            path: self.path.clone(),
            source,
        };
        let mut file = OpenOptions::new()
            .write(true)
            .open(&self.path)
            .map_err(io_err)?;
        file.set_len(end).map_err(io_err)?; // drop a torn segment of an earlier writer
        file.seek(SeekFrom::Start(end)).map_err(io_err)?;
        file.write_all(&segment).map_err(io_err)?;
        file.sync_data().map_err(io_err)?;
        self.end = Some(end + segment.len() as u64);
        self.columns += new_columns;
        self.ids += delta.new_ids.len();
        self.sources += delta.new_sources.len();
        remove_stale_temporaries(&self.path);
        Ok(())
    }
}

/// An advisory write lock on a map file, held until dropped; the operating system releases it
/// when the holder dies. The lock lives on `.NAME.lock` beside the map (the map itself is
/// replaced by every save), which records the holder's PID.
#[derive(Debug)]
pub struct MapLock {
    file: File,
}

impl Drop for MapLock {
    /// Unlocks explicitly before the file closes: a child process forked by another thread
    /// (between its fork and exec) may briefly share the descriptor, and closing ours alone
    /// would leave the lock held until that child execs.
    fn drop(&mut self) {
        let _ = fs4::FileExt::unlock(&self.file);
    }
}

impl MapLock {
    /// Takes the lock of the map at `path`, or fails at once with [`MapError::Locked`].
    pub fn acquire(path: &Path) -> Result<MapLock, MapError> {
        let folder = path.parent().filter(|p| !p.as_os_str().is_empty());
        if let Some(folder) = folder.filter(|f| !f.is_dir()) {
            return Err(MapError::MissingFolder {
                path: path.to_path_buf(),
                folder: folder.to_path_buf(),
                source: io::ErrorKind::NotFound.into(),
            });
        }
        let lock_path = sidecar(path, "lock");
        let io_err = |source| MapError::Io {
            path: lock_path.clone(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(io_err)?;
        match fs4::FileExt::try_lock(&file) {
            Ok(()) => {}
            Err(fs4::TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                return Err(MapError::Locked {
                    path: path.to_path_buf(),
                    holder: text.trim().parse().ok(),
                });
            }
            Err(fs4::TryLockError::Error(source)) => return Err(io_err(source)),
        }
        file.set_len(0).map_err(io_err)?;
        file.seek(SeekFrom::Start(0)).map_err(io_err)?;
        write!(file, "{}", std::process::id()).map_err(io_err)?;
        file.flush().map_err(io_err)?;
        Ok(MapLock { file })
    }

    /// The lock file of the map at `path`.
    pub fn lock_path(path: &Path) -> PathBuf {
        sidecar(path, "lock")
    }
}

/// `.NAME.suffix` beside `path`.
fn sidecar(path: &Path, suffix: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{suffix}"))
}

fn holder_text(holder: Option<u32>) -> String {
    holder.map_or_else(String::new, |pid| format!(" (PID {pid})"))
}

/// Removes `.NAME.tmpPID` files of `path` whose writer is no longer running.
fn remove_stale_temporaries(path: &Path) {
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    let folder = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    let prefix = format!(".{name}.tmp");
    let Ok(entries) = std::fs::read_dir(folder) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(pid) = file_name
            .to_str()
            .and_then(|f| f.strip_prefix(&prefix))
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !process_alive(pid) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Whether process `pid` is running (Linux: `/proc/PID`; elsewhere assumed running).
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}

/// Appends a length-prefixed UTF-8 string.
fn put_str(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

fn put_u64(out: &mut Vec<u8>, value: usize) {
    out.extend_from_slice(&(value as u64).to_le_bytes());
}

/// Appends a vector as its length, its non-zero count and (index, value) pairs.
/// A count (`u64`) and that many `f64`.
fn put_floats(out: &mut Vec<u8>, values: &[f64]) {
    put_u64(out, values.len());
    out.extend_from_slice(&le_bytes(values));
}

/// A count (`u64`) and that many sources (tag byte, then its fields).
fn put_sources(out: &mut Vec<u8>, sources: &[FrameSource]) {
    put_u64(out, sources.len());
    for source in sources {
        match source {
            FrameSource::Unknown => out.push(0),
            FrameSource::Content { path, hash } => {
                out.push(1);
                put_str(out, path);
                out.extend_from_slice(&hash.to_le_bytes());
            }
            FrameSource::Caller(id) => {
                out.push(2);
                put_str(out, id);
            }
        }
    }
}

fn put_sparse(out: &mut Vec<u8>, values: &[f64]) {
    put_u64(out, values.len());
    let nonzero = values.iter().filter(|v| **v != 0.0).count();
    put_u64(out, nonzero);
    for (k, v) in values.iter().enumerate().filter(|(_, v)| **v != 0.0) {
        put_u64(out, k);
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// `values` as little-endian bytes, without a copy on little-endian machines.
fn le_bytes(values: &[f64]) -> Cow<'_, [u8]> {
    if cfg!(target_endian = "little") {
        Cow::Borrowed(bytemuck::cast_slice(values))
    } else {
        Cow::Owned(values.iter().flat_map(|v| v.to_le_bytes()).collect())
    }
}

/// Reads until `buf` is full or the file ends; returns the bytes read.
fn read_up_to(file: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match file.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// A reader of a checksummed body that knows how many bytes remain and refuses any claim
/// beyond them before allocating.
struct Fields<'a, R> {
    inner: R,
    left: u64,
    path: &'a Path,
}

impl<R: Read> Fields<'_, R> {
    fn too_large(&self, claimed: String) -> MapError {
        MapError::TooLarge {
            path: self.path.to_path_buf(),
            claimed,
            available: self.left,
        }
    }

    fn malformed(&self, reason: impl Into<String>) -> MapError {
        MapError::Malformed {
            path: self.path.to_path_buf(),
            reason: reason.into(),
        }
    }

    fn bytes(&mut self, buf: &mut [u8], what: &str) -> Result<(), MapError> {
        let len = buf.len() as u64;
        if len > self.left {
            return Err(self.too_large(format!("{len} bytes of {what}")));
        }
        self.inner.read_exact(buf).map_err(|source| MapError::Io {
            path: self.path.to_path_buf(),
            source,
        })?;
        self.left -= len;
        Ok(())
    }

    fn u32(&mut self, what: &str) -> Result<u32, MapError> {
        let mut b = [0u8; 4];
        self.bytes(&mut b, what)?;
        Ok(u32::from_le_bytes(b))
    }

    fn u64(&mut self, what: &str) -> Result<u64, MapError> {
        let mut b = [0u8; 8];
        self.bytes(&mut b, what)?;
        Ok(u64::from_le_bytes(b))
    }

    fn count(&mut self, what: &str) -> Result<usize, MapError> {
        let value = self.u64(what)?;
        usize::try_from(value).map_err(|_| self.too_large(format!("{what} = {value}")))
    }

    fn string(&mut self, what: &str) -> Result<String, MapError> {
        let len = self.u32(what)? as u64;
        if len > self.left {
            return Err(self.too_large(format!("a {what} of {len} bytes")));
        }
        let mut buf = vec![0u8; len as usize];
        self.bytes(&mut buf, what)?;
        String::from_utf8(buf).map_err(|_| self.malformed(format!("{what} is not UTF-8")))
    }

    /// `count` little-endian `f64`s, read with one read into the returned buffer.
    fn floats(&mut self, count: usize, what: &str) -> Result<Vec<f64>, MapError> {
        let bytes = (count as u64).checked_mul(8);
        if bytes.is_none_or(|b| b > self.left) {
            return Err(self.too_large(format!("{count} values of {what}")));
        }
        let mut values = vec![0.0f64; count];
        self.bytes(bytemuck::cast_slice_mut(&mut values), what)?;
        if cfg!(target_endian = "big") {
            for v in &mut values {
                *v = f64::from_bits(u64::from_le(v.to_bits()));
            }
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(self.malformed(format!("{what}: non-finite value at {k}")));
        }
        Ok(values)
    }

    /// `count` descriptors of `dimension` values.
    fn descriptors(
        &mut self,
        count: usize,
        dimension: usize,
        what: &str,
    ) -> Result<Vec<Vec<f64>>, MapError> {
        let values = count
            .checked_mul(dimension)
            .ok_or_else(|| self.too_large(format!("{count} {what} of {dimension} values")))?;
        Ok(self
            .floats(values, what)?
            .chunks_exact(dimension)
            .map(<[f64]>::to_vec)
            .collect())
    }

    /// `count` sparse vectors (length, non-zeros, then index/value pairs).
    /// Entries longer than `max_len` (the dictionary's columns) are refused before allocating.
    fn history(&mut self, count: usize, max_len: usize) -> Result<Vec<Vec<f64>>, MapError> {
        if (count as u64).saturating_mul(16) > self.left {
            return Err(self.too_large(format!("{count} history entries")));
        }
        let mut history = Vec::with_capacity(count);
        for k in 0..count {
            let len = self.count("history length")?;
            let nonzero = self.count("history non-zeros")?;
            if nonzero > len {
                return Err(self.malformed(format!(
                    "history entry {k}: {nonzero} non-zeros in {len} values"
                )));
            }
            if (nonzero as u64).saturating_mul(16) > self.left {
                return Err(self.too_large(format!("{nonzero} history non-zeros")));
            }
            if len > max_len {
                return Err(self.malformed(format!(
                    "history entry {k} has {len} values for {max_len} columns"
                )));
            }
            let mut entry = vec![0.0; len];
            let mut last = None;
            for _ in 0..nonzero {
                let index = self.count("history index")?;
                let value = f64::from_le_bytes(self.u64("history value")?.to_le_bytes());
                if index >= len || last.is_some_and(|l| index <= l) || !value.is_finite() {
                    return Err(
                        self.malformed(format!("history entry {k}: bad entry {index} = {value}"))
                    );
                }
                last = Some(index);
                entry[index] = value;
            }
            history.push(entry);
        }
        Ok(history)
    }

    fn parse(&mut self, version: u32) -> Result<PlaceMap, MapError> {
        let spec = self.string("descriptor spec")?;
        let dimension = self.count("dimension")?;
        let frames = self.count("frames")?;
        let first_frame = self.count("first frame")?;
        let columns = self.count("columns")?;
        let pending = self.count("pending")?;
        if dimension == 0 {
            return Err(self.malformed("dimension 0"));
        }
        let claim = || format!("{columns} columns + {pending} pending of {dimension} values");
        let stored = columns
            .checked_add(pending)
            .ok_or_else(|| self.too_large(claim()))?;
        let values = stored
            .checked_mul(dimension)
            .ok_or_else(|| self.too_large(claim()))?;
        // Each id needs at least its 4-byte length, the settings their 4-byte length.
        let needed = (values as u64)
            .checked_mul(8)
            .and_then(|p| p.checked_add((stored as u64).checked_mul(4)?))
            .and_then(|p| p.checked_add(4))
            .ok_or_else(|| self.too_large(claim()))?;
        if needed > self.left {
            return Err(self.too_large(format!("{} ({needed} bytes at least)", claim())));
        }
        let mut ids = Vec::with_capacity(stored);
        for _ in 0..stored {
            ids.push(self.string("frame id")?);
        }
        let settings_json = self.string("settings")?;
        let columns = self.floats(columns * dimension, "columns")?;
        let pending_list = self.descriptors(pending, dimension, "pending descriptors")?;
        let history = if version >= 2 {
            let count = self.count("history entries")?;
            self.history(count, columns.len() / dimension)?
        } else {
            Vec::new()
        };
        let explained = self.explained(version)?;
        let sources = self.sources(version)?;
        if self.left != 0 {
            return Err(self.malformed(format!(
                "{} unexplained bytes before the checksum",
                self.left
            )));
        }
        Ok(PlaceMap {
            spec,
            ids,
            settings_json,
            state: MapState {
                dimension,
                frames,
                first_frame,
                columns,
                pending: pending_list,
                history,
                explained,
            },
            sources,
        })
    }

    /// Applies one segment body to `map`.
    /// The explained shares (version ≥ 3; none before).
    fn explained(&mut self, version: u32) -> Result<Vec<f64>, MapError> {
        if version < 3 {
            return Ok(Vec::new());
        }
        let count = self.count("explained shares")?;
        self.floats(count, "explained shares")
    }

    /// The frame sources (version ≥ 4; none before).
    fn sources(&mut self, version: u32) -> Result<Vec<FrameSource>, MapError> {
        if version < 4 {
            return Ok(Vec::new());
        }
        let count = self.count("frame sources")?;
        if count as u64 > self.left {
            return Err(self.too_large(format!("{count} frame sources")));
        }
        let mut sources = Vec::with_capacity(count);
        for _ in 0..count {
            let mut tag = [0u8; 1];
            self.bytes(&mut tag, "source tag")?;
            sources.push(match tag[0] {
                0 => FrameSource::Unknown,
                1 => {
                    let path = self.string("source path")?;
                    let hash = self.u64("source hash")?;
                    FrameSource::Content { path, hash }
                }
                2 => FrameSource::Caller(self.string("source id")?),
                other => return Err(self.malformed(format!("unknown source tag {other}"))),
            });
        }
        Ok(sources)
    }

    fn apply_segment(&mut self, map: &mut PlaceMap, version: u32) -> Result<(), MapError> {
        let frames = self.count("frames")?;
        let first_frame = self.count("first frame")?;
        let columns = self.count("new columns")?;
        let ids = self.count("new ids")?;
        let pending = self.count("pending")?;
        let history = self.count("history entries")?;
        if (ids as u64).saturating_mul(4) > self.left {
            return Err(self.too_large(format!("{ids} new ids")));
        }
        let n = map.state.dimension;
        let mut new_ids = Vec::with_capacity(ids);
        for _ in 0..ids {
            new_ids.push(self.string("frame id")?);
        }
        let values = columns
            .checked_mul(n)
            .ok_or_else(|| self.too_large(format!("{columns} new columns")))?;
        let new_columns = self.floats(values, "new columns")?;
        let pending = self.descriptors(pending, n, "pending descriptors")?;
        let max_len = (map.state.columns.len() + new_columns.len()) / n;
        let history = self.history(history, max_len)?;
        let explained = self.explained(version)?;
        let sources = self.sources(version)?;
        if self.left != 0 {
            return Err(self.malformed(format!("{} unexplained bytes in a segment", self.left)));
        }
        map.sources.extend(sources);
        map.ids.extend(new_ids);
        map.state.columns.extend_from_slice(&new_columns);
        map.state.frames = frames;
        map.state.first_frame = first_frame;
        map.state.pending = pending;
        map.state.history = history;
        map.state.explained = explained;
        Ok(())
    }
}
