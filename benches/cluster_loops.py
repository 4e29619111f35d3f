"""The loop detector's cost per frame over a map on a Dask cluster against one process: the same
sequence (the synthetic world's frames in thumb:8x6, a route driven with revisits) fed to
``l1place.LoopDetector`` twice in lockstep, frame by frame, once with its map in this process and
once with ``map=ShardedMap.on_dask(..., normalize=False)`` on a local cluster of 2 worker
processes (1 thread each) in 2 shards, at the library's defaults (``--laps 2``: the 500 frames
twice, a map twice as long). Reports, per method: the
median and mean wall time of one ``add`` in each, the overhead per frame (sharded minus one
process, median of the per-frame differences), the round trips to the shards and kB gathered
from them per frame; every sharded record is checked to equal the one-process record (frame,
hypothesis, score, accepted, tau_limit and every other field but the timing).

    python benches/cluster_loops.py [--laps L] [--shards S] [--methods l1,nn] [--out DIR]

Needs ``pip install distributed`` and the l1place module built (``pip install .``).
"""

import argparse
import json
import os
import statistics
import time

import numpy as np

import l1place
from l1place.shards import ShardedMap

FIELDS = (
    "frame", "hypothesis", "score", "accepted", "threshold", "tau_limit", "recent_past",
    "status", "innovation_share", "candidates", "scores", "dictionary_size", "steps",
)
CALLS = ("_correlate_all", "_screen_top", "_round", "_correlate", "_columns", "extend")


def counted(shards):
    """Wraps the map's shard calls to count round trips and the bytes of the arrays gathered."""
    calls = {"n": 0, "bytes": 0}
    for name in CALLS:
        method = getattr(shards, name)

        def wrap(*args, _method=method):
            calls["n"] += 1
            answer = _method(*args)
            parts = answer if isinstance(answer, tuple) else (answer,)
            calls["bytes"] += sum(p.nbytes for p in parts if isinstance(p, np.ndarray))
            return answer

        setattr(shards, name, wrap)
    return calls


def run(client, frames, method, shards_count):
    alone = l1place.LoopDetector(frames.shape[1], descriptor="thumb:8x6", method=method)
    with ShardedMap.on_dask(client, shards=shards_count, normalize=False) as shards:
        calls = counted(shards)
        sharded = l1place.LoopDetector(
            frames.shape[1], map=shards, descriptor="thumb:8x6", method=method
        )
        one, many, trips, kbytes = [], [], [], []
        accepted = 0
        for d in frames:
            started = time.perf_counter()
            a = alone.add(d)
            one.append(time.perf_counter() - started)
            before = dict(calls)
            started = time.perf_counter()
            b = sharded.add(d)
            many.append(time.perf_counter() - started)
            trips.append(calls["n"] - before["n"])
            kbytes.append((calls["bytes"] - before["bytes"]) / 1e3)
            accepted += int(a["accepted"])
            if {k: a[k] for k in FIELDS} != {k: b[k] for k in FIELDS}:
                raise AssertionError(f"frame {a['frame']}: the sharded record differs")
        columns = shards.cols
    ms = lambda xs: 1e3 * statistics.median(xs)  # noqa: E731
    return {
        "method": method,
        "frames": len(frames),
        "map_columns_at_end": columns,
        "accepted": accepted,
        "one_process_ms_median": ms(one),
        "one_process_ms_mean": 1e3 * statistics.fmean(one),
        "sharded_ms_median": ms(many),
        "sharded_ms_mean": 1e3 * statistics.fmean(many),
        "overhead_ms_per_frame_median": ms([b - a for a, b in zip(one, many)]),
        "round_trips_per_frame_median": statistics.median(trips),
        "kb_gathered_per_frame_median": statistics.median(kbytes),
        "records_identical": True,
    }


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--laps", type=int, default=1, help="the sequence fed this many times")
    parser.add_argument("--shards", type=int, default=2)
    parser.add_argument("--methods", default="l1,nn")
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    from distributed import Client, LocalCluster

    frames = np.vstack([l1place.describe("synthetic", descriptor="thumb:8x6")] * args.laps)
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = Client(cluster)
    results = []
    try:
        for method in args.methods.split(","):
            result = run(client, frames, method, args.shards)
            results.append(result)
            print(json.dumps(result))
    finally:
        client.close()
        cluster.close()
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        meta = {"load_average": os.getloadavg(), "laps": args.laps, "shards": args.shards}
        with open(os.path.join(args.out, "cluster_loops.json"), "w") as f:
            json.dump({"meta": meta, "results": results}, f, indent=1)


if __name__ == "__main__":
    main()
