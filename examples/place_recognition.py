"""Place recognition with l1place: which reference place does each query image show?

    python examples/place_recognition.py [GARDENS_POINT]

GARDENS_POINT holds reference/ and query/ (one traversal each, in order) and gt_pairs.csv
(0-based `query,reference` rows); default: $L1PLACE_DATASETS/gardens-point, else
../shared/datasets/gardens-point.
"""

import os
import sys
from pathlib import Path

import numpy as np

import l1place


def recall_at_1(root: Path, sequence="auto") -> float:
    """The share of queries whose best reference place is a true match."""
    reference = l1place.describe(root / "reference")  # one row per image, hog:64x48
    query = l1place.describe(root / "query")
    # The same images as HOG region windows: `match` trusts whichever of the two gives its
    # answers the larger margin over their rivals (the CLI's default on image files).
    regions = {side: l1place.describe(root / side, descriptor="hog:160x88")
               for side in ("reference", "query")}
    # Each query's sparse code over the reference; its evidence is summed over the K queries
    # around it along the route ("auto": K = 40 when the queries are a route, else 1).
    found = l1place.match(reference, query, sequence=sequence,
                          region_reference=regions["reference"], region_query=regions["query"])
    print(f"  trusted: {found['fusion']['chosen']}")
    truth = {}
    for q, r in np.loadtxt(root / "gt_pairs.csv", delimiter=",", dtype=int):
        truth.setdefault(q, set()).add(r)
    hits = sum(found["hypothesis"][q] in refs for q, refs in truth.items())
    return hits / len(truth)


def default_root() -> Path:
    datasets = os.environ.get("L1PLACE_DATASETS")
    base = Path(datasets) if datasets else Path(__file__).resolve().parents[2] / "shared" / "datasets"
    return base / "gardens-point"


if __name__ == "__main__":
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else default_root()
    print(f"Recall@1 {recall_at_1(root):.3f} (sequences), "
          f"{recall_at_1(root, sequence=1):.3f} (single images)")
