"""LoopDetector.add overhead against the Rust API on the same frames (a benchmark, not a test).

Plays the same descriptors through `LoopDetector.add` from Python and through the library's
`LoopDetector::process` in a Rust loop (the module's `_rust_process_seconds`, same build, same
settings), best of several alternating rounds each, and prints the difference per frame. The issue's
target: at most 20 us more per call. Run after `pip install .`:

    python python/benches/add_overhead.py [--frames 500] [--rounds 5]
"""

import argparse
import time

import numpy as np

import l1place
from l1place import _l1place


def python_seconds(descriptors, settings):
    detector = l1place.LoopDetector(descriptors.shape[1], **settings)
    started = time.perf_counter()
    for row in descriptors:
        detector.add(row)
    return time.perf_counter() - started


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=500)
    parser.add_argument("--rounds", type=int, default=5)
    args = parser.parse_args()
    world = l1place.describe("synthetic", descriptor="thumb:8x6")[: args.frames]
    cases = {
        "l1, thumb:8x6 (n = 48)": (world, {}),
        "nn, thumb:8x6 (n = 48)": (world, {"method": "nn"}),
        "l1, n = 48, window 10000 (empty dictionary: overhead only)": (world, {"window": 10000}),
    }
    for name, (descriptors, settings) in cases.items():
        rust, python = float("inf"), float("inf")
        for _ in range(args.rounds):  # alternate, so that load on the machine hits both alike
            rust = min(rust, _l1place._rust_process_seconds(descriptors, **settings))
            python = min(python, python_seconds(descriptors, settings))
        frames = len(descriptors)
        print(
            f"{name}: Rust {rust / frames * 1e6:.2f} us/frame, Python {python / frames * 1e6:.2f}"
            f" us/frame, overhead {(python - rust) / frames * 1e6:.2f} us per add"
        )


if __name__ == "__main__":
    main()
