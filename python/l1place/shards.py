"""A map split across the workers of a Dask cluster, solved over as one map.

Each worker holds some of the map's columns in a Dask actor (``distributed``'s actors), inside
the engine's own column store (``l1place.MapShard``). A solve runs in this process: it gathers
each shard's top first correlations ``A^T b`` to pick its working set, and every working-set
round broadcasts its residual ``r`` and gathers from each shard only the columns whose
``|a_j^T r|`` can reach lambda (exact) and the largest bound of the rest (below lambda), each
shard keeping its columns' bounds from one round to the next; the working set's columns are
fetched once. Every value is computed per column by the same kernels as in one process, and the
columns left out cannot reach lambda, so the answers (coefficients, status, certificate) are
those of ``l1place.solve`` on the whole map, bit for bit, and the certificate covers every
column of the map. ``top_correlations`` gathers each shard's top k and the largest of its rest.

    from dask.distributed import LocalCluster
    cluster = LocalCluster(n_workers=2, threads_per_worker=1)
    shards = ShardedMap.on_dask(cluster.scheduler_address, shards=4)
    shards.extend(A)                      # A: n x m, one place per column
    solution = solve(shards, b, lam=0.05)  # as l1place.solve(A, b, lam=0.05)
    hits = match(shards, queries)         # best column and score of each query

A ``LoopDetector`` keeps its map here with ``map=``: ``LoopDetector(dim, map=ShardedMap.on_dask(
address, shards=4, normalize=False))`` runs loop closure with every stored frame on the workers
(each new column on the smallest shard) and the records of the one-process detector.
"""

from __future__ import annotations

from typing import Any, Optional

import numpy as np

from . import _l1place

__all__ = ["ShardedMap", "solve", "match"]


class _Shard:
    """The Dask actor: one ``MapShard`` (the engine's column store) on a worker."""

    def __init__(self, rows: int, normalize: bool) -> None:
        self.store = _l1place.MapShard(rows, normalize)

    def extend(self, columns: np.ndarray) -> int:
        self.store.extend(columns)
        return self.store.cols

    def screen(self, v: np.ndarray) -> np.ndarray:
        return self.store.screen(v)

    def errors(self) -> np.ndarray:
        return self.store.errors()

    def norms(self) -> Optional[np.ndarray]:
        return self.store.norms()

    def correlate(self, v: np.ndarray, columns: np.ndarray) -> np.ndarray:
        return self.store.correlate(v, columns)

    def correlate_all(self, v: np.ndarray) -> np.ndarray:
        return self.store.correlate_all(v)

    def columns(self, columns: np.ndarray) -> np.ndarray:
        return self.store.columns(columns)

    def top(self, v: np.ndarray, k: int) -> tuple:
        return self.store.top(v, k)

    def screen_top(self, v: np.ndarray, k: int) -> tuple:
        return self.store.screen_top(v, k)

    def round(self, solve: int, r: np.ndarray, lam: float, exact: np.ndarray, first: bool) -> tuple:
        return self.store.round(solve, r, lam, exact, first)

    def nbytes(self) -> int:
        return self.store.nbytes


class ShardedMap:
    """A map whose columns live on the workers of a Dask cluster, ``shards`` actors in all.

    Columns are numbered in the order they were added, as in one process; each ``extend``
    splits its columns into contiguous runs, one per shard, the smallest shards first.
    ``gather="top"`` (the default) has each shard send only what can matter to a solve (its
    top first correlations, then each round the columns that can reach lambda and the largest
    bound of the rest); ``gather="all"`` sends every column's screened correlation each round
    (the earlier protocol, kept to measure against: same answers, more bytes).
    """

    def __init__(self, client: Any, shards: int, normalize: bool = True, gather: str = "top") -> None:
        if shards < 1:
            raise ValueError(f"shards must be >= 1, got {shards}")
        if gather not in ("top", "all"):
            raise ValueError(f"gather must be 'top' or 'all', got {gather!r}")
        self.gather = gather
        self.client = client
        self.shard_count = int(shards)
        self.normalize = bool(normalize)
        self.rows: Optional[int] = None
        self._actors: list = []
        self._ids: list = []  # per shard: the global index of each of its columns
        self._owner = np.zeros(0, dtype=np.int64)  # per column: its shard
        self._local = np.zeros(0, dtype=np.int64)  # per column: its index in the shard
        self._errors: Optional[np.ndarray] = None
        self._norms: Optional[np.ndarray] = None
        self._owns_client = False

    @classmethod
    def on_dask(
        cls,
        address: Any = None,
        shards: int = 4,
        normalize: bool = True,
        gather: str = "top",
    ) -> "ShardedMap":
        """A map on the Dask cluster at ``address`` (a scheduler address such as
        ``"tcp://10.0.0.5:8786"``, or a ``distributed.Client``); ``normalize`` as in
        ``l1place.solve`` (False: columns must already have unit norm); ``gather`` as in
        ``ShardedMap``."""
        from distributed import Client

        if isinstance(address, Client):
            return cls(address, shards, normalize, gather)
        shards_map = cls(Client(address), shards, normalize, gather)
        shards_map._owns_client = True
        return shards_map

    @property
    def cols(self) -> int:
        """Number of columns in the map."""
        return int(self._owner.size)

    def _start(self, rows: int) -> None:
        self.rows = rows
        futures = [
            self.client.submit(_Shard, rows, self.normalize, actor=True, pure=False)
            for _ in range(self.shard_count)
        ]
        self._actors = [f.result() for f in futures]
        self._ids = [np.zeros(0, dtype=np.int64) for _ in self._actors]

    def extend(self, columns: Any) -> "ShardedMap":
        """Appends the columns of ``columns`` (n x k, one place per column)."""
        a = np.asarray(columns, dtype=np.float64)
        if a.ndim != 2:
            raise ValueError(f"columns must be a 2-D array, got shape {a.shape}")
        if self.rows is None:
            self._start(a.shape[0])
        if a.shape[0] != self.rows:
            raise ValueError(f"columns have {a.shape[0]} rows, the map {self.rows}")
        # Checked here, so that a bad column leaves no shard extended.
        norms = np.sqrt(np.sum(a * a, axis=0))
        bad = np.flatnonzero(~np.isfinite(norms) | (norms == 0.0))
        if bad.size:
            j = self.cols + int(bad[0])
            raise ValueError(f"map column {j} has zero or non-finite norm {norms[bad[0]]}")
        off = np.flatnonzero(np.abs(norms - 1.0) > 1e-6) if not self.normalize else bad
        if off.size:
            j = self.cols + int(off[0])
            raise ValueError(f"map column {j} has norm {norms[off[0]]}, not 1 (normalize=False)")
        k = a.shape[1]
        order = np.argsort([ids.size for ids in self._ids], kind="stable")
        # The smallest shards take the extra columns: one column at a time, the shards take turns.
        sizes = [k // len(order) + (1 if slot < k % len(order) else 0) for slot in range(len(order))]
        bounds = np.concatenate([[0], np.cumsum(sizes)]).tolist()
        pending = []
        for slot, s in enumerate(order):
            lo, hi = bounds[slot], bounds[slot + 1]
            if hi > lo:
                block = np.asfortranarray(a[:, lo:hi])
                pending.append((s, lo, hi, self._actors[s].extend(block)))
        owner = np.empty(k, dtype=np.int64)
        local = np.empty(k, dtype=np.int64)
        start = self.cols
        for s, lo, hi, future in pending:
            total = future.result()
            before = self._ids[s].size
            if total != before + hi - lo:
                raise RuntimeError(f"shard {s} holds {total} columns, expected {before + hi - lo}")
            owner[lo:hi] = s
            local[lo:hi] = np.arange(before, total)
            self._ids[s] = np.concatenate([self._ids[s], np.arange(start + lo, start + hi)])
        self._owner = np.concatenate([self._owner, owner])
        self._local = np.concatenate([self._local, local])
        self._errors = None
        self._norms = None
        return self

    def _gather(self, calls: list) -> list:
        return [call.result() for call in calls]

    def _screen_all(self, v: np.ndarray) -> np.ndarray:
        out = np.empty(self.cols)
        parts = self._gather([actor.screen(v) for actor in self._actors])
        for ids, part in zip(self._ids, parts):
            out[ids] = part
        return out

    def _screen_errors(self) -> np.ndarray:
        if self._errors is None:
            out = np.empty(self.cols)
            parts = self._gather([actor.errors() for actor in self._actors])
            for ids, part in zip(self._ids, parts):
                out[ids] = part
            self._errors = out
        return self._errors

    def _column_norms(self) -> Optional[np.ndarray]:
        if self.normalize:
            return None
        if self._norms is None:
            out = np.empty(self.cols)
            parts = self._gather([actor.norms() for actor in self._actors])
            for ids, part in zip(self._ids, parts):
                out[ids] = part
            self._norms = out
        return self._norms

    def _by_shard(self, columns: np.ndarray) -> list:
        """(shard, positions in ``columns``, local indices) for each shard holding some."""
        owners = self._owner[columns]
        groups = []
        for s in np.unique(owners):
            where = np.flatnonzero(owners == s)
            groups.append((int(s), where, self._local[columns[where]]))
        return groups

    def _correlate(self, v: np.ndarray, columns: np.ndarray) -> np.ndarray:
        out = np.empty(columns.size)
        groups = self._by_shard(columns)
        parts = self._gather([self._actors[s].correlate(v, local) for s, _, local in groups])
        for (_, where, _), part in zip(groups, parts):
            out[where] = part
        return out

    def _correlate_all(self, v: np.ndarray) -> np.ndarray:
        """Every column's exact ``a_j^T v``, each shard's computed as one process computes
        the whole map's."""
        out = np.empty(self.cols)
        parts = self._gather([actor.correlate_all(v) for actor in self._actors])
        for ids, part in zip(self._ids, parts):
            out[ids] = part
        return out

    def _columns(self, columns: np.ndarray) -> np.ndarray:
        out = np.empty((self.rows, columns.size), order="F")
        groups = self._by_shard(columns)
        parts = self._gather([self._actors[s].columns(local) for s, _, local in groups])
        for (_, where, _), part in zip(groups, parts):
            out[:, where] = part
        return out

    def _screen_top(self, v: np.ndarray, k: int) -> tuple:
        """Each shard's top ``k`` screened correlations (indices in the map) and the largest
        of all the shards' rests, unmerged."""
        parts = self._gather([actor.screen_top(v, k) for actor in self._actors])
        indices = [ids[local] for ids, (local, _, _) in zip(self._ids, parts)]
        values = [vals for _, vals, _ in parts]
        rest = max([0.0] + [rest_max for _, _, rest_max in parts])
        return np.concatenate(indices), np.concatenate(values), rest

    def _round(self, solve: int, r: np.ndarray, lam: float, exact: np.ndarray, first: bool) -> tuple:
        """One round of solve ``solve`` on every shard: the exact correlations each sends
        (indices in the map, unsorted), the largest bound of the rest, and whether some shard
        read all its columns."""
        owners = self._owner[exact]
        calls = []
        for s, actor in enumerate(self._actors):
            local = np.ascontiguousarray(self._local[exact[owners == s]])
            calls.append(actor.round(solve, r, lam, local, first))
        parts = self._gather(calls)
        indices = [ids[local] for ids, (local, _, _, _) in zip(self._ids, parts)]
        values = [vals for _, vals, _, _ in parts]
        rest = max([0.0] + [rest_max for _, _, rest_max, _ in parts])
        full = any(part[3] for part in parts)
        return np.concatenate(indices), np.concatenate(values), rest, full

    def top_correlations(self, v: Any, k: int) -> tuple:
        """The ``k`` columns with the largest ``|a_j^T v|`` (indices and values, by decreasing
        magnitude) and the largest magnitude among all the others: each shard's top k and
        the largest of its rest, merged."""
        v = np.ascontiguousarray(v, dtype=np.float64)
        parts = self._gather([actor.top(v, k) for actor in self._actors])
        indices, values, rest = [], [], 0.0
        for ids, (local, vals, rest_max) in zip(self._ids, parts):
            indices.append(ids[local])
            values.append(vals)
            rest = max(rest, rest_max)
        indices, values = np.concatenate(indices), np.concatenate(values)
        order = np.lexsort((indices, -np.abs(values)))
        rest = max([rest] + [float(abs(values[i])) for i in order[k:]])
        return indices[order[:k]], values[order[:k]], rest

    def nbytes(self) -> list:
        """Bytes each shard's store holds."""
        return self._gather([actor.nbytes() for actor in self._actors])

    def close(self) -> None:
        """Drops the shards (their actors end with the last reference) and closes the client
        ``on_dask`` opened."""
        self._actors = []
        if self._owns_client:
            self.client.close()
            self._owns_client = False

    def __enter__(self) -> "ShardedMap":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def solve(shards: ShardedMap, b: Any, lam: float = 0.05, identity: bool = True) -> Any:
    """The lasso ``min lam*||alpha||_1 + 1/2 ||[A I] alpha - b||^2`` over the sharded map A:
    a ``Solution`` equal to ``l1place.solve(A, b, lam, identity)`` on the whole map (with
    ``normalize`` as the map was built)."""
    if shards.rows is None:
        raise ValueError("the sharded map is empty: extend it first")
    b = np.ascontiguousarray(b, dtype=np.float64)
    return _l1place.solve_sharded(shards, b, lam, identity)


def match(shards: ShardedMap, queries: Any, lam: float = 0.05, identity: bool = True) -> list:
    """For each query (rows of ``queries``, q x n): ``(column, score, solution)``, the column
    with the largest ``|x_j|`` and its share ``|x_j| / ||alpha||_2`` (the loop-closure score),
    or ``(None, 0.0, solution)`` when no column is used."""
    queries = np.asarray(queries, dtype=np.float64)
    if queries.ndim != 2:
        raise ValueError(f"queries must be a 2-D array (q x n), got shape {queries.shape}")
    hits = []
    for query in queries:
        solution = solve(shards, query, lam, identity)
        x, e = solution.x, solution.e
        norm = float(np.sqrt(x @ x + e @ e))
        if x.size == 0 or norm == 0.0 or not np.any(x):
            hits.append((None, 0.0, solution))
            continue
        j = int(np.argmax(np.abs(x)))
        hits.append((j, float(abs(x[j]) / norm), solution))
    return hits
