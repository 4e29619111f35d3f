"""A map split across the actors of a local Dask cluster (2 worker processes started here)
answers as the one-process map: the same coefficients, status and certificate, bit for bit."""

import os

import numpy as np
import pytest

import l1place

if os.environ.get("L1PLACE_REQUIRE_DATA"):
    import distributed  # noqa: F401  (CI installs it: its absence is a failure there)
else:
    pytest.importorskip("distributed")

from distributed import Client, LocalCluster  # noqa: E402

from l1place.shards import ShardedMap, match, solve  # noqa: E402


@pytest.fixture(scope="module")
def client():
    cluster = LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = Client(cluster)
    yield client
    client.close()
    cluster.close()


def walk(rng, n, m):
    """Columns of a random walk on the sphere (neighbours correlated, as a route's frames)."""
    a = rng.standard_normal(n)
    columns = []
    for _ in range(m):
        a = a / np.linalg.norm(a)
        columns.append(a)
        a = a + 0.3 / np.sqrt(n) * rng.standard_normal(n)
    return np.array(columns).T


def observations(rng, a):
    n, m = a.shape
    revisits = [a[:, j] + 0.05 * rng.standard_normal(n) for j in (5, m // 2, m - 3)]
    return revisits + [rng.standard_normal(n) for _ in range(3)]


def test_sharded_answers_equal_the_one_process_map(client):
    rng = np.random.default_rng(27)
    a = walk(rng, 24, 1201) * rng.uniform(0.5, 2.0, 1201)  # normalised on entry
    with ShardedMap.on_dask(client, shards=4) as shards:
        shards.extend(a[:, :700]).extend(a[:, 700:])
        assert shards.cols == 1201
        for lam in (0.05, 0.01):
            for b in observations(rng, a):
                ours = solve(shards, b, lam=lam)
                whole = l1place.solve(a, b, lam=lam)
                assert ours.status == whole.status == "solved"
                assert np.array_equal(ours.x, whole.x)
                assert np.array_equal(ours.e, whole.e)
                assert ours.kkt_violation == whole.kkt_violation
                assert ours.objective == whole.objective
                assert ours.steps == whole.steps


def test_without_identity_and_unit_columns_as_given(client):
    rng = np.random.default_rng(7)
    a = walk(rng, 16, 300)
    with ShardedMap.on_dask(client, shards=3, normalize=False) as shards:
        shards.extend(a)
        for b in observations(rng, a):
            ours = solve(shards, b, lam=0.02, identity=False)
            whole = l1place.solve(a, b, lam=0.02, identity=False, normalize=False)
            assert ours.status == whole.status
            assert np.array_equal(ours.x, whole.x)
            assert ours.e.size == 0


def test_top_correlations_cover_the_whole_map(client):
    rng = np.random.default_rng(3)
    a = rng.standard_normal((12, 257))
    unit = a / np.linalg.norm(a, axis=0)
    v = rng.standard_normal(12)
    with ShardedMap.on_dask(client, shards=4) as shards:
        shards.extend(a)
        indices, values, rest = shards.top_correlations(v, 5)
    c = unit.T @ v
    order = np.argsort(-np.abs(c), kind="stable")
    assert list(indices) == list(order[:5])
    assert np.allclose(values, c[order[:5]], rtol=0, atol=1e-12)
    assert abs(rest - abs(c[order[5]])) <= 1e-12


def test_match_names_the_largest_coefficient(client):
    rng = np.random.default_rng(11)
    a = walk(rng, 20, 200)
    with ShardedMap.on_dask(client, shards=2) as shards:
        shards.extend(a)
        queries = np.array([a[:, 40] + 0.02 * rng.standard_normal(20), a[:, 150]])
        hits = match(shards, queries, lam=0.05)
    for (column, score, solution), planted in zip(hits, (40, 150)):
        assert abs(column - planted) <= 2
        assert 0.0 < score <= 1.0
        assert solution.status == "solved"


def test_bad_input_is_a_value_error(client):
    shards = ShardedMap.on_dask(client, shards=2)
    with pytest.raises(ValueError, match="empty"):
        solve(shards, np.ones(3))
    shards.extend(np.eye(3))
    with pytest.raises(ValueError, match="rows"):
        shards.extend(np.ones((4, 2)))
    with pytest.raises(ValueError, match="length"):
        solve(shards, np.ones(4))
    with pytest.raises(ValueError, match="zero or non-finite norm"):
        ShardedMap.on_dask(client, shards=2).extend(np.zeros((3, 1)))
    with pytest.raises(ValueError, match="shards"):
        ShardedMap(client, 0)


def test_top_gather_sends_only_the_columns_that_can_reach_lambda(client):
    rng = np.random.default_rng(41)
    a = walk(rng, 24, 3000)
    with ShardedMap.on_dask(client, shards=3) as top, ShardedMap.on_dask(
        client, shards=3, gather="all"
    ) as every:
        top.extend(a)
        every.extend(a)
        sent = []
        rounds = top._round

        def spy(*args):
            answer = rounds(*args)
            sent.append(answer[0].size)
            return answer

        def refused(*args):
            raise AssertionError("the top gather asked for every column's correlation")

        top._round, top._screen_all = spy, refused
        for b in observations(rng, a):
            ours = solve(top, b, lam=0.05)
            theirs = solve(every, b, lam=0.05)
            whole = l1place.solve(a, b, lam=0.05)
            for answer in (ours, theirs):
                assert answer.status == whole.status == "solved"
                assert np.array_equal(answer.x, whole.x)
                assert np.array_equal(answer.e, whole.e)
                assert answer.kkt_violation == whole.kkt_violation
                assert answer.duality_gap == whole.duality_gap
    # Each round sends the working set and the columns that can reach lambda, never the whole
    # map, and over all rounds less than half of what gathering every column sends.
    m = a.shape[1]
    assert sent and max(sent) < m, sent
    assert sum(sent) <= 0.5 * m * len(sent), sent


LOOP_FIELDS = (
    "frame", "hypothesis", "score", "accepted", "threshold", "tau_limit", "recent_past",
    "status", "innovation_share", "candidates", "scores", "dictionary_size", "steps",
)


@pytest.fixture(scope="module")
def world():
    """The synthetic world's 500 thumb:8x6 descriptors (a route driven with revisits)."""
    return l1place.describe("synthetic", descriptor="thumb:8x6")


@pytest.mark.parametrize("method,frames", [("l1", 480), ("nn", 200)])
def test_loop_detector_on_shards_gives_the_one_process_records(client, world, method, frames):
    alone = l1place.LoopDetector(48, descriptor="thumb:8x6", method=method)
    theirs = [alone.add(d) for d in world[:frames]]
    with ShardedMap.on_dask(client, shards=2, normalize=False) as shards:
        detector = l1place.LoopDetector(48, map=shards, descriptor="thumb:8x6", method=method)
        ours = [detector.add(d) for d in world[:frames]]
        held = shards.cols
        per_shard = [ids.size for ids in shards._ids]
    for a, b in zip(ours, theirs):
        assert {k: a[k] for k in LOOP_FIELDS} == {k: b[k] for k in LOOP_FIELDS}, a["frame"]
    assert sum(r["accepted"] for r in theirs) > 0  # the sequence's revisits are found
    # Every stored frame lives on the workers, the new ones taking turns between the shards.
    assert held == alone.add(world[frames])["dictionary_size"] > 0
    assert max(per_shard) - min(per_shard) <= 1


def test_what_a_sharded_detector_cannot_do_is_refused(client, tmp_path):
    with pytest.raises(TypeError, match="ShardedMap"):
        l1place.LoopDetector(3, map="tcp://nowhere")
    with ShardedMap.on_dask(client, shards=2) as normalizing:
        with pytest.raises(ValueError, match="normalize=False"):
            l1place.LoopDetector(3, map=normalizing)
    with ShardedMap.on_dask(client, shards=2, normalize=False) as shards:
        with pytest.raises(ValueError, match="center"):
            l1place.LoopDetector(3, map=shards, center=True)
        detector = l1place.LoopDetector(3, map=shards, exclusion="fixed", window=0)
        for d in np.eye(3):
            detector.add(d)
        assert shards.cols > 0
        with pytest.raises(ValueError, match="cannot save map.*ShardedMap"):
            detector.save(tmp_path / "map.l1map")
        assert not (tmp_path / "map.l1map").exists()
        with pytest.raises(ValueError, match="start empty"):
            l1place.LoopDetector(3, map=shards)
        with pytest.raises(ValueError, match="4 values"):
            detector.add(np.ones(4))
