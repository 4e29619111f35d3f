"""Decision 24-match-fine-slopes: the lists, in /tmp/NAME-{ref,query}.txt and -gt.csv (pairs
within ±2 of the original indices). The corridor laps (/tmp/select-corridor, from the list part
of ../2026-12-25-match-select/run-corridor-laps.sh) give corrsw: the first lap as the query
against the second.
A set is (name, source, first, last, side, drop, swapped): frames first..last (1-based) of the
query and reference traversals, every drop-th frame of `side` left out."""
import os

N = os.environ.get("N", "/work/shared/datasets/nordland")
G = os.environ.get("GARDENS", "/work/shared/datasets/gardens-point")
digits = lambda f: int("".join(c for c in f if c.isdigit()))
nordland = {s: [f"{N}/{s}/{f}" for f in sorted(os.listdir(f"{N}/{s}"), key=digits)]
            for s in ("summer", "winter")}
gardens = {s: [f"{G}/{s}/{f}" for f in sorted(os.listdir(f"{G}/{s}"))] for s in ("reference", "query")}
SETS = [
    # choice (read before); the four probe sets of ../2026-12-25-match-sequence-pace rebuilt
    ("speed10", "nordland", 1, 1200, "query", 10, False),
    ("gp109", "gardens", 1, 200, "query", 12, False),
    ("gp114", "gardens", 1, 200, "query", 8, False),
    ("gpsw109", "gardens", 1, 200, "query", 12, True),
    ("gp092", "gardens", 1, 200, "reference", 12, False),
    # held out
    ("nord16", "nordland", 2401, 3200, "query", 16, False),
    ("nordref12", "nordland", 401, 1200, "reference", 12, False),
    ("nordsw9", "nordland", 1601, 2400, "query", 9, True),
    ("gp20", "gardens", 1, 200, "query", 20, False),
    ("gpswref14", "gardens", 1, 200, "reference", 14, True),
    ("gpsw8", "gardens", 1, 200, "query", 8, True),
    ("gpref6", "gardens", 1, 200, "reference", 6, False),
]
for name, source, first, last, side, drop, swapped in SETS:
    if source == "nordland":
        ref, query = nordland["summer"], nordland["winter"]
    else:
        ref, query = gardens["reference"], gardens["query"]
    if swapped:
        ref, query = query, ref
    keep = lambda s, i: side != s or i % drop != drop - 1
    r = [(i, f) for i, f in enumerate(ref[first - 1:last]) if keep("reference", i)]
    q = [(i, f) for i, f in enumerate(query[first - 1:last]) if keep("query", i)]
    open(f"/tmp/{name}-ref.txt", "w").write("\n".join(f for _, f in r) + "\n")
    open(f"/tmp/{name}-query.txt", "w").write("\n".join(f for _, f in q) + "\n")
    with open(f"/tmp/{name}-gt.csv", "w") as out:
        for a, (i, _) in enumerate(q):
            out.writelines(f"{a},{b}\n" for b, (j, _) in enumerate(r) if abs(i - j) <= 2)
    print(name, len(r), "references", len(q), "queries")
third = nordland["winter"][:1192]
open("/tmp/third-query.txt", "w").write("\n".join(third) + "\n")
open("/tmp/third-ref.txt", "w").write("\n".join(nordland["summer"]) + "\n")
with open("/tmp/third-gt.csv", "w") as out:
    for a in range(1192):
        out.writelines(f"{a},{b}\n" for b in range(max(0, a - 2), a + 3))
print("third 3576 references 1192 queries")
C = "/tmp/select-corridor"
if os.path.exists(f"{C}/gt.csv"):
    open("/tmp/corrsw-ref.txt", "w").write(open(f"{C}/query.txt").read())
    open("/tmp/corrsw-query.txt", "w").write(open(f"{C}/ref.txt").read())
    pairs = [line.strip().split(",") for line in open(f"{C}/gt.csv") if line.strip()]
    open("/tmp/corrsw-gt.csv", "w").writelines(f"{r},{q}\n" for q, r in pairs)
    print("corrsw 42 references 42 queries")
