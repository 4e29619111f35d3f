//! The loop detector over a map held outside it (`LoopDetector::process_on`, the hook a map on
//! a cluster's workers uses): the same records and the same columns as over its own map, and
//! typed refusals of what an outside map cannot do.

use crate::common::loops::{refused_setting, untimed, world};
use l1place::engine::{Dictionary, Normalization};
use l1place::tasks::loop_closure::{LoopDetector, LoopSettings, Method};

#[test]
fn an_outside_map_gives_the_records_and_columns_of_the_detectors_own() {
    let frames = world();
    let n = frames[0].len();
    for method in [Method::L1, Method::Nn] {
        let settings = LoopSettings {
            method,
            ..LoopSettings::default()
        };
        let mut own = LoopDetector::new(settings.clone(), n).unwrap();
        let mut outside = LoopDetector::new(settings, n).unwrap();
        let mut map = Dictionary::new(n, Normalization::Require);
        let mut accepted = 0;
        for d in &frames {
            let a = untimed(own.process(d).unwrap());
            let b = untimed(outside.process_on(&mut map, d).unwrap());
            accepted += usize::from(a.accepted);
            assert_eq!(a, b, "frame {}", a.frame);
        }
        assert!(
            accepted > 0,
            "the synthetic world's revisits give loops ({method:?})"
        );
        assert!(outside.map_is_outside() && outside.dictionary().is_empty());
        assert_eq!(map.as_slice(), own.dictionary().as_slice());
        assert_eq!(outside.cosines(), own.cosines());
    }
}

#[test]
fn what_an_outside_map_cannot_do_is_refused_by_name() {
    let frames = world();
    let n = frames[0].len();
    let centred = LoopSettings {
        center: true,
        ..LoopSettings::default()
    };
    let mut detector = LoopDetector::new(centred, n).unwrap();
    let mut map = Dictionary::new(n, Normalization::Require);
    let error = detector.process_on(&mut map, &frames[0]).unwrap_err();
    assert_eq!(refused_setting(error), "center");
    assert_eq!(detector.frames(), 0);

    let mut detector = LoopDetector::new(LoopSettings::default(), n).unwrap();
    let mut map = Dictionary::new(n, Normalization::Require);
    for d in &frames[..40] {
        detector.process_on(&mut map, d).unwrap();
    }
    assert!(map.cols() > 0);
    let frames_before = detector.frames();
    assert_eq!(
        refused_setting(detector.process(&frames[40]).unwrap_err()),
        "map"
    );
    assert_eq!(
        refused_setting(detector.locate(&frames[40]).unwrap_err()),
        "map"
    );
    let batch = detector.process_batch(&frames[40..42], |_| {});
    assert_eq!(refused_setting(batch.unwrap_err()), "map");
    // A column the detector did not put there, and a map of another length.
    map.push(&frames[0]).unwrap();
    let error = detector.process_on(&mut map, &frames[40]).unwrap_err();
    assert_eq!(refused_setting(error), "map");
    let mut other = Dictionary::new(n + 1, Normalization::Require);
    let error = detector.process_on(&mut other, &frames[40]).unwrap_err();
    assert_eq!(refused_setting(error), "map");
    assert_eq!(detector.frames(), frames_before);

    // A detector whose own map holds columns cannot move to an outside one.
    let mut own = LoopDetector::new(LoopSettings::default(), n).unwrap();
    for d in &frames[..40] {
        own.process(d).unwrap();
    }
    let mut empty = Dictionary::new(n, Normalization::Require);
    let error = own.process_on(&mut empty, &frames[40]).unwrap_err();
    assert_eq!(refused_setting(error), "map");
}
