//! GIST descriptor (Oliva & Torralba 2001), following the reference `LMgist.m` with
//! `imageSize = 128`, `orientationsPerScale = [8 8 8 8]`, `numberBlocks = 4`,
//! `fc_prefilt = 4` and `boundaryExtension = 32`:
//!
//! 1. area-average the image to 128×128 (aspect ratio not kept), rescale to `[0, 255]`;
//! 2. prefilter: `I ← log(1 + I)`, symmetric padding by 5, whitening `I ← I − L(I)` with the
//!    Gaussian low-pass `L` of transfer function `exp(−(f_x² + f_y²)/s²)`, `s = 4/√ln 2`
//!    cycles/image (so the image is multiplied by the high-pass `1 − exp(−f²/s²)`), then local
//!    contrast normalisation `I ← I / (0.2 + √|L(I²)|)`, cropped back to 128×128;
//! 3. symmetric padding by 32 to 192×192 and one forward FFT; for each of the 32 Gabor
//!    transfer functions of `createGabor([8 8 8 8], 192)`,
//!    `G(f, θ) = exp(−10·a·(|f|/(n·b) − 1)² − 2·c·π·θ_r²)` with `a = 0.35`,
//!    `b = 0.3/1.85^scale`, `c = 16·8²/32² = 1`, `θ_r = θ + π·o/8` wrapped to `[−π, π]`,
//!    the magnitude `|IFFT(FFT(I)·G)|` cropped to 128×128 and averaged over 4×4 blocks;
//! 4. concatenation (filter-major, blocks column-major as in the reference) into 512 values,
//!    scaled to unit ℓ2 norm.
//!
//! 2-D FFTs are row FFTs, a transpose, row FFTs, a transpose, with `rustfft` plans made once
//! in [`GistExtractor::new`]; the filter bank is precomputed there too and shared across
//! threads by reference. Each Gabor filtering is one 2-D inverse FFT pruned to what the
//! result needs: the first 1-D pass runs only over the frequency lines (rows or columns,
//! whichever are fewer for that filter) where the transfer function exceeds
//! [`NEGLIGIBLE`] (`exp(−41.4)`: a Gabor band covers 70 % of the 192 lines on average), the
//! product with the spectrum is formed line by line as it is needed, and the second pass runs
//! only over the 128 lines of the crop, gathered from the first pass without a transpose.
//! Leaving out lines below `NEGLIGIBLE` moves the descriptor by less than 1e-12 of its values
//! (a unit test checks it against the full transform).

use std::f64::consts::PI;
use std::sync::{Arc, OnceLock};

use rustfft::num_complex::Complex;
use rustfft::{Fft, FftPlanner};

use super::resize::resize_area;
use super::{FeatureError, GreyImage, Result};

/// Side of the resized image.
pub const GIST_SIZE: usize = 128;
const PREFILTER_PAD: usize = 5;
const BOUNDARY: usize = 32;
const BLOCKS: usize = 4;
const ORIENTATIONS: usize = 8;
const SCALES: usize = 4;
const FC_PREFILT: f64 = 4.0;
/// Transfer-function values at or below this are left out of the Gabor filtering (relative to
/// the filters' peak of 1): their share of any output is far below `f64` rounding.
const NEGLIGIBLE: f64 = 1e-18;
/// Lines of the crop gathered together in the second pass of the pruned inverse FFT.
const GATHER: usize = 8;

type C64 = Complex<f64>;

/// A square 2-D FFT of side `n` (forward and unnormalised-then-scaled inverse).
struct Fft2 {
    n: usize,
    forward: Arc<dyn Fft<f64>>,
    inverse: Arc<dyn Fft<f64>>,
}

impl Fft2 {
    fn new(planner: &mut FftPlanner<f64>, n: usize) -> Self {
        Fft2 {
            n,
            forward: planner.plan_fft_forward(n),
            inverse: planner.plan_fft_inverse(n),
        }
    }

    fn scratch(&self) -> Vec<C64> {
        let len = self
            .forward
            .get_inplace_scratch_len()
            .max(self.inverse.get_inplace_scratch_len());
        vec![C64::default(); len]
    }

    fn run(&self, fft: &dyn Fft<f64>, buf: &mut [C64], scratch: &mut [C64]) {
        fft.process_with_scratch(buf, scratch);
        transpose(buf, self.n);
        fft.process_with_scratch(buf, scratch);
        transpose(buf, self.n);
    }

    fn forward(&self, buf: &mut [C64], scratch: &mut [C64]) {
        self.run(&*self.forward, buf, scratch);
    }

    /// Inverse FFT including the `1/n²` factor (MATLAB's `ifft2`).
    #[cfg(test)]
    fn inverse(&self, buf: &mut [C64], scratch: &mut [C64]) {
        self.run(&*self.inverse, buf, scratch);
        let s = 1.0 / (self.n * self.n) as f64;
        buf.iter_mut().for_each(|v| *v *= s);
    }
}

/// `Σ |v|` over `values`, in four interleaved partial sums (so the additions pipeline).
fn magnitude_sum(values: &[C64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let mut quads = values.chunks_exact(4);
    for q in &mut quads {
        for (a, v) in acc.iter_mut().zip(q) {
            *a += v.norm_sqr().sqrt();
        }
    }
    let rest: f64 = quads.remainder().iter().map(|v| v.norm_sqr().sqrt()).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + rest
}

/// In-place transpose of a square `n×n` matrix, in cache-sized tiles.
fn transpose(buf: &mut [C64], n: usize) {
    const TILE: usize = 16;
    for i0 in (0..n).step_by(TILE) {
        for j0 in (i0..n).step_by(TILE) {
            for i in i0..(i0 + TILE).min(n) {
                for j in j0.max(i + 1)..(j0 + TILE).min(n) {
                    buf.swap(i * n + j, j * n + i);
                }
            }
        }
    }
}

/// Signed frequency of FFT index `k` of `n` (the `fftshift` of `-n/2..n/2-1`).
fn freq(k: usize, n: usize) -> f64 {
    if k < n / 2 {
        k as f64
    } else {
        k as f64 - n as f64
    }
}

/// MATLAB `padarray(img, [p p], 'symmetric')` of a square `n×n` image.
fn pad_symmetric<T: Copy>(img: &[T], n: usize, p: usize) -> Vec<T> {
    let m = n + 2 * p;
    let src = |i: usize| -> usize {
        let i = i as isize - p as isize;
        let n = n as isize;
        let j = if i < 0 {
            -i - 1
        } else if i >= n {
            2 * n - i - 1
        } else {
            i
        };
        j.clamp(0, n - 1) as usize
    };
    let mut out = Vec::with_capacity(m * m);
    for y in 0..m {
        let sy = src(y);
        for x in 0..m {
            out.push(img[sy * n + src(x)]);
        }
    }
    out
}

/// The Gaussian low-pass of the prefilter applied to a real `n×n` image in place, as two
/// 1-D circular convolutions (its transfer function `exp(−(f_x² + f_y²)/s²)` is the product of
/// one along each axis). The transfer function is real and even, so filtering `a + i·b`
/// filters `a` and `b` apart: two rows (then two columns) share one complex FFT.
fn lowpass_separable(
    img: &mut [f64],
    n: usize,
    fft: &Fft2,
    transfer: &[f64],
    buf: &mut Vec<C64>,
    scratch: &mut [C64],
) {
    buf.resize(n * n / 2, C64::default());
    for along_rows in [true, false] {
        let at = |line: usize, t: usize| {
            if along_rows {
                line * n + t
            } else {
                t * n + line
            }
        };
        for (pair, dst) in buf.chunks_exact_mut(n).enumerate() {
            for (t, d) in dst.iter_mut().enumerate() {
                *d = C64::new(img[at(2 * pair, t)], img[at(2 * pair + 1, t)]);
            }
        }
        fft.forward.process_with_scratch(buf, scratch);
        for line in buf.chunks_exact_mut(n) {
            line.iter_mut().zip(transfer).for_each(|(v, h)| *v *= *h);
        }
        fft.inverse.process_with_scratch(buf, scratch);
        for (pair, src) in buf.chunks_exact(n).enumerate() {
            for (t, v) in src.iter().enumerate() {
                img[at(2 * pair, t)] = v.re;
                img[at(2 * pair + 1, t)] = v.im;
            }
        }
    }
}

/// Which frequency axis the first pass of a pruned inverse FFT runs along.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lines {
    /// Rows of the spectrum (fixed vertical frequency), transformed along x first.
    Rows,
    /// Columns (fixed horizontal frequency), transformed along y first.
    Columns,
}

/// One Gabor transfer function kept only on its non-negligible lines, and on each line only
/// on the shortest circular run of entries that holds every non-negligible one.
struct Band {
    lines: Lines,
    /// Indices (in FFT order) of the lines kept.
    kept: Vec<usize>,
    /// For every line index, its position in `kept`, or `usize::MAX` when left out.
    slot: Vec<usize>,
    /// For each kept line, the run `(start, length)`: entries `start, start + 1, …` modulo n.
    runs: Vec<(usize, usize)>,
    /// For each kept line, the transfer-function values of its run, in run order.
    values: Vec<Vec<f64>>,
}

/// The shortest circular run of `line` holding every value above [`NEGLIGIBLE`], as
/// `(start, length)`; `None` when there is none.
fn significant_run(line: &[f64]) -> Option<(usize, usize)> {
    let n = line.len();
    let at: Vec<usize> = (0..n).filter(|&j| line[j] > NEGLIGIBLE).collect();
    let (&first, &last) = (at.first()?, at.last()?);
    // The run is the complement of the largest circular gap between significant entries.
    let (mut start, mut gap) = (first, first + n - last);
    for pair in at.windows(2) {
        if pair[1] - pair[0] > gap {
            (start, gap) = (pair[1], pair[1] - pair[0]);
        }
    }
    Some((start, n + 1 - gap))
}

impl Band {
    /// Keeps the rows or the columns (whichever are fewer) of the `n×n` transfer function
    /// `g` (row-major, FFT order) that hold a value above [`NEGLIGIBLE`].
    fn new(g: &[f64], n: usize) -> Self {
        let rows: Vec<Vec<f64>> = (0..n).map(|i| g[i * n..(i + 1) * n].to_vec()).collect();
        let columns: Vec<Vec<f64>> = (0..n)
            .map(|j| (0..n).map(|i| g[i * n + j]).collect())
            .collect();
        let significant = |lines: &[Vec<f64>]| -> Vec<(usize, (usize, usize))> {
            lines
                .iter()
                .enumerate()
                .filter_map(|(k, l)| significant_run(l).map(|r| (k, r)))
                .collect()
        };
        let (by_row, by_column) = (significant(&rows), significant(&columns));
        let (lines, chosen, source) = if by_column.len() < by_row.len() {
            (Lines::Columns, by_column, columns)
        } else {
            (Lines::Rows, by_row, rows)
        };
        let mut slot = vec![usize::MAX; n];
        let mut kept = Vec::with_capacity(chosen.len());
        let mut runs = Vec::with_capacity(chosen.len());
        let mut values = Vec::with_capacity(chosen.len());
        for (k, &(line, (start, length))) in chosen.iter().enumerate() {
            slot[line] = k;
            kept.push(line);
            runs.push((start, length));
            values.push((0..length).map(|t| source[line][(start + t) % n]).collect());
        }
        Band {
            lines,
            kept,
            slot,
            runs,
            values,
        }
    }

    /// `dst = src × transfer function` on kept line `k` (zero outside its run).
    fn multiply(&self, k: usize, src: &[C64], dst: &mut [C64]) {
        let n = src.len();
        let (start, length) = self.runs[k];
        let g = &self.values[k];
        let head = length.min(n - start);
        dst.fill(C64::default());
        dst[start..start + head]
            .iter_mut()
            .zip(&src[start..start + head])
            .zip(&g[..head])
            .for_each(|((d, s), g)| *d = s * *g);
        dst[..length - head]
            .iter_mut()
            .zip(&src[..length - head])
            .zip(&g[head..])
            .for_each(|((d, s), g)| *d = s * *g);
    }
}

/// The transfer function of Gabor filter (`scale`, orientation `o`) of `createGabor([8 8 8 8],
/// n)`, `n×n` values row-major in FFT order.
fn gabor_transfer(scale: usize, o: usize, n: usize) -> Vec<f64> {
    let a = 0.35;
    let b = 0.3 / 1.85f64.powi(scale as i32);
    let c = 16.0 * (ORIENTATIONS * ORIENTATIONS) as f64 / (32.0 * 32.0);
    let angle = PI / ORIENTATIONS as f64 * o as f64;
    (0..n * n)
        .map(|i| {
            let (fy, fx) = (freq(i / n, n), freq(i % n, n));
            let fr = (fx * fx + fy * fy).sqrt();
            let mut tr = fy.atan2(fx) + angle;
            if tr < -PI {
                tr += 2.0 * PI;
            } else if tr > PI {
                tr -= 2.0 * PI;
            }
            (-10.0 * a * (fr / n as f64 / b - 1.0).powi(2) - 2.0 * c * PI * tr * tr).exp()
        })
        .collect()
}

/// The buffers of one filtering, kept per thread and reused image after image (each is a few
/// hundred kB, so allocating them anew would cost page faults and zeroing every time).
#[derive(Default)]
struct Workspace {
    spectrum: Vec<C64>,
    columns: Vec<C64>,
    first: Vec<C64>,
    second: Vec<C64>,
    scratch: Vec<C64>,
}

thread_local! {
    static WORKSPACE: std::cell::RefCell<Workspace> = std::cell::RefCell::new(Workspace::default());
}

/// Precomputed FFT plans and filters for GIST; build once, share by reference.
pub struct GistExtractor {
    pre: Fft2,
    /// Gaussian low-pass of the prefilter along one axis, `128 + 10` values in FFT order,
    /// with the inverse FFT's `1/n` folded in.
    lowpass: Vec<f64>,
    gabor_fft: Fft2,
    /// The 32 Gabor transfer functions (`192²` values in FFT order), on their kept lines.
    gabor: Vec<Band>,
}

impl std::fmt::Debug for GistExtractor {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GistExtractor")
            .field("filters", &self.gabor.len())
            .finish()
    }
}

impl Default for GistExtractor {
    fn default() -> Self {
        Self::new()
    }
}

impl GistExtractor {
    /// Plans the FFTs and builds the prefilter and the 4×8 Gabor bank.
    pub fn new() -> Self {
        let mut planner = FftPlanner::new();
        let np = GIST_SIZE + 2 * PREFILTER_PAD; // even
        let s1 = FC_PREFILT / 2f64.ln().sqrt();
        let lowpass = (0..np)
            .map(|k| {
                let f = freq(k, np);
                (-(f * f) / (s1 * s1)).exp() / np as f64
            })
            .collect();
        let ng = GIST_SIZE + 2 * BOUNDARY;
        let gabor = (0..SCALES)
            .flat_map(|scale| (0..ORIENTATIONS).map(move |o| (scale, o)))
            .map(|(scale, o)| Band::new(&gabor_transfer(scale, o, ng), ng))
            .collect();
        GistExtractor {
            pre: Fft2::new(&mut planner, np),
            lowpass,
            gabor_fft: Fft2::new(&mut planner, ng),
            gabor,
        }
    }

    /// A process-wide extractor, built on first use.
    pub fn shared() -> &'static GistExtractor {
        static SHARED: OnceLock<GistExtractor> = OnceLock::new();
        SHARED.get_or_init(GistExtractor::new)
    }

    /// Whitening and local contrast normalisation of a 128×128 image in `[0, 255]`.
    fn prefilter(&self, img: &[f64]) -> Vec<f64> {
        let n = GIST_SIZE;
        let np = self.pre.n;
        let logged: Vec<f64> = img.iter().map(|v| (v + 1.0).ln()).collect();
        let padded = pad_symmetric(&logged, n, PREFILTER_PAD);
        let mut scratch = self.pre.scratch();
        let mut buf = Vec::new();
        let mut low = padded.clone();
        lowpass_separable(
            &mut low,
            np,
            &self.pre,
            &self.lowpass,
            &mut buf,
            &mut scratch,
        );
        let white: Vec<f64> = padded.iter().zip(&low).map(|(p, l)| p - l).collect();
        let mut sq: Vec<f64> = white.iter().map(|v| v * v).collect();
        lowpass_separable(
            &mut sq,
            np,
            &self.pre,
            &self.lowpass,
            &mut buf,
            &mut scratch,
        );
        let mut out = Vec::with_capacity(n * n);
        for y in PREFILTER_PAD..PREFILTER_PAD + n {
            for x in PREFILTER_PAD..PREFILTER_PAD + n {
                let i = y * np + x;
                out.push(white[i] / (0.2 + sq[i].abs().sqrt()));
            }
        }
        out
    }

    /// The 32 Gabor energies of the prefiltered image, averaged over 4×4 blocks (not yet
    /// normalised), computed in `work`.
    fn filter_bank(&self, filtered: &[f64], work: &mut Workspace) -> Vec<f64> {
        let n = GIST_SIZE;
        let ng = self.gabor_fft.n;
        let Workspace {
            spectrum,
            columns,
            first,
            second,
            scratch,
        } = work;
        spectrum.clear();
        spectrum.extend(
            pad_symmetric(filtered, n, BOUNDARY)
                .into_iter()
                .map(|v| C64::new(v, 0.0)),
        );
        let fft = &self.gabor_fft;
        scratch.resize(
            fft.forward
                .get_inplace_scratch_len()
                .max(fft.inverse.get_inplace_scratch_len()),
            C64::default(),
        );
        fft.forward(spectrum, scratch);
        // The spectrum along both axes: `spectrum[fy * ng + fx]`, `columns[fx * ng + fy]`.
        columns.clear();
        columns.extend_from_slice(spectrum);
        transpose(columns, ng);
        let block = n / BLOCKS;
        let mut out = Vec::with_capacity(self.gabor.len() * BLOCKS * BLOCKS);
        // Every value read below is written first for this image.
        first.resize(ng * ng, C64::default());
        second.resize(n * ng, C64::default());
        for band in &self.gabor {
            let along = match band.lines {
                Lines::Rows => &*spectrum,
                Lines::Columns => &*columns,
            };
            // First pass: the kept lines of spectrum × transfer function, inverse FFT along them.
            let first = &mut first[..band.kept.len() * ng];
            for (k, (line, dst)) in band.kept.iter().zip(first.chunks_exact_mut(ng)).enumerate() {
                band.multiply(k, &along[line * ng..(line + 1) * ng], dst);
            }
            self.gabor_fft.inverse.process_with_scratch(first, scratch);
            // Second pass: for each line of the crop across them, the first pass's values
            // (zero on the lines left out), inverse FFT. Gathered GATHER lines at a time, so
            // each read of the first pass's lines is contiguous.
            for (t0, tile) in second.chunks_mut(GATHER * ng).enumerate() {
                let at = BOUNDARY + t0 * GATHER;
                let width = tile.len() / ng;
                for (i, &k) in band.slot.iter().enumerate() {
                    if k == usize::MAX {
                        (0..width).for_each(|t| tile[t * ng + i] = C64::default());
                    } else {
                        let src = &first[k * ng + at..k * ng + at + width];
                        src.iter()
                            .enumerate()
                            .for_each(|(t, v)| tile[t * ng + i] = *v);
                    }
                }
            }
            self.gabor_fft.inverse.process_with_scratch(second, scratch);
            let mut sums = [0.0f64; BLOCKS * BLOCKS];
            for (c, line) in second.chunks_exact(ng).enumerate() {
                for (b, run) in line[BOUNDARY..BOUNDARY + n].chunks_exact(block).enumerate() {
                    // Pixels (y, x) of the crop; column-major block index, as MATLAB's reshape.
                    let (by, bx) = match band.lines {
                        Lines::Rows => (b, c / block),
                        Lines::Columns => (c / block, b),
                    };
                    sums[by + BLOCKS * bx] += magnitude_sum(run);
                }
            }
            // The inverse above leaves out MATLAB's 1/n² factor.
            let area = (block * block) as f64 * (ng * ng) as f64;
            out.extend(sums.iter().map(|s| s / area));
        }
        out
    }

    /// The 512-value GIST descriptor of `image` (unit ℓ2 norm).
    pub fn describe(&self, image: &GreyImage) -> Result<Vec<f64>> {
        let n = GIST_SIZE;
        let mut img = resize_area(image, n, n);
        let (lo, hi) = img
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        if hi - lo <= 1e-9 || !(hi - lo).is_finite() {
            return Err(FeatureError::ConstantImage);
        }
        img.iter_mut()
            .for_each(|v| *v = 255.0 * (*v - lo) / (hi - lo));
        let filtered = self.prefilter(&img);
        let mut out = WORKSPACE.with_borrow_mut(|work| self.filter_bank(&filtered, work));
        let norm = out.iter().map(|x| x * x).sum::<f64>().sqrt();
        if !(norm > 0.0 && norm.is_finite()) {
            return Err(FeatureError::ConstantImage);
        }
        out.iter_mut().for_each(|x| *x /= norm);
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive_dft2(x: &[C64], n: usize, sign: f64) -> Vec<C64> {
        let mut out = vec![C64::default(); n * n];
        for (k, o) in out.iter_mut().enumerate() {
            let (ky, kx) = (k / n, k % n);
            for (j, v) in x.iter().enumerate() {
                let (y, xx) = (j / n, j % n);
                let phase = sign * 2.0 * PI * ((ky * y + kx * xx) as f64) / n as f64;
                *o += v * C64::from_polar(1.0, phase);
            }
        }
        out
    }

    #[test]
    fn fft2_matches_the_naive_dft_and_inverts() {
        let n = 12;
        let mut planner = FftPlanner::new();
        let fft = Fft2::new(&mut planner, n);
        let x: Vec<C64> = (0..n * n)
            .map(|i| C64::new((i as f64 * 0.37).sin(), (i as f64 * 0.11).cos()))
            .collect();
        let mut scratch = fft.scratch();
        let mut f = x.clone();
        fft.forward(&mut f, &mut scratch);
        let expected = naive_dft2(&x, n, -1.0);
        assert!(f.iter().zip(&expected).all(|(a, b)| (a - b).norm() < 1e-9));
        let mut back = f.clone();
        fft.inverse(&mut back, &mut scratch);
        assert!(back.iter().zip(&x).all(|(a, b)| (a - b).norm() < 1e-12));
    }

    /// The prefilter by 2-D FFTs of the whole padded image and the 2-D Gaussian.
    fn full_transform_prefilter(img: &[f64]) -> Vec<f64> {
        let n = GIST_SIZE;
        let np = n + 2 * PREFILTER_PAD;
        let s1 = FC_PREFILT / 2f64.ln().sqrt();
        let lowpass: Vec<f64> = (0..np * np)
            .map(|i| {
                let (fy, fx) = (freq(i / np, np), freq(i % np, np));
                (-(fx * fx + fy * fy) / (s1 * s1)).exp()
            })
            .collect();
        let fft = Fft2::new(&mut FftPlanner::new(), np);
        let mut scratch = fft.scratch();
        let low = |x: &[f64], scratch: &mut [C64]| -> Vec<C64> {
            let mut spec: Vec<C64> = x.iter().map(|v| C64::new(*v, 0.0)).collect();
            fft.forward(&mut spec, scratch);
            spec.iter_mut().zip(&lowpass).for_each(|(v, g)| *v *= *g);
            fft.inverse(&mut spec, scratch);
            spec
        };
        let logged: Vec<f64> = img.iter().map(|v| (v + 1.0).ln()).collect();
        let padded = pad_symmetric(&logged, n, PREFILTER_PAD);
        let l = low(&padded, &mut scratch);
        let white: Vec<f64> = padded.iter().zip(&l).map(|(p, l)| p - l.re).collect();
        let sq: Vec<f64> = white.iter().map(|v| v * v).collect();
        let lsq = low(&sq, &mut scratch);
        let mut out = Vec::with_capacity(n * n);
        for y in PREFILTER_PAD..PREFILTER_PAD + n {
            for x in PREFILTER_PAD..PREFILTER_PAD + n {
                let i = y * np + x;
                out.push(white[i] / (0.2 + lsq[i].norm().sqrt()));
            }
        }
        out
    }

    /// GIST by the unpruned route: the 2-D prefilter, every filter over the whole spectrum, a
    /// full 2-D inverse.
    fn full_transform_gist(image: &GreyImage) -> Vec<f64> {
        let n = GIST_SIZE;
        let mut img = resize_area(image, n, n);
        let (lo, hi) = img
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
                (l.min(v), h.max(v))
            });
        img.iter_mut()
            .for_each(|v| *v = 255.0 * (*v - lo) / (hi - lo));
        let ng = n + 2 * BOUNDARY;
        let fft = Fft2::new(&mut FftPlanner::new(), ng);
        let mut scratch = fft.scratch();
        let filtered = full_transform_prefilter(&img);
        let mut spectrum: Vec<C64> = pad_symmetric(&filtered, n, BOUNDARY)
            .into_iter()
            .map(|v| C64::new(v, 0.0))
            .collect();
        fft.forward(&mut spectrum, &mut scratch);
        let block = n / BLOCKS;
        let mut out = Vec::new();
        for scale in 0..SCALES {
            for o in 0..ORIENTATIONS {
                let g = gabor_transfer(scale, o, ng);
                let mut buf: Vec<C64> = spectrum.iter().zip(&g).map(|(s, g)| s * *g).collect();
                fft.inverse(&mut buf, &mut scratch);
                let mut sums = [0.0f64; BLOCKS * BLOCKS];
                for y in 0..n {
                    for x in 0..n {
                        let v = buf[(y + BOUNDARY) * ng + x + BOUNDARY].norm();
                        sums[(y / block) + BLOCKS * (x / block)] += v;
                    }
                }
                out.extend(sums.iter().map(|s| s / (block * block) as f64));
            }
        }
        let norm = out.iter().map(|x| x * x).sum::<f64>().sqrt();
        out.iter().map(|x| x / norm).collect()
    }

    #[test]
    fn the_fast_gist_matches_the_full_2d_transforms_to_rounding() {
        let extractor = GistExtractor::new();
        // A textured square image and a small wide one (upsampled, like Nordland's 64×32).
        for (width, height) in [(150usize, 140usize), (64, 32)] {
            let pixels = (0..width * height)
                .map(|i| {
                    let (x, y) = ((i % width) as f32, (i / width) as f32);
                    0.5 + 0.25 * (0.31 * x + 0.07 * y).sin() * (0.13 * y).cos()
                        + 0.2 * ((x * 12.9898 + y * 78.233).sin() * 43758.547).fract()
                })
                .collect();
            let image = GreyImage {
                width,
                height,
                pixels,
            };
            let fast = extractor.describe(&image).unwrap();
            let full = full_transform_gist(&image);
            let worst = fast
                .iter()
                .zip(&full)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(
                worst < 1e-12,
                "{width}x{height}: largest difference {worst:e}"
            );
        }
        // The pruning does leave lines out (otherwise it would not be faster).
        let kept: usize = extractor.gabor.iter().map(|b| b.kept.len()).sum();
        assert!(kept < 32 * 180, "{kept} lines kept of {}", 32 * 192);
        let entries: usize = extractor
            .gabor
            .iter()
            .flat_map(|b| b.runs.iter().map(|r| r.1))
            .sum();
        assert!(
            entries < kept * 160,
            "{entries} entries kept on {kept} lines"
        );
    }

    #[test]
    fn a_significant_run_is_the_shortest_circular_cover() {
        let line = |on: &[usize]| -> Vec<f64> {
            (0..10)
                .map(|j| if on.contains(&j) { 1.0 } else { 0.0 })
                .collect()
        };
        assert_eq!(significant_run(&line(&[3, 4, 6])), Some((3, 4)));
        // Wrapping past the end: 8, 9, 0, 1.
        assert_eq!(significant_run(&line(&[0, 1, 8])), Some((8, 4)));
        assert_eq!(significant_run(&line(&[5])), Some((5, 1)));
        assert_eq!(significant_run(&line(&[])), None);
        assert_eq!(
            significant_run(&line(&(0..10).collect::<Vec<_>>())).map(|r| r.1),
            Some(10)
        );
    }

    #[test]
    fn symmetric_padding_mirrors_including_the_edge_pixel() {
        // MATLAB padarray([a b c], 2, 'symmetric') = [b a a b c c b].
        let img: Vec<f64> = (0..9).map(f64::from).collect();
        let p = pad_symmetric(&img, 3, 2);
        let first_row: Vec<f64> = p[2 * 7..3 * 7].to_vec();
        assert_eq!(first_row, vec![1.0, 0.0, 0.0, 1.0, 2.0, 2.0, 1.0]);
    }
}
