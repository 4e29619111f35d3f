//! The binary: the demo runs and writes its summary, `solve`/`describe` work end to end, and
//! every bad input ends with one line on stderr naming the problem and a non-zero exit code.

use crate::common;

use l1place::datasets::matrix::{read_matrix, Orientation};
use l1place::tasks::loop_closure::{MATCH_SEQUENCE, MATCH_SEQUENCE_TRAILING};
use std::path::Path;
use std::process::{Command, Output};

fn l1place(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_l1place"))
        .args(args)
        .output()
        .expect("the binary runs")
}

/// Asserts a clean failure: non-zero exit, no panic, one error line containing `needle`.
fn fails_with(args: &[&str], needle: &str) {
    let out = l1place(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    // clap adds its usage hint under its own one-line error; that is still one error line.
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| {
            !l.trim().is_empty()
                && !l.starts_with("For more information")
                && !l.starts_with("Usage:")
        })
        .collect();
    assert!(
        lines.iter().any(|l| l.contains(needle)),
        "{args:?}: expected {needle:?} in {stderr}"
    );
    assert_eq!(lines.len(), 1, "{args:?}: more than one line: {stderr}");
}

fn write_npy_f64(path: &Path, rows: usize, cols: usize, data: &[f64]) {
    let matrix = l1place::datasets::FeatureMatrix {
        rows,
        cols,
        data: data.to_vec(),
    };
    l1place::datasets::write_npy(
        path,
        &matrix,
        l1place::datasets::Orientation::ColumnPerFrame,
    )
    .unwrap();
}

#[test]
fn demo_runs_and_writes_a_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = l1place(&["demo", "--out", dir.path().to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let summary = std::fs::read_to_string(dir.path().join("loops/summary.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&summary).unwrap();
    for key in ["l1", "nn"] {
        for field in [
            "frames_with_loop",
            "precision",
            "recall",
            "recall_at_100_precision",
            "average_precision",
            "recall_at_1",
            "ms_per_frame",
        ] {
            assert!(
                json["methods"][key][field].is_number(),
                "methods.{key}.{field} missing in {summary}"
            );
        }
    }
    assert!(
        json["methods"]["l1"]["average_precision"].as_f64().unwrap()
            > json["methods"]["nn"]["average_precision"].as_f64().unwrap()
    );
    for file in [
        "pr.png",
        "pr.csv",
        "detections.csv",
        "sparsity.png",
        "trajectory.png",
        "timing.png",
    ] {
        assert!(
            dir.path().join("loops").join(file).is_file(),
            "{file} missing"
        );
    }
}

#[test]
fn solve_reports_both_solvers_and_their_difference() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("A.npy"), dir.path().join("B.npy"));
    let data: Vec<f64> = (0..6 * 10).map(|k| ((k * 37) % 11) as f64 - 5.0).collect();
    write_npy_f64(&a, 6, 10, &data);
    write_npy_f64(&b, 6, 1, &data[6..12]);
    let out = l1place(&[
        "solve",
        "--dict",
        a.to_str().unwrap(),
        "--obs",
        b.to_str().unwrap(),
        "--solver",
        "both",
        "--json",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let report = &json["reports"][0];
    assert_eq!(report["results"][0]["argmax_x"], 1, "b is column 1");
    assert!(report["difference"]["relative_objective"].as_f64().unwrap() < 1e-7);
}

#[test]
fn solve_bad_input_is_one_line_and_non_zero() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b, short) = (
        dir.path().join("A.npy"),
        dir.path().join("B.npy"),
        dir.path().join("S.npy"),
    );
    write_npy_f64(&a, 3, 2, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    write_npy_f64(&b, 3, 1, &[1.0, 1.0, 0.0]);
    write_npy_f64(&short, 2, 1, &[1.0, 1.0]);
    let zero = dir.path().join("Z.npy");
    write_npy_f64(&zero, 3, 2, &[1.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let nan = dir.path().join("nan.csv");
    std::fs::write(&nan, "1,0\nNaN,1\n0,0\n").unwrap();
    let garbage = dir.path().join("garbage.npy");
    std::fs::write(&garbage, b"\x93NUMPY\x01\x00garbage").unwrap();
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    fails_with(
        &["solve", "--dict", a, "--obs", b, "--lambda", "0"],
        "lambda must be finite and > 0",
    );
    fails_with(
        &["solve", "--dict", a, "--obs", b, "--lambda", "-1"],
        "lambda",
    );
    fails_with(
        &[
            "solve",
            "--dict",
            a,
            "--obs",
            b,
            "--problem",
            "bpdn",
            "--epsilon",
            "-0.5",
        ],
        "epsilon",
    );
    fails_with(
        &["solve", "--dict", a, "--obs", short.to_str().unwrap()],
        "rows",
    );
    fails_with(
        &["solve", "--dict", zero.to_str().unwrap(), "--obs", b],
        "zero norm",
    );
    fails_with(
        &["solve", "--dict", nan.to_str().unwrap(), "--obs", b],
        "non-finite",
    );
    fails_with(
        &["solve", "--dict", garbage.to_str().unwrap(), "--obs", b],
        "garbage.npy",
    );
    fails_with(
        &["solve", "--dict", "/nonexistent/A.npy", "--obs", b],
        "/nonexistent/A.npy",
    );
    fails_with(
        &[
            "solve",
            "--dict",
            a,
            "--obs",
            b,
            "--problem",
            "bp",
            "--solver",
            "homotopy",
        ],
        "basis pursuit",
    );
}

#[test]
fn loops_bad_input_is_one_line_and_non_zero() {
    let dir = tempfile::tempdir().unwrap();
    let empty = dir.path().join("empty");
    std::fs::create_dir(&empty).unwrap();
    let empty = empty.to_str().unwrap();
    fails_with(
        &["loops", "synthetic", "--tau", "1.5"],
        "tau must be in [0, 1]",
    );
    fails_with(
        &["loops", "synthetic", "--window", "100000"],
        "--window 100000",
    );
    fails_with(&["loops", empty], "empty");
    // A map in a folder that does not exist: the folder is named, not the lock file.
    let nowhere = dir.path().join("nodir").join("x.map");
    let folder = format!(
        "the folder {} does not exist",
        dir.path().join("nodir").display()
    );
    fails_with(
        &["loops", "synthetic", "--map", nowhere.to_str().unwrap()],
        &folder,
    );
    fails_with(
        &["keyframes", "synthetic", "--map", nowhere.to_str().unwrap()],
        &folder,
    );
    fails_with(
        &["match", "--reference", empty, "--query", "synthetic"],
        "empty",
    );
    fails_with(
        &["loops", "synthetic", "--descriptor", "hog:abc"],
        "hog:abc",
    );
    let pairs = dir.path().join("pairs.csv");
    std::fs::write(&pairs, "3,1\n9999,2\n").unwrap();
    fails_with(
        &["loops", "synthetic", "--gt", pairs.to_str().unwrap()],
        "line 2",
    );
    let Some(rtabmap) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let gt = rtabmap.join("ground_truth.bmp");
    let first = rtabmap.join("1.jpg");
    let list = dir.path().join("list.txt");
    std::fs::write(&list, format!("{}\n{}\n", first.display(), first.display())).unwrap();
    fails_with(
        &[
            "loops",
            list.to_str().unwrap(),
            "--gt",
            gt.to_str().unwrap(),
            "--window",
            "0",
        ],
        "84",
    );
    let corrupt = dir.path().join("corrupt");
    std::fs::create_dir(&corrupt).unwrap();
    std::fs::copy(&first, corrupt.join("1.jpg")).unwrap();
    std::fs::write(corrupt.join("2.jpg"), b"not a jpeg at all").unwrap();
    fails_with(
        &["loops", corrupt.to_str().unwrap(), "--window", "0"],
        "2.jpg",
    );
    // One reference frame: every query would match it.
    let one = first.to_str().unwrap();
    let query = rtabmap.to_str().unwrap();
    fails_with(
        &["match", "--reference", one, "--query", query],
        "holds one frame",
    );
}

#[test]
fn match_saves_its_reference_map_and_answers_the_same_from_it() {
    let dir = tempfile::tempdir().unwrap();
    let (reference, query) = (dir.path().join("ref.npy"), dir.path().join("query.npy"));
    let mut gen = common::problems::Problems::new(3);
    let walk = gen.sphere_walk(12, 60, 0.3);
    let matrix = l1place::datasets::FeatureMatrix {
        rows: 12,
        cols: 60,
        data: walk.clone(),
    };
    l1place::datasets::write_npy(
        &reference,
        &matrix,
        l1place::datasets::Orientation::RowPerFrame,
    )
    .unwrap();
    let noisy: Vec<f64> = walk.iter().map(|v| v + 0.02 * gen.normal()).collect();
    let matrix = l1place::datasets::FeatureMatrix {
        rows: 12,
        cols: 60,
        data: noisy,
    };
    l1place::datasets::write_npy(&query, &matrix, l1place::datasets::Orientation::RowPerFrame)
        .unwrap();
    let map = dir.path().join("ref.map");
    let (r, q, m) = (
        reference.to_str().unwrap(),
        query.to_str().unwrap(),
        map.to_str().unwrap(),
    );
    let hypotheses = |out: &str| -> Vec<String> {
        let text = std::fs::read_to_string(Path::new(out).join("detections.csv")).unwrap();
        text.lines()
            .skip(1)
            .map(|l| l.split(',').nth(3).unwrap().to_string())
            .collect()
    };
    let first = dir.path().join("first");
    let second = dir.path().join("second");
    let out = l1place(&[
        "match",
        "--reference",
        r,
        "--query",
        q,
        "--descriptor",
        "file",
        "--map",
        m,
        "--out",
        first.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(map.is_file());
    let out = l1place(&[
        "match",
        "--query",
        q,
        "--descriptor",
        "file",
        "--map",
        m,
        "--out",
        second.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        hypotheses(first.to_str().unwrap()),
        hypotheses(second.to_str().unwrap())
    );
    let before = std::fs::read(&map).unwrap();
    fails_with(
        &[
            "match",
            "--query",
            q,
            "--descriptor",
            "thumb:8x6",
            "--map",
            m,
        ],
        "built with descriptor file",
    );
    assert_eq!(
        std::fs::read(&map).unwrap(),
        before,
        "a refused map is left untouched"
    );
}

/// `l1place match … --json` run into `out`; the summary.
fn match_summary(
    reference: &str,
    query: &str,
    gt: &Path,
    out: &Path,
    extra: &[&str],
) -> serde_json::Value {
    let mut args = vec![
        "match",
        "--reference",
        reference,
        "--query",
        query,
        "--gt",
        gt.to_str().unwrap(),
        "--json",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    let run = l1place(&args);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_slice(&run.stdout).unwrap()
}

/// A seeded permutation of 0..n (xorshift Fisher–Yates): new position p holds old item perm[p].
fn permutation(n: usize, seed: u64) -> Vec<usize> {
    let mut state = seed.max(1);
    let mut perm: Vec<usize> = (0..n).collect();
    for i in (1..n).rev() {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        perm.swap(i, (state % (i as u64 + 1)) as usize);
    }
    perm
}

/// Writes `query,reference` pairs: the query at new position p matches the references within
/// `tolerance` of its old index perm[p].
fn write_shifted_pairs(path: &Path, perm: &[usize], references: usize, tolerance: usize) {
    let mut text = String::new();
    for (p, &old) in perm.iter().enumerate() {
        for r in old.saturating_sub(tolerance)..=(old + tolerance).min(references - 1) {
            text.push_str(&format!("{p},{r}\n"));
        }
    }
    std::fs::write(path, text).unwrap();
}

/// Asserts auto judged the shuffled set single image (no worse than --sequence 1 by 0.02) and
/// the ordered one a route (K = `on_route`).
fn assert_auto_tells_shuffled_from_ordered(
    ordered: &serde_json::Value,
    shuffled: &serde_json::Value,
    single: &serde_json::Value,
    on_route: usize,
) {
    let params = &ordered["parameters"];
    assert_eq!(params["sequence_rule"], "auto", "{params}");
    assert_eq!(params["route"]["route"], true, "{params}");
    assert_eq!(params["sequence"], on_route, "{params}");
    let params = &shuffled["parameters"];
    assert_eq!(params["sequence_rule"], "auto", "{params}");
    assert_eq!(params["route"]["route"], false, "{params}");
    assert_eq!(params["sequence"], 1, "{params}");
    let auto = shuffled["methods"]["l1"]["recall_at_1"].as_f64().unwrap();
    let one = single["methods"]["l1"]["recall_at_1"].as_f64().unwrap();
    assert!(
        auto >= one - 0.02,
        "auto R@1 {auto} against single image {one}"
    );
    assert_eq!(single["parameters"]["sequence_rule"], "fixed");
    assert!(single["parameters"].get("route").is_none());
}

#[test]
fn match_auto_sums_a_route_and_judges_shuffled_queries_single_image() {
    // A walk on the sphere as the reference, a noisy copy as the queries, in order and shuffled.
    let dir = tempfile::tempdir().unwrap();
    let (n, m) = (32, 150);
    let mut gen = common::problems::Problems::new(23);
    let walk = gen.sphere_walk(n, m, 0.3);
    let noisy: Vec<f64> = walk.iter().map(|v| v + 0.05 * gen.normal()).collect();
    let perm = permutation(m, 5);
    let shuffled: Vec<f64> = perm
        .iter()
        .flat_map(|&k| noisy[k * n..(k + 1) * n].to_vec())
        .collect();
    let path = |name: &str| dir.path().join(name);
    let write = |name: &str, data: &[f64]| {
        let matrix = l1place::datasets::FeatureMatrix {
            rows: n,
            cols: m,
            data: data.to_vec(),
        };
        let orientation = l1place::datasets::Orientation::RowPerFrame;
        l1place::datasets::write_npy(&path(name), &matrix, orientation).unwrap();
    };
    write("ref.npy", &walk);
    write("ordered.npy", &noisy);
    write("shuffled.npy", &shuffled);
    let identity: Vec<usize> = (0..m).collect();
    write_shifted_pairs(&path("ordered.csv"), &identity, m, 2);
    write_shifted_pairs(&path("shuffled.csv"), &perm, m, 2);
    let r = path("ref.npy");
    let run = |query: &str, gt: &str, extra: &[&str]| {
        let q = path(query);
        let out = path(&format!("{query}{}", extra.len()));
        match_summary(
            r.to_str().unwrap(),
            q.to_str().unwrap(),
            &path(gt),
            &out,
            extra,
        )
    };
    let ordered = run("ordered.npy", "ordered.csv", &[]);
    let auto = run("shuffled.npy", "shuffled.csv", &["--sequence", "auto"]);
    let single = run("shuffled.npy", "shuffled.csv", &["--sequence", "1"]);
    // Descriptor files go to the whole-frame detector, whose line trails the query.
    assert_auto_tells_shuffled_from_ordered(&ordered, &auto, &single, MATCH_SEQUENCE_TRAILING);
}

#[test]
fn match_auto_on_gardens_point_in_order_and_shuffled() {
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let queries = dir.path().join("query");
    std::fs::create_dir(&queries).unwrap();
    let mut names: Vec<_> = std::fs::read_dir(root.join("query"))
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    let perm = permutation(names.len(), 23);
    for (p, &old) in perm.iter().enumerate() {
        std::fs::copy(
            root.join("query").join(&names[old]),
            queries.join(format!("{p:04}.png")),
        )
        .unwrap();
    }
    // The set's own ground truth, remapped: query i matches references i−2 … i+2.
    let gt = dir.path().join("shuffled.csv");
    write_shifted_pairs(&gt, &perm, names.len(), 2);
    let reference = root.join("reference");
    let reference = reference.to_str().unwrap();
    let out = |name: &str| dir.path().join(name);
    let ordered = match_summary(
        reference,
        root.join("query").to_str().unwrap(),
        &root.join("gt_pairs.csv"),
        &out("ordered"),
        &[],
    );
    let q = queries.to_str().unwrap();
    let auto = match_summary(reference, q, &gt, &out("auto"), &[]);
    let single = match_summary(reference, q, &gt, &out("single"), &["--sequence", "1"]);
    // Image files go to the fused pipeline, whose line is centred on the query.
    assert_auto_tells_shuffled_from_ordered(&ordered, &auto, &single, MATCH_SEQUENCE);
}

#[test]
fn loops_refuses_sequence_auto_and_match_names_a_bad_sequence() {
    fails_with(
        &["loops", "synthetic", "--sequence", "auto"],
        "--sequence auto applies to match only",
    );
    fails_with(
        &[
            "match",
            "--reference",
            "synthetic",
            "--query",
            "synthetic",
            "--sequence",
            "twenty",
        ],
        "neither a frame count K",
    );
}

#[test]
fn match_atoms_one_crop_is_one_atom_and_crops_lift_single_image_recall() {
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let (reference, query) = (root.join("reference"), root.join("query"));
    let run = |name: &str, extra: &[&str]| {
        let mut args = vec!["--sequence", "1", "--method", "both"];
        args.extend(extra);
        match_summary(
            reference.to_str().unwrap(),
            query.to_str().unwrap(),
            &root.join("gt_pairs.csv"),
            &dir.path().join(name),
            &args,
        )
    };
    let r1 = |s: &serde_json::Value, m: &str| s["methods"][m]["recall_at_1"].as_f64().unwrap();
    let one = run("one", &["--fuse", "none"]);
    let crop = run("crop", &["--atoms", "crops:1x1@1"]);
    for m in ["l1", "nn"] {
        assert_eq!(
            r1(&one, m),
            r1(&crop, m),
            "{m}: one crop of the whole frame is one atom"
        );
    }
    let crops = run(
        "crops",
        &["--atoms", "crops:5x3@0.8", "--evidence", "positive"],
    );
    assert_eq!(crops["parameters"]["atoms_per_place"], 15);
    assert_eq!(
        crops["methods"]["l1"]["bytes_per_place"],
        15.0 * 1260.0 * 8.0
    );
    assert!(r1(&crops, "l1") >= 0.62, "{}", crops["methods"]["l1"]);
    assert!(r1(&crops, "l1") > r1(&one, "l1") + 0.1);
    assert!(r1(&crops, "l1") > r1(&crops, "nn"));
    // The query cut to the crops' scale meets them at one size of scene (0.695 measured).
    let centre = run(
        "centre",
        &[
            "--atoms",
            "crops:5x3@0.8",
            "--evidence",
            "positive",
            "--query-view",
            "centre",
        ],
    );
    assert_eq!(centre["parameters"]["query_view"], "centre");
    assert!(r1(&centre, "l1") >= 0.66, "{}", centre["methods"]["l1"]);
    assert!(r1(&centre, "l1") > r1(&crops, "l1"));
    assert!(r1(&centre, "l1") > r1(&centre, "nn"));
}

#[test]
fn match_atoms_refuses_a_bad_spec_and_a_matrix_reference() {
    let run = l1place(&[
        "match",
        "--reference",
        "synthetic",
        "--query",
        "synthetic",
        "--atoms",
        "crops:5x3@1.5",
    ]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("invalid atoms spec"));
    let run = l1place(&[
        "match",
        "--reference",
        "synthetic",
        "--query",
        "synthetic",
        "--atoms",
        "crops:2x2@0.8",
    ]);
    assert!(!run.status.success());
    common::assert_one_line_error(&String::from_utf8_lossy(&run.stderr), "needs image files");
    let Some(root) = common::dataset("gardens-point") else {
        return;
    };
    let reference = root.join("reference");
    let run = l1place(&[
        "match",
        "--reference",
        reference.to_str().unwrap(),
        "--query",
        "synthetic",
        "--atoms",
        "crops:2x2@0.8",
        "--query-view",
        "centre",
    ]);
    assert!(!run.status.success());
    common::assert_one_line_error(&String::from_utf8_lossy(&run.stderr), "needs image files");
}

/// `--exclude` takes a bare file name within the sources (`loops` and `describe`), and an entry
/// that leaves out nothing is an error naming it.
#[test]
fn exclude_takes_a_bare_name_and_refuses_one_that_matches_nothing() {
    let Some(rtabmap) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let folder = rtabmap.to_str().unwrap();
    let out = dir.path().join("d.npy");
    let frames = |extra: &[&str]| -> usize {
        let mut args = vec!["describe", folder, "--descriptor", "thumb:8x6", "--out"];
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        let run = l1place(&args);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        read_matrix(&out, Orientation::RowPerFrame).unwrap().cols
    };
    let all = frames(&[]);
    assert_eq!(frames(&["--exclude", "ground_truth.bmp"]), all - 1);
    fails_with(
        &[
            "describe",
            folder,
            "--out",
            out.to_str().unwrap(),
            "--exclude",
            "ground_truth.bmp",
            "--exclude",
            "nothing.bmp",
        ],
        "nothing.bmp",
    );
    let loops_out = dir.path().join("loops");
    let run = l1place(&[
        "loops",
        folder,
        "--descriptor",
        "thumb:8x6",
        "--exclude",
        "ground_truth.bmp",
        "--json",
        "--out",
        loops_out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(summary["frames"], all - 1);
    fails_with(
        &["loops", folder, "--exclude", "nothing.bmp"],
        "nothing.bmp",
    );
}
