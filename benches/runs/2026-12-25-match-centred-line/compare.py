"""Decision 24-match-centred-line: per-query comparison of two `match --method both` outputs.
Usage: compare.py NAME TODAY_DIR CANDIDATE_DIR GT (GT: a csv of query,reference pairs or
`aligned:2`). Prints R@1 and precision from each summary.json, the paired counts and the rule's
verdicts: X loses to Y when l - w > 0.01 n and l - w > 2 sqrt(l + w), l = queries Y answers
correctly and X does not, w the reverse, n = queries with a true place."""
import csv, json, math, sys

name, today, cand, gt = sys.argv[1:5]


def truth(n):
    if gt.startswith("aligned:"):
        r = int(gt.split(":")[1])
        return {q: set(range(q - r, q + r + 1)) for q in range(n)}
    t = {}
    for row in csv.reader(open(gt)):
        if row:
            t.setdefault(int(row[0]), set()).add(int(row[1]))
    return t


def answers(folder):
    rows = list(csv.DictReader(open(f"{folder}/detections.csv")))
    out = {}
    for m in ("l1", "nn"):
        out[m] = {int(r["frame"]): int(r["hypothesis"]) if r["hypothesis"] else None
                  for r in rows if r["method"] == m}
    return out, json.load(open(f"{folder}/summary.json"))["methods"]


def right(ans, t):
    return {q: ans.get(q) in t[q] for q in t}


def loses(x, y):
    l = sum(y[q] and not x[q] for q in x)
    w = sum(x[q] and not y[q] for q in x)
    n = len(x)
    return (l - w > 0.01 * n and l - w > 2 * math.sqrt(l + w)), l, w


(ta, ts), (ca, cs) = answers(today), answers(cand)
t = truth(max(max(ta["l1"]), max(ca["l1"])) + 1)
r = {(k, m): right(a[m], t) for k, a in (("today", ta), ("cand", ca)) for m in ("l1", "nn")}
r1 = lambda k, m: sum(r[(k, m)].values()) / len(r[(k, m)])
summ = {"today": ts, "cand": cs}
for k in ("today", "cand"):
    for m in ("l1", "nn"):
        got, printed = r1(k, m), summ[k][m]["recall_at_1"]
        assert abs(got - printed) < 1e-9, (name, k, m, got, printed)
a, al, aw = loses(r[("cand", "l1")], r[("today", "l1")])
b = summ["today"]["l1"]["precision"] >= 0.9 and summ["cand"]["l1"]["precision"] < 0.9
applies = r1("today", "l1") >= r1("today", "nn")
c, cl, cw = loses(r[("cand", "l1")], r[("cand", "nn")])
c = c and applies
fmt = lambda k: f"{r1(k, 'l1'):.3f} / {r1(k, 'nn'):.3f}, P {summ[k]['l1']['precision']:.3f}"
print(f"{name:10s} n {len(t):4d} | today {fmt('today')} | cand {fmt('cand')} | "
      f"(a) l {al} w {aw} {'FAIL' if a else 'ok'} | (b) {'FAIL' if b else 'ok'} | "
      f"(c) l {cl} w {cw} {'FAIL' if c else ('ok' if applies else 'n/a')}")
