"""gardens-point at another pace: SIDE=query keeps every 2nd query (the query 2x as fast),
SIDE=reference every 2nd reference (0.5x); pairs are ±2 of the original indices.
Usage: SIDE=query|reference python3 make-gp-pace.py NAME -> /tmp/NAME-{ref,query}.txt, -gt.csv."""
import os, sys

G = os.environ.get("GARDENS", "/work/shared/datasets/gardens-point")
side, name = os.environ.get("SIDE", "query"), sys.argv[1]
listing = {s: sorted(os.listdir(f"{G}/{s}")) for s in ("reference", "query")}
keep = lambda s, i: side != s or i % 2 == 0
ref = [(i, f"{G}/reference/{f}") for i, f in enumerate(listing["reference"]) if keep("reference", i)]
query = [(i, f"{G}/query/{f}") for i, f in enumerate(listing["query"]) if keep("query", i)]
open(f"/tmp/{name}-ref.txt", "w").write("\n".join(f for _, f in ref) + "\n")
open(f"/tmp/{name}-query.txt", "w").write("\n".join(f for _, f in query) + "\n")
with open(f"/tmp/{name}-gt.csv", "w") as out:
    for q, (i, _) in enumerate(query):
        out.writelines(f"{q},{r}\n" for r, (j, _) in enumerate(ref) if abs(i - j) <= 2)
