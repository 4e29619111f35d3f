//! The loop detector's side of a [`MapSession`] (`loops --map`, `stream --map`): the settings a
//! continued map was built with, a detector continuing its state, and the detector's saves.

use anyhow::{Context, Result};
use l1place::datasets::map::MapSession;
use l1place::tasks::loop_closure::{LoopDetector, LoopSettings};

/// The settings a continued map was built with; the defaults for a new map or none.
pub fn stored_settings(map: Option<&MapSession>) -> Result<LoopSettings> {
    match map.and_then(|m| m.loaded().map(|l| (m, l))) {
        Some((m, loaded)) => LoopSettings::from_json(&loaded.settings_json)
            .with_context(|| format!("map {}: its stored settings", m.path().display())),
        None => Ok(LoopSettings::default()),
    }
}

/// A detector continuing the map, or a new one for descriptors of `dimension` values. With
/// `keep` the loaded state stays for another detector (`--method both`); otherwise its
/// descriptors move into the detector instead of being copied.
pub fn detector(
    map: &mut MapSession,
    settings: LoopSettings,
    dimension: usize,
    keep: bool,
) -> Result<LoopDetector> {
    match map.take_state(keep) {
        None => Ok(LoopDetector::new(settings, dimension)?),
        Some(state) => LoopDetector::from_state(settings, state)
            .with_context(|| format!("map {}", map.path().display())),
    }
}

/// Saves `detector`'s state with `ids` (one per stored frame) whole, atomically.
pub fn save(map: &mut MapSession, detector: &LoopDetector, ids: &mut Vec<String>) -> Result<()> {
    let settings = serde_json::to_string(detector.settings())?;
    map.save(ids, settings, detector.state())
        .with_context(|| format!("cannot save map {}", map.path().display()))
}

/// An intermediate save (`--save-every`): appends only what changed since the last save (the
/// first save of a new map writes it whole).
pub fn save_progress(
    map: &mut MapSession,
    detector: &LoopDetector,
    ids: &mut Vec<String>,
) -> Result<()> {
    if !map.can_append() {
        return save(map, detector, ids);
    }
    let tail = detector.state_from(map.saved_columns());
    map.append(ids, &tail)
        .with_context(|| format!("cannot save map {}", map.path().display()))
}
