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


SIGNAL_PROGRAM = (("r", 20.0), ("G", 20.0), ("y", 3.0))
"""The light of ``signal_net``: red for 20 s from t = 0, green for 20 s, amber for 3 s, and again."""


@pytest.fixture(scope="session")
def signal_net(tmp_path_factory) -> Path:
    """A straight road W -> E (one lane, 13.89 m/s, x from -150 to 150 at y = -1.6) with a traffic
    light at x = 0 (node ``C``, one link W2C_0 -> C2E_0) running SIGNAL_PROGRAM."""
    from sumo_scenarios.netbuild import build_plain_net

    out = tmp_path_factory.mktemp("signal-net")
    phases = "".join(f'<phase duration="{d:g}" state="{s}"/>' for s, d in SIGNAL_PROGRAM)
    program = out / "light.tll.xml"
    program.write_text(f'<tlLogics><tlLogic id="C" type="static" programID="0" offset="0">{phases}</tlLogic></tlLogics>')
    nodes = [{"id": "W", "x": -150.0, "y": 0.0}, {"id": "C", "x": 0.0, "y": 0.0, "type": "traffic_light"},
             {"id": "E", "x": 150.0, "y": 0.0}]
    edges = [{"id": "W2C", "from": "W", "to": "C", "numLanes": 1, "speed": 13.89},
             {"id": "C2E", "from": "C", "to": "E", "numLanes": 1, "speed": 13.89}]
    return build_plain_net(nodes, edges, out / "signal.net.xml",
                           extra_args=["--tllogic-files", str(program), "--no-turnarounds"])
