//! Feature matrices: one descriptor per frame, read from `.npy` (f32 or f64, either byte
//! order, C or Fortran layout, 1-D or 2-D) or `.csv` (comma-separated numbers, an optional
//! header line), and written back atomically. In memory a [`FeatureMatrix`] is `n × m`,
//! column-major, column `k` the descriptor of frame `k`. Files hold one row per frame by
//! default (the usual `N × d` layout); [`Orientation::ColumnPerFrame`] reads the transpose.
//! A 1-D `.npy` array is a single frame whatever the orientation.

use std::fs::File;
use std::io::{BufReader, Read, Write};
use std::path::Path;

use super::{extension_lower, DatasetError, Result};

/// Descriptors of a set of frames: `rows` entries per frame, `cols` frames, column-major.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureMatrix {
    /// Descriptor length n.
    pub rows: usize,
    /// Number of frames m.
    pub cols: usize,
    /// `rows * cols` values, column `k` (frame `k`) at `data[k * rows .. (k + 1) * rows]`.
    pub data: Vec<f64>,
}

impl FeatureMatrix {
    /// The descriptor of frame `k`.
    pub fn column(&self, k: usize) -> &[f64] {
        &self.data[k * self.rows..(k + 1) * self.rows]
    }
}

/// How frames are laid out in a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Orientation {
    /// One row per frame (`N × d`), the common convention.
    #[default]
    RowPerFrame,
    /// One column per frame (`d × N`).
    ColumnPerFrame,
}

/// Reads a `.npy` or `.csv` feature matrix, chosen by extension.
pub fn read_matrix(path: &Path, orientation: Orientation) -> Result<FeatureMatrix> {
    match extension_lower(path).as_deref() {
        Some("npy") => read_npy(path, orientation),
        Some("csv") => read_csv(path, orientation),
        _ => Err(DatasetError::InvalidSpec {
            spec: path.display().to_string(),
            reason: "a feature matrix must end in .npy or .csv".to_string(),
        }),
    }
}

/// Builds a matrix from `r × c` values stored row-major (`c_order`) or column-major.
fn from_file_layout(
    path: &Path,
    r: usize,
    c: usize,
    values: Vec<f64>,
    c_order: bool,
    orientation: Orientation,
) -> Result<FeatureMatrix> {
    // Element (a, b) of the file matrix sits at a*c + b (C) or b*r + a (Fortran).
    let (rows, cols) = match orientation {
        Orientation::RowPerFrame => (c, r),
        Orientation::ColumnPerFrame => (r, c),
    };
    if rows == 0 || cols == 0 {
        return Err(DatasetError::EmptyMatrix(path.to_path_buf()));
    }
    let direct = (orientation == Orientation::RowPerFrame) == c_order;
    let data = if direct {
        values
    } else {
        // Transpose a `cols × rows` row-major block into column-major `rows × cols`.
        let mut out = vec![0.0; values.len()];
        for frame in 0..cols {
            for entry in 0..rows {
                out[frame * rows + entry] = values[entry * cols + frame];
            }
        }
        out
    };
    if let Some(k) = data.iter().position(|v| !v.is_finite()) {
        return Err(DatasetError::NonFinite {
            path: path.to_path_buf(),
            frame: k / rows,
            entry: k % rows,
            value: data[k],
        });
    }
    Ok(FeatureMatrix { rows, cols, data })
}

/// Reads a `.npy` file of f32 or f64 values.
pub fn read_npy(path: &Path, orientation: Orientation) -> Result<FeatureMatrix> {
    let malformed = |reason: String| DatasetError::MalformedNpy {
        path: path.to_path_buf(),
        reason,
    };
    let file = File::open(path).map_err(|e| DatasetError::io(path, e))?;
    let file_len = file
        .metadata()
        .map_err(|e| DatasetError::io(path, e))?
        .len();
    let mut reader = BufReader::new(file);
    let (preamble, header) = read_raw_header(&mut reader, file_len).map_err(malformed)?;
    let shape = parse_shape(&header).map_err(malformed)?;
    let count = shape
        .iter()
        .try_fold(1u64, |acc, &d| acc.checked_mul(d))
        .filter(|&n| n <= file_len);
    let Some(count) = count else {
        return Err(DatasetError::TooLarge {
            path: path.to_path_buf(),
            claimed: format!("shape {shape:?}"),
            available: file_len,
        });
    };
    // Hand npyz the header it has just been checked against, then the data.
    let mut whole = preamble;
    whole.extend_from_slice(header.as_bytes());
    let npy =
        npyz::NpyFile::new(whole.as_slice().chain(reader)).map_err(|e| malformed(e.to_string()))?;
    let item = npy.dtype().num_bytes().unwrap_or(0) as u64;
    let claimed = count.saturating_mul(item);
    let data_len = file_len.saturating_sub(whole.len() as u64);
    if claimed > file_len {
        return Err(DatasetError::TooLarge {
            path: path.to_path_buf(),
            claimed: format!("{count} elements of {item} bytes"),
            available: file_len,
        });
    }
    if claimed > data_len {
        return Err(malformed(format!(
            "truncated: the header promises {claimed} data bytes, the file holds {data_len}"
        )));
    }
    let c_order = npy.order() == npyz::Order::C;
    if npy.shape() != shape.as_slice() {
        return Err(malformed(format!(
            "ambiguous header: shape {:?} or {shape:?}",
            npy.shape()
        )));
    }
    let values = npy_values(npy).map_err(malformed)?;
    let (r, c) = npy_dims(&shape, orientation).map_err(malformed)?;
    from_file_layout(path, r, c, values, c_order, orientation)
}

/// The values of an `.npy` array of f64 or f32 elements, as f64.
fn npy_values<R: std::io::Read>(npy: npyz::NpyFile<R>) -> std::result::Result<Vec<f64>, String> {
    let text = |e: std::io::Error| e.to_string();
    match npy.try_data::<f64>() {
        Ok(data) => data.collect::<std::io::Result<Vec<f64>>>().map_err(text),
        Err(npy) => match npy.try_data::<f32>() {
            Ok(data) => (data.map(|v| v.map(f64::from)))
                .collect::<std::io::Result<Vec<f64>>>()
                .map_err(text),
            Err(npy) => Err(format!(
                "element type {} is not f32 or f64",
                npy.dtype().descr()
            )),
        },
    }
}

/// Rows and columns of a 1-D (one frame, or one value per frame) or 2-D `.npy` shape.
fn npy_dims(
    shape: &[u64],
    orientation: Orientation,
) -> std::result::Result<(usize, usize), String> {
    match shape {
        [n] => Ok(match orientation {
            Orientation::RowPerFrame => (1, *n as usize),
            Orientation::ColumnPerFrame => (*n as usize, 1),
        }),
        [r, c] => Ok((*r as usize, *c as usize)),
        other => Err(format!(
            "{} dimensions; a feature matrix has 1 or 2",
            other.len()
        )),
    }
}

/// Reads the magic, version and header length, then the header text, checking each length
/// against the file size before allocating.
fn read_raw_header(
    reader: &mut impl Read,
    file_len: u64,
) -> std::result::Result<(Vec<u8>, String), String> {
    let mut preamble = vec![0u8; 8];
    reader
        .read_exact(&mut preamble)
        .map_err(|_| "shorter than the .npy preamble".to_string())?;
    if &preamble[..6] != b"\x93NUMPY" {
        return Err("missing the \\x93NUMPY magic".to_string());
    }
    let header_len = match preamble[6] {
        1 => {
            let mut len = [0u8; 2];
            reader
                .read_exact(&mut len)
                .map_err(|_| "truncated header length".to_string())?;
            preamble.extend_from_slice(&len);
            u64::from(u16::from_le_bytes(len))
        }
        2 | 3 => {
            let mut len = [0u8; 4];
            reader
                .read_exact(&mut len)
                .map_err(|_| "truncated header length".to_string())?;
            preamble.extend_from_slice(&len);
            u64::from(u32::from_le_bytes(len))
        }
        v => return Err(format!("unsupported format version {v}")),
    };
    if header_len + preamble.len() as u64 > file_len {
        return Err(format!(
            "truncated: header of {header_len} bytes in a {file_len}-byte file"
        ));
    }
    let mut text = vec![0u8; header_len as usize];
    reader
        .read_exact(&mut text)
        .map_err(|e| format!("reading the header: {e}"))?;
    let text = String::from_utf8(text).map_err(|_| "header is not UTF-8".to_string())?;
    Ok((preamble, text))
}

/// Extracts the `shape` tuple from the header dictionary text.
fn parse_shape(header: &str) -> std::result::Result<Vec<u64>, String> {
    let missing = || "no 'shape' in the header".to_string();
    let at = header
        .find("'shape'")
        .or_else(|| header.find("\"shape\""))
        .ok_or_else(missing)?;
    let rest = &header[at + 7..];
    let open = rest.find('(').ok_or_else(missing)?;
    let close = rest[open..].find(')').ok_or_else(missing)? + open;
    rest[open + 1..close]
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.trim_end_matches('L')
                .parse::<u64>()
                .map_err(|_| format!("shape entry {s:?} is not a non-negative integer"))
        })
        .collect()
}

/// Reads a `.csv` of numbers; a first line that is not numeric is taken as a header.
pub fn read_csv(path: &Path, orientation: Orientation) -> Result<FeatureMatrix> {
    let table = read_number_table(path)?;
    let r = table.rows.len();
    let c = table.rows.first().map_or(0, Vec::len);
    let values: Vec<f64> = table.rows.into_iter().flatten().collect();
    if let Some(k) = values.iter().position(|v| !v.is_finite()) {
        return Err(DatasetError::MalformedCsv {
            path: path.to_path_buf(),
            line: table.lines[k / c.max(1)],
            reason: format!("non-finite value {} in column {}", values[k], k % c + 1),
        });
    }
    from_file_layout(path, r, c, values, true, orientation)
}

/// Rows of numbers from a CSV with their 1-based line numbers.
pub(crate) struct NumberTable {
    /// The numeric rows, all of one length.
    pub rows: Vec<Vec<f64>>,
    /// 1-based line number of each row.
    pub lines: Vec<usize>,
}

/// Parses a comma-separated table of numbers: blank lines are skipped, the first non-blank
/// line may be a header, every row must have the length of the first.
pub(crate) fn read_number_table(path: &Path) -> Result<NumberTable> {
    let text = std::fs::read_to_string(path).map_err(|e| DatasetError::io(path, e))?;
    let text = text.strip_prefix('\u{feff}').unwrap_or(&text);
    let mut table = NumberTable {
        rows: Vec::new(),
        lines: Vec::new(),
    };
    let mut first = true;
    for (index, line) in text.lines().enumerate() {
        let line_no = index + 1;
        if line.trim().is_empty() {
            continue;
        }
        let parsed: std::result::Result<Vec<f64>, String> = line
            .split(',')
            .map(|f| {
                let f = f.trim();
                f.parse::<f64>()
                    .map_err(|_| format!("{f:?} is not a number"))
            })
            .collect();
        let is_first = first;
        first = false;
        let row = match parsed {
            Ok(row) => row,
            Err(_) if is_first => continue,
            Err(reason) => {
                return Err(DatasetError::MalformedCsv {
                    path: path.to_path_buf(),
                    line: line_no,
                    reason,
                })
            }
        };
        if let Some(width) = table.rows.first().map(Vec::len) {
            if row.len() != width {
                return Err(DatasetError::MalformedCsv {
                    path: path.to_path_buf(),
                    line: line_no,
                    reason: format!("{} fields where earlier rows have {width}", row.len()),
                });
            }
        }
        table.rows.push(row);
        table.lines.push(line_no);
    }
    Ok(table)
}

/// Writes a matrix as little-endian f64 `.npy` in C order, atomically.
pub fn write_npy(path: &Path, matrix: &FeatureMatrix, orientation: Orientation) -> Result<()> {
    let (r, c) = file_shape(matrix, orientation);
    let mut header = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({r}, {c}), }}");
    // Pad so that magic + version + length + header + newline is a multiple of 64.
    let total = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - total % 64) % 64));
    header.push('\n');
    let header_len = u16::try_from(header.len()).map_err(|_| DatasetError::InvalidSpec {
        spec: path.display().to_string(),
        reason: "shape too long for a version 1 header".to_string(),
    })?;
    crate::atomic::write_with(path, |w: &mut dyn Write| {
        w.write_all(b"\x93NUMPY\x01\x00")?;
        w.write_all(&header_len.to_le_bytes())?;
        w.write_all(header.as_bytes())?;
        let (r, c) = file_shape(matrix, orientation);
        for a in 0..r {
            for b in 0..c {
                w.write_all(&file_value(matrix, orientation, a, b).to_le_bytes())?;
            }
        }
        Ok(())
    })
    .map_err(|e| DatasetError::io(path, e))
}

/// Writes a matrix as CSV (shortest round-trip decimal form, so reading back is bit-exact).
pub fn write_csv(path: &Path, matrix: &FeatureMatrix, orientation: Orientation) -> Result<()> {
    let (r, c) = file_shape(matrix, orientation);
    crate::atomic::write_with(path, |w: &mut dyn Write| {
        for a in 0..r {
            for b in 0..c {
                if b > 0 {
                    w.write_all(b",")?;
                }
                write!(w, "{:?}", file_value(matrix, orientation, a, b))?;
            }
            w.write_all(b"\n")?;
        }
        Ok(())
    })
    .map_err(|e| DatasetError::io(path, e))
}

fn file_shape(matrix: &FeatureMatrix, orientation: Orientation) -> (usize, usize) {
    match orientation {
        Orientation::RowPerFrame => (matrix.cols, matrix.rows),
        Orientation::ColumnPerFrame => (matrix.rows, matrix.cols),
    }
}

fn file_value(matrix: &FeatureMatrix, orientation: Orientation, a: usize, b: usize) -> f64 {
    match orientation {
        Orientation::RowPerFrame => matrix.data[a * matrix.rows + b],
        Orientation::ColumnPerFrame => matrix.data[b * matrix.rows + a],
    }
}
