"""The README's "Wrapping your own agent" block, run as written.

It is the first code a newcomer copies: it must run, learn a library online, save it, and
reload it frozen into a second env whose observations carry the same symbol size.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[1] / "README.md"


def _first_python_block(heading: str) -> str:
    text = README.read_text()
    start = text.index(f"## {heading}")
    end = text.find("\n## ", start + 1)
    blocks = re.findall(r"```python\n(.*?)```", text[start : end if end > 0 else None], re.S)
    assert blocks, f"no python block under '## {heading}'"
    return blocks[0]


def test_the_wrapper_block_runs_saves_and_reloads_its_library(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the block saves library.npz in the working directory
    ns: dict = {}
    exec(_first_python_block("Wrapping your own agent"), ns)
    env, test_env, info = ns["env"], ns["test_env"], ns["info"]
    assert (tmp_path / "library.npz").is_file()
    assert {"id", "symbol", "posterior", "probability", "changepoint"} <= set(info["situation"])
    inner = env.unwrapped.observation_space.shape[0]
    obs, _ = test_env.reset(seed=1)
    assert obs.shape == env.observation_space.shape
    assert obs.shape[0] == inner + env.identifier.symbol_dim
    assert not test_env.identifier.training  # reloaded frozen
    assert np.isfinite(obs).all()
