//! The persistent place map: a saved map loads back identical; every damaged file (truncated,
//! a flipped byte, wrong magic, newer version, absurd header sizes, random garbage) is a typed
//! error, never a panic or a huge allocation, and leaves the file as it was; a 100,000-frame map
//! loads back in little more than its raw bytes; `loops --map` continues a map across runs; and a
//! `loops --save-every 1` run killed with SIGKILL at random moments never leaves a corrupt map.

use crate::common;

use l1place::datasets::map::{ChainState, MapAppender, MapDelta, FORMAT_VERSION, MAGIC};
use l1place::datasets::{write_npy, FeatureMatrix, FrameSource, MapError, Orientation, PlaceMap};
use l1place::features::DescriptorSpec;
use l1place::tasks::loop_closure::{Decision, LoopDetector, LoopSettings, MapState};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------------
// A per-thread allocation meter: the largest single allocation, live bytes and their peak.

struct Metered;

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
    static LIVE: Cell<isize> = const { Cell::new(0) };
    static PEAK: Cell<isize> = const { Cell::new(0) };
}

fn note_alloc(size: usize) {
    let _ = LARGEST.try_with(|c| c.set(c.get().max(size)));
    let _ = LIVE.try_with(|live| {
        let now = live.get() + size as isize;
        live.set(now);
        let _ = PEAK.try_with(|p| p.set(p.get().max(now)));
    });
}

fn note_free(size: usize) {
    let _ = LIVE.try_with(|live| live.set(live.get() - size as isize));
}

// SAFETY: forwards every call to the system allocator unchanged; only counts sizes.
unsafe impl GlobalAlloc for Metered {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note_alloc(layout.size());
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note_alloc(layout.size());
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note_free(layout.size());
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note_free(layout.size());
        note_alloc(new_size);
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Metered = Metered;

/// Runs `f` and returns its result with the largest single allocation it made on this thread.
fn largest_allocation<T>(f: impl FnOnce() -> T) -> (T, usize) {
    LARGEST.with(|c| c.set(0));
    let value = f();
    (value, LARGEST.with(Cell::get))
}

// ---------------------------------------------------------------------------------------------
// Fixtures.

fn rng(seed: u64) -> StdRng {
    StdRng::seed_from_u64(seed)
}

fn unit(rng: &mut StdRng, n: usize) -> Vec<f64> {
    let v: Vec<f64> = (0..n).map(|_| rng.random::<f64>() - 0.5).collect();
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    v.into_iter().map(|x| x / norm).collect()
}

/// A map of `columns` dictionary columns and `pending` window frames of `n` values.
fn sample_map(seed: u64, n: usize, columns: usize, pending: usize) -> PlaceMap {
    let mut r = rng(seed);
    let data: Vec<f64> = (0..columns).flat_map(|_| unit(&mut r, n)).collect();
    let pending_list: Vec<Vec<f64>> = (0..pending).map(|_| unit(&mut r, n)).collect();
    PlaceMap {
        sources: Vec::new(),
        spec: "thumb:8x6".into(),
        ids: (0..columns + pending)
            .map(|k| format!("images/frame-ü-{k}.jpg"))
            .collect(),
        settings_json: serde_json::to_string(&LoopSettings::default()).unwrap(),
        state: MapState {
            dimension: n,
            frames: columns + pending,
            first_frame: 0,
            columns: data,
            pending: pending_list,
            history: Vec::new(),
            explained: Vec::new(),
            chain: Default::default(),
            blocks: Vec::new(),
            null_limits: Vec::new(),
        },
    }
}

/// A saved small map and its bytes.
fn saved_small(dir: &Path) -> (PathBuf, Vec<u8>) {
    let path = dir.join("small.map");
    sample_map(1, 6, 7, 3).save(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

/// Loads `bytes` written to a file, checks the file is unchanged afterwards, and returns the
/// result with the largest allocation the load made.
fn load_bytes(dir: &Path, bytes: &[u8]) -> (Result<PlaceMap, MapError>, usize) {
    let path = dir.join("damaged.map");
    std::fs::write(&path, bytes).unwrap();
    let (result, largest) = largest_allocation(|| PlaceMap::load(&path));
    assert_eq!(
        std::fs::read(&path).unwrap(),
        bytes,
        "load changed the file"
    );
    if let Err(e) = &result {
        assert!(
            e.to_string().contains("damaged.map"),
            "the message names the file: {e}"
        );
    }
    (result, largest)
}

/// Replaces the stored length and checksum so a hand-made file passes both checks.
fn reseal(mut bytes: Vec<u8>) -> Vec<u8> {
    let len = bytes.len() as u64;
    bytes[12..20].copy_from_slice(&len.to_le_bytes());
    let body = bytes.len() - 4;
    let crc = crc32fast::hash(&bytes[..body]);
    bytes[body..].copy_from_slice(&crc.to_le_bytes());
    bytes
}

/// A hand-made header: magic, version, length placeholder, spec, the five counts.
fn header(spec: &str, counts: [u64; 5]) -> Vec<u8> {
    let mut b = MAGIC.to_vec();
    b.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    b.extend_from_slice(&0u64.to_le_bytes());
    b.extend_from_slice(&(spec.len() as u32).to_le_bytes());
    b.extend_from_slice(spec.as_bytes());
    for c in counts {
        b.extend_from_slice(&c.to_le_bytes());
    }
    b
}

const SMALL_ALLOCATION: usize = 1 << 20;

// ---------------------------------------------------------------------------------------------
// The format.

#[test]
fn a_saved_map_loads_back_identical_and_saving_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let map = sample_map(7, 48, 300, 10);
    let path = dir.path().join("a.map");
    map.save(&path).unwrap();
    let loaded = PlaceMap::load(&path).unwrap();
    assert_eq!(loaded, map);
    let again = dir.path().join("b.map");
    loaded.save(&again).unwrap();
    assert_eq!(
        std::fs::read(&path).unwrap(),
        std::fs::read(&again).unwrap()
    );
    assert_eq!(loaded.stored(), 310);
    assert_eq!(loaded.id_of(309), Some("images/frame-ü-309.jpg"));
    let spec: DescriptorSpec = "thumb:8x6".parse().unwrap();
    assert!(loaded.check_spec(&spec).is_ok());
    let other: DescriptorSpec = "hog:64x48".parse().unwrap();
    assert!(matches!(
        loaded.check_spec(&other),
        Err(MapError::SpecMismatch { .. })
    ));
    assert!(matches!(
        loaded.check_dimension(47),
        Err(MapError::DimensionMismatch { map: 48, given: 47 })
    ));
}

#[test]
fn a_detector_restored_from_a_loaded_map_behaves_as_one_restored_from_memory() {
    let dir = tempfile::tempdir().unwrap();
    let settings = LoopSettings {
        window: 4,
        ..LoopSettings::default()
    };
    let mut r = rng(3);
    let walk: Vec<Vec<f64>> = (0..60).map(|_| unit(&mut r, 24)).collect();
    let mut detector = LoopDetector::new(settings.clone(), 24).unwrap();
    for d in &walk[..40] {
        detector.process(d).unwrap();
    }
    let map = PlaceMap {
        sources: Vec::new(),
        spec: "file".into(),
        ids: (0..40).map(|k| k.to_string()).collect(),
        settings_json: "{}".into(),
        state: detector.state(),
    };
    let path = dir.path().join("d.map");
    map.save(&path).unwrap();
    let loaded = PlaceMap::load(&path).unwrap();
    let mut from_file = LoopDetector::from_state(settings.clone(), loaded.state).unwrap();
    let mut from_memory = LoopDetector::from_state(settings, detector.state()).unwrap();
    for d in walk[..10].iter().chain(&walk[40..]) {
        let (a, b) = (
            from_file.process(d).unwrap(),
            from_memory.process(d).unwrap(),
        );
        assert_eq!(
            (a.frame, a.hypothesis, a.accepted),
            (b.frame, b.hypothesis, b.accepted)
        );
        assert_eq!(a.score, b.score);
    }
    assert_eq!(from_file.frames(), 70);
}

#[test]
fn an_inconsistent_map_is_refused_before_writing() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.map");
    let mut map = sample_map(2, 8, 5, 2);
    map.ids.pop();
    assert!(matches!(
        map.save(&path),
        Err(MapError::Inconsistent { .. })
    ));
    assert!(!path.exists());
}

#[test]
fn every_truncation_is_a_typed_error_and_leaves_the_file_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let (_, bytes) = saved_small(dir.path());
    for len in 0..bytes.len() {
        let (result, largest) = load_bytes(dir.path(), &bytes[..len]);
        assert!(
            matches!(result, Err(MapError::Truncated { .. })),
            "length {len}: {result:?}"
        );
        assert!(largest < SMALL_ALLOCATION);
    }
    let mut longer = bytes.clone();
    longer.push(0);
    assert!(matches!(
        load_bytes(dir.path(), &longer).0,
        Err(MapError::TrailingData { .. })
    ));
}

#[test]
fn one_flipped_byte_anywhere_is_detected() {
    let dir = tempfile::tempdir().unwrap();
    let (_, bytes) = saved_small(dir.path());
    for i in 0..bytes.len() {
        for bit in [0u8, 5] {
            let mut damaged = bytes.clone();
            damaged[i] ^= 1 << bit;
            let (result, _) = load_bytes(dir.path(), &damaged);
            let ok = match i {
                0..8 => matches!(result, Err(MapError::BadMagic(_))),
                // A flip to an older version that exists is caught by the checksum.
                8..12 => matches!(
                    result,
                    Err(MapError::NewerVersion { .. }
                        | MapError::UnknownVersion(_)
                        | MapError::ChecksumMismatch { .. })
                ),
                // A shorter stated length moves the checksum: a mismatch, or trailing data.
                12..20 => matches!(
                    result,
                    Err(MapError::Truncated { .. }
                        | MapError::TrailingData { .. }
                        | MapError::Malformed { .. }
                        | MapError::ChecksumMismatch { .. })
                ),
                _ => matches!(result, Err(MapError::ChecksumMismatch { .. })),
            };
            assert!(ok, "byte {i} bit {bit}: {result:?}");
        }
    }
}

#[test]
fn wrong_magic_is_not_a_map() {
    let dir = tempfile::tempdir().unwrap();
    let (_, mut bytes) = saved_small(dir.path());
    bytes[..8].copy_from_slice(b"NOTAMAP\0");
    assert!(matches!(
        load_bytes(dir.path(), &bytes).0,
        Err(MapError::BadMagic(_))
    ));
    let text = b"{\"this\": \"is json\"}\n".to_vec();
    let err = load_bytes(dir.path(), &text).0.unwrap_err();
    assert!(matches!(err, MapError::BadMagic(_)));
    assert!(err.to_string().contains("not an l1place map"), "{err}");
}

#[test]
fn a_stated_length_below_the_smallest_map_is_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let (_, mut bytes) = saved_small(dir.path());
    for stated in [0u64, 3, 4, 20] {
        bytes[12..20].copy_from_slice(&stated.to_le_bytes());
        let err = load_bytes(dir.path(), &bytes).0.unwrap_err();
        assert!(matches!(err, MapError::Malformed { .. }), "{stated}: {err}");
        assert!(err.to_string().contains("smallest map"), "{err}");
    }
}

#[test]
fn a_newer_version_names_both_versions() {
    let dir = tempfile::tempdir().unwrap();
    let (_, mut bytes) = saved_small(dir.path());
    bytes[8..12].copy_from_slice(&(FORMAT_VERSION + 1).to_le_bytes());
    let err = load_bytes(dir.path(), &bytes).0.unwrap_err();
    assert!(
        matches!(err, MapError::NewerVersion { found, supported, .. } if found == FORMAT_VERSION + 1 && supported == FORMAT_VERSION),
        "{err:?}"
    );
    let expected = format!(
        "found {}, this build reads ≤ {}",
        FORMAT_VERSION + 1,
        FORMAT_VERSION
    );
    assert!(err.to_string().contains(&expected), "{err}");
}

#[test]
fn absurd_header_sizes_are_refused_without_allocating() {
    let dir = tempfile::tempdir().unwrap();
    let pad = |mut b: Vec<u8>, len: usize| {
        b.resize(len, 0);
        reseal(b)
    };
    let cases: Vec<(&str, Vec<u8>)> = vec![
        (
            "10^15 columns",
            pad(
                header("thumb:8x6", [48, 7, 0, 1_000_000_000_000_000, 0]),
                200,
            ),
        ),
        (
            "10^15 pending",
            pad(
                header("thumb:8x6", [48, 7, 0, 0, 1_000_000_000_000_000]),
                200,
            ),
        ),
        (
            "u64::MAX dimension",
            pad(header("thumb:8x6", [u64::MAX, 7, 0, 2, 0]), 200),
        ),
        (
            "overflowing counts",
            pad(header("file", [1, 7, 0, u64::MAX, u64::MAX]), 200),
        ),
        (
            "10^6 ids",
            pad(header("file", [1, 7, 0, 1_000_000, 0]), 200),
        ),
        (
            "an overflowing payload",
            pad(header("file", [u64::MAX / 9, 0, 0, 3, 0]), 200),
        ),
        ("a 4 GiB spec", {
            let mut b = header("", [0; 5]);
            b[20..24].copy_from_slice(&u32::MAX.to_le_bytes());
            pad(b, 200)
        }),
        ("a 4 GiB id", {
            let mut b = header("file", [1, 1, 0, 1, 0]);
            b.extend_from_slice(&u32::MAX.to_le_bytes());
            pad(b, 200)
        }),
    ];
    for (name, bytes) in cases {
        let (result, largest) = load_bytes(dir.path(), &bytes);
        assert!(
            matches!(result, Err(MapError::TooLarge { .. })),
            "{name}: {result:?}"
        );
        assert!(
            largest < SMALL_ALLOCATION,
            "{name}: allocated {largest} bytes"
        );
    }
    // Sizes that fit but contents that do not: zero dimension, bad UTF-8, NaN, leftovers.
    let mut zero = header("file", [0, 0, 0, 0, 0]);
    zero.extend_from_slice(&0u32.to_le_bytes());
    let mut utf8 = header("\u{0}", [1, 1, 0, 0, 0]);
    utf8[24] = 0xFF;
    utf8.extend_from_slice(&0u32.to_le_bytes());
    let mut nan = header("file", [1, 1, 0, 1, 0]);
    nan.extend_from_slice(&1u32.to_le_bytes());
    nan.push(b'a');
    nan.extend_from_slice(&0u32.to_le_bytes());
    nan.extend_from_slice(&f64::NAN.to_le_bytes());
    let mut extra = nan.clone();
    let last = extra.len() - 8;
    extra[last..].copy_from_slice(&1.0f64.to_le_bytes());
    extra.extend_from_slice(&0u64.to_le_bytes()); // no history entries
    extra.extend_from_slice(&0u64.to_le_bytes()); // no explained shares
    extra.extend_from_slice(&0u64.to_le_bytes()); // no frame sources
    extra.extend_from_slice(&0u64.to_le_bytes()); // no chain hypothesis
    extra.extend_from_slice(&1u64.to_le_bytes()); // no chain direction
    extra.extend_from_slice(&0u64.to_le_bytes()); // no chain limits
    extra.extend_from_slice(&0u64.to_le_bytes()); // no chain hypotheses
    extra.extend_from_slice(&0u64.to_le_bytes()); // no blocks of atoms
    extra.extend_from_slice(&0u64.to_le_bytes()); // no τ limits
    extra.extend_from_slice(&[0; 3]);
    for (name, mut bytes) in [
        ("zero", zero),
        ("utf8", utf8),
        ("nan", nan),
        ("extra", extra),
    ] {
        bytes.extend_from_slice(&[0; 4]);
        let (result, _) = load_bytes(dir.path(), &reseal(bytes));
        assert!(
            matches!(result, Err(MapError::Malformed { .. })),
            "{name}: {result:?}"
        );
    }
}

#[test]
fn random_garbage_never_panics_nor_allocates_much() {
    let dir = tempfile::tempdir().unwrap();
    let (_, valid) = saved_small(dir.path());
    let mut r = rng(2024);
    for case in 0..400 {
        let len = r.random_range(0..600usize);
        let mut bytes: Vec<u8> = (0..len).map(|_| r.random::<u8>()).collect();
        match case % 4 {
            // Pure noise.
            0 => {}
            // Noise behind a valid prefix, resealed: the parser sees arbitrary fields.
            1 if len >= 24 => {
                bytes[..8].copy_from_slice(&MAGIC);
                bytes[8..12].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
                bytes = reseal(bytes);
            }
            // A valid map with a few bytes after the prefix overwritten, resealed.
            2 | 3 => {
                bytes = valid.clone();
                for _ in 0..r.random_range(1..6usize) {
                    let i = r.random_range(20..bytes.len() - 4);
                    bytes[i] = r.random::<u8>();
                }
                bytes = reseal(bytes);
            }
            _ => {}
        }
        let (result, largest) = load_bytes(dir.path(), &bytes);
        if let Ok(map) = &result {
            assert!(map.inconsistency().is_none(), "case {case}: loaded {map:?}");
        }
        assert!(
            largest < SMALL_ALLOCATION.max(8 * bytes.len()),
            "case {case}: allocated {largest} bytes for {} bytes",
            bytes.len()
        );
    }
}

/// 100,000 frames of 48 values: the loaded map's memory is bounded; the save and load times are
/// printed (their limits live in `studies/src/bin/map_io.rs`, not in a test a loaded machine can miss).
#[test]
fn a_100k_frame_map_loads_back_in_little_more_than_its_raw_bytes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("big.map");
    let (frames, n) = (100_000, 48);
    let map = sample_map(9, n, frames - 10, 10);
    let raw = frames * n * 8;

    let started = Instant::now();
    map.save(&path).unwrap();
    let save = started.elapsed();

    LIVE.with(|l| l.set(0));
    PEAK.with(|p| p.set(0));
    let started = Instant::now();
    let loaded = PlaceMap::load(&path).unwrap();
    let load = started.elapsed();
    let live = LIVE.with(Cell::get) as f64;
    let peak = PEAK.with(Cell::get) as f64;
    let size = std::fs::metadata(&path).unwrap().len();
    eprintln!(
        "100k x 48 map: file {:.1} MB, save {:.0} ms, load {:.0} ms, loaded map {:.1} MB \
         ({:.3}x the raw {:.1} MB of descriptors), peak during load {:.3}x",
        size as f64 / 1e6,
        save.as_secs_f64() * 1e3,
        load.as_secs_f64() * 1e3,
        live / 1e6,
        live / raw as f64,
        raw as f64 / 1e6,
        peak / raw as f64
    );
    assert_eq!(loaded, map);
    assert!(live < 1.5 * raw as f64, "loaded map holds {live} bytes");
}

// ---------------------------------------------------------------------------------------------
// `loops --map` end to end.

fn l1place() -> Command {
    Command::new(env!("CARGO_BIN_EXE_l1place"))
}

/// Writes frames (each of the same length) as a row-per-frame `.npy`.
fn write_frames(path: &Path, frames: &[Vec<f64>]) {
    let matrix = FeatureMatrix {
        rows: frames[0].len(),
        cols: frames.len(),
        data: frames.concat(),
    };
    write_npy(path, &matrix, Orientation::RowPerFrame).unwrap();
}

/// A smooth random walk on the sphere: consecutive frames are similar, distant ones are not.
fn walk(seed: u64, frames: usize, n: usize) -> Vec<Vec<f64>> {
    let mut r = rng(seed);
    let mut x = unit(&mut r, n);
    (0..frames)
        .map(|_| {
            let step = unit(&mut r, n);
            let next: Vec<f64> = x.iter().zip(&step).map(|(a, b)| a + 0.35 * b).collect();
            let norm = next.iter().map(|v| v * v).sum::<f64>().sqrt();
            x = next.into_iter().map(|v| v / norm).collect();
            x.clone()
        })
        .collect()
}

fn run_ok(cmd: &mut Command) -> String {
    let out = cmd.output().unwrap();
    assert!(
        out.status.success(),
        "failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn a_second_loops_run_detects_loops_against_the_first_runs_frames() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let route = walk(11, 150, 48);
    let mut r = rng(12);
    // The second run revisits frames 30..80 of the first, with noise.
    let revisit: Vec<Vec<f64>> = route[30..80]
        .iter()
        .map(|f| {
            let noise = unit(&mut r, 48);
            f.iter().zip(&noise).map(|(a, b)| a + 0.05 * b).collect()
        })
        .collect();
    write_frames(&d.join("first.npy"), &route);
    write_frames(&d.join("second.npy"), &revisit);
    let map = d.join("route.map");
    let loops = |source: &str, out: &str| {
        run_ok(
            l1place()
                .arg("loops")
                .arg(d.join(source))
                .args(["--descriptor", "file", "--window", "5", "--json"])
                .arg("--map")
                .arg(&map)
                .arg("--out")
                .arg(d.join(out)),
        )
    };
    loops("first.npy", "one");
    let first = PlaceMap::load(&map).unwrap();
    assert_eq!(first.state.frames, 150);
    assert_eq!(first.ids.len(), 150);
    assert_eq!(first.spec, "file");
    let summary: serde_json::Value = serde_json::from_str(&loops("second.npy", "two")).unwrap();
    assert_eq!(summary["map"]["frames_before"], 150);
    assert_eq!(summary["map"]["frames_after"], 200);
    let second = PlaceMap::load(&map).unwrap();
    assert_eq!(second.state.frames, 200);
    assert_eq!(&second.ids[..150], &first.ids[..]);

    let detections = std::fs::read_to_string(d.join("two/detections.csv")).unwrap();
    let mut rows = 0;
    let mut right = 0;
    for line in detections.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let frame: usize = f[1].parse().unwrap();
        assert_eq!(frame, 150 + rows, "frame indices continue from the map");
        rows += 1;
        if let Ok(h) = f[3].parse::<usize>() {
            if (h as i64 - (30 + frame as i64 - 150)).abs() <= 2 {
                right += 1;
            }
        }
    }
    assert_eq!(rows, 50);
    assert!(
        right >= 45,
        "only {right} of 50 revisits found the first run's frame"
    );
}

#[test]
fn a_map_of_another_descriptor_is_refused_and_left_untouched() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_frames(&d.join("a.npy"), &walk(1, 40, 48));
    write_frames(&d.join("short.npy"), &walk(2, 40, 12));
    let map = d.join("a.map");
    run_ok(
        l1place()
            .arg("loops")
            .arg(d.join("a.npy"))
            .args(["--descriptor", "file", "--map"])
            .arg(&map)
            .arg("--out")
            .arg(d.join("out")),
    );
    let before = std::fs::read(&map).unwrap();
    let fails = |args: &[&std::ffi::OsStr], needle: &str| {
        let out = l1place().args(args).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success());
        assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
        assert!(stderr.contains(needle), "expected {needle:?}: {stderr}");
        assert_eq!(std::fs::read(&map).unwrap(), before, "the map was touched");
    };
    let (map_s, out_s) = (map.as_os_str(), d.join("o2"));
    let a = d.join("a.npy");
    let short = d.join("short.npy");
    fails(
        &[
            "loops".as_ref(),
            a.as_os_str(),
            "--descriptor".as_ref(),
            "thumb:8x6".as_ref(),
            "--map".as_ref(),
            map_s,
        ],
        "built with descriptor file",
    );
    fails(
        &[
            "loops".as_ref(),
            short.as_os_str(),
            "--descriptor".as_ref(),
            "file".as_ref(),
            "--map".as_ref(),
            map_s,
            "--out".as_ref(),
            out_s.as_os_str(),
        ],
        "48 values",
    );
    fails(
        &[
            "loops".as_ref(),
            a.as_os_str(),
            "--descriptor".as_ref(),
            "file".as_ref(),
            "--map".as_ref(),
            map_s,
            "--gt".as_ref(),
            "aligned:2".as_ref(),
        ],
        "--gt cannot be combined with --map",
    );
    std::fs::write(&map, b"garbage").unwrap();
    let garbage = std::fs::read(&map).unwrap();
    let out = l1place()
        .arg("loops")
        .arg(&a)
        .args(["--descriptor", "file", "--map"])
        .arg(&map)
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("not an l1place map"));
    assert_eq!(std::fs::read(&map).unwrap(), garbage);
}

/// A `loops --save-every 1` run killed with SIGKILL at random moments: after every kill the
/// map is absent (never saved yet) or a complete map that loads and passes its checksum, and
/// it never loses frames an earlier run had saved.
#[test]
fn a_killed_run_never_leaves_a_corrupt_map() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let source = d.join("long.npy");
    let mut r = rng(77);
    let frames: Vec<Vec<f64>> = (0..4000).map(|_| unit(&mut r, 48)).collect();
    write_frames(&source, &frames);
    let map = d.join("killed.map");
    let mut saved_frames = 0;
    let mut seen_saved = false;
    for kill in 0..20 {
        let mut child = l1place()
            .arg("loops")
            .arg(&source)
            .args(["--descriptor", "file", "--method", "nn", "--window", "5"])
            // Each run adds the same frames again (this test is about kills, not identity).
            .args(["--allow-duplicates", "--save-every", "1", "--map"])
            .arg(&map)
            .arg("--out")
            .arg(d.join("out"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let delay = r.random_range(5..=300u64);
        std::thread::sleep(Duration::from_millis(delay));
        child.kill().unwrap(); // SIGKILL
        let status = child.wait().unwrap();
        match PlaceMap::load(&map) {
            Ok(loaded) => {
                seen_saved = true;
                assert!(loaded.inconsistency().is_none());
                assert_eq!(loaded.stored(), loaded.state.frames);
                assert!(
                    loaded.state.frames >= saved_frames,
                    "kill {kill}: the map went back from {saved_frames} to {} frames",
                    loaded.state.frames
                );
                saved_frames = loaded.state.frames;
            }
            Err(MapError::Io { source, .. })
                if source.kind() == std::io::ErrorKind::NotFound && !seen_saved => {}
            Err(e) => panic!("kill {kill} after {delay} ms ({status}): {e}"),
        }
    }
    assert!(seen_saved, "no run lived long enough to save");
    // Temporary files left by kills that landed in the middle of a save.
    let interrupted = std::fs::read_dir(d)
        .unwrap()
        .filter(|e| {
            let name = e.as_ref().unwrap().file_name();
            name.to_string_lossy().starts_with(".killed.map.tmp")
        })
        .count();
    eprintln!(
        "after 20 kills the map holds {saved_frames} frames; {interrupted} kills interrupted \
         a save"
    );
    // The next run that saves removes them, and continues from every saved frame.
    run_ok(
        l1place()
            .arg("loops")
            .arg(&source)
            .args(["--descriptor", "file", "--method", "nn", "--window", "5"])
            .args(["--allow-duplicates", "--map"])
            .arg(&map)
            .arg("--out")
            .arg(d.join("out")),
    );
    let temporaries = std::fs::read_dir(d)
        .unwrap()
        .filter(|e| {
            let name = e.as_ref().unwrap().file_name();
            name.to_string_lossy().starts_with(".killed.map.tmp")
        })
        .count();
    assert_eq!(temporaries, 0, "temporaries left after a successful save");
    assert_eq!(
        PlaceMap::load(&map).unwrap().state.frames,
        saved_frames + 4000
    );
}

// ---------------------------------------------------------------------------------------------
// One writer, no stale temporaries, append-only saves, exact continuation.

#[test]
fn a_second_writer_is_refused_at_once_naming_the_file_and_the_holder() {
    use l1place::datasets::map::MapLock;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    write_frames(&d.join("a.npy"), &walk(5, 30, 12));
    let map = d.join("held.map");
    let lock = MapLock::acquire(&map).unwrap();
    assert!(matches!(
        MapLock::acquire(&map),
        Err(MapError::Locked { holder: Some(pid), .. }) if pid == std::process::id()
    ));
    for command in [
        vec!["loops", "--descriptor", "file"],
        vec!["stream", "--descriptor", "file"],
        vec!["keyframes", "--descriptor", "file"],
    ] {
        let mut cmd = l1place();
        cmd.arg(command[0]);
        if command[0] != "stream" {
            cmd.arg(d.join("a.npy")).arg("--out").arg(d.join("out"));
        }
        let out = cmd
            .args(&command[1..])
            .arg("--map")
            .arg(&map)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{}: a second writer ran", command[0]);
        common::assert_one_line_error(&stderr, "held.map");
        assert!(
            stderr.contains(&format!("PID {}", std::process::id())),
            "{stderr}"
        );
        assert!(
            !map.exists(),
            "{}: the refused run wrote the map",
            command[0]
        );
    }
    drop(lock);
    run_ok(
        l1place()
            .arg("loops")
            .arg(d.join("a.npy"))
            .args(["--descriptor", "file", "--map"])
            .arg(&map)
            .arg("--out")
            .arg(d.join("out")),
    );
    assert_eq!(PlaceMap::load(&map).unwrap().state.frames, 30);
}

#[test]
fn a_successful_save_removes_temporaries_of_dead_writers_only() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("m.map");
    // PID 4194304 is above Linux's maximum, so no process has it.
    let dead = dir.path().join(".m.map.tmp4194304");
    // PID 1 always runs: its temporary may be a save in progress.
    let alive = dir.path().join(".m.map.tmp1");
    let other = dir.path().join(".other.map.tmp4194304");
    for p in [&dead, &alive, &other] {
        std::fs::write(p, b"partial").unwrap();
    }
    sample_map(4, 6, 3, 1).save(&path).unwrap();
    assert!(!dead.exists(), "the dead writer's temporary is left");
    assert!(other.exists(), "another map's temporary was removed");
    assert!(alive.exists(), "a running writer's temporary was removed");
}

/// A detector run over `walk` with saves after `splits` frames, as separate "runs" that each
/// reload the map from disk, must answer exactly as one uninterrupted detector.
#[test]
fn split_runs_answer_exactly_as_one_uninterrupted_run() {
    use l1place::datasets::map::{MapAppender, MapDelta};
    use l1place::tasks::loop_closure::{Method, Score};
    let dir = tempfile::tempdir().unwrap();
    let route = walk(21, 90, 16);
    let mut r = rng(22);
    // A revisit of frames 10..40 so the sequence score has something to find.
    let frames: Vec<Vec<f64>> = route
        .iter()
        .cloned()
        .chain(route[10..40].iter().map(|f| {
            let noise = unit(&mut r, 16);
            f.iter().zip(&noise).map(|(a, b)| a + 0.05 * b).collect()
        }))
        .collect();
    for method in [Method::L1, Method::Nn] {
        let settings = LoopSettings {
            method,
            window: 3,
            score: Score::Sequence,
            sequence: 5,
            ..LoopSettings::default()
        };
        let mut whole = LoopDetector::new(settings.clone(), 16).unwrap();
        let expected: Vec<_> = frames.iter().map(|f| whole.process(f).unwrap()).collect();
        for splits in [vec![1, 4], vec![7, 50, 93], vec![2, 3, 60, 91, 119]] {
            let path = dir
                .path()
                .join(format!("split-{method:?}-{}.map", splits.len()));
            let mut start = 0;
            let mut got = Vec::new();
            for &end in splits.iter().chain([frames.len()].iter()) {
                let (mut writer, loaded) = MapAppender::open(&path).unwrap();
                let mut ids = loaded.as_ref().map(|m| m.ids.clone()).unwrap_or_default();
                let mut detector = match loaded {
                    Some(map) => LoopDetector::from_state(settings.clone(), map.state).unwrap(),
                    None => LoopDetector::new(settings.clone(), 16).unwrap(),
                };
                for (k, f) in frames[start..end].iter().enumerate() {
                    got.push(detector.process(f).unwrap());
                    ids.push(format!("f{}", start + k));
                    // An intermediate append every 2 frames, then a full save at the end.
                    if k % 2 == 1 && writer.can_append() {
                        let (columns, saved_ids) = writer.saved();
                        let tail = detector.state_from(columns);
                        writer
                            .append(&MapDelta {
                                new_sources: &[],
                                frames: tail.frames,
                                first_frame: tail.first_frame,
                                new_columns: &tail.columns,
                                new_ids: &ids[saved_ids..],
                                pending: &tail.pending,
                                history: &tail.history,
                                explained: &tail.explained,
                                chain: &tail.chain,
                                blocks: &tail.blocks,
                                new_null_limits: &[],
                            })
                            .unwrap();
                        let reread = PlaceMap::load(&path).unwrap();
                        let now = detector.state();
                        assert_eq!(
                            (
                                reread.state.frames,
                                reread.state.first_frame,
                                reread.state.columns.len()
                            ),
                            (now.frames, now.first_frame, now.columns.len())
                        );
                        assert_eq!(reread.state.pending, now.pending, "pending");
                        assert_eq!(reread.state.history, now.history, "history");
                        assert_eq!(reread.state.columns, now.columns, "columns");
                        assert_eq!(reread.ids, ids, "ids");
                    }
                }
                let map = PlaceMap {
                    sources: Vec::new(),
                    spec: "file".into(),
                    ids: ids.clone(),
                    settings_json: "{}".into(),
                    state: detector.state(),
                };
                // Every other run ends on appends alone, the others compact.
                if splits.len() % 2 == 0 || !writer.can_append() {
                    writer.save(&map).unwrap();
                } else {
                    let (columns, saved_ids) = writer.saved();
                    let tail = detector.state_from(columns);
                    writer
                        .append(&MapDelta {
                            new_sources: &[],
                            frames: tail.frames,
                            first_frame: tail.first_frame,
                            new_columns: &tail.columns,
                            new_ids: &ids[saved_ids..],
                            pending: &tail.pending,
                            history: &tail.history,
                            explained: &tail.explained,
                            chain: &tail.chain,
                            blocks: &tail.blocks,
                            new_null_limits: &[],
                        })
                        .unwrap();
                }
                assert_eq!(PlaceMap::load(&path).unwrap(), map);
                start = end;
            }
            assert_eq!(got.len(), expected.len());
            for (a, b) in got.iter().zip(&expected) {
                assert_eq!(
                    (a.frame, a.hypothesis, a.accepted, &a.candidates),
                    (b.frame, b.hypothesis, b.accepted, &b.candidates),
                    "{method:?} split at {splits:?}"
                );
                assert!(
                    (a.score - b.score).abs() <= 1e-12,
                    "{method:?} split at {splits:?}, frame {}: score {} vs {}",
                    a.frame,
                    a.score,
                    b.score
                );
            }
        }
    }
}

#[test]
fn a_torn_segment_is_ignored_and_a_damaged_one_is_refused() {
    use l1place::datasets::map::{MapAppender, MapDelta};
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("seg.map");
    let base = sample_map(8, 6, 5, 2);
    let (mut writer, none) = MapAppender::open(&path).unwrap();
    assert!(none.is_none());
    writer.save(&base).unwrap();
    let base_bytes = std::fs::read(&path).unwrap();
    let mut r = rng(9);
    let new_columns: Vec<f64> = (0..2).flat_map(|_| unit(&mut r, 6)).collect();
    let pending: Vec<Vec<f64>> = (0..2).map(|_| unit(&mut r, 6)).collect();
    let ids = vec!["x".to_string(), "y".to_string()];
    let history = vec![vec![0.0, 0.5, 0.0], vec![0.25; 7]];
    writer
        .append(&MapDelta {
            new_sources: &[],
            frames: 9,
            first_frame: 0,
            new_columns: &new_columns,
            new_ids: &ids,
            pending: &pending,
            history: &history,
            explained: &[],
            chain: &Default::default(),
            blocks: &[],
            new_null_limits: &[],
        })
        .unwrap();
    drop(writer);
    let full = std::fs::read(&path).unwrap();
    let loaded = PlaceMap::load(&path).unwrap();
    assert_eq!(loaded.state.frames, 9);
    assert_eq!(loaded.ids.len(), 9);
    assert_eq!(loaded.state.history, history);
    assert_eq!(
        &loaded.state.columns[base.state.columns.len()..],
        &new_columns[..]
    );
    // Every cut inside the segment is a crash during the append: the base is what loads.
    for len in base_bytes.len()..full.len() {
        let (result, _) = load_bytes(dir.path(), &full[..len]);
        assert_eq!(result.unwrap(), base, "cut at {len}");
    }
    // A flipped byte inside a complete segment is corruption, not a crash.
    for i in base_bytes.len() + 8..full.len() {
        let mut damaged = full.clone();
        damaged[i] ^= 0x10;
        let (result, _) = load_bytes(dir.path(), &damaged);
        let ok = if i < base_bytes.len() + 16 {
            // The segment's length: it now runs past the end (torn: the base loads) or stops
            // short (its checksum or the bytes after it fail).
            match &result {
                Ok(map) => *map == base,
                Err(e) => matches!(
                    e,
                    MapError::ChecksumMismatch { .. } | MapError::TrailingData { .. }
                ),
            }
        } else {
            matches!(result, Err(MapError::ChecksumMismatch { .. }))
        };
        assert!(ok, "byte {i}: {result:?}");
    }
    // The next writer drops a torn tail before appending.
    std::fs::write(&path, &full[..full.len() - 3]).unwrap();
    let (mut writer, loaded) = MapAppender::open(&path).unwrap();
    assert_eq!(loaded.unwrap(), base);
    writer
        .append(&MapDelta {
            new_sources: &[],
            frames: 9,
            first_frame: 0,
            new_columns: &new_columns,
            new_ids: &ids,
            pending: &pending,
            history: &history,
            explained: &[],
            chain: &Default::default(),
            blocks: &[],
            new_null_limits: &[],
        })
        .unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), full);
}

/// Rows (frame, hypothesis, score, accepted, status) of a detections.csv.
fn detection_rows(path: &Path) -> Vec<(usize, String, f64, String, String, f64)> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (frame, hypothesis, score, accepted, status, tau) = (
        at("frame"),
        at("hypothesis"),
        at("score"),
        at("accepted"),
        at("status"),
        at("tau"),
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (
                f[frame].parse().unwrap(),
                f[hypothesis].to_string(),
                f[score].parse().unwrap(),
                f[accepted].to_string(),
                f[status].to_string(),
                f[tau].parse().unwrap(),
            )
        })
        .collect()
}

#[test]
fn split_loops_runs_answer_exactly_as_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // The revisit comes 140 frames later: outside the walk's measured recent past.
    let route = walk(31, 150, 24);
    // A revisit long enough for the null's warm-up of limits to pass before it ends.
    let frames: Vec<Vec<f64>> = route.iter().chain(&route[10..140]).cloned().collect();
    // Also with τ following the run's null, whose limits the map must carry across splits.
    for extra in [&[][..], &["--tau-floor", "0", "--null-offset", "-0.9"][..]] {
        let loops = |frames: &[Vec<f64>], map: &Path, out: &str, save_every: Option<&str>| {
            let source = d.join(format!("{out}.npy"));
            write_frames(&source, frames);
            let mut cmd = l1place();
            cmd.arg("loops")
                .arg(&source)
                .args(["--descriptor", "file", "--window", "4", "--map"])
                .arg(map)
                .arg("--out")
                .arg(d.join(out))
                .args(extra);
            if let Some(n) = save_every {
                cmd.args(["--save-every", n]);
            }
            run_ok(&mut cmd);
            detection_rows(&d.join(out).join("detections.csv"))
        };
        let whole_map = d.join(format!("whole{}.map", extra.len()));
        let whole = loops(&frames, &whole_map, "whole", None);
        assert!(
            whole.iter().filter(|r| r.3 == "true").count() > 5,
            "too few accepted loops to compare"
        );
        for splits in [vec![6], vec![33, 171], vec![6, 7, 160, 189]] {
            let map = d.join(format!("split{}-{}.map", splits.len(), extra.len()));
            let mut rows = Vec::new();
            let mut start = 0;
            for (k, &end) in splits.iter().chain([frames.len()].iter()).enumerate() {
                let every = (k % 2 == 1).then_some("3");
                rows.extend(loops(
                    &frames[start..end],
                    &map,
                    &format!("s{}-{k}", splits.len()),
                    every,
                ));
                start = end;
            }
            assert_eq!(rows.len(), whole.len());
            for (a, b) in rows.iter().zip(&whole) {
                assert_eq!(
                    (a.0, &a.1, &a.3, &a.4),
                    (b.0, &b.1, &b.3, &b.4),
                    "split at {splits:?}"
                );
                assert!(
                    (a.2 - b.2).abs() <= 1e-12 && (a.5 - b.5).abs() <= 1e-12,
                    "split at {splits:?}: {a:?} vs {b:?}"
                );
            }
            let (split_map, whole_map) = (
                PlaceMap::load(&map).unwrap(),
                PlaceMap::load(&whole_map).unwrap(),
            );
            assert_eq!(split_map.state, whole_map.state, "split at {splits:?}");
            assert_eq!(split_map.state.null_limits.is_empty(), extra.is_empty());
            assert_eq!(whole.iter().any(|r| r.5 < 0.6), !extra.is_empty());
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Format 4: each frame's source; older maps load with their sources unknown.

#[test]
fn a_format_3_map_loads_with_unknown_sources_and_its_next_save_writes_format_4() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("old.map");
    let map = sample_map(5, 12, 7, 3);
    map.save(&path).unwrap();
    // Format 3 is format 7 without the sources' count, the (empty) chain's 32 bytes, the
    // (empty) blocks' count and the (empty) τ limits' count before the checksum.
    let mut bytes = std::fs::read(&path).unwrap();
    let body = bytes.len() - 4;
    bytes.drain(body - 56..body);
    bytes[8..12].copy_from_slice(&3u32.to_le_bytes());
    std::fs::write(&path, reseal(bytes)).unwrap();
    let old = PlaceMap::load(&path).unwrap();
    assert_eq!(old.state, map.state);
    assert!(old.sources.is_empty());
    // A writer of an old file rewrites it whole: no format-4 segment behind a format-3 base.
    let (mut writer, loaded) = MapAppender::open(&path).unwrap();
    assert!(loaded.is_some() && !writer.can_append());
    let mut next = old.clone();
    next.sources = vec![FrameSource::Unknown; next.state.frames - 1];
    next.sources.push(FrameSource::Caller("last".into()));
    writer.save(&next).unwrap();
    assert!(writer.can_append());
    let reread = PlaceMap::load(&path).unwrap();
    assert_eq!(reread, next);
    assert_eq!(
        u32::from_le_bytes(std::fs::read(&path).unwrap()[8..12].try_into().unwrap()),
        FORMAT_VERSION
    );
}

// Format 5: the chain of hypotheses; older maps load with an empty chain.

#[test]
fn a_format_4_map_loads_with_an_empty_chain_and_a_bad_direction_is_malformed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("four.map");
    let mut map = sample_map(5, 12, 7, 3);
    map.save(&path).unwrap();
    let mut bytes = std::fs::read(&path).unwrap();
    let body = bytes.len() - 4;
    // Format 4 is format 7 without the chain (32 bytes when it is empty), the blocks and the
    // τ limits (8 bytes each when there are none).
    let mut four = bytes.clone();
    four.drain(body - 48..body);
    four[8..12].copy_from_slice(&4u32.to_le_bytes());
    std::fs::write(&path, reseal(four)).unwrap();
    let old = PlaceMap::load(&path).unwrap();
    assert_eq!(old.state, map.state);
    assert_eq!(old.state.chain, ChainState::default());
    // Format 5 is format 7 without the blocks and the τ limits: it loads with one atom per
    // frame.
    let mut five = bytes.clone();
    five.drain(body - 16..body);
    five[8..12].copy_from_slice(&5u32.to_le_bytes());
    std::fs::write(&path, reseal(five)).unwrap();
    let old = PlaceMap::load(&path).unwrap();
    assert_eq!(old.state, map.state);
    assert!(old.state.blocks.is_empty());
    // Format 6 is format 7 without the τ limits: it loads with none (τ starts its warm-up).
    let mut six = bytes.clone();
    six.drain(body - 8..body);
    six[8..12].copy_from_slice(&6u32.to_le_bytes());
    std::fs::write(&path, reseal(six)).unwrap();
    let old = PlaceMap::load(&path).unwrap();
    assert_eq!(old.state, map.state);
    assert!(old.state.null_limits.is_empty());
    // A direction outside {-1, 0, 1} (stored as 0..=2) is refused, naming the field.
    bytes[body - 40..body - 32].copy_from_slice(&7u64.to_le_bytes());
    std::fs::write(&path, reseal(bytes)).unwrap();
    let err = PlaceMap::load(&path).unwrap_err();
    assert!(matches!(err, MapError::Malformed { .. }), "{err:?}");
    assert!(err.to_string().contains("chain direction"), "{err}");
    // A chain with limits round-trips.
    map.state.chain = ChainState {
        last: Some(4),
        direction: 1,
        limits: vec![0.5, 0.45],
        hypotheses: vec![1, 2],
    };
    map.save(&path).unwrap();
    assert_eq!(PlaceMap::load(&path).unwrap(), map);
}

#[test]
fn sources_survive_saves_and_appends() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.map");
    let mut map = sample_map(9, 6, 4, 0);
    map.sources = (0..4)
        .map(|k| match k % 3 {
            0 => FrameSource::Unknown,
            1 => FrameSource::Caller(format!("id-{k}")),
            _ => FrameSource::of_values(format!("m.npy#{k}"), &[k as f64]),
        })
        .collect();
    let (mut writer, _) = MapAppender::open(&path).unwrap();
    writer.save(&map).unwrap();
    assert_eq!(PlaceMap::load(&path).unwrap(), map);
    let new_sources = vec![FrameSource::Caller("five".into())];
    let column: Vec<f64> = map.state.columns[..6].to_vec();
    writer
        .append(&MapDelta {
            frames: 5,
            first_frame: 0,
            new_columns: &column,
            new_ids: &["five".to_string()],
            pending: &[],
            history: &[],
            explained: &[],
            chain: &Default::default(),
            blocks: &[],
            new_null_limits: &[],
            new_sources: &new_sources,
        })
        .unwrap();
    let reread = PlaceMap::load(&path).unwrap();
    assert_eq!(reread.sources.len(), 5);
    assert_eq!(reread.sources[4], new_sources[0]);
    assert_eq!(reread.sources[..4], map.sources[..]);
    // More sources than frames is refused before writing.
    let mut bad = reread.clone();
    bad.sources.push(FrameSource::Unknown);
    assert!(matches!(
        bad.save(&dir.path().join("bad.map")),
        Err(MapError::Inconsistent { .. })
    ));
}

#[test]
fn a_frame_source_is_its_file_and_its_content() {
    use l1place::datasets::SourceIndex;
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.png"), dir.path().join("b.png"));
    std::fs::write(&a, b"same bytes").unwrap();
    std::fs::write(&b, b"same bytes").unwrap();
    let (sa, sb) = (
        FrameSource::of_file(&a).unwrap(),
        FrameSource::of_file(&b).unwrap(),
    );
    // A still camera's identical frames are different frames; the same file is the same frame.
    assert_ne!(sa, sb);
    assert_eq!(sa, FrameSource::of_file(&a).unwrap());
    // A reused file name with new content is a new frame.
    std::fs::write(&a, b"other bytes").unwrap();
    assert_ne!(sa, FrameSource::of_file(&a).unwrap());
    let index = SourceIndex::new(&[FrameSource::Unknown, sa.clone(), FrameSource::Unknown]);
    assert_eq!(index.find(&sa), Some(1));
    assert_eq!(index.find(&sb), None);
    assert_eq!(
        index.find(&FrameSource::Unknown),
        None,
        "unknown never matches"
    );
    assert_eq!(index.len(), 1);
}

/// A continued map decides with the settings it was built with: `loops --map` on an existing
/// map takes every setting not spelled out on its command line from the map, and a flag
/// overrides only itself (the summary says what was used).
#[test]
fn a_continued_loops_run_keeps_the_settings_of_its_map() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let route = walk(7, 60, 24);
    let map = d.join("m.map");
    let run = |part: &[Vec<f64>], name: &str, flags: &[&str]| -> serde_json::Value {
        let source = d.join(format!("{name}.npy"));
        write_frames(&source, part);
        let mut cmd = l1place();
        cmd.arg("loops")
            .arg(&source)
            .args(["--descriptor", "file", "--json", "--map"])
            .arg(&map)
            .arg("--out")
            .arg(d.join(name))
            .args(flags);
        serde_json::from_str(&run_ok(&mut cmd)).unwrap()
    };
    let stored = || LoopSettings::from_json(&PlaceMap::load(&map).unwrap().settings_json).unwrap();
    run(
        &route[..20],
        "a",
        &["--decision", "score", "--tau", "0.3", "--window", "4"],
    );
    let first = stored();
    assert_eq!(
        (first.decision, first.tau, first.window),
        (Decision::Score, 0.3, 4)
    );
    let continued = run(&route[20..40], "b", &[]);
    assert_eq!(
        stored(),
        first,
        "a run without flags keeps the map's settings"
    );
    assert_eq!(continued["parameters"]["tau"], 0.3);
    assert_eq!(continued["parameters"]["decision"], "score");
    run(&route[40..], "c", &["--tau", "0.5"]);
    let overridden = stored();
    assert_eq!(overridden.tau, 0.5);
    assert_eq!(
        LoopSettings {
            tau: 0.3,
            ..overridden
        },
        first,
        "only the flag given changes"
    );
}
