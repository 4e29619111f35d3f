"""describe() gives exactly the numbers of `l1place describe`, and its error messages."""

import numpy as np
import pytest

import l1place
from conftest import cli_error, dataset, run_cli


def cli_describe(cli, tmp_path, *args):
    out = tmp_path / "cli.npy"
    run_cli(cli, "describe", *args, "--out", out)
    return np.load(out)


@pytest.mark.parametrize("spec", ["thumb:8x6", "thumb:16x8:patch5", "hog:32x16"])
def test_synthetic_world_matches_the_cli_exactly(cli, tmp_path, spec):
    ours = l1place.describe("synthetic", descriptor=spec)
    theirs = cli_describe(cli, tmp_path, "synthetic", "--descriptor", spec)
    assert ours.dtype == np.float64 and ours.shape == theirs.shape
    assert ours.shape[0] == 500
    np.testing.assert_array_equal(ours, theirs)
    np.testing.assert_allclose(np.linalg.norm(ours, axis=1), 1.0, rtol=1e-12)


def test_real_images_match_the_cli_exactly(cli, tmp_path):
    corridor = dataset("rtabmap-corridor")
    gt = corridor / "ground_truth.bmp"
    ours = l1place.describe(corridor, exclude=[gt])  # default descriptor hog:64x48
    theirs = cli_describe(cli, tmp_path, corridor, "--descriptor", "hog:64x48", "--exclude", gt)
    assert ours.shape == (84, 1260)
    np.testing.assert_array_equal(ours, theirs)
    # A list of files is played in the order given.
    files = [corridor / "10.jpg", corridor / "2.jpg"]
    pair = l1place.describe([str(f) for f in files], descriptor="hog:64x48")
    np.testing.assert_array_equal(pair, ours[[9, 1]])


def test_a_missing_folder_is_a_file_not_found_error_with_the_cli_message(cli, tmp_path):
    missing = tmp_path / "no-such-folder"
    done = run_cli(
        cli, "describe", missing, "--descriptor", "thumb:8x6", "--out", tmp_path / "x.npy",
        check=False,
    )
    with pytest.raises(FileNotFoundError) as raised:
        l1place.describe(missing, descriptor="thumb:8x6")
    assert str(raised.value) == cli_error(done)
    assert isinstance(raised.value, OSError)


def test_an_undecodable_image_is_a_value_error_with_the_cli_message(cli, tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    (folder / "1.png").write_bytes(b"not a png at all")
    done = run_cli(
        cli, "describe", folder, "--descriptor", "thumb:8x6", "--out", tmp_path / "x.npy",
        check=False,
    )
    with pytest.raises(ValueError) as raised:
        l1place.describe(folder, descriptor="thumb:8x6")
    assert str(raised.value) == cli_error(done)
    assert "1.png" in str(raised.value)


def test_bad_descriptor_specs_are_value_errors():
    with pytest.raises(ValueError, match="descriptor"):
        l1place.describe("synthetic", descriptor="hog:30x20")
    with pytest.raises(ValueError, match="descriptor"):
        l1place.describe("synthetic", descriptor="sift")
    with pytest.raises(ValueError, match="file"):
        l1place.describe("synthetic", descriptor="file")
