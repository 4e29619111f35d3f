//! `l1place match --regions DXxDY`: region window matching on gardens-point (the other side of
//! the path) lifts single-image recall far above the holistic descriptor for both methods,
//! the sequence stage on top of it recognises the route, and bad combinations are one-line
//! errors (decision 24-region-window-match).

use crate::common;
use common::{gardens_point_match as gardens, recall_at_1 as r1};
use l1place::tasks::loop_closure::MATCH_SEQUENCE;

#[test]
fn regions_lift_single_image_recall_on_gardens_point() {
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let holistic = gardens(
        &root,
        &dir.path().join("one"),
        &["--sequence", "1", "--method", "both", "--fuse", "none"],
    );
    let regions = [
        "--descriptor",
        "hog:160x88",
        "--regions",
        "7x1",
        "--evidence",
        "positive",
    ];
    let mut single = vec!["--sequence", "1", "--method", "both"];
    single.extend(regions);
    let windowed = gardens(&root, &dir.path().join("regions"), &single);
    assert_eq!(windowed["parameters"]["regions"]["window"], "7x1");
    assert_eq!(windowed["parameters"]["regions"]["atoms"], "regions");
    // Measured: nn 0.850 and l1 0.850 against one holistic atom's 0.455 and 0.495.
    assert!(r1(&windowed, "nn") >= 0.80, "{}", windowed["methods"]["nn"]);
    assert!(r1(&windowed, "nn") > r1(&holistic, "nn") + 0.3);
    assert!(r1(&windowed, "l1") >= 0.80, "{}", windowed["methods"]["l1"]);
    assert!(r1(&windowed, "l1") > r1(&holistic, "l1") + 0.3);
    let mut auto = vec!["--method", "l1"];
    auto.extend(regions);
    let route = gardens(&root, &dir.path().join("auto"), &auto);
    assert_eq!(
        route["parameters"]["sequence"], MATCH_SEQUENCE,
        "the queries are a route"
    );
    // Measured 1.000 (one atom per place: 0.910).
    assert!(r1(&route, "l1") >= 0.97, "{}", route["methods"]["l1"]);
    // CoHOG's weights (grey-level entropy of each query region) run and stay near the
    // uniform mean: measured l1 0.840, nn 0.850 (decision 24-region-window-match, round 6).
    single.extend(["--region-weights", "entropy"]);
    let weighted = gardens(&root, &dir.path().join("entropy"), &single);
    let weighting = &weighted["parameters"]["regions"]["weighting"];
    assert_eq!(weighting["weights"], "entropy", "{weighting}");
    assert!(r1(&weighted, "l1") >= 0.78, "{}", weighted["methods"]["l1"]);
    assert!(r1(&weighted, "nn") >= 0.80, "{}", weighted["methods"]["nn"]);
}

#[test]
fn regions_refuse_what_they_cannot_read() {
    let synthetic = ["match", "--reference", "synthetic", "--query", "synthetic"];
    let fails = |extra: &[&str], needle: &str| common::assert_refused(&synthetic, extra, needle);
    let (ok, _, stderr) = common::l1place(&[&synthetic[..], &["--regions", "7"]].concat());
    assert!(!ok && stderr.contains("expected DXxDY"), "{stderr}");
    fails(
        &["--regions", "2x0", "--descriptor", "gist"],
        "needs a hog:WxH descriptor",
    );
    fails(
        &["--regions", "2x0", "--atoms", "crops:3x1@0.8"],
        "leave --atoms at one",
    );
    fails(
        &["--regions", "2x0", "--region-candidates", "0"],
        "at least 1",
    );
    fails(&["--regions", "2x0"], "needs image files");
    fails(
        &["--regions", "2x0", "--region-keep", "0"],
        "a fraction in (0, 1]",
    );
}
