//! Properties of the descriptor layer: every descriptor is a finite unit vector, thumbnails are
//! invariant to gain and offset, HOG bins follow the gradient orientation, GIST is
//! deterministic, CENTRIST ignores monotone brightness changes but sees layout, PHOG bins follow
//! the gradient, PCA projects to unit vectors, spec strings round-trip, a concatenation is its
//! parts normalised, weighted and joined, mirroring reverses rows, and bad input is a typed
//! error.

use crate::common;

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use l1place::features::{
    describe, load_grey, load_grey_u8_raw, BaseSpec, DescriptorSpec, Extractor, FeatureError,
    GreyImage, GIST_DIM,
};

/// SplitMix64: a tiny seeded generator, enough for test images.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn random_image(width: usize, height: usize, seed: u64) -> GreyImage {
    let mut rng = Rng(seed);
    GreyImage::from_fn(width, height, |_, _| rng.unit())
}

/// Smooth blobs, stripes and a step edge: something like a scene.
fn structured_image(width: usize, height: usize) -> GreyImage {
    GreyImage::from_fn(width, height, |x, y| {
        let (u, v) = (x as f32 / width as f32, y as f32 / height as f32);
        let blob = (-((u - 0.3).powi(2) + (v - 0.6).powi(2)) * 20.0).exp();
        let stripes = 0.2 * (u * 40.0 + v * 13.0).sin();
        let step = if u > 0.7 { 0.2 } else { 0.0 };
        (0.3 + 0.4 * blob + stripes + step).clamp(0.0, 1.0)
    })
}

fn spec(s: &str) -> DescriptorSpec {
    s.parse().unwrap()
}

const ALL: [&str; 9] = [
    "thumb:8x6",
    "thumb:32x24",
    "thumb:16x12:patch3",
    "thumb:32x24:patch5",
    "hog:64x48",
    "hog:32x16",
    "hog:64x48:shift1x0",
    "hog:32x16:shift1x1:patch3",
    "gist",
];

fn assert_unit(d: &[f64], what: &str) {
    assert!(d.iter().all(|v| v.is_finite()), "{what}: non-finite value");
    let norm = d.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!((norm - 1.0).abs() < 1e-12, "{what}: norm {norm}");
}

fn cosine(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn every_descriptor_is_a_finite_unit_vector_of_its_stated_dimension() {
    let images = [
        ("random 100x80", random_image(100, 80, 1)),
        ("random 7x5", random_image(7, 5, 2)),
        ("structured 64x32", structured_image(64, 32)),
        ("structured 512x384", structured_image(512, 384)),
        ("structured 20x10", structured_image(20, 10)),
    ];
    for s in ALL {
        let sp = spec(s);
        for (name, image) in &images {
            let d = describe(&sp, image).unwrap_or_else(|e| panic!("{s} on {name}: {e}"));
            assert_eq!(Some(d.len()), sp.dim(), "{s} on {name}");
            assert_unit(&d, &format!("{s} on {name}"));
        }
    }
    assert_eq!(spec("hog:64x48").dim(), Some(1260));
    assert_eq!(spec("gist").dim(), Some(512));
    assert_eq!(spec("file").dim(), None);
}

#[test]
fn area_averaging_uses_fractional_pixel_weights() {
    // 5 columns onto 3: intervals [0, 5/3), [5/3, 10/3), [10/3, 5).
    let p = [0.0f32, 0.2, 0.9, 0.4, 1.0];
    let image = GreyImage::from_fn(5, 2, |x, _| p[x]);
    let p: Vec<f64> = p.iter().map(|&v| f64::from(v)).collect();
    let third = 2.0 / 3.0;
    let a = (p[0] + third * p[1]) / (5.0 / 3.0);
    let b = ((1.0 - third) * p[1] + p[2] + (1.0 - third) * p[3]) / (5.0 / 3.0);
    let c = (third * p[3] + p[4]) / (5.0 / 3.0);
    let mean = (a + b + c) / 3.0;
    let centred = [a - mean, b - mean, c - mean];
    let norm = centred.iter().map(|v| v * v).sum::<f64>().sqrt();
    let expected: Vec<f64> = centred.iter().map(|v| v / norm).collect();
    let d = describe(&spec("thumb:3x1"), &image).unwrap();
    assert!(max_diff(&d, &expected) < 1e-12, "{d:?} vs {expected:?}");
}

#[test]
fn thumbnail_is_invariant_to_global_gain_and_offset() {
    for (seed, image) in [(0, structured_image(96, 64)), (1, random_image(80, 60, 7))] {
        let changed = GreyImage::from_fn(image.width, image.height, |x, y| {
            0.5 * image.get(x, y) + 0.25
        });
        for s in [
            "thumb:8x6",
            "thumb:16x12",
            "thumb:16x12:patch3",
            "thumb:32x24:patch5",
        ] {
            let a = describe(&spec(s), &image).unwrap();
            let b = describe(&spec(s), &changed).unwrap();
            assert!(
                max_diff(&a, &b) < 1e-6,
                "{s} image {seed}: {}",
                max_diff(&a, &b)
            );
        }
    }
}

#[test]
fn patch_normalisation_survives_an_illumination_gradient_better_than_the_plain_thumbnail() {
    let image = structured_image(128, 96);
    // Light falls off from 1.0 on the left to 0.3 on the right.
    let shaded = GreyImage::from_fn(128, 96, |x, y| {
        image.get(x, y) * (1.0 - 0.7 * x as f32 / 127.0)
    });
    let plain = spec("thumb:32x24");
    let patched = spec("thumb:32x24:patch5");
    let plain_cos = cosine(
        &describe(&plain, &image).unwrap(),
        &describe(&plain, &shaded).unwrap(),
    );
    let patch_cos = cosine(
        &describe(&patched, &image).unwrap(),
        &describe(&patched, &shaded).unwrap(),
    );
    assert!(
        patch_cos > plain_cos,
        "patch-normalised cosine {patch_cos} not above plain {plain_cos}"
    );
}

/// Share of HOG mass per orientation bin (every 9 consecutive values are one cell's bins).
fn bin_shares(d: &[f64]) -> [f64; 9] {
    let mut sums = [0.0; 9];
    for (i, v) in d.iter().enumerate() {
        sums[i % 9] += v.abs();
    }
    let total: f64 = sums.iter().sum();
    sums.map(|s| s / total)
}

fn rotate90(image: &GreyImage) -> GreyImage {
    // New pixel (x, y) is old pixel (y, H - 1 - x): a quarter turn.
    GreyImage::from_fn(image.height, image.width, |x, y| {
        image.get(y, image.height - 1 - x)
    })
}

#[test]
fn hog_mass_follows_the_gradient_orientation_and_turns_with_the_image() {
    let ramp = GreyImage::from_fn(96, 72, |x, _| x as f32 / 95.0);
    let stripes = GreyImage::from_fn(96, 72, |x, _| {
        0.5 + 0.4 * (x as f32 * std::f32::consts::TAU / 12.0).sin()
    });
    let hog = spec("hog:64x48");
    for (name, image) in [("ramp", ramp), ("stripes", stripes)] {
        // Gradient along x: θ = 0°, split between the bins centred at 10° and 170°.
        let shares = bin_shares(&describe(&hog, &image).unwrap());
        assert!(shares[0] + shares[8] > 0.95, "{name}: {shares:?}");
        // A quarter turn puts the gradient along y: θ = 90°, the bin centred at 90°.
        let shares = bin_shares(&describe(&hog, &rotate90(&image)).unwrap());
        assert!(shares[4] > 0.95, "{name} rotated: {shares:?}");
    }
}

#[test]
fn gist_has_512_values_and_is_bit_identical_across_calls_and_threads() {
    let image = structured_image(200, 150);
    let gist = spec("gist");
    let first = describe(&gist, &image).unwrap();
    assert_eq!(first.len(), GIST_DIM);
    assert_eq!(describe(&gist, &image).unwrap(), first);
    let extractor = Extractor::new(gist).unwrap();
    assert_eq!(extractor.describe(&image).unwrap(), first);
    let from_threads: Vec<Vec<f64>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|_| scope.spawn(|| extractor.describe(&image).unwrap()))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for d in from_threads {
        let same = d
            .iter()
            .zip(&first)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        assert!(same, "GIST differs between threads");
    }
    // And it actually depends on the image.
    let other = describe(&gist, &random_image(200, 150, 3)).unwrap();
    assert!(cosine(&first, &other) < 0.999);
}

/// GIST energy per orientation, summed over the 4 scales and 16 blocks.
fn gist_orientation_energy(d: &[f64]) -> [f64; 8] {
    let mut sums = [0.0; 8];
    for (i, v) in d.iter().enumerate() {
        sums[(i / 16) % 8] += v;
    }
    sums
}

#[test]
fn gist_energy_goes_to_the_orientation_of_the_stripes() {
    let vertical = GreyImage::from_fn(128, 128, |x, _| {
        0.5 + 0.4 * (x as f32 * std::f32::consts::TAU / 8.0).sin()
    });
    let gist = spec("gist");
    for (image, expected) in [(rotate90(&vertical), 4), (vertical, 0)] {
        let energy = gist_orientation_energy(&describe(&gist, &image).unwrap());
        let best = (0..8)
            .max_by(|&a, &b| energy[a].total_cmp(&energy[b]))
            .unwrap();
        assert_eq!(best, expected, "{energy:?}");
        let total: f64 = energy.iter().sum();
        assert!(energy[expected] > 0.5 * total, "{energy:?}");
    }
}

#[test]
fn spec_strings_round_trip_and_garbage_is_rejected() {
    for s in ALL
        .iter()
        .copied()
        .chain(["file", "thumb:1x2", "hog:16x1024"])
    {
        let parsed: DescriptorSpec = s.parse().unwrap();
        assert_eq!(parsed.to_string(), s);
        assert_eq!(
            parsed.to_string().parse::<DescriptorSpec>().unwrap(),
            parsed
        );
        assert_eq!(serde_json::to_string(&parsed).unwrap(), format!("\"{s}\""));
        let back: DescriptorSpec = serde_json::from_str(&format!("\"{s}\"")).unwrap();
        assert_eq!(back, parsed);
    }
    assert_eq!(
        spec("thumb:8x6:patch3"),
        DescriptorSpec::Base(BaseSpec::Thumb {
            width: 8,
            height: 6,
            patch_norm: Some(3)
        })
    );
    assert_eq!(DescriptorSpec::default().to_string(), "hog:64x48");
    for bad in [
        "thumb:0x6",
        "thumb:8x0",
        "thumb:1x1",
        "thumb:8x",
        "thumb:x6",
        "thumb:8x6x2",
        "thumb:-8x6",
        "thumb:8x6:patch",
        "thumb:8x6:patch4",
        "thumb:8x6:patch1",
        "thumb:8x6:patch9",
        "thumb:8x6:3",
        "thumb:8x6:patch3:x",
        "thumb",
        "hog:abc",
        "hog:60x48",
        "hog:8x8",
        "hog:64x48:patch4",
        "hog:64x48:shift1x0:patch3:x",
        "hog",
        "gist:128",
        "foo",
        "",
        "thumb:99999999999999999999x6",
        "thumb:2000x6",
    ] {
        match bad.parse::<DescriptorSpec>() {
            Err(FeatureError::InvalidSpec(msg)) => assert!(!msg.is_empty()),
            other => panic!("{bad:?} gave {other:?}"),
        }
    }
}

#[test]
fn constant_image_is_a_typed_error_for_every_descriptor() {
    let flat = GreyImage::from_fn(64, 48, |_, _| 0.37);
    for s in ALL {
        match describe(&spec(s), &flat) {
            Err(FeatureError::ConstantImage) => {}
            other => panic!("{s}: {other:?}"),
        }
    }
    // A fine checkerboard whose 8x6 thumbnail is exactly flat.
    let checker = GreyImage::from_fn(16, 12, |x, y| ((x + y) % 2) as f32);
    assert!(matches!(
        describe(&spec("thumb:8x6"), &checker),
        Err(FeatureError::ConstantImage)
    ));
    assert!(matches!(
        describe(&spec("file"), &checker),
        Err(FeatureError::InvalidSpec(_))
    ));
    assert!(Extractor::new(spec("file")).is_err());
}

#[test]
fn malformed_images_are_typed_errors() {
    let short = GreyImage {
        width: 4,
        height: 4,
        pixels: vec![0.5; 15],
    };
    assert!(matches!(
        describe(&spec("thumb:8x6"), &short),
        Err(FeatureError::BufferSizeMismatch { found: 15, .. })
    ));
    let mut nan = random_image(4, 4, 9);
    nan.pixels[5] = f32::NAN;
    assert!(matches!(
        describe(&spec("hog:16x16"), &nan),
        Err(FeatureError::NonFinitePixel { index: 5, .. })
    ));
    assert!(matches!(
        describe(&spec("gist"), &GreyImage::new(1, 10)),
        Err(FeatureError::ImageTooSmall { .. })
    ));
}

fn write_png(path: &std::path::Path, image: &GreyImage) {
    let bytes: Vec<u8> = image
        .pixels
        .iter()
        .map(|v| (v * 255.0).round() as u8)
        .collect();
    image::GrayImage::from_raw(image.width as u32, image.height as u32, bytes)
        .unwrap()
        .save(path)
        .unwrap();
}

#[test]
fn corrupt_file_is_unreadable_image_naming_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.jpg");
    let mut rng = Rng(42);
    let bytes: Vec<u8> = (0..4096).map(|_| rng.next_u64() as u8).collect();
    std::fs::write(&path, bytes).unwrap();
    let err = load_grey(&path).unwrap_err();
    assert!(matches!(&err, FeatureError::UnreadableImage { path: p, .. } if *p == path));
    assert!(
        err.to_string().contains(&path.display().to_string()),
        "{err}"
    );
    let missing = dir.path().join("missing.png");
    assert!(matches!(
        load_grey(&missing),
        Err(FeatureError::UnreadableImage { .. })
    ));
    assert!(matches!(
        load_grey_u8_raw(&path),
        Err(FeatureError::UnreadableImage { .. })
    ));
}

#[test]
fn raw_matrix_images_keep_their_values() {
    let dir = tempfile::tempdir().unwrap();
    let values: Vec<u8> = (0..=255u8).collect();
    let png = dir.path().join("gt.png");
    image::GrayImage::from_raw(16, 16, values.clone())
        .unwrap()
        .save(&png)
        .unwrap();
    assert_eq!(load_grey_u8_raw(&png).unwrap(), (16, 16, values.clone()));
    // An RGB BMP: a pure-red pixel stays non-zero (luma weights would round 1 to 0).
    let bmp = dir.path().join("gt.bmp");
    let mut rgb = image::RgbImage::new(3, 2);
    rgb.put_pixel(1, 0, image::Rgb([1, 0, 0]));
    rgb.put_pixel(2, 1, image::Rgb([0, 0, 200]));
    rgb.save(&bmp).unwrap();
    assert_eq!(
        load_grey_u8_raw(&bmp).unwrap(),
        (3, 2, vec![0, 1, 0, 0, 0, 200])
    );
    // load_grey scales 8-bit grey to [0, 1].
    let grey = load_grey(&png).unwrap();
    assert_eq!((grey.width, grey.height), (16, 16));
    assert!((grey.pixels[255] - 1.0).abs() < 1e-6 && grey.pixels[0] == 0.0);
}

#[test]
fn describe_paths_keeps_order_skips_or_fails_on_the_first_bad_frame() {
    let dir = tempfile::tempdir().unwrap();
    let mut paths: Vec<PathBuf> = Vec::new();
    let mut images = Vec::new();
    for i in 0..12 {
        let path = dir.path().join(format!("{i}.png"));
        let image = random_image(40, 30, 100 + i);
        write_png(&path, &image);
        paths.push(path);
        images.push(image);
    }
    let extractor = Extractor::new(spec("thumb:8x6:patch3")).unwrap();
    let calls = AtomicUsize::new(0);
    let seen_max = AtomicUsize::new(0);
    let progress = |done: usize| {
        calls.fetch_add(1, Ordering::Relaxed);
        seen_max.fetch_max(done, Ordering::Relaxed);
    };
    let frames = extractor.describe_paths(&paths, false, &progress).unwrap();
    assert_eq!(calls.load(Ordering::Relaxed), 12);
    assert_eq!(seen_max.load(Ordering::Relaxed), 12);
    assert_eq!(frames.paths, paths);
    assert_eq!(frames.indices, (0..12).collect::<Vec<_>>());
    for (d, path) in frames.descriptors.iter().zip(&paths) {
        let direct = extractor.describe(&load_grey(path).unwrap()).unwrap();
        assert_eq!(*d, direct);
    }
    // The same result on a single thread.
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let single = one
        .install(|| extractor.describe_paths(&paths, false, &|_| {}))
        .unwrap();
    assert_eq!(single, frames);

    // Two bad frames: a corrupt file at 3 and a constant image at 7.
    std::fs::write(&paths[3], b"not an image").unwrap();
    write_png(&paths[7], &GreyImage::from_fn(40, 30, |_, _| 0.5));
    let frames = extractor.describe_paths(&paths, true, &|_| {}).unwrap();
    assert_eq!(frames.indices, vec![0, 1, 2, 4, 5, 6, 8, 9, 10, 11]);
    assert_eq!(frames.descriptors.len(), 10);
    let skipped: Vec<&PathBuf> = frames.skipped.iter().map(|(p, _)| p).collect();
    assert_eq!(skipped, vec![&paths[3], &paths[7]]);
    for _ in 0..3 {
        match extractor.describe_paths(&paths, false, &|_| {}) {
            Err(FeatureError::UnreadableImage { path, .. }) => assert_eq!(path, paths[3]),
            other => panic!("{other:?}"),
        }
    }
    std::fs::remove_file(&paths[3]).unwrap();
    match extractor.describe_paths(&paths[4..], false, &|_| {}) {
        Err(FeatureError::Frame { path, source }) => {
            assert_eq!(path, paths[7]);
            assert!(matches!(*source, FeatureError::ConstantImage));
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn real_corridor_frame_gives_finite_unit_descriptors() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let image = load_grey(&root.join("1.jpg")).unwrap();
    assert_eq!((image.width, image.height), (512, 384));
    assert!(image.pixels.iter().all(|v| (0.0..=1.0).contains(v)));
    for s in ALL {
        let d = describe(&spec(s), &image).unwrap();
        assert_eq!(Some(d.len()), spec(s).dim());
        assert_unit(&d, s);
    }
}

#[test]
fn real_corridor_ground_truth_matrix_reads_exactly() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    let (width, height, values) = load_grey_u8_raw(&root.join("ground_truth.bmp")).unwrap();
    assert_eq!((width, height), (84, 84));
    assert!(values.iter().all(|&v| v == 0 || v == 255));
    assert_eq!(values.iter().filter(|&&v| v != 0).count(), 228);
    // Row 41 (0-based 40) revisits images 1, 2, 3 (0-based 0, 1, 2).
    let row: Vec<usize> = (0..84).filter(|&j| values[40 * 84 + j] != 0).collect();
    assert_eq!(row, vec![0, 1, 2]);
}

/// The scene descriptors with spatial layout, at their default and smallest levels.
const PYRAMIDS: [&str; 5] = ["centrist", "centrist:0", "centrist:1", "phog", "phog:0"];

#[test]
fn pyramid_descriptors_are_finite_unit_vectors_of_their_stated_dimension() {
    let images = [
        ("random 100x80", random_image(100, 80, 3)),
        ("structured 64x32", structured_image(64, 32)),
        ("structured 256x256", structured_image(256, 256)),
        ("random 11x10", random_image(11, 10, 4)),
    ];
    for s in PYRAMIDS {
        let sp = spec(s);
        for (name, image) in &images {
            let d = describe(&sp, image).unwrap_or_else(|e| panic!("{s} on {name}: {e}"));
            assert_eq!(Some(d.len()), sp.dim(), "{s} on {name}");
            assert_unit(&d, &format!("{s} on {name}"));
        }
    }
    assert_eq!(spec("centrist").dim(), Some(31 * 254));
    assert_eq!(spec("centrist:1").dim(), Some(6 * 254));
    assert_eq!(spec("phog").dim(), Some(85 * 12));
    assert_eq!(spec("phog:4").dim(), Some(341 * 12));
}

#[test]
fn pyramid_specs_round_trip_and_bad_levels_are_rejected() {
    assert_eq!(
        spec("centrist"),
        DescriptorSpec::Base(BaseSpec::Centrist { levels: 2 })
    );
    assert_eq!(
        spec("phog"),
        DescriptorSpec::Base(BaseSpec::Phog { levels: 3 })
    );
    for s in ["centrist:0", "centrist:2", "phog:1", "phog:4"] {
        assert_eq!(spec(s).to_string(), s);
        let back: DescriptorSpec = serde_json::from_str(&format!("\"{s}\"")).unwrap();
        assert_eq!(back, spec(s));
    }
    for bad in [
        "centrist:3",
        "centrist:x",
        "centrist:-1",
        "centrist:1:2",
        "phog:5",
        "phog:",
    ] {
        match bad.parse::<DescriptorSpec>() {
            Err(FeatureError::InvalidSpec(msg)) => assert!(msg.contains(bad), "{bad}: {msg}"),
            other => panic!("{bad:?} gave {other:?}"),
        }
    }
}

#[test]
fn pyramid_descriptors_refuse_constant_and_too_small_images() {
    let flat = GreyImage::from_fn(64, 48, |_, _| 0.37);
    for s in PYRAMIDS {
        assert!(
            matches!(describe(&spec(s), &flat), Err(FeatureError::ConstantImage)),
            "{s}"
        );
    }
    // centrist:2 and phog:2 need 4 interior pixels per side, 6 in all.
    let tiny = random_image(5, 9, 5);
    for s in ["centrist:2", "phog:2"] {
        assert!(
            matches!(
                describe(&spec(s), &tiny),
                Err(FeatureError::ImageTooSmall { min_width: 6, .. })
            ),
            "{s}"
        );
    }
}

#[test]
fn centrist_ignores_brightness_but_sees_where_the_structure_is() {
    let image = structured_image(96, 80);
    // Any increasing map of intensities keeps the census codes, hence the descriptor.
    let gamma = GreyImage::from_fn(96, 80, |x, y| 0.1 + 0.8 * image.get(x, y).powf(2.2));
    let c = spec("centrist");
    let d = describe(&c, &image).unwrap();
    assert!(max_diff(&d, &describe(&c, &gamma).unwrap()) < 1e-12);
    // Flipping the image upside down swaps the census bits of the rows above and below, so
    // the whole-image histogram (level 0) is the same up to a permutation of the codes; but
    // the structure moves between blocks, so the finer levels change. (The flat codes 0 and
    // 255 that CENTRIST leaves out map to themselves.)
    let flipped = GreyImage::from_fn(96, 80, |x, y| image.get(x, 79 - y));
    let f = describe(&c, &flipped).unwrap();
    let bins = l1place::features::CENTRIST_BINS;
    let (d0, d_rest) = d.split_at(bins);
    let (f0, f_rest) = f.split_at(bins);
    let sorted = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v
    };
    assert!(max_diff(&sorted(d0), &sorted(f0)) < 1e-12);
    let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    let cos = cosine(d_rest, f_rest) / (norm(d_rest) * norm(f_rest));
    assert!(cos < 0.99, "finer levels barely changed: cosine {cos}");
}

#[test]
fn phog_mass_follows_the_gradient_orientation_and_turns_with_the_image() {
    let stripes = GreyImage::from_fn(96, 72, |x, _| {
        0.5 + 0.4 * (x as f32 * std::f32::consts::TAU / 12.0).sin()
    });
    let p = spec("phog:2");
    let shares = |d: &[f64]| {
        let mut sums = [0.0; 12];
        for (i, v) in d.iter().enumerate() {
            sums[i % 12] += v * v;
        }
        sums
    };
    // Gradient along x: θ = 0°, the bins centred at 7.5° and 172.5°.
    let s = shares(&describe(&p, &stripes).unwrap());
    assert!(s[0] + s[11] > 0.95, "{s:?}");
    // A quarter turn: θ = 90°, the bins centred at 82.5° and 97.5°.
    let s = shares(&describe(&p, &rotate90(&stripes)).unwrap());
    assert!(s[5] + s[6] > 0.95, "{s:?}");
}

#[test]
fn pca_fitted_on_descriptors_projects_to_unit_vectors_and_refuses_bad_input() {
    let data: Vec<Vec<f64>> = (0..12)
        .map(|k| describe(&spec("phog:1"), &random_image(40, 30, 100 + k)).unwrap())
        .collect();
    let pca = l1place::features::Pca::fit(&data, 5).unwrap();
    assert_eq!((pca.dim(), pca.components()), (60, 5));
    for d in &data {
        assert_unit(&pca.project(d).unwrap(), "projection");
    }
    // The training descriptors are spread most along the first axis.
    let spread = |axis: usize| {
        data.iter()
            .map(|d| pca.coordinates(d).unwrap()[axis].powi(2))
            .sum::<f64>()
    };
    assert!(spread(0) >= spread(4));
    assert!(matches!(
        l1place::features::Pca::fit(&data, 12),
        Err(FeatureError::InvalidProjection(msg)) if msg.contains("12")
    ));
    assert!(pca.project(&[0.5; 7]).is_err());
}

#[test]
fn concatenated_descriptor_is_its_parts_normalised_weighted_and_joined() {
    let image = structured_image(96, 72);
    let concat = spec("centrist:1^0.5+gist*0.6+hog:32x16");
    assert_eq!(concat.to_string(), "centrist:1^0.5+gist*0.6+hog:32x16");
    assert_eq!(spec(&concat.to_string()), concat);
    let back: DescriptorSpec = serde_json::from_str(&format!("\"{concat}\"")).unwrap();
    assert_eq!(back, concat);
    let d = describe(&concat, &image).unwrap();
    assert_eq!(Some(d.len()), concat.dim());
    assert_unit(&d, "concatenation");
    // The extractor (its own GIST bank) agrees with `describe`.
    let e = Extractor::new(concat).unwrap().describe(&image).unwrap();
    assert!(max_diff(&d, &e) < 1e-12);
    // Block by block: the power-normalised unit part times its weight, over the common norm.
    let centrist = describe(&spec("centrist:1"), &image).unwrap();
    let gist = describe(&spec("gist"), &image).unwrap();
    let hog = describe(&spec("hog:32x16"), &image).unwrap();
    let mut sqrt: Vec<f64> = centrist.iter().map(|v| v.sqrt()).collect();
    let n = sqrt.iter().map(|v| v * v).sum::<f64>().sqrt();
    sqrt.iter_mut().for_each(|v| *v /= n);
    let total = (1.0f64 + 0.36 + 1.0).sqrt();
    let expected: Vec<f64> = sqrt
        .iter()
        .map(|v| v / total)
        .chain(gist.iter().map(|v| 0.6 * v / total))
        .chain(hog.iter().map(|v| v / total))
        .collect();
    assert!(max_diff(&d, &expected) < 1e-12);
    // A constant image has no part to normalise; bad parts are typed errors naming the input.
    let flat = GreyImage::from_fn(64, 48, |_, _| 0.5);
    assert!(matches!(
        describe(&concat, &flat),
        Err(FeatureError::ConstantImage)
    ));
    for bad in ["centrist+file", "gist*0", "gist^2", "centrist+centrist:9"] {
        match bad.parse::<DescriptorSpec>() {
            Err(FeatureError::InvalidSpec(msg)) => {
                assert!(
                    msg.contains(bad.split('+').next_back().unwrap()),
                    "{bad}: {msg}"
                )
            }
            other => panic!("{bad:?} gave {other:?}"),
        }
    }
}

#[test]
fn mirrored_image_reverses_every_row_and_twice_is_the_image() {
    let image = random_image(7, 5, 3);
    let m = image.mirrored();
    assert_eq!((m.width, m.height), (7, 5));
    for y in 0..5 {
        for x in 0..7 {
            assert_eq!(m.get(x, y), image.get(6 - x, y));
        }
    }
    assert_eq!(m.mirrored(), image);
}
