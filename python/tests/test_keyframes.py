"""keyframes() keeps exactly the frames `l1place keyframes` keeps, with the same defaults and
the same rule for choosing the selector."""

import csv
import json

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


def cli_kept(cli, out, *flags):
    """The frames `l1place keyframes synthetic --descriptor thumb:8x6 FLAGS` keeps."""
    run_cli(cli, "keyframes", "synthetic", "--descriptor", "thumb:8x6", *flags, "--out", out)
    with open(out / "keyframes.csv", newline="") as f:
        return [int(row["frame"]) for row in csv.DictReader(f) if row["kept"] == "true"]


def test_the_default_is_the_clis_default(cli, tmp_path):
    descriptors = l1place.describe("synthetic", descriptor="thumb:8x6")
    ours = l1place.keyframes(descriptors)
    assert ours == cli_kept(cli, tmp_path / "default")
    assert ours[0] == 0 and 1 < len(ours) < len(descriptors) / 3
    with open(tmp_path / "default" / "summary.json") as f:
        assert json.load(f)["selector"] == "content_stride"
    # Named, the same selectors; the ℓ1 one keeps other frames.
    assert l1place.keyframes(descriptors, selector="content-stride") == ours
    assert l1place.keyframes(descriptors, content_stride=6) == ours
    l1 = l1place.keyframes(descriptors, selector="l1")
    assert l1 == cli_kept(cli, tmp_path / "l1", "--selector", "l1")
    assert l1 != ours


def test_a_setting_of_the_selector_not_used_is_an_error(cli, tmp_path):
    descriptors = l1place.describe("synthetic", descriptor="thumb:8x6")
    assert l1place.keyframes(descriptors, content_stride=4) == cli_kept(
        cli, tmp_path / "four", "--content-stride", "4")
    with pytest.raises(ValueError, match="tau is a setting of the l1 selector"):
        l1place.keyframes(descriptors, content_stride=6, tau=0.5)
    with pytest.raises(ValueError, match='lam is a setting of the l1 selector.*selector="l1"'):
        l1place.keyframes(descriptors, selector="content-stride", lam=0.5)
    with pytest.raises(ValueError, match="content_stride is a setting of the content stride"):
        l1place.keyframes(descriptors, selector="l1", content_stride=6)
    with pytest.raises(ValueError, match="selector: \"stride\" is not one of"):
        l1place.keyframes(descriptors, selector="stride")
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
