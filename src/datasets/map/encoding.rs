//! The map file's byte encoding: writers of its fields and [`Fields`], a reader that refuses
//! any claimed size beyond the bytes that remain.

use super::error::MapError;
use super::state::ChainState;
use crate::datasets::frame_source::FrameSource;
use std::borrow::Cow;
use std::fs::File;
use std::io::{self, Read};
use std::path::Path;

/// The first eight bytes of every map file.
pub const MAGIC: [u8; 8] = *b"L1PLMAP\0";
/// The first eight bytes of every append segment.
pub const SEGMENT_MAGIC: [u8; 8] = *b"L1PLSEG\0";
/// The format version this build writes, and the newest it reads.
pub const FORMAT_VERSION: u32 = 7;
/// Bytes before the spec: magic, version, total length.
pub(super) const PREFIX: u64 = 8 + 4 + 8;
/// Smallest possible file: prefix, empty spec, five counts, empty settings, checksum.
pub(super) const MIN_LENGTH: u64 = PREFIX + 4 + 5 * 8 + 4 + 4;

/// Appends a length-prefixed UTF-8 string.
pub(super) fn put_str(out: &mut Vec<u8>, s: &str) {
    out.extend_from_slice(&(s.len() as u32).to_le_bytes());
    out.extend_from_slice(s.as_bytes());
}

pub(super) fn put_u64(out: &mut Vec<u8>, value: usize) {
    out.extend_from_slice(&(value as u64).to_le_bytes());
}

/// Appends a vector as its length, its non-zero count and (index, value) pairs.
/// A count (`u64`) and that many `f64`.
pub(super) fn put_floats(out: &mut Vec<u8>, values: &[f64]) {
    put_u64(out, values.len());
    out.extend_from_slice(&le_bytes(values));
}

/// A count (`u64`) and that many sources (tag byte, then its fields).
pub(super) fn put_sources(out: &mut Vec<u8>, sources: &[FrameSource]) {
    put_u64(out, sources.len());
    for source in sources {
        match source {
            FrameSource::Unknown => out.push(0),
            FrameSource::Content { path, hash } => {
                out.push(1);
                put_str(out, path);
                out.extend_from_slice(&hash.to_le_bytes());
            }
            FrameSource::Caller(id) => {
                out.push(2);
                put_str(out, id);
            }
        }
    }
}

/// The chain: its last hypothesis plus one (0: none), its direction plus one, its limits and
/// its frames' hypotheses (each a count and the values).
pub(super) fn put_chain(out: &mut Vec<u8>, chain: &ChainState) {
    put_u64(out, chain.last.map_or(0, |h| h + 1));
    put_u64(out, (chain.direction.signum() + 1) as usize);
    put_floats(out, &chain.limits);
    put_u64(out, chain.hypotheses.len());
    for &h in &chain.hypotheses {
        put_u64(out, h);
    }
}

/// The blocks of atoms: a count b (`u64`), the b block sizes (`u64` each), then every atom of
/// every block in order (`f64`, n values each).
pub(super) fn put_blocks(out: &mut Vec<u8>, blocks: &[Vec<Vec<f64>>]) {
    put_u64(out, blocks.len());
    for block in blocks {
        put_u64(out, block.len());
    }
    for atom in blocks.iter().flatten() {
        out.extend_from_slice(&le_bytes(atom));
    }
}

pub(super) fn put_sparse(out: &mut Vec<u8>, values: &[f64]) {
    put_u64(out, values.len());
    let nonzero = values.iter().filter(|v| **v != 0.0).count();
    put_u64(out, nonzero);
    for (k, v) in values.iter().enumerate().filter(|(_, v)| **v != 0.0) {
        put_u64(out, k);
        out.extend_from_slice(&v.to_le_bytes());
    }
}

/// `values` as little-endian bytes, without a copy on little-endian machines.
pub(super) fn le_bytes(values: &[f64]) -> Cow<'_, [u8]> {
    if cfg!(target_endian = "little") {
        Cow::Borrowed(bytemuck::cast_slice(values))
    } else {
        Cow::Owned(values.iter().flat_map(|v| v.to_le_bytes()).collect())
    }
}

/// Reads until `buf` is full or the file ends; returns the bytes read.
pub(super) fn read_up_to(file: &mut File, buf: &mut [u8]) -> io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match file.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(k) => got += k,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(got)
}

/// A reader of a checksummed body that knows how many bytes remain and refuses any claim
/// beyond them before allocating.
pub(super) struct Fields<'a, R> {
    pub(super) inner: R,
    pub(super) left: u64,
    pub(super) path: &'a Path,
}

impl<R: Read> Fields<'_, R> {
    pub(super) fn too_large(&self, claimed: String) -> MapError {
        MapError::TooLarge {
            path: self.path.to_path_buf(),
            claimed,
            available: self.left,
        }
    }

    pub(super) fn malformed(&self, reason: impl Into<String>) -> MapError {
        MapError::Malformed {
            path: self.path.to_path_buf(),
            reason: reason.into(),
        }
    }

    pub(super) fn bytes(&mut self, buf: &mut [u8], what: &str) -> Result<(), MapError> {
        let len = buf.len() as u64;
        if len > self.left {
            return Err(self.too_large(format!("{len} bytes of {what}")));
        }
        self.inner.read_exact(buf).map_err(|source| MapError::Io {
            path: self.path.to_path_buf(),
            source,
        })?;
        self.left -= len;
        Ok(())
    }

    pub(super) fn u32(&mut self, what: &str) -> Result<u32, MapError> {
        let mut b = [0u8; 4];
        self.bytes(&mut b, what)?;
        Ok(u32::from_le_bytes(b))
    }

    pub(super) fn u64(&mut self, what: &str) -> Result<u64, MapError> {
        let mut b = [0u8; 8];
        self.bytes(&mut b, what)?;
        Ok(u64::from_le_bytes(b))
    }

    pub(super) fn count(&mut self, what: &str) -> Result<usize, MapError> {
        let value = self.u64(what)?;
        usize::try_from(value).map_err(|_| self.too_large(format!("{what} = {value}")))
    }

    pub(super) fn string(&mut self, what: &str) -> Result<String, MapError> {
        let len = self.u32(what)? as u64;
        if len > self.left {
            return Err(self.too_large(format!("a {what} of {len} bytes")));
        }
        let mut buf = vec![0u8; len as usize];
        self.bytes(&mut buf, what)?;
        String::from_utf8(buf).map_err(|_| self.malformed(format!("{what} is not UTF-8")))
    }

    /// `count` little-endian `f64`s, read with one read into the returned buffer.
    pub(super) fn floats(&mut self, count: usize, what: &str) -> Result<Vec<f64>, MapError> {
        let bytes = (count as u64).checked_mul(8);
        if bytes.is_none_or(|b| b > self.left) {
            return Err(self.too_large(format!("{count} values of {what}")));
        }
        let mut values = vec![0.0f64; count];
        self.bytes(bytemuck::cast_slice_mut(&mut values), what)?;
        if cfg!(target_endian = "big") {
            for v in &mut values {
                *v = f64::from_bits(u64::from_le(v.to_bits()));
            }
        }
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(self.malformed(format!("{what}: non-finite value at {k}")));
        }
        Ok(values)
    }

    /// `count` descriptors of `dimension` values.
    pub(super) fn descriptors(
        &mut self,
        count: usize,
        dimension: usize,
        what: &str,
    ) -> Result<Vec<Vec<f64>>, MapError> {
        let values = count
            .checked_mul(dimension)
            .ok_or_else(|| self.too_large(format!("{count} {what} of {dimension} values")))?;
        Ok(self
            .floats(values, what)?
            .chunks_exact(dimension)
            .map(<[f64]>::to_vec)
            .collect())
    }

    /// `count` sparse vectors (length, non-zeros, then index/value pairs).
    /// Entries longer than `max_len` (the dictionary's columns) are refused before allocating.
    pub(super) fn history(
        &mut self,
        count: usize,
        max_len: usize,
    ) -> Result<Vec<Vec<f64>>, MapError> {
        if (count as u64).saturating_mul(16) > self.left {
            return Err(self.too_large(format!("{count} history entries")));
        }
        let mut history = Vec::with_capacity(count);
        for k in 0..count {
            let len = self.count("history length")?;
            let nonzero = self.count("history non-zeros")?;
            if nonzero > len {
                return Err(self.malformed(format!(
                    "history entry {k}: {nonzero} non-zeros in {len} values"
                )));
            }
            if (nonzero as u64).saturating_mul(16) > self.left {
                return Err(self.too_large(format!("{nonzero} history non-zeros")));
            }
            if len > max_len {
                return Err(self.malformed(format!(
                    "history entry {k} has {len} values for {max_len} columns"
                )));
            }
            let mut entry = vec![0.0; len];
            let mut last = None;
            for _ in 0..nonzero {
                let index = self.count("history index")?;
                let value = f64::from_le_bytes(self.u64("history value")?.to_le_bytes());
                if index >= len || last.is_some_and(|l| index <= l) || !value.is_finite() {
                    return Err(
                        self.malformed(format!("history entry {k}: bad entry {index} = {value}"))
                    );
                }
                last = Some(index);
                entry[index] = value;
            }
            history.push(entry);
        }
        Ok(history)
    }

    /// Applies one segment body to `map`.
    /// The explained shares (version ≥ 3; none before).
    pub(super) fn explained(&mut self, version: u32) -> Result<Vec<f64>, MapError> {
        if version < 3 {
            return Ok(Vec::new());
        }
        let count = self.count("explained shares")?;
        self.floats(count, "explained shares")
    }

    /// The run's τ limits (version ≥ 7; none before).
    pub(super) fn null_limits(&mut self, version: u32) -> Result<Vec<f64>, MapError> {
        if version < 7 {
            return Ok(Vec::new());
        }
        let count = self.count("tau limits")?;
        self.floats(count, "tau limits")
    }

    /// The chain of hypotheses (version ≥ 5; an empty chain before).
    pub(super) fn chain(&mut self, version: u32) -> Result<ChainState, MapError> {
        if version < 5 {
            return Ok(ChainState::default());
        }
        let last = self.count("chain hypothesis")?.checked_sub(1);
        let direction = match self.count("chain direction")? {
            d @ 0..=2 => d as i8 - 1,
            other => return Err(self.malformed(format!("chain direction {other}"))),
        };
        let count = self.count("chain limits")?;
        let limits = self.floats(count, "chain limits")?;
        if self.count("chain hypotheses")? != count {
            return Err(self.malformed("chain hypotheses and limits differ in number"));
        }
        let hypotheses = (0..count)
            .map(|_| self.count("chain hypothesis"))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(ChainState {
            last,
            direction,
            limits,
            hypotheses,
        })
    }

    /// The blocks of atoms of `dimension` values (version ≥ 6; none before).
    pub(super) fn blocks(
        &mut self,
        version: u32,
        dimension: usize,
    ) -> Result<Vec<Vec<Vec<f64>>>, MapError> {
        if version < 6 {
            return Ok(Vec::new());
        }
        let count = self.count("blocks")?;
        if (count as u64).saturating_mul(8) > self.left {
            return Err(self.too_large(format!("{count} blocks")));
        }
        let sizes = (0..count)
            .map(|_| self.count("block size"))
            .collect::<Result<Vec<_>, _>>()?;
        let atoms = sizes
            .iter()
            .try_fold(0usize, |total, &size| total.checked_add(size))
            .ok_or_else(|| self.too_large(format!("blocks of {count} sizes")))?;
        let mut atoms = self.descriptors(atoms, dimension, "atoms")?.into_iter();
        Ok(sizes
            .iter()
            .map(|&size| atoms.by_ref().take(size).collect())
            .collect())
    }

    /// The frame sources (version ≥ 4; none before).
    pub(super) fn sources(&mut self, version: u32) -> Result<Vec<FrameSource>, MapError> {
        if version < 4 {
            return Ok(Vec::new());
        }
        let count = self.count("frame sources")?;
        if count as u64 > self.left {
            return Err(self.too_large(format!("{count} frame sources")));
        }
        let mut sources = Vec::with_capacity(count);
        for _ in 0..count {
            let mut tag = [0u8; 1];
            self.bytes(&mut tag, "source tag")?;
            sources.push(match tag[0] {
                0 => FrameSource::Unknown,
                1 => {
                    let path = self.string("source path")?;
                    let hash = self.u64("source hash")?;
                    FrameSource::Content { path, hash }
                }
                2 => FrameSource::Caller(self.string("source id")?),
                other => return Err(self.malformed(format!("unknown source tag {other}"))),
            });
        }
        Ok(sources)
    }
}
