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
//! | end − 4 | 4 | CRC-32 (IEEE) of every byte before it |
//!
//! Reading checks, in order: the magic, the version, the stored length against the file's
//! length ([`MapError::Truncated`] / [`MapError::TrailingData`]), the checksum over the whole
//! file (so a flipped byte anywhere after the version is a [`MapError::ChecksumMismatch`]), and
//! only then parses, comparing every claimed size with the bytes that remain before allocating
//! ([`MapError::TooLarge`]). The payload is written with one bulk write and read with one read
//! straight into the final `f64` buffer, so a loaded map costs its raw descriptor bytes plus
//! the ids.

use crate::features::DescriptorSpec;
use std::borrow::Cow;
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

/// Everything a detector needs to continue where it stopped.
#[derive(Debug, Clone, PartialEq)]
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
}

/// The first eight bytes of every map file.
pub const MAGIC: [u8; 8] = *b"L1PLMAP\0";
/// The format version this build writes, and the newest it reads.
pub const FORMAT_VERSION: u32 = 1;
/// Bytes before the spec: magic, version, total length.
const PREFIX: u64 = 8 + 4 + 8;
/// Smallest possible file: prefix, empty spec, five counts, empty settings, checksum.
const MIN_LENGTH: u64 = PREFIX + 4 + 5 * 8 + 4 + 4;

/// Everything that can go wrong reading or writing a map; each message names the file.
#[derive(Debug, thiserror::Error)]
pub enum MapError {
    /// The operating system refused to read or write the file.
    #[error("{}: {source}", path.display())]
    Io {
        /// The map file.
        path: PathBuf,
        /// The underlying error.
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
        None
    }

    /// Writes the map to `path` atomically (temporary file, fsync, rename): an interrupted save
    /// leaves the previous file intact.
    pub fn save(&self, path: &Path) -> Result<(), MapError> {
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
            header.extend_from_slice(&(count as u64).to_le_bytes());
        }
        for id in &self.ids {
            put_str(&mut header, id);
        }
        put_str(&mut header, &self.settings_json);
        let total = (header.len() + payload_bytes + 4) as u64;
        header[12..20].copy_from_slice(&total.to_le_bytes());

        let columns = le_bytes(&state.columns);
        let pending: Vec<f64> = state.pending.concat();
        let pending = le_bytes(&pending);
        let mut crc = crc32fast::Hasher::new();
        crc.update(&header);
        crc.update(&columns);
        crc.update(&pending);
        let checksum = crc.finalize();
        crate::atomic::write_with(path, |w| {
            w.write_all(&header)?;
            w.write_all(&columns)?;
            w.write_all(&pending)?;
            w.write_all(&checksum.to_le_bytes())
        })
        .map_err(|source| MapError::Io {
            path: path.to_path_buf(),
            source,
        })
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

    /// Reads and verifies a map. Never panics and never allocates more than the file's size,
    /// whatever the file holds.
    pub fn load(path: &Path) -> Result<PlaceMap, MapError> {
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
        if found > expected {
            return Err(MapError::TrailingData {
                path: path.to_path_buf(),
                expected,
                found,
            });
        }

        // Checksum over everything before the last four bytes, in fixed-size chunks.
        file.seek(SeekFrom::Start(0)).map_err(io_err)?;
        let body = found - 4;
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
        reader.parse()
    }
}

/// Appends a length-prefixed UTF-8 string.
fn put_str(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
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

/// A reader of the checksummed body that knows how many bytes remain before the checksum and
/// refuses any claim beyond them before allocating.
struct Fields<'a> {
    inner: BufReader<File>,
    left: u64,
    path: &'a Path,
}

impl Fields<'_> {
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

    fn parse(&mut self) -> Result<PlaceMap, MapError> {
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
        let pending_list: Vec<Vec<f64>> = self
            .floats(pending * dimension, "pending descriptors")?
            .chunks_exact(dimension)
            .map(<[f64]>::to_vec)
            .collect();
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
            },
        })
    }
}
