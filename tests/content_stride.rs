//! The content stride, the default keyframe selector (`SelectorSettings::default()`: the
//! `moving` rule at the fifth round's choice, L = 6, q = 0.05;
//! docs/decisions/25-keyframes-scale-free.md), on real routes: few frames at full coverage
//! whatever the descriptor, where the ℓ1 selector keeps 0.614 of the synthetic world and 0.857
//! of the corridor under hog:64x48; the same through `keyframes` at its plain defaults; its
//! budget; a run split by a keyframe map or a stream map keeps the frames of one run; and the
//! switch to ℓ1 and its errors. Asserted one-sided: kept at most, coverage at least.

use crate::common;

use common::{assert_one_line_error, l1place};
use l1place::datasets::{load_frames, GroundTruthSpec, Source, SyntheticConfig};
use l1place::features::{load_grey, DescriptorSpec};
use l1place::tasks::content_stride::StrideRule;
use l1place::tasks::coverage::{still_steps, Route};
use l1place::tasks::keyframer::{select_keyframes, SelectorSettings};
use l1place::tasks::keyframes::place_coverage;

/// 0.168 kept (hog:64x48 and gist alike) measured on the default synthetic world, plus a
/// margin; the target is 0.25.
const SYNTHETIC_KEPT_CEILING: f64 = 0.2;
/// 0.167 kept measured on rtabmap-corridor under hog:64x48, plus a margin; the target is 0.5.
const CORRIDOR_KEPT_CEILING: f64 = 0.25;
/// The coverage floor (1.000 measured on both sets).
const COVERAGE_FLOOR: f64 = 0.95;

fn kept_flags(descriptors: &[Vec<f64>]) -> Vec<bool> {
    let records = select_keyframes(&SelectorSettings::default(), descriptors).unwrap();
    records.iter().map(|r| r.kept).collect()
}

#[test]
fn the_default_selector_is_the_fifth_rounds_content_stride() {
    let SelectorSettings::ContentStride(stride) = SelectorSettings::default() else {
        panic!("the default selector is not the content stride");
    };
    assert_eq!((stride.lag, stride.rule), (6, StrideRule::Moving));
    assert!(stride.still > 0.0 && stride.still < 0.1, "{stride:?}");
}

fn fraction(kept: &[bool]) -> f64 {
    kept.iter().filter(|&&k| k).count() as f64 / kept.len() as f64
}

#[test]
fn moving_stride_covers_the_synthetic_world_under_two_descriptors() {
    for spec in ["gist", "hog:64x48"] {
        let spec: DescriptorSpec = spec.parse().unwrap();
        let config = SyntheticConfig::default();
        let frames = load_frames(&Source::Synthetic, spec, &config, false, &|_, _| {}).unwrap();
        let kept = kept_flags(&frames.descriptors);
        let coverage = place_coverage(&kept, &frames.world.as_ref().unwrap().place);
        let kept = fraction(&kept);
        eprintln!("synthetic {spec}: moving stride kept {kept:.3}, place coverage {coverage:.3}");
        assert!(kept <= SYNTHETIC_KEPT_CEILING, "{spec}: kept {kept}");
        assert!(coverage >= COVERAGE_FLOOR, "{spec}: coverage {coverage}");
    }
}

#[test]
fn moving_stride_covers_the_corridor_under_hog() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let gt = root.join("ground_truth.bmp");
    let source = l1place::datasets::parse_sources(&[root.display().to_string()])
        .unwrap()
        .excluding(std::slice::from_ref(&gt));
    let spec: DescriptorSpec = "hog:64x48".parse().unwrap();
    let frames = load_frames(
        &source,
        spec,
        &SyntheticConfig::default(),
        false,
        &|_, _| {},
    )
    .unwrap();
    let images: Vec<_> = frames
        .names
        .iter()
        .map(|n| load_grey(n.as_ref()).unwrap())
        .collect();
    let truth = GroundTruthSpec::File(gt)
        .load_loop(frames.len(), None, 0)
        .unwrap();
    let route = Route {
        still: still_steps(&images),
        truth: Some(&truth),
        ..Route::new(frames.len(), false)
    };
    let kept = kept_flags(&frames.descriptors);
    let coverage = route.coverage(&kept);
    let kept = fraction(&kept);
    eprintln!("rtabmap-corridor hog:64x48: moving stride kept {kept:.3}, coverage {coverage:.3}");
    assert!(kept <= CORRIDOR_KEPT_CEILING, "kept {kept}");
    assert!(coverage >= COVERAGE_FLOOR, "coverage {coverage}");
}

/// `l1place ARGS --json --out DIR`'s summary; the run must succeed.
fn summary(args: &[&str], out: &std::path::Path) -> serde_json::Value {
    let (ok, stdout, stderr) =
        l1place(&[args, &["--json", "--out", out.to_str().unwrap()]].concat());
    assert!(ok, "{args:?}: {stderr}");
    serde_json::from_str(&stdout).unwrap()
}

/// The kept column of keyframes.csv in `out`.
fn kept_column(out: &std::path::Path) -> Vec<bool> {
    let table = std::fs::read_to_string(out.join("keyframes.csv")).unwrap();
    table
        .lines()
        .skip(1)
        .map(|l| l.ends_with(",true"))
        .collect()
}

#[test]
fn cli_default_keeps_few_corridor_frames_under_three_descriptors() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let tmp = tempfile::tempdir().unwrap();
    let gt = root.join("ground_truth.bmp");
    for descriptor in ["gist", "hog:64x48", "thumb:8x6"] {
        let args = [
            "keyframes",
            root.to_str().unwrap(),
            "--descriptor",
            descriptor,
            "--gt",
            gt.to_str().unwrap(),
        ];
        let s = summary(&args, &tmp.path().join(descriptor.replace(':', "-")));
        eprintln!(
            "rtabmap-corridor {descriptor} default: kept {}, coverage {}",
            s["kept_fraction"], s["coverage"]
        );
        assert_eq!(s["selector"], "content_stride", "{s}");
        assert_eq!(s["coverage_basis"], "route", "{s}");
        let kept = s["kept_fraction"].as_f64().unwrap();
        assert!(kept <= CORRIDOR_KEPT_CEILING, "{descriptor}: {s}");
        let coverage = s["coverage"].as_f64().unwrap();
        assert!(coverage >= COVERAGE_FLOOR, "{descriptor}: {s}");
    }
}

#[test]
fn cli_default_keeps_few_synthetic_frames_and_its_budget_lengthens_the_lag() {
    let tmp = tempfile::tempdir().unwrap();
    let args = ["keyframes", "synthetic", "--descriptor", "hog:64x48"];
    let s = summary(&args, &tmp.path().join("default"));
    assert_eq!(s["selector"], "content_stride", "{s}");
    assert_eq!(s["content_stride"]["lag"].as_u64(), Some(6), "{s}");
    assert!(s.get("tau").is_none(), "the content stride reads no τ: {s}");
    assert!(
        s["kept_fraction"].as_f64().unwrap() <= SYNTHETIC_KEPT_CEILING,
        "{s}"
    );
    assert!(s["coverage"].as_f64().unwrap() >= COVERAGE_FLOOR, "{s}");
    let explicit = summary(
        &[&args[..], &["--content-stride", "6"]].concat(),
        &tmp.path().join("explicit"),
    );
    assert_eq!(explicit["kept"], s["kept"]);
    let budget = summary(
        &[&args[..], &["--budget", "0.1"]].concat(),
        &tmp.path().join("budget"),
    );
    assert!(budget["kept_fraction"].as_f64().unwrap() <= 0.1, "{budget}");
    assert!(
        budget["content_stride"]["lag"].as_u64().unwrap() > 6,
        "{budget}"
    );
    let o = tmp.path().join("bad");
    let o = o.to_str().unwrap();
    let (ok, _, stderr) = l1place(&[&args[..], &["--content-stride", "0", "--out", o]].concat());
    assert!(!ok);
    assert_one_line_error(&stderr, "lag must be 1 to 100 frames, got 0");
    let (ok, _, stderr) = l1place(&[&args[..], &["--budget", "0.001", "--out", o]].concat());
    assert!(!ok);
    assert_one_line_error(&stderr, "--budget 0.001: the content stride keeps");
}

#[test]
fn an_l1_flag_selects_l1_and_a_setting_of_the_other_selector_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let o = tmp.path().join("run");
    let o = o.to_str().unwrap();
    let base = ["keyframes", "synthetic", "--descriptor", "thumb:8x6"];
    let named = summary(
        &[&base[..], &["--selector", "l1"]].concat(),
        &tmp.path().join("a"),
    );
    assert_eq!(named["selector"], "l1", "{named}");
    let tau = named["tau"].as_f64().unwrap();
    let by_flag = summary(
        &[&base[..], &["--keyframe-tau", &tau.to_string()]].concat(),
        &tmp.path().join("b"),
    );
    assert_eq!(by_flag["selector"], "l1", "{by_flag}");
    assert_eq!(by_flag["kept"], named["kept"]);
    assert!(by_flag.get("content_stride").is_none(), "{by_flag}");
    // The help states the defaults the library holds.
    let (ok, help, _) = l1place(&["keyframes", "--help"]);
    assert!(ok);
    let l1_default = l1place::tasks::keyframes::KeyframeSettings::default();
    for default in [
        "[default: content-stride]".to_string(),
        format!(
            "[default: {}, chosen with the selector]",
            l1place::tasks::content_stride::MOVING_LAG
        ),
        format!("[default: {}]", l1_default.tau),
        format!("[default: {}]", l1_default.lambda),
    ] {
        assert!(help.contains(&default), "keyframes --help lacks {default}");
    }
    for (extra, needle) in [
        (
            &["--selector", "content-stride", "--keyframe-tau", "0.5"][..],
            "--keyframe-tau is a setting of the l1 selector, which this run does not use (select it with --selector l1)",
        ),
        (
            &["--content-stride", "4", "--decision", "innovation"][..],
            "--decision is a setting of the l1 selector, which this run does not use (--content-stride selects the content stride)",
        ),
        (
            &["--selector", "l1", "--content-stride", "4"][..],
            "--content-stride is a setting of the content stride selector",
        ),
        (
            &["--selector", "content-stride", "--sweep"][..],
            "--sweep is a setting of the l1 selector",
        ),
    ] {
        let (ok, _, stderr) = l1place(&[&base[..], extra, &["--out", o]].concat());
        assert!(!ok, "{extra:?}");
        assert_one_line_error(&stderr, needle);
    }
}

/// `frames` unit descriptors (16 values) walking on the sphere, frames 31.. repeating frame
/// 30 `still` times (a camera standing still).
fn walk(frames: usize, still: usize) -> Vec<Vec<f64>> {
    let mut gen = common::problems::Problems::new(8);
    let walk = gen.sphere_walk(16, frames, 0.3);
    let mut rows: Vec<Vec<f64>> = walk.chunks(16).map(<[f64]>::to_vec).collect();
    for k in 31..(31 + still).min(frames) {
        rows[k] = rows[30].clone();
    }
    rows
}

/// Writes `rows` as a .npy matrix (one row per frame) and returns its path.
fn write_rows(dir: &std::path::Path, name: &str, rows: &[Vec<f64>]) -> String {
    let path = dir.join(name);
    let matrix = l1place::datasets::FeatureMatrix {
        rows: 16,
        cols: rows.len(),
        data: rows.concat(),
    };
    l1place::datasets::write_npy(&path, &matrix, l1place::datasets::Orientation::RowPerFrame)
        .unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn the_default_continued_through_a_keyframe_map_keeps_the_frames_of_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let rows = walk(90, 12);
    let all = write_rows(dir.path(), "all.npy", &rows);
    let one = summary(&["keyframes", &all], &dir.path().join("one"));
    let whole = kept_column(&dir.path().join("one"));
    let kept = one["kept"].as_u64().unwrap() as usize;
    assert!(
        kept > 5 && kept < 90 / 5,
        "the stride and a still run: {one}"
    );
    for cut in [1, 29, 35, 50] {
        let map = dir.path().join(format!("kf{cut}.map"));
        let m = map.to_str().unwrap();
        let mut split = Vec::new();
        for (part, range) in [("head", 0..cut), ("tail", cut..90)] {
            let file = write_rows(dir.path(), &format!("{part}{cut}.npy"), &rows[range]);
            let out = dir.path().join(format!("{part}{cut}"));
            summary(&["keyframes", &file, "--map", m], &out);
            split.extend(kept_column(&out));
        }
        assert_eq!(split, whole, "split at {cut}");
        let stored = l1place::datasets::map::PlaceMap::load(&map).unwrap();
        assert_eq!(stored.stored(), kept);
        assert_eq!(stored.state.frames, 90);
    }
    // A map continues only with the selector that made it.
    let map = dir.path().join("kf29.map");
    let (ok, _, stderr) = l1place(&[
        "keyframes",
        &all,
        "--selector",
        "l1",
        "--map",
        map.to_str().unwrap(),
        "--out",
        dir.path().join("x").to_str().unwrap(),
    ]);
    assert!(!ok);
    assert_one_line_error(
        &stderr,
        "the keyframes stored were chosen by the content stride selector; continue them with it, not the l1",
    );
}

#[test]
fn the_default_stream_flags_the_keyframes_of_l1place_keyframes_across_a_map() {
    let dir = tempfile::tempdir().unwrap();
    let rows = walk(90, 12);
    let all = write_rows(dir.path(), "all.npy", &rows);
    summary(&["keyframes", &all], &dir.path().join("one"));
    let whole = kept_column(&dir.path().join("one"));
    let map = dir.path().join("stream.map");
    let mut flagged = Vec::new();
    for range in [0..40, 40..90] {
        let replies = stream(&["--map", map.to_str().unwrap()], &rows[range]);
        flagged.extend(replies.iter().map(|r| r["keyframe"] == true));
    }
    assert_eq!(flagged, whole, "stream keyframes, split by a map");
    let replies = stream(&["--keyframe-selector", "l1"], &rows);
    let l1 = replies.iter().filter(|r| r["keyframe"] == true).count();
    assert!(l1 >= 1, "{l1}");
    let (ok, _, stderr) = l1place(&[
        "stream",
        "--keyframe-selector",
        "content-stride",
        "--keyframe-tau",
        "0.5",
    ]);
    assert!(!ok);
    assert_one_line_error(&stderr, "--keyframe-tau is a setting of the l1 selector, which this run does not use (select it with --keyframe-selector l1)");
}

/// Replies of `l1place stream ARGS` to one `descriptor` line per row (ids f0, f1, …, numbered
/// on from the map's frames).
fn stream(args: &[&str], rows: &[Vec<f64>]) -> Vec<serde_json::Value> {
    let input: String = rows
        .iter()
        .map(|row| format!("{}\n", serde_json::json!({ "descriptor": row })))
        .collect();
    common::stream_replies(args, input)
}

#[test]
fn a_keyframer_continued_from_its_map_json_answers_as_the_one_that_saved_it() {
    use l1place::tasks::keyframer::Keyframer;
    let rows = walk(70, 10);
    let settings = SelectorSettings::default();
    let whole = select_keyframes(&settings, &rows).unwrap();
    for cut in [1, 20, 35] {
        let mut first = Keyframer::new(&settings, 16).unwrap();
        for row in &rows[..cut] {
            first.process(row).unwrap();
        }
        let json = first.map_json().unwrap();
        let mut second =
            Keyframer::continued(&settings, 16, first.keyframe_columns(), &json).unwrap();
        for (k, row) in rows.iter().enumerate().skip(cut) {
            let (a, b) = (second.process(row).unwrap(), &whole[k]);
            assert_eq!(
                (a.kept, a.share.to_bits()),
                (b.kept, b.share.to_bits()),
                "frame {k}"
            );
        }
        assert_eq!(
            second.keyframe_columns().len(),
            16 * whole.iter().filter(|r| r.kept).count()
        );
    }
    // A state that does not fit the descriptors is a typed error, not a panic.
    let mut first = Keyframer::new(&settings, 16).unwrap();
    first.process(&rows[0]).unwrap();
    let json = first.map_json().unwrap();
    let error = Keyframer::continued(&settings, 8, &[], &json).unwrap_err();
    assert!(
        matches!(
            error,
            l1place::tasks::keyframes::KeyframeError::InvalidState(_)
        ),
        "{error}"
    );
    let broken = json.replace("\"count\"", "\"counted\"");
    assert!(Keyframer::continued(&settings, 16, &[], &broken).is_err());
}
