//! `l1place stream`: one JSON line out per JSON line in, in order and flushed at once (a caller
//! can write a line and wait for its answer); malformed lines get an error line with their line
//! number and the stream goes on; with `--map` the map exists after end of input and a second
//! stream continues the frame count and finds the first stream's frames. Frames processed in
//! parallel batches (what `loops` does) answer exactly as frames processed one by one.

use crate::common;
use crate::common::loops::untimed;

use l1place::datasets::PlaceMap;
use l1place::tasks::loop_closure::{LoopDetector, LoopRecord, LoopSettings};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, Command, Stdio};

fn spawn(args: &[&str], map: Option<&Path>) -> Child {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_l1place"));
    cmd.arg("stream").args(args);
    if let Some(map) = map {
        cmd.arg("--map").arg(map);
    }
    cmd.stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs")
}

/// Feeds `lines` to a stream and returns its stdout lines as JSON, checking it exits cleanly.
fn run(args: &[&str], map: Option<&Path>, lines: &[String]) -> Vec<Value> {
    let mut child = spawn(args, map);
    {
        let mut stdin = child.stdin.take().unwrap();
        for line in lines {
            writeln!(stdin, "{line}").unwrap();
        }
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "stream failed: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}")))
        .collect()
}

/// A deterministic pseudo-random descriptor of `n` values.
fn descriptor(seed: u64, n: usize) -> Vec<f64> {
    let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
        .collect()
}

fn frame(id: &str, d: &[f64]) -> String {
    json!({"id": id, "descriptor": d}).to_string()
}

#[test]
fn one_line_out_per_line_in_with_numbered_errors() {
    let image = common::dataset("rtabmap-corridor").map(|dir| dir.join("1.jpg"));
    let mut lines: Vec<String> = (0..6)
        .map(|k| frame(&format!("d{k}"), &descriptor(k, 48)))
        .collect();
    // Fields the stream does not know (a timestamp) are ignored.
    lines.push(json!({"id": "extra", "descriptor": descriptor(9, 48), "stamp": 1.5}).to_string());
    if let Some(image) = &image {
        lines.push(json!({"id": "corridor-1", "image": image}).to_string());
    }
    lines.push("{\"id\": \"broken\", \"descriptor\": [1, 2,".into()); // malformed JSON
    lines.push(frame("short", &[1.0, 2.0])); // wrong length
    lines.push(json!({"id": "neither"}).to_string());
    lines.push(json!({"id": "gone", "image": "no/such/file.png"}).to_string());
    lines.push(frame("last", &descriptor(0, 48)));
    let out = run(
        &["--descriptor", "thumb:8x6", "--window", "2"],
        None,
        &lines,
    );
    assert_eq!(
        out.len(),
        lines.len(),
        "one output line per input line: {out:?}"
    );

    let mut frame_index = 0;
    for (k, (reply, line)) in out.iter().zip(&lines).enumerate() {
        let sent: Option<Value> = serde_json::from_str(line).ok();
        let sent_id = sent.as_ref().and_then(|s| s["id"].as_str());
        if let Some(error) = reply.get("error") {
            assert_eq!(reply["line"], k + 1, "the error names its line: {reply}");
            assert!(error.as_str().is_some_and(|e| !e.is_empty()));
            if sent.is_some() {
                assert_eq!(reply["id"].as_str(), sent_id, "{reply}");
            }
            continue;
        }
        assert_eq!(reply["id"].as_str(), sent_id, "in order: {reply}");
        assert_eq!(reply["frame"], frame_index, "{reply}");
        frame_index += 1;
        for field in ["score", "innovation_share", "solve_ms"] {
            assert!(reply[field].is_number(), "{field} in {reply}");
        }
        assert!(reply["accepted"].is_boolean() && reply["keyframe"].is_boolean());
        assert!(reply.get("hypothesis_id").is_some() && reply.get("hypothesis_frame").is_some());
    }
    let errors: Vec<&str> = out
        .iter()
        .filter_map(|r| r.get("error").and_then(Value::as_str))
        .collect();
    assert_eq!(errors.len(), 4, "{errors:?}");
    assert!(errors[0].contains("malformed JSON"), "{}", errors[0]);
    assert!(
        errors[1].contains("2 values") && errors[1].contains("48"),
        "{}",
        errors[1]
    );
    assert!(errors[3].contains("no/such/file.png"), "{}", errors[3]);
    // The last frame repeats the first: frames 0..=2 are past the window and it finds frame 0.
    let last = out.last().unwrap();
    assert_eq!(last["hypothesis_id"], "d0", "{last}");
    assert_eq!(last["hypothesis_frame"], 0);
    assert_eq!(last["keyframe"], false);
}

#[test]
fn each_answer_arrives_before_the_next_line_is_sent() {
    let mut child = spawn(&["--window", "1"], None);
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    for k in 0..5u64 {
        writeln!(stdin, "{}", frame(&format!("f{k}"), &descriptor(k, 16))).unwrap();
        stdin.flush().unwrap();
        let mut answer = String::new();
        stdout.read_line(&mut answer).unwrap();
        let reply: Value = serde_json::from_str(&answer).unwrap();
        assert_eq!(reply["id"], format!("f{k}"));
        assert_eq!(reply["frame"], k);
    }
    drop(stdin);
    assert!(child.wait().unwrap().success());
}

#[test]
fn a_map_survives_the_end_of_a_stream_and_the_next_stream_continues_it() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("stream.map");
    let first: Vec<String> = (0..20)
        .map(|k| frame(&format!("run1-{k}"), &descriptor(100 + k, 32)))
        .collect();
    let out = run(&["--window", "3"], Some(&map), &first);
    assert_eq!(out.len(), 20);
    let saved = PlaceMap::load(&map).expect("the map exists after EOF");
    assert_eq!(saved.state.frames, 20);
    assert_eq!(saved.ids[7], "run1-7");
    assert_eq!(saved.spec, "file");

    // The second stream revisits frames 5..10 of the first.
    let second: Vec<String> = (5..10)
        .map(|k| frame(&format!("run2-{k}"), &descriptor(100 + k, 32)))
        .collect();
    let out = run(&["--window", "3"], Some(&map), &second);
    let frames: Vec<u64> = out.iter().map(|r| r["frame"].as_u64().unwrap()).collect();
    assert_eq!(
        frames,
        vec![20, 21, 22, 23, 24],
        "the frame count continues"
    );
    for (k, reply) in (5..10).zip(&out) {
        assert_eq!(reply["hypothesis_id"], format!("run1-{k}"), "{reply}");
        assert_eq!(reply["hypothesis_frame"], k);
    }
    assert_eq!(PlaceMap::load(&map).unwrap().state.frames, 25);

    // Another descriptor is refused with one line, and the map is left as it was.
    let before = std::fs::read(&map).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_l1place"))
        .args(["stream", "--descriptor", "thumb:8x6", "--map"])
        .arg(&map)
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("built with descriptor file"), "{stderr}");
    assert_eq!(std::fs::read(&map).unwrap(), before);
}

#[test]
fn save_every_keeps_the_map_current_while_the_stream_runs() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("live.map");
    let mut child = spawn(&["--save-every", "2"], Some(&map));
    let mut stdin = child.stdin.take().unwrap();
    let mut stdout = BufReader::new(child.stdout.take().unwrap());
    for k in 0..4u64 {
        writeln!(stdin, "{}", frame(&format!("f{k}"), &descriptor(k, 8))).unwrap();
        stdin.flush().unwrap();
        let mut answer = String::new();
        stdout.read_line(&mut answer).unwrap();
    }
    // Four frames answered, the map saved after the second and the fourth (before EOF).
    let mut frames = 0;
    for _ in 0..100 {
        if let Ok(m) = PlaceMap::load(&map) {
            frames = m.state.frames;
            if frames == 4 {
                break;
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert_eq!(frames, 4);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_eq!(PlaceMap::load(&map).unwrap().state.frames, 4);
}

/// Feeds `lines` from a writer thread (so a long input cannot fill both pipes) and returns the
/// stdout lines as JSON.
fn run_threaded(args: &[&str], map: Option<&Path>, lines: Vec<String>) -> Vec<Value> {
    let mut child = spawn(args, map);
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        for line in lines {
            writeln!(stdin, "{line}").unwrap();
        }
    });
    let stdout = child.stdout.take().unwrap();
    let replies: Vec<Value> = BufReader::new(stdout)
        .lines()
        .map(|l| {
            let l = l.unwrap();
            serde_json::from_str(&l).unwrap_or_else(|e| panic!("not JSON: {l}: {e}"))
        })
        .collect();
    writer.join().unwrap();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "stream failed: {stderr}");
    replies
}

/// A route of 40 frames, then a revisit of frames 5..35: the sequence score has loops to find.
fn route_with_revisit(n: usize) -> Vec<Vec<f64>> {
    (0..40)
        .chain(5..35)
        .map(|k| descriptor(1000 + k, n))
        .collect()
}

#[test]
fn split_streams_answer_exactly_as_one_stream() {
    let frames = route_with_revisit(8);
    let lines: Vec<String> = frames
        .iter()
        .enumerate()
        .map(|(k, d)| frame(&format!("f{k}"), d))
        .collect();
    let args = ["--descriptor", "file", "--window", "3", "--save-every", "4"];
    let dir = tempfile::tempdir().unwrap();
    let whole_map = dir.path().join("whole.map");
    let whole = run_threaded(&args, Some(&whole_map), lines.clone());
    assert_eq!(whole.len(), frames.len());
    let accepted = whole.iter().filter(|r| r["accepted"] == true).count();
    assert!(
        accepted > 0,
        "the revisit was never accepted: nothing to compare"
    );
    for splits in [vec![1, 45], vec![9, 38, 41, 60]] {
        let map = dir.path().join(format!("split-{}.map", splits.len()));
        let mut replies = Vec::new();
        let mut start = 0;
        for &end in splits.iter().chain([lines.len()].iter()) {
            replies.extend(run_threaded(&args, Some(&map), lines[start..end].to_vec()));
            start = end;
        }
        assert_eq!(replies.len(), whole.len());
        for (a, b) in replies.iter().zip(&whole) {
            for field in [
                "id",
                "frame",
                "hypothesis_id",
                "hypothesis_frame",
                "accepted",
                "keyframe",
                "status",
            ] {
                assert_eq!(a[field], b[field], "split at {splits:?}: {field} of {b}");
            }
            let (x, y) = (a["score"].as_f64().unwrap(), b["score"].as_f64().unwrap());
            assert!(
                (x - y).abs() <= 1e-12,
                "split at {splits:?}: score {x} vs {y} at {b}"
            );
        }
        assert_eq!(
            PlaceMap::load(&map).unwrap(),
            PlaceMap::load(&whole_map).unwrap(),
            "split at {splits:?}: the maps differ"
        );
    }
}

/// A shorter version of the soak (`studies/src/bin/stream_soak.rs` runs 100,000 lines): 3,000 lines,
/// 1 % malformed, one answer per line in order, errors exactly on the malformed lines.
#[test]
fn a_long_stream_with_malformed_lines_answers_every_line_in_order() {
    let total = 3000;
    let lines: Vec<String> = (0..total)
        .map(|k| {
            if k % 100 == 37 {
                format!("{{\"id\": \"bad{k}\", \"descriptor\": [1, 2,")
            } else {
                frame(&format!("f{k}"), &descriptor(k as u64, 8))
            }
        })
        .collect();
    let replies = run_threaded(&["--descriptor", "file", "--method", "nn"], None, lines);
    assert_eq!(replies.len(), total, "one answer per line");
    let mut frame_index = 0;
    for (k, reply) in replies.iter().enumerate() {
        if k % 100 == 37 {
            assert_eq!(reply["line"], k + 1, "{reply}");
            assert!(reply["error"].as_str().unwrap().contains("malformed JSON"));
        } else {
            assert_eq!(reply["id"], format!("f{k}"), "answers in input order");
            assert_eq!(reply["frame"], frame_index);
            frame_index += 1;
        }
    }
}

#[test]
fn frames_processed_in_parallel_batches_answer_exactly_as_one_by_one() {
    // 1,400 frames (several blocks of parallel chunks), a revisit of 600 of them, and random
    // frames on the way back so that the adaptive exclusion and the map both move.
    let frames: Vec<Vec<f64>> = (0..700u64)
        .chain((100..700).map(|k| if k % 7 == 0 { 5000 + k } else { k }))
        .chain(900..1000)
        .map(|k| descriptor(20_000 + k, 16))
        .collect();
    let settings = LoopSettings::default();
    let mut one = LoopDetector::new(settings.clone(), 16).unwrap();
    let single: Vec<LoopRecord> = frames
        .iter()
        .map(|d| untimed(one.process(d).unwrap()))
        .collect();
    assert!(
        single.iter().filter(|r| r.accepted).count() >= 100,
        "the revisit was hardly accepted: nothing to compare"
    );
    for segments in [vec![frames.len()], vec![1, 63, 200, 513, 64, 1]] {
        let mut batch = LoopDetector::new(settings.clone(), 16).unwrap();
        let mut records = Vec::new();
        let mut start = 0;
        for length in segments.iter().chain([frames.len()].iter()) {
            let end = (start + length).min(frames.len());
            let mut told = 0;
            let out = batch
                .process_batch(&frames[start..end], |k| told += k)
                .unwrap();
            assert_eq!(told, end - start, "progress told of every frame");
            records.extend(out.into_iter().map(untimed));
            start = end;
        }
        assert_eq!(records.len(), single.len());
        for (a, b) in records.iter().zip(&single) {
            assert_eq!(a, b, "segments {segments:?}: frame {}", b.frame);
        }
        assert_eq!(batch.state(), one.state(), "segments {segments:?}");
    }
    // Located against a fixed map (what `match` does): the same, in any segments.
    let mut reference = LoopDetector::new(settings.clone(), 16).unwrap();
    for d in &frames[..700] {
        reference.insert_reference(d).unwrap();
    }
    let queries = &frames[700..];
    let mut one_by_one = reference.clone();
    let located: Vec<LoopRecord> = (queries.iter())
        .map(|d| untimed(one_by_one.locate(d).unwrap()))
        .collect();
    for segment in [queries.len(), 130] {
        let mut batch = reference.clone();
        let records: Vec<LoopRecord> = (queries.chunks(segment))
            .flat_map(|part| batch.locate_batch(part, |_| {}).unwrap())
            .map(untimed)
            .collect();
        assert_eq!(records, located, "located in segments of {segment}");
    }
    // A bad descriptor inside a batch: the frames before it are processed as one by one.
    let mut batch = LoopDetector::new(settings.clone(), 16).unwrap();
    let mut broken = frames[..900].to_vec();
    broken[700][3] = f64::NAN;
    let error = batch.process_batch(&broken, |_| {}).unwrap_err();
    assert_eq!(error.frame(), Some(700), "{error}");
    let mut before = LoopDetector::new(settings, 16).unwrap();
    for d in &frames[..700] {
        before.process(d).unwrap();
    }
    assert_eq!(batch.frames(), 700);
    assert_eq!(batch.state(), before.state());
}

/// A map's settings stand: a stream continuing a map built with other settings decides with
/// the map's and saves them back, unless a flag overrides one (issue 23's new-user trial: a map
/// built with `--decision score --slack place --tau 0.084` came back as the defaults).
#[test]
fn a_stream_keeps_the_settings_of_the_map_it_continues() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("m.map");
    let n = 16;
    let lines = |from: u64, to: u64| -> Vec<String> {
        (from..to)
            .map(|k| frame(&format!("f{k}"), &descriptor(k, n)))
            .collect()
    };
    let built = ["--decision", "score", "--slack", "place", "--tau", "0.084"];
    run(&built, Some(&map), &lines(0, 20));
    let stored = |path: &Path| -> LoopSettings {
        LoopSettings::from_json(&PlaceMap::load(path).unwrap().settings_json).unwrap()
    };
    let first = stored(&map);
    assert_eq!(first.tau, 0.084);
    run(&[], Some(&map), &lines(20, 25));
    assert_eq!(
        stored(&map),
        first,
        "a stream without flags keeps the map's settings"
    );
    run(&["--tau", "0.3"], Some(&map), &lines(25, 30));
    let overridden = stored(&map);
    assert_eq!(overridden.tau, 0.3);
    assert_eq!(
        LoopSettings {
            tau: first.tau,
            ..overridden
        },
        first,
        "only the flag given changes"
    );
}
