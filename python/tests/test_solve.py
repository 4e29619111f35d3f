"""solve() against scikit-learn's Lasso on [A I], dtype and layout handling, and errors."""

import numpy as np
import pytest
from sklearn.linear_model import Lasso

import l1place


def objective(d, alpha, b, lam):
    return lam * np.abs(alpha).sum() + 0.5 * np.sum((d @ alpha - b) ** 2)


def sklearn_lasso(d, b, lam):
    """scikit-learn's Lasso on D: its loss is ||b - Dw||^2 / (2 n) + a ||w||_1, so a = lam / n."""
    n = d.shape[0]
    model = Lasso(alpha=lam / n, fit_intercept=False, tol=1e-14, max_iter=1_000_000)
    model.fit(d, b)
    return model.coef_


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("lam", [0.01, 0.05, 0.2])
def test_lasso_matches_sklearn_on_a_i(seed, lam):
    rng = np.random.default_rng(seed)
    n, m = 24, 40
    a = rng.standard_normal((n, m))
    a_unit = a / np.linalg.norm(a, axis=0)
    b = 0.7 * a_unit[:, seed] + 0.3 * rng.standard_normal(n) / np.sqrt(n)
    b /= np.linalg.norm(b)
    ours = l1place.solve(a, b, lam=lam)
    assert ours.status in ("solved", "degenerate")
    assert ours.x.shape == (m,) and ours.e.shape == (n,)
    d = np.hstack([a_unit, np.eye(n)])
    alpha = np.concatenate([ours.x, ours.e])
    reference = sklearn_lasso(d, b, lam)
    ours_objective = objective(d, alpha, b, lam)
    theirs = objective(d, reference, b, lam)
    assert abs(ours.objective - ours_objective) <= 1e-9 * abs(ours_objective)
    # The homotopy is exact: it is never worse than coordinate descent beyond rounding, and
    # coordinate descent run to 1e-14 lands within 1e-6 of it.
    assert abs(ours_objective - theirs) <= 1e-6 * abs(theirs)
    assert ours.kkt_violation < 1e-9


def test_lasso_without_identity_matches_sklearn():
    rng = np.random.default_rng(7)
    n, m = 30, 20
    a = rng.standard_normal((n, m))
    a_unit = a / np.linalg.norm(a, axis=0)
    b = a_unit @ (rng.standard_normal(m) * (rng.random(m) < 0.2)) + 0.05 * rng.standard_normal(n)
    ours = l1place.solve(a, b, lam=0.05, identity=False)
    assert ours.e.shape == (0,)
    reference = sklearn_lasso(a_unit, b, 0.05)
    theirs = objective(a_unit, reference, b, 0.05)
    assert abs(objective(a_unit, ours.x, b, 0.05) - theirs) <= 1e-6 * abs(theirs)


def test_layouts_and_dtypes_give_the_same_answer():
    rng = np.random.default_rng(3)
    a = rng.standard_normal((16, 25))
    b = rng.standard_normal(16)
    reference = l1place.solve(a, b, lam=0.05)
    spaced = np.zeros((32, 50))
    spaced[::2, ::2] = a
    variants = [np.asfortranarray(a), spaced[::2, ::2], a[::-1][::-1]]
    assert not variants[1].flags.c_contiguous and not variants[1].flags.f_contiguous
    for variant in variants:
        got = l1place.solve(variant, b, lam=0.05)
        np.testing.assert_array_equal(got.x, reference.x)
        np.testing.assert_array_equal(got.e, reference.e)
    # float32 and integers are converted, not refused.
    small = (a * 10).astype(np.int64)
    got = l1place.solve(small, b.astype(np.float32), lam=0.05)
    assert got.x.dtype == np.float64 and got.status in ("solved", "degenerate")
    listed = l1place.solve(a.tolist(), list(b), lam=0.05)
    np.testing.assert_array_equal(listed.x, reference.x)


@pytest.mark.parametrize(
    "bad",
    [np.ones((4, 3), dtype=complex), np.ones((4, 3), dtype=bool), np.array([["a"] * 3] * 4)],
)
def test_non_real_dtypes_are_refused(bad):
    with pytest.raises(ValueError, match="A"):
        l1place.solve(bad, np.ones(4))


def test_bad_input_raises_value_error_with_the_library_message():
    a = np.eye(3)
    with pytest.raises(ValueError, match=r"lambda must be finite and > 0, got -1"):
        l1place.solve(a, np.ones(3), lam=-1.0)
    with pytest.raises(ValueError, match="dimension mismatch in observation length: expected 3, found 4"):
        l1place.solve(a, np.ones(4))
    with pytest.raises(ValueError, match="non-finite value NaN in observation at index 1"):
        l1place.solve(a, np.array([1.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="dictionary column 1 has zero norm"):
        l1place.solve(np.array([[1.0, 0.0], [0.0, 0.0]]), np.ones(2))
    with pytest.raises(ValueError, match="has norm 2"):
        l1place.solve(2 * np.eye(3), np.ones(3), normalize=False)
    with pytest.raises(ValueError, match="must be a 2-D array"):
        l1place.solve(np.ones(3), np.ones(3))
    with pytest.raises(ValueError, match="must be a 1-D array"):
        l1place.solve(a, np.ones((3, 1)))
    with pytest.raises(ValueError, match="problem"):
        l1place.solve(a, np.ones(3), problem="ridge")
    with pytest.raises(ValueError, match="needs epsilon"):
        l1place.solve(a, np.ones(3), problem="bpdn")


def test_basis_pursuit_and_bpdn_meet_their_constraints():
    rng = np.random.default_rng(11)
    n, m = 12, 30
    a = rng.standard_normal((n, m))
    a_unit = a / np.linalg.norm(a, axis=0)
    b = rng.standard_normal(n)
    d = np.hstack([a_unit, np.eye(n)])
    bp = l1place.solve(a, b, problem="bp")
    assert bp.status == "solved"
    alpha = np.concatenate([bp.x, bp.e])
    assert np.linalg.norm(d @ alpha - b) <= 1e-6 * np.linalg.norm(b)
    bpdn = l1place.solve(a, b, problem="bpdn", epsilon=0.5)
    alpha = np.concatenate([bpdn.x, bpdn.e])
    assert np.linalg.norm(d @ alpha - b) <= 0.5 + 1e-6
    assert np.abs(alpha).sum() < np.abs(np.concatenate([bp.x, bp.e])).sum()
