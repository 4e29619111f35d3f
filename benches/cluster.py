"""The cluster map's cost per solve round against one process: the same cold lasso solves
(lambda = 0.05, D = [A I]) of revisits and new places over a random-walk map, by
``l1place.solve`` on the whole map in this process and by ``l1place.shards.solve`` over a
``ShardedMap`` on a local Dask cluster (2 worker processes, 1 thread each; 2 and 4 shards).
Reports medians: ms per solve (one process: the solve alone, ``Solution.seconds``, as the
map is built once; sharded: the wall time of the call, map already on the workers), rounds, round trips to the shards per solve, and the overhead
per round ``(sharded - one process) / rounds``; every sharded answer is checked to equal the
one-process answer bit for bit.

    python benches/cluster.py [--cols M] [--rows N] [--repeat K] [--out DIR]

Needs ``pip install distributed`` and the l1place module built (``pip install .``).
"""

import argparse
import json
import os
import statistics
import tempfile
import time

import numpy as np

import l1place
from l1place.shards import ShardedMap, solve


def walk(rng, n, m):
    a = np.empty((n, m), order="F")
    x = rng.standard_normal(n)
    x /= np.linalg.norm(x)
    step = 0.2 / np.sqrt(n)
    for j in range(m):
        a[:, j] = x
        x = x + step * rng.standard_normal(n)
        x /= np.linalg.norm(x)
    return a


def counted(shards):
    """Wraps the map's shard calls to count the round trips of one solve."""
    calls = {"n": 0}
    for name in ("_screen_all", "_correlate", "_columns"):
        method = getattr(shards, name)

        def wrap(*args, _method=method):
            calls["n"] += 1
            return _method(*args)

        setattr(shards, name, wrap)
    return calls


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cols", type=int, default=100_000)
    parser.add_argument("--rows", type=int, default=48)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    from distributed import Client, LocalCluster

    rng = np.random.default_rng(2014)
    n, m = args.rows, args.cols
    a = walk(rng, n, m)
    kinds = {
        "revisit": [a[:, j] + 0.05 * rng.standard_normal(n) / np.sqrt(n) for j in (m // 10, m // 2, 9 * m // 10)],
        "new place": [rng.standard_normal(n) for _ in range(3)],
    }
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    client = Client(cluster)
    rows = []
    try:
        for shard_count in (2, 4):
            shards = ShardedMap.on_dask(client, shards=shard_count).extend(a)
            calls = counted(shards)
            for kind, observations in kinds.items():
                local_ms, remote_ms, rounds, trips = [], [], [], []
                for b in observations:
                    whole = l1place.solve(a, b, lam=0.05)
                    # The engine's own solve time: l1place.solve also builds the map from A on
                    # every call, which a process holding its map does once.
                    local = []
                    for _ in range(args.repeat):
                        whole = l1place.solve(a, b, lam=0.05)
                        local.append(whole.seconds)
                    remote = []
                    for _ in range(args.repeat):
                        calls["n"] = 0
                        started = time.perf_counter()
                        ours = solve(shards, b, lam=0.05)
                        remote.append(time.perf_counter() - started)
                    assert np.array_equal(ours.x, whole.x) and np.array_equal(ours.e, whole.e)
                    assert ours.status == whole.status == "solved"
                    local_ms.append(1e3 * statistics.median(local))
                    remote_ms.append(1e3 * statistics.median(remote))
                    rounds.append(ours.rounds)
                    trips.append(calls["n"])
                per_round = [(r - l) / k for r, l, k in zip(remote_ms, local_ms, rounds)]
                rows.append({
                    "shards": shard_count,
                    "kind": kind,
                    "one_process_ms": statistics.median(local_ms),
                    "sharded_ms": statistics.median(remote_ms),
                    "rounds": rounds,
                    "round_trips": trips,
                    "overhead_ms_per_round": statistics.median(per_round),
                    "identical": True,
                })
            shards.close()
    finally:
        client.close()
        cluster.close()
    lines = [
        f"{m} x {n} random-walk map, lambda = 0.05, D = [A I], cold solves; local Dask cluster of "
        f"2 worker processes (1 thread each) on this machine; medians of {args.repeat} per observation, "
        "then over the 3 observations",
        "",
        "| shards | kind | one process (ms) | sharded (ms) | rounds | round trips | overhead per round (ms) | answers |",
        "|---:|---|---:|---:|---|---|---:|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['shards']} | {row['kind']} | {row['one_process_ms']:.2f} | {row['sharded_ms']:.1f} "
            f"| {row['rounds']} | {row['round_trips']} | {row['overhead_ms_per_round']:.1f} | identical |"
        )
    text = "\n".join(lines)
    print(text)
    if args.out:
        os.makedirs(args.out, exist_ok=True)
        for name, content in (("cluster.md", text + "\n"), ("cluster.json", json.dumps(rows, indent=2))):
            with tempfile.NamedTemporaryFile("w", dir=args.out, delete=False) as f:
                f.write(content)
            os.replace(f.name, os.path.join(args.out, name))


if __name__ == "__main__":
    main()
