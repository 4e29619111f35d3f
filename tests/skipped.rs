//! Frames skipped as unreadable keep their source indices: on rtabmap-corridor with query
//! frame 3 unreadable and the same 84 frames as reference, every ground-truth format (pairs
//! CSV, aligned:TOL, matrix image, poses with a radius) still scores the frames it names, so
//! Recall@1 stays near 1 in `match` and `loops`; the skipped frame is listed in the summary
//! with its index, and `keyframes` numbers its frames by source position too.

use crate::common;

use serde_json::Value;
use std::path::{Path, PathBuf};

const FRAMES: usize = 84;
const UNREADABLE: usize = 3;

/// `reference/` with the 84 corridor images and `query/` with the same, frame 3 replaced by
/// garbage (symbolic links: the data is never copied).
fn folders(corridor: &Path, dir: &Path) -> (PathBuf, PathBuf) {
    let reference = dir.join("reference");
    let query = dir.join("query");
    std::fs::create_dir_all(&reference).unwrap();
    std::fs::create_dir_all(&query).unwrap();
    for k in 1..=FRAMES {
        let name = format!("{k}.jpg");
        let source = corridor.join(&name);
        std::os::unix::fs::symlink(&source, reference.join(&name)).unwrap();
        if k - 1 == UNREADABLE {
            std::fs::write(query.join(&name), b"not a jpeg").unwrap();
        } else {
            std::os::unix::fs::symlink(&source, query.join(&name)).unwrap();
        }
    }
    (reference, query)
}

fn json(args: &[&str]) -> Value {
    let (ok, stdout, stderr) = common::l1place(args);
    assert!(ok, "{args:?} failed: {stderr}");
    serde_json::from_str(&stdout).unwrap()
}

fn assert_skipped_listed(summary: &Value, index: usize) {
    let skipped = summary["skipped"].as_array().expect("a skipped list");
    assert_eq!(skipped.len(), 1, "{skipped:?}");
    assert_eq!(skipped[0]["index"], index);
    assert!(skipped[0]["file"].as_str().unwrap().ends_with("4.jpg"));
}

#[test]
fn a_skipped_query_frame_keeps_every_ground_truth_aligned() {
    let Some(corridor) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (reference, query) = folders(&corridor, dir.path());
    let (reference, query) = (reference.to_str().unwrap(), query.to_str().unwrap());
    let d = dir.path();
    let common_args = ["--descriptor", "thumb:8x6", "--skip-unreadable", "--json"];

    // match: query k ↔ reference k.
    let pairs = d.join("pairs.csv");
    let text: String = (0..FRAMES).map(|k| format!("{k},{k}\n")).collect();
    std::fs::write(&pairs, text).unwrap();
    for gt in [pairs.to_str().unwrap(), "aligned:0"] {
        let out = d.join(format!("match-{}", gt.len()));
        let mut args = vec![
            "match",
            "--reference",
            reference,
            "--query",
            query,
            "--gt",
            gt,
        ];
        args.extend(common_args);
        args.extend(["--out", out.to_str().unwrap()]);
        let summary = json(&args);
        let r1 = summary["methods"]["l1"]["recall_at_1"].as_f64().unwrap();
        eprintln!("match --gt {gt}: R@1 {r1:.3}");
        // 83 of 84 queries decided; identical images find themselves.
        assert!(r1 >= 0.95, "match --gt {gt}: R@1 {r1}");
        assert_skipped_listed(&summary, UNREADABLE);
        let detections = std::fs::read_to_string(out.join("detections.csv")).unwrap();
        let frames: Vec<usize> = detections
            .lines()
            .skip(1)
            .map(|l| l.split(',').nth(1).unwrap().parse().unwrap())
            .collect();
        assert_eq!(frames.len(), FRAMES - 1);
        assert!(
            !frames.contains(&UNREADABLE),
            "the skipped frame has no row"
        );
        assert_eq!(
            frames.last(),
            Some(&(FRAMES - 1)),
            "later frames keep their index"
        );
    }

    // loops over reference then query: frame 84 + k revisits frame k, in four formats.
    let loop_pairs = d.join("loop_pairs.csv");
    let text: String = (0..FRAMES)
        .map(|k| format!("{},{k}\n", FRAMES + k))
        .collect();
    std::fs::write(&loop_pairs, text).unwrap();
    let poses = d.join("poses.csv");
    let text: String = (0..2 * FRAMES)
        .map(|k| format!("{},0\n", 10 * (k % FRAMES)))
        .collect();
    std::fs::write(&poses, text).unwrap();
    let matrix = d.join("truth.png");
    let n = 2 * FRAMES as u32;
    image::GrayImage::from_fn(n, n, |x, y| {
        image::Luma([if y as usize == x as usize + FRAMES {
            255
        } else {
            0
        }])
    })
    .save(&matrix)
    .unwrap();
    for (gt, radius) in [
        (loop_pairs.to_str().unwrap(), None),
        ("aligned:0", None),
        (matrix.to_str().unwrap(), None),
        (poses.to_str().unwrap(), Some("1")),
    ] {
        let out = d.join(format!("loops-{}", gt.len()));
        // `--slack max`: the frame-level ranking, where an identical frame finds itself (the
        // default place-level ranking names the centre of the best place, which on a replay
        // can be the frame beside it, wrong under this frame-exact ground truth).
        let mut args = vec!["loops", reference, query, "--gt", gt, "--method", "nn"];
        args.extend(["--slack", "max"]);
        if let Some(r) = radius {
            args.extend(["--radius", r]);
        }
        args.extend(common_args);
        args.extend(["--out", out.to_str().unwrap()]);
        let summary = json(&args);
        let r1 = summary["methods"]["nn"]["recall_at_1"].as_f64().unwrap();
        eprintln!("loops --gt {gt}: R@1 {r1:.3}");
        assert!(r1 >= 0.95, "loops --gt {gt}: R@1 {r1}");
        assert_skipped_listed(&summary, FRAMES + UNREADABLE);
    }
}

#[test]
fn keyframes_number_frames_by_source_position() {
    let Some(corridor) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (_, query) = folders(&corridor, dir.path());
    let out = dir.path().join("kf");
    let summary = json(&[
        "keyframes",
        query.to_str().unwrap(),
        "--descriptor",
        "thumb:8x6",
        "--skip-unreadable",
        "--gt",
        "aligned:0",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_skipped_listed(&summary, UNREADABLE);
    assert_eq!(summary["frames"], FRAMES - 1);
    let csv = std::fs::read_to_string(out.join("keyframes.csv")).unwrap();
    let frames: Vec<usize> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    assert!(!frames.contains(&UNREADABLE));
    assert_eq!(frames.last(), Some(&(FRAMES - 1)));
}
