//! Image sequences: the image files of a folder in natural order of their names (`2.jpg`
//! before `10.jpg`, digit runs compared as numbers), and sources made of several folders,
//! image files and `.txt` list files (one path per line, relative to the list file, `#`
//! starts a comment) played one after the other.

use std::cmp::Ordering;
use std::fs;
use std::path::{Path, PathBuf};

use super::{extension_lower, DatasetError, Result};

/// File extensions recognised as images (compared case-insensitively).
pub const IMAGE_EXTENSIONS: [&str; 7] = ["png", "jpg", "jpeg", "bmp", "pgm", "ppm", "pnm"];

/// True when the path's extension is one of [`IMAGE_EXTENSIONS`].
pub fn is_image(path: &Path) -> bool {
    extension_lower(path).is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.as_str()))
}

/// Natural order of two strings: digit runs compare by numeric value, other text by character.
pub fn natural_cmp(a: &str, b: &str) -> Ordering {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i].is_ascii_digit() && b[j].is_ascii_digit() {
            let (si, sj) = (i, j);
            while i < a.len() && a[i].is_ascii_digit() {
                i += 1;
            }
            while j < b.len() && b[j].is_ascii_digit() {
                j += 1;
            }
            let da = trim_zeros(&a[si..i]);
            let db = trim_zeros(&b[sj..j]);
            let by_value = da.len().cmp(&db.len()).then_with(|| da.cmp(db));
            // Equal values: fewer leading zeros first, so the order is total.
            let order = by_value.then_with(|| (i - si).cmp(&(j - sj)));
            if order != Ordering::Equal {
                return order;
            }
        } else {
            if a[i] != b[j] {
                return a[i].cmp(&b[j]);
            }
            i += 1;
            j += 1;
        }
    }
    (a.len() - i).cmp(&(b.len() - j))
}

fn trim_zeros(digits: &[u8]) -> &[u8] {
    let first = digits
        .iter()
        .position(|&d| d != b'0')
        .unwrap_or(digits.len());
    &digits[first..]
}

/// The image files of `folder` (not recursive), in natural order of their file names.
pub fn list_images(folder: &Path) -> Result<Vec<PathBuf>> {
    let entries = fs::read_dir(folder).map_err(|e| DatasetError::io(folder, e))?;
    let mut any_file = false;
    let mut images = Vec::new();
    let mut subfolders = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| DatasetError::io(folder, e))?;
        let path = entry.path();
        if path.is_dir() {
            subfolders.push(file_name(&path));
        }
        if !path.is_file() {
            continue;
        }
        any_file = true;
        if is_image(&path) {
            images.push(path);
        }
    }
    if images.is_empty() {
        return Err(no_images(folder, any_file, subfolders));
    }
    images.sort_by(|a, b| natural_cmp(&file_name(a), &file_name(b)));
    Ok(images)
}

/// Why a folder gave no images: it holds other files, only sub-folders (named), or nothing.
fn no_images(folder: &Path, any_file: bool, mut subfolders: Vec<String>) -> DatasetError {
    let folder = folder.to_path_buf();
    if any_file {
        return DatasetError::NoImages(folder);
    }
    if subfolders.is_empty() {
        return DatasetError::EmptyFolder(folder);
    }
    subfolders.sort_by(|a, b| natural_cmp(a, b));
    let more = subfolders.len().saturating_sub(5);
    subfolders.truncate(5);
    let mut names = subfolders.join(", ");
    if more > 0 {
        names.push_str(&format!(" and {more} more"));
    }
    DatasetError::OnlySubfolders { folder, names }
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default()
}

/// The image files of several sources played in order: a folder gives its images, an image
/// file itself, a `.txt` list file the folders or image files it lists.
pub fn resolve_sources(sources: &[PathBuf]) -> Result<Vec<PathBuf>> {
    let mut images = Vec::new();
    for source in sources {
        if extension_lower(source).as_deref() == Some("txt") {
            for listed in read_list(source)? {
                push_source(&listed, &mut images)?;
            }
        } else {
            push_source(source, &mut images)?;
        }
    }
    Ok(images)
}

fn push_source(source: &Path, images: &mut Vec<PathBuf>) -> Result<()> {
    let meta = fs::metadata(source).map_err(|e| DatasetError::io(source, e))?;
    if meta.is_dir() {
        images.extend(list_images(source)?);
    } else if is_image(source) {
        images.push(source.to_path_buf());
    } else {
        return Err(DatasetError::InvalidSpec {
            spec: source.display().to_string(),
            reason: "neither a folder, an image file nor a .txt list".to_string(),
        });
    }
    Ok(())
}

/// `images` without the files in `exclude` (compared after canonicalisation; a bare file name
/// leaves out every image of that name), e.g. a ground-truth matrix image stored beside the
/// frames it describes.
pub fn exclude_files(images: Vec<PathBuf>, exclude: &[PathBuf]) -> Vec<PathBuf> {
    images
        .into_iter()
        .filter(|p| !exclude.iter().any(|e| excludes(e, p)))
        .collect()
}

/// The entries of `exclude` that leave out none of `images`.
pub fn unmatched_excludes(images: &[PathBuf], exclude: &[PathBuf]) -> Vec<PathBuf> {
    exclude
        .iter()
        .filter(|e| !images.iter().any(|p| excludes(e, p)))
        .cloned()
        .collect()
}

/// Whether `entry` leaves out `image`: the same file (paths compared canonically), or, for a
/// bare file name (no folder in it), any image of that name.
fn excludes(entry: &Path, image: &Path) -> bool {
    let canonical = |p: &Path| fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
    let bare = entry.components().count() == 1 && !entry.exists();
    match bare {
        true => image.file_name() == Some(entry.as_os_str()),
        false => canonical(entry) == canonical(image),
    }
}

/// The paths in a list file, resolved relative to the list file's folder.
fn read_list(list: &Path) -> Result<Vec<PathBuf>> {
    let text = fs::read_to_string(list).map_err(|e| DatasetError::io(list, e))?;
    let base = list.parent().unwrap_or(Path::new(""));
    let mut paths = Vec::new();
    for (number, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let path = base.join(line);
        if extension_lower(&path).as_deref() == Some("txt") {
            return Err(DatasetError::MalformedCsv {
                path: list.to_path_buf(),
                line: number + 1,
                reason: "list files cannot include other list files".to_string(),
            });
        }
        paths.push(path);
    }
    if paths.is_empty() {
        return Err(DatasetError::NoImages(list.to_path_buf()));
    }
    Ok(paths)
}
