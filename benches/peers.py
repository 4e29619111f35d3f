#!/usr/bin/env python3
"""Side-by-side comparison of the l1place homotopy with SPAMS, scikit-learn, celer and skglm.

    python3 benches/peers.py [--quick] [--cells CELLS] [--out DIR]

On first run this creates benches/.venv and installs numpy, scikit-learn, threadpoolctl and
pillow there with pip, then tries the optional peers spams-bin, celer and skglm (nothing is
installed globally; a peer that does not install or import is reported as missing), then
re-executes itself inside it.

For every cell, value of λ and observation kind ("revisit", "new_place") it solves, in one run,

    min_α  λ‖α‖₁ + ½‖Dα − b‖²,   D = [A I]

with
  * l1place   `l1place solve --dict A.npy --obs B.npy --lambda λ --repeat K --json`
              (the solver's own timer, I/O excluded; median over the K repeats per observation),
  * SPAMS     `spams.lasso(X=b, D=[A I], lambda1=λ, mode=2, numThreads=1)`
              (mode 2 is min ½‖x − Dα‖² + λ1‖α‖₁, so λ1 = λ),
  * sklearn   `sklearn.linear_model.lars_path(D, b, alpha_min=λ/n, method="lasso")`
  * celer     `celer.Lasso(alpha=λ/n, fit_intercept=False, tol=…).fit(D, b)`
  * skglm     `skglm.Lasso(alpha=λ/n, fit_intercept=False, tol=…).fit(D, b)`
              (the last three minimise (1/(2n))‖y − Xw‖² + α‖w‖₁, so α = λ/n has the same
              minimiser),

timing each peer call with time.perf_counter in a single-threaded worker process (so a peer
that needs more than PEER_TIMEOUT seconds for one solve can be stopped and recorded as "did not
finish"). All solutions are checked against one objective computed here in numpy.

Cells: the synthetic grid (random walks on the sphere, n × m), `100k` (48 × 100,000, whose
l1place time is also given in units of one Aᵀv product measured in the same run) and `real`
(rtabmap-corridor frames in hog:64x48 against their own maps of earlier frames, as `loops`
solves them, at λ = 0.005 and 0.05).

Everything is single-threaded: OMP/OPENBLAS/MKL_NUM_THREADS=1 are set before numpy is imported,
SPAMS gets numThreads=1, and threadpoolctl limits and reports the BLAS libraries loaded.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
VENV = HERE / ".venv"
STAMP = VENV / ".peers-installed"
REQUIRED = ["numpy", "scikit-learn", "threadpoolctl", "pillow"]
OPTIONAL = ["spams-bin", "celer", "skglm"]

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

PEERS = ("spams", "sklearn", "celer", "skglm")
PEER_LABEL = {"l1place": "l1place", "spams": "SPAMS", "sklearn": "sklearn", "celer": "celer",
              "skglm": "skglm"}
PEER_MODULE = {"spams": "spams", "sklearn": "sklearn", "celer": "celer", "skglm": "skglm"}
PEER_PACKAGE = {"spams": "spams-bin", "sklearn": "scikit-learn", "celer": "celer", "skglm": "skglm"}

LAMBDA = 0.05  # synthetic cells
REAL_LAMBDAS = (0.005, 0.05)  # the real cell: the current `loops` default and the synthetic λ
STEP = 0.2  # random-walk step on the sphere: a_{t+1} = normalize(a_t + STEP·z/√n)
NOISE = 0.05  # revisit noise: b = normalize(a_j + NOISE·u), ‖u‖ = 1
OBS_PER_KIND = 5
SEED = 2014
PEER_TIMEOUT = 30.0  # seconds for one peer solve before it is recorded as "did not finish"
L1PLACE_TIMEOUT = 600.0  # seconds for one `l1place solve` process
FULL_CELLS = [(n, m) for n in (48, 256, 960) for m in (500, 2000, 8000)]
QUICK_CELLS = [(n, m) for n in (48, 256) for m in (500, 2000)]
BIG_CELL = (48, 100_000)
KINDS = ("revisit", "new_place")
MAX_REPEAT = 21
# lars_path gets max_iter large enough for every path here (its default, 500, ends the hog:64x48
# paths before α_min); the table still flags a path that reaches it.
SKLEARN_MAX_ITER = 20_000
# celer stops when its duality gap (in its own (1/n) scaling) is below tol; skglm when its
# largest optimality violation (gradient units, (1/n) scaling) is below tol. Both are set
# relative to α = λ/n. On rtabmap-corridor frames 30 and 83 in hog:64x48, 1e-2·α left skglm up
# to 5e-6 from SPAMS and 1e-4·α ≤ 5e-10; but 1e-4·α left celer 3.1e-7 off on the 100k × 48 new
# places (a 3× margin), and 1e-5·α brings that to 4e-9 (48 × 2000: 2.4e-7 → 2e-8). The other
# cells are checked by the table's agreement column.
CELER_TOL_REL = 1e-5  # tol = CELER_TOL_REL · α
SKGLM_TOL_REL = 1e-5  # tol = SKGLM_TOL_REL · α
CD_MAX_ITER = 1_000  # outer (working-set) iterations for celer and skglm
CD_MAX_EPOCHS = 200_000
AGREE = 1e-6  # objectives agree when every solver is within this relative gap of the best

# The real cell: rtabmap-corridor, frames played in order, the map of frame i is frames
# 0..=i-W-1 (the temporal window W of `loops`), 0-based indices.
REAL_DATASET = "rtabmap-corridor"
REAL_DESCRIPTOR = "hog:64x48"
REAL_WINDOW = 10
REAL_FRAMES = {"revisit": (49, 57, 66, 74, 83), "new_place": (20, 25, 30, 35, 39)}

# Targets of issue 9 (listed under the table when missed).
TARGET_SYNTHETIC = 0.5  # l1place / fastest peer, every synthetic cell
TARGET_REAL = 0.05  # l1place / fastest peer, the real HOG cell
TARGET_BIG_PRODUCTS = {"new_place": 5.0, "revisit": 3.0}  # 100k × 48: l1place in Aᵀv products


# --------------------------------------------------------------------------------------------
# Bootstrap: own virtual environment, single-threaded BLAS.
# --------------------------------------------------------------------------------------------


def _in_venv() -> bool:
    try:
        return Path(sys.prefix).resolve() == VENV.resolve()
    except OSError:
        return False


def _pip(python: Path, packages: list[str]) -> bool:
    cmd = [str(python), "-m", "pip", "install", "--disable-pip-version-check", "-q", *packages]
    print("peers.py: " + " ".join(cmd), file=sys.stderr, flush=True)
    return subprocess.run(cmd).returncode == 0


def bootstrap() -> None:
    """Creates benches/.venv if needed, installs what is missing and re-executes inside it.

    The stamp file records every package tried (package → installed?), so a package added to
    the lists later is installed on the next run; a failed optional one is not retried."""
    for var in THREAD_VARS:
        os.environ[var] = "1"
    if _in_venv():
        return
    python = VENV / "bin" / "python"
    if not python.exists():
        print(f"peers.py: creating {VENV}", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    tried = {}
    if STAMP.exists():
        try:
            tried = json.loads(STAMP.read_text())
        except ValueError:
            tried = {}
    required = [pkg for pkg in REQUIRED if not tried.get(pkg)]
    if required:
        if not _pip(python, required):
            sys.exit("peers.py: could not install " + ", ".join(required) + " into " + str(VENV))
        tried.update({pkg: True for pkg in required})
    optional = [pkg for pkg in OPTIONAL if pkg not in tried]
    tried.update({pkg: _pip(python, [pkg]) for pkg in optional})
    if required or optional:
        STAMP.write_text(json.dumps(tried) + "\n")
    os.execv(str(python), [str(python), str(Path(__file__).resolve()), *sys.argv[1:]])


# --------------------------------------------------------------------------------------------
# Problems. A cell is a list of problems per kind; a problem is one observation b against one
# dictionary file (the synthetic cells share one dictionary, the real cell has one per frame).
# --------------------------------------------------------------------------------------------


def unit(np, rng, n):
    v = rng.standard_normal(n)
    return v / np.linalg.norm(v)


def sphere_walk(np, rng, n, m):
    a = np.empty((n, m), order="F")
    current = unit(np, rng, n)
    for t in range(m):
        a[:, t] = current
        current = current + STEP * rng.standard_normal(n) / math.sqrt(n)
        current /= np.linalg.norm(current)
    return a


def _save(np, path: Path, array):
    np.save(path, np.ascontiguousarray(array))
    return str(path)


def _cell(label, group, n, m_label, lambdas, problems, consecutive, note=None):
    return {"label": label, "group": group, "n": n, "m": m_label, "lambdas": list(lambdas),
            "problems": problems, "consecutive_cosine": consecutive, "note": note}


def make_synthetic_cell(np, n, m, out: Path, group="synthetic") -> dict:
    """A random-walk dictionary with revisits (a stored column plus noise; truth = that column)
    and new places (fresh random directions)."""
    rng = np.random.default_rng([SEED, n, m])
    a = sphere_walk(np, rng, n, m)
    planted = np.sort(rng.choice(np.arange(m // 10, m - m // 10), OBS_PER_KIND, replace=False))
    revisit = np.empty((n, OBS_PER_KIND))
    for i, j in enumerate(planted):
        b = a[:, j] + NOISE * unit(np, rng, n)
        revisit[:, i] = b / np.linalg.norm(b)
    new_place = np.stack([unit(np, rng, n) for _ in range(OBS_PER_KIND)], axis=1)
    folder = out / f"n{n}_m{m}"
    folder.mkdir(parents=True, exist_ok=True)
    dict_path = _save(np, folder / "A.npy", a)
    np.save(folder / "planted.npy", planted)
    problems = {
        "revisit": [{"dict": dict_path, "a": a, "b": revisit[:, i], "truth": {int(j)}, "label": f"col {j}"}
                    for i, j in enumerate(planted)],
        "new_place": [{"dict": dict_path, "a": a, "b": new_place[:, i], "truth": None, "label": f"random {i}"}
                      for i in range(OBS_PER_KIND)],
    }
    consecutive = float(np.mean(np.sum(a[:, 1:] * a[:, :-1], axis=0)))
    return _cell(f"{n}×{m}", group, n, str(m), [LAMBDA], problems, consecutive)


def make_pair_cell(np, summer_npy: Path, winter_npy: Path, out: Path) -> dict:
    """A cell from real descriptors (`l1place describe`, one row per frame): A = every frame of
    the first file, the revisits = frames of the second at evenly spaced positions (their truth
    is the same-numbered frame of the first), new places = fresh random directions."""
    summer = np.load(summer_npy).T.astype(np.float64)
    winter = np.load(winter_npy).T.astype(np.float64)
    n, m = summer.shape
    a = summer / np.linalg.norm(summer, axis=0)
    rng = np.random.default_rng([SEED, n, m, 7])
    planted = np.linspace(m // 10, m - m // 10, OBS_PER_KIND).astype(int)
    revisit = winter[:, planted] / np.linalg.norm(winter[:, planted], axis=0)
    new_place = np.stack([unit(np, rng, n) for _ in range(OBS_PER_KIND)], axis=1)
    folder = out / f"pair_n{n}_m{m}"
    folder.mkdir(parents=True, exist_ok=True)
    dict_path = _save(np, folder / "A.npy", a)
    problems = {
        "revisit": [{"dict": dict_path, "a": a, "b": revisit[:, i], "truth": {int(j)}, "label": f"frame {j}"}
                    for i, j in enumerate(planted)],
        "new_place": [{"dict": dict_path, "a": a, "b": new_place[:, i], "truth": None, "label": f"random {i}"}
                      for i in range(OBS_PER_KIND)],
    }
    consecutive = float(np.mean(np.sum(a[:, 1:] * a[:, :-1], axis=0)))
    return _cell(f"{summer_npy.stem}/{winter_npy.stem}", "pair", n, str(m), [LAMBDA], problems, consecutive)


def read_ground_truth(np, path: Path):
    """The square ground-truth image as a boolean matrix (row i revisits column j), or None."""
    try:
        from PIL import Image

        with Image.open(path) as img:
            return np.asarray(img.convert("L")) > 0
    except Exception as err:  # noqa: BLE001
        print(f"peers.py: ground truth {path} unreadable ({err}); no argmax check", file=sys.stderr)
        return None


def make_real_cell(np, binary: Path, datasets: Path, out: Path) -> dict:
    """rtabmap-corridor in hog:64x48: query frame i against its map, frames 0..=i-W-1, exactly
    the problem `loops` solves for frame i (unit-norm columns, D = [A I])."""
    source = datasets / REAL_DATASET
    label = f"{REAL_DATASET} {REAL_DESCRIPTOR}"
    if not source.is_dir():
        return _cell(label, "real", None, "—", REAL_LAMBDAS, {}, None,
                     note=f"{source} not found; real cell skipped")
    folder = out / f"real_{REAL_DATASET}"
    folder.mkdir(parents=True, exist_ok=True)
    x_path = folder / "X.npy"
    # The image files in natural order, without the ground-truth image that sits beside them.
    images = sorted((p for p in source.iterdir() if p.suffix.lower() in (".jpg", ".jpeg", ".png")),
                    key=lambda p: [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p.name)])
    cmd = [str(binary), "describe", *map(str, images), "--descriptor", REAL_DESCRIPTOR, "--out", str(x_path)]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=L1PLACE_TIMEOUT)
        failure = (proc.stderr.strip() or f"exit code {proc.returncode}") if proc.returncode != 0 else None
    except subprocess.TimeoutExpired:
        failure = f"no answer within {L1PLACE_TIMEOUT:g} s"
    if failure is not None or not images:
        return _cell(label, "real", None, "—", REAL_LAMBDAS, {}, None,
                     note=f"`l1place describe` of {source} failed: {failure or 'no images'}; real cell skipped")
    frames = np.load(x_path).astype(np.float64)  # rows = frames
    x = frames.T / np.linalg.norm(frames.T, axis=0)  # one unit-norm column per frame
    n, count = x.shape
    gt = read_ground_truth(np, source / "ground_truth.bmp")
    problems = {kind: [] for kind in KINDS}
    sizes = []
    for kind, indices in REAL_FRAMES.items():
        for i in indices:
            if i >= count or i - REAL_WINDOW < 1:
                continue
            m = i - REAL_WINDOW
            a = np.asfortranarray(x[:, :m])
            truth = None
            if gt is not None and gt.shape[0] > i:
                truth = {int(j) for j in np.flatnonzero(gt[i, :m])}
                if kind == "new_place" and truth:
                    print(f"peers.py: note: real new-place frame {i} has ground-truth matches {sorted(truth)}",
                          file=sys.stderr)
            problems[kind].append({"dict": _save(np, folder / f"A_frame{i}.npy", a), "a": a, "b": x[:, i].copy(),
                                   "truth": truth if kind == "revisit" else None, "label": f"frame {i}"})
            sizes.append(m)
    consecutive = float(np.mean(np.sum(x[:, 1:] * x[:, :-1], axis=0)))
    m_label = f"{min(sizes)}–{max(sizes)}" if sizes else "—"
    return _cell(label, "real", n, m_label, REAL_LAMBDAS, problems, consecutive)


def objective(np, a, b, x, e, lam):
    r = a @ x + e - b
    return lam * (np.abs(x).sum() + np.abs(e).sum()) + 0.5 * float(r @ r)


# --------------------------------------------------------------------------------------------
# Peer worker (separate process, so a slow peer can be stopped).
# --------------------------------------------------------------------------------------------


def _peer_solver(np, peer):
    """solve(d, b, lam) → (alpha over D = [A I], iterations or None) for one peer."""
    if peer == "spams":
        import spams

        def solve(d, b, lam):
            n = d.shape[0]
            x = np.asfortranarray(b.reshape(n, 1), dtype=np.float64)
            alpha = spams.lasso(X=x, D=d, lambda1=lam, mode=2, numThreads=1)
            return np.asarray(alpha.todense()).ravel(), None
    elif peer == "sklearn":
        from sklearn.linear_model import lars_path

        def solve(d, b, lam):
            _, _, coefs, n_iter = lars_path(d, b, alpha_min=lam / d.shape[0], method="lasso",
                                            max_iter=SKLEARN_MAX_ITER, return_n_iter=True)
            return coefs[:, -1].copy(), int(n_iter)
    else:
        module = __import__(peer)
        estimators = {}

        def solve(d, b, lam):
            alpha = lam / d.shape[0]
            est = estimators.get(alpha)
            if est is None:
                tol = (CELER_TOL_REL if peer == "celer" else SKGLM_TOL_REL) * alpha
                est = module.Lasso(alpha=alpha, fit_intercept=False, tol=tol, max_iter=CD_MAX_ITER,
                                   max_epochs=CD_MAX_EPOCHS)
                estimators[alpha] = est
            est.fit(d, b)
            n_iter = getattr(est, "n_iter_", None)
            return est.coef_.copy(), None if n_iter is None else int(np.max(n_iter))
    return solve


def worker_main(conn, peer):
    for var in THREAD_VARS:
        os.environ[var] = "1"
    import warnings

    import numpy as np
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    try:
        solve = _peer_solver(np, peer)
        # A tiny untimed solve first: numba-compiled peers (skglm) compile here, not in a timing.
        rng = np.random.default_rng(0)
        tiny = np.asfortranarray(np.hstack([rng.standard_normal((8, 20)), np.eye(8)]))
        solve(tiny, rng.standard_normal(8), 0.05)
    except Exception as err:  # noqa: BLE001
        conn.send(f"error: {type(err).__name__}: {err}")
        return
    conn.send("ready")
    loaded_path, d = None, None
    while True:
        task = conn.recv()
        if task is None:
            return
        dict_path, lam, b, repeat = task
        if dict_path != loaded_path:
            a = np.asfortranarray(np.load(dict_path), dtype=np.float64)
            d = np.asfortranarray(np.hstack([a, np.eye(a.shape[0])]))
            loaded_path = dict_path
        b = np.ascontiguousarray(b, dtype=np.float64)
        times = []
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for _ in range(repeat):
                t0 = time.perf_counter()
                alpha, n_iter = solve(d, b, lam)
                times.append(time.perf_counter() - t0)
        names = sorted({w.category.__name__ for w in caught})
        conn.send((times, alpha, n_iter, names))


class Peer:
    """One peer solver in its own spawned process."""

    def __init__(self, ctx, name):
        self.ctx, self.name = ctx, name
        self.proc = None
        self.conn = None

    def start(self, timeout=300.0):
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=worker_main, args=(child, self.name), daemon=True)
        self.proc.start()
        child.close()
        self.conn = parent
        if not parent.poll(timeout):
            self.stop()
            raise RuntimeError(f"{self.name} worker did not start within {timeout:g} s")
        try:
            msg = parent.recv()
        except EOFError:
            self.stop()
            raise RuntimeError(f"{self.name} worker died while starting")
        if msg != "ready":
            self.stop()
            raise RuntimeError(f"{self.name} worker: {msg}")

    def run(self, dict_path, lam, b, repeat, timeout):
        """(times, alpha, n_iter, warnings), or None when the call did not finish in `timeout`."""
        if self.proc is None:
            self.start()
        try:
            self.conn.send((dict_path, lam, b, repeat))
            if self.conn.poll(timeout):
                return self.conn.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError, OSError):
            self.stop()
            raise RuntimeError(f"{self.name} worker died")
        self.stop()
        return None

    def stop(self):
        if self.proc is not None:
            try:
                self.conn.send(None)
            except (OSError, ValueError):
                pass
            self.proc.join(1.0)
            if self.proc.is_alive():
                self.proc.terminate()
                self.proc.join(5.0)
            if self.proc.is_alive():
                self.proc.kill()
                self.proc.join()
        self.proc = None
        self.conn = None


def repeats_for(seconds, budget, count):
    """How many timed repeats fit in `budget` seconds for `count` observations; at least 3 for
    solves under a second, so every median is over more than one run."""
    if seconds <= 0:
        return MAX_REPEAT
    least = 3 if seconds < 1.0 else 1
    return max(least, min(MAX_REPEAT, int(budget / (max(count, 1) * seconds))))


def run_peer(peer: Peer, problems, lam, budget):
    """Solves each problem: one untimed warm-up solve (which also picks K), then K timed ones."""
    per_obs = []
    for i, p in enumerate(problems):
        first = peer.run(p["dict"], lam, p["b"], 1, PEER_TIMEOUT)
        if first is None:
            return {"dnf": True, "obs_done": i, "per_obs": per_obs}
        k = repeats_for(first[0][0], budget, len(problems))
        timed = peer.run(p["dict"], lam, p["b"], k, PEER_TIMEOUT * k + 30)
        if timed is None:
            return {"dnf": True, "obs_done": i, "per_obs": per_obs}
        times, alpha, n_iter, warned = timed
        per_obs.append({"median_seconds": statistics.median(times), "repeat": len(times),
                        "alpha": alpha, "n_iter": n_iter, "warnings": warned})
    return {"dnf": False, "per_obs": per_obs}


# --------------------------------------------------------------------------------------------
# l1place.
# --------------------------------------------------------------------------------------------


def run_l1place(binary, dict_path, obs_path, lam, repeat):
    cmd = [str(binary), "solve", "--dict", dict_path, "--obs", obs_path, "--lambda", repr(lam),
           "--repeat", str(repeat), "--json"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=L1PLACE_TIMEOUT)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"`{' '.join(cmd)}` did not finish within {L1PLACE_TIMEOUT:g} s")
    if proc.returncode != 0:
        raise RuntimeError(f"`{' '.join(cmd)}` failed: {proc.stderr.strip() or f'exit code {proc.returncode}'}")
    return json.loads(proc.stdout)


def l1place_problems(np, binary, problems, lam, budget, folder: Path, prefix: str):
    """Per problem: the l1place result with its median time and that run's `product_seconds`.
    Problems sharing a dictionary go to one process; a first run with one repeat is the warm-up
    (and picks K), the reported times come from a second run with K repeats."""
    groups = {}
    for i, p in enumerate(problems):
        groups.setdefault(p["dict"], []).append(i)
    results = [None] * len(problems)
    k_used = []
    for g, (dict_path, indices) in enumerate(groups.items()):
        obs_path = folder / f"{prefix}_{g}.npy"
        np.save(obs_path, np.stack([problems[i]["b"] for i in indices], axis=1))
        probe = run_l1place(binary, dict_path, str(obs_path), lam, 1)
        t = statistics.median(r["results"][0]["median_seconds"] for r in probe["reports"])
        k = repeats_for(t, budget, len(problems))
        report = run_l1place(binary, dict_path, str(obs_path), lam, k)
        k_used.append(k)
        for i, rep in zip(indices, report["reports"]):
            res = rep["results"][0]
            results[i] = {
                "median_seconds": res["median_seconds"],
                "steps": res["steps"],
                "active": res["active"],
                "status": res["status"],
                "kkt_violation": res["kkt_violation"],
                "objective_reported": res["objective"],
                "x": np.asarray(res["x"]),
                "e": np.asarray(res["e"]),
                "product_seconds": report.get("product_seconds"),
            }
    return results, k_used


def numpy_gemv_seconds(np, a):
    """Median time of one Aᵀv with numpy (single-threaded BLAS)."""
    at = np.ascontiguousarray(a.T)  # m×n row-major: Aᵀv is one gemv
    v = np.random.default_rng(0).standard_normal(a.shape[0])
    out = np.empty(a.shape[1])
    np.dot(at, v, out=out)
    reps = 1
    while True:  # size a batch to ≥ 2 ms
        t0 = time.perf_counter()
        for _ in range(reps):
            np.dot(at, v, out=out)
        dt = time.perf_counter() - t0
        if dt >= 2e-3:
            break
        reps *= 2
    samples = []
    for _ in range(15):
        t0 = time.perf_counter()
        for _ in range(reps):
            np.dot(at, v, out=out)
        samples.append((time.perf_counter() - t0) / reps)
    return statistics.median(samples)


# --------------------------------------------------------------------------------------------
# Machine and library facts.
# --------------------------------------------------------------------------------------------


def _version(package):
    try:
        from importlib.metadata import version

        return version(package)
    except Exception:  # noqa: BLE001
        return None


def machine_info(np, binary):
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    versions = {"python": platform.python_version(), "numpy": np.__version__}
    for package in PEER_PACKAGE.values():
        versions[package] = _version(package)
    try:
        versions["l1place"] = subprocess.run([str(binary), "--version"], capture_output=True,
                                             text=True).stdout.strip()
    except OSError:
        versions["l1place"] = None
    try:
        versions["l1place_git"] = subprocess.run(
            ["git", "-C", str(ROOT), "describe", "--always", "--dirty"], capture_output=True,
            text=True).stdout.strip()
    except OSError:
        versions["l1place_git"] = None
    return {
        "nproc": os.cpu_count(),
        "cpu": cpu,
        "date": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "versions": versions,
        "loadavg_at_start": _loadavg(),
        "env": {k: os.environ.get(k) for k in (*THREAD_VARS, "OPENBLAS_CORETYPE", "OPENBLAS_L2_SIZE")},
    }


def _loadavg():
    try:
        return Path("/proc/loadavg").read_text().split()[:3]
    except OSError:
        return None


def blas_info(available):
    """BLAS/OpenMP libraries loaded once numpy and the available peers are imported."""
    from threadpoolctl import threadpool_info

    for name in available:
        __import__(PEER_MODULE[name])
    keep = ("user_api", "internal_api", "prefix", "version", "architecture", "num_threads",
            "threading_layer", "filepath")
    return [{k: lib.get(k) for k in keep} for lib in threadpool_info()]


def available_peers(args):
    """(names of peers to run, note per peer that will not run)."""
    chosen, notes = [], {}
    for name in PEERS:
        if getattr(args, f"no_{name}"):
            notes[name] = f"{PEER_LABEL[name]} skipped (--no-{name})"
            continue
        try:
            __import__(PEER_MODULE[name])
        except Exception as err:  # noqa: BLE001
            notes[name] = (f"{PEER_LABEL[name]} missing ({PEER_PACKAGE[name]} did not install or import: "
                           f"{type(err).__name__}: {err})")
            print("peers.py: " + notes[name], file=sys.stderr)
            continue
        chosen.append(name)
    return chosen, notes


# --------------------------------------------------------------------------------------------
# One row: a cell, a λ and a kind.
# --------------------------------------------------------------------------------------------


def _median_or_none(values):
    values = [v for v in values if v is not None]
    return statistics.median(values) if values else None


def run_row(np, args, cell, lam, kind, peers, skipped, budget, folder):
    problems = cell["problems"][kind]
    t0 = time.perf_counter()
    row = {"cell": cell["label"], "group": cell["group"], "n": cell["n"], "m": cell["m"], "lambda": lam,
           "kind": kind, "observations": [p["label"] for p in problems],
           "dictionary_columns": [int(p["a"].shape[1]) for p in problems]}
    try:
        prefix = "".join(c if c.isalnum() else "_" for c in f"{cell['label']}_{lam:g}_{kind}")
        l1, k = l1place_problems(np, args.binary, problems, lam, budget, folder, prefix)
        row["l1place"] = {"repeat": k}
    except (RuntimeError, json.JSONDecodeError, KeyError) as err:
        l1 = None
        row["l1place"] = {"error": str(err)}
        print(f"peers.py: {err}", file=sys.stderr)
    peer_runs = {}
    for name, peer in peers.items():
        try:
            peer_runs[name] = run_peer(peer, problems, lam, budget)
        except RuntimeError as err:
            peer_runs[name] = {"dnf": True, "error": str(err), "per_obs": []}
        if peer_runs[name]["dnf"]:
            peer.stop()

    # Objectives, all computed here from the returned coefficients.
    objs, argmax = {}, {}
    if l1 is not None:
        objs["l1place"] = [objective(np, p["a"], p["b"], s["x"], s["e"], lam) for p, s in zip(problems, l1)]
        argmax["l1place"] = [int(np.argmax(np.abs(s["x"]))) if np.any(s["x"]) else None for s in l1]
    for name, pr in peer_runs.items():
        objs[name] = [objective(np, p["a"], p["b"], r["alpha"][:p["a"].shape[1]], r["alpha"][p["a"].shape[1]:], lam)
                      for p, r in zip(problems, pr["per_obs"])]
        argmax[name] = [int(np.argmax(np.abs(r["alpha"][:p["a"].shape[1]]))) if np.any(r["alpha"][:p["a"].shape[1]])
                        else None for p, r in zip(problems, pr["per_obs"])]
    # Relative gap of each solver to the best objective of all, worst over observations.
    # Only observations solved by two or more solvers count; one solver alone agrees with nothing.
    gaps = {}
    for i in range(len(problems)):
        vals = {s: objs[s][i] for s in objs if i < len(objs[s])}
        if len(vals) < 2:
            continue
        best = min(vals.values())
        for s, val in vals.items():
            gaps[s] = max(gaps.get(s, 0.0), (val - best) / abs(best))
    worst = max(gaps.values()) if gaps else None
    row.update({
        "objectives": objs,
        "rel_objective_gap_to_best": gaps,
        "worst_rel_objective_diff": worst,
        "worst_rel_objective_diff_solver": max(gaps, key=gaps.get) if worst is not None else None,
        "objectives_agree": None if worst is None else bool(worst <= AGREE),
        "argmax": argmax,
        "truth": [sorted(p["truth"]) if p["truth"] is not None else None for p in problems],
    })
    if kind == "revisit" and problems and all(p["truth"] is not None for p in problems):
        row["truth_argmax"] = {s: sum(1 for j, p in zip(am, problems) if j in p["truth"])
                               for s, am in argmax.items() if len(am) == len(problems)}

    if l1 is not None:
        l1_med = statistics.median(s["median_seconds"] for s in l1)
        products = [s["median_seconds"] / s["product_seconds"] for s in l1 if s.get("product_seconds")]
        gemv = [numpy_gemv_seconds(np, p["a"]) for p in problems[:1]]
        row["l1place"].update({
            "seconds": l1_med,
            "steps": statistics.median(s["steps"] for s in l1),
            "active": statistics.median(s["active"] for s in l1),
            "status": sorted({s["status"] for s in l1}),
            "max_kkt_violation": max(s["kkt_violation"] for s in l1),
            "per_obs_seconds": [s["median_seconds"] for s in l1],
            "per_obs_steps": [s["steps"] for s in l1],
            "per_obs_product_seconds": [s["product_seconds"] for s in l1],
            "max_reported_vs_numpy_objective": max(
                abs(s["objective_reported"] - o) / abs(o) for s, o in zip(l1, objs["l1place"])),
        })
        row["products"] = {
            "l1place_in_products": statistics.median(products) if products else None,
            "product_seconds": _median_or_none(s["product_seconds"] for s in l1),
            "numpy_gemv_seconds_first_dictionary": gemv[0] if gemv else None,
            "floor_seconds": statistics.median((s["steps"] + 1) * (s["product_seconds"] or 0) for s in l1)
            if products else None,
        }
    for name in PEERS:
        pr = peer_runs.get(name)
        if pr is None:
            row[name] = {"skipped": True, "note": skipped.get(name, "not run")}
            continue
        entry = {"dnf": pr["dnf"], "per_obs_seconds": [r["median_seconds"] for r in pr["per_obs"]],
                 "repeat": [r["repeat"] for r in pr["per_obs"]], "n_iter": [r["n_iter"] for r in pr["per_obs"]],
                 "warnings": sorted({w for r in pr["per_obs"] for w in r["warnings"]})}
        if pr.get("error"):
            entry["error"] = pr["error"]
        entry["seconds"] = None if pr["dnf"] else statistics.median(entry["per_obs_seconds"])
        if pr["dnf"]:
            entry["note"] = pr.get("error") or f"did not finish within {PEER_TIMEOUT:g} s"
        row[name] = entry
    finished = {name: row[name]["seconds"] for name in PEERS if row[name].get("seconds") is not None}
    # The fastest peer is the fastest whose objectives agree with the best (an answer that is
    # off by more than AGREE does not set the pace); only when none agrees, the fastest of all.
    agreeing = {name: t for name, t in finished.items() if gaps.get(name, math.inf) <= AGREE}
    pool = agreeing or finished
    row["fastest_peer"] = min(pool, key=pool.get) if pool else None
    faster = [name for name in finished if name not in pool and finished[name] < finished[row["fastest_peer"]]]
    row["faster_but_disagreeing"] = faster
    row["fastest_peer_seconds"] = finished.get(row["fastest_peer"])
    l1_seconds = row["l1place"].get("seconds")
    row["ratios"] = {name: l1_seconds / s for name, s in finished.items()} if l1_seconds else {}
    row["ratio_fastest"] = (l1_seconds / row["fastest_peer_seconds"]
                            if l1_seconds and row["fastest_peer_seconds"] else None)
    print(f"peers.py: {cell['label']} λ={lam:g} {kind}: l1place {fmt_ms(l1_seconds)} ms"
          + (f" ({row['l1place']['steps']:g} steps)" if l1 is not None else "")
          + "".join(f", {PEER_LABEL[p]} {fmt_ms(row[p].get('seconds'))} ms" for p in PEERS if not row[p].get("skipped"))
          + (f", worst rel obj diff {worst:.1e}" if worst is not None else "")
          + f" [{time.perf_counter() - t0:.1f} s]", file=sys.stderr, flush=True)
    return row


# --------------------------------------------------------------------------------------------
# Main.
# --------------------------------------------------------------------------------------------


def fmt_ms(s):
    if s is None:
        return "—"
    ms = s * 1e3
    return f"{ms:.3g}" if ms < 100 else f"{ms:.0f}"


def fmt_ratio(r):
    if r is None:
        return "—"
    if r < 0.1:
        return f"{r:.2g}"
    return f"{r:.2f}" if r < 10 else f"{r:.0f}"


def fmt_count(c):
    return "—" if c is None else (f"{c:.1f}" if c < 100 else f"{c:,.0f}")


def parse_cells(spec, quick):
    """The cells to run: synthetic (n, m) pairs plus the named cells "100k" and "real".
    Without --cells: the grid (quick or full) plus 100k and real (full only)."""
    if spec is None:
        return (QUICK_CELLS, []) if quick else (FULL_CELLS, ["100k", "real"])
    grid, named = [], []
    for token in (t.strip().lower() for t in spec.split(",") if t.strip()):
        if token in ("100k", "real"):
            named.append(token)
        elif token == "quick":
            grid += QUICK_CELLS
        elif token == "full":
            grid += FULL_CELLS
        else:
            try:
                n, m = (int(v) for v in token.split("x"))
                if n < 1 or m < 1:
                    raise ValueError
            except ValueError:
                sys.exit(f"peers.py: --cells: {token!r} is not NxM, quick, full, 100k or real")
            grid.append((n, m))
    return grid, named


def main():
    global PEER_TIMEOUT
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true",
                    help="n ∈ {48, 256}, m ∈ {500, 2000} (no 100k or real cell unless --cells names them), "
                         "shorter budgets")
    ap.add_argument("--out", type=Path, default=HERE / "out", help="output folder (default benches/out)")
    ap.add_argument("--binary", type=Path, default=ROOT / "target" / "release" / "l1place",
                    help="l1place binary (default target/release/l1place; build it with cargo build --release)")
    ap.add_argument("--cells",
                    help="comma-separated cells instead of the default set: NxM (synthetic), quick, full "
                         "(the synthetic grids), 100k (48×100000), real (rtabmap-corridor hog:64x48); "
                         "e.g. --cells real,100k")
    ap.add_argument("--datasets", type=Path,
                    default=Path(os.environ.get("L1PLACE_DATASETS", ROOT.parent / "shared" / "datasets")),
                    help="folder holding rtabmap-corridor (default $L1PLACE_DATASETS, else ../shared/datasets)")
    ap.add_argument("--peer-timeout", type=float, default=PEER_TIMEOUT,
                    help=f"seconds one peer solve may take before it is recorded as not finished "
                         f"(default {PEER_TIMEOUT:.0f})")
    ap.add_argument("--real", nargs=2, type=Path, metavar=("SUMMER.npy", "WINTER.npy"),
                    help="add a cell of real descriptors: A = the first file's frames, revisits = "
                         "frames of the second (e.g. Nordland summer/winter from `l1place describe`)")
    for name in PEERS:
        ap.add_argument(f"--no-{name}", action="store_true", help=f"skip {PEER_LABEL[name]}")
    args = ap.parse_args()
    PEER_TIMEOUT = args.peer_timeout

    import multiprocessing as mp

    import numpy as np
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)

    if not args.binary.exists():
        sys.exit(f"peers.py: {args.binary} not found; run `cargo build --release` in {ROOT}")
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)

    chosen, skipped = available_peers(args)
    info = machine_info(np, args.binary)
    info["blas"] = blas_info(chosen)
    grid, named = parse_cells(args.cells, args.quick)
    budget = 1.0 if args.quick else 6.0  # seconds of timed repeats per solver, cell, λ and kind
    ctx = mp.get_context("spawn")
    rows, cell_notes = [], []
    started = time.perf_counter()
    makers = [lambda n=n, m=m: make_synthetic_cell(np, n, m, out) for n, m in grid]
    if "100k" in named:
        makers.append(lambda: make_synthetic_cell(np, *BIG_CELL, out, group="100k"))
    if "real" in named:
        makers.append(lambda: make_real_cell(np, args.binary, args.datasets.resolve(), out))
    if args.real:
        makers.append(lambda: make_pair_cell(np, *args.real, out))
    # One worker per peer for the whole run (started on first use, restarted after a time-out):
    # starting one costs seconds (imports, skglm's numba compilation).
    peers = {name: Peer(ctx, name) for name in chosen}
    folder = out / "obs"
    folder.mkdir(exist_ok=True)
    for make in makers:
        cell = make()
        if cell["note"]:
            cell_notes.append(f"{cell['label']}: {cell['note']}")
            print(f"peers.py: {cell_notes[-1]}", file=sys.stderr)
            continue
        for lam in cell["lambdas"]:
            for kind in KINDS:
                if cell["problems"].get(kind):
                    row = run_row(np, args, cell, lam, kind, peers, skipped, budget, folder)
                    row["consecutive_cosine"] = cell["consecutive_cosine"]
                    rows.append(row)
    for peer in peers.values():
        peer.stop()

    total = time.perf_counter() - started
    md = render(info, rows, skipped, cell_notes, total, args.quick)
    print(md)
    write_atomic(out / "peers.md", md)
    write_atomic(out / "peers.json", json.dumps(
        {"machine": info, "step": STEP, "noise": NOISE, "observations_per_kind": OBS_PER_KIND,
         "seed": SEED, "peer_timeout_seconds": PEER_TIMEOUT, "quick": args.quick, "total_seconds": total,
         "tolerances": {"celer_tol_rel_alpha": CELER_TOL_REL, "skglm_tol_rel_alpha": SKGLM_TOL_REL,
                        "sklearn_max_iter": SKLEARN_MAX_ITER, "agree": AGREE},
         "peer_notes": skipped, "cell_notes": cell_notes, "rows": rows}, indent=1, default=_json_default) + "\n")
    print(f"peers.py: wrote {out / 'peers.md'} and {out / 'peers.json'} in {total:.0f} s", file=sys.stderr)


def write_atomic(path: Path, text: str):
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _json_default(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    if isinstance(o, set):
        return sorted(o)
    raise TypeError(type(o))


def render(info, rows, skipped, cell_notes, total, quick):
    v = info["versions"]
    blas = "; ".join(
        f"{lib['internal_api']} {lib['version']} ({lib['prefix']}, {lib.get('architecture') or '-'}, "
        f"{lib['num_threads']} thread{'s' if lib['num_threads'] != 1 else ''}, "
        f"{Path(lib['filepath']).parent.parent.name if lib['filepath'] else '?'})"
        for lib in info["blas"])
    env = ", ".join(f"{k}={'(unset)' if val is None else val}" for k, val in info["env"].items())
    peer_versions = ", ".join(f"{pkg} {v.get(pkg) or 'not installed'}" for pkg in PEER_PACKAGE.values())
    lines = [
        "# l1place vs SPAMS, scikit-learn, celer and skglm (lasso, D = [A I])",
        "",
        f"- machine: {info['cpu']}, nproc {info['nproc']}; {info['date']}{' (--quick)' if quick else ''}; "
        f"run took {total:.0f} s; load average at start {' '.join(info['loadavg_at_start'] or ['?'])}, "
        f"at end {' '.join(_loadavg() or ['?'])}",
        f"- versions: l1place {v.get('l1place') or '?'} ({v.get('l1place_git') or '?'}), python {v['python']}, "
        f"numpy {v['numpy']}, {peer_versions}",
        f"- BLAS (threadpoolctl): {blas}",
        f"- environment: {env}",
        f"- everything single-threaded; times are medians over the observations of a row ({OBS_PER_KIND} per "
        "kind) of the per-observation median over K repeats, after one untimed warm-up solve; ms",
        "- Aᵀv = l1place's time in units of one dense product Aᵀv (`product_seconds` of the same "
        "`l1place solve` run, its own median)",
        f"- fastest = the fastest peer that finished with objectives within {AGREE:g} of the best (the fastest "
        "of all when none did); l1place/fastest below 1: l1place faster",
        f"- objectives are recomputed in numpy from each solver's coefficients, λ‖α‖₁ + ½‖Dα − b‖²; agree = "
        f"every solver within {AGREE:g} relative of the best; truth argmax = revisits whose argmax |x_j| is "
        "a true match (synthetic: the planted column; real: a ground-truth match), per solver "
        "(l1place/SPAMS/sklearn/celer/skglm)",
        f"- celer and skglm: fit_intercept=False, tol = {CELER_TOL_REL:g}·α and {SKGLM_TOL_REL:g}·α "
        f"(α = λ/n); lars_path: max_iter={SKLEARN_MAX_ITER}",
        f"- real cell: {REAL_DATASET} in {REAL_DESCRIPTOR}, query frame i (0-based) against its map, frames "
        f"0..i−{REAL_WINDOW + 1} (as `loops` with window {REAL_WINDOW}); revisits {list(REAL_FRAMES['revisit'])}, "
        f"new places {list(REAL_FRAMES['new_place'])}; m is the range of map sizes",
    ]
    lines += [f"- {note}" for note in skipped.values()]
    lines += [f"- {note}" for note in cell_notes]
    lines += [
        "",
        "| cell | n | m | λ | kind | l1place steps | l1place ms | l1place in Aᵀv | SPAMS ms | sklearn ms "
        "| celer ms | skglm ms | fastest | l1place/fastest | objectives agree (worst rel diff) | truth argmax |",
        "|---|---:|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---|---:|---|---|",
    ]
    notes = []
    for r in rows:
        def peer_ms(name):
            p = r[name]
            if p.get("skipped"):
                return "missing" if "missing" in p["note"] else "skipped"
            if p["dnf"]:
                return "failed" if p.get("error") else f"> {PEER_TIMEOUT:g} s"
            return fmt_ms(p["seconds"])

        l1 = r["l1place"]
        if "truth_argmax" in r:
            count = len(r["observations"])
            truth = "/".join(str(r["truth_argmax"].get(s, "—")) for s in ("l1place", *PEERS)) + f" of {count}"
        else:
            truth = "—"
        worst = r["worst_rel_objective_diff"]
        if worst is None:
            agree = "—"
        else:
            agree = f"{'yes' if r['objectives_agree'] else 'no'} ({worst:.1e}"
            if worst > 1e-12:
                agree += f" {PEER_LABEL[r['worst_rel_objective_diff_solver']]}"
                if r["worst_rel_objective_diff_solver"] != "l1place" and "l1place" in r["rel_objective_gap_to_best"]:
                    agree += f"; l1place {r['rel_objective_gap_to_best']['l1place']:.0e}"
            agree += ")"
        products = (r.get("products") or {}).get("l1place_in_products")
        steps, ms = (f"{l1['steps']:g}", fmt_ms(l1["seconds"])) if "steps" in l1 else ("failed", "failed")
        cells = [r["cell"], r["n"], r["m"], f"{r['lambda']:g}", r["kind"], steps, ms,
                 fmt_count(products), *(peer_ms(p) for p in PEERS),
                 PEER_LABEL.get(r["fastest_peer"], "—"), fmt_ratio(r["ratio_fastest"]), agree, truth]
        lines.append("| " + " | ".join(str(c) for c in cells) + " |")
        notes += row_notes(r)
    lines += ["", f"Targets (issue 9): l1place ≤ {TARGET_SYNTHETIC}× the fastest peer in every synthetic cell, "
              f"≤ {TARGET_REAL}× on the real HOG cell; 100k × 48: a new place ≤ "
              f"{TARGET_BIG_PRODUCTS['new_place']:g} Aᵀv products, a revisit ≤ {TARGET_BIG_PRODUCTS['revisit']:g}; "
              f"all objectives within {AGREE:g}. Rows missing a target or with a warning:"]
    lines += notes or ["- none"]
    return "\n".join(lines) + "\n"


def row_notes(r):
    """The targets a row misses and anything else worth a line under the table."""
    misses = []
    l1 = r["l1place"]
    if "error" in l1:
        misses.append(f"l1place failed: {l1['error']}")
    else:
        if any(s != "solved" for s in l1["status"]):
            misses.append(f"l1place status {', '.join(l1['status'])}")
        target = TARGET_REAL if r["group"] == "real" else TARGET_SYNTHETIC
        if r["group"] in ("synthetic", "100k", "real") and r["ratio_fastest"] is not None and r["ratio_fastest"] > target:
            misses.append(f"l1place/fastest ({PEER_LABEL[r['fastest_peer']]}) {r['ratio_fastest']:.2f} > {target:g}")
        products = (r.get("products") or {}).get("l1place_in_products")
        if r["group"] == "100k" and products is not None and products > TARGET_BIG_PRODUCTS[r["kind"]]:
            misses.append(f"l1place {products:.1f} Aᵀv products > {TARGET_BIG_PRODUCTS[r['kind']]:g}")
    for name in PEERS:
        p = r[name]
        if p.get("skipped"):
            continue
        if p["dnf"]:
            misses.append(f"{PEER_LABEL[name]}: {p['note']}")
        if p.get("warnings"):
            misses.append(f"{PEER_LABEL[name]} warned: {', '.join(p['warnings'])}")
    if r.get("faster_but_disagreeing"):
        misses.append("faster but not counted as fastest, objectives off by more than "
                      f"{AGREE:g}: {', '.join(PEER_LABEL[p] for p in r['faster_but_disagreeing'])}")
    if max((i or 0) for i in r["sklearn"].get("n_iter", [0]) or [0]) >= SKLEARN_MAX_ITER:
        misses.append(f"sklearn reached max_iter={SKLEARN_MAX_ITER} before alpha_min")
    if r["objectives_agree"] is False:
        misses.append(f"objectives differ by {r['worst_rel_objective_diff']:.1e} "
                      f"({PEER_LABEL[r['worst_rel_objective_diff_solver']]} is furthest from the best"
                      + (f"; l1place {r['rel_objective_gap_to_best']['l1place']:.1e}"
                         if "l1place" in r["rel_objective_gap_to_best"] else "") + ")")
    if not misses:
        return []
    return [f"- {r['cell']} λ={r['lambda']:g} {r['kind']}: " + "; ".join(misses)]


if __name__ == "__main__":
    bootstrap()
    main()
