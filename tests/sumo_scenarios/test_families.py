"""Building families into the cache: skip what exists, rebuild on force, never leave half a build."""

import pandas as pd
import pytest

from sumo_scenarios import families
from sumo_scenarios.errors import DataError
from sumo_scenarios.families import build_families
from sumo_scenarios.recording import RecordingMeta, write_recording

LOG = pd.DataFrame({"frame": [0], "t": [0.0], "agent_id": ["a"], "kind": ["car"], "x": [0.0], "y": [0.0],
                    "heading": [0.0], "speed": [0.0], "length": [4.0], "width": [1.8]})


@pytest.fixture
def fake(monkeypatch, tmp_path):
    """A family "fake" whose builder counts its calls and fails when told to, after writing one recording."""
    calls = []
    net = tmp_path / "n.net.xml"
    net.write_text("<net/>")

    def build(root):
        calls.append(root)
        recs = []
        for rec_id in ("fake-1", "fake-2"):
            meta = RecordingMeta(id=rec_id, family="fake", source="test", traffic="generated", frame_rate_hz=10.0,
                                 map_file="map.net.xml", licence="CC0", notes=f"build {len(calls)}")
            recs.append(write_recording(root / "fake" / rec_id, meta, LOG, net))
            if fail_after_first:
                raise RuntimeError("interrupted")
        return recs

    fail_after_first = False
    monkeypatch.setitem(families.FAMILIES, "fake", build)

    def set_fail(value):
        nonlocal fail_after_first
        fail_after_first = value

    return calls, set_fail


def test_a_built_family_is_skipped_unless_forced(tmp_path, fake):
    calls, _ = fake
    cache = tmp_path / "cache"
    recs = build_families(["fake"], cache)
    assert [r.meta.id for r in recs] == ["fake-1", "fake-2"]
    assert all(r.root.parent == cache / "fake" for r in recs)
    assert build_families(["fake"], cache)[0].meta.notes == "build 1" and len(calls) == 1
    assert build_families(["fake"], cache, force=True)[0].meta.notes == "build 2" and len(calls) == 2
    assert sorted(p.name for p in cache.iterdir()) == ["fake"]  # no temporary directories left


def test_an_interrupted_build_leaves_nothing_and_keeps_the_old_one(tmp_path, fake):
    _, set_fail = fake
    cache = tmp_path / "cache"
    set_fail(True)
    with pytest.raises(RuntimeError):
        build_families(["fake"], cache)
    assert list(cache.iterdir()) == []
    set_fail(False)
    build_families(["fake"], cache)
    set_fail(True)
    with pytest.raises(RuntimeError):
        build_families(["fake"], cache, force=True)
    assert sorted(p.name for p in (cache / "fake").iterdir()) == ["fake-1", "fake-2"]
    assert sorted(p.name for p in cache.iterdir()) == ["fake"]


def test_an_unknown_family_is_named(tmp_path):
    with pytest.raises(DataError, match="nosuch"):
        build_families(["nosuch"], tmp_path)


def test_tiny_is_registered():
    assert "tiny" in families.FAMILIES
