//! Append-only saves of a map: [`MapAppender`] adds a checksummed segment with what changed
//! since the last save (see the layout in the parent module).

use super::encoding::*;
use super::error::MapError;
use super::file::*;
use super::lock::*;
use super::state::ChainState;
use crate::datasets::frame_source::FrameSource;
use std::fs::OpenOptions;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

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
    /// The chain of hypotheses now (it replaces the stored one).
    pub chain: &'a ChainState,
    /// The blocks of atoms of the new columns, then of the pending frames (these replace the
    /// stored pending blocks); empty with one atom per frame.
    pub blocks: &'a [Vec<Vec<f64>>],
    /// The run's τ limits since the last save (they follow the stored ones).
    pub new_null_limits: &'a [f64],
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
    /// The run's τ limits in the file.
    null_limits: usize,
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
            null_limits: 0,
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
        self.null_limits = map.state.null_limits.len();
    }

    /// Dictionary columns and frame ids the file holds (what a delta starts after).
    pub fn saved(&self) -> (usize, usize) {
        (self.columns, self.ids)
    }

    /// Frame sources the file holds (what a delta's sources follow).
    pub fn saved_sources(&self) -> usize {
        self.sources
    }

    /// The run's τ limits the file holds (what a delta's limits follow).
    pub fn saved_null_limits(&self) -> usize {
        self.null_limits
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
        put_chain(&mut body, delta.chain);
        put_blocks(&mut body, delta.blocks);
        put_floats(&mut body, delta.new_null_limits);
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
        self.null_limits += delta.new_null_limits.len();
        remove_stale_temporaries(&self.path);
        Ok(())
    }
}
