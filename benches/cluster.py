"""The cluster map's cost per solve round against one process: the same cold lasso solves
(lambda = 0.05, D = [A I]) of revisits and new places over a random-walk map, by
``l1place.solve`` on the whole map in this process and by ``l1place.shards.solve`` over a
``ShardedMap`` on a local Dask cluster (2 worker processes, 1 thread each; 2 and 4 shards), in
both gather protocols side by side: ``all`` (each round gathers every column's screened
correlation, the earlier protocol) and ``top`` (each shard sends its top first correlations,
then per round only the columns that can reach lambda and the largest bound of the rest).
The three are timed in turn on each observation. Reports medians: ms per solve (one process:
the solve alone, ``Solution.seconds``, as the map is built once; sharded: the wall time of the
call, map already on the workers), rounds, round trips to the shards and kB gathered from them
per solve, and the overhead per round ``(sharded - one process) / rounds``; every sharded
answer is checked to equal the one-process answer bit for bit.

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
    """Wraps the map's shard calls to count the round trips of one solve and the bytes of the
    arrays they gather."""
    calls = {"n": 0, "bytes": 0}
    for name in ("_screen_all", "_screen_top", "_round", "_correlate", "_columns"):
        method = getattr(shards, name)

        def wrap(*args, _method=method):
            calls["n"] += 1
            answer = _method(*args)
            parts = answer if isinstance(answer, tuple) else (answer,)
            calls["bytes"] += sum(p.nbytes for p in parts if isinstance(p, np.ndarray))
            return answer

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
    protocols = ("all", "top")
    try:
        for shard_count in (2, 4):
            maps = {g: ShardedMap.on_dask(client, shards=shard_count, gather=g).extend(a) for g in protocols}
            calls = {g: counted(maps[g]) for g in protocols}
            for kind, observations in kinds.items():
                local_ms, rounds = [], []
                remote_ms = {g: [] for g in protocols}
                trips = {g: [] for g in protocols}
                kbytes = {g: [] for g in protocols}
                for b in observations:
                    whole = l1place.solve(a, b, lam=0.05)
                    # The engine's own solve time: l1place.solve also builds the map from A on
                    # every call, which a process holding its map does once.
                    local, remote = [], {g: [] for g in protocols}
                    for _ in range(args.repeat):
                        whole = l1place.solve(a, b, lam=0.05)
                        local.append(whole.seconds)
                        for g in protocols:
                            calls[g]["n"] = calls[g]["bytes"] = 0
                            started = time.perf_counter()
                            ours = solve(maps[g], b, lam=0.05)
                            remote[g].append(time.perf_counter() - started)
                            assert np.array_equal(ours.x, whole.x) and np.array_equal(ours.e, whole.e)
                            assert ours.status == whole.status == "solved"
                            assert ours.kkt_violation == whole.kkt_violation
                            assert ours.rounds == whole.rounds
                    local_ms.append(1e3 * statistics.median(local))
                    rounds.append(whole.rounds)
                    for g in protocols:
                        remote_ms[g].append(1e3 * statistics.median(remote[g]))
                        trips[g].append(calls[g]["n"])
                        kbytes[g].append(calls[g]["bytes"] / 1e3)
                for g in protocols:
                    per_round = [(r - l) / k for r, l, k in zip(remote_ms[g], local_ms, rounds)]
                    rows.append({
                        "shards": shard_count,
                        "kind": kind,
                        "gather": g,
                        "one_process_ms": statistics.median(local_ms),
                        "sharded_ms": statistics.median(remote_ms[g]),
                        "rounds": rounds,
                        "round_trips": trips[g],
                        "kB_gathered": statistics.median(kbytes[g]),
                        "overhead_ms_per_round": statistics.median(per_round),
                        "identical": True,
                    })
            for shards in maps.values():
                shards.close()
    finally:
        client.close()
        cluster.close()
    lines = [
        f"{m} x {n} random-walk map, lambda = 0.05, D = [A I], cold solves; local Dask cluster of "
        f"2 worker processes (1 thread each) on this machine; one process and both gather "
        f"protocols timed in turn on each observation, medians of {args.repeat} per observation, "
        "then over the 3 observations",
        "",
        "| shards | kind | gather | one process (ms) | sharded (ms) | rounds | round trips | kB gathered | overhead per round (ms) | answers |",
        "|---:|---|---|---:|---:|---|---|---:|---:|---|",
    ]
    for row in rows:
        lines.append(
            f"| {row['shards']} | {row['kind']} | {row['gather']} | {row['one_process_ms']:.2f} "
            f"| {row['sharded_ms']:.1f} | {row['rounds']} | {row['round_trips']} "
            f"| {row['kB_gathered']:.0f} | {row['overhead_ms_per_round']:.1f} | identical |"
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
