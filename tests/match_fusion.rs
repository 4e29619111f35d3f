//! `l1place match --fuse`: the whole-frame code and the region window match of the same places,
//! chosen per query set or fused per query (decision 24-match-fusion). On gardens-point (the
//! other side of the path) the route test trusts the regions, on Nordland's fixed camera the
//! whole frame; bad combinations are one-line errors. `match`'s default (`--fuse auto`) is the
//! margin test's select wherever it can run (decision 24-match-select-default).

use crate::common;
use common::{gardens_point_match as gardens, recall_at_1 as r1};
use l1place::tasks::loop_closure::MATCH_SEQUENCE;

#[test]
fn fusion_refuses_what_it_cannot_read() {
    let synthetic = ["match", "--reference", "synthetic", "--query", "synthetic"];
    let fails = |extra: &[&str], needle: &str| common::assert_refused(&synthetic, extra, needle);
    fails(&["--fuse", "select"], "--fuse needs image files");
    fails(
        &["--fuse", "sum", "--atoms", "crops:3x1@0.8"],
        "leave --atoms at one",
    );
    fails(
        &["--fuse", "prior", "--fuse-weight", "-1"],
        "--fuse-weight -1",
    );
    fails(
        &["--fuse", "select", "--region-descriptor", "gist"],
        "needs a hog:WxH descriptor",
    );
    fails(
        &["--fuse", "select", "--map", "m.l1map"],
        "--map is not supported",
    );
    let (ok, _, stderr) = common::l1place(&[&synthetic[..], &["--fuse", "blend"]].concat());
    assert!(!ok && stderr.contains("invalid value 'blend'"), "{stderr}");
}

#[test]
fn on_gardens_point_the_route_test_trusts_the_regions_and_the_prior_lifts_l1_over_nn() {
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let prior = [
        "--fuse",
        "prior",
        "--fuse-weight",
        "0.25",
        "--fuse-norm",
        "top",
    ];
    let mut single = vec!["--sequence", "1", "--method", "both"];
    single.extend(prior);
    let fused = gardens(&root, &dir.path().join("single"), &single);
    let fusion = &fused["parameters"]["fusion"];
    assert_eq!(fusion["choice"]["chosen"], "regions", "{fusion}");
    assert!(fusion["choice"]["regions"].as_f64() > fusion["choice"]["whole"].as_f64());
    // Measured l1 0.815, nn 0.690; one whole-frame atom: 0.495 / 0.455.
    assert!(r1(&fused, "l1") >= 0.75, "{}", fused["methods"]["l1"]);
    assert!(
        r1(&fused, "l1") > r1(&fused, "nn") + 0.05,
        "{}",
        fused["methods"]
    );
    let mut auto = vec!["--method", "l1"];
    auto.extend(prior);
    let route = gardens(&root, &dir.path().join("auto"), &auto);
    assert_eq!(
        route["parameters"]["sequence"], MATCH_SEQUENCE,
        "the queries are a route"
    );
    // Measured 1.000 (one atom per place: 0.910).
    assert!(r1(&route, "l1") >= 0.97, "{}", route["methods"]["l1"]);
}

/// `l1place match --json` of Nordland's first `frames` frames of each season (summer reference,
/// winter query, `aligned:2`) with `extra`.
fn nordland_match(
    root: &std::path::Path,
    dir: &std::path::Path,
    extra: &[&str],
) -> serde_json::Value {
    let list = |season: &str| {
        let mut names: Vec<_> = std::fs::read_dir(root.join(season))
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|x| x == "png"))
            .collect();
        names.sort();
        names.truncate(150);
        let file = dir.join(format!("{season}.txt"));
        let text: Vec<String> = names.iter().map(|p| p.display().to_string()).collect();
        std::fs::write(&file, text.join("\n") + "\n").unwrap();
        file.display().to_string()
    };
    let (reference, query) = (list("summer"), list("winter"));
    let out = dir.join(format!("out{}", extra.len()));
    let mut args = vec![
        "match",
        "--reference",
        &reference,
        "--query",
        &query,
        "--gt",
        "aligned:2",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let (ok, stdout, stderr) = common::l1place(&args);
    assert!(ok, "{stderr}");
    serde_json::from_str(&stdout).unwrap()
}

#[test]
fn on_a_fixed_camera_select_trusts_the_whole_frame_and_answers_as_today() {
    let Some(root) = common::dataset("nordland") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let single = ["--sequence", "1", "--method", "both"];
    let today = nordland_match(&root, dir.path(), &single);
    let select = nordland_match(
        &root,
        dir.path(),
        &[&single[..], &["--fuse", "select"]].concat(),
    );
    let choice = &select["parameters"]["fusion"]["choice"];
    assert_eq!(choice["chosen"], "whole", "{choice}");
    for method in ["l1", "nn"] {
        let (a, b) = (&today["methods"][method], &select["methods"][method]);
        assert_eq!(r1(&today, method), r1(&select, method), "{a} {b}");
        assert_eq!(a["accepted"], b["accepted"], "{a} {b}");
    }
}

#[test]
fn the_default_chooses_per_query_set_and_a_named_descriptor_keeps_the_whole_frame() {
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let single = ["--sequence", "1", "--method", "both"];
    let default = gardens(&root, &dir.path().join("default"), &single);
    let fusion = &default["parameters"]["fusion"];
    assert_eq!(fusion["settings"]["form"], "select", "{fusion}");
    assert_eq!(fusion["settings"]["test"], "margin", "{fusion}");
    assert_eq!(fusion["choice"]["chosen"], "regions", "{fusion}");
    let whole = gardens(
        &root,
        &dir.path().join("whole"),
        &[&single[..], &["--fuse", "none"]].concat(),
    );
    assert!(whole["parameters"].get("fusion").is_none(), "{whole}");
    // Measured: the default 0.850 for both methods, the whole frame alone 0.495 / 0.455.
    for method in ["l1", "nn"] {
        assert!(r1(&default, method) >= 0.80, "{}", default["methods"]);
        assert!(r1(&default, method) > r1(&whole, method) + 0.25);
    }
    assert!(
        r1(&default, "l1") >= r1(&default, "nn"),
        "{}",
        default["methods"]
    );
    let named = gardens(
        &root,
        &dir.path().join("named"),
        &[&single[..], &["--descriptor", "hog:64x48"]].concat(),
    );
    assert!(named["parameters"].get("fusion").is_none(), "{named}");
    for method in ["l1", "nn"] {
        assert_eq!(r1(&named, method), r1(&whole, method));
    }
    for output in [
        "pr.csv",
        "pr.png",
        "sparsity.png",
        "timing.png",
        "detections.csv",
    ] {
        assert!(
            dir.path().join("default").join(output).is_file(),
            "{output}"
        );
    }
}

#[test]
fn auto_keeps_the_whole_frame_where_an_option_or_the_source_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("synthetic");
    let (ok, stdout, stderr) = common::l1place(&[
        "match",
        "--reference",
        "synthetic",
        "--query",
        "synthetic",
        "--json",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(
        summary["parameters"].get("fusion").is_none(),
        "a feature source"
    );
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    let single = ["--sequence", "1"];
    let map = dir.path().join("places.l1map");
    let map_flag = ["--map", map.to_str().unwrap()];
    for flag in [
        &["--score", "coefficient"][..],
        &["--consistent", "true"],
        &map_flag,
    ] {
        let name = flag[0].trim_start_matches('-');
        let run = gardens(&root, &dir.path().join(name), &[&single[..], flag].concat());
        assert!(run["parameters"].get("fusion").is_none(), "{flag:?}");
    }
    assert!(map.is_file(), "the whole-frame pipeline saved its map");
    let (reference, query) = (root.join("reference"), root.join("query"));
    let base = [
        "match",
        "--reference",
        reference.to_str().unwrap(),
        "--query",
        query.to_str().unwrap(),
    ];
    let explicit = [&base[..], &["--fuse", "select"]].concat();
    common::assert_refused(&explicit, &["--score", "coefficient"], "--score");
    // A bad value of the region match is refused, not a reason to run something else.
    common::assert_refused(&base, &["--region-candidates", "0"], "--region-candidates");
}
