//! The synthetic world's route as a 2-D trajectory with noisy odometry, for pose-graph
//! examples: each frame's pose `(x, y, θ)` (θ the direction of travel towards the next frame),
//! and between consecutive frames the relative motion in the earlier frame's coordinates as a
//! wheel odometer would report it, with Gaussian noise whose spread is given (seeded, so equal
//! seeds give equal odometry). Composing the odometry drifts; loop closures pull it back.

use super::rng::Rng;
use super::SyntheticWorld;

/// Spread of the odometry noise: per step, `translation × step length` metres on each axis
/// and `rotation` radians on the heading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryNoise {
    /// Standard deviation of the translation error, as a share of the step's length.
    pub translation: f64,
    /// Standard deviation of the heading error per step, in radians.
    pub rotation: f64,
    /// Seed of the noise.
    pub seed: u64,
}

impl Default for OdometryNoise {
    fn default() -> Self {
        OdometryNoise {
            translation: 0.05,
            rotation: 0.02,
            seed: 7,
        }
    }
}

/// The route with its odometry: `poses[i]` the true pose of frame i, `odometry[i]` the measured
/// motion from frame i to frame i + 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// True pose `(x, y, θ)` of each frame (metres, radians).
    pub poses: Vec<[f64; 3]>,
    /// Measured relative motion `(dx, dy, dθ)` from frame i to i + 1, in frame i's coordinates.
    pub odometry: Vec<[f64; 3]>,
}

/// The true poses of the world's frames, headed towards the next frame (the last keeps the
/// heading of the one before).
pub fn true_poses(world: &SyntheticWorld) -> Vec<[f64; 3]> {
    let p = &world.poses;
    (0..p.len())
        .map(|i| {
            let (a, b) = match i + 1 < p.len() {
                true => (p[i], p[i + 1]),
                false if i > 0 => (p[i - 1], p[i]),
                false => (p[i], p[i]),
            };
            [p[i][0], p[i][1], (b[1] - a[1]).atan2(b[0] - a[0])]
        })
        .collect()
}

/// The relative motion from pose `a` to pose `b`, in `a`'s coordinates.
pub fn between(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (s, c) = a[2].sin_cos();
    [c * dx + s * dy, -s * dx + c * dy, wrap(b[2] - a[2])]
}

/// Pose `a` moved by `delta` (in `a`'s coordinates): the inverse of [`between`].
pub fn compose(a: [f64; 3], delta: [f64; 3]) -> [f64; 3] {
    let (s, c) = a[2].sin_cos();
    [
        a[0] + c * delta[0] - s * delta[1],
        a[1] + s * delta[0] + c * delta[1],
        wrap(a[2] + delta[2]),
    ]
}

/// An angle in (−π, π].
fn wrap(angle: f64) -> f64 {
    let t = angle.rem_euclid(std::f64::consts::TAU);
    if t > std::f64::consts::PI {
        t - std::f64::consts::TAU
    } else {
        t
    }
}

/// The world's route with odometry measured under `noise`.
pub fn route(world: &SyntheticWorld, noise: OdometryNoise) -> Route {
    let poses = true_poses(world);
    let mut rng = Rng::new(noise.seed, 2);
    let odometry = poses
        .windows(2)
        .map(|w| {
            let [dx, dy, dt] = between(w[0], w[1]);
            let sigma = noise.translation * dx.hypot(dy);
            [
                dx + sigma * rng.normal(),
                dy + sigma * rng.normal(),
                wrap(dt + noise.rotation * rng.normal()),
            ]
        })
        .collect();
    Route { poses, odometry }
}

/// The trajectory dead reckoning gives: the first true pose moved by each odometry step.
pub fn dead_reckoning(route: &Route) -> Vec<[f64; 3]> {
    let mut out = Vec::with_capacity(route.poses.len());
    if let Some(&first) = route.poses.first() {
        out.push(first);
        for &step in &route.odometry {
            let last = out[out.len() - 1];
            out.push(compose(last, step));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::datasets::synthetic::{generate, SyntheticConfig};

    #[test]
    fn exact_odometry_reproduces_the_route_and_noise_makes_it_drift() {
        let world = generate(&SyntheticConfig::default());
        let exact = OdometryNoise {
            translation: 0.0,
            rotation: 0.0,
            seed: 1,
        };
        let clean = route(&world, exact);
        let error = |r: &Route| {
            let dr = dead_reckoning(r);
            let sq: f64 = dr
                .iter()
                .zip(&r.poses)
                .map(|(a, b)| (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
                .sum();
            (sq / dr.len() as f64).sqrt()
        };
        assert_eq!(clean.poses.len(), world.len());
        assert_eq!(clean.odometry.len(), world.len() - 1);
        assert!(error(&clean) < 1e-9, "{}", error(&clean));
        let noisy = route(&world, OdometryNoise::default());
        assert!(error(&noisy) > 1.0, "{}", error(&noisy));
        assert_eq!(noisy, route(&world, OdometryNoise::default()));
    }
}
