"""Nordland stretches where the query runs faster than the reference: winter frames FIRST..LAST
less every DROP-th, against summer FIRST..LAST, with `aligned:2`-style pairs (±2 of the original
index). Usage: python3 make-speed.py FIRST LAST DROP NAME -> /tmp/NAME-{ref,query}.txt, -gt.csv.
With SIDE=reference every DROP-th summer reference is dropped instead (the query slower)."""
import os, sys

N = os.environ.get("N", "/work/shared/datasets/nordland")
first, last, drop, name = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3]), sys.argv[4]
files = {s: sorted(os.listdir(f"{N}/{s}"), key=lambda f: int("".join(c for c in f if c.isdigit())))
         for s in ("summer", "winter")}
query_side = os.environ.get("SIDE", "query") == "query"
every = lambda i: not query_side or i % drop != drop - 1
ref = [(i, f"{N}/summer/{f}") for i, f in enumerate(files["summer"][first - 1:last])
       if query_side or i % drop != drop - 1]
kept = [(i, f"{N}/winter/{f}") for i, f in enumerate(files["winter"][first - 1:last]) if every(i)]
open(f"/tmp/{name}-ref.txt", "w").write("\n".join(f for _, f in ref) + "\n")
open(f"/tmp/{name}-query.txt", "w").write("\n".join(f for _, f in kept) + "\n")
with open(f"/tmp/{name}-gt.csv", "w") as out:
    for q, (i, _) in enumerate(kept):
        out.writelines(f"{q},{r}\n" for r, (j, _) in enumerate(ref) if abs(i - j) <= 2)
