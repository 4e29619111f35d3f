//! Shared pieces of the loop-detector tests: the built-in synthetic world as thumbnails, a
//! record without its timing, the name of a refused setting, and a detector run frame by frame.

use l1place::datasets::{load_frames, Source, SyntheticConfig};
use l1place::tasks::loop_closure::{LoopDetector, LoopError, LoopRecord, LoopSettings};

/// The built-in synthetic world's frames, described as `thumb:8x6`.
pub fn world() -> Vec<Vec<f64>> {
    let spec = "thumb:8x6".parse().unwrap();
    let config = SyntheticConfig::default();
    load_frames(&Source::Synthetic, spec, &config, false, &|_, _| {})
        .unwrap()
        .descriptors
}

/// A record without its timing, the one field that differs from run to run.
pub fn untimed(mut record: LoopRecord) -> LoopRecord {
    record.solve_seconds = 0.0;
    record
}

/// The setting a `LoopError::InvalidSetting` names (panics on any other error).
pub fn refused_setting(error: LoopError) -> &'static str {
    match error {
        LoopError::InvalidSetting { name, .. } => name,
        other => panic!("expected a refused setting, got {other:?}"),
    }
}

/// The records of one detector fed `descriptors` one by one.
pub fn run(descriptors: &[Vec<f64>], settings: LoopSettings) -> Vec<LoopRecord> {
    let mut detector = LoopDetector::new(settings, descriptors[0].len()).unwrap();
    descriptors
        .iter()
        .map(|d| detector.process(d).unwrap())
        .collect()
}
