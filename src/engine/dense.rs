//! Dense products on small column-major blocks (the working set, the active columns): `Cᵀv`,
//! `Cx`, the Gram products `LᵀR` through faer, and a tiled transpose. Shared by the path, its
//! trail and the active-set jump.

use faer::{linalg::matmul::matmul, Accum, MatMut, MatRef, Par};

/// `out = Cᵀ v` for the n-row column-major block `cols`.
pub(super) fn transpose_times(cols: &[f64], n: usize, v: &[f64], out: &mut [f64]) {
    let k = cols.len().checked_div(n).unwrap_or(out.len());
    super::kernels::block_dots(&cols[..n * k], n, v, &mut out[..k]);
}

/// `out = Lᵀ R` (k × k, column-major) for the n × k column-major blocks `left` and `right`.
pub(super) fn gram(left: &[f64], right: &[f64], n: usize, k: usize, out: &mut [f64]) {
    transpose_gram(left, right, n, k, k, out);
}

/// `out = Lᵀ R` (k × p, column-major) for the n × k block `left` and the n × p block `right`.
pub(super) fn transpose_gram(
    left: &[f64],
    right: &[f64],
    n: usize,
    k: usize,
    p: usize,
    out: &mut [f64],
) {
    if k == 0 || p == 0 {
        return;
    }
    matmul(
        MatMut::from_column_major_slice_mut(&mut out[..k * p], k, p),
        Accum::Replace,
        MatRef::from_column_major_slice(&left[..n * k], n, k).transpose(),
        MatRef::from_column_major_slice(&right[..n * p], n, p),
        1.0,
        Par::Seq,
    );
}

/// `out = C x` for the n-row column-major block `cols` with `x.len()` columns.
pub(super) fn times(cols: &[f64], n: usize, x: &[f64], out: &mut [f64]) {
    if x.is_empty() || n == 0 {
        out.fill(0.0);
        return;
    }
    super::kernels::block_times(&cols[..n * x.len()], n, x, out);
}

/// `rows = colsᵀ` for an n × w column-major `cols`, in tiles of 8 columns so that both the
/// reads (8 column streams) and the writes (one cache line per row) stay sequential.
pub(super) fn transpose(cols: &[f64], n: usize, w: usize, rows: &mut [f64]) {
    const TILE: usize = 8;
    if n == 0 {
        return;
    }
    for start in (0..w).step_by(TILE) {
        let width = TILE.min(w - start);
        let tile = &cols[start * n..(start + width) * n];
        for (i, row) in rows.chunks_exact_mut(w).enumerate() {
            let out = &mut row[start..start + width];
            for (q, value) in out.iter_mut().enumerate() {
                *value = tile[q * n + i];
            }
        }
    }
}
