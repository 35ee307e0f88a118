"""Fixtures shared by the situation tests."""

from __future__ import annotations

import pytest

from sa_agents.situation import hmm


@pytest.fixture(params=["by_episode", "by_step"])
def hmm_recursions(request, monkeypatch) -> str:
    """Force one of forward-backward's two recursions (threshold 0: always by episode;
    huge: always by step); the value names it."""
    monkeypatch.setattr(hmm, "BATCH_EPISODES_BELOW", 0 if request.param == "by_episode" else 10**9)
    return request.param
