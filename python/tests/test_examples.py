"""The Python examples in examples/ run here through the functions their `__main__` calls,
with floors on what they find."""

import importlib.util

import pytest

from conftest import REPO, dataset


def example(name):
    spec = importlib.util.spec_from_file_location(name, REPO / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_place_recognition_on_gardens_point():
    root = dataset("gardens-point")
    recognise = example("place_recognition")
    # The region windows are trusted here: 1.000 and 0.850 measured (the whole frame alone:
    # 0.910 and 0.495).
    assert recognise.recall_at_1(root) >= 0.95
    assert recognise.recall_at_1(root, sequence=1) >= 0.80


def test_categorization_on_scene15():
    root = dataset("scene15")
    mean, undecided = example("categorize").accuracy(root, per_class=10)
    assert mean >= 0.45  # chance: 1/15; 0.573 measured
    assert undecided <= 0.2


def test_the_pose_graph_closes(tmp_path):
    pytest.importorskip("gtsam")
    plot = tmp_path / "pose_graph.png"
    (before, before_closed), (after, after_closed), loops = (
        example("pose_graph").close_the_loops(plot))
    assert loops >= 40
    assert before >= 5.0  # odometry alone drifts (7.75 m measured)
    assert after <= 0.7 * before  # 4.12 m measured; the last leg is never revisited
    assert after_closed <= 0.6 * before_closed  # 6.75 -> 3.16 m measured
    assert plot.stat().st_size > 10_000
