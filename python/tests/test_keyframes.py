"""keyframes() keeps exactly the frames `l1place keyframes` keeps."""

import csv

import numpy as np
import pytest

import l1place
from conftest import run_cli


@pytest.mark.parametrize("options", [
    {"lam": 0.028, "tau": 0.12, "rule": "innovation", "lambda_rule": "absolute"},
    {"lam": 0.01, "tau": 0.3, "rule": "innovation", "lambda_rule": "absolute"},
    {},
])
def test_the_kept_frames_match_the_cli(cli, tmp_path, options):
    descriptors = l1place.describe("synthetic", descriptor="thumb:8x6")
    ours = l1place.keyframes(descriptors, **options)
    out = tmp_path / "run"
    flags = {"lam": "--lambda", "tau": "--tau", "rule": "--rule", "lambda_rule": "--lambda-rule"}
    args = [arg for key, value in options.items() for arg in (flags[key], value)]
    run_cli(cli, "keyframes", "synthetic", "--descriptor", "thumb:8x6", *args, "--out", out)
    with open(out / "keyframes.csv", newline="") as f:
        theirs = [int(row["frame"]) for row in csv.DictReader(f) if row["kept"] == "true"]
    assert ours == theirs
    assert ours == sorted(ours) and ours[0] == 0
    assert 1 < len(ours) < len(descriptors)


def test_the_content_stride_matches_the_cli(cli, tmp_path):
    descriptors = l1place.describe("synthetic", descriptor="thumb:8x6")
    ours = l1place.keyframes(descriptors, content_stride=6)
    out = tmp_path / "run"
    run_cli(cli, "keyframes", "synthetic", "--descriptor", "thumb:8x6", "--content-stride", "6",
            "--out", out)
    with open(out / "keyframes.csv", newline="") as f:
        theirs = [int(row["frame"]) for row in csv.DictReader(f) if row["kept"] == "true"]
    assert ours == theirs
    assert ours[0] == 0 and 1 < len(ours) < len(descriptors) / 3
    with pytest.raises(ValueError, match="content_stride takes no lam"):
        l1place.keyframes(descriptors, content_stride=6, tau=0.5)
    with pytest.raises(ValueError, match="lag"):
        l1place.keyframes(descriptors, content_stride=0)


def test_boundaries_and_errors():
    rng = np.random.default_rng(0)
    descriptors = rng.standard_normal((30, 16))
    assert l1place.keyframes(descriptors, tau=1.0) == [0]
    assert l1place.keyframes(np.repeat(descriptors[:1], 5, axis=0)) == [0]
    assert l1place.keyframes(np.asfortranarray(descriptors)) == l1place.keyframes(descriptors)
    assert l1place.keyframes(np.empty((0, 16))) == []
    with pytest.raises(ValueError, match=r"tau must be in \[0, 1\], got 1.5"):
        l1place.keyframes(descriptors, tau=1.5)
    with pytest.raises(ValueError, match="frame 2: non-finite value inf"):
        bad = descriptors.copy()
        bad[2, 3] = np.inf
        l1place.keyframes(bad)
    with pytest.raises(TypeError, match="unexpected keyword argument 'window'"):
        l1place.keyframes(descriptors, window=3)
