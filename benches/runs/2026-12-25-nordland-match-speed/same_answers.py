"""Checks that two `l1place match` output folders give the same answers.

detections.csv must be byte-identical once its timing column (solve_ms) is dropped, pr.csv
byte-identical, and summary.json identical once its timing fields (describe_seconds, ms_per_frame,
solve_ms_per_frame) are dropped. Prints one line per file and exits non-zero on any difference.
Usage: python3 same_answers.py RUN_A RUN_B
"""
import csv
import json
import sys
from pathlib import Path

TIMING = {"describe_seconds", "ms_per_frame", "solve_ms_per_frame"}


def rows(folder):
    with open(Path(folder) / "detections.csv", newline="") as f:
        table = list(csv.reader(f))
    drop = table[0].index("solve_ms")
    return [r[:drop] + r[drop + 1:] for r in table]


def strip(value):
    if isinstance(value, dict):
        return {k: strip(v) for k, v in value.items() if k not in TIMING}
    if isinstance(value, list):
        return [strip(v) for v in value]
    return value


def main(a, b):
    same = True
    ra, rb = rows(a), rows(b)
    differing = sum(x != y for x, y in zip(ra, rb)) + abs(len(ra) - len(rb))
    print(f"detections.csv: {len(ra) - 1} rows, {differing} differ (solve_ms dropped)")
    same &= differing == 0
    pa, pb = ((Path(f) / "pr.csv").read_bytes() for f in (a, b))
    print(f"pr.csv: {'identical' if pa == pb else 'DIFFERENT'} ({len(pa)} bytes)")
    same &= pa == pb
    sa = strip(json.loads((Path(a) / "summary.json").read_text()))
    sb = strip(json.loads((Path(b) / "summary.json").read_text()))
    print(f"summary.json: {'identical' if sa == sb else 'DIFFERENT'} (timing fields dropped)")
    same &= sa == sb
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
