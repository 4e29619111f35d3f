"""LoopDetector: the same answers as the CLI's `loops`, maps shared with the CLI, save/load,
and errors."""

import ast
import csv
import fcntl
import json
import math
import os
import shutil
import subprocess
import time

import numpy as np
import pytest

import l1place
from conftest import cli_error, run_cli

KEYS = {
    "frame", "id", "hypothesis", "hypothesis_id", "score", "accepted", "threshold", "tau_limit", "tau",
    "recent_past", "status", "innovation_share", "candidates", "scores", "dictionary_size", "steps", "solve_seconds",
}
COMPARED = (
    "frame", "hypothesis", "score", "accepted", "tau_limit", "innovation_share", "candidates",
    "scores",
)


@pytest.fixture(scope="module")
def world():
    """The synthetic world's 500 thumb:8x6 descriptors (a route driven with revisits)."""
    return l1place.describe("synthetic", descriptor="thumb:8x6")


def run(detector, descriptors, start=0):
    return [detector.add(d, id=f"f{start + k}") for k, d in enumerate(descriptors)]


def same(a, b, but_sequence=False):
    a, b = ({k: r[k] for k in COMPARED} for r in (a, b))
    if but_sequence:
        a["scores"] = {k: v for k, v in a["scores"].items() if k != "sequence"}
        b["scores"] = {k: v for k, v in b["scores"].items() if k != "sequence"}
    return a == b


def unit(row):
    """row / ||row||_2 with the CLI's operations in the CLI's order (a sequential sum), so the
    bits match what `l1place loops frames.npy` reads (it normalises a matrix's rows)."""
    total = 0.0
    for value in row.tolist():
        total += value * value
    norm = math.sqrt(total)
    return np.array([value / norm for value in row.tolist()])


def test_add_returns_a_record_and_finds_the_revisits(world):
    detector = l1place.LoopDetector(48, descriptor="thumb:8x6")
    records = run(detector, world)
    assert set(records[0]) == KEYS
    assert records[0]["hypothesis"] is None and not records[0]["accepted"]
    assert records[0]["id"] == "f0" and records[0]["status"] == "solved"
    assert len(detector) == detector.frames == 500
    accepted = [r for r in records if r["accepted"]]
    # The synthetic route revisits its places: a working detector accepts loops.
    assert len(accepted) >= 50
    for r in accepted:
        assert r["hypothesis"] < r["frame"] - 10  # never inside the temporal window
        assert r["hypothesis_id"] == f"f{r['hypothesis']}"


def cli_loops(cli, tmp_path, descriptors, *flags):
    """Per-frame records of `l1place loops frames.npy --descriptor file`, from detections.csv
    (floats written in shortest round-trip form, so the comparison is exact)."""
    frames = tmp_path / "frames.npy"
    np.save(frames, descriptors)
    out = tmp_path / "run"
    run_cli(cli, "loops", frames, "--descriptor", "file", *flags, "--out", out)
    with open(out / "detections.csv", newline="") as f:
        return list(csv.DictReader(f))


def same_as_cli(ours, theirs):
    assert len(ours) == len(theirs)
    for a, b in zip(ours, theirs):
        assert a["hypothesis"] == (int(b["hypothesis"]) if b["hypothesis"] else None), (a, b)
        assert a["score"] == float(b["score"]) and str(a["accepted"]).lower() == b["accepted"]
        assert a["innovation_share"] == float(b["innovation_share"])
        assert a["steps"] == int(b["steps"]) and a["dictionary_size"] == int(b["dictionary_size"])


@pytest.mark.parametrize("score", ["explained", "sequence"])
def test_python_answers_as_the_cli(cli, tmp_path, world, score):
    read = np.array([unit(row) for row in world[:300]])
    ours = run(l1place.LoopDetector(48, lam=0.01, tau=0.3, window=8, score=score), read)
    theirs = cli_loops(
        cli, tmp_path, world[:300], "--lambda", "0.01", "--tau", "0.3", "--window", "8",
        "--score", score,
    )
    same_as_cli(ours, theirs)


def test_the_type_stub_lists_every_setting_as_a_keyword():
    stub = ast.parse(open(os.path.join(os.path.dirname(l1place.__file__), "__init__.pyi")).read())
    detector = next(n for n in stub.body if isinstance(n, ast.ClassDef) and n.name == "LoopDetector")
    init = next(n for n in detector.body if isinstance(n, ast.FunctionDef) and n.name == "__init__")
    stubbed = {a.arg for a in init.args.kwonlyargs}
    settings = set(l1place.LoopDetector(8).settings)
    assert settings - stubbed == set(), "settings missing from __init__.pyi"
    # `descriptor` names what the rows are; it is the one keyword that is no setting.
    assert stubbed - settings == {"descriptor"}, "keywords in __init__.pyi that are no setting"


def test_every_setting_the_cli_takes_is_a_keyword_with_the_same_answers(cli, tmp_path, world):
    read = np.array([unit(row) for row in world[:300]])
    keywords = dict(lam=0.002, lambda_rule="absolute", exclusion="fixed", window=12,
                    sequence=3, long_sequence=6, slack="max", max_slope=2.0, place_share=0.4,
                    chain_bonus=0.3, chain_span=2.0)
    detector = l1place.LoopDetector(48, **keywords)
    assert {k: detector.settings[k] for k in keywords} == keywords
    theirs = cli_loops(
        cli, tmp_path, world[:300], "--lambda", "0.002", "--lambda-rule", "absolute",
        "--exclusion", "fixed", "--window", "12", "--sequence", "3", "--long-sequence", "6",
        "--slack", "max", "--max-slope", "2", "--place-share", "0.4", "--chain-bonus", "0.3",
        "--chain-span", "2",
    )
    same_as_cli(run(detector, read), theirs)
    # The rule matters: the same lam read relative to each frame's lam0 answers otherwise.
    relative = run(l1place.LoopDetector(48, **{**keywords, "lambda_rule": "relative"}), read)
    assert [r["steps"] for r in relative] != [int(r["steps"]) for r in theirs]


@pytest.mark.parametrize("score", ["explained", "sequence"])
def test_a_saved_and_loaded_detector_answers_identically(tmp_path, world, score):
    whole = run(l1place.LoopDetector(48, score=score, window=7), world)
    first = l1place.LoopDetector(48, score=score, window=7)
    run(first, world[:250])
    path = tmp_path / "route.map"
    first.save(path)
    loaded = l1place.LoopDetector.load(path)
    assert loaded.frames == 250 and loaded.settings == first.settings
    again = l1place.LoopDetector.load(path)
    rest = run(loaded, world[250:], start=250)
    # Two loads of one file answer identically from the first frame on.
    assert all(same(a, b) for a, b in zip(rest, run(again, world[250:], start=250)))
    # The map holds every stored frame and the sequence score's evidence of the last K frames
    # (map format 2), bit for bit: the continued run answers as the uninterrupted one from its
    # first frame on, whatever the score.
    for a, b in zip(rest, whole[250:]):
        assert same(a, b), (a, b)
        assert a["hypothesis_id"] == b["hypothesis_id"]


def test_maps_are_shared_with_the_cli(cli, tmp_path, world):
    path = tmp_path / "shared.map"
    read = np.array([unit(row) for row in world])
    first = l1place.LoopDetector(48, window=10)  # descriptor "file", as the CLI's matrix input
    run(first, read[:200])
    first.save(path)
    ours = run(l1place.LoopDetector.load(path), read[200:260], start=200)
    # The stream names hypotheses by the ids Python stored (on a copy: the stream saves).
    copy = tmp_path / "copy.map"
    shutil.copy(path, copy)
    line = json.dumps({"id": "again", "descriptor": world[120].tolist()}) + "\n"
    answer = json.loads(run_cli(cli, "stream", "--map", copy, input_text=line).stdout)
    assert answer["frame"] == 200 and answer["hypothesis_frame"] < 190
    assert answer["hypothesis_id"] == f"f{answer['hypothesis_frame']}"
    # The CLI continues the Python map exactly as Python does.
    theirs = cli_loops(cli, tmp_path, world[200:260], "--map", path, "--window", "10")
    same_as_cli(ours, theirs)
    # The CLI saved its continuation; Python reads it back and goes on.
    continued = l1place.LoopDetector.load(path)
    assert continued.frames == 260 and continued.descriptor == "file"
    assert continued.add(world[260])["frame"] == 260
    # A map the CLI wrote from images loads too, with its descriptor.
    cli_map = tmp_path / "cli.map"
    run_cli(cli, "loops", "synthetic", "--descriptor", "thumb:8x6", "--map", cli_map,
            "--out", tmp_path / "run2")
    loaded = l1place.LoopDetector.load(cli_map)
    assert (loaded.frames, loaded.dim, loaded.descriptor) == (500, 48, "thumb:8x6")
    assert loaded.add(world[3])["frame"] == 500
    with pytest.raises(ValueError, match="built with descriptor thumb:8x6"):
        l1place.LoopDetector.load(cli_map, descriptor="hog:64x48")


def test_bad_frames_raise_value_errors_and_leave_the_detector_unchanged():
    detector = l1place.LoopDetector(4)
    detector.add(np.array([1.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match="frame 1: descriptor has 3 values, the map holds 4"):
        detector.add(np.ones(3))
    with pytest.raises(ValueError, match="frame 1: non-finite value NaN in descriptor at index 2"):
        detector.add(np.array([1.0, 0.0, np.nan, 0.0]))
    with pytest.raises(ValueError, match="zero norm"):
        detector.add(np.zeros(4))
    with pytest.raises(ValueError, match="dtype complex128"):
        detector.add(np.ones(4, dtype=complex))
    assert detector.frames == 1
    # Converted dtypes and non-contiguous views are accepted.
    assert detector.add(np.array([0, 1, 0, 0], dtype=np.int32))["frame"] == 1
    assert detector.add(np.eye(4)[:, 2])["frame"] == 2


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match=r"tau must be in \[0, 1\], got 2"):
        l1place.LoopDetector(8, tau=2.0)
    with pytest.raises(ValueError, match="lambda must be finite and > 0, got 0"):
        l1place.LoopDetector(8, lam=0.0)
    with pytest.raises(ValueError, match="method"):
        l1place.LoopDetector(8, method="dbow")
    with pytest.raises(TypeError, match="unexpected keyword argument 'lambda_'"):
        l1place.LoopDetector(8, lambda_=0.1)
    with pytest.raises(ValueError, match="descriptor thumb:8x6 has 48 values, not dim = 8"):
        l1place.LoopDetector(8, descriptor="thumb:8x6")
    with pytest.raises(ValueError, match="window"):
        l1place.LoopDetector(8, window=-1)


def test_unreadable_maps_raise_with_the_file_named(tmp_path):
    with pytest.raises(FileNotFoundError, match="no-such.map"):
        l1place.LoopDetector.load(tmp_path / "no-such.map")
    detector = l1place.LoopDetector(4)
    for k in range(12):
        detector.add(np.roll([1.0, 0.5, 0.0, 0.0], k))
    path = tmp_path / "small.map"
    detector.save(path)
    data = path.read_bytes()
    (tmp_path / "cut.map").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="cut.map: truncated map"):
        l1place.LoopDetector.load(tmp_path / "cut.map")
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF
    (tmp_path / "flip.map").write_bytes(bytes(flipped))
    with pytest.raises(ValueError, match="checksum mismatch"):
        l1place.LoopDetector.load(tmp_path / "flip.map")
    with pytest.raises(OSError, match="cannot save map"):
        detector.save(tmp_path / "no-such-folder" / "x.map")


def in_use(path, pid):
    """The CLI's message for a map whose lock process `pid` holds."""
    return f"{path}: the map is in use by another writer (PID {pid}); wait for it to finish"


def hold_lock(path):
    """Holds the write lock of the map at `path` the way the CLI does (an advisory lock on
    `.NAME.lock` holding the PID); returns the open file (closing it releases the lock)."""
    lock = open(path.parent / f".{path.name}.lock", "a+")
    fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    lock.truncate(0)
    lock.write(str(os.getpid()))
    lock.flush()
    return lock


def test_a_held_map_lock_refuses_save_and_load_with_the_cli_message(cli, tmp_path, world):
    detector = l1place.LoopDetector(48)
    run(detector, world[:30])
    path = tmp_path / "held.map"
    detector.save(path)
    # A CLI run holds the lock for as long as it runs: a stream waiting on its input.
    stream = subprocess.Popen(
        [str(cli), "stream", "--map", str(path)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        lock_file = tmp_path / ".held.map.lock"
        for _ in range(200):
            if lock_file.exists() and lock_file.read_text() == str(stream.pid):
                break
            time.sleep(0.05)
        assert lock_file.read_text() == str(stream.pid)
        message = in_use(path, stream.pid)
        with pytest.raises(ValueError) as saving:
            detector.save(path)
        assert str(saving.value) == message
        with pytest.raises(ValueError) as loading:
            l1place.LoopDetector.load(path)
        assert str(loading.value) == message
        # The CLI refuses a second writer with the very same line.
        second = run_cli(cli, "stream", "--map", path, input_text="", check=False)
        assert cli_error(second) == message
    finally:
        stream.communicate(input="")
    assert stream.returncode == 0, stream.stderr
    # Released: both work again, and a Python holder is refused by the CLI the same way.
    detector.save(path)
    assert l1place.LoopDetector.load(path).frames == 30
    held = hold_lock(path)
    try:
        message = in_use(path, os.getpid())
        with pytest.raises(ValueError, match="in use by another writer"):
            detector.save(path)
        done = run_cli(cli, "loops", "synthetic", "--descriptor", "thumb:8x6", "--map", path,
                       "--out", tmp_path / "run", check=False)
        assert cli_error(done) == message
    finally:
        held.close()


def test_loading_a_missing_map_leaves_no_lock_file(tmp_path):
    with pytest.raises(FileNotFoundError):
        l1place.LoopDetector.load(tmp_path / "absent.map")
    assert list(tmp_path.iterdir()) == []


def test_a_keyboard_interrupt_between_frames_leaves_the_detector_consistent(tmp_path, world):
    """SIGINT while frames are added (wherever it lands: inside add, with the GIL released,
    or between calls) raises KeyboardInterrupt between frames: the detector holds whole frames
    only, saves, and answers the next frame as a detector fed the same frames."""
    import signal

    # Python turns SIGINT into KeyboardInterrupt only with its own handler, which it does not
    # install when the process inherits SIGINT ignored (a job started in the background by a
    # non-interactive shell): set it here, or the loop below never ends.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        interrupt_between_frames(tmp_path, world)
    finally:
        signal.signal(signal.SIGINT, previous)


def interrupt_between_frames(tmp_path, world):
    """Three trials of the test above, with Python's SIGINT handler in place."""
    import random
    import signal
    import threading

    rng = random.Random(28)
    for trial in range(3):
        detector = l1place.LoopDetector(48, window=10, descriptor="thumb:8x6")
        timer = threading.Timer(0.02 + 0.2 * rng.random(), os.kill, (os.getpid(), signal.SIGINT))
        timer.start()
        added = 0
        try:
            while True:
                detector.add(world[added % len(world)])
                added += 1
        except KeyboardInterrupt:
            pass
        timer.join()
        # add returned for `added` frames; an interrupt inside the last call still added it
        # whole, or not at all.
        assert detector.frames in (added, added + 1), trial
        fed = l1place.LoopDetector(48, window=10, descriptor="thumb:8x6")
        for k in range(detector.frames):
            fed.add(world[k % len(world)])
        detector.save(tmp_path / f"interrupted{trial}.map")
        fed.save(tmp_path / f"fed{trial}.map")
        assert (tmp_path / f"interrupted{trial}.map").read_bytes() == (
            tmp_path / f"fed{trial}.map"
        ).read_bytes()
        nxt = world[detector.frames % len(world)]
        assert same(detector.add(nxt), fed.add(nxt))


def test_an_id_the_detector_holds_is_refused_unless_duplicates_are_allowed(tmp_path, world):
    detector = l1place.LoopDetector(48, window=10, descriptor="thumb:8x6")
    run(detector, world[:20])
    with pytest.raises(ValueError, match='id "f3" is already in the map'):
        detector.add(world[3], id="f3")
    assert detector.frames == 20
    path = tmp_path / "ids.map"
    detector.save(path)
    loaded = l1place.LoopDetector.load(path)
    with pytest.raises(ValueError, match="frame 7"):
        loaded.add(world[7], id="f7")
    assert loaded.add(world[7], id="f7", allow_duplicates=True)["frame"] == 20


def test_frames_as_blocks_of_atoms_round_trip_and_need_their_atoms(tmp_path, world):
    rng = np.random.default_rng(3)
    blocks = [np.stack([d, d + 0.05 * rng.standard_normal(d.shape)]) for d in world[:200]]
    detector = l1place.LoopDetector(48, atoms="crops:2x1@0.8")
    assert detector.settings["atoms"] == "crops:2x1@0.8"
    with pytest.raises(ValueError, match="atoms"):
        detector.add(world[0])
    first = [detector.add(d, id=f"f{k}", atoms=b) for k, (d, b) in enumerate(zip(world[:128], blocks))]
    assert all(r["dictionary_size"] <= r["frame"] for r in first)
    path = tmp_path / "blocks.map"
    detector.save(path)
    loaded = l1place.LoopDetector.load(path)
    assert loaded.settings["atoms"] == "crops:2x1@0.8"
    pairs = list(zip(world[128:200], blocks[128:200]))
    rest = [loaded.add(d, id=f"f{128 + k}", atoms=b) for k, (d, b) in enumerate(pairs)]
    whole = l1place.LoopDetector(48, atoms="crops:2x1@0.8")
    expected = [whole.add(d, id=f"f{k}", atoms=b) for k, (d, b) in enumerate(zip(world[:200], blocks))]
    assert all(same(a, b) for a, b in zip(first + rest, expected))
    with pytest.raises(ValueError, match="atoms"):
        l1place.LoopDetector(48).add(world[0], atoms=blocks[0])
    with pytest.raises(ValueError, match="atoms"):
        l1place.LoopDetector(48, atoms="crops:2x1@0.8", center=True)
