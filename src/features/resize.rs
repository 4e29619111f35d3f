//! Area-averaging resize (an exact box filter). Output pixel `(X, Y)` of a `W×H` result is
//! the mean of the input over the rectangle `[X·w/W, (X+1)·w/W) × [Y·h/H, (Y+1)·h/H)`, each
//! input pixel weighted by the (fractional) area it shares with that rectangle:
//! `out(X, Y) = Σ_{x,y} |[x, x+1) ∩ I_X| · |[y, y+1) ∩ I_Y| · in(x, y) / (w/W · h/H)`.
//! The filter is separable; it also upsamples (each output then covers part of one or two
//! input pixels).

use super::GreyImage;

/// For each output index, the input indices it overlaps and their normalised weights.
fn axis_weights(n_in: usize, n_out: usize) -> Vec<Vec<(usize, f64)>> {
    let scale = n_in as f64 / n_out as f64;
    (0..n_out)
        .map(|o| {
            let lo = (o * n_in) as f64 / n_out as f64;
            let hi = ((o + 1) * n_in) as f64 / n_out as f64;
            let first = lo.floor() as usize;
            let last = (hi.ceil() as usize).min(n_in);
            (first..last)
                .filter_map(|i| {
                    let overlap = (hi.min(i as f64 + 1.0) - lo.max(i as f64)).max(0.0);
                    (overlap > 0.0).then_some((i, overlap / scale))
                })
                .collect()
        })
        .collect()
}

/// Resizes `image` to `width × height` by area averaging; row-major `f64` result.
pub(crate) fn resize_area(image: &GreyImage, width: usize, height: usize) -> Vec<f64> {
    let (w, h) = (image.width, image.height);
    let wx = axis_weights(w, width);
    let wy = axis_weights(h, height);
    // Horizontal pass: h rows of `width` values.
    let mut rows = vec![0.0f64; h * width];
    for y in 0..h {
        let src = &image.pixels[y * w..(y + 1) * w];
        let dst = &mut rows[y * width..(y + 1) * width];
        for (d, weights) in dst.iter_mut().zip(&wx) {
            *d = weights.iter().map(|&(i, c)| c * f64::from(src[i])).sum();
        }
    }
    // Vertical pass.
    let mut out = vec![0.0f64; width * height];
    for (oy, weights) in wy.iter().enumerate() {
        let dst = &mut out[oy * width..(oy + 1) * width];
        for &(y, c) in weights {
            let src = &rows[y * width..(y + 1) * width];
            for (d, s) in dst.iter_mut().zip(src) {
                *d += c * s;
            }
        }
    }
    out
}
