#!/usr/bin/env python3
"""Side-by-side comparison of the l1place homotopy with SPAMS and scikit-learn.

    python3 benches/peers.py [--quick] [--out DIR]

On first run this creates benches/.venv and installs numpy, scikit-learn, threadpoolctl and
spams-bin there with pip (nothing is installed globally), then re-executes itself inside it.

For every cell (n, m) and observation kind ("revisit", "new_place") it solves, in one run,

    min_α  λ‖α‖₁ + ½‖Dα − b‖²,   D = [A I],   λ = 0.05

with
  * l1place   `l1place solve --dict A.npy --obs B.npy --lambda λ --repeat K --json`
              (the solver's own timer, I/O excluded; median over the K repeats per observation),
  * SPAMS     `spams.lasso(X=b, D=[A I], lambda1=λ, mode=2, numThreads=1)`
              (mode 2 is min ½‖x − Dα‖² + λ1‖α‖₁, so λ1 = λ),
  * sklearn   `sklearn.linear_model.lars_path(D, b, alpha_min=λ/n, method="lasso")`
              (objective (1/(2n))‖y − Xw‖² + α‖w‖₁, so α = λ/n has the same minimiser),

timing each peer call with time.perf_counter in a single-threaded worker process (so a peer
that needs more than PEER_TIMEOUT seconds for one solve can be stopped and recorded as "did not
finish"). All three solutions are checked against one objective computed here in numpy.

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
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
VENV = HERE / ".venv"
STAMP = VENV / ".peers-installed"
REQUIRED = ["numpy", "scikit-learn", "threadpoolctl"]
OPTIONAL = ["spams-bin"]

THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

LAMBDA = 0.05
STEP = 0.2  # random-walk step on the sphere: a_{t+1} = normalize(a_t + STEP·z/√n)
NOISE = 0.05  # revisit noise: b = normalize(a_j + NOISE·u), ‖u‖ = 1
OBS_PER_KIND = 5
SEED = 2014
PEER_TIMEOUT = 30.0  # seconds for one peer solve before it is recorded as "did not finish"
FULL_CELLS = [(n, m) for n in (48, 256, 960) for m in (500, 2000, 8000)]
QUICK_CELLS = [(n, m) for n in (48, 256) for m in (500, 2000)]
KINDS = ("revisit", "new_place")
MAX_REPEAT = 21
# lars_path is called with its default max_iter (500); a path that needs more iterations ends
# before α_min, which the table flags (the paths here take at most ~200).
SKLEARN_DEFAULT_MAX_ITER = 500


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
    """Creates benches/.venv if needed and re-executes this script inside it."""
    for var in THREAD_VARS:
        os.environ[var] = "1"
    if _in_venv():
        return
    python = VENV / "bin" / "python"
    if not python.exists():
        print(f"peers.py: creating {VENV}", file=sys.stderr, flush=True)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    if not STAMP.exists():
        if not _pip(python, REQUIRED):
            sys.exit("peers.py: could not install " + ", ".join(REQUIRED) + " into " + str(VENV))
        optional_ok = {pkg: _pip(python, [pkg]) for pkg in OPTIONAL}
        STAMP.write_text(json.dumps(optional_ok) + "\n")
    os.execv(str(python), [str(python), str(Path(__file__).resolve()), *sys.argv[1:]])


# --------------------------------------------------------------------------------------------
# Problems.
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


def make_cell(np, n, m, out: Path) -> dict:
    """Writes A, the revisit and new-place observations of one cell; returns their paths."""
    rng = np.random.default_rng([SEED, n, m])
    a = sphere_walk(np, rng, n, m)
    planted = np.sort(rng.choice(np.arange(m // 10, m - m // 10), OBS_PER_KIND, replace=False))
    revisit = np.empty((n, OBS_PER_KIND))
    for i, j in enumerate(planted):
        b = a[:, j] + NOISE * unit(np, rng, n)
        revisit[:, i] = b / np.linalg.norm(b)
    new_place = np.stack([unit(np, rng, n) for _ in range(OBS_PER_KIND)], axis=1)
    cell = out / f"n{n}_m{m}"
    cell.mkdir(parents=True, exist_ok=True)
    paths = {"dict": cell / "A.npy", "revisit": cell / "revisit.npy", "new_place": cell / "new_place.npy"}
    np.save(paths["dict"], np.ascontiguousarray(a))
    np.save(paths["revisit"], revisit)
    np.save(paths["new_place"], new_place)
    np.save(cell / "planted.npy", planted)
    consecutive = float(np.mean(np.sum(a[:, 1:] * a[:, :-1], axis=0)))
    return {
        "n": n,
        "m": m,
        "paths": {k: str(v) for k, v in paths.items()},
        "planted": [int(j) for j in planted],
        "consecutive_cosine": consecutive,
        "a": a,
        "obs": {"revisit": revisit, "new_place": new_place},
    }


def make_real_cell(np, summer_npy: Path, winter_npy: Path, out: Path) -> dict:
    """A cell from real descriptors (`l1place describe`, one row per frame): A = every summer
    frame, the "revisit" observations = winter frames at evenly spaced positions (their planted
    column is the same-numbered summer frame), "new place" = fresh random directions."""
    summer = np.load(summer_npy).T.astype(np.float64)
    winter = np.load(winter_npy).T.astype(np.float64)
    n, m = summer.shape
    a = summer / np.linalg.norm(summer, axis=0)
    rng = np.random.default_rng([SEED, n, m, 7])
    planted = np.linspace(m // 10, m - m // 10, OBS_PER_KIND).astype(int)
    revisit = winter[:, planted] / np.linalg.norm(winter[:, planted], axis=0)
    new_place = np.stack([unit(np, rng, n) for _ in range(OBS_PER_KIND)], axis=1)
    cell = out / f"real_n{n}_m{m}"
    cell.mkdir(parents=True, exist_ok=True)
    paths = {"dict": cell / "A.npy", "revisit": cell / "revisit.npy", "new_place": cell / "new_place.npy"}
    np.save(paths["dict"], np.ascontiguousarray(a))
    np.save(paths["revisit"], revisit)
    np.save(paths["new_place"], new_place)
    return {
        "n": n,
        "m": m,
        "paths": {k: str(v) for k, v in paths.items()},
        "planted": [int(j) for j in planted],
        "consecutive_cosine": float(np.mean(np.sum(a[:, 1:] * a[:, :-1], axis=0))),
        "a": a,
        "obs": {"revisit": revisit, "new_place": new_place},
    }


def objective(np, a, b, x, e, lam=LAMBDA):
    r = a @ x + e - b
    return lam * (np.abs(x).sum() + np.abs(e).sum()) + 0.5 * float(r @ r)


# --------------------------------------------------------------------------------------------
# Peer worker (separate process, so a slow peer can be stopped).
# --------------------------------------------------------------------------------------------


def worker_main(conn, dict_path, peer):
    for var in THREAD_VARS:
        os.environ[var] = "1"
    import numpy as np
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    a = np.asfortranarray(np.load(dict_path), dtype=np.float64)
    n, m = a.shape
    d = np.asfortranarray(np.hstack([a, np.eye(n)]))
    if peer == "spams":
        import spams

        def solve(b):
            x = np.asfortranarray(b.reshape(n, 1), dtype=np.float64)
            alpha = spams.lasso(X=x, D=d, lambda1=LAMBDA, mode=2, numThreads=1)
            return np.asarray(alpha.todense()).ravel(), None
    else:
        from sklearn.linear_model import lars_path

        def solve(b):
            _, _, coefs, n_iter = lars_path(
                d, b, alpha_min=LAMBDA / n, method="lasso", return_n_iter=True
            )
            return coefs[:, -1].copy(), int(n_iter)

    conn.send("ready")
    while True:
        task = conn.recv()
        if task is None:
            return
        b, repeat = task
        b = np.ascontiguousarray(b, dtype=np.float64)
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            alpha, n_iter = solve(b)
            times.append(time.perf_counter() - t0)
        conn.send((times, alpha, n_iter))


class Peer:
    """One peer solver in its own spawned process."""

    def __init__(self, ctx, dict_path, name):
        self.ctx, self.dict_path, self.name = ctx, dict_path, name
        self.proc = None
        self.conn = None

    def start(self, timeout=120.0):
        parent, child = self.ctx.Pipe()
        self.proc = self.ctx.Process(target=worker_main, args=(child, self.dict_path, self.name), daemon=True)
        self.proc.start()
        child.close()
        self.conn = parent
        if not parent.poll(timeout):
            self.stop()
            raise RuntimeError(f"{self.name} worker did not start")
        msg = parent.recv()
        assert msg == "ready", msg

    def run(self, b, repeat, timeout):
        """(times, alpha, n_iter), or None when the call did not finish within `timeout`."""
        if self.proc is None:
            self.start()
        try:
            self.conn.send((b, repeat))
            if self.conn.poll(timeout):
                return self.conn.recv()
        except (EOFError, BrokenPipeError, ConnectionResetError):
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


def repeats_for(seconds, budget):
    """How many timed repeats fit in `budget` seconds per observation kind (5 observations);
    at least 3 for solves under a second, so every median is over more than one run."""
    if seconds <= 0:
        return MAX_REPEAT
    least = 3 if seconds < 1.0 else 1
    return max(least, min(MAX_REPEAT, int(budget / (OBS_PER_KIND * seconds))))


def run_peer(np, peer: Peer, obs, budget):
    """Solves each observation column; one untimed-for-selection first solve picks the repeats."""
    per_obs = []
    for i in range(obs.shape[1]):
        b = obs[:, i]
        first = peer.run(b, 1, PEER_TIMEOUT)
        if first is None:
            return {"dnf": True, "obs_done": i, "per_obs": per_obs}
        times, alpha, n_iter = first
        k = repeats_for(times[0], budget)
        if k > 1:
            more = peer.run(b, k, PEER_TIMEOUT * k + 30)
            if more is None:
                return {"dnf": True, "obs_done": i, "per_obs": per_obs}
            times, alpha, n_iter = more
        per_obs.append({"median_seconds": statistics.median(times), "repeat": len(times),
                        "alpha": alpha, "n_iter": n_iter})
    return {"dnf": False, "per_obs": per_obs}


# --------------------------------------------------------------------------------------------
# l1place.
# --------------------------------------------------------------------------------------------


def run_l1place(binary, dict_path, obs_path, repeat, timeout):
    cmd = [str(binary), "solve", "--dict", dict_path, "--obs", obs_path, "--lambda", str(LAMBDA),
           "--repeat", str(repeat), "--json"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr.strip()}")
    return json.loads(proc.stdout)


def l1place_kind(binary, dict_path, obs_path, budget):
    probe = run_l1place(binary, dict_path, obs_path, 1, 600)
    t = statistics.median(r["results"][0]["median_seconds"] for r in probe["reports"])
    k = repeats_for(t, budget)
    # The probe doubles as the warm-up; with room for repeats, run again with K of them.
    report = probe if k == 1 else run_l1place(binary, dict_path, obs_path, k, 600)
    return report, k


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
    import sklearn

    versions["scikit-learn"] = sklearn.__version__
    try:
        from importlib.metadata import version

        versions["spams-bin"] = version("spams-bin")
    except Exception:  # noqa: BLE001
        versions["spams-bin"] = None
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


def blas_info(spams_ok):
    """BLAS/OpenMP libraries loaded once numpy, sklearn (and SPAMS) are imported."""
    from threadpoolctl import threadpool_info

    import sklearn.linear_model  # noqa: F401

    if spams_ok:
        import spams  # noqa: F401
    keep = ("user_api", "internal_api", "prefix", "version", "architecture", "num_threads",
            "threading_layer", "filepath")
    return [{k: lib.get(k) for k in keep} for lib in threadpool_info()]


# --------------------------------------------------------------------------------------------
# Main.
# --------------------------------------------------------------------------------------------


def fmt_ms(s):
    if s is None:
        return "—"
    ms = s * 1e3
    return f"{ms:.3g}" if ms < 100 else f"{ms:.0f}"


def fmt_ratio(r):
    return "—" if r is None else (f"{r:.2f}" if r < 10 else f"{r:.0f}")


def main():
    global PEER_TIMEOUT
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="n ∈ {48, 256}, m ∈ {500, 2000}, shorter budgets")
    ap.add_argument("--out", type=Path, default=HERE / "out", help="output folder (default benches/out)")
    ap.add_argument("--binary", type=Path, default=ROOT / "target" / "release" / "l1place",
                    help="l1place binary (default target/release/l1place; build it with cargo build --release)")
    ap.add_argument("--cells", help="comma-separated NxM cells instead of the default set, e.g. 960x8000")
    ap.add_argument("--peer-timeout", type=float, default=PEER_TIMEOUT,
                    help=f"seconds one SPAMS/sklearn solve may take before it is recorded as not finished "
                         f"(default {PEER_TIMEOUT:.0f})")
    ap.add_argument("--real", nargs=2, type=Path, metavar=("SUMMER.npy", "WINTER.npy"),
                    help="add a cell of real descriptors: A = the first file's frames, revisits = "
                         "frames of the second (e.g. Nordland summer/winter from `l1place describe`)")
    ap.add_argument("--no-spams", action="store_true", help="skip SPAMS")
    ap.add_argument("--no-sklearn", action="store_true", help="skip scikit-learn")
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

    spams_ok, spams_note = not args.no_spams, None
    if spams_ok:
        try:
            import spams  # noqa: F401
        except Exception as err:  # noqa: BLE001
            spams_ok, spams_note = False, f"SPAMS unavailable ({type(err).__name__}: {err}); skipped"
            print("peers.py: " + spams_note, file=sys.stderr)
    elif args.no_spams:
        spams_note = "SPAMS skipped (--no-spams)"

    info = machine_info(np, args.binary)
    info["blas"] = blas_info(spams_ok)
    cells = QUICK_CELLS if args.quick else FULL_CELLS
    if args.cells:
        cells = [tuple(int(v) for v in c.lower().split("x")) for c in args.cells.split(",")]
    budget = 1.0 if args.quick else 6.0  # seconds of timed repeats per solver, cell and kind
    ctx = mp.get_context("spawn")
    rows = []
    started = time.perf_counter()
    floor_source = None
    if args.real:
        cells = list(cells) + [("real", args.real)]
    for n, m in cells:
        cell = make_real_cell(np, *m, out) if n == "real" else make_cell(np, n, m, out)
        n, m = cell["n"], cell["m"]
        a = cell["a"]
        gemv = numpy_gemv_seconds(np, a)
        peers = {}
        if spams_ok:
            peers["spams"] = Peer(ctx, cell["paths"]["dict"], "spams")
        if not args.no_sklearn:
            peers["sklearn"] = Peer(ctx, cell["paths"]["dict"], "sklearn")
        for kind in KINDS:
            obs = cell["obs"][kind]
            t0 = time.perf_counter()
            report, k = l1place_kind(args.binary, cell["paths"]["dict"], cell["paths"][kind], budget)
            cli_floor = report.get("product_seconds")
            per_step = cli_floor if cli_floor is not None else gemv
            floor_source = "l1place" if cli_floor is not None else "numpy"
            l1 = []
            for rep in report["reports"]:
                res = rep["results"][0]
                l1.append({
                    "median_seconds": res["median_seconds"],
                    "steps": res["steps"],
                    "active": res["active"],
                    "status": res["status"],
                    "kkt_violation": res["kkt_violation"],
                    "objective_reported": res["objective"],
                    "argmax_x": res["argmax_x"],
                    "x": np.asarray(res["x"]),
                    "e": np.asarray(res["e"]),
                })
            peer_runs = {}
            for name, peer in peers.items():
                try:
                    peer_runs[name] = run_peer(np, peer, obs, budget)
                except RuntimeError as err:
                    peer_runs[name] = {"dnf": True, "error": str(err), "per_obs": []}
                if peer_runs[name]["dnf"]:
                    peer.stop()
            # Objectives, all computed here from the returned coefficients.
            objs = {"l1place": [objective(np, a, obs[:, i], s["x"], s["e"]) for i, s in enumerate(l1)]}
            argmax = {"l1place": [int(np.argmax(np.abs(s["x"]))) if np.any(s["x"]) else None for s in l1]}
            for name, pr in peer_runs.items():
                objs[name] = [objective(np, a, obs[:, i], r["alpha"][:m], r["alpha"][m:])
                              for i, r in enumerate(pr["per_obs"])]
                argmax[name] = [int(np.argmax(np.abs(r["alpha"][:m]))) if np.any(r["alpha"][:m]) else None
                                for r in pr["per_obs"]]
            # Relative gap of each solver to the best objective of the three, worst over observations.
            gaps = {s: 0.0 for s in objs}
            for i in range(OBS_PER_KIND):
                vals = {s: objs[s][i] for s in objs if i < len(objs[s])}
                best = min(vals.values())
                for s, val in vals.items():
                    gaps[s] = max(gaps[s], (val - best) / abs(best))
            worst = max(gaps.values())
            worst_solver = max(gaps, key=gaps.get)
            planted = {}
            if kind == "revisit":
                for s, am in argmax.items():
                    if am:
                        planted[s] = f"{sum(1 for i, j in enumerate(am) if j == cell['planted'][i])}/{len(am)}"
            l1_med = statistics.median(s["median_seconds"] for s in l1)
            steps_med = statistics.median(s["steps"] for s in l1)
            floor_med = statistics.median((s["steps"] + 1) * per_step for s in l1)
            row = {
                "n": n, "m": m, "kind": kind,
                "l1place": {
                    "seconds": l1_med, "steps": steps_med, "repeat": k,
                    "active": statistics.median(s["active"] for s in l1),
                    "status": sorted({s["status"] for s in l1}),
                    "max_kkt_violation": max(s["kkt_violation"] for s in l1),
                    "per_obs_seconds": [s["median_seconds"] for s in l1],
                    "per_obs_steps": [s["steps"] for s in l1],
                    "max_reported_vs_numpy_objective": max(
                        abs(s["objective_reported"] - o) / abs(o) for s, o in zip(l1, objs["l1place"])),
                },
                "floor": {"seconds": floor_med, "per_product_seconds": per_step, "source": floor_source,
                          "numpy_gemv_seconds": gemv, "l1place_product_seconds": cli_floor},
                "ratio_floor": l1_med / floor_med,
                "objectives": {s: v for s, v in objs.items()},
                "worst_rel_objective_diff": worst,
                "worst_rel_objective_diff_solver": worst_solver,
                "rel_objective_gap_to_best": gaps,
                "objectives_agree": worst <= 1e-6,
                "argmax": argmax,
                "planted_columns": cell["planted"] if kind == "revisit" else None,
                "planted_argmax": planted,
                "consecutive_cosine": cell["consecutive_cosine"],
            }
            for name in ("spams", "sklearn"):
                pr = peer_runs.get(name)
                if pr is None:
                    row[name] = {"skipped": True, "note": spams_note if name == "spams" else "--no-sklearn"}
                    row[f"ratio_{name}"] = None
                    continue
                entry = {"dnf": pr["dnf"], "per_obs_seconds": [r["median_seconds"] for r in pr["per_obs"]],
                         "repeat": [r["repeat"] for r in pr["per_obs"]]}
                if name == "sklearn":
                    entry["n_iter"] = [r["n_iter"] for r in pr["per_obs"]]
                if pr.get("error"):
                    entry["error"] = pr["error"]
                if pr["dnf"]:
                    entry["seconds"] = None
                    entry["note"] = f"did not finish within {PEER_TIMEOUT:g} s"
                    row[f"ratio_{name}"] = None
                else:
                    entry["seconds"] = statistics.median(entry["per_obs_seconds"])
                    row[f"ratio_{name}"] = l1_med / entry["seconds"]
                row[name] = entry
            rows.append(row)
            print(f"peers.py: n={n} m={m} {kind}: l1place {fmt_ms(l1_med)} ms ({steps_med:g} steps), "
                  + ", ".join(f"{p} {fmt_ms(row[p].get('seconds'))} ms" for p in ("spams", "sklearn")
                              if not row[p].get("skipped"))
                  + f", worst rel obj diff {worst:.1e} [{time.perf_counter() - t0:.1f} s]",
                  file=sys.stderr, flush=True)
        for peer in peers.values():
            peer.stop()

    total = time.perf_counter() - started
    md = render(info, rows, floor_source, spams_note, total, args.quick)
    print(md)
    (out / "peers.md").write_text(md)
    (out / "peers.json").write_text(json.dumps(
        {"machine": info, "lambda": LAMBDA, "step": STEP, "noise": NOISE, "observations_per_kind": OBS_PER_KIND,
         "seed": SEED, "peer_timeout_seconds": PEER_TIMEOUT, "quick": args.quick, "total_seconds": total,
         "spams_note": spams_note, "rows": rows}, indent=1, default=_json_default) + "\n")
    print(f"peers.py: wrote {out / 'peers.md'} and {out / 'peers.json'} in {total:.0f} s", file=sys.stderr)


def _json_default(o):
    if hasattr(o, "tolist"):
        return o.tolist()
    raise TypeError(type(o))


def render(info, rows, floor_source, spams_note, total, quick):
    v = info["versions"]
    blas = "; ".join(
        f"{lib['internal_api']} {lib['version']} ({lib['prefix']}, {lib.get('architecture') or '-'}, "
        f"{lib['num_threads']} thread{'s' if lib['num_threads'] != 1 else ''}, "
        f"{Path(lib['filepath']).parent.parent.name if lib['filepath'] else '?'})"
        for lib in info["blas"])
    env = ", ".join(f"{k}={'(unset)' if val is None else val}" for k, val in info["env"].items())
    floor_label = ("l1place's own timing of one Aᵀv (`product_seconds` in the JSON)"
                   if floor_source == "l1place" else
                   "**numpy gemv floor**: one Aᵀv timed with numpy, single-threaded, in this run "
                   "(the l1place CLI did not report `product_seconds`)")
    lines = [
        "# l1place vs SPAMS vs scikit-learn (lasso, D = [A I], λ = 0.05)",
        "",
        f"- machine: {info['cpu']}, nproc {info['nproc']}; {info['date']}{' (--quick)' if quick else ''}; "
        f"run took {total:.0f} s; load average at start {' '.join(info['loadavg_at_start'] or ['?'])}, "
        f"at end {' '.join(_loadavg() or ['?'])}",
        f"- versions: l1place {v.get('l1place') or '?'} ({v.get('l1place_git') or '?'}), python {v['python']}, "
        f"numpy {v['numpy']}, scikit-learn {v['scikit-learn']}, spams-bin {v.get('spams-bin') or 'not installed'}",
        f"- BLAS (threadpoolctl): {blas}",
        f"- environment: {env}",
        f"- everything single-threaded; times are medians over {OBS_PER_KIND} observations per kind of the "
        "per-observation median over the repeats; ms",
        f"- floor = (l1place steps + 1) × one Aᵀv; per-product time from {floor_label}",
        "- ratios are l1place / peer (below 1: l1place faster); objectives are recomputed in numpy from "
        "each solver's coefficients, λ‖α‖₁ + ½‖Dα − b‖², agree = worst relative difference to the best "
        "of the three ≤ 1e-6; planted argmax = revisits whose argmax |x_j| is the planted column "
        "(l1place/SPAMS/sklearn)",
    ]
    if spams_note:
        lines.append(f"- {spams_note}")
    lines += [
        "",
        "| n | m | kind | l1place steps | l1place ms | floor ms | l1place/floor | SPAMS ms | l1place/SPAMS "
        "| sklearn ms | l1place/sklearn | objectives agree (worst rel diff) | planted argmax (l1place/SPAMS/sklearn) |",
        "|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|",
    ]
    notes = []
    for r in rows:
        def peer_ms(name):
            p = r[name]
            if p.get("skipped"):
                return "skipped"
            if p["dnf"]:
                return f"did not finish within {PEER_TIMEOUT:g} s"
            return fmt_ms(p["seconds"])

        if r["kind"] == "revisit":
            counts = [r["planted_argmax"].get(s, "—").split("/")[0] for s in ("l1place", "spams", "sklearn")]
            planted = "/".join(counts) + f" of {OBS_PER_KIND}"
            partial = [s for s in ("spams", "sklearn") if s in r["planted_argmax"]
                       and not r["planted_argmax"][s].endswith(f"/{OBS_PER_KIND}")]
            if partial:
                planted += " (" + ", ".join(f"{s} {r['planted_argmax'][s]}" for s in partial) + ")"
        else:
            planted = "—"
        agree = f"{'yes' if r['objectives_agree'] else 'no'} ({r['worst_rel_objective_diff']:.1e}"
        if r["worst_rel_objective_diff"] > 1e-12:
            agree += f" {r['worst_rel_objective_diff_solver']}"
            if r["worst_rel_objective_diff_solver"] != "l1place":
                agree += f"; l1place {r['rel_objective_gap_to_best']['l1place']:.0e}"
        agree += ")"
        lines.append(
            f"| {r['n']} | {r['m']} | {r['kind']} | {r['l1place']['steps']:g} | {fmt_ms(r['l1place']['seconds'])} "
            f"| {fmt_ms(r['floor']['seconds'])} | {fmt_ratio(r['ratio_floor'])} | {peer_ms('spams')} "
            f"| {fmt_ratio(r['ratio_spams'])} | {peer_ms('sklearn')} | {fmt_ratio(r['ratio_sklearn'])} "
            f"| {agree} | {planted} |")
        misses = []
        if r["ratio_floor"] > 3:
            misses.append(f"l1place/floor {r['ratio_floor']:.2f} > 3")
        if r["ratio_spams"] is not None and r["ratio_spams"] > 0.5:
            misses.append(f"l1place/SPAMS {r['ratio_spams']:.2f} > 0.5 "
                          f"(SPAMS itself at {r['spams']['seconds'] / r['floor']['seconds']:.2f}× the floor)")
        if r["ratio_sklearn"] is not None and r["ratio_sklearn"] > 0.1:
            misses.append(f"l1place/sklearn {r['ratio_sklearn']:.2f} > 0.1 "
                          f"(sklearn itself at {r['sklearn']['seconds'] / r['floor']['seconds']:.2f}× the floor)")
        if max((i or 0) for i in r["sklearn"].get("n_iter", [0])) >= SKLEARN_DEFAULT_MAX_ITER:
            misses.append(f"sklearn reached its default max_iter={SKLEARN_DEFAULT_MAX_ITER} before alpha_min")
        if not r["objectives_agree"]:
            misses.append(f"objectives differ by {r['worst_rel_objective_diff']:.1e} "
                          f"({r['worst_rel_objective_diff_solver']} is furthest from the best; l1place "
                          f"{r['rel_objective_gap_to_best']['l1place']:.1e})")
        if misses:
            notes.append(f"- n={r['n']} m={r['m']} {r['kind']}: " + "; ".join(misses))
    lines += ["", "Targets: l1place ≤ 3× floor, ≤ 0.5× SPAMS, ≤ 0.1× scikit-learn. Cells missing a target:"]
    lines += notes or ["- none"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    bootstrap()
    main()
