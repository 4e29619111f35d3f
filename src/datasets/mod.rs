//! Data in and out of the toolkit: image sequences played in order ([`sequence`]), feature
//! matrices with one descriptor per frame in `.npy` or `.csv` ([`matrix`]), ground truth for
//! loop closure and place recognition ([`ground_truth`]), labelled image folders for place
//! categorization ([`labels`]) and the built-in synthetic world with exact ground truth
//! ([`synthetic`]). Every failure is a [`DatasetError`] that names the file and the problem.

pub mod frame_source;
pub mod frames;
pub mod ground_truth;
pub mod labels;
pub mod map;
pub mod matrix;
pub mod sequence;
pub mod synthetic;

use std::path::{Path, PathBuf};

pub use frame_source::{FrameSource, SourceIndex};
pub use frames::{load_frames, Frames, FramesError};
pub use ground_truth::{GroundTruth, GroundTruthSpec, Setting};
pub use labels::{labelled_folders, LabelledSet};
pub use map::{MapError, PlaceMap};
pub use matrix::{read_matrix, write_csv, write_npy, FeatureMatrix, Orientation};
pub use sequence::{exclude_files, list_images, resolve_sources, unmatched_excludes};
pub use synthetic::{generate, SyntheticConfig, SyntheticWorld};

/// Result type of this module.
pub type Result<T> = std::result::Result<T, DatasetError>;

/// Everything that can go wrong while reading or writing data; each message names the file.
#[derive(Debug, thiserror::Error)]
pub enum DatasetError {
    /// The operating system refused to read or write a path.
    #[error("{}", path.display())]
    Io {
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A folder holds no files at all.
    #[error("{}: the folder is empty", .0.display())]
    EmptyFolder(PathBuf),
    /// A `.npy`/`.csv` source whose rows cannot be descriptors (an all-zero row).
    #[error("{}: not a feature matrix (one descriptor per row): {reason}", path.display())]
    NotDescriptors {
        /// The matrix file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A folder holds no files, only sub-folders (named, at most a few): a dataset root.
    #[error("{}: no images, only sub-folders ({names}); give the sub-folders as sources", folder.display())]
    OnlySubfolders {
        /// The folder.
        folder: PathBuf,
        /// Its sub-folders' names, comma-separated (the first few).
        names: String,
    },
    /// A folder holds files but none with an image extension.
    #[error("{}: no images (png, jpg, jpeg, bmp, pgm, ppm, pnm) in the folder", .0.display())]
    NoImages(PathBuf),
    /// A CSV line that cannot be used.
    #[error("{}, line {line}: {reason}", path.display())]
    MalformedCsv {
        /// The CSV file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A `.npy` file that cannot be used.
    #[error("{}: malformed .npy: {reason}", path.display())]
    MalformedNpy {
        /// The `.npy` file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// A header claims more data than the file can hold (or than memory can address).
    #[error("{}: header claims {claimed} but the file holds only {available} bytes", path.display())]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// What the header claims, in words (element count and bytes).
        claimed: String,
        /// Size of the file in bytes.
        available: u64,
    },
    /// A value that is NaN or infinite.
    #[error("{}: non-finite value {value} at frame {frame}, entry {entry}", path.display())]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 0-based frame index.
        frame: usize,
        /// 0-based entry within the frame's descriptor.
        entry: usize,
        /// The value found.
        value: f64,
    },
    /// A feature matrix without any frame or with zero-length descriptors.
    #[error("{}: the matrix holds no data", .0.display())]
    EmptyMatrix(PathBuf),
    /// Ground truth whose size does not match the number of frames.
    #[error("{}: ground truth has {found}, the sequence needs {expected}", path.display())]
    GroundTruthSize {
        /// The ground-truth file.
        path: PathBuf,
        /// Frames in the sequence (or `queries × references`).
        expected: String,
        /// Size found in the file.
        found: String,
    },
    /// A ground-truth matrix image that is not square.
    #[error("{}: ground-truth image is {width}×{height}, not square", path.display())]
    NotSquare {
        /// The image.
        path: PathBuf,
        /// Width in pixels.
        width: usize,
        /// Height in pixels.
        height: usize,
    },
    /// An image the decoder cannot read.
    #[error("{}: unreadable image: {reason}", path.display())]
    UnreadableImage {
        /// The image.
        path: PathBuf,
        /// The decoder's message.
        reason: String,
    },
    /// A ground-truth specification or source list that makes no sense.
    #[error("invalid specification {spec:?}: {reason}")]
    InvalidSpec {
        /// The specification as given.
        spec: String,
        /// Why it is rejected.
        reason: String,
    },
    /// A configuration field with an unusable value.
    #[error("invalid {field} = {value}: {reason}")]
    InvalidConfig {
        /// The field name.
        field: &'static str,
        /// The value given.
        value: String,
        /// The accepted range.
        reason: &'static str,
    },
    /// A labelled root folder without class sub-folders.
    #[error("{}: no class sub-folders", .0.display())]
    NoClasses(PathBuf),
    /// A class sub-folder without images.
    #[error("{}: class {class:?} has no images", path.display())]
    EmptyClass {
        /// The class folder.
        path: PathBuf,
        /// The class name.
        class: String,
    },
}

impl DatasetError {
    /// Wraps an I/O error with the path it concerns.
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        DatasetError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Where the frames of a run come from.
#[derive(Debug, Clone, PartialEq)]
pub enum Source {
    /// Image files, in playing order.
    Images(Vec<PathBuf>),
    /// A feature matrix file (`.npy` or `.csv`).
    Matrix(PathBuf),
    /// The built-in synthetic world.
    Synthetic,
}

impl Source {
    /// The same source without the image files in `exclude` (e.g. the `--gt` file when it sits
    /// in the image folder, as rtabmap-corridor's `ground_truth.bmp` does).
    pub fn excluding(self, exclude: &[PathBuf]) -> Source {
        match self {
            Source::Images(images) => Source::Images(exclude_files(images, exclude)),
            other => other,
        }
    }
}

/// Interprets command-line sources: the literal `synthetic`, one `.npy`/`.csv` matrix, or any
/// number of image folders, image files and `.txt` list files played in order.
pub fn parse_sources(args: &[String]) -> Result<Source> {
    let invalid = |reason: &str| DatasetError::InvalidSpec {
        spec: args.join(" "),
        reason: reason.to_string(),
    };
    if args.is_empty() {
        return Err(invalid("no source given"));
    }
    if args.iter().any(|a| a == "synthetic") {
        return if args.len() == 1 {
            Ok(Source::Synthetic)
        } else {
            Err(invalid("`synthetic` cannot be combined with other sources"))
        };
    }
    let is_matrix = |a: &String| {
        matches!(
            extension_lower(Path::new(a)).as_deref(),
            Some("npy") | Some("csv")
        )
    };
    if args.iter().any(is_matrix) {
        if args.len() != 1 {
            return Err(invalid(
                "a feature matrix (.npy/.csv) must be the only source",
            ));
        }
        let path = PathBuf::from(&args[0]);
        std::fs::metadata(&path).map_err(|e| DatasetError::io(&path, e))?;
        return Ok(Source::Matrix(path));
    }
    let paths: Vec<PathBuf> = args.iter().map(PathBuf::from).collect();
    Ok(Source::Images(resolve_sources(&paths)?))
}

/// The lower-cased extension of a path, if any.
pub(crate) fn extension_lower(path: &Path) -> Option<String> {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
}

/// Reads an image's dimensions and its 8-bit values (see [`crate::features::load_grey_u8_raw`]).
pub(crate) fn matrix_image(path: &Path) -> Result<(usize, usize, Vec<u8>)> {
    let unreadable = |e: crate::features::FeatureError| DatasetError::UnreadableImage {
        path: path.to_path_buf(),
        reason: std::error::Error::source(&e).map_or_else(|| e.to_string(), |s| s.to_string()),
    };
    crate::features::load_grey_u8_raw(path).map_err(unreadable)
}

/// Reads an image's width and height without decoding its pixels.
pub(crate) fn image_dimensions(path: &Path) -> Result<(usize, usize)> {
    crate::features::image_dimensions(path).map_err(|e| DatasetError::UnreadableImage {
        path: path.to_path_buf(),
        reason: std::error::Error::source(&e).map_or_else(|| e.to_string(), |s| s.to_string()),
    })
}
