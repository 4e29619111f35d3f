"""Place categorization with l1place: which kind of scene (kitchen, coast, office, ...) is this?

    python examples/categorize.py [SCENE15] [PER_CLASS]

SCENE15 holds train/CLASS/*.jpg and test/CLASS/*.jpg; default: $L1PLACE_DATASETS/scene15, else
../shared/datasets/scene15. PER_CLASS images of each class are used on each side (default 20).
"""

import os
import sys
from pathlib import Path

import numpy as np

import l1place


def labelled(folder: Path, per_class: int):
    """GIST descriptors of the first `per_class` images of each class folder, with labels."""
    paths, labels = [], []
    for cls in sorted(p for p in folder.iterdir() if p.is_dir()):
        images = sorted(cls.glob("*.jpg"))[:per_class]
        paths += images
        labels += [cls.name] * len(images)
    return l1place.describe(paths, descriptor="gist"), labels


def accuracy(root: Path, per_class: int = 20):
    """Mean per-class accuracy on the test side (no decision counts as wrong), and the share of
    test images left without a decision."""
    train, train_labels = labelled(root / "train", per_class)
    test, test_labels = labelled(root / "test", per_class)
    # Each test image's sparse code over the training images; the class whose atoms carry the
    # most of it wins (None: nothing explains the image).
    predicted = l1place.Categorizer(train, train_labels).predict(test)
    per_class_hits = {}
    for truth, guess in zip(test_labels, predicted):
        per_class_hits.setdefault(truth, []).append(guess == truth)
    mean = float(np.mean([np.mean(hits) for hits in per_class_hits.values()]))
    undecided = sum(guess is None for guess in predicted) / len(predicted)
    return mean, undecided


def default_root() -> Path:
    datasets = os.environ.get("L1PLACE_DATASETS")
    base = Path(datasets) if datasets else Path(__file__).resolve().parents[2] / "shared" / "datasets"
    return base / "scene15"


if __name__ == "__main__":
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else default_root()
    per_class = int(sys.argv[2]) if len(sys.argv) > 2 else 20
    mean, undecided = accuracy(root, per_class)
    print(f"mean per-class accuracy {mean:.3f} over 15 classes ({undecided:.1%} undecided)")
