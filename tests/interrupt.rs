//! Interrupt and resume, on the real binary: SIGINT and SIGTERM at seeded random points of a
//! long `loops --map` run (some of them a second signal while the map is being saved) leave a
//! map that loads, and `--resume` then ends at the very map and detections of one uninterrupted
//! run; a re-run without `--resume` is refused and leaves the map's bytes alone; `stream`
//! stopped by SIGTERM while a line is half read saves what it answered; `keyframes --map`
//! resumes to the same keyframes. Signals are sent with the system's `kill`; random points come
//! from a seeded generator and scale with a measured uninterrupted run (nothing is timed).

use crate::common;

use l1place::datasets::PlaceMap;
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// The workload: the synthetic world at twice its frame density (1,000 frames).
const WORLD: [&str; 6] = [
    "synthetic",
    "--descriptor",
    "thumb:8x6",
    "--density",
    "2",
    "--window",
];
const WINDOW: &str = "10";

/// splitmix64: a seeded source of random points.
struct Random(u64);

impl Random {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn s(path: &Path) -> &str {
    path.to_str().expect("UTF-8 temp path")
}

fn loops_args(map: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let mut args: Vec<String> = ["loops"].iter().map(|a| a.to_string()).collect();
    args.extend(WORLD.iter().map(|a| a.to_string()));
    args.push(WINDOW.into());
    args.extend(["--map", s(map), "--out", s(out)].map(String::from));
    args.extend(extra.iter().map(|a| a.to_string()));
    args
}

fn spawn(args: &[String]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_l1place"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs")
}

/// Runs to the end; the exit status and stderr.
fn run(args: &[String]) -> (ExitStatus, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_l1place"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the binary runs");
    (
        out.status,
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// Sends `signal` (`INT`, `TERM`) to `pid` with the system's kill.
fn send(pid: u32, signal: &str) {
    let _ = Command::new("kill")
        .args(["-s", signal, &pid.to_string()])
        .status();
}

fn code(signal: &str) -> i32 {
    match signal {
        "INT" => 130,
        "TERM" => 143,
        other => panic!("no code for {other}"),
    }
}

/// The rows of detections.csv by frame, without the timing and ground-truth columns (a
/// continued run has no ground truth to mark `correct` with).
fn detections(out: &Path) -> BTreeMap<usize, String> {
    let Ok(text) = std::fs::read_to_string(out.join("detections.csv")) else {
        return BTreeMap::new();
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).expect(name);
    let (frame_at, correct, solve_ms) = (at("frame"), at("correct"), at("solve_ms"));
    lines
        .map(|line| {
            let cells: Vec<&str> = line.split(',').collect();
            assert_eq!(cells.len(), header.len(), "detections row {line}");
            let frame = cells[frame_at].parse().expect("frame index");
            let kept: Vec<&str> = cells
                .iter()
                .enumerate()
                .filter(|(k, _)| *k != correct && *k != solve_ms)
                .map(|(_, c)| *c)
                .collect();
            (frame, kept.join(","))
        })
        .collect()
}

fn summary(out: &Path) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(out.join("summary.json")).ok()?;
    Some(serde_json::from_str(&text).expect("summary.json parses"))
}

/// Temporary files a save left beside `map`.
fn temporaries(map: &Path) -> Vec<PathBuf> {
    let name = map.file_name().unwrap().to_string_lossy().into_owned();
    std::fs::read_dir(map.parent().unwrap())
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|f| f.to_string_lossy().starts_with(&format!(".{name}.tmp")))
        })
        .collect()
}

/// How one interrupted run is stopped.
#[derive(Debug, Clone, Copy)]
enum Plan {
    /// One signal after the delay.
    Once,
    /// One signal, then a second the moment the final save's temporary file appears.
    InFinalSave,
    /// Two signals back to back the moment the map file grows (an append segment was written
    /// and is being synced): the second aborts inside the save.
    InAppend,
}

/// When the first signal is sent.
#[derive(Debug, Clone, Copy)]
enum Point {
    /// Once the map file holds this many bytes.
    Progress(u64),
    /// This long after the start (while the frames are still being described).
    Early(Duration),
}

/// What one trial saw.
struct Trial {
    interrupted: bool,
    map_loaded: bool,
    caught_in_save: bool,
}

/// One interrupted run and its resumption, checked against the uninterrupted reference.
fn trial(
    dir: &Path,
    k: usize,
    plan: Plan,
    signal: &str,
    point: Point,
    reference: (&[u8], &BTreeMap<usize, String>),
) -> Trial {
    let map = dir.join(format!("m{k}.map"));
    let out = dir.join(format!("cut{k}"));
    // Intermediate saves at multiples of 64 frames, where the solver starts afresh anyway.
    let extra: &[&str] = &["--save-every", "64"];
    let mut child = spawn(&loops_args(&map, &out, extra));
    let pid = child.id();
    match point {
        // A point of the run's progress: the map file (grown by a save every 64 frames) has
        // reached this many bytes; the signal then lands somewhere in the frames after it.
        Point::Progress(bytes) => {
            while child.try_wait().expect("wait").is_none()
                && std::fs::metadata(&map).map_or(0, |m| m.len()) < bytes
            {
                std::thread::sleep(Duration::from_micros(500));
            }
        }
        Point::Early(delay) => std::thread::sleep(delay),
    }
    let mut caught_in_save = false;
    let second = if signal == "INT" { "TERM" } else { "INT" };
    match plan {
        Plan::Once => send(pid, signal),
        Plan::InAppend => {
            let size = |m: &Path| std::fs::metadata(m).map_or(0, |m| m.len());
            let before = size(&map);
            while child.try_wait().expect("wait").is_none() {
                if size(&map) > before {
                    caught_in_save = true;
                    break;
                }
                std::thread::sleep(Duration::from_micros(100));
            }
            send(pid, signal);
            send(pid, second);
        }
        Plan::InFinalSave => {
            send(pid, signal);
            let temp = dir.join(format!(".m{k}.map.tmp{pid}"));
            let patience = Instant::now();
            while child.try_wait().expect("wait").is_none()
                && patience.elapsed() < Duration::from_secs(60)
            {
                if temp.exists() {
                    send(pid, second);
                    caught_in_save = true;
                    break;
                }
                std::thread::sleep(Duration::from_micros(200));
            }
        }
    }
    let output = child.wait_with_output().expect("the run ends");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!stderr.contains("panicked"), "trial {k} panicked: {stderr}");
    let status = output.status.code();
    let allowed = [Some(0), Some(code(signal)), Some(code(second))];
    assert!(
        allowed.contains(&status),
        "trial {k} ({plan:?}, {signal}) exited with {status:?}: {stderr}"
    );
    let interrupted = status != Some(0);
    // The map, if one was written yet, loads.
    let map_loaded = match PlaceMap::open(&map) {
        Ok(Some(_)) => true,
        Ok(None) => false,
        Err(e) => panic!("trial {k}: the interrupted map does not load: {e}"),
    };
    let cut = detections(&out);
    if let Some(summary) = summary(&out) {
        let frames = summary["frames"].as_u64().unwrap() as usize;
        assert_eq!(frames, cut.len(), "trial {k}: summary frames vs detections");
        if frames < reference.1.len() {
            assert_eq!(summary["interrupted"], true, "trial {k}: {summary}");
        }
    }

    let again = dir.join(format!("resume{k}"));
    let (resumed, stderr) = run(&loops_args(&map, &again, &["--resume"]));
    assert!(resumed.success(), "trial {k}: resume failed: {stderr}");
    let bytes = std::fs::read(&map).expect("the resumed map");
    assert!(
        bytes == reference.0,
        "trial {k} ({plan:?}, {signal}): the resumed map differs from one run"
    );
    assert!(temporaries(&map).is_empty(), "trial {k}: temporaries left");
    let rest = detections(&again);
    for (frame, row) in cut.iter().chain(&rest) {
        assert_eq!(
            Some(row),
            reference.1.get(frame),
            "trial {k}: detection of frame {frame}"
        );
    }
    let overlap = cut.keys().filter(|f| rest.contains_key(f)).count();
    assert_eq!(overlap, 0, "trial {k}: frames processed twice");
    // Frames saved by an aborted run (a second signal) have no detections row of their own;
    // every other frame is reported exactly once.
    let reported = cut.len() + rest.len();
    match plan {
        Plan::Once => assert_eq!(reported, reference.1.len(), "trial {k}: frames lost"),
        _ => assert!(reported <= reference.1.len()),
    }
    Trial {
        interrupted,
        map_loaded,
        caught_in_save,
    }
}

/// The target: 20 interruptions by SIGINT / SIGTERM at random points (8 of them aimed
/// at saves) → 20 maps that load, each resumed to the map and detections of one run.
#[test]
fn twenty_interruptions_resume_to_one_uninterrupted_run() {
    let dir = tempfile::tempdir().unwrap();
    let reference_map = dir.path().join("reference.map");
    let reference_out = dir.path().join("reference");
    let (status, stderr) = run(&loops_args(&reference_map, &reference_out, &[]));
    assert!(status.success(), "{stderr}");
    let bytes = std::fs::read(&reference_map).unwrap();
    let rows = detections(&reference_out);

    let mut random = Random(28);
    let (mut interrupted, mut loaded, mut in_save) = (0, 0, 0);
    for k in 0..20 {
        let signal = if k % 2 == 0 { "INT" } else { "TERM" };
        let plan = match k {
            0..12 => Plan::Once,
            12..16 => Plan::InFinalSave,
            _ => Plan::InAppend,
        };
        // Mostly while frames are processed; a few while they are still described.
        let point = if k % 7 == 3 {
            Point::Early(Duration::from_millis(random.next() % 50))
        } else {
            Point::Progress((bytes.len() as f64 * (0.05 + 0.75 * random.unit())) as u64)
        };
        let seen = trial(dir.path(), k, plan, signal, point, (&bytes, &rows));
        interrupted += usize::from(seen.interrupted);
        loaded += usize::from(seen.map_loaded);
        in_save += usize::from(seen.caught_in_save);
    }
    eprintln!(
        "interrupt: 20 runs, {interrupted} stopped by a signal, {loaded} left a map that loads \
         (the others were stopped before their first save), {in_save} of 8 aimed at saves sent \
         their second signal while a save was seen under way; all 20 resumed to the reference \
         map and detections"
    );
}

#[test]
fn a_rerun_without_resume_is_refused_and_leaves_the_map_alone() {
    let dir = tempfile::tempdir().unwrap();
    let map = dir.path().join("m.map");
    let source = dir.path().join("frames.npy");
    let data: Vec<f64> = (0..40 * 6)
        .map(|k| ((k * 7919 % 101) as f64) / 101.0 + 0.01)
        .collect();
    l1place::datasets::write_npy(
        &source,
        &l1place::datasets::FeatureMatrix {
            rows: 6,
            cols: 40,
            data,
        },
        l1place::datasets::Orientation::ColumnPerFrame,
    )
    .unwrap();
    let args = |out: &str, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = ["loops", s(&source), "--window", "3", "--map", s(&map)]
            .map(String::from)
            .to_vec();
        a.extend(["--out".to_string(), s(&dir.path().join(out)).to_string()]);
        a.extend(extra.iter().map(|e| e.to_string()));
        a
    };
    let (status, stderr) = run(&args("first", &[]));
    assert!(status.success(), "{stderr}");
    let before = std::fs::read(&map).unwrap();
    let first_frames = PlaceMap::load(&map).unwrap().state.frames;
    let (status, stderr) = run(&args("second", &[]));
    assert!(!status.success(), "a re-run was accepted");
    let lines: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].contains("matrix:0") && lines[0].contains("--resume"),
        "{stderr}"
    );
    assert_eq!(std::fs::read(&map).unwrap(), before, "the map changed");
    // --resume has nothing left to do and keeps the bytes; --allow-duplicates adds them again.
    let (status, stderr) = run(&args("third", &["--resume"]));
    assert!(status.success(), "{stderr}");
    assert_eq!(std::fs::read(&map).unwrap(), before);
    let (status, stderr) = run(&args("fourth", &["--allow-duplicates"]));
    assert!(status.success(), "{stderr}");
    let doubled = PlaceMap::load(&map).unwrap();
    assert_eq!(doubled.state.frames, 2 * first_frames);
}

fn descriptor(random: &mut Random, n: usize) -> Vec<f64> {
    (0..n).map(|_| random.unit() + 0.01).collect()
}

fn frame_line(id: &str, d: &[f64]) -> String {
    serde_json::json!({"id": id, "descriptor": d}).to_string()
}

/// The answer lines of a stream without their timing.
fn untimed(line: &str) -> serde_json::Value {
    let mut value: serde_json::Value = serde_json::from_str(line).expect("a JSON answer");
    if let Some(object) = value.as_object_mut() {
        object.remove("solve_ms");
    }
    value
}

/// Streams `lines` and returns the answers (stdin closed at the end).
fn stream_all(map: &Path, lines: &[String], extra: &[&str]) -> Vec<serde_json::Value> {
    let mut child = Command::new(env!("CARGO_BIN_EXE_l1place"))
        .args(["stream", "--map", s(map)])
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let text: String = lines.iter().map(|l| format!("{l}\n")).collect();
    let writer = std::thread::spawn(move || stdin.write_all(text.as_bytes()));
    let output = child.wait_with_output().unwrap();
    writer.join().unwrap().unwrap();
    assert!(output.status.success());
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .map(untimed)
        .collect()
}

#[test]
fn stream_stopped_while_a_line_is_half_read_saves_what_it_answered() {
    let dir = tempfile::tempdir().unwrap();
    let mut random = Random(7);
    let route: Vec<Vec<f64>> = (0..40).map(|_| descriptor(&mut random, 16)).collect();
    let lines: Vec<String> = (0..120)
        .map(|k| frame_line(&format!("f{k}"), &route[k % 40]))
        .collect();
    let whole_map = dir.path().join("whole.map");
    let whole = stream_all(&whole_map, &lines, &[]);
    for (trial, signal) in ["TERM", "INT", "TERM"].iter().enumerate() {
        let map = dir.path().join(format!("cut{trial}.map"));
        let cut = 10 + (random.next() % 90) as usize;
        let mut child = Command::new(env!("CARGO_BIN_EXE_l1place"))
            .args(["stream", "--map", s(&map), "--save-every", "7"])
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut stdin = child.stdin.take().unwrap();
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut answers = Vec::new();
        for line in &lines[..cut] {
            writeln!(stdin, "{line}").unwrap();
            stdin.flush().unwrap();
            let mut answer = String::new();
            stdout.read_line(&mut answer).unwrap();
            answers.push(untimed(&answer));
        }
        // Half of the next line, then the signal, with stdin still open.
        let next = &lines[cut];
        stdin.write_all(&next.as_bytes()[..next.len() / 2]).unwrap();
        stdin.flush().unwrap();
        send(child.id(), signal);
        let status = child.wait().unwrap();
        assert_eq!(
            status.code(),
            Some(code(signal)),
            "stream under SIG{signal}"
        );
        let mut rest = String::new();
        std::io::Read::read_to_string(&mut stdout, &mut rest).unwrap();
        assert!(rest.trim().is_empty(), "the half line was answered: {rest}");
        drop(stdin);
        let saved = PlaceMap::load(&map).unwrap();
        assert_eq!(
            saved.state.frames, cut,
            "frames in the map after SIG{signal}"
        );
        assert_eq!(answers, whole[..cut]);
        // Resuming with every line again skips what the map holds and answers the rest as one
        // stream would.
        let resumed = stream_all(&map, &lines, &["--resume"]);
        assert_eq!(resumed.len(), lines.len());
        for (k, answer) in resumed.iter().enumerate() {
            if k < cut {
                assert_eq!(answer["skipped"], "already in the map", "line {k}");
            } else {
                assert_eq!(answer, &whole[k], "line {k}");
            }
        }
        assert_eq!(
            std::fs::read(&map).unwrap(),
            std::fs::read(&whole_map).unwrap(),
            "the resumed stream's map"
        );
    }
}

#[test]
fn keyframes_interrupted_then_resumed_keep_the_keyframes_of_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let args = |map: &Path, out: &Path, extra: &[&str]| -> Vec<String> {
        let mut a: Vec<String> = [
            "keyframes",
            "synthetic",
            "--descriptor",
            "thumb:8x6",
            "--map",
            s(map),
            "--out",
            s(out),
        ]
        .map(String::from)
        .to_vec();
        a.extend(extra.iter().map(|e| e.to_string()));
        a
    };
    let reference = dir.path().join("reference.map");
    let started = Instant::now();
    let (status, stderr) = run(&args(&reference, &dir.path().join("ref"), &[]));
    let whole = started.elapsed();
    assert!(status.success(), "{stderr}");
    let kept = |out: &Path| -> Vec<String> {
        std::fs::read_to_string(out.join("keyframes.csv"))
            .map(|t| t.lines().skip(1).map(|l| l.to_string()).collect())
            .unwrap_or_default()
    };
    let expected = kept(&dir.path().join("ref"));
    let mut random = Random(3);
    for (k, signal) in ["INT", "TERM"].iter().enumerate() {
        let map = dir.path().join(format!("k{k}.map"));
        let cut_out = dir.path().join(format!("cut{k}"));
        let mut child = spawn(&args(&map, &cut_out, &[]));
        std::thread::sleep(whole.mul_f64(0.3 + 0.6 * random.unit()));
        send(child.id(), signal);
        let status = child.wait().unwrap();
        assert!(
            [Some(0), Some(code(signal))].contains(&status.code()),
            "{status:?}"
        );
        if map.exists() {
            PlaceMap::load(&map).expect("the interrupted keyframe map loads");
        }
        let rest_out = dir.path().join(format!("rest{k}"));
        let (status, stderr) = run(&args(&map, &rest_out, &["--resume"]));
        assert!(status.success(), "{stderr}");
        let (got, want) = (
            PlaceMap::load(&map).unwrap(),
            PlaceMap::load(&reference).unwrap(),
        );
        assert_eq!(got.ids, want.ids, "keyframe ids");
        assert_eq!(got.sources, want.sources, "keyframe map sources");
        assert_eq!(got.state.frames, want.state.frames, "keyframe map frames");
        assert_eq!(got.state.columns.len(), want.state.columns.len());
        let worst = got
            .state
            .columns
            .iter()
            .zip(&want.state.columns)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        assert!(
            got.state == want.state,
            "keyframe map state (columns differ by {worst:e})"
        );
        assert!(
            std::fs::read(&map).unwrap() == std::fs::read(&reference).unwrap(),
            "keyframe map bytes"
        );
        // Frame numbers restart in a continued run: compare what each row says past its number.
        let strip = |rows: Vec<String>| -> Vec<String> {
            rows.into_iter()
                .map(|r| r.split_once(',').map(|(_, rest)| rest.to_string()).unwrap())
                .collect()
        };
        let mut both = strip(kept(&cut_out));
        both.extend(strip(kept(&rest_out)));
        let want = strip(expected.clone());
        assert_eq!(both.len(), want.len(), "keyframe rows");
        // The same file and decision; the share to rounding (the selector's solver starts
        // without the warm start of the frames before the stop).
        for (a, b) in both.iter().zip(&want) {
            let (a, b): (Vec<&str>, Vec<&str>) = (a.split(',').collect(), b.split(',').collect());
            assert_eq!((a[0], a[2]), (b[0], b[2]), "keyframe row {a:?} vs {b:?}");
            let (x, y): (f64, f64) = (a[1].parse().unwrap(), b[1].parse().unwrap());
            assert!((x - y).abs() <= 1e-9, "innovation share {x} vs {y}");
        }
    }
}

/// Image frames are known by their file and its content: a run over the first 64 images of a
/// real folder, then the whole folder with `--resume`, ends with the map of one run over the
/// folder; the same folder again without `--resume` is refused naming its first image.
#[test]
fn image_frames_resume_by_file_and_content() {
    let Some(corridor) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let mut images: Vec<PathBuf> = std::fs::read_dir(&corridor)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "jpg"))
        .collect();
    let number = |p: &PathBuf| -> u64 {
        p.file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.parse().ok())
            .unwrap_or(u64::MAX)
    };
    images.sort_by_key(number);
    assert!(
        images.len() > 64,
        "the corridor has {} images",
        images.len()
    );
    let loops = |sources: &[&str], map: &Path, out: &str, extra: &[&str]| {
        let mut args: Vec<String> = vec!["loops".into()];
        args.extend(sources.iter().map(|s| s.to_string()));
        args.extend(["--descriptor", "thumb:8x6", "--map", s(map), "--out"].map(String::from));
        args.push(s(&dir.path().join(out)).to_string());
        args.extend(extra.iter().map(|e| e.to_string()));
        run(&args)
    };
    let folder = s(&corridor);
    let whole = dir.path().join("whole.map");
    let (status, stderr) = loops(&[folder], &whole, "whole", &[]);
    assert!(status.success(), "{stderr}");
    let split = dir.path().join("split.map");
    let first: Vec<&str> = images[..64].iter().map(|p| s(p)).collect();
    let (status, stderr) = loops(&first, &split, "first", &[]);
    assert!(status.success(), "{stderr}");
    let before = std::fs::read(&split).unwrap();
    let (status, stderr) = loops(&[folder], &split, "refused", &[]);
    assert!(!status.success());
    assert!(stderr.contains(s(&images[0])), "{stderr}");
    assert!(
        std::fs::read(&split).unwrap() == before,
        "a refused run changed the map"
    );
    let (status, stderr) = loops(&[folder], &split, "rest", &["--resume"]);
    assert!(status.success(), "{stderr}");
    let summary = summary(&dir.path().join("rest")).unwrap();
    assert_eq!(summary["resumed_skipped"], 64);
    assert!(
        std::fs::read(&split).unwrap() == std::fs::read(&whole).unwrap(),
        "the resumed map differs from one run over the folder"
    );
    let mut rows = detections(&dir.path().join("first"));
    rows.extend(detections(&dir.path().join("rest")));
    let expected = detections(&dir.path().join("whole"));
    assert_eq!(rows.len(), expected.len());
    for (frame, row) in &expected {
        // The first run names its frames as given; compare all but the name.
        let strip = |r: &str| {
            let mut cells: Vec<&str> = r.split(',').collect();
            cells.remove(2);
            cells.join(",")
        };
        assert_eq!(strip(&rows[frame]), strip(row), "frame {frame}");
    }
}
