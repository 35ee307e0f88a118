"""Saved-file readers say what a bad file is not, in the project's words, never numpy's
("Cannot load file containing pickled data" for bytes that are not an archive)."""

from __future__ import annotations

import re

import numpy as np
import pytest

from sa_agents.pets.agent import FORMAT, SAPETSAgent
from sa_agents.util import load_npz_checked, save_npz_atomic


def _no_numpy_wording(err: pytest.ExceptionInfo) -> str:
    msg = str(err.value)
    assert "pickle" not in msg.lower() and "allow_pickle" not in msg
    return msg


def test_agent_load_on_random_bytes_says_it_is_not_an_agent_file(tmp_path):
    path = tmp_path / "agent.npz"
    path.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(ValueError) as err:
        SAPETSAgent.load(path, env=None)  # the file is rejected before the env is used
    msg = _no_numpy_wording(err)
    assert f"is not a {FORMAT} file" in msg and "not an .npz archive" in msg


@pytest.mark.parametrize(
    "content, reason",
    [
        (b"", "not an .npz archive"),
        (b"\x93NUMPY\x01\x00v\x00", "not an .npz archive"),  # a lone .npy, not an archive
        (b"PK\x03\x04" + bytes(64), "damaged .npz archive"),
    ],
    ids=["empty", "npy", "broken-zip"],
)
def test_load_npz_checked_names_what_the_file_is_not(tmp_path, content, reason):
    path = tmp_path / "x.npz"
    path.write_bytes(content)
    with pytest.raises(ValueError, match=reason) as err:
        load_npz_checked(path, "demo", 1)
    assert "is not a demo file" in _no_numpy_wording(err)


def test_foreign_npz_archives(tmp_path):
    plain = tmp_path / "plain.npz"
    np.savez(plain, a=np.zeros(3))
    with pytest.raises(ValueError, match="without the header"):
        load_npz_checked(plain, "demo", 1)
    objects = tmp_path / "objects.npz"
    np.savez(objects, a=np.array([{"x": 1}], dtype=object))
    with pytest.raises(ValueError, match="this project did not write"):
        load_npz_checked(objects, "demo", 1)
    with pytest.raises(ValueError, match="cannot be read"):
        load_npz_checked(tmp_path, "demo", 1)  # a folder
    with pytest.raises(FileNotFoundError):
        load_npz_checked(tmp_path / "missing.npz", "demo", 1)


def test_a_good_file_still_loads(tmp_path):
    path = save_npz_atomic(tmp_path / "ok.npz", {"format": "demo", "version": 1}, {"a": np.ones(2)})
    header, arrays = load_npz_checked(path, "demo", 1)
    assert header["version"] == 1 and arrays["a"].tolist() == [1.0, 1.0]


@pytest.mark.parametrize("version", [0, -1, True, 2, "1", 1.0, None])
def test_a_version_that_is_not_one_this_code_reads_is_refused(tmp_path, version):
    # 0 and True (an int to isinstance) passed before
    path = save_npz_atomic(tmp_path / "v.npz", {"format": "demo", "version": version}, {})
    msg = f"{path} has demo version {version}; this code reads <= 1"
    with pytest.raises(ValueError, match=f"^{re.escape(msg)}$"):
        load_npz_checked(path, "demo", 1)
