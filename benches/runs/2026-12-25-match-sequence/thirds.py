"""R@1 of each method on Nordland's choose third (queries 0-1191) and the other two thirds,
from a match run's detections.csv. Usage: python3 thirds.py FOLDER..."""
import csv, sys

for folder in sys.argv[1:]:
    rows = list(csv.DictReader(open(f"{folder}/detections.csv")))
    for method in ("l1", "nn"):
        mine = [r for r in rows if r["method"] == method]
        parts = {"choose": [r for r in mine if int(r["frame"]) < 1192],
                 "report": [r for r in mine if int(r["frame"]) >= 1192], "all": mine}
        cells = "  ".join(f"{k} {sum(r['correct'] == 'true' for r in v) / len(v):.4f}"
                          for k, v in parts.items())
        print(f"{folder} {method}: {cells}")
