"""Decision 23-loop-null-tau-screen: score causal τ rules offline from runs' detections.csv.
Usage: python3 screen.py PREFIX [ROUND] (e.g. /tmp/fr/cw5 or /tmp/fr/hcw5; ROUND 1, the default,
is decision 23-loop-null-tau-screen's candidates, 2 those of 23-loop-null-tau, 3 those of
23-loop-null-warmup: (quantile, offset[, warm-up, floor])). A record is
accepted at τ exactly when its tau_limit >= τ; τ_t comes from the tau_limits of the records
before t."""
import csv, glob, json, sys

ROUNDS = {
    "1": {"N1": (0.5, 0.2), "N2": (0.5, 0.3), "N3": (0.9, 0.05), "N4": (0.9, 0.1)},
    "2": {"M1": (0.5, 0.15), "M2": (0.5, 0.125), "M3": (0.5, 0.1), "M4": (0.75, 0.05), "M5": (0.75, 0.0)},
    "3": {"M1": (0.5, 0.15), "W1": (0.5, 0.15, 50), "W2": (0.5, 0.15, 100), "F1": (0.5, 0.15, 20, 0.5),
          "WF": (0.5, 0.15, 100, 0.5)},
}
CANDIDATES = {"today": None, **ROUNDS[sys.argv[2] if len(sys.argv) > 2 else "1"]}
LOW, HIGH, WARMUP = 0.45, 0.6, 20


def quantile(values, q):
    s = sorted(values)
    return s[min(len(s) - 1, int(q * len(s)))]


def score(rows, rule):
    past, acc, correct = [], 0, 0
    for r in rows:
        warmup, low = (rule[2:] + (WARMUP, LOW)[len(rule) - 2:])[:2] if rule else (WARMUP, LOW)
        if rule is None or len(past) < warmup:
            tau = HIGH
        else:
            tau = min(HIGH, max(low, quantile(past, rule[0]) + rule[1]))
        if r["tau_limit"]:
            t = float(r["tau_limit"])
            if t >= tau:
                acc += 1
                correct += r["correct"] == "true"
            past.append(t)
    return acc, correct


prefix = sys.argv[1]
totals = {name: [0, 0] for name in CANDIDATES}
base = {}
print(f"{'run':16}" + "".join(f"{n:>22}" for n in CANDIDATES))
for folder in sorted(glob.glob(prefix + "_*")):
    run = folder[len(prefix) + 1:]
    m = json.load(open(f"{folder}/summary.json"))["methods"]["l1"]
    loops, best = m["frames_with_loop"], m["best_recall_at_precision_90"]
    rows = [r for r in csv.DictReader(open(f"{folder}/detections.csv")) if r["method"] == "l1"]
    cells = []
    for name, rule in CANDIDATES.items():
        acc, correct = score(rows, rule)
        precision = correct / acc if acc else (1.0 if loops == 0 else 0.0)
        recall = correct / loops if loops else 0.0
        p_ok = precision >= 0.9
        r_ok = recall >= 0.7 * best if loops else True
        if name == "today":
            base[run] = (p_ok, r_ok)
        lost = (base[run][0] and not p_ok) or (base[run][1] and not r_ok)
        totals[name][0] += p_ok + r_ok
        totals[name][1] += lost
        cells.append(f"{precision:.3f}/{recall:.3f} {'P' if p_ok else '.'}{'R' if r_ok else '.'}{'!' if lost else ' '}")
    print(f"{run:16}" + "".join(f"{c:>22}" for c in cells))
print("met (P+R) / lost against today: " + ", ".join(f"{n} {t[0]} / {t[1]}" for n, t in totals.items()))
