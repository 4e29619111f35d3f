//! Readers of image sequences, feature matrices, ground truth and labelled folders: bit-exact
//! round trips, a typed error naming the file for every bad input, and the real datasets.

use crate::common;

use std::fs;
use std::path::{Path, PathBuf};

use l1place::datasets::ground_truth::{GroundTruth, GroundTruthSpec, Setting};
use l1place::datasets::matrix::{read_matrix, write_csv, write_npy, FeatureMatrix, Orientation};
use l1place::datasets::sequence::{list_images, natural_cmp, resolve_sources};
use l1place::datasets::{labelled_folders, parse_sources, DatasetError, Source};

fn touch(path: &Path) {
    fs::write(path, b"").unwrap();
}

fn names(paths: &[PathBuf]) -> Vec<String> {
    paths
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

/// A `.npy` file from its header fields and raw data bytes, built by hand.
fn npy_bytes(descr: &str, fortran: bool, shape: &str, data: &[u8]) -> Vec<u8> {
    let order = if fortran { "True" } else { "False" };
    let mut header =
        format!("{{'descr': '{descr}', 'fortran_order': {order}, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut bytes = b"\x93NUMPY\x01\x00".to_vec();
    bytes.extend_from_slice(&(header.len() as u16).to_le_bytes());
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend_from_slice(data);
    bytes
}

fn sample_matrix() -> FeatureMatrix {
    // 3 entries per frame, 4 frames, awkward values for the decimal round trip.
    let data = vec![
        0.1,
        -0.0,
        std::f64::consts::PI,
        1e-300,
        5e-324,
        f64::MAX,
        -2.5,
        1.0 / 3.0,
        f64::MIN_POSITIVE,
        123_456_789.123_456_79,
        -7e22,
        0.0,
    ];
    FeatureMatrix {
        rows: 3,
        cols: 4,
        data,
    }
}

fn bits(m: &FeatureMatrix) -> Vec<u64> {
    m.data.iter().map(|v| v.to_bits()).collect()
}

// ---------------------------------------------------------------- image sequences

#[test]
fn natural_order_compares_digit_runs_as_numbers() {
    let mut names = vec![
        "10.jpg",
        "2.jpg",
        "1.jpg",
        "images-00010.png",
        "images-00002.png",
        "a.jpg",
    ];
    names.sort_by(|a, b| natural_cmp(a, b));
    assert_eq!(
        names,
        [
            "1.jpg",
            "2.jpg",
            "10.jpg",
            "a.jpg",
            "images-00002.png",
            "images-00010.png"
        ]
    );
}

#[test]
fn list_images_keeps_images_only_in_natural_order() {
    let dir = tempfile::tempdir().unwrap();
    for name in [
        "10.jpg",
        "2.JPG",
        "1.png",
        "3.pgm",
        "notes.txt",
        "4.jpeg",
        "5.BMP",
    ] {
        touch(&dir.path().join(name));
    }
    fs::create_dir(dir.path().join("sub")).unwrap();
    let images = list_images(dir.path()).unwrap();
    assert_eq!(
        names(&images),
        ["1.png", "2.JPG", "3.pgm", "4.jpeg", "5.BMP", "10.jpg"]
    );
}

#[test]
fn a_folder_of_sub_folders_names_them_instead_of_calling_itself_empty() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["winter", "summer"] {
        std::fs::create_dir(dir.path().join(name)).unwrap();
        touch(&dir.path().join(name).join("1.png"));
    }
    let err = list_images(dir.path()).unwrap_err();
    assert!(
        matches!(err, DatasetError::OnlySubfolders { ref names, .. } if names == "summer, winter"),
        "{err}"
    );
    assert!(!err.to_string().contains("empty"), "{err}");
}

#[test]
fn a_pairs_file_or_a_zero_row_given_as_descriptors_is_named_not_a_feature_matrix() {
    let dir = tempfile::tempdir().unwrap();
    let describe = |name: &str, text: &str| {
        let path = dir.path().join(name);
        fs::write(&path, text).unwrap();
        let source = Source::Matrix(path);
        let config = l1place::datasets::SyntheticConfig::default();
        let spec = l1place::features::DescriptorSpec::File;
        l1place::datasets::load_frames(&source, spec, &config, false, &|_, _| {}).unwrap_err()
    };
    let err = describe("gt_pairs.csv", "0,0\n0,1\n3,1\n").to_string();
    assert!(err.contains("gt_pairs.csv: not a feature matrix"), "{err}");
    assert!(err.contains("--gt"), "{err}");
    let err = describe("zeros.csv", "0.5,0.1,0.2\n0,0,0\n").to_string();
    assert!(err.contains("zeros.csv: not a feature matrix"), "{err}");
    assert!(err.contains("row 1 is all zeros"), "{err}");
}

#[test]
fn empty_folder_folder_without_images_and_missing_folder_are_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let err = list_images(dir.path()).unwrap_err();
    assert!(
        matches!(err, DatasetError::EmptyFolder(ref p) if p == dir.path()),
        "{err}"
    );
    touch(&dir.path().join("readme.txt"));
    let err = list_images(dir.path()).unwrap_err();
    assert!(matches!(err, DatasetError::NoImages(_)), "{err}");
    assert!(err.to_string().contains(&dir.path().display().to_string()));
    let missing = dir.path().join("nowhere");
    let err = list_images(&missing).unwrap_err();
    assert!(
        matches!(err, DatasetError::Io { ref path, .. } if *path == missing),
        "{err}"
    );
}

#[test]
fn several_sources_and_list_files_play_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    fs::create_dir(&a).unwrap();
    fs::create_dir(&b).unwrap();
    for name in ["2.png", "1.png"] {
        touch(&a.join(name));
    }
    touch(&b.join("x.png"));
    let both = resolve_sources(&[b.clone(), a.clone()]).unwrap();
    assert_eq!(both, [b.join("x.png"), a.join("1.png"), a.join("2.png")]);
    let list = dir.path().join("list.txt");
    fs::write(&list, "# the route\nb/x.png\n\na   # a whole folder\n").unwrap();
    let listed = resolve_sources(std::slice::from_ref(&list)).unwrap();
    assert_eq!(
        listed,
        [
            dir.path().join("b/x.png"),
            dir.path().join("a/1.png"),
            dir.path().join("a/2.png")
        ]
    );
    fs::write(&list, "missing.png\n").unwrap();
    let err = resolve_sources(&[list]).unwrap_err();
    assert!(matches!(err, DatasetError::Io { .. }), "{err}");
}

#[test]
fn sources_are_synthetic_a_matrix_or_images() {
    let dir = tempfile::tempdir().unwrap();
    assert_eq!(
        parse_sources(&["synthetic".into()]).unwrap(),
        Source::Synthetic
    );
    let npy = dir.path().join("f.npy");
    write_npy(&npy, &sample_matrix(), Orientation::RowPerFrame).unwrap();
    let arg = npy.display().to_string();
    assert_eq!(
        parse_sources(std::slice::from_ref(&arg)).unwrap(),
        Source::Matrix(npy)
    );
    touch(&dir.path().join("1.png"));
    let folder = dir.path().display().to_string();
    assert_eq!(
        parse_sources(std::slice::from_ref(&folder)).unwrap(),
        Source::Images(vec![dir.path().join("1.png")])
    );
    let err = parse_sources(&["synthetic".into(), folder.clone()]).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidSpec { .. }), "{err}");
    let err = parse_sources(&[arg, folder]).unwrap_err();
    assert!(matches!(err, DatasetError::InvalidSpec { .. }), "{err}");
    assert!(parse_sources(&[]).is_err());
}

// ---------------------------------------------------------------- feature matrices

#[test]
fn npy_round_trip_is_bit_exact_in_both_orientations() {
    let dir = tempfile::tempdir().unwrap();
    let m = sample_matrix();
    for orientation in [Orientation::RowPerFrame, Orientation::ColumnPerFrame] {
        let path = dir.path().join("m.npy");
        write_npy(&path, &m, orientation).unwrap();
        let back = read_matrix(&path, orientation).unwrap();
        assert_eq!((back.rows, back.cols), (3, 4));
        assert_eq!(bits(&back), bits(&m));
    }
    // Written one row per frame, read one column per frame: the transpose.
    let path = dir.path().join("t.npy");
    write_npy(&path, &m, Orientation::RowPerFrame).unwrap();
    let t = read_matrix(&path, Orientation::ColumnPerFrame).unwrap();
    assert_eq!((t.rows, t.cols), (4, 3));
    assert_eq!(t.data[1].to_bits(), m.data[3].to_bits());
}

#[test]
fn npy_files_written_by_others_f32_f64_either_endianness_c_or_fortran() {
    let dir = tempfile::tempdir().unwrap();
    // Frames [1, 2, 3] and [4, 5, 6]: a 2 × 3 array, one row per frame.
    let values = [1.0f64, 2.0, 3.0, 4.0, 5.0, 6.0];
    let fortran_order = [1.0f64, 4.0, 2.0, 5.0, 3.0, 6.0];
    let cases: Vec<(&str, bool, Vec<u8>)> = vec![
        (
            "<f8",
            false,
            values.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ),
        (
            ">f8",
            false,
            values.iter().flat_map(|v| v.to_be_bytes()).collect(),
        ),
        (
            "<f4",
            false,
            values
                .iter()
                .flat_map(|&v| (v as f32).to_le_bytes())
                .collect(),
        ),
        (
            ">f4",
            true,
            fortran_order
                .iter()
                .flat_map(|&v| (v as f32).to_be_bytes())
                .collect(),
        ),
        (
            "<f8",
            true,
            fortran_order.iter().flat_map(|v| v.to_le_bytes()).collect(),
        ),
    ];
    for (descr, fortran, data) in cases {
        let path = dir.path().join("x.npy");
        fs::write(&path, npy_bytes(descr, fortran, "(2, 3)", &data)).unwrap();
        let m = read_matrix(&path, Orientation::RowPerFrame).unwrap();
        assert_eq!((m.rows, m.cols), (3, 2), "{descr} fortran={fortran}");
        assert_eq!(m.data, values, "{descr} fortran={fortran}");
        let t = read_matrix(&path, Orientation::ColumnPerFrame).unwrap();
        assert_eq!((t.rows, t.cols), (2, 3));
        assert_eq!(t.data, fortran_order, "{descr} fortran={fortran}");
    }
    // f32 values survive exactly.
    let x = 0.1f32;
    let path = dir.path().join("f32.npy");
    fs::write(&path, npy_bytes("<f4", false, "(1, 1)", &x.to_le_bytes())).unwrap();
    assert_eq!(
        read_matrix(&path, Orientation::RowPerFrame).unwrap().data,
        [f64::from(x)]
    );
    // A 1-D array is one frame.
    fs::write(&path, npy_bytes("<f8", false, "(3,)", &[0u8; 24])).unwrap();
    let one = read_matrix(&path, Orientation::RowPerFrame).unwrap();
    assert_eq!((one.rows, one.cols), (3, 1));
}

#[test]
fn bad_npy_files_are_typed_errors() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.npy");
    let data: Vec<u8> = (0..12).flat_map(|v| f64::from(v).to_le_bytes()).collect();
    // Truncated data.
    let whole = npy_bytes("<f8", false, "(3, 4)", &data);
    fs::write(&path, &whole[..whole.len() - 5]).unwrap();
    let err = read_matrix(&path, Orientation::RowPerFrame).unwrap_err();
    assert!(matches!(err, DatasetError::MalformedNpy { .. }), "{err}");
    assert!(err.to_string().contains("bad.npy"));
    // Truncated inside the header.
    fs::write(&path, &whole[..40]).unwrap();
    let err = read_matrix(&path, Orientation::RowPerFrame).unwrap_err();
    assert!(matches!(err, DatasetError::MalformedNpy { .. }), "{err}");
    // A header claiming 10^12 elements, and one whose shape product overflows.
    for shape in ["(1000000, 1000000)", "(18446744073709551615, 3)"] {
        fs::write(&path, npy_bytes("<f8", false, shape, &data)).unwrap();
        let err = read_matrix(&path, Orientation::RowPerFrame).unwrap_err();
        assert!(
            matches!(err, DatasetError::TooLarge { .. }),
            "{shape}: {err}"
        );
    }
    // Not f32/f64, three dimensions, no magic, NaN.
    fs::write(&path, npy_bytes("<i4", false, "(3, 4)", &data)).unwrap();
    assert!(matches!(
        read_matrix(&path, Orientation::RowPerFrame),
        Err(DatasetError::MalformedNpy { .. })
    ));
    fs::write(&path, npy_bytes("<f8", false, "(1, 3, 4)", &data)).unwrap();
    assert!(matches!(
        read_matrix(&path, Orientation::RowPerFrame),
        Err(DatasetError::MalformedNpy { .. })
    ));
    fs::write(&path, b"not a numpy file at all").unwrap();
    assert!(matches!(
        read_matrix(&path, Orientation::RowPerFrame),
        Err(DatasetError::MalformedNpy { .. })
    ));
    let mut nan = data.clone();
    nan[5 * 8..6 * 8].copy_from_slice(&f64::NAN.to_le_bytes());
    fs::write(&path, npy_bytes("<f8", false, "(3, 4)", &nan)).unwrap();
    let err = read_matrix(&path, Orientation::RowPerFrame).unwrap_err();
    assert!(
        matches!(
            err,
            DatasetError::NonFinite {
                frame: 1,
                entry: 1,
                ..
            }
        ),
        "{err}"
    );
    fs::write(&path, npy_bytes("<f8", false, "(0, 4)", &[])).unwrap();
    assert!(matches!(
        read_matrix(&path, Orientation::RowPerFrame),
        Err(DatasetError::EmptyMatrix(_))
    ));
}

#[test]
fn csv_round_trip_is_bit_exact_in_both_orientations() {
    let dir = tempfile::tempdir().unwrap();
    let m = sample_matrix();
    for orientation in [Orientation::RowPerFrame, Orientation::ColumnPerFrame] {
        let path = dir.path().join("m.csv");
        write_csv(&path, &m, orientation).unwrap();
        let back = read_matrix(&path, orientation).unwrap();
        assert_eq!((back.rows, back.cols), (3, 4));
        assert_eq!(bits(&back), bits(&m));
    }
}

#[test]
fn csv_header_is_skipped_only_on_the_first_line() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("h.csv");
    fs::write(&path, "a,b\n1, 2\n3,4\n\n").unwrap();
    let m = read_matrix(&path, Orientation::RowPerFrame).unwrap();
    assert_eq!((m.rows, m.cols, m.data), (2, 2, vec![1.0, 2.0, 3.0, 4.0]));
    fs::write(&path, "\u{feff}1,2\n").unwrap();
    assert_eq!(
        read_matrix(&path, Orientation::RowPerFrame).unwrap().data,
        [1.0, 2.0]
    );
    fs::write(&path, "1,2\na,b\n").unwrap();
    let err = read_matrix(&path, Orientation::RowPerFrame).unwrap_err();
    assert!(
        matches!(err, DatasetError::MalformedCsv { line: 2, .. }),
        "{err}"
    );
}

#[test]
fn ragged_and_non_finite_csv_lines_are_reported_with_their_number() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("r.csv");
    fs::write(&path, "x,y,z\n1,2,3\n4,5,6\n7,8\n").unwrap();
    let err = read_matrix(&path, Orientation::RowPerFrame).unwrap_err();
    assert!(
        matches!(err, DatasetError::MalformedCsv { line: 4, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("r.csv, line 4"), "{err}");
    fs::write(&path, "1,2,3\n4,NaN,6\n").unwrap();
    let err = read_matrix(&path, Orientation::RowPerFrame).unwrap_err();
    assert!(
        matches!(err, DatasetError::MalformedCsv { line: 2, .. }),
        "{err}"
    );
    fs::write(&path, "1,2,3\n4,inf,6\n").unwrap();
    assert!(matches!(
        read_matrix(&path, Orientation::RowPerFrame),
        Err(DatasetError::MalformedCsv { line: 2, .. })
    ));
    fs::write(&path, "only,a,header\n").unwrap();
    assert!(matches!(
        read_matrix(&path, Orientation::RowPerFrame),
        Err(DatasetError::EmptyMatrix(_))
    ));
}

// ---------------------------------------------------------------- ground truth

fn write_gt_image(path: &Path, width: u32, height: u32, on: &[(u32, u32)]) {
    let mut image = image::GrayImage::new(width, height);
    for &(row, col) in on {
        image.put_pixel(col, row, image::Luma([255]));
    }
    image.save(path).unwrap();
}

#[test]
fn matrix_image_ground_truth_reads_rows_as_queries() {
    let dir = tempfile::tempdir().unwrap();
    for ext in ["png", "bmp"] {
        let path = dir.path().join(format!("gt.{ext}"));
        write_gt_image(&path, 5, 5, &[(3, 0), (4, 0), (4, 1)]);
        let gt = GroundTruth::from_matrix_image(&path, Setting::Loop, 5, 5).unwrap();
        assert_eq!(gt.matches(4), [0, 1]);
        assert!(gt.is_match(3, 0) && !gt.is_match(0, 3));
        assert_eq!((gt.frames_with_match(), gt.positives()), (2, 3));
        assert_eq!(gt.outside_window(3).positives(), 1);
    }
}

#[test]
fn non_square_and_wrongly_sized_ground_truth_images_state_both_sizes() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("gt.png");
    write_gt_image(&path, 5, 4, &[]);
    let err = GroundTruth::from_matrix_image(&path, Setting::Loop, 5, 5).unwrap_err();
    assert!(
        matches!(
            err,
            DatasetError::NotSquare {
                width: 5,
                height: 4,
                ..
            }
        ),
        "{err}"
    );
    write_gt_image(&path, 6, 6, &[]);
    let err = GroundTruth::from_matrix_image(&path, Setting::Loop, 5, 5).unwrap_err();
    assert!(matches!(err, DatasetError::GroundTruthSize { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("gt.png") && text.contains('5') && text.contains('6'),
        "{text}"
    );
    // In the match setting the image is queries × references and need not be square.
    write_gt_image(&path, 6, 4, &[(2, 5)]);
    let gt = GroundTruth::from_matrix_image(&path, Setting::Match, 4, 6).unwrap();
    assert_eq!((gt.frames, gt.references, gt.matches(2)), (4, 6, &[5][..]));
}

#[test]
fn pairs_csv_ground_truth_checks_indices_with_the_line_number() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("pairs.csv");
    fs::write(&path, "i,j\n5,1\n5,0\n3,1\n").unwrap();
    let gt = GroundTruth::from_pairs_csv(&path, Setting::Loop, 6, 6).unwrap();
    assert_eq!(gt.matches(5), [0, 1]);
    assert_eq!(gt.frames_with_match(), 2);
    fs::write(&path, "5,1\n6,0\n").unwrap();
    let err = GroundTruth::from_pairs_csv(&path, Setting::Loop, 6, 6).unwrap_err();
    assert!(
        matches!(err, DatasetError::MalformedCsv { line: 2, .. }),
        "{err}"
    );
    fs::write(&path, "1,2.5\n").unwrap();
    assert!(GroundTruth::from_pairs_csv(&path, Setting::Loop, 6, 6).is_err());
    // Written and read back.
    let out = dir.path().join("out.csv");
    gt.write_pairs_csv(&out).unwrap();
    assert_eq!(
        GroundTruth::from_pairs_csv(&out, Setting::Loop, 6, 6).unwrap(),
        gt
    );
    // Match: query index then reference index, each within its own set.
    fs::write(&path, "0,9\n").unwrap();
    let gt = GroundTruth::from_pairs_csv(&path, Setting::Match, 1, 10).unwrap();
    assert!(gt.is_match(0, 9));
    assert!(GroundTruth::from_pairs_csv(&path, Setting::Match, 10, 1).is_err());
}

#[test]
fn poses_csv_ground_truth_uses_radius_and_temporal_window() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("poses.csv");
    // A square loop: frame 4 is back at frame 0, frame 5 near frame 1; frame 1 is near 0.
    fs::write(&path, "x,y\n0,0\n0.5,0\n10,0\n10,10\n0.2,0.1\n0.6,0\n").unwrap();
    let gt = GroundTruth::from_poses_csv(&path, 6, 1.0, 2).unwrap();
    assert_eq!(gt.matches(4), [0, 1]);
    assert_eq!(gt.matches(5), [0, 1]);
    assert!(gt.matches(1).is_empty(), "inside the window");
    assert_eq!(gt.frames_with_match(), 2);
    let err = GroundTruth::from_poses_csv(&path, 7, 1.0, 2).unwrap_err();
    assert!(matches!(err, DatasetError::GroundTruthSize { .. }), "{err}");
    fs::write(&path, "1,2,3,4\n").unwrap();
    assert!(matches!(
        GroundTruth::from_poses_csv(&path, 1, 1.0, 0),
        Err(DatasetError::MalformedCsv { line: 1, .. })
    ));
}

#[test]
fn aligned_ground_truth_for_loops_and_for_matching() {
    let spec: GroundTruthSpec = "aligned:2".parse().unwrap();
    assert_eq!(spec, GroundTruthSpec::Aligned(2));
    assert_eq!(
        "gt.bmp".parse::<GroundTruthSpec>().unwrap(),
        GroundTruthSpec::File("gt.bmp".into())
    );
    assert!("aligned:x".parse::<GroundTruthSpec>().is_err());
    let gt = spec.load_loop(20, None, 0).unwrap();
    assert_eq!((gt.setting, gt.frames), (Setting::Loop, 20));
    assert_eq!(gt.matches(10), [0, 1, 2]);
    assert_eq!(gt.matches(15), [3, 4, 5, 6, 7]);
    assert_eq!(gt.matches(19), [7, 8, 9]);
    assert!(gt.matches(9).is_empty());
    assert_eq!(gt.frames_with_match(), 10);
    assert!(spec.load_loop(21, None, 0).is_err());
    let m = spec.load_match(10, 10).unwrap();
    assert_eq!(
        (m.setting, m.frames, m.references),
        (Setting::Match, 10, 10)
    );
    assert_eq!(m.matches(0), [0, 1, 2]);
    assert_eq!(m.matches(5), [3, 4, 5, 6, 7]);
    assert!(spec.load_match(10, 11).is_err());
}

// ---------------------------------------------------------------- labelled folders

#[test]
fn labelled_folders_sort_classes_and_reject_empty_ones() {
    let dir = tempfile::tempdir().unwrap();
    for (class, files) in [
        ("office", vec!["2.jpg", "10.jpg"]),
        ("corridor", vec!["a.png"]),
    ] {
        fs::create_dir(dir.path().join(class)).unwrap();
        for f in files {
            touch(&dir.path().join(class).join(f));
        }
    }
    let set = labelled_folders(dir.path()).unwrap();
    assert_eq!(set.classes, ["corridor", "office"]);
    let items: Vec<(String, usize)> = set
        .items
        .iter()
        .map(|(p, c)| (p.file_name().unwrap().to_string_lossy().into_owned(), *c))
        .collect();
    assert_eq!(
        items,
        [
            ("a.png".into(), 0),
            ("2.jpg".into(), 1),
            ("10.jpg".into(), 1)
        ]
    );
    fs::create_dir(dir.path().join("kitchen")).unwrap();
    let err = labelled_folders(dir.path()).unwrap_err();
    assert!(
        matches!(err, DatasetError::EmptyClass { ref class, .. } if class == "kitchen"),
        "{err}"
    );
    let empty = tempfile::tempdir().unwrap();
    assert!(matches!(
        labelled_folders(empty.path()),
        Err(DatasetError::NoClasses(_))
    ));
}

// ---------------------------------------------------------------- real data

#[test]
fn rtabmap_corridor_lists_84_frames_in_order_with_its_ground_truth() {
    let Some(root) = common::dataset("rtabmap-corridor") else {
        return;
    };
    // The ground-truth image sits beside the frames: it is listed (last) unless excluded.
    let gt_path = root.join("ground_truth.bmp");
    let all = list_images(&root).unwrap();
    assert_eq!(all.len(), 85);
    assert_eq!(all[84], gt_path);
    let source = parse_sources(&[root.display().to_string()]).unwrap();
    let Source::Images(images) = source.excluding(std::slice::from_ref(&gt_path)) else {
        panic!("not images")
    };
    let expected: Vec<String> = (1..=84).map(|k| format!("{k}.jpg")).collect();
    assert_eq!(names(&images), expected);
    let spec: GroundTruthSpec = gt_path.display().to_string().parse().unwrap();
    let gt = spec.load_loop(84, None, 0).unwrap();
    assert_eq!(gt.frames, 84);
    assert_eq!(gt.positives(), 228);
    assert_eq!(gt.frames_with_match(), 44);
    assert_eq!(gt.matches(40), [0, 1, 2]);
    assert_eq!(gt.matches(59), [17, 18, 19, 20, 21]);
    assert_eq!(gt.matches(82), [1, 2, 3, 40, 41, 42, 43, 44]);
    let err = spec.load_loop(83, None, 0).unwrap_err();
    assert!(matches!(err, DatasetError::GroundTruthSize { .. }), "{err}");
}

#[test]
fn nordland_has_3576_aligned_frames_per_season() {
    let Some(root) = common::dataset("nordland") else {
        return;
    };
    let summer = list_images(&root.join("summer")).unwrap();
    let winter = list_images(&root.join("winter")).unwrap();
    assert_eq!((summer.len(), winter.len()), (3576, 3576));
    assert_eq!(names(&summer), names(&winter));
    let played = resolve_sources(&[root.join("summer"), root.join("winter")]).unwrap();
    let gt = GroundTruthSpec::Aligned(2)
        .load_loop(played.len(), None, 0)
        .unwrap();
    assert_eq!(gt.matches(3576 + 100), [98, 99, 100, 101, 102]);
}

#[test]
fn scene15_training_set_has_15_classes_of_100() {
    let Some(root) = common::dataset("scene15") else {
        return;
    };
    let set = labelled_folders(&root.join("train")).unwrap();
    assert_eq!(set.classes.len(), 15);
    assert_eq!(set.items.len(), 1500);
    assert!((0..15).all(|c| set.count(c) == 100));
    assert_eq!(set.classes[0], "Bedroom");
}
