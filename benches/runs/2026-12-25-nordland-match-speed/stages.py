"""The per-stage split of the runs of run-alternating.sh, from each run's own records.

wall / user / sys from /usr/bin/time; describe = summary.json's describe_seconds (reference and
query); locate = the l1 pass's ms_per_frame × frames minus half of describe (ms_per_frame
includes the query's describe time, about half of the total: the two sets are the same size):
the solves with the sequence step, which the batch pipeline overlaps; rest = wall − describe −
locate: the route test (`--sequence auto`'s nearest references), ground truth, evaluation and
writing. Prints one row per run and the medians per binary.
Usage: python3 stages.py OUT_DIR
"""
import json
import statistics
import sys
from pathlib import Path


def row(run):
    wall, user, system = (float(v) for v in Path(f"{run}.time").read_text().split()[-3:])
    summary = json.loads(Path(run, "summary.json").read_text())
    describe = summary["describe_seconds"]
    method = summary["methods"].get("l1", summary["methods"])
    frames = summary["frames"]
    locate = method["ms_per_frame"] * frames / 1e3 - describe / 2
    return dict(wall=wall, user=user, sys=system, describe=describe, locate=locate,
                rest=wall - describe - locate)


def main(folder):
    keys = ["wall", "user", "sys", "describe", "locate", "rest"]
    print("run      " + "  ".join(f"{k:>8}" for k in keys))
    table = {}
    for time_file in sorted(Path(folder).glob("*.time")):
        run = str(time_file)[: -len(".time")]
        if len(time_file.read_text().split()) < 3:
            continue  # still running
        r = row(run)
        table.setdefault(Path(run).name.split("-")[0], []).append(r)
        print(f"{Path(run).name:<8} " + "  ".join(f"{r[k]:8.1f}" for k in keys))
    for which, rows in table.items():
        med = {k: statistics.median(r[k] for r in rows) for k in keys}
        print(f"{which + ' med':<8} " + "  ".join(f"{med[k]:8.1f}" for k in keys)
              + f"   ({len(rows)} runs)")


if __name__ == "__main__":
    main(sys.argv[1])
