//! Loop closure over places as blocks of atoms (`LoopSettings::atoms`, `loops --atoms`): one
//! atom per frame is today's detector, a map saved with blocks reloads and answers as an
//! uninterrupted run, what cannot take blocks refuses by name, and on a revisit seen shifted
//! and closer the crops give the true place more of the evidence than one atom does.

use crate::common;
use crate::common::loops::{refused_setting, untimed, world};
use l1place::datasets::map::{MapAppender, MapDelta, PlaceMap};
use l1place::engine::{Dictionary, Normalization};
use l1place::features::{describe_views, AtomSpec, Extractor, GreyImage};
use l1place::tasks::loop_closure::{Exclusion, LoopDetector, LoopSettings, Method, BATCH_CHUNK};

fn with_atoms(method: Method, atoms: &str) -> LoopSettings {
    LoopSettings {
        method,
        atoms: atoms.parse().unwrap(),
        ..LoopSettings::default()
    }
}

/// Blocks of two atoms per frame: the frame and a perturbed copy of it (a stand-in for crops
/// on a feature matrix).
fn two_atom_blocks(frames: &[Vec<f64>]) -> Vec<Vec<Vec<f64>>> {
    let mut rng = common::problems::Problems::new(7);
    frames
        .iter()
        .map(|f| {
            let other: Vec<f64> = f.iter().map(|v| v + 0.05 * rng.normal()).collect();
            vec![f.clone(), other]
        })
        .collect()
}

#[test]
fn one_atom_is_the_default_and_a_block_of_the_frame_alone_answers_as_it() {
    assert_eq!(LoopSettings::default().atoms, AtomSpec::One);
    let json = serde_json::to_value(LoopSettings::default()).unwrap();
    assert_eq!(json["atoms"], "one");
    let frames = world();
    let n = frames[0].len();
    for method in [Method::L1, Method::Nn] {
        let settings = LoopSettings {
            method,
            ..LoopSettings::default()
        };
        let mut one = LoopDetector::new(settings, n).unwrap();
        let mut blocks = LoopDetector::new(with_atoms(method, "crops:1x1@1"), n).unwrap();
        let mut accepted = 0;
        for d in &frames {
            let a = untimed(one.process(d).unwrap());
            let b = untimed(blocks.process_block(d, std::slice::from_ref(d)).unwrap());
            accepted += usize::from(a.accepted);
            assert_eq!(a, b, "frame {} ({method:?})", a.frame);
        }
        assert!(accepted > 0, "the synthetic world gives loops ({method:?})");
        assert_eq!(blocks.atom_columns(), one.dictionary().cols());
    }
}

#[test]
fn blocks_in_a_batch_answer_as_frames_one_by_one() {
    let frames = world();
    let blocks = two_atom_blocks(&frames);
    let n = frames[0].len();
    for method in [Method::L1, Method::Nn] {
        let settings = with_atoms(method, "crops:2x1@0.8");
        let mut single = LoopDetector::new(settings.clone(), n).unwrap();
        let mut batch = LoopDetector::new(settings, n).unwrap();
        let one_by_one: Vec<_> = frames
            .iter()
            .zip(&blocks)
            .map(|(d, b)| untimed(single.process_block(d, b).unwrap()))
            .collect();
        let batched: Vec<_> = batch
            .process_batch_blocks(&frames, &blocks, |_| {})
            .unwrap()
            .into_iter()
            .map(untimed)
            .collect();
        assert_eq!(one_by_one, batched, "{method:?}");
        assert_eq!(batch.atom_columns(), 2 * batch.dictionary().cols());
        let evidence = batch.evidence();
        assert_eq!(
            evidence.len(),
            batch.dictionary().cols(),
            "one value per frame"
        );
    }
}

#[test]
fn a_map_saved_with_blocks_reloads_and_answers_as_an_uninterrupted_run() {
    let frames = world();
    let blocks = two_atom_blocks(&frames);
    let n = frames[0].len();
    let settings = with_atoms(Method::L1, "crops:2x1@0.8");
    let mut whole = LoopDetector::new(settings.clone(), n).unwrap();
    let expected: Vec<_> = (whole
        .process_batch_blocks(&frames, &blocks, |_| {})
        .unwrap())
    .into_iter()
    .map(untimed)
    .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("blocks.l1map");
    // Splits at multiples of BATCH_CHUNK, where the solver forgets its hints (a stop of the
    // CLI is taken only there).
    let (first, second) = (2 * BATCH_CHUNK, 5 * BATCH_CHUNK);
    assert!(second < frames.len());
    let mut detector = LoopDetector::new(settings.clone(), n).unwrap();
    let mut records = Vec::new();
    let mut run = |detector: &mut LoopDetector, range: std::ops::Range<usize>| {
        let done = detector.process_batch_blocks(&frames[range.clone()], &blocks[range], |_| {});
        records.extend(done.unwrap().into_iter().map(untimed));
    };
    run(&mut detector, 0..first);
    let ids = |k: usize| (0..k).map(|i| i.to_string()).collect::<Vec<_>>();
    let stored = |d: &LoopDetector| d.dictionary().cols() + d.excluded();
    let map = |d: &LoopDetector| PlaceMap {
        spec: "file".into(),
        ids: ids(stored(d)),
        settings_json: serde_json::to_string(d.settings()).unwrap(),
        state: d.state(),
        sources: Vec::new(),
    };
    // A full save, then an append segment with what changed, then a reload.
    let (mut appender, _) = MapAppender::open(&path).unwrap();
    appender.save(&map(&detector)).unwrap();
    let (columns, saved_ids) = appender.saved();
    run(&mut detector, first..second);
    let tail = detector.state_from(columns);
    let all_ids = ids(stored(&detector));
    appender
        .append(&MapDelta {
            frames: tail.frames,
            first_frame: tail.first_frame,
            new_columns: &tail.columns,
            new_ids: &all_ids[saved_ids..],
            pending: &tail.pending,
            history: &tail.history,
            explained: &tail.explained,
            new_sources: &[],
            chain: &tail.chain,
            blocks: &tail.blocks,
            new_null_limits: &[],
        })
        .unwrap();
    drop(appender);
    let loaded = PlaceMap::load(&path).unwrap();
    assert_eq!(loaded.state, detector.state(), "the file holds the blocks");
    let mut restored = LoopDetector::from_state(settings.clone(), loaded.state).unwrap();
    run(&mut restored, second..frames.len());
    assert_eq!(records.len(), expected.len());
    for (got, want) in records.iter().zip(&expected) {
        assert_eq!(got, want, "frame {}", want.frame);
    }
    assert!(expected.iter().any(|r| r.accepted), "the run gives loops");
    // The same map read with one atom per frame is refused by name.
    let loaded = PlaceMap::load(&path).unwrap();
    let one = LoopSettings::default();
    assert_eq!(
        refused_setting(LoopDetector::from_state(one, loaded.state).unwrap_err()),
        "atoms"
    );
}

#[test]
fn what_cannot_take_blocks_is_refused_by_name() {
    let frames = world();
    let n = frames[0].len();
    let block = vec![frames[0].clone(), frames[1].clone()];
    let mut blocks = LoopDetector::new(with_atoms(Method::L1, "crops:3x1@0.8:whole"), n).unwrap();
    assert_eq!(
        refused_setting(blocks.process(&frames[0]).unwrap_err()),
        "atoms"
    );
    let error = blocks.process_batch(&frames[..3], |_| {}).unwrap_err();
    assert_eq!(refused_setting(error), "atoms");
    assert_eq!(
        refused_setting(blocks.insert_reference(&frames[0]).unwrap_err()),
        "atoms"
    );
    assert_eq!(
        refused_setting(blocks.process_block(&frames[0], &[]).unwrap_err()),
        "atoms"
    );
    let mut map = Dictionary::new(n, Normalization::Require);
    let error = blocks.process_on(&mut map, &frames[0]).unwrap_err();
    assert_eq!(refused_setting(error), "atoms");
    assert_eq!(blocks.frames(), 0, "nothing was processed");
    let mut one = LoopDetector::new(LoopSettings::default(), n).unwrap();
    assert_eq!(
        refused_setting(one.process_block(&frames[0], &block).unwrap_err()),
        "atoms"
    );
    let centred = LoopSettings {
        center: true,
        ..with_atoms(Method::L1, "crops:3x1@0.8")
    };
    assert_eq!(refused_setting(centred.validate().unwrap_err()), "atoms");
    let bad = serde_json::json!({ "atoms": "crops:3x1@1.5" });
    let error = LoopSettings::default().with_changes(bad.as_object().unwrap());
    assert!(error.is_err(), "a crop scale past 1 is refused");
}

#[test]
fn the_cli_refuses_atoms_on_a_feature_source_and_descriptor_lines_in_stream() {
    let base = ["loops", "synthetic", "--atoms", "crops:3x1@0.8:whole"];
    common::assert_refused(
        &base,
        &["--json"],
        "--atoms crops:3x1@0.8:whole needs image sources",
    );
    let (ok, _, stderr) = common::l1place(&["loops", "synthetic", "--atoms", "tiles:2"]);
    assert!(!ok && stderr.contains("--atoms"), "{stderr}");
    let line = serde_json::json!({ "id": "a", "descriptor": [1.0, 0.0, 0.0] }).to_string();
    let replies = common::stream_replies(&["--atoms", "crops:3x1@0.8"], line + "\n");
    let error = replies[0]["error"].as_str().unwrap();
    assert!(error.contains("blocks of atoms"), "{error}");
}

/// A smooth scene of a few random blobs, `w × h`.
fn scene(rng: &mut common::problems::Problems, w: usize, h: usize) -> GreyImage {
    let blobs: Vec<[f64; 4]> = (0..6)
        .map(|_| {
            let (x, y) = (rng.uniform(0.0, w as f64), rng.uniform(0.0, h as f64));
            [x, y, rng.uniform(4.0, 12.0), rng.uniform(-1.0, 1.0)]
        })
        .collect();
    let value = |x: usize, y: usize| -> f32 {
        let v: f64 = (blobs.iter())
            .map(|[bx, by, r, a]| {
                let d2 = (x as f64 - bx).powi(2) + (y as f64 - by).powi(2);
                a * (-d2 / (2.0 * r * r)).exp()
            })
            .sum();
        (0.5 + 0.4 * v.tanh()) as f32
    };
    GreyImage::from_fn(w, h, value)
}

/// The right-hand `scale` crop of `image`, resized back to its size (nearest pixel): the view
/// of a camera moved sideways and closer.
fn shifted_closer(image: &GreyImage, scale: f64) -> GreyImage {
    let (w, h) = (image.width, image.height);
    let (cw, ch) = ((w as f64 * scale) as usize, (h as f64 * scale) as usize);
    let (x0, y0) = (w - cw, (h - ch) / 2);
    GreyImage::from_fn(w, h, |x, y| image.get(x0 + x * cw / w, y0 + y * ch / h))
}

/// The true place's share of the evidence a revisit gives the map, averaged over revisits,
/// with the places' blocks cut by `atoms`.
fn true_share(atoms: &str, places: &[GreyImage], revisits: &[GreyImage]) -> (f64, usize) {
    let extractor = Extractor::new("hog:64x48".parse().unwrap()).unwrap();
    let spec: AtomSpec = atoms.parse().unwrap();
    let settings = LoopSettings {
        window: 0,
        exclusion: Exclusion::Fixed,
        ..with_atoms(Method::L1, atoms)
    };
    let n = extractor.dim();
    let mut detector = LoopDetector::new(settings, n).unwrap();
    for place in places {
        let whole = extractor.describe(place).unwrap();
        match spec {
            AtomSpec::One => detector.process(&whole).map(|_| ()),
            _ => {
                let block = describe_views(&extractor, &spec.views(place).unwrap()).unwrap();
                detector.process_block(&whole, &block).map(|_| ())
            }
        }
        .unwrap();
    }
    let (mut share, mut first) = (0.0, 0);
    for (p, revisit) in revisits.iter().enumerate() {
        detector
            .locate(&extractor.describe(revisit).unwrap())
            .unwrap();
        let evidence = detector.evidence();
        let total: f64 = evidence.iter().sum();
        share += evidence[p] / total.max(f64::MIN_POSITIVE);
        let best = (0..evidence.len()).max_by(|&a, &b| evidence[a].total_cmp(&evidence[b]));
        first += usize::from(best == Some(p));
    }
    (share / revisits.len() as f64, first)
}

#[test]
fn crops_give_a_shifted_revisit_more_of_its_true_places_evidence_than_one_atom() {
    let mut rng = common::problems::Problems::new(2026);
    let places: Vec<GreyImage> = (0..24).map(|_| scene(&mut rng, 64, 48)).collect();
    let revisits: Vec<GreyImage> = places.iter().map(|p| shifted_closer(p, 0.8)).collect();
    let (one, one_first) = true_share("one", &places, &revisits);
    let (crops, crops_first) = true_share("crops:3x1@0.8:whole", &places, &revisits);
    assert!(
        crops > one + 0.1 && crops > 0.5,
        "true place's share of the evidence: crops {crops:.3}, one atom {one:.3}"
    );
    assert!(
        crops_first >= one_first && crops_first * 10 >= places.len() * 9,
        "revisits whose true place has the most evidence: crops {crops_first}, one {one_first}"
    );
}
