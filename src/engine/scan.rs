//! Scans over a correlation vector `c = Aᵀv` (one entry per map column), written so the
//! compiler vectorises them: on a large map they run once or twice per solve, and at 100,000
//! columns a scalar, branchy loop costs a sizeable fraction of the product `Aᵀv` itself.
//! Each works on blocks of [`LANES`] entries and looks at single entries only inside a block
//! whose maximum passes the test.

/// Entries per block.
pub const LANES: usize = 8;

/// `max |v_i|` (0 for an empty slice; NaN entries are ignored).
pub fn max_abs(values: &[f64]) -> f64 {
    let chunks = values.chunks_exact(LANES);
    let tail = chunks.remainder();
    let mut lanes = [0.0f64; LANES];
    for chunk in chunks {
        for (lane, v) in lanes.iter_mut().zip(chunk) {
            let a = v.abs();
            *lane = if a > *lane { a } else { *lane };
        }
    }
    let head = lanes.iter().fold(0.0f64, |a, &b| a.max(b));
    tail.iter().fold(head, |a, v| a.max(v.abs()))
}

/// Calls `visit(j, v_j)` for every entry with `|v_j| > bound(…)`, in increasing `j`, where the
/// bound may rise as entries are visited (it is re-read after each visit); blocks whose
/// maximum is at or below the bound are skipped. Returns the largest `|v_j|` of the entries
/// that were skipped (never visited); NaN entries are skipped and ignored.
pub fn visit_above(
    values: &[f64],
    mut bound: impl FnMut() -> f64,
    mut visit: impl FnMut(usize, f64),
) -> f64 {
    let mut skipped = 0.0f64;
    let mut limit = bound();
    for (block, chunk) in values.chunks(LANES).enumerate() {
        let peak = max_abs(chunk);
        if peak <= limit || peak.is_nan() {
            skipped = skipped.max(peak);
            continue;
        }
        for (offset, &v) in chunk.iter().enumerate() {
            let a = v.abs();
            if a > limit {
                visit(block * LANES + offset, v);
                limit = bound();
            } else {
                skipped = skipped.max(a);
            }
        }
    }
    skipped
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn max_abs_covers_blocks_tails_and_ignores_nan() {
        assert_eq!(max_abs(&[]), 0.0);
        let values: Vec<f64> = (0..19).map(|i| (i as f64 - 9.0) * 0.5).collect();
        assert_eq!(max_abs(&values), 4.5);
        assert_eq!(max_abs(&[0.1, f64::NAN, -0.3]), 0.3);
    }

    #[test]
    fn visit_above_sees_every_entry_above_a_rising_bound() {
        let values: Vec<f64> = (0..37).map(|i| ((i * 7) % 37) as f64 - 18.0).collect();
        let mut seen = Vec::new();
        let skipped = visit_above(&values, || 10.0, |j, v| seen.push((j, v)));
        let expected: Vec<(usize, f64)> = values
            .iter()
            .copied()
            .enumerate()
            .filter(|(_, v)| v.abs() > 10.0)
            .collect();
        assert_eq!(seen, expected);
        assert_eq!(skipped, 10.0);
        // A bound that rises to each visited value visits a running record only.
        let mut record = 0.0f64;
        let mut visits = 0;
        let cell = std::cell::Cell::new(0.0f64);
        visit_above(
            &values,
            || cell.get(),
            |_, v| {
                visits += 1;
                record = record.max(v.abs());
                cell.set(record);
            },
        );
        assert_eq!(record, 18.0);
        assert!(visits < values.len());
    }
}
