//! [`PlaceMap`]: the map file as a whole — written atomically, read and verified — and the
//! reading of its append segments.

use super::encoding::*;
use super::error::MapError;
use super::lock::*;
use super::state::MapState;
use crate::datasets::frame_source::FrameSource;
use crate::features::DescriptorSpec;
use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::Path;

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
        let blocks = &self.state.blocks;
        if !blocks.is_empty() && blocks.len() != self.stored() {
            return Some(format!(
                "{} blocks of atoms for {} stored frames",
                blocks.len(),
                self.stored()
            ));
        }
        if let Some(k) = blocks
            .iter()
            .position(|b| b.is_empty() || b.iter().any(|a| a.len() != n))
        {
            return Some(format!(
                "block {k} is empty or holds an atom not of {n} values"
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
    pub(super) fn save_base(&self, path: &Path) -> Result<u64, MapError> {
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
        put_chain(&mut history, &state.chain);
        put_blocks(&mut history, &state.blocks);
        put_floats(&mut history, &state.null_limits);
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
pub(super) fn load_with_end(path: &Path) -> Result<(PlaceMap, u64, u32), MapError> {
    let io_err = |source| MapError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut file = File::open(path).map_err(io_err)?;
    let found = file.metadata().map_err(io_err)?.len();
    let (version, expected) = read_header(&mut file, path, found)?;
    verify_checksum(&mut file, path, expected)?;

    file.seek(SeekFrom::Start(PREFIX)).map_err(io_err)?;
    let mut reader = Fields {
        inner: BufReader::with_capacity(1 << 16, file),
        left: expected - 4 - PREFIX,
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

/// Checks the magic, version and length of a file of `found` bytes; returns the format version
/// and the length of its base (the part written by the last full save).
fn read_header(file: &mut File, path: &Path, found: u64) -> Result<(u32, u64), MapError> {
    let mut prefix = [0u8; PREFIX as usize];
    let got = read_up_to(file, &mut prefix).map_err(|source| MapError::Io {
        path: path.to_path_buf(),
        source,
    })?;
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
    if expected < MIN_LENGTH {
        return Err(MapError::Malformed {
            path: path.to_path_buf(),
            reason: format!(
                "the header gives a base of {expected} bytes, less than the smallest map ({MIN_LENGTH})"
            ),
        });
    }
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
    Ok((version, expected))
}

/// Compares the CRC-32 stored in the base's last four bytes with the one of everything before
/// them, read in fixed-size chunks.
fn verify_checksum(file: &mut File, path: &Path, expected: u64) -> Result<(), MapError> {
    let io_err = |source| MapError::Io {
        path: path.to_path_buf(),
        source,
    };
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
    Ok(())
}

/// Applies the complete segments between `start` and `found` to `map`; returns where the
/// committed part ends (before a torn last segment, if any).
pub(super) fn read_segments(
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

/// The parts of a [`Fields`] reader that build a whole map.
impl<R: Read> Fields<'_, R> {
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
        let chain = self.chain(version)?;
        let blocks = self.blocks(version, dimension)?;
        let null_limits = self.null_limits(version)?;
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
                chain,
                blocks,
                null_limits,
            },
            sources,
        })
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
        let chain = self.chain(version)?;
        let blocks = self.blocks(version, n)?;
        let null_limits = self.null_limits(version)?;
        if self.left != 0 {
            return Err(self.malformed(format!("{} unexplained bytes in a segment", self.left)));
        }
        if !blocks.is_empty() || !map.state.blocks.is_empty() {
            // The pending frames' blocks are replaced, the new columns' follow the stored ones.
            map.state
                .blocks
                .truncate(map.state.columns.len() / n.max(1));
            map.state.blocks.extend(blocks);
        }
        map.sources.extend(sources);
        map.ids.extend(new_ids);
        map.state.columns.extend_from_slice(&new_columns);
        map.state.frames = frames;
        map.state.first_frame = first_frame;
        map.state.pending = pending;
        map.state.history = history;
        map.state.explained = explained;
        map.state.chain = chain;
        map.state.null_limits.extend(null_limits);
        Ok(())
    }
}
