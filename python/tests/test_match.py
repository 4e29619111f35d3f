"""match() is `l1place match`: the same hypotheses as the CLI on feature matrices, the CLI's
Recall@1 on gardens-point at its defaults, blocks of crops as a 3-D reference, typed errors."""

import json
import warnings

import numpy as np
import pytest

import l1place
from conftest import dataset, random_walk, run_cli


def cli_hypotheses(cli, tmp_path, reference, query, *args):
    np.save(tmp_path / "ref.npy", reference)
    np.save(tmp_path / "query.npy", query)
    out = tmp_path / "run"
    run_cli(cli, "match", "--reference", tmp_path / "ref.npy", "--query",
            tmp_path / "query.npy", "--out", out, *args)
    rows = (out / "detections.csv").read_text().splitlines()[1:]
    return [int(row.split(",")[3]) for row in rows]


@pytest.mark.parametrize("sequence", ["1", "auto"])
def test_feature_matrices_give_the_cli_hypotheses(cli, tmp_path, sequence):
    rng = np.random.default_rng(24)
    route = random_walk(rng, 40, 60).T
    query = route + 0.05 * rng.standard_normal(route.shape)
    theirs = cli_hypotheses(cli, tmp_path, route, query, "--sequence", sequence)
    ours = l1place.match(route, query, sequence=sequence if sequence == "auto" else 1)
    assert ours["hypothesis"] == theirs
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert ours["sequence"] == summary["parameters"]["sequence"]
    assert len(ours["candidates"][0]) == 10 and ours["candidates"][0][0] == ours["hypothesis"][0]


def test_a_route_off_the_references_pace_is_reported_and_warned_with_the_slope_that_follows():
    rng = np.random.default_rng(7)
    route = random_walk(rng, 40, 300).T
    query = route[::2][:140] + 0.02 * rng.standard_normal((140, 40))
    with pytest.warns(UserWarning, match="max_slope=2.00 follows it"):
        fast = l1place.match(route, query)
    assert fast["route"]["route"] and fast["route"]["pace"] == pytest.approx(2.0, abs=0.05)
    with pytest.raises(ValueError, match="max_slope"):
        l1place.match(route, query, max_slope=float("inf"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        followed = l1place.match(route, query, max_slope=2.0)
        assert "route" not in l1place.match(route, query, sequence=1)
    assert followed["route"]["pace"] == pytest.approx(2.0, abs=0.05)


def recall_at_1(hypotheses, pairs):
    truth = {}
    for q, r in pairs:
        truth.setdefault(q, set()).add(r)
    return sum(hypotheses[q] in refs for q, refs in truth.items()) / len(truth)


def test_gardens_point_reaches_the_cli_recall(cli, tmp_path):
    root = dataset("gardens-point")
    pairs = np.loadtxt(root / "gt_pairs.csv", delimiter=",", dtype=int)
    reference = l1place.describe(root / "reference")
    query = l1place.describe(root / "query")
    out = tmp_path / "cli"
    # The whole-frame pipeline: on image files the CLI's default may choose region windows.
    run_cli(cli, "match", "--reference", root / "reference", "--query", root / "query",
            "--gt", root / "gt_pairs.csv", "--fuse", "none", "--out", out)
    summary = json.loads((out / "summary.json").read_text())
    cli_r1 = summary["methods"]["l1"]["recall_at_1"]
    default = l1place.match(reference, query)
    assert default["sequence"] == summary["parameters"]["sequence"] == 20
    assert recall_at_1(default["hypothesis"], pairs) == pytest.approx(cli_r1, abs=1e-12)
    assert cli_r1 >= 0.88
    single = l1place.match(reference, query, sequence=1)
    assert recall_at_1(single["hypothesis"], pairs) >= 0.47
    # Blocks: 15 crops of 80 % per reference place lift single-image recall (0.665 measured).
    crops = l1place.describe(root / "reference", atoms="crops:5x3@0.8")
    assert len(crops) == 200 and crops[0].shape == (15, 1260)
    blocks = l1place.match(crops, query, sequence=1, evidence="positive")
    assert recall_at_1(blocks["hypothesis"], pairs) >= 0.62


def test_region_arrays_give_the_cli_default_on_images(cli, tmp_path):
    root = dataset("gardens-point")
    pairs = np.loadtxt(root / "gt_pairs.csv", delimiter=",", dtype=int)
    out = tmp_path / "cli"
    run_cli(cli, "match", "--reference", root / "reference", "--query", root / "query",
            "--method", "both", "--sequence", "1", "--out", out)
    summary = json.loads((out / "summary.json").read_text())
    rows = [row.split(",") for row in (out / "detections.csv").read_text().splitlines()[1:]]
    arrays = {}
    for side in ("reference", "query"):
        arrays[side] = (l1place.describe(root / side),
                        l1place.describe(root / side, descriptor="hog:160x88"))
    for method in ("l1", "nn"):
        found = l1place.match(arrays["reference"][0], arrays["query"][0], method=method,
                              sequence=1, region_reference=arrays["reference"][1],
                              region_query=arrays["query"][1])
        assert found["fusion"]["chosen"] == summary["parameters"]["fusion"]["choice"]["chosen"]
        theirs = [int(r[3]) for r in rows if r[0] == method]
        assert found["hypothesis"] == theirs, method
    # The regions, chosen here, lift single-image recall (0.850 measured; whole frame 0.495).
    assert recall_at_1(found["hypothesis"], pairs) >= 0.80


def test_match_images_is_the_cli_default(cli, tmp_path):
    root = dataset("gardens-point")
    out = tmp_path / "cli"
    run_cli(cli, "match", "--reference", root / "reference", "--query", root / "query",
            "--out", out)
    rows = [row.split(",") for row in (out / "detections.csv").read_text().splitlines()[1:]]
    found = l1place.match_images(root / "reference", root / "query")
    assert found["hypothesis"] == [int(r[3]) for r in rows]
    assert found["sequence"] == 40 and found["fusion"]["chosen"] == "regions"


def test_bad_input_raises_typed_errors():
    a = np.eye(4)
    with pytest.raises(ValueError):
        l1place.match(a[0], a)
    with pytest.raises(ValueError):
        l1place.match(a, np.ones((2, 3)))
    with pytest.raises(ValueError):
        l1place.match(a, a, sequence="often")
    with pytest.raises(ValueError):
        l1place.match(a, a, lam=2.0)
    with pytest.raises(TypeError):
        l1place.match(a, a, lambda_=0.1)
    with pytest.raises(ValueError):
        l1place.describe("synthetic", atoms="crops:5x3@0.8")
    with pytest.raises(ValueError, match="give both"):
        l1place.match(a, a, region_reference=a)
    with pytest.raises(ValueError, match="only read with region_reference"):
        l1place.match(a, a, fuse_test="margin")
    with pytest.raises(ValueError, match="fuse_test"):
        l1place.match(a, a, region_reference=a, region_query=a, fuse_test="coin")


def test_regions_give_the_cli_answers_on_gardens_point(cli, tmp_path):
    root = dataset("gardens-point")
    pairs = np.loadtxt(root / "gt_pairs.csv", delimiter=",", dtype=int)
    spec = "hog:160x88"
    reference = l1place.describe(root / "reference", descriptor=spec)
    query = l1place.describe(root / "query", descriptor=spec)
    out = tmp_path / "cli"
    run_cli(cli, "match", "--reference", root / "reference", "--query", root / "query",
            "--descriptor", spec, "--regions", "7x1", "--method", "nn", "--sequence", "1",
            "--out", out)
    rows = (out / "detections.csv").read_text().splitlines()[1:]
    theirs = [int(row.split(",")[3]) for row in rows]
    ours = l1place.match(reference, query, method="nn", sequence=1, regions="7x1",
                         descriptor=spec)
    assert ours["hypothesis"] == theirs
    # Region windows: 0.850 measured against the holistic 0.455.
    assert recall_at_1(ours["hypothesis"], pairs) >= 0.80


def test_region_keywords_raise_typed_errors():
    a = np.abs(np.random.default_rng(1).standard_normal((3, 1260)))
    with pytest.raises(ValueError, match="regions"):
        l1place.match(a, a, regions="7")
    with pytest.raises(ValueError, match="regions"):
        l1place.match(a, a, regions="2x0")
    with pytest.raises(ValueError, match="descriptor"):
        l1place.match(a, a, regions="2x0", descriptor="gist")
    with pytest.raises(ValueError, match="descriptor"):
        l1place.match(a, a, descriptor="hog:64x48")
    with pytest.raises(ValueError):
        l1place.match(a, a[:, :100], regions="2x0", descriptor="hog:64x48")
    assert len(l1place.match(a, a, regions="2x0", descriptor="hog:64x48")["hypothesis"]) == 3
