//! The built-in synthetic world: a deterministic (seeded) indoor route with exact ground truth.
//!
//! The world holds `places` distinct places laid out as 2-D segments (`segment` metres long,
//! separated by `place_gap` metres of unseen doorway) along a serpentine floor plan. Each place
//! has a type (corridor, office, kitchen, hall) and a procedural panorama strip built from
//! type-specific components (doors and floor lines; desks and monitors; tiles and cabinets;
//! large soft blobs and pillars), plus generic clutter shared by all types so that
//! categorization is learnable but not trivial. A share `aliasing` of places are near-copies
//! of an earlier place of the same type (perceptual aliasing).
//!
//! The route visits the places in order in `revisit_loops + 1` legs; after each leg but the
//! last it revisits a run of 4–8 already-seen places, forwards or backwards. One visit yields
//! `frames_per_place` frames at evenly spaced positions with a random phase; a frame shows a
//! `width × height` window of the place's strip at an offset proportional to the position
//! (consecutive frames overlap), shifted by a few pixels of viewpoint jitter. Each visit has
//! its own illumination (gain, offset and a linear gradient, saturating at 0 and 1; the first
//! visit is nearly neutral); frames get Gaussian sensor noise and, with probability
//! `occlusion`, a passer-by (a uniform rectangle).
//!
//! Ground truth is exact, from the poses: `(i, j)` is a revisit when `j + window < i` and
//! `‖pose_i − pose_j‖ ≤ radius`. Because places are separated by more than `radius`, every
//! revisit pair lies within one place. [`categorization_split`] renders a separate labelled
//! train/test set whose test places are disjoint from its training places.

use crate::features::GreyImage;

use super::ground_truth::GroundTruth;
use super::{DatasetError, Result};

/// Names of the place types, indexed by type label.
pub const TYPE_NAMES: [&str; 4] = ["corridor", "office", "kitchen", "hall"];

/// Parameters of the synthetic world; `Default` gives ~480 frames of 64×48.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticConfig {
    /// Seed of every random choice; equal seeds give identical worlds.
    pub seed: u64,
    /// Number of distinct places.
    pub places: usize,
    /// Frames recorded per visit of a place.
    pub frames_per_place: usize,
    /// Number of loops that revisit earlier places.
    pub revisit_loops: usize,
    /// Frame width in pixels.
    pub width: usize,
    /// Frame height in pixels.
    pub height: usize,
    /// Standard deviation of the Gaussian sensor noise (intensities in [0, 1]).
    pub noise: f32,
    /// Maximum viewpoint jitter in pixels (horizontal; half of it vertically).
    pub jitter: f64,
    /// Strength of illumination change on revisits (0: none, 1: strong).
    pub illumination: f64,
    /// Share of places that are near-copies of an earlier place of the same type.
    pub aliasing: f64,
    /// Probability that a frame is partly occluded by a passer-by.
    pub occlusion: f64,
    /// Length of a place's segment in metres.
    pub segment: f64,
    /// Unseen gap between consecutive places in metres (must exceed `radius`).
    pub place_gap: f64,
    /// Ground-truth radius in metres.
    pub radius: f64,
}

impl Default for SyntheticConfig {
    fn default() -> Self {
        SyntheticConfig {
            seed: 2014,
            places: 30,
            frames_per_place: 10,
            revisit_loops: 3,
            width: 64,
            height: 48,
            noise: 0.03,
            jitter: 3.0,
            illumination: 1.0,
            aliasing: 0.25,
            occlusion: 0.15,
            segment: 10.0,
            place_gap: 4.0,
            radius: 1.5,
        }
    }
}

impl SyntheticConfig {
    /// Checks every field; [`generate`] never panics, but only a valid configuration gives
    /// the world described in the module documentation.
    pub fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(DatasetError::InvalidConfig {
                field,
                value,
                reason,
            })
        };
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        if self.places == 0 {
            return bad("places", self.places.to_string(), "at least 1");
        }
        if self.frames_per_place == 0 {
            return bad("frames_per_place", "0".into(), "at least 1");
        }
        if self.width < 8 || self.height < 6 {
            let size = format!("{}x{}", self.width, self.height);
            return bad("width x height", size, "at least 8x6");
        }
        if !(self.noise.is_finite() && self.noise >= 0.0) {
            return bad("noise", self.noise.to_string(), "finite and non-negative");
        }
        if !(self.jitter.is_finite() && self.jitter >= 0.0 && self.jitter < self.width as f64 / 2.0)
        {
            return bad("jitter", self.jitter.to_string(), "in [0, width / 2)");
        }
        if !(self.illumination.is_finite() && (0.0..=2.0).contains(&self.illumination)) {
            return bad("illumination", self.illumination.to_string(), "in [0, 2]");
        }
        if !unit(self.aliasing) {
            return bad("aliasing", self.aliasing.to_string(), "in [0, 1]");
        }
        if !unit(self.occlusion) {
            return bad("occlusion", self.occlusion.to_string(), "in [0, 1]");
        }
        if !(self.radius.is_finite() && self.radius > 0.0) {
            return bad("radius", self.radius.to_string(), "finite and positive");
        }
        if !(self.segment.is_finite() && self.segment > 0.0) {
            return bad("segment", self.segment.to_string(), "finite and positive");
        }
        if !(self.place_gap.is_finite() && self.place_gap > self.radius) {
            return bad(
                "place_gap",
                self.place_gap.to_string(),
                "finite and above radius",
            );
        }
        Ok(())
    }
}

/// A generated world: frames in route order with their poses, places and types.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticWorld {
    /// The camera frames, in playing order.
    pub frames: Vec<GreyImage>,
    /// Position of each frame in metres.
    pub poses: Vec<[f64; 2]>,
    /// Distinct place of each frame.
    pub place: Vec<usize>,
    /// Type label of each frame (index into `type_names`).
    pub place_type: Vec<usize>,
    /// Names of the type labels.
    pub type_names: Vec<String>,
    /// True for the first frame of each distinct place (a "new place" event).
    pub new_place: Vec<bool>,
    /// Index of the visit (one pass through one place) each frame belongs to.
    pub visit: Vec<usize>,
    /// For each distinct place, the earlier place it is a near-copy of, if any.
    pub twin_of: Vec<Option<usize>>,
    /// Type of each distinct place.
    pub types_of_places: Vec<usize>,
    /// Ground-truth radius in metres (from the configuration).
    pub radius: f64,
}

impl SyntheticWorld {
    /// Number of frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when the world has no frames.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Exact loop-closure ground truth: `j + window < i` and `‖pose_i − pose_j‖ ≤ radius`.
    pub fn ground_truth(&self, window: usize) -> GroundTruth {
        GroundTruth::from_poses(&self.poses, self.radius, window)
    }
}

/// A labelled train/test set of synthetic frames for place categorization.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelledSplit {
    /// Names of the type labels.
    pub type_names: Vec<String>,
    /// Training frames.
    pub train: Vec<GreyImage>,
    /// Type label of each training frame.
    pub train_labels: Vec<usize>,
    /// Test frames, from places never seen in training.
    pub test: Vec<GreyImage>,
    /// Type label of each test frame.
    pub test_labels: Vec<usize>,
}

/// SplitMix64: a small, fast, well-mixed deterministic generator.
#[derive(Debug, Clone)]
struct Rng(u64);

impl Rng {
    fn new(seed: u64, stream: u64) -> Self {
        let mut rng = Rng(seed ^ stream.wrapping_mul(0xD1B5_4A32_D192_ED03));
        rng.next_u64();
        rng
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    fn below(&mut self, n: usize) -> usize {
        (self.unit() * n as f64) as usize % n.max(1)
    }

    fn sign(&mut self) -> f64 {
        if self.unit() < 0.5 {
            -1.0
        } else {
            1.0
        }
    }

    fn normal(&mut self) -> f64 {
        let u = self.unit().max(1e-300);
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// One additive element of a texture, in strip pixel coordinates.
#[derive(Debug, Clone)]
enum Shape {
    Wave {
        kx: f64,
        ky: f64,
        phase: f64,
    },
    Blob {
        cx: f64,
        cy: f64,
        sx: f64,
        sy: f64,
    },
    Rect {
        x0: f64,
        x1: f64,
        y0: f64,
        y1: f64,
        soft: f64,
    },
    Tiles {
        period: f64,
        y0: f64,
        y1: f64,
    },
}

#[derive(Debug, Clone)]
struct Component {
    shape: Shape,
    amp: f64,
}

fn ramp(d: f64, soft: f64) -> f64 {
    (0.5 + d / soft).clamp(0.0, 1.0)
}

impl Component {
    fn eval(&self, x: f64, y: f64) -> f64 {
        let v = match self.shape {
            Shape::Wave { kx, ky, phase } => (kx * x + ky * y + phase).sin(),
            Shape::Blob { cx, cy, sx, sy } => {
                let (dx, dy) = ((x - cx) / sx, (y - cy) / sy);
                let r2 = dx * dx + dy * dy;
                if r2 > 16.0 {
                    0.0
                } else {
                    (-0.5 * r2).exp()
                }
            }
            Shape::Rect {
                x0,
                x1,
                y0,
                y1,
                soft,
            } => ramp(x - x0, soft) * ramp(x1 - x, soft) * ramp(y - y0, soft) * ramp(y1 - y, soft),
            Shape::Tiles { period, y0, y1 } => {
                let band = ramp(y - y0, 1.5) * ramp(y1 - y, 1.5);
                if band == 0.0 {
                    0.0
                } else {
                    let k = std::f64::consts::TAU / period;
                    band * ((k * x).sin() * (k * y).sin()).signum() * 0.5
                }
            }
        };
        self.amp * v
    }

    /// The same component moved and rescaled a little (a near-copy's version).
    fn perturbed(&self, rng: &mut Rng) -> Component {
        let d = |rng: &mut Rng| rng.range(-3.0, 3.0);
        let shape = match self.shape {
            Shape::Wave { kx, ky, phase } => Shape::Wave {
                kx: kx * rng.range(0.9, 1.1),
                ky: ky * rng.range(0.9, 1.1),
                phase: phase + rng.range(-0.4, 0.4),
            },
            Shape::Blob { cx, cy, sx, sy } => Shape::Blob {
                cx: cx + d(rng),
                cy: cy + d(rng),
                sx,
                sy,
            },
            Shape::Rect {
                x0,
                x1,
                y0,
                y1,
                soft,
            } => {
                let (dx, dy) = (d(rng), d(rng) * 0.5);
                Shape::Rect {
                    x0: x0 + dx,
                    x1: x1 + dx,
                    y0: y0 + dy,
                    y1: y1 + dy,
                    soft,
                }
            }
            Shape::Tiles { period, y0, y1 } => Shape::Tiles {
                period: period * rng.range(0.9, 1.1),
                y0,
                y1,
            },
        };
        Component {
            shape,
            amp: self.amp * rng.range(0.8, 1.2),
        }
    }
}

/// Geometry of the strips: frame size, travel of the window along a place, margins.
#[derive(Debug, Clone, Copy)]
struct StripGeometry {
    width: usize,
    height: usize,
    travel: f64,
    margin: usize,
}

impl StripGeometry {
    fn new(config: &SyntheticConfig) -> Self {
        let margin = config.jitter.max(0.0).ceil() as usize + 2;
        StripGeometry {
            width: config.width,
            height: config.height,
            travel: 1.5 * config.width as f64,
            margin,
        }
    }

    fn strip_width(&self) -> usize {
        self.width + self.travel.ceil() as usize + 2 * self.margin + 1
    }

    fn strip_height(&self) -> usize {
        self.height + 2 * self.margin + 1
    }
}

/// The components of a fresh place of type `kind`.
fn place_components(kind: usize, g: &StripGeometry, rng: &mut Rng) -> Vec<Component> {
    let sw = g.strip_width() as f64;
    let sh = g.strip_height() as f64;
    let h = g.height as f64;
    let m = g.margin as f64;
    let mut c = Vec::new();
    let wave = |rng: &mut Rng, period_lo: f64, period_hi: f64, angle: f64, amp: (f64, f64)| {
        let amp = rng.range(amp.0, amp.1);
        let k = std::f64::consts::TAU / rng.range(period_lo, period_hi);
        Component {
            shape: Shape::Wave {
                kx: k * angle.cos(),
                ky: k * angle.sin(),
                phase: rng.range(0.0, std::f64::consts::TAU),
            },
            amp,
        }
    };
    let rect = |x0: f64, w: f64, y0: f64, hh: f64, soft: f64, amp: f64| Component {
        shape: Shape::Rect {
            x0,
            x1: x0 + w,
            y0,
            y1: y0 + hh,
            soft,
        },
        amp,
    };
    match kind {
        0 => {
            // Corridor: a row of doors, a floor edge, ceiling lights.
            let spacing = rng.range(22.0, 36.0);
            let sign = rng.sign();
            let mut x = rng.range(0.0, spacing);
            while x < sw {
                let w = rng.range(7.0, 13.0);
                let top = m + h * rng.range(0.12, 0.3);
                let bottom = m + h * rng.range(0.82, 0.95);
                c.push(rect(
                    x,
                    w,
                    top,
                    bottom - top,
                    1.5,
                    sign * rng.range(0.5, 1.0),
                ));
                x += spacing * rng.range(0.8, 1.25);
            }
            let floor = m + h * rng.range(0.72, 0.86);
            c.push(rect(
                -10.0,
                sw + 20.0,
                floor,
                sh,
                3.0,
                rng.sign() * rng.range(0.3, 0.6),
            ));
            for _ in 0..rng.below(3) + 1 {
                c.push(Component {
                    shape: Shape::Blob {
                        cx: rng.range(0.0, sw),
                        cy: m + h * rng.range(0.0, 0.12),
                        sx: rng.range(3.0, 6.0),
                        sy: rng.range(1.5, 3.0),
                    },
                    amp: rng.range(0.6, 1.0),
                });
            }
        }
        1 => {
            // Office: desks, monitors and shelves at mid height, a mid-frequency pattern.
            for _ in 0..5 + rng.below(5) {
                let w = rng.range(8.0, 30.0);
                let hh = rng.range(5.0, 18.0);
                let y = m + h * rng.range(0.25, 0.85) - hh / 2.0;
                c.push(rect(
                    rng.range(-5.0, sw),
                    w,
                    y,
                    hh,
                    1.0,
                    rng.sign() * rng.range(0.4, 1.0),
                ));
            }
            for _ in 0..2 {
                let angle = rng.range(0.0, std::f64::consts::PI);
                c.push(wave(rng, 10.0, 28.0, angle, (0.15, 0.35)));
            }
        }
        2 => {
            // Kitchen: tiled wall band, cabinets above, a counter edge.
            let top = m + h * rng.range(0.3, 0.45);
            let bottom = m + h * rng.range(0.6, 0.75);
            c.push(Component {
                shape: Shape::Tiles {
                    period: rng.range(5.0, 10.0),
                    y0: top,
                    y1: bottom,
                },
                amp: rng.range(0.5, 0.9),
            });
            let mut x = rng.range(-10.0, 0.0);
            while x < sw {
                let w = rng.range(14.0, 26.0);
                c.push(rect(
                    x,
                    w - 2.0,
                    m,
                    top - m - 2.0,
                    1.0,
                    rng.sign() * rng.range(0.3, 0.7),
                ));
                x += w;
            }
            c.push(rect(
                -10.0,
                sw + 20.0,
                bottom,
                4.0,
                1.0,
                rng.range(0.5, 0.9),
            ));
        }
        _ => {
            // Hall: large soft blobs, slow gradients, a few pillars.
            for _ in 0..3 + rng.below(3) {
                c.push(Component {
                    shape: Shape::Blob {
                        cx: rng.range(0.0, sw),
                        cy: m + h * rng.range(0.2, 0.8),
                        sx: rng.range(12.0, 35.0),
                        sy: rng.range(8.0, 20.0),
                    },
                    amp: rng.sign() * rng.range(0.5, 1.0),
                });
            }
            let angle = rng.range(-0.3, 0.3);
            c.push(wave(rng, 60.0, 150.0, angle, (0.3, 0.6)));
            for _ in 0..rng.below(3) {
                let w = rng.range(5.0, 9.0);
                c.push(rect(
                    rng.range(0.0, sw),
                    w,
                    m,
                    h,
                    2.0,
                    rng.sign() * rng.range(0.3, 0.7),
                ));
            }
        }
    }
    // Generic clutter shared by every type.
    for _ in 0..2 + rng.below(3) {
        let comp = match rng.below(3) {
            0 => {
                let angle = rng.range(0.0, std::f64::consts::PI);
                wave(rng, 8.0, 40.0, angle, (0.1, 0.3))
            }
            1 => Component {
                shape: Shape::Blob {
                    cx: rng.range(0.0, sw),
                    cy: rng.range(0.0, sh),
                    sx: rng.range(3.0, 12.0),
                    sy: rng.range(3.0, 12.0),
                },
                amp: rng.sign() * rng.range(0.2, 0.6),
            },
            _ => {
                let w = rng.range(4.0, 16.0);
                let hh = rng.range(4.0, 16.0);
                rect(
                    rng.range(0.0, sw),
                    w,
                    rng.range(0.0, sh),
                    hh,
                    1.0,
                    rng.sign() * rng.range(0.2, 0.6),
                )
            }
        };
        c.push(comp);
    }
    c
}

/// A near-copy of `source`: most components moved slightly, a few replaced.
fn twin_components(
    source: &[Component],
    kind: usize,
    g: &StripGeometry,
    rng: &mut Rng,
) -> Vec<Component> {
    let mut c = Vec::with_capacity(source.len());
    for comp in source {
        if rng.unit() > 0.15 {
            c.push(comp.perturbed(rng));
        }
    }
    let fresh = place_components(kind, g, rng);
    c.extend(fresh.into_iter().filter(|_| rng.unit() < 0.2));
    c
}

/// Mean brightness and contrast of each type (removed by normalised descriptors, kept by others).
const TYPE_TONE: [(f64, f64); 4] = [(0.45, 0.16), (0.5, 0.17), (0.52, 0.19), (0.6, 0.12)];

/// A rendered strip: intensities in [0, 1], row-major.
struct Strip {
    width: usize,
    height: usize,
    pixels: Vec<f32>,
}

impl Strip {
    fn render(components: &[Component], kind: usize, g: &StripGeometry) -> Strip {
        let (width, height) = (g.strip_width(), g.strip_height());
        let mut raw = vec![0.0f64; width * height];
        for (k, v) in raw.iter_mut().enumerate() {
            let (x, y) = ((k % width) as f64, (k / width) as f64);
            *v = components.iter().map(|c| c.eval(x, y)).sum();
        }
        let n = raw.len() as f64;
        let mean = raw.iter().sum::<f64>() / n;
        let var = raw.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n;
        let scale = if var > 0.0 { 1.0 / var.sqrt() } else { 0.0 };
        let (tone, contrast) = TYPE_TONE[kind % 4];
        let pixels = raw
            .iter()
            .map(|v| (tone + contrast * (v - mean) * scale).clamp(0.0, 1.0) as f32)
            .collect();
        Strip {
            width,
            height,
            pixels,
        }
    }

    fn sample(&self, x: f64, y: f64) -> f32 {
        let x = x.clamp(0.0, (self.width - 1) as f64 - 1e-9);
        let y = y.clamp(0.0, (self.height - 1) as f64 - 1e-9);
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (fx, fy) = ((x - x0 as f64) as f32, (y - y0 as f64) as f32);
        let p = |xx: usize, yy: usize| self.pixels[yy * self.width + xx];
        let top = p(x0, y0) * (1.0 - fx) + p(x0 + 1, y0) * fx;
        let bottom = p(x0, y0 + 1) * (1.0 - fx) + p(x0 + 1, y0 + 1) * fx;
        top * (1.0 - fy) + bottom * fy
    }
}

/// Lighting of one visit.
#[derive(Debug, Clone, Copy)]
struct Lighting {
    gain: f64,
    offset: f64,
    gx: f64,
    gy: f64,
}

impl Lighting {
    fn draw(rng: &mut Rng, strength: f64, first: bool) -> Lighting {
        let s = if first { 0.15 * strength } else { strength };
        Lighting {
            gain: 1.0 + s * rng.range(-0.45, 0.45),
            offset: s * rng.range(-0.15, 0.15),
            gx: s * rng.range(-0.6, 0.6),
            gy: s * rng.range(-0.3, 0.3),
        }
    }
}

/// Renders one frame: the window at `position` ∈ [0, 1] along the strip, jittered, lit,
/// possibly occluded, with sensor noise.
fn render_frame(
    strip: &Strip,
    g: &StripGeometry,
    position: f64,
    light: Lighting,
    config: &SyntheticConfig,
    rng: &mut Rng,
) -> GreyImage {
    let jx = rng.range(-config.jitter, config.jitter);
    let jy = rng.range(-config.jitter, config.jitter) * 0.5;
    let ox = g.margin as f64 + position * g.travel + jx;
    let oy = g.margin as f64 + jy;
    let (w, h) = (g.width, g.height);
    let occluder = (rng.unit() < config.occlusion).then(|| {
        let ow = rng.range(0.15, 0.35) * w as f64;
        let x0 = rng.range(0.0, w as f64 - ow);
        let top = rng.range(0.1, 0.4) * h as f64;
        (x0, x0 + ow, top, rng.range(0.05, 0.5) as f32)
    });
    let mut image = GreyImage::new(w, h);
    for y in 0..h {
        for x in 0..w {
            let (fx, fy) = (x as f64, y as f64);
            let mut v = match occluder {
                Some((x0, x1, top, level)) if fx >= x0 && fx < x1 && fy >= top => level,
                _ => strip.sample(fx + ox, fy + oy),
            } as f64;
            let shade = 1.0 + light.gx * (fx / w as f64 - 0.5) + light.gy * (fy / h as f64 - 0.5);
            v = light.gain * v * shade + light.offset;
            v += f64::from(config.noise) * rng.normal();
            image.pixels[y * w + x] = v.clamp(0.0, 1.0) as f32;
        }
    }
    image
}

/// One pass through one place.
struct Visit {
    place: usize,
    forward: bool,
}

/// The order in which places are visited: legs of new places with revisit loops between.
fn plan_route(config: &SyntheticConfig, rng: &mut Rng) -> Vec<Visit> {
    let legs = config.revisit_loops + 1;
    let mut visits = Vec::new();
    let mut next = 0;
    for leg in 0..legs {
        let end = config.places * (leg + 1) / legs;
        while next < end {
            visits.push(Visit {
                place: next,
                forward: true,
            });
            next += 1;
        }
        if leg + 1 < legs && next > 0 {
            let run = (4 + rng.below(5)).min(next);
            let start = rng.below(next - run + 1);
            let forward = rng.unit() < 0.6;
            let places: Vec<usize> = (start..start + run).collect();
            let ordered: Box<dyn Iterator<Item = &usize>> = if forward {
                Box::new(places.iter())
            } else {
                Box::new(places.iter().rev())
            };
            visits.extend(ordered.map(|&place| Visit { place, forward }));
        }
    }
    visits
}

/// End points of place `p`'s segment on a serpentine floor plan of rows of six places.
fn place_segment(p: usize, config: &SyntheticConfig) -> ([f64; 2], [f64; 2]) {
    const PER_ROW: usize = 6;
    let pitch = config.segment + config.place_gap;
    let (row, col) = (p / PER_ROW, p % PER_ROW);
    let y = row as f64 * (config.segment + 3.0 * config.place_gap + 2.0 * config.radius);
    let (a, b) = if row % 2 == 0 {
        let x = col as f64 * pitch;
        (x, x + config.segment)
    } else {
        let x = (PER_ROW - col) as f64 * pitch - config.place_gap;
        (x, x - config.segment)
    };
    ([a, y], [b, y])
}

/// Textures of every place (with twins) and their types.
fn build_places(
    config: &SyntheticConfig,
    g: &StripGeometry,
    rng: &mut Rng,
) -> (Vec<Vec<Component>>, Vec<usize>, Vec<Option<usize>>) {
    let mut textures: Vec<Vec<Component>> = Vec::with_capacity(config.places);
    let mut types = Vec::with_capacity(config.places);
    let mut twins: Vec<Option<usize>> = Vec::with_capacity(config.places);
    for p in 0..config.places {
        let kind = rng.below(TYPE_NAMES.len());
        let candidates: Vec<usize> = (0..p)
            .filter(|&q| types[q] == kind && twins[q].is_none())
            .collect();
        if !candidates.is_empty() && rng.unit() < config.aliasing {
            let source = candidates[rng.below(candidates.len())];
            textures.push(twin_components(&textures[source], kind, g, rng));
            twins.push(Some(source));
        } else {
            textures.push(place_components(kind, g, rng));
            twins.push(None);
        }
        types.push(kind);
    }
    (textures, types, twins)
}

/// Generates the synthetic world described by `config`.
pub fn generate(config: &SyntheticConfig) -> SyntheticWorld {
    let g = StripGeometry::new(config);
    let mut rng = Rng::new(config.seed, 1);
    let (textures, types, twins) = build_places(config, &g, &mut rng);
    let strips: Vec<Strip> = textures
        .iter()
        .zip(&types)
        .map(|(c, &kind)| Strip::render(c, kind, &g))
        .collect();
    let route = plan_route(config, &mut rng);
    let f = config.frames_per_place.max(1);
    let mut world = SyntheticWorld {
        frames: Vec::with_capacity(route.len() * f),
        poses: Vec::new(),
        place: Vec::new(),
        place_type: Vec::new(),
        type_names: TYPE_NAMES.iter().map(|s| s.to_string()).collect(),
        new_place: Vec::new(),
        visit: Vec::new(),
        twin_of: twins,
        types_of_places: types.clone(),
        radius: config.radius,
    };
    let mut seen = vec![false; config.places];
    for (v, visit) in route.iter().enumerate() {
        let first = !seen[visit.place];
        seen[visit.place] = true;
        let light = Lighting::draw(&mut rng, config.illumination, first);
        let phase = if first { 0.5 } else { rng.unit() };
        let lateral = if first {
            0.0
        } else {
            rng.normal().clamp(-2.0, 2.0) * 0.2
        };
        let (a, b) = place_segment(visit.place, config);
        let (dx, dy) = (
            (b[0] - a[0]) / config.segment,
            (b[1] - a[1]) / config.segment,
        );
        for k in 0..f {
            let along = (k as f64 + phase) / f as f64;
            let t = if visit.forward { along } else { 1.0 - along };
            let pose = [
                a[0] + t * (b[0] - a[0]) - dy * lateral,
                a[1] + t * (b[1] - a[1]) + dx * lateral,
            ];
            let frame = render_frame(&strips[visit.place], &g, t, light, config, &mut rng);
            world.frames.push(frame);
            world.poses.push(pose);
            world.place.push(visit.place);
            world.place_type.push(types[visit.place]);
            world.new_place.push(first && k == 0);
            world.visit.push(v);
        }
    }
    world
}

/// A labelled categorization set: `train_places` and `test_places` fresh places per type
/// (disjoint), `frames` frames of each at random positions and lighting.
pub fn categorization_split(
    config: &SyntheticConfig,
    train_places: usize,
    test_places: usize,
    frames: usize,
) -> LabelledSplit {
    let g = StripGeometry::new(config);
    let mut rng = Rng::new(config.seed, 2);
    let mut split = LabelledSplit {
        type_names: TYPE_NAMES.iter().map(|s| s.to_string()).collect(),
        train: Vec::new(),
        train_labels: Vec::new(),
        test: Vec::new(),
        test_labels: Vec::new(),
    };
    for place in 0..train_places + test_places {
        for kind in 0..TYPE_NAMES.len() {
            let strip = Strip::render(&place_components(kind, &g, &mut rng), kind, &g);
            for _ in 0..frames {
                let light = Lighting::draw(&mut rng, config.illumination, false);
                let t = rng.unit();
                let frame = render_frame(&strip, &g, t, light, config, &mut rng);
                if place < train_places {
                    split.train.push(frame);
                    split.train_labels.push(kind);
                } else {
                    split.test.push(frame);
                    split.test_labels.push(kind);
                }
            }
        }
    }
    split
}
