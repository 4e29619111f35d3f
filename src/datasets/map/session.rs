//! [`MapSession`]: one run's use of a map file, written once for `loops`, `stream`,
//! `keyframes` and Python. Opening takes the write lock (a second writer is refused at once),
//! loads and verifies the file when it exists and checks it against the run's descriptor; the
//! session then records the source of every frame the run processes (so a frame the map already
//! holds is recognised), appends what changed since the last save ([`MapSession::append`]) and
//! saves the whole map atomically ([`MapSession::save`]), until it is dropped, which releases
//! the lock. The session knows maps, not detectors: callers hand it their state.

use super::appender::{MapAppender, MapDelta};
use super::error::MapError;
use super::file::PlaceMap;
use super::lock::MapLock;
use super::state::MapState;
use crate::datasets::frame_source::{FrameSource, SourceIndex};
use crate::features::DescriptorSpec;
use std::io;
use std::path::Path;
use std::time::Instant;

/// A map file in use by one run: its lock (held until the session is dropped), what it held
/// when the run started, the descriptor spec of the run and the source of every frame.
#[derive(Debug)]
pub struct MapSession {
    /// The lock and what the file holds, for append-only saves.
    writer: MapAppender,
    /// The descriptor spec of the run (and of the map).
    spec: DescriptorSpec,
    /// The map as loaded, `None` when the file did not exist yet.
    loaded: Option<PlaceMap>,
    /// Where each processed frame came from (entry k is frame k's; unknown for the frames of
    /// maps before format version 4).
    sources: Vec<FrameSource>,
    /// The known sources, to recognise a frame the map already holds.
    index: SourceIndex,
    /// Wall time spent saving so far, seconds.
    save_seconds: f64,
}

impl MapSession {
    /// Locks `path`, loads and verifies it when it exists and checks that it was built with
    /// `spec` (`None`: take the map's own spec, or `default` for a new map). Never writes the
    /// map. A spec the map was not built with is [`MapError::Incompatible`] naming the file.
    pub fn open(
        path: &Path,
        spec: Option<DescriptorSpec>,
        default: DescriptorSpec,
    ) -> Result<MapSession, MapError> {
        let (writer, loaded) = MapAppender::open(path)?;
        let spec = match (&loaded, spec) {
            (Some(map), Some(spec)) => {
                map.check_spec(&spec)
                    .map_err(|e| MapError::incompatible(path, e))?;
                spec
            }
            (Some(map), None) => map.spec.parse().map_err(|e| MapError::Malformed {
                path: path.to_path_buf(),
                reason: format!("descriptor spec {:?}: {e}", map.spec),
            })?,
            (None, spec) => spec.unwrap_or(default),
        };
        let mut sources = loaded.as_ref().map_or_else(Vec::new, |m| m.sources.clone());
        let frames = loaded.as_ref().map_or(0, |m| m.state.frames);
        sources.resize(frames.max(sources.len()), FrameSource::Unknown);
        let index = SourceIndex::new(&sources);
        Ok(MapSession {
            writer,
            spec,
            loaded,
            sources,
            index,
            save_seconds: 0.0,
        })
    }

    /// Reads the map at `path` under its lock, so a map another writer holds is refused with
    /// [`MapError::Locked`] instead of being read half-written; a folder where no lock file
    /// can be created (read-only: no writer can take the lock either) is read unlocked, and a
    /// missing map is an error that leaves no lock file behind.
    pub fn read(path: &Path) -> Result<PlaceMap, MapError> {
        let _lock = match path.try_exists() {
            Ok(true) => match MapLock::acquire(path) {
                Ok(lock) => Some(lock),
                Err(MapError::Io { source, .. })
                    if matches!(
                        source.kind(),
                        io::ErrorKind::PermissionDenied | io::ErrorKind::ReadOnlyFilesystem
                    ) =>
                {
                    None
                }
                Err(error) => return Err(error),
            },
            _ => None,
        };
        PlaceMap::load(path)
    }

    /// Writes `map` to `path` whole and atomically under the map's lock, taken for the save
    /// alone (a map another writer holds is refused with [`MapError::Locked`]).
    pub fn write(path: &Path, map: &PlaceMap) -> Result<(), MapError> {
        let _lock = MapLock::acquire(path)?;
        map.save(path)
    }

    /// The map file.
    pub fn path(&self) -> &Path {
        self.writer.path()
    }

    /// The descriptor spec of the run (and of the map).
    pub fn spec(&self) -> DescriptorSpec {
        self.spec
    }

    /// The map as loaded, `None` when the file did not exist.
    pub fn loaded(&self) -> Option<&PlaceMap> {
        self.loaded.as_ref()
    }

    /// Whether the run continues a map that existed.
    pub fn is_continued(&self) -> bool {
        self.loaded.is_some()
    }

    /// Frames the map held when the run started (0 for a new map).
    pub fn frames_before(&self) -> usize {
        self.loaded.as_ref().map_or(0, |m| m.state.frames)
    }

    /// The loaded map's state, to continue from.
    pub fn state(&self) -> Option<&MapState> {
        self.loaded.as_ref().map(|m| &m.state)
    }

    /// The loaded map's state for a writer to continue from: a copy with `keep` (another
    /// writer will continue it too), else its descriptors moved out (the counts stay).
    pub fn take_state(&mut self, keep: bool) -> Option<MapState> {
        let state = &mut self.loaded.as_mut()?.state;
        Some(match keep {
            true => state.clone(),
            false => MapState {
                columns: std::mem::take(&mut state.columns),
                pending: std::mem::take(&mut state.pending),
                history: std::mem::take(&mut state.history),
                explained: std::mem::take(&mut state.explained),
                chain: std::mem::take(&mut state.chain),
                blocks: std::mem::take(&mut state.blocks),
                null_limits: std::mem::take(&mut state.null_limits),
                ..*state
            },
        })
    }

    /// The loaded map's frame ids (empty for a new map).
    pub fn ids(&self) -> Vec<String> {
        self.loaded
            .as_ref()
            .map_or_else(Vec::new, |m| m.ids.clone())
    }

    /// Checks that the map's descriptors have `dimension` values ([`MapError::Incompatible`]
    /// naming the file when they do not).
    pub fn check_dimension(&self, dimension: usize) -> Result<(), MapError> {
        match &self.loaded {
            Some(map) => map
                .check_dimension(dimension)
                .map_err(|e| MapError::incompatible(self.path(), e)),
            None => Ok(()),
        }
    }

    /// The frame of the map (or of this run so far) that came from `source`, if any.
    pub fn holds(&self, source: &FrameSource) -> Option<usize> {
        self.index.find(source)
    }

    /// Records the source of the next processed frame (call once per frame, in order).
    pub fn push_source(&mut self, source: FrameSource) {
        self.index.insert(source.clone(), self.sources.len());
        self.sources.push(source);
    }

    /// The source of every frame: the map's, then this run's.
    pub fn sources(&self) -> &[FrameSource] {
        &self.sources
    }

    /// Wall time spent saving so far, seconds.
    pub fn save_seconds(&self) -> f64 {
        self.save_seconds
    }

    /// Saves the map whole and atomically (temporary file, fsync, rename; the end of a run:
    /// compacts the segments of intermediate saves): `ids` (one per stored frame, lent for the
    /// save and handed back), the writer's settings as JSON, its state and the sources of the
    /// first `state.frames` frames.
    pub fn save(
        &mut self,
        ids: &mut Vec<String>,
        settings_json: String,
        state: MapState,
    ) -> Result<(), MapError> {
        let started = Instant::now();
        let mut sources = std::mem::take(&mut self.sources);
        let rest = sources.split_off(state.frames.min(sources.len()));
        let map = PlaceMap {
            spec: self.spec.to_string(),
            ids: std::mem::take(ids),
            settings_json,
            state,
            sources,
        };
        let saved = self.writer.save(&map);
        *ids = map.ids;
        self.sources = map.sources;
        self.sources.extend(rest);
        self.save_seconds += started.elapsed().as_secs_f64();
        saved
    }

    /// Whether [`MapSession::append`] can add to the file (it exists in this build's format;
    /// a new or older map is written whole by its first save).
    pub fn can_append(&self) -> bool {
        self.writer.can_append()
    }

    /// Dictionary columns the file holds: where the tail given to [`MapSession::append`]
    /// starts.
    pub fn saved_columns(&self) -> usize {
        self.writer.saved().0
    }

    /// An intermediate save: appends one segment with what changed since the last save —
    /// `tail`, the writer's state after its first [`MapSession::saved_columns`] columns, with
    /// the ids past those saved and the sources of the frames since — and syncs it; a crash
    /// while appending leaves the previous contents, which the next load reads.
    pub fn append(&mut self, ids: &[String], tail: &MapState) -> Result<(), MapError> {
        let started = Instant::now();
        let (_, saved_ids) = self.writer.saved();
        let sources = &self.sources[..tail.frames.min(self.sources.len())];
        let saved_limits = self.writer.saved_null_limits();
        let Some(new_null_limits) = tail.null_limits.get(saved_limits..) else {
            return Err(MapError::Inconsistent {
                path: self.path().to_path_buf(),
                reason: format!(
                    "{} τ limits to save after the file's {saved_limits}",
                    tail.null_limits.len()
                ),
            });
        };
        let delta = MapDelta {
            frames: tail.frames,
            first_frame: tail.first_frame,
            new_columns: &tail.columns,
            new_ids: ids.get(saved_ids..).unwrap_or_default(),
            pending: &tail.pending,
            history: &tail.history,
            explained: &tail.explained,
            chain: &tail.chain,
            blocks: &tail.blocks,
            new_null_limits,
            new_sources: sources
                .get(self.writer.saved_sources()..)
                .unwrap_or_default(),
        };
        let appended = self.writer.append(&delta);
        self.save_seconds += started.elapsed().as_secs_f64();
        appended
    }
}
