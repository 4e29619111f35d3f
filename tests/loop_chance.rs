//! The line's share read above chance (`LoopSettings::chance_width`): it never moves a
//! hypothesis and never raises a τ limit, it refuses every loop on a map no larger than the
//! line's width, it fades as the map grows, a map saved before the setting existed keeps
//! reading the share as is, and a bad width is a typed error (a one-line error in the CLI).

use crate::common;
use crate::common::loops::{run, world};

use l1place::tasks::loop_closure::{LoopDetector, LoopError, LoopRecord, LoopSettings};

fn with_width(width: f64) -> LoopSettings {
    LoopSettings {
        chance_width: width,
        ..LoopSettings::default()
    }
}

#[test]
fn reading_above_chance_keeps_every_hypothesis_and_never_raises_a_limit() {
    let frames = world();
    let plain = run(&frames, with_width(0.0));
    for width in [1.0, 3.0, 8.0] {
        let above = run(&frames, with_width(width));
        for (a, b) in plain.iter().zip(&above) {
            assert_eq!(a.hypothesis, b.hypothesis, "frame {}", a.frame);
            assert_eq!(a.candidates, b.candidates, "frame {}", a.frame);
            if let Some(limit) = b.tau_limit {
                let before = a.tau_limit.expect("a limit above chance had one before");
                assert!(
                    limit <= before + 1e-12,
                    "frame {}: {limit} > {before}",
                    a.frame
                );
            }
            assert!(
                !b.accepted || a.accepted,
                "frame {} accepted only above chance",
                a.frame
            );
        }
        let accepted = |r: &[LoopRecord]| r.iter().filter(|r| r.accepted).count();
        assert!(accepted(&above) <= accepted(&plain), "width {width}");
    }
}

#[test]
fn a_map_no_wider_than_the_line_supports_no_loop_and_a_large_one_barely_moves() {
    let frames = world();
    let plain = run(&frames, with_width(0.0));
    // A width beyond any map of the run: chance is the whole map, nothing is accepted.
    let wide = run(&frames, with_width(frames.len() as f64));
    assert!(wide.iter().all(|r| !r.accepted));
    // On a map of m frames a frame's own limit falls by w/m of its distance to 1: little
    // on a large map.
    let above = run(&frames, with_width(1.0));
    let late: Vec<f64> = (plain.iter().zip(&above))
        .filter(|(_, b)| b.dictionary_size >= 200)
        .filter_map(|(a, b)| Some(a.tau_limit? - b.tau_limit?))
        .collect();
    assert!(!late.is_empty());
    let close = late.iter().filter(|d| **d <= 0.01).count();
    assert!(
        close * 10 >= late.len() * 9,
        "{close} of {} within 0.01",
        late.len()
    );
}

#[test]
fn a_bad_chance_width_is_a_typed_error_and_a_one_line_cli_error() {
    for width in [-1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            LoopDetector::new(with_width(width), 4),
            Err(LoopError::InvalidSetting {
                name: "chance_width",
                ..
            })
        ));
    }
    let out = std::env::temp_dir().join("l1place-chance-width-bad");
    let (ok, _, stderr) = common::l1place(&[
        "loops",
        "synthetic",
        "--chance-width=-1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok);
    common::assert_one_line_error(&stderr, "chance_width");
}

#[test]
fn settings_saved_before_the_chance_width_existed_read_the_share_as_is() {
    let mut saved = serde_json::to_value(LoopSettings::default()).unwrap();
    saved.as_object_mut().unwrap().remove("chance_width");
    let old = LoopSettings::from_json(&saved.to_string()).unwrap();
    assert_eq!(old.chance_width, 0.0);
    let new = serde_json::to_string(&LoopSettings::default()).unwrap();
    assert_eq!(
        LoopSettings::from_json(&new).unwrap(),
        LoopSettings::default()
    );
}
