"""Planners from outside the package: module:Class, entry points of conplan.planners, the folder a
module came from, the errors that stop a batch before it starts, the page's example planner, and a
planner of this test module run by `conplan eval --workers 2`, `report` and `render`."""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from eval.batch import (
    BatchConfig,
    RunOptions,
    check_planner,
    parse_planner,
    parse_planners,
    run_batch,
)
from planner.plan import Plan
from sumo_scenarios.errors import DataError

ROOT = Path(__file__).resolve().parents[2]
CONPLAN = Path(sys.executable).parent / "conplan"
HERE = "tests.eval.test_planner_lookup"


class Straight:
    """A user's planner: straight on along the current heading at ``speed_mps``."""

    def __init__(self, speed_mps: float = 5.0):
        self.speed_mps = speed_mps

    def reset(self, scenario, recording) -> None:
        pass

    def plan(self, scene) -> Plan:
        x, y, heading, _ = scene.ego_now
        d = self.speed_mps * scene.dt_s * np.arange(1, 31)
        return Plan.single(np.column_stack([x + d * np.cos(heading), y + d * np.sin(heading),
                                            np.full(30, heading), np.full(30, self.speed_mps)]))


class DeterministicStraight(Straight):
    """The same, saying that its plans do not depend on the episode's seed."""

    deterministic = True


def not_a_planner():
    return 42


def test_a_module_reference_is_imported_with_its_options_and_its_folder():
    spec = parse_planner(f"{HERE}:Straight(speed_mps=7.5)")
    assert (spec.label, spec.name, spec.options) == (f"{HERE}:Straight(speed_mps=7.5)", f"{HERE}:Straight",
                                                     (("speed_mps", 7.5),))
    assert spec.import_path == str(ROOT)
    planner = spec.make()
    assert isinstance(planner, Straight) and planner.speed_mps == 7.5


def test_a_module_in_the_current_directory_is_found_and_later_imported_from_its_folder(tmp_path, monkeypatch):
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "user_planners_cwd.py").write_text(
        f"from {HERE} import Straight\n\nclass Slow(Straight):\n    pass\n")
    monkeypatch.chdir(folder)
    spec = parse_planner("user_planners_cwd:Slow(speed_mps=1)")
    assert spec.import_path == str(folder)
    # Another process, elsewhere: the module is not importable as it is, the stored folder finds it.
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, "user_planners_cwd")
    monkeypatch.setattr(sys, "path", [p for p in sys.path if p != str(folder)])
    assert type(spec.make()).__name__ == "Slow"


def test_an_installed_package_registers_planners_by_entry_point(tmp_path, monkeypatch):
    (tmp_path / "pkg_planners.py").write_text(f"from {HERE} import Straight as Cruise\n")
    info = tmp_path / "pkg_planners-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: pkg-planners\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text("[conplan.planners]\ncruise = pkg_planners:Cruise\n"
                                           "pdm = pkg_planners:Cruise\nbroken = pkg_planners:Nothing\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    spec = parse_planner("cruise(speed_mps=3)")
    check_planner(spec)
    assert isinstance(spec.make(), Straight) and spec.make().speed_mps == 3
    assert type(parse_planner("pdm").make()).__name__ == "PDMPlanner"  # a built-in name stays built in
    with pytest.raises(DataError, match="entry point broken = pkg_planners:Nothing"):
        check_planner(parse_planner("broken"))


@pytest.mark.parametrize(("text", "message"), [
    ("no_such_module_xyz:Planner", "cannot import module 'no_such_module_xyz'"),
    (f"{HERE}:Missing", "has no attribute 'Missing'"),
    (f"{HERE}:ROOT", "not a class or function"),
    ("tests.eval:not-a-name", "MODULE:CLASS"),
])
def test_a_reference_that_leads_nowhere_is_refused_naming_it(text, message):
    with pytest.raises(DataError, match=re.escape(message)):
        parse_planner(text)


@pytest.mark.parametrize(("text", "message"), [
    (f"{HERE}:Straight(gain=2)", "unexpected keyword argument 'gain'"),
    (f"{HERE}:not_a_planner", "without reset and plan()"),
    ("no-such-planner", "unknown planner 'no-such-planner'"),
])
def test_a_planner_that_cannot_be_made_stops_the_batch_before_it_starts(text, message):
    spec = parse_planner(text)
    with pytest.raises(DataError, match=re.escape(message)) as err:
        check_planner(spec)
    assert text in str(err.value)


def test_the_example_planner_of_the_docs_drives_along_the_route(tmp_path, monkeypatch):
    from planner.synthetic import make_scene
    from sumo_scenarios.handmade import straight_roadmap

    page = (ROOT / "docs" / "planners.md").read_text()
    code = page.split("```python\n", 1)[1].split("```", 1)[0]
    assert 15 <= len(code.strip().splitlines()) <= 30
    (tmp_path / "my_planners.py").write_text(code)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, "my_planners", raising=False)
    spec = parse_planner("my_planners:Cruise(speed_mps=6)")
    check_planner(spec)
    traj = spec.make().plan(make_scene(straight_roadmap(), ego=(20.0, -1.6, 0.0, 10.0))).trajectory
    np.testing.assert_allclose(traj[:, 1], -1.6, atol=1e-9)  # on the lane's centre line
    np.testing.assert_allclose(traj[:, 3], np.maximum(6.0, 10.0 - 0.1 * np.arange(1, 31)))  # 1 m/s^2 down to 6


@pytest.mark.sumo
def test_a_planner_of_a_test_module_runs_in_eval_with_two_workers_report_and_render(tiny_cache, tmp_path):
    out = tmp_path / "out"
    planner = f"{HERE}:Straight(speed_mps=9)"
    eval_cmd = [str(CONPLAN), "--cache", str(tiny_cache), "eval", "--scenarios", "tiny-cross/v00_WE@1.0",
                "--planners", planner, "--traffic", "replay,reactive", "--workers", "2", "--out", str(out)]
    done = subprocess.run(eval_cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    rows = pd.read_parquet(out / "episodes.parquet")
    assert len(rows) == 2 and (rows["status"] == "ok").all(), rows[["key", "error"]]
    assert set(rows["planner"]) == {planner} and (rows["distance_m"] > 50).all()
    # From another folder: report and render re-run the episodes, importing the module from its folder.
    for cmd in (["report", str(out), "--snapshots", "1"],
                ["render", "--episode", f"{out}:{rows['key'].iloc[0]}", "--out", str(tmp_path / "f.png")]):
        done = subprocess.run([str(CONPLAN), "--cache", str(tiny_cache), *cmd], cwd=tmp_path,
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
    assert "re-ran it from its spec" in done.stdout and (tmp_path / "f.png").is_file()


@pytest.mark.sumo
def test_a_planner_of_a_test_module_runs_on_ray(tiny_cache, tmp_path):
    pytest.importorskip("ray")
    config = BatchConfig(scenarios="tiny-cross/v00_WE@1.0", planners=parse_planners(f"{HERE}:Straight"),
                         traffic=("replay",), cache=str(tiny_cache))
    rows = run_batch(config, tmp_path, RunOptions(backend="ray", workers=1, progress=False))
    assert (rows["status"] == "ok").all(), rows["error"].tolist()
