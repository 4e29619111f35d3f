//! `match`'s descriptor (decision 24-match-descriptor): the default stays hog:64x48, and the
//! HOG pooled across only (`hog:64x48:shift1x0`) lifts gardens-point's single-image recall for
//! both methods, ℓ1 above nn, where the square pooling `shift1` hardly moved it.

use crate::common;
use common::recall_at_1 as r1;
use std::path::Path;

/// `match --json --sequence 1 --method both` on gardens-point with `extra`, its summary.
fn single_image(root: &Path, out: &Path, extra: &[&str]) -> serde_json::Value {
    let mut args = vec!["--sequence", "1", "--method", "both"];
    args.extend(extra);
    common::gardens_point_match(root, out, &args)
}

#[test]
fn pooling_across_lifts_single_image_recall_on_gardens_point() {
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let plain = single_image(&root, &dir.path().join("plain"), &["--fuse", "none"]);
    assert_eq!(plain["parameters"]["descriptor"], "hog:64x48");
    let across = ["--descriptor", "HOG:64x48:shift1x0"];
    let pooled = single_image(&root, &dir.path().join("across"), &across);
    assert_eq!(pooled["parameters"]["descriptor"], "hog:64x48:shift1x0");
    // Measured: l1 0.605, nn 0.510 against hog:64x48's 0.495 and 0.455.
    assert!(r1(&pooled, "l1") >= 0.56, "{}", pooled["methods"]["l1"]);
    assert!(r1(&pooled, "l1") > r1(&plain, "l1") + 0.05);
    assert!(r1(&pooled, "l1") > r1(&pooled, "nn") + 0.03);
    assert!(r1(&pooled, "nn") > r1(&plain, "nn"));
}

#[test]
fn bad_hog_modifiers_are_refused_naming_the_spec() {
    for bad in [
        "hog:64x48:shift0x0",
        "hog:64x48:shift1x4",
        "hog:64x48:patch4",
    ] {
        let (ok, _, stderr) = common::l1place(&[
            "match",
            "--reference",
            "synthetic",
            "--query",
            "synthetic",
            "--descriptor",
            bad,
        ]);
        assert!(!ok, "{bad} accepted");
        // clap's own error: one line naming the value, then its pointer to --help.
        let first = stderr.lines().next().unwrap_or_default();
        assert!(
            first.starts_with("error:") && first.contains(bad),
            "{stderr}"
        );
        assert!(first.contains("invalid descriptor spec"), "{stderr}");
    }
}
