//! Small CSV writers (RFC 4180 quoting: a field holding a comma, quote or line break is
//! wrapped in quotes with inner quotes doubled). Files are written atomically; numbers use
//! Rust's shortest round-trip formatting, so reading a value back gives the same `f64`.

use std::io::Write;
use std::path::Path;

use super::metrics::PrPoint;
use super::{io_error, EvalError, Result};

fn quote(field: &str) -> String {
    if field.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", field.replace('"', "\"\""))
    } else {
        field.to_string()
    }
}

fn line(w: &mut dyn Write, fields: impl Iterator<Item = String>) -> std::io::Result<()> {
    let quoted: Vec<String> = fields.map(|f| quote(&f)).collect();
    writeln!(w, "{}", quoted.join(","))
}

/// Writes a header line and one line per row to `path`, atomically.
///
/// Errors: [`EvalError::Empty`] for an empty header, [`EvalError::DimensionMismatch`] for a
/// row whose length differs from the header's (nothing is written then).
pub fn write_csv<I>(path: &Path, header: &[&str], rows: I) -> Result<()>
where
    I: IntoIterator<Item = Vec<String>>,
{
    if header.is_empty() {
        return Err(EvalError::Empty("CSV header"));
    }
    let rows: Vec<Vec<String>> = rows.into_iter().collect();
    if let Some(row) = rows.iter().find(|r| r.len() != header.len()) {
        return Err(EvalError::DimensionMismatch {
            what: "CSV row length",
            expected: header.len(),
            found: row.len(),
        });
    }
    crate::atomic::write_with(path, |w| {
        line(w, header.iter().map(|h| h.to_string()))?;
        for row in rows {
            line(w, row.into_iter())?;
        }
        Ok(())
    })
    .map_err(io_error(path))
}

/// Writes a precision–recall curve as `threshold,precision,recall`.
pub fn write_pr_csv(path: &Path, points: &[PrPoint]) -> Result<()> {
    write_csv(
        path,
        &["threshold", "precision", "recall"],
        points.iter().map(|p| {
            vec![
                p.threshold.to_string(),
                p.precision.to_string(),
                p.recall.to_string(),
            ]
        }),
    )
}

/// Writes a confusion matrix: a `class` column then one column per class and `none`.
///
/// `counts` has one row per class, each with `classes.len()` or `classes.len() + 1` entries.
pub fn write_confusion_csv(path: &Path, classes: &[String], counts: &[Vec<usize>]) -> Result<()> {
    if counts.len() != classes.len() {
        return Err(EvalError::DimensionMismatch {
            what: "confusion rows",
            expected: classes.len(),
            found: counts.len(),
        });
    }
    let width = counts.first().map_or(classes.len(), Vec::len);
    if let Some(row) = counts
        .iter()
        .find(|r| r.len() != width || (width != classes.len() && width != classes.len() + 1))
    {
        return Err(EvalError::DimensionMismatch {
            what: "confusion columns",
            expected: classes.len() + 1,
            found: row.len(),
        });
    }
    let mut header: Vec<&str> = vec!["class"];
    header.extend(classes.iter().map(String::as_str));
    if width > classes.len() {
        header.push("none");
    }
    write_csv(
        path,
        &header,
        classes.iter().zip(counts).map(|(name, row)| {
            std::iter::once(name.clone())
                .chain(row.iter().map(usize::to_string))
                .collect()
        }),
    )
}
