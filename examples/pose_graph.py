"""Closing a pose graph with GTSAM: l1place's loop closures correct a drifting trajectory.

    pip install gtsam matplotlib
    python examples/pose_graph.py [PLOT.png]

The built-in synthetic world is a route that revisits its places; `l1place.synthetic_route()`
gives each frame's true 2-D pose and noisy odometry between consecutive frames. Odometry alone
drifts. Every loop the detector accepts says "frame i stands where frame j stood" and becomes a
constraint of the pose graph (position only: a place can be revisited facing the other way);
GTSAM then optimizes the graph, and the trajectory error falls.
"""

import sys

import gtsam
import numpy as np

import l1place

TRANSLATION, ROTATION = 0.05, 0.02  # odometry noise: share of each step's length, radians


def detected_loops(descriptor="hog:64x48"):
    """(frame, earlier frame) of every loop the online detector accepts on the synthetic world."""
    frames = l1place.describe("synthetic", descriptor=descriptor)
    detector = l1place.LoopDetector(frames.shape[1], descriptor=descriptor)
    answers = (detector.add(frame) for frame in frames)
    return [(a["frame"], a["hypothesis"]) for a in answers if a["accepted"]]


def pose_graph(route, loops):
    """Odometry and loop constraints as a GTSAM factor graph, anchored at the first true pose."""
    sigmas = gtsam.noiseModel.Diagonal.Sigmas
    graph = gtsam.NonlinearFactorGraph()
    graph.add(gtsam.PriorFactorPose2(0, gtsam.Pose2(*route["poses"][0]), sigmas([1e-3] * 3)))
    for i, (dx, dy, dtheta) in enumerate(route["odometry"]):
        spread = max(TRANSLATION * np.hypot(dx, dy), 1e-3)
        noise = sigmas([spread, spread, ROTATION])
        graph.add(gtsam.BetweenFactorPose2(i, i + 1, gtsam.Pose2(dx, dy, dtheta), noise))
    # Same place, within about a metre; any heading. A robust kernel lets the optimizer give
    # up on the few loops that are wrong (perceptual aliasing).
    loop_noise = gtsam.noiseModel.Robust.Create(
        gtsam.noiseModel.mEstimator.Cauchy.Create(1.0), sigmas([1.0, 1.0, 1e3]))
    for i, j in loops:
        graph.add(gtsam.BetweenFactorPose2(j, i, gtsam.Pose2(0, 0, 0), loop_noise))
    return graph


def trajectory_error(estimate, truth):
    """Root mean square of the position error, in metres."""
    return float(np.sqrt(np.mean(np.sum((estimate[:, :2] - truth[:, :2]) ** 2, axis=1))))


def close_the_loops(plot=None):
    """The trajectory errors (whole route, up to the last loop) before and after optimization,
    and the number of loops used."""
    route = l1place.synthetic_route(translation=TRANSLATION, rotation=ROTATION)
    loops = detected_loops()
    initial = gtsam.Values()
    for k, (x, y, theta) in enumerate(route["dead_reckoning"]):
        initial.insert(k, gtsam.Pose2(x, y, theta))
    result = gtsam.LevenbergMarquardtOptimizer(pose_graph(route, loops), initial).optimize()
    optimized = np.array([[p.x(), p.y(), p.theta()]
                          for p in (result.atPose2(k) for k in range(initial.size()))])
    # Over the whole route, and up to the last loop (after it only odometry is left to go on).
    closed = max(i for i, _ in loops) + 1
    truth, guess = route["poses"], route["dead_reckoning"]
    before = trajectory_error(guess, truth), trajectory_error(guess[:closed], truth[:closed])
    after = trajectory_error(optimized, truth), trajectory_error(optimized[:closed], truth[:closed])
    if plot:
        draw(route, optimized, loops, plot)
    return before, after, len(loops)


def draw(route, optimized, loops, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 7))
    for name, xy, style in [("truth", route["poses"], "k-"),
                            ("odometry only", route["dead_reckoning"], "r--"),
                            ("with l1place's loops", optimized, "b-")]:
        ax.plot(xy[:, 0], xy[:, 1], style, lw=1, label=name)
    for i, j in loops:
        ax.plot(*zip(optimized[i, :2], optimized[j, :2]), "g-", lw=0.5, alpha=0.5)
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal",
           title=f"{len(loops)} loops (green) close the pose graph")
    fig.legend(loc="lower center", ncol=3)
    fig.subplots_adjust(bottom=0.15)
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    before, after, loops = close_the_loops(sys.argv[1] if len(sys.argv) > 1 else "pose_graph.png")
    for part, b, a in zip(["whole route", "up to the last loop"], before, after):
        print(f"trajectory error, {part}: {b:.2f} m with odometry alone, "
              f"{a:.2f} m with {loops} loops (GTSAM)")
