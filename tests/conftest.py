"""Shared fixtures: the tiny recording and net, built once per test session into a temporary cache.

They need SUMO's programs (netconvert, sumo): tests that use them carry ``@pytest.mark.sumo``.
Treat what they return as read-only; other tests share it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from sumo_scenarios.recording import Recording


@pytest.fixture(scope="session")
def tiny_recording(tmp_path_factory) -> Recording:
    """The tiny family's recording (net, log, scenarios), built from nothing in about a second."""
    from sumo_scenarios.tiny import build_tiny

    return build_tiny(tmp_path_factory.mktemp("tiny-cache"))[0]


@pytest.fixture(scope="session")
def tiny_cache(tiny_recording) -> Path:
    """A scenario cache root that holds the tiny family (for catalog and command-line tests)."""
    return tiny_recording.root.parent.parent


@pytest.fixture(scope="session")
def tiny_net(tmp_path_factory) -> Path:
    """The tiny intersection's net alone, for tests that build their own logs on it."""
    from sumo_scenarios.tiny import build_tiny_net

    return build_tiny_net(tmp_path_factory.mktemp("tiny-net"))
