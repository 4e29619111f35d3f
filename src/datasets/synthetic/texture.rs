//! Procedural place appearance: each place is a panorama strip, a sum of components
//! (oriented waves, soft blobs, soft rectangles, tiles) drawn from a type-specific recipe plus
//! generic clutter, normalised to the type's brightness and contrast. A frame is a window of
//! the strip, sampled bilinearly so that the view moves continuously with the pose.

use super::rng::Rng;
use super::SyntheticConfig;

/// One additive element of a texture, in strip pixel coordinates.
#[derive(Debug, Clone)]
pub(super) enum Shape {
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
pub(super) struct Component {
    shape: Shape,
    amp: f64,
}

fn ramp(d: f64, soft: f64) -> f64 {
    (0.5 + d / soft).clamp(0.0, 1.0)
}

impl Component {
    pub(super) fn eval(&self, x: f64, y: f64) -> f64 {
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
    pub(super) fn perturbed(&self, rng: &mut Rng) -> Component {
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
pub(super) struct StripGeometry {
    /// Frame width in pixels.
    pub(super) width: usize,
    /// Frame height in pixels.
    pub(super) height: usize,
    /// Pixels the window moves from one end of the place to the other.
    pub(super) travel: f64,
    /// Border kept around the travelled area for jitter.
    pub(super) margin: usize,
}

impl StripGeometry {
    pub(super) fn new(config: &SyntheticConfig) -> Self {
        let margin = config.jitter.max(0.0).ceil() as usize + 2;
        StripGeometry {
            width: config.width,
            height: config.height,
            travel: 1.5 * config.width as f64,
            margin,
        }
    }

    pub(super) fn strip_width(&self) -> usize {
        self.width + self.travel.ceil() as usize + 2 * self.margin + 1
    }

    pub(super) fn strip_height(&self) -> usize {
        self.height + 2 * self.margin + 1
    }

    /// Strip width, strip height, view height and margin, as floats for the recipes.
    fn extent(&self) -> (f64, f64, f64, f64) {
        (
            self.strip_width() as f64,
            self.strip_height() as f64,
            self.height as f64,
            self.margin as f64,
        )
    }
}

/// The components of a fresh place of type `kind`.
pub(super) fn place_components(kind: usize, g: &StripGeometry, rng: &mut Rng) -> Vec<Component> {
    let mut c = match kind {
        0 => corridor(g, rng),
        1 => office(g, rng),
        2 => kitchen(g, rng),
        _ => hall(g, rng),
    };
    add_clutter(&mut c, g, rng);
    c
}

/// An oriented wave of period in `[period_lo, period_hi)` and amplitude in `amp`.
fn wave(rng: &mut Rng, period_lo: f64, period_hi: f64, angle: f64, amp: (f64, f64)) -> Component {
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
}

/// A soft rectangle with its top-left corner at `(x0, y0)`.
fn rect(x0: f64, w: f64, y0: f64, hh: f64, soft: f64, amp: f64) -> Component {
    Component {
        shape: Shape::Rect {
            x0,
            x1: x0 + w,
            y0,
            y1: y0 + hh,
            soft,
        },
        amp,
    }
}

/// Corridor: a row of doors, a floor edge, ceiling lights.
fn corridor(g: &StripGeometry, rng: &mut Rng) -> Vec<Component> {
    let (sw, sh, h, m) = g.extent();
    let mut c = Vec::new();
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
    c
}

/// Office: desks, monitors and shelves at mid height, a mid-frequency pattern.
fn office(g: &StripGeometry, rng: &mut Rng) -> Vec<Component> {
    let (sw, _, h, m) = g.extent();
    let mut c = Vec::new();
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
    c
}

/// Kitchen: tiled wall band, cabinets above, a counter edge.
fn kitchen(g: &StripGeometry, rng: &mut Rng) -> Vec<Component> {
    let (sw, _, h, m) = g.extent();
    let mut c = Vec::new();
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
    c
}

/// Hall: large soft blobs, slow gradients, a few pillars.
fn hall(g: &StripGeometry, rng: &mut Rng) -> Vec<Component> {
    let (sw, _, h, m) = g.extent();
    let mut c = Vec::new();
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
    c
}

/// Generic clutter shared by every type: two to four small waves, blobs or rectangles.
fn add_clutter(c: &mut Vec<Component>, g: &StripGeometry, rng: &mut Rng) {
    let (sw, sh, _, _) = g.extent();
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
}

/// A near-copy of `source`: most components moved slightly, a few replaced.
pub(super) fn twin_components(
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
pub(super) struct Strip {
    width: usize,
    height: usize,
    pixels: Vec<f32>,
}

impl Strip {
    pub(super) fn render(components: &[Component], kind: usize, g: &StripGeometry) -> Strip {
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

    pub(super) fn sample(&self, x: f64, y: f64) -> f32 {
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
