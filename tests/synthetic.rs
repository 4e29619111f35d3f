//! The built-in synthetic world: deterministic, consistent exact ground truth, fast, and hard
//! enough that a cosine nearest-neighbour baseline on 8×6 thumbnails is not perfect.

use std::time::Instant;

use l1place::datasets::synthetic::{categorization_split, generate, SyntheticConfig};
use l1place::features::GreyImage;

/// 8×6 area-averaged thumbnail, zero mean, unit norm.
fn thumbnail(image: &GreyImage) -> Vec<f64> {
    let (tw, th) = (8, 6);
    let mut t = vec![0.0; tw * th];
    for y in 0..image.height {
        for x in 0..image.width {
            t[(y * th / image.height) * tw + x * tw / image.width] += f64::from(image.get(x, y));
        }
    }
    let mean = t.iter().sum::<f64>() / t.len() as f64;
    t.iter_mut().for_each(|v| *v -= mean);
    let norm = t.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-12);
    t.iter_mut().for_each(|v| *v /= norm);
    t
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Share of frames with a ground-truth loop whose cosine nearest neighbour among frames
/// older than `window` is a true match.
fn nn_recall_at_1(config: &SyntheticConfig, window: usize) -> f64 {
    let world = generate(config);
    let gt = world.ground_truth(window);
    let thumbs: Vec<Vec<f64>> = world.frames.iter().map(thumbnail).collect();
    let (mut hits, mut total) = (0, 0);
    for i in 0..world.len() {
        if gt.matches(i).is_empty() {
            continue;
        }
        total += 1;
        let best = (0..i - window)
            .max_by(|&a, &b| dot(&thumbs[i], &thumbs[a]).total_cmp(&dot(&thumbs[i], &thumbs[b])));
        if best.is_some_and(|j| gt.is_match(i, j)) {
            hits += 1;
        }
    }
    hits as f64 / total as f64
}

#[test]
fn nearest_neighbour_on_thumbnails_is_good_but_not_perfect() {
    for seed in [2014, 1, 2, 3, 4, 5] {
        let config = SyntheticConfig {
            seed,
            ..SyntheticConfig::default()
        };
        let recall = nn_recall_at_1(&config, 10);
        eprintln!("synthetic world, seed {seed}: NN recall@1 on 8x6 thumbnails = {recall:.3}");
        assert!(
            (0.5..=0.98).contains(&recall),
            "seed {seed}: recall@1 = {recall}"
        );
    }
}

#[test]
fn default_world_is_generated_quickly_with_a_few_hundred_frames() {
    let start = Instant::now();
    let world = generate(&SyntheticConfig::default());
    let seconds = start.elapsed().as_secs_f64();
    eprintln!(
        "synthetic default world: {} frames in {seconds:.3} s",
        world.len()
    );
    assert!((300..=500).contains(&world.len()), "{} frames", world.len());
    let frame = &world.frames[0];
    assert_eq!((frame.width, frame.height), (64, 48));
    assert!(world
        .frames
        .iter()
        .all(|f| f.pixels.iter().all(|v| (0.0..=1.0).contains(v))));
}

#[test]
fn default_configuration_is_valid_and_bad_fields_are_named() {
    assert!(SyntheticConfig::default().validate().is_ok());
    let bad = SyntheticConfig {
        place_gap: 1.0,
        ..SyntheticConfig::default()
    };
    let err = bad.validate().unwrap_err();
    assert!(err.to_string().contains("place_gap"), "{err}");
    let empty = SyntheticConfig {
        places: 0,
        ..SyntheticConfig::default()
    };
    assert!(empty.validate().is_err());
    assert!(
        generate(&empty).is_empty(),
        "degenerate worlds are empty, not a panic"
    );
}

#[test]
fn same_seed_gives_identical_worlds_and_different_seeds_differ() {
    let config = SyntheticConfig::default();
    let a = generate(&config);
    let b = generate(&config);
    assert_eq!(a, b);
    let c = generate(&SyntheticConfig {
        seed: config.seed + 1,
        ..config
    });
    assert_ne!(a.frames[0].pixels, c.frames[0].pixels);
}

#[test]
fn ground_truth_pairs_are_revisits_of_one_place_outside_the_window() {
    let window = 10;
    let world = generate(&SyntheticConfig::default());
    let gt = world.ground_truth(window);
    assert_eq!(gt.frames, world.len());
    assert!(gt.frames_with_match() > 0);
    let mut first_visit = vec![None; world.twin_of.len()];
    for i in 0..world.len() {
        let place = world.place[i];
        let first = *first_visit[place].get_or_insert(world.visit[i]);
        let revisit = world.visit[i] != first;
        for &j in gt.matches(i) {
            assert!(j + window < i, "pair ({i}, {j}) inside the window");
            assert_eq!(world.place[j], place, "pair ({i}, {j}) across places");
            let d = (world.poses[i][0] - world.poses[j][0])
                .hypot(world.poses[i][1] - world.poses[j][1]);
            assert!(d <= world.radius);
        }
        // Every frame of a revisit has a match, no frame of a first visit has one.
        assert_eq!(gt.matches(i).is_empty(), !revisit, "frame {i}");
    }
    // Exact: the pairs are precisely the (i, j), j + window < i, whose poses are within the
    // radius, a relation symmetric in the poses.
    let close = |i: usize, j: usize| {
        let (p, q) = (world.poses[i], world.poses[j]);
        (p[0] - q[0]).hypot(p[1] - q[1]) <= world.radius
    };
    let mut pairs = 0;
    for i in 0..world.len() {
        for j in 0..world.len() {
            let expected = j + window < i && close(i, j);
            assert_eq!(gt.is_match(i, j), expected, "({i}, {j})");
            assert_eq!(close(i, j), close(j, i));
            pairs += usize::from(expected);
        }
    }
    assert_eq!(pairs, gt.positives());
}

#[test]
fn new_place_events_mark_the_first_frame_of_each_place() {
    let world = generate(&SyntheticConfig::default());
    let events: Vec<usize> = (0..world.len()).filter(|&i| world.new_place[i]).collect();
    assert_eq!(events.len(), world.twin_of.len());
    for (p, &i) in events.iter().enumerate() {
        assert_eq!(world.place[i], p);
        assert!(world.place[..i].iter().all(|&q| q != p));
    }
    assert!(
        world.twin_of.iter().any(Option::is_some),
        "no perceptual aliasing"
    );
    let types: std::collections::BTreeSet<usize> = world.place_type.iter().copied().collect();
    assert_eq!(types.len(), world.type_names.len());
}

#[test]
fn categorization_split_is_balanced_and_not_trivial_for_nearest_neighbour() {
    let split = categorization_split(&SyntheticConfig::default(), 6, 3, 8);
    assert_eq!(split.train.len(), 4 * 6 * 8);
    assert_eq!(split.test.len(), 4 * 3 * 8);
    let train: Vec<Vec<f64>> = split.train.iter().map(thumbnail).collect();
    let correct = split
        .test
        .iter()
        .zip(&split.test_labels)
        .filter(|(image, &label)| {
            let t = thumbnail(image);
            let best = (0..train.len())
                .max_by(|&a, &b| dot(&t, &train[a]).total_cmp(&dot(&t, &train[b])))
                .unwrap_or(0);
            split.train_labels[best] == label
        })
        .count();
    let accuracy = correct as f64 / split.test.len() as f64;
    eprintln!("synthetic categorization: NN accuracy on 8x6 thumbnails = {accuracy:.3}");
    assert!(accuracy > 0.3 && accuracy < 0.98, "accuracy {accuracy}");
}
