"""Decision 24-match-centred-line: the fresh held-out lists, in /tmp/NAME-{ref,query}.txt and
/tmp/NAME-gt.csv (query index, reference index). Each set starts from a base (reference
frames, query frames, truth pairs): Nordland (both seasons cut to FIRST..LAST, pairs within ±2
of the original index), gardens-point (gt_pairs.csv) and the corridor laps (/tmp/select-corridor,
the list part of ../2026-12-25-match-select/run-corridor-laps.sh); `swapped` exchanges query and
reference, then every DROP-th frame of `side` is left out (or only queries FIRST..LAST kept)."""
import os

N = os.environ.get("N", "/work/shared/datasets/nordland")
G = os.environ.get("GARDENS", "/work/shared/datasets/gardens-point")
C = "/tmp/select-corridor"
digits = lambda f: int("".join(c for c in f if c.isdigit()))


def nordland(first, last):
    s = {x: [f"{N}/{x}/{f}" for f in sorted(os.listdir(f"{N}/{x}"), key=digits)[first - 1:last]]
         for x in ("summer", "winter")}
    pairs = {(q, r) for q in range(len(s["winter"])) for r in range(len(s["summer"])) if abs(q - r) <= 2}
    return s["summer"], s["winter"], pairs


def gardens():
    ref = [f"{G}/reference/{f}" for f in sorted(os.listdir(f"{G}/reference"))]
    query = [f"{G}/query/{f}" for f in sorted(os.listdir(f"{G}/query"))]
    pairs = {tuple(map(int, l.split(","))) for l in open(f"{G}/gt_pairs.csv") if l.strip()}
    return ref, query, pairs


def corridor():
    ref = open(f"{C}/ref.txt").read().split()
    query = open(f"{C}/query.txt").read().split()
    pairs = {tuple(map(int, l.split(","))) for l in open(f"{C}/gt.csv") if l.strip()}
    return ref, query, pairs


def make(name, base, swapped=False, side=None, drop=0, queries=None):
    ref, query, pairs = base
    if swapped:
        ref, query, pairs = query, ref, {(r, q) for q, r in pairs}
    keep_r = [i for i in range(len(ref)) if not (side == "reference" and i % drop == drop - 1)]
    keep_q = [i for i in range(len(query)) if not (side == "query" and i % drop == drop - 1)]
    if queries:
        keep_q = [i for i in keep_q if queries[0] - 1 <= i < queries[1]]
    rq = {o: n for n, o in enumerate(keep_q)}
    rr = {o: n for n, o in enumerate(keep_r)}
    open(f"/tmp/{name}-ref.txt", "w").write("\n".join(ref[i] for i in keep_r) + "\n")
    open(f"/tmp/{name}-query.txt", "w").write("\n".join(query[i] for i in keep_q) + "\n")
    kept = sorted((rq[q], rr[r]) for q, r in pairs if q in rq and r in rr)
    open(f"/tmp/{name}-gt.csv", "w").writelines(f"{q},{r}\n" for q, r in kept)
    print(name, len(keep_r), "references", len(keep_q), "queries", len(kept), "pairs")


make("nordA", nordland(801, 1600), side="query", drop=11)
make("nordB", nordland(2801, 3576), swapped=True, side="reference", drop=15)
make("nordC", nordland(1801, 2600), side="reference", drop=25)
make("nordD", nordland(1, 800), swapped=True, side="query", drop=13)
make("gpA", gardens(), side="query", drop=10)
make("gpB", gardens(), swapped=True, side="query", drop=16)
make("gpC", gardens(), side="reference", drop=9)
make("gpD", gardens(), swapped=True, side="reference", drop=18)
make("gpmid", gardens(), queries=(41, 160))
make("corrA", corridor(), side="query", drop=7)
make("corrB", corridor(), swapped=True, side="reference", drop=10)
