"""Categorizer: labels in, labels out, no decision for what no class explains, errors."""

import numpy as np
import pytest

import l1place


def clusters(rng, centres, per_class, noise=0.15):
    rows, labels = [], []
    for label, centre in centres.items():
        for _ in range(per_class):
            rows.append(centre + noise * rng.standard_normal(centre.size))
            labels.append(label)
    return np.array(rows), labels


@pytest.fixture
def data():
    rng = np.random.default_rng(5)
    dim = 40
    centres = {name: rng.standard_normal(dim) for name in ("kitchen", "corridor", "office")}
    train, labels = clusters(rng, centres, 20)
    test, truth = clusters(rng, centres, 10)
    return rng, train, labels, test, truth


@pytest.mark.parametrize("settings", [{}, {"rule": "residual"}, {"method": "nn"}, {"center": True}])
def test_predicts_the_training_labels(data, settings):
    _, train, labels, test, truth = data
    categorizer = l1place.Categorizer(train, labels, **settings)
    assert categorizer.classes == ["kitchen", "corridor", "office"]
    assert categorizer.dim == 40
    predicted = categorizer.predict(test)
    assert len(predicted) == len(truth)
    correct = sum(p == t for p, t in zip(predicted, truth))
    assert correct >= 0.9 * len(truth)


def test_no_decision_for_a_descriptor_no_class_explains(data):
    rng, train, labels, _, _ = data
    categorizer = l1place.Categorizer(train, labels, abstain=True)
    stranger = rng.standard_normal(40)
    assert categorizer.predict(stranger) == [None]
    always = l1place.Categorizer(train, labels)
    assert always.predict(stranger)[0] in ("kitchen", "corridor", "office")
    # A 1-D descriptor, a list of rows and a float32 matrix all work.
    assert always.predict(train[0].tolist()) == ["kitchen"]
    assert always.predict(train[:3].astype(np.float32)) == ["kitchen"] * 3


def test_errors(data):
    _, train, labels, _, _ = data
    with pytest.raises(ValueError, match="categorization needs at least 2 classes, got 1"):
        l1place.Categorizer(train, ["a"] * len(labels))
    with pytest.raises(ValueError, match="labels: 59 labels for 60 training descriptors"):
        l1place.Categorizer(train, labels[:-1])
    with pytest.raises(ValueError, match="lambda must be finite and > 0"):
        l1place.Categorizer(train, labels, lam=-0.1)
    with pytest.raises(ValueError, match="rule"):
        l1place.Categorizer(train, labels, rule="vote")
    categorizer = l1place.Categorizer(train, labels)
    with pytest.raises(ValueError, match="dimension mismatch in test descriptor length: expected 40, found 3"):
        categorizer.predict(np.ones((2, 3)))
    bad = train.copy()
    bad[4, 0] = np.nan
    with pytest.raises(ValueError, match="training descriptor 4"):
        l1place.Categorizer(bad, labels)


def test_left_out_lambda_is_chosen_by_cross_validation_like_the_cli(data):
    import json

    _, train, labels, _, _ = data
    chosen = l1place.Categorizer(train, labels)
    assert chosen.settings["lambda_rule"] == "relative"
    record = json.loads(chosen.selection)
    assert "training split" in record["protocol"]
    assert record["held_out"] == len(labels)  # every training row held out and scored once
    assert chosen.settings["lam"] == record["lambda"] and record["lambda"] in record["grid"]
    assert chosen.settings["pca"] is None  # 40 values: shorter than every projection size
    given = l1place.Categorizer(train, labels, lam=0.05)
    assert given.selection is None and given.settings["lam"] == 0.05


def histogram_rows(rng, centres, per_class):
    """Hellinger-mapped histograms (square roots of masses, unit norm) around class centres."""
    rows, labels = [], []
    for c, centre in enumerate(centres):
        for _ in range(per_class):
            mass = np.abs(centre * (1 + 0.3 * rng.standard_normal(centre.size)))
            rows.append(np.sqrt(mass / mass.sum()))
            labels.append(f"class{c}")
    return np.array(rows), labels


def test_a_centrist_descriptor_is_coded_in_chi2_coordinates_like_the_cli():
    rng = np.random.default_rng(2)
    centres = [rng.uniform(0, 1, 7874) ** 3 for _ in range(3)]
    train, labels = histogram_rows(rng, centres, 16)
    test, truth = histogram_rows(rng, centres, 8)
    chi2 = l1place.Categorizer(train, labels, descriptor="centrist", pca=12, lam=0.1)
    assert chi2.settings["kernel"] == "chi2"
    predicted = chi2.predict(test)
    assert sum(p == t for p, t in zip(predicted, truth)) >= 0.9 * len(truth)
    assert l1place.Categorizer(train, labels, pca=12, lam=0.1).settings["kernel"] == "linear"
    linear = l1place.Categorizer(train, labels, descriptor="centrist", kernel="linear", pca=12, lam=0.1)
    assert linear.settings["kernel"] == "linear"
    with pytest.raises(ValueError, match="beyond the descriptor length 7874"):
        l1place.Categorizer(train, labels, descriptor="gist+centrist", pca=12, lam=0.1)
    with pytest.raises(ValueError, match="kernel"):
        l1place.Categorizer(train, labels, descriptor="centrist", kernel="rbf")
