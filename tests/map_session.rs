//! [`MapSession`], the one map session of `loops`, `stream`, `keyframes` and Python: it holds
//! the lock for as long as it lives, refuses a damaged file or another descriptor with a typed
//! error naming the file and leaves the file untouched, recognises the frames the map holds by
//! their source, and its saves (whole or appended) are atomic: a save refused half-way leaves
//! the previous map, and a reopened session continues exactly what was saved.

use l1place::datasets::map::{MapError, MapSession, MapState};
use l1place::datasets::{FrameSource, PlaceMap};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{LoopDetector, LoopSettings};
use std::path::Path;

/// A walk of `frames` unit descriptors of 8 values through a few places (so that loops occur).
fn walk(frames: usize) -> Vec<Vec<f64>> {
    (0..frames)
        .map(|k| {
            let t = (k % 17) as f64 * 0.37;
            let v: Vec<f64> = (0..8).map(|i| (t * (i + 1) as f64).sin() + 1.5).collect();
            let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
            v.iter().map(|x| x / norm).collect()
        })
        .collect()
}

/// Plays `frames` through a detector continuing `session` and records each frame's source and
/// id; the detector and the ids of every stored frame.
fn play(
    session: &mut MapSession,
    frames: &[Vec<f64>],
    first: usize,
) -> (LoopDetector, Vec<String>) {
    let mut detector = match session.take_state(false) {
        Some(state) => LoopDetector::from_state(LoopSettings::default(), state).unwrap(),
        None => LoopDetector::new(LoopSettings::default(), 8).unwrap(),
    };
    let mut ids = session.ids();
    for (k, d) in frames.iter().enumerate() {
        detector.process(d).unwrap();
        let id = format!("f{}", first + k);
        session.push_source(FrameSource::Caller(id.clone()));
        ids.push(id);
    }
    (detector, ids)
}

fn save(session: &mut MapSession, detector: &LoopDetector, ids: &mut Vec<String>) {
    let settings = serde_json::to_string(detector.settings()).unwrap();
    session.save(ids, settings, detector.state()).unwrap();
}

#[test]
fn a_session_holds_the_lock_until_it_is_dropped() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("held.map");
    let session = MapSession::open(&path, None, DescriptorSpec::File).unwrap();
    assert!(
        !session.is_continued() && !path.exists(),
        "opening wrote the map"
    );
    for refused in [
        MapSession::open(&path, None, DescriptorSpec::File).map(|_| ()),
        MapSession::write(&path, &one_frame_map()),
        MapSession::read(&path).map(|_| ()),
    ] {
        match refused {
            Err(MapError::Locked {
                holder,
                path: named,
            }) => {
                assert_eq!(holder, Some(std::process::id()));
                assert_eq!(named, path);
            }
            // Reading a map that does not exist yet takes no lock: it is simply missing.
            Err(MapError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {}
            other => panic!("a second user of a held map: {other:?}"),
        }
    }
    drop(session);
    MapSession::write(&path, &one_frame_map()).unwrap();
    let again = MapSession::open(&path, None, DescriptorSpec::File).unwrap();
    assert!(again.is_continued());
    assert!(matches!(
        MapSession::read(&path),
        Err(MapError::Locked { .. })
    ));
}

/// A valid map of one frame.
fn one_frame_map() -> PlaceMap {
    PlaceMap {
        spec: "file".into(),
        ids: vec!["a".into()],
        settings_json: "{}".into(),
        state: MapState {
            dimension: 2,
            frames: 1,
            first_frame: 0,
            columns: vec![1.0, 0.0],
            ..MapState::default()
        },
        sources: vec![FrameSource::Caller("a".into())],
    }
}

#[test]
fn a_bad_file_or_another_descriptor_is_a_typed_error_and_the_file_is_left() {
    let dir = tempfile::tempdir().unwrap();
    let garbage = dir.path().join("garbage.map");
    std::fs::write(&garbage, b"not a map at all").unwrap();
    assert!(matches!(
        MapSession::open(&garbage, None, DescriptorSpec::File),
        Err(MapError::BadMagic(p)) if p == garbage
    ));
    assert_eq!(std::fs::read(&garbage).unwrap(), b"not a map at all");
    // Refused, the session released its lock: the next one opens (and is refused the same way).
    assert!(MapSession::open(&garbage, None, DescriptorSpec::File).is_err());

    let path = dir.path().join("file.map");
    MapSession::write(&path, &one_frame_map()).unwrap();
    let before = std::fs::read(&path).unwrap();
    let thumb: DescriptorSpec = "thumb:8x6".parse().unwrap();
    let error = MapSession::open(&path, Some(thumb), DescriptorSpec::File).unwrap_err();
    assert!(
        matches!(&error, MapError::Incompatible { path: p, source } if *p == path
            && matches!(**source, MapError::SpecMismatch { .. })),
        "{error:?}"
    );
    let line = l1place_one_line(&error);
    assert!(
        line.contains("file.map") && line.contains("built with descriptor file"),
        "{line}"
    );
    let session = MapSession::open(&path, None, DescriptorSpec::File).unwrap();
    assert_eq!(session.spec(), DescriptorSpec::File, "the map's own spec");
    assert!(matches!(
        session.check_dimension(3),
        Err(MapError::Incompatible { .. })
    ));
    session.check_dimension(2).unwrap();
    drop(session);
    assert_eq!(
        std::fs::read(&path).unwrap(),
        before,
        "a checked map was written"
    );
}

/// `error` and its sources on one line, as the CLI prints them.
fn l1place_one_line(error: &(dyn std::error::Error + 'static)) -> String {
    let mut parts = vec![error.to_string()];
    let mut cause = error.source();
    while let Some(c) = cause {
        parts.push(c.to_string());
        cause = c.source();
    }
    parts.join(": ")
}

#[test]
fn saves_are_atomic_and_a_reopened_session_continues_what_was_saved() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("walk.map");
    let frames = walk(90);
    let mut session = MapSession::open(&path, None, DescriptorSpec::File).unwrap();
    let (mut detector, mut ids) = play(&mut session, &frames[..40], 0);
    assert!(!session.can_append(), "a new map is written whole first");
    save(&mut session, &detector, &mut ids);
    assert_eq!(ids.len(), 40, "the ids were handed back");
    // Append twice, then a save refused for an inconsistent map leaves the last one.
    for chunk in [40..55, 55..60] {
        for k in chunk {
            detector.process(&frames[k]).unwrap();
            session.push_source(FrameSource::Caller(format!("f{k}")));
            ids.push(format!("f{k}"));
        }
        assert!(session.can_append());
        let tail = detector.state_from(session.saved_columns());
        session.append(&ids, &tail).unwrap();
    }
    let saved = std::fs::read(&path).unwrap();
    let mut short = ids[..10].to_vec();
    let refused = session.save(&mut short, "{}".into(), detector.state());
    assert!(
        matches!(refused, Err(MapError::Inconsistent { .. })),
        "{refused:?}"
    );
    assert_eq!(
        std::fs::read(&path).unwrap(),
        saved,
        "a refused save touched the map"
    );
    let temporaries: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
        .collect();
    assert!(temporaries.is_empty(), "{temporaries:?}");
    assert!(session.save_seconds() > 0.0);
    drop(session);

    // Reopened: the 60 frames are there, recognised by their sources, and the rest of the walk
    // answers as one uninterrupted detector.
    let mut session = MapSession::open(&path, None, DescriptorSpec::File).unwrap();
    assert_eq!(session.frames_before(), 60);
    assert_eq!(session.holds(&FrameSource::Caller("f12".into())), Some(12));
    assert_eq!(session.holds(&FrameSource::Caller("f60".into())), None);
    let (continued, ids) = play(&mut session, &frames[60..], 60);
    let mut whole = LoopDetector::new(LoopSettings::default(), 8).unwrap();
    for d in &frames {
        whole.process(d).unwrap();
    }
    assert_eq!(continued.state(), whole.state());
    assert_eq!(ids.len(), 90);
    assert_eq!(session.sources().len(), 90);
    drop(session);
    check_loaded(&path, 60);
}

/// The map at `path` loads with `frames` frames and their caller ids as sources.
fn check_loaded(path: &Path, frames: usize) {
    let map = MapSession::read(path).unwrap();
    assert_eq!(map.state.frames, frames);
    assert_eq!(map.sources.len(), frames);
    assert_eq!(
        map.sources[frames - 1],
        FrameSource::Caller(format!("f{}", frames - 1))
    );
}
