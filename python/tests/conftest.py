"""Shared fixtures: the CLI binary (built with `cargo build --release` when absent) and the
real datasets (absent: a skip locally, a failure when L1PLACE_REQUIRE_DATA is set, as in CI)."""

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


def datasets_root() -> Path:
    """`$L1PLACE_DATASETS`, else ../shared/datasets beside the repository (as tests/common)."""
    env = os.environ.get("L1PLACE_DATASETS")
    return Path(env) if env else REPO.parent / "shared" / "datasets"


def dataset(name: str) -> Path:
    """The named dataset folder; skips (or fails under L1PLACE_REQUIRE_DATA) when absent."""
    path = datasets_root() / name
    if path.is_dir():
        return path
    if os.environ.get("L1PLACE_REQUIRE_DATA"):
        pytest.fail(f"dataset {path} is missing and L1PLACE_REQUIRE_DATA is set")
    pytest.skip(f"dataset {path} not found")


@pytest.fixture(scope="session")
def cli() -> Path:
    """The release CLI binary: `$L1PLACE_BIN`, else target/release/l1place, built if absent."""
    env = os.environ.get("L1PLACE_BIN")
    if env:
        return Path(env)
    binary = REPO / "target" / "release" / "l1place"
    if not binary.exists():
        subprocess.run(
            ["cargo", "build", "--release", "--bin", "l1place"], cwd=REPO, check=True
        )
    return binary


def run_cli(cli: Path, *args, input_text=None, check=True):
    """Runs the CLI; returns the CompletedProcess (text mode)."""
    done = subprocess.run(
        [str(cli), *map(str, args)],
        capture_output=True,
        text=True,
        input=input_text,
        cwd=REPO,
    )
    if check and done.returncode != 0:
        raise AssertionError(f"l1place {' '.join(map(str, args))} failed: {done.stderr}")
    return done


def cli_error(done) -> str:
    """The CLI's one-line error message without its `error: ` prefix."""
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert done.returncode != 0 and len(lines) == 1, done.stderr
    assert lines[0].startswith("error: "), done.stderr
    return lines[0][len("error: "):]


def random_walk(rng: np.random.Generator, n: int, m: int, step: float = 0.3) -> np.ndarray:
    """n x m: m unit columns, each a small step from the previous one (a route's descriptors)."""
    columns = [rng.standard_normal(n)]
    for _ in range(m - 1):
        columns.append(columns[-1] + step * rng.standard_normal(n))
    a = np.array(columns).T
    return a / np.linalg.norm(a, axis=0)
