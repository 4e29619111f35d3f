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
//! `frames_per_place × density` frames at evenly spaced positions with a random phase; a frame shows a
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

mod camera;
mod rng;
pub mod route;
mod texture;

use crate::features::GreyImage;

use super::ground_truth::GroundTruth;
use super::{DatasetError, Result};
use camera::{render_frame, Lighting};
use rng::Rng;
use texture::{place_components, twin_components, Component, Strip, StripGeometry};

/// Names of the place types, indexed by type label.
pub const TYPE_NAMES: [&str; 4] = ["corridor", "office", "kitchen", "hall"];

/// Parameters of the synthetic world; `Default` gives 500 frames of 64×48.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticConfig {
    /// Seed of every random choice; equal seeds give identical worlds.
    pub seed: u64,
    /// Number of distinct places.
    pub places: usize,
    /// Frames recorded per visit of a place at density 1.
    pub frames_per_place: usize,
    /// Frame density (the inverse of the camera's speed): a visit records
    /// `round(frames_per_place × density)` frames, so 2 is twice as many frames over the same
    /// route, each closer to the last.
    pub density: f64,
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
            density: 1.0,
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
        if !(self.density.is_finite() && self.density > 0.0 && self.density <= 16.0) {
            return bad("density", self.density.to_string(), "in (0, 16]");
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

impl SyntheticConfig {
    /// Frames recorded per visit: `round(frames_per_place × density)`, at least 1.
    pub fn frames_per_visit(&self) -> usize {
        let f = (self.frames_per_place as f64 * self.density).round();
        if f.is_finite() && f >= 1.0 {
            f as usize
        } else {
            1
        }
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
    let f = config.frames_per_visit();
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
