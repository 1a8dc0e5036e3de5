"""Authoring a recording from a net and demand, as a user with a netedit net, a .sumocfg of their own
or SUMO's example worlds would."""

import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from sumo_scenarios.author import author_recording
from sumo_scenarios.check import check_recording
from sumo_scenarios.errors import DataError
from sumo_scenarios.record import read_vtypes
from sumo_scenarios.recording import load_recording
from sumo_scenarios.tiny import write_tiny_routes

pytestmark = pytest.mark.sumo


def test_routes_become_a_recording_with_scenarios(tmp_path, tiny_net):
    routes = write_tiny_routes(tmp_path / "tiny.rou.xml")
    result = author_recording(tiny_net, tmp_path / "mine", duration_s=40.0, route_files=[routes], split="test")
    rec = result.recording
    assert rec.meta.id == "mine" and rec.meta.traffic == "generated" and rec.meta.split == "test"
    assert len(rec.scenarios) > 0
    assert result.report.quality.inside_share >= 0.99
    assert check_recording(rec.root).ok


def test_random_trips_are_deterministic(tmp_path, tiny_net):
    a = author_recording(tiny_net, tmp_path / "a", duration_s=30.0, random_demand=True, seed=5).recording
    b = author_recording(tiny_net, tmp_path / "b", duration_s=30.0, random_demand=True, seed=5).recording
    assert a.log.equals(b.log)
    assert a.log["agent_id"].nunique() > 3


@pytest.mark.parametrize("demand", [{}, {"route_files": ["x.rou.xml"], "random_demand": True}])
def test_demand_must_be_one_or_the_other(tmp_path, tiny_net, demand):
    with pytest.raises(DataError, match="either route files or random trips"):
        author_recording(tiny_net, tmp_path / "x", duration_s=10.0, **demand)
    assert not (tmp_path / "x").exists()


def test_missing_net_is_named(tmp_path):
    with pytest.raises(DataError, match="nothere.net.xml"):
        author_recording(tmp_path / "nothere.net.xml", tmp_path / "x", duration_s=10.0, random_demand=True)


TRUCK_ROUTES = """<routes>
    <vType id="heavy" length="12.0" width="2.5" carFollowModel="Krauss" sigma="0.5" accel="1.0" decel="3.0"/>
    <vType id="car" vClass="passenger" length="4.5" width="1.8" sigma="0"/>
    <flow id="cars" type="car" begin="0" end="60" period="3" departSpeed="max"><route edges="W2C C2E"/></flow>
    <flow id="trucks" type="heavy" begin="1" end="60" period="6" departSpeed="max"><route edges="E2C C2W"/></flow>
</routes>
"""
CONFIG = """<configuration>
    <input><net-file value="net/tiny.net.xml"/><route-files value="demand.rou.xml"/></input>
    <time><begin value="5"/><end value="75"/><step-length value="0.2"/></time>
</configuration>
"""


@pytest.fixture(scope="module")
def truck_world(tiny_net, tmp_path_factory):
    """A user's folder: a .sumocfg naming (relatively) the tiny net and a truck vType without a vClass."""
    import shutil

    world = tmp_path_factory.mktemp("world")
    (world / "net").mkdir()
    shutil.copyfile(tiny_net, world / "net" / "tiny.net.xml")
    (world / "demand.rou.xml").write_text(TRUCK_ROUTES)
    (world / "sim.sumocfg").write_text(CONFIG)
    return world


def test_a_sumocfg_is_authored_with_its_begin_its_vtypes_and_the_family_of_its_folder(truck_world, tmp_path,
                                                                                      monkeypatch, capsys):
    from eval.cli import main

    monkeypatch.chdir(truck_world)
    out = tmp_path / "mine" / "trucks"
    assert main(["scenarios", "author", "--config", "sim.sumocfg", "--warmup", "10", "--out", str(out)]) == 0
    rec = load_recording(out)
    assert rec.meta.family == "mine" and "family mine" in capsys.readouterr().out
    log = rec.log
    assert log["t"].min() == pytest.approx(15.0) and log["t"].max() <= 75.0  # begin 5 + 10 s warm-up, to the end
    trucks = log[log["vtype"] == "heavy"]
    assert len(trucks) and set(trucks["kind"]) == {"truck"} and set(trucks["length"]) == {12.0}
    assert set(log[log["vtype"] == "car"]["kind"]) == {"car"}
    kept = ET.parse(rec.additional_path).getroot()
    heavy = next(v for v in kept.iter("vType") if v.get("id") == "heavy")
    assert (heavy.get("carFollowModel"), heavy.get("sigma")) == ("Krauss", "0.5")
    assert rec.vtypes()[trucks["agent_id"].iloc[0]] == "heavy"


def test_reactive_traffic_keeps_the_recorded_vtype(truck_world, tmp_path):
    from bridge.episode import EpisodeConfig, run_episode
    from eval.planner_lookup import make_planner

    rec = author_recording(truck_world / "net" / "tiny.net.xml", tmp_path / "fam" / "trucks", duration_s=50.0,
                           route_files=[truck_world / "demand.rou.xml"], warmup_s=5.0).recording
    trucks = set(rec.log[rec.log["vtype"] == "heavy"]["agent_id"])
    scenario = next(sc for sc in rec.scenarios if sc.ego_id not in trucks)
    fcd = tmp_path / "ep.fcd.xml"
    result = run_episode(rec, scenario, make_planner("idm", {}), EpisodeConfig(traffic="reactive", fcd_file=fcd))
    assert result.handed_over > 0
    types = {(el.get("id"), el.get("type")) for _, el in ET.iterparse(fcd) if el.tag == "vehicle"}
    driven = {vid for vid, t in types if t.split("@")[0] == "heavy"}
    assert driven and driven <= trucks  # released trucks drive as the user's 'heavy' type (Krauss, sigma 0.5)
    from eval.batch import BatchConfig, episode_specs, parse_planners

    config = BatchConfig(scenarios=str(rec.root), planners=parse_planners("idm"), traffic=("replay", "reactive"),
                         seeds=(0, 1), cache=str(tmp_path))
    seeds = {(s.traffic, s.seed) for s in episode_specs(config) if s.scenario_id == scenario.id}
    assert seeds == {("replay", 0), ("reactive", 0), ("reactive", 1)}  # its own drivers dawdle: the seed matters


def test_too_little_demand_is_refused_saying_what_to_change(tmp_path, tiny_net):
    routes = write_tiny_routes(tmp_path / "tiny.rou.xml")
    with pytest.raises(DataError, match="scenarios.*--duration"):
        author_recording(tiny_net, tmp_path / "x" / "short", duration_s=4.0, route_files=[routes])
    assert not (tmp_path / "x" / "short").exists()


def test_sumos_own_examples_and_a_netgenerate_net_with_lights_are_authored_and_evaluated(tmp_path, monkeypatch):
    import subprocess

    import sumo

    from eval.batch import BatchConfig, RunOptions, parse_planners, run_batch
    from sumo_scenarios.netbuild import sumo_binary

    game = Path(sumo.SUMO_HOME) / "tools" / "game"
    cache = tmp_path / "cache"
    cross = _author_config(game / "cross.sumocfg", cache / "sumo" / "cross", duration_s=40.0, warmup_s=20.0)
    ramp = _author_config(game / "ramp.sumocfg", cache / "sumo" / "ramp", duration_s=30.0, warmup_s=30.0)
    monkeypatch.chdir(tmp_path)  # a relative net with random trips
    subprocess.run([sumo_binary("netgenerate"), "--grid", "--grid.number", "3", "--grid.length", "120",
                    "--default-junction-type", "traffic_light", "--no-turnarounds", "-o", "grid.net.xml"],
                   check=True, capture_output=True)
    grid = author_recording("grid.net.xml", cache / "sumo" / "grid", duration_s=40.0, random_demand=True,
                            random_trips_options=["--fringe-factor", "10"], warmup_s=20.0, seed=1).recording
    for rec in (cross, ramp, grid):
        assert rec.scenarios and rec.meta.family == "sumo"
    assert cross.signals is not None and grid.signals is not None and len(grid.roadmap.signal_links) > 0
    kinds = {vtype: kind for vtype, (kind, _, _) in read_vtypes([game / "cross" / "cross.rou.xml"]).items()}
    assert (kinds["passenger"], kinds["bus"], kinds["truck/trailer"]) == ("car", "bus", "truck")  # no vClass given
    assert {"bus", "car"} <= set(cross.log["kind"])
    selection = ",".join(rec.scenarios[0].id for rec in (cross, ramp, grid))
    rows = run_batch(BatchConfig(scenarios=selection, planners=parse_planners("idm,pdm"),
                                 traffic=("replay", "reactive"), cache=str(cache)),
                     tmp_path / "out", RunOptions(progress=False))
    assert len(rows) == 12 and (rows["status"] == "ok").all(), rows[["key", "error"]]
    assert not rows["red_light"].any()


def _author_config(config, out, **options):
    """A recording of a .sumocfg as `conplan scenarios author --config` makes it."""
    from sumo_scenarios.sumo_config import read_sumo_config

    c = read_sumo_config(config)
    return author_recording(c.net_file, out, route_files=c.route_files, additional_files=c.additional_files,
                            begin_s=c.begin_s, **options).recording
