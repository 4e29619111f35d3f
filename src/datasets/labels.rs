//! Labelled image sets for place categorization: a root folder with one sub-folder per class,
//! classes sorted by name (natural order), the images of each class in natural order.

use std::fs;
use std::path::{Path, PathBuf};

use super::sequence::{list_images, natural_cmp};
use super::{DatasetError, Result};

/// Images with class labels.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelledSet {
    /// Class names, sorted; a label is an index into this list.
    pub classes: Vec<String>,
    /// Every image with its class index, class by class.
    pub items: Vec<(PathBuf, usize)>,
}

impl LabelledSet {
    /// Number of images labelled `class`.
    pub fn count(&self, class: usize) -> usize {
        self.items.iter().filter(|(_, c)| *c == class).count()
    }
}

/// Reads `root/<Class>/<images>`; a class folder without images or a root without class
/// folders is an error naming it.
pub fn labelled_folders(root: &Path) -> Result<LabelledSet> {
    let entries = fs::read_dir(root).map_err(|e| DatasetError::io(root, e))?;
    let mut folders = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| DatasetError::io(root, e))?;
        let path = entry.path();
        if path.is_dir() {
            let name = entry.file_name().to_string_lossy().into_owned();
            if !name.starts_with('.') {
                folders.push((name, path));
            }
        }
    }
    if folders.is_empty() {
        return Err(DatasetError::NoClasses(root.to_path_buf()));
    }
    folders.sort_by(|a, b| natural_cmp(&a.0, &b.0));
    let mut set = LabelledSet {
        classes: Vec::with_capacity(folders.len()),
        items: Vec::new(),
    };
    for (label, (name, path)) in folders.into_iter().enumerate() {
        let images = match list_images(&path) {
            Ok(images) => images,
            Err(
                DatasetError::EmptyFolder(_)
                | DatasetError::NoImages(_)
                | DatasetError::OnlySubfolders { .. },
            ) => return Err(DatasetError::EmptyClass { path, class: name }),
            Err(e) => return Err(e),
        };
        set.items.extend(images.into_iter().map(|p| (p, label)));
        set.classes.push(name);
    }
    Ok(set)
}

/// Reads a labels file for feature matrices: one class name (or number) per line, line `k`
/// labelling row `k`; surrounding blanks and a final newline are ignored, an empty line in
/// between or an empty file is an error naming the line.
pub fn read_labels(path: &Path) -> Result<Vec<String>> {
    let text = fs::read_to_string(path).map_err(|e| DatasetError::io(path, e))?;
    let lines: Vec<&str> = text.trim_end().lines().map(str::trim).collect();
    if let Some(k) = lines.iter().position(|l| l.is_empty()) {
        return Err(DatasetError::MalformedCsv {
            path: path.to_path_buf(),
            line: k + 1,
            reason: "empty label (one class name per line expected)".to_string(),
        });
    }
    Ok(lines.into_iter().map(str::to_string).collect())
}
