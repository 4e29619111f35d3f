"""Round 3 screen of decision 24-match-descriptor: per-query choice between D0 and X by the
larger tau_limit (the margin decision's confidence) of each method's records; R@1 from the
`correct` column. Reads /tmp/r24md/screen/SET-K-NAME/detections.csv (screen-runs.sh)."""
import csv
import sys

ROOT = "/tmp/r24md/screen"


def records(set_, k, name):
    out = {"l1": {}, "nn": {}}
    with open(f"{ROOT}/{set_}-{k}-{name}/detections.csv") as f:
        for row in csv.DictReader(f):
            out[row["method"]][int(row["frame"])] = row
    return out


def r1(rows):
    return sum(r["correct"] == "true" for r in rows) / len(rows)


def main():
    for set_ in sys.argv[1:]:
        for k in ["1", "auto"]:
            base = records(set_, k, "D0")
            line = [f"{set_} K={k}: D0 " + " / ".join(f"{r1(list(base[m].values())):.3f}" for m in ("l1", "nn"))]
            for x in ["D4", "D5", "D7"]:
                other = records(set_, k, x)
                own = " / ".join(f"{r1(list(other[m].values())):.3f}" for m in ("l1", "nn"))
                chosen = []
                for m in ("l1", "nn"):
                    picks = [
                        max(base[m][q], other[m][q], key=lambda r: float(r["tau_limit"]))
                        for q in sorted(base[m])
                    ]
                    share = sum(p is other[m][q] for p, q in zip(picks, sorted(base[m]))) / len(picks)
                    chosen.append(f"{r1(picks):.3f} ({share:.2f} {x})")
                line.append(f"{x} {own}; choice D0|{x} " + " / ".join(chosen))
            print("\n  ".join(line))


main()
