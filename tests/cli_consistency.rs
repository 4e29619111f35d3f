//! One command line (issue 12): a `.npy`/`.csv` SOURCE implies `--descriptor file` (unless
//! another descriptor is spelled out, which is refused as before); `solve`
//! reads either layout and says which; `describe --out` takes a folder; `--copy-to` and an
//! empty `match --map` are refused before any work with a message naming the input; one stated
//! defaults rule in every `--help`; the stream's `keyframe` is `l1place keyframes`' decision.

use crate::common;

use common::{assert_one_line_error, l1place};
use l1place::datasets::map::{MapState, PlaceMap};
use l1place::datasets::matrix::{read_matrix, write_npy, FeatureMatrix, Orientation};
use serde_json::Value;
use std::path::{Path, PathBuf};

fn s(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The synthetic world's 500 thumb:8x6 descriptors written by `describe` (one row per frame).
fn described(dir: &Path) -> PathBuf {
    let path = dir.join("frames.npy");
    let (ok, _, stderr) = l1place(&[
        "describe",
        "synthetic",
        "--descriptor",
        "thumb:8x6",
        "--out",
        s(&path),
    ]);
    assert!(ok, "{stderr}");
    path
}

fn json_summary(args: &[&str]) -> Value {
    let (ok, stdout, stderr) = l1place(args);
    assert!(ok, "{args:?}: {stderr}");
    serde_json::from_str(&stdout).unwrap()
}

#[test]
fn a_matrix_source_is_read_as_file_without_saying_so() {
    let dir = tempfile::tempdir().unwrap();
    let frames = described(dir.path());
    let (inferred, explicit) = (dir.path().join("a"), dir.path().join("b"));
    let a = json_summary(&["loops", s(&frames), "--json", "--out", s(&inferred)]);
    json_summary(&[
        "loops",
        s(&frames),
        "--descriptor",
        "file",
        "--json",
        "--out",
        s(&explicit),
    ]);
    assert_eq!(a["parameters"]["descriptor"], "file", "{a}");
    assert_eq!(a["frames"], 500);
    // Every column but the last, solve_ms (a time).
    let detections = |d: &Path| -> Vec<String> {
        let table = std::fs::read_to_string(d.join("detections.csv")).unwrap();
        let rows = table
            .lines()
            .map(|l| l.rsplit_once(',').unwrap().0.to_string());
        rows.collect()
    };
    assert!(detections(&inferred)[0].ends_with(",dictionary_size,recent_past,camera_step"));
    assert_eq!(detections(&inferred), detections(&explicit));
    // keyframes and describe infer it too (describe re-writes the matrix it read, as CSV).
    let k = json_summary(&[
        "keyframes",
        s(&frames),
        "--json",
        "--out",
        s(&dir.path().join("k")),
    ]);
    assert_eq!(k["descriptor"], "file", "{k}");
    assert!(k["kept"].as_u64().unwrap() >= 1);
    let csv = dir.path().join("again.csv");
    let (ok, stdout, stderr) = l1place(&["describe", s(&frames), "--out", s(&csv)]);
    assert!(ok, "{stderr}");
    assert!(stdout.contains("500 frames × 48 values (file)"), "{stdout}");
    let back = read_matrix(&csv, Orientation::RowPerFrame).unwrap();
    let first = read_matrix(&frames, Orientation::RowPerFrame).unwrap();
    assert_eq!((back.rows, back.cols), (48, 500));
    let worst = back
        .data
        .iter()
        .zip(&first.data)
        .map(|(p, q)| (p - q).abs())
        .fold(0.0, f64::max);
    assert!(worst <= 1e-12, "round trip differs by {worst}");
}

#[test]
fn an_image_descriptor_spelled_out_for_a_matrix_is_still_refused() {
    let dir = tempfile::tempdir().unwrap();
    let frames = described(dir.path());
    for command in ["loops", "keyframes", "describe"] {
        let out = dir.path().join(format!("{command}-out"));
        let (ok, _, stderr) = l1place(&[
            command,
            s(&frames),
            "--descriptor",
            "gist",
            "--out",
            s(&out),
        ]);
        assert!(!ok, "{command} accepted --descriptor gist for a matrix");
        assert_one_line_error(
            &stderr,
            "frames.npy: descriptor gist does not fit source a feature matrix",
        );
    }
}

#[test]
fn categorize_infers_file_for_matrices_with_labels() {
    let dir = tempfile::tempdir().unwrap();
    // Two classes: rows near e0 and rows near e1 (8 values), three per class and side.
    let row = |class: usize, k: usize| -> Vec<f64> {
        (0..8)
            .map(|i| {
                if i == class {
                    1.0
                } else {
                    0.05 * ((i + 3 * k) % 5) as f64
                }
            })
            .collect()
    };
    let mut labels = String::new();
    let mut data = Vec::new();
    for k in 0..6 {
        data.extend(row(k % 2, k));
        labels.push_str(if k % 2 == 0 { "east\n" } else { "west\n" });
    }
    let matrix = FeatureMatrix {
        rows: 8,
        cols: 6,
        data,
    };
    let (train, test) = (dir.path().join("train.npy"), dir.path().join("test.npy"));
    write_npy(&train, &matrix, Orientation::RowPerFrame).unwrap();
    write_npy(&test, &matrix, Orientation::RowPerFrame).unwrap();
    let labels_path = dir.path().join("labels.txt");
    std::fs::write(&labels_path, labels).unwrap();
    let summary = json_summary(&[
        "categorize",
        "--train",
        s(&train),
        "--test",
        s(&test),
        "--train-labels",
        s(&labels_path),
        "--test-labels",
        s(&labels_path),
        "--json",
        "--out",
        s(&dir.path().join("c")),
    ]);
    assert_eq!(summary["descriptor"], "file", "{summary}");
    assert!(summary["accuracy"].as_f64().unwrap() >= 0.99, "{summary}");
}

#[test]
fn solve_reads_describe_output_with_layout_rows_and_says_which_it_read() {
    let dir = tempfile::tempdir().unwrap();
    let frames = described(dir.path());
    let (ok, stdout, stderr) = l1place(&["solve", "--dict", s(&frames), "--obs", s(&frames)]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.starts_with("48 atoms of length 500 (one per column of "),
        "{stdout}"
    );
    let (ok, stdout, stderr) = l1place(&[
        "solve",
        "--dict",
        s(&frames),
        "--obs",
        s(&frames),
        "--layout",
        "rows",
        "--repeat",
        "2",
    ]);
    assert!(ok, "{stderr}");
    assert!(
        stdout.starts_with("500 atoms of length 48 (one per row of "),
        "{stdout}"
    );
    // The same numbers as the transposed files read one vector per column.
    let m = read_matrix(&frames, Orientation::RowPerFrame).unwrap();
    let columns = dir.path().join("columns.npy");
    write_npy(&columns, &m, Orientation::ColumnPerFrame).unwrap();
    let obs = dir.path().join("obs.npy");
    let few = FeatureMatrix {
        rows: m.rows,
        cols: 3,
        data: m.data[..3 * m.rows].to_vec(),
    };
    write_npy(&obs, &few, Orientation::RowPerFrame).unwrap();
    let obs_columns = dir.path().join("obs-columns.npy");
    write_npy(&obs_columns, &few, Orientation::ColumnPerFrame).unwrap();
    let rows = json_summary(&[
        "solve",
        "--dict",
        s(&frames),
        "--obs",
        s(&obs),
        "--layout",
        "rows",
        "--json",
    ]);
    let cols = json_summary(&[
        "solve",
        "--dict",
        s(&columns),
        "--obs",
        s(&obs_columns),
        "--json",
    ]);
    assert_eq!(
        (rows["layout"].as_str(), cols["layout"].as_str()),
        (Some("rows"), Some("columns"))
    );
    assert_eq!(rows["atoms"], 500);
    for (a, b) in rows["reports"]
        .as_array()
        .unwrap()
        .iter()
        .zip(cols["reports"].as_array().unwrap())
    {
        assert_eq!(a["results"][0]["x"], b["results"][0]["x"]);
        assert_eq!(a["results"][0]["objective"], b["results"][0]["objective"]);
    }
    // Mixed layouts: the mismatch names the layout read and the flag that reads the other.
    let (ok, _, stderr) = l1place(&["solve", "--dict", s(&columns), "--obs", s(&obs)]);
    assert!(!ok);
    assert_one_line_error(&stderr, "read one vector per column; --layout rows");
}

#[test]
fn describe_out_takes_a_folder_or_a_matrix_file() {
    let dir = tempfile::tempdir().unwrap();
    let describe = |out: &Path| {
        l1place(&[
            "describe",
            "synthetic",
            "--descriptor",
            "thumb:8x6",
            "--out",
            s(out),
        ])
    };
    let existing = dir.path().join("existing");
    std::fs::create_dir(&existing).unwrap();
    let new = dir.path().join("new/run");
    for folder in [&existing, &new] {
        let (ok, stdout, stderr) = describe(folder);
        assert!(ok, "{stderr}");
        let file = folder.join("descriptors.npy");
        assert!(stdout.contains(s(&file)), "{stdout}");
        let m = read_matrix(&file, Orientation::RowPerFrame).unwrap();
        assert_eq!((m.rows, m.cols), (48, 500));
    }
    let file = dir.path().join("plain.npy");
    assert!(describe(&file).0 && file.is_file());
    let blocker = dir.path().join("blocker");
    std::fs::write(&blocker, b"a file").unwrap();
    let (ok, _, stderr) = describe(&blocker);
    assert!(!ok);
    assert_one_line_error(&stderr, "blocker: not a folder");
}

/// `count` small grey PNG frames, each a different gradient.
fn images(dir: &Path, count: usize) -> PathBuf {
    let folder = dir.join("images");
    std::fs::create_dir_all(&folder).unwrap();
    for k in 0..count {
        let image = image::GrayImage::from_fn(32, 24, |x, y| {
            image::Luma([((x * (k as u32 + 1) * 7 + y * 11) % 256) as u8])
        });
        image.save(folder.join(format!("{k}.png"))).unwrap();
    }
    folder
}

#[test]
fn copy_to_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let folder = images(dir.path(), 6);
    let blocker = dir.path().join("blocker");
    std::fs::write(&blocker, b"a file").unwrap();
    let out = dir.path().join("run");
    let (ok, _, stderr) = l1place(&[
        "keyframes",
        s(&folder),
        "--descriptor",
        "thumb:8x6",
        "--copy-to",
        s(&blocker),
        "--out",
        s(&out),
    ]);
    assert!(!ok);
    assert_one_line_error(&stderr, "--copy-to");
    assert!(stderr.contains("blocker: not a folder"), "{stderr}");
    assert!(!out.join("summary.json").exists(), "the run went ahead");
    // Frames without files (the synthetic world, a matrix) are refused up front too.
    let (ok, _, stderr) = l1place(&[
        "keyframes",
        "synthetic",
        "--copy-to",
        s(&dir.path().join("copies")),
        "--out",
        s(&out),
    ]);
    assert!(!ok);
    assert_one_line_error(&stderr, "needs image files as SOURCE");
    assert!(!out.join("summary.json").exists(), "the run went ahead");
    // A usable target still receives the kept frames.
    let copies = dir.path().join("copies");
    let (ok, _, stderr) = l1place(&[
        "keyframes",
        s(&folder),
        "--descriptor",
        "thumb:8x6",
        "--copy-to",
        s(&copies),
        "--out",
        s(&out),
    ]);
    assert!(ok, "{stderr}");
    let copied = std::fs::read_dir(&copies).unwrap().count();
    assert!(copied >= 1, "no kept frame copied");
}

#[test]
fn match_on_an_empty_map_names_the_map() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.map");
    PlaceMap {
        sources: Vec::new(),
        spec: "thumb:8x6".into(),
        ids: Vec::new(),
        settings_json: "{}".into(),
        state: MapState {
            dimension: 48,
            ..MapState::default()
        },
    }
    .save(&path)
    .unwrap();
    let (ok, _, stderr) = l1place(&[
        "match",
        "--map",
        s(&path),
        "--query",
        "synthetic",
        "--descriptor",
        "thumb:8x6",
        "--out",
        s(&dir.path().join("run")),
    ]);
    assert!(!ok);
    assert_one_line_error(&stderr, &format!("the map {} holds no frames", s(&path)));
}

#[test]
fn every_help_states_the_defaults_rule_and_each_lambda_says_how_it_is_read() {
    for command in [
        "solve",
        "loops",
        "match",
        "describe",
        "stream",
        "categorize",
        "keyframes",
    ] {
        let (ok, help, stderr) = l1place(&[command, "--help"]);
        assert!(ok, "{stderr}");
        let flat = help.split_whitespace().collect::<Vec<_>>().join(" ");
        assert!(
            flat.contains("λ is relative to λ₀ = ‖Dᵀb‖∞ of each frame in loops, match and stream"),
            "{command} --help lacks the rule: {help}"
        );
        assert!(
            flat.contains(
                "a .npy/.csv SOURCE is a feature matrix and is read as --descriptor file"
            ),
            "{command}"
        );
        if let Some(lambda) = flat.split("--lambda <LAMBDA>").nth(1) {
            let text: String = lambda.chars().take(160).collect();
            let says = match command {
                "loops" | "match" | "stream" => text.contains("fraction of λ₀"),
                _ => text.contains("absolute"),
            };
            assert!(
                says,
                "{command} --lambda does not say how it is read: {text}"
            );
        }
    }
}

/// Replies of `l1place stream ARGS` to one `descriptor` line per row of `rows`.
fn stream(args: &[&str], rows: &FeatureMatrix) -> Vec<Value> {
    let mut input = String::new();
    for k in 0..rows.cols {
        let line = serde_json::json!({ "id": format!("f{k}"), "descriptor": rows.column(k) });
        input.push_str(&format!("{line}\n"));
    }
    common::stream_replies(args, input)
}

#[test]
fn the_stream_flags_the_keyframes_l1place_keyframes_keeps() {
    let dir = tempfile::tempdir().unwrap();
    let frames = described(dir.path());
    let rows = read_matrix(&frames, Orientation::RowPerFrame).unwrap();
    // The default selector (the content stride) and the ℓ1 one, named the same way in both.
    for (keyframes, streamed) in [
        (&[][..], &[][..]),
        (
            &["--selector", "l1"][..],
            &["--keyframe-selector", "l1"][..],
        ),
    ] {
        let out = dir.path().join("k");
        let args = [&["keyframes", s(&frames), "--out", s(&out)][..], keyframes].concat();
        let (ok, _, stderr) = l1place(&args);
        assert!(ok, "{stderr}");
        let table = std::fs::read_to_string(out.join("keyframes.csv")).unwrap();
        let kept: Vec<bool> = table
            .lines()
            .skip(1)
            .map(|l| l.rsplit(',').next() == Some("true"))
            .collect();
        let replies = stream(streamed, &rows);
        assert_eq!(replies.len(), kept.len());
        let flagged: Vec<bool> = replies.iter().map(|r| r["keyframe"] == true).collect();
        assert_eq!(
            flagged, kept,
            "stream keyframes differ from l1place keyframes ({keyframes:?})"
        );
        let count = kept.iter().filter(|k| **k).count();
        // Neither every frame nor only the first: the rule decides.
        assert!(count > 1 && count < kept.len(), "{count} keyframes");
    }
    // Other flags move the decision: a higher threshold keeps fewer (it selects ℓ1).
    let l1 = stream(&["--keyframe-selector", "l1"], &rows);
    let count = l1.iter().filter(|r| r["keyframe"] == true).count();
    let stricter = (l1place::tasks::keyframes::KeyframeSettings::default().tau + 1.0) / 2.0;
    let strict = stream(&["--keyframe-tau", &stricter.to_string()], &rows);
    let fewer = strict.iter().filter(|r| r["keyframe"] == true).count();
    assert!(fewer < count, "{fewer} vs {count}");
    let (ok, _, stderr) = l1place(&["stream", "--keyframe-lambda", "0"]);
    assert!(!ok);
    assert_one_line_error(&stderr, "--keyframe-lambda must be finite and > 0, got 0");
}

/// summary.json has one shape whatever `--method` ran (issue 26): the run's fields once at the
/// top (`frames` among them, nowhere else), each method's section under `methods`, keyed by its
/// name, with the same fields for `l1`, `nn` and `both`.
#[test]
fn summary_json_has_one_schema_for_every_method() {
    let dir = tempfile::tempdir().unwrap();
    let mut sections = Vec::new();
    for method in ["l1", "nn", "both"] {
        let out = dir.path().join(method);
        let args = ["loops", "synthetic", "--method", method, "--out", s(&out)];
        let (ok, _, stderr) = l1place(&args);
        assert!(ok, "{stderr}");
        let text = std::fs::read_to_string(out.join("summary.json")).unwrap();
        assert_eq!(text.matches("\"frames\":").count(), 1, "{method}: {text}");
        let summary: Value = serde_json::from_str(&text).unwrap();
        assert_eq!(summary["frames"], 500, "{method}");
        for flat in [
            "precision",
            "average_precision",
            "accepted",
            "tau",
            "l1",
            "nn",
        ] {
            assert!(summary.get(flat).is_none(), "{method}: {flat} at the top");
        }
        let methods = summary["methods"].as_object().expect("a methods section");
        let names: Vec<&str> = methods.keys().map(String::as_str).collect();
        let expected = match method {
            "both" => vec!["l1", "nn"],
            one => vec![one],
        };
        assert_eq!(names, expected, "{method}");
        for (name, section) in methods {
            let fields: Vec<String> = section.as_object().unwrap().keys().cloned().collect();
            sections.push((format!("{method}/{name}"), fields));
        }
    }
    let (first, fields) = &sections[0];
    for (name, other) in &sections[1..] {
        assert_eq!(other, fields, "{name} against {first}");
    }
    for field in [
        "tau",
        "accepted",
        "precision",
        "recall_at_1",
        "ms_per_frame",
        "statuses",
    ] {
        assert!(
            fields.iter().any(|f| f == field),
            "{field} missing: {fields:?}"
        );
    }
}
