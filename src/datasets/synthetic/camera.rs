//! The camera: a frame is a jittered window of a place's strip under the visit's lighting
//! (gain, offset and a linear gradient, saturating at 0 and 1), possibly occluded by a
//! passer-by, with Gaussian sensor noise.

use crate::features::GreyImage;

use super::rng::Rng;
use super::texture::{Strip, StripGeometry};
use super::SyntheticConfig;

/// Lighting of one visit.
#[derive(Debug, Clone, Copy)]
pub(super) struct Lighting {
    gain: f64,
    offset: f64,
    gx: f64,
    gy: f64,
}

impl Lighting {
    pub(super) fn draw(rng: &mut Rng, strength: f64, first: bool) -> Lighting {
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
pub(super) fn render_frame(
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
