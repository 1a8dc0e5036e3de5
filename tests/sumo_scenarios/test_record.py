import numpy as np
import pandas as pd
import pytest

from sumo_scenarios.errors import DataError
from sumo_scenarios.log import validate_log
from sumo_scenarios.netbuild import build_plain_net
from sumo_scenarios.record import fcd_to_log, random_trips, read_vtypes, record_log, sumo_command

FCD = """<?xml version="1.0"?>
<fcd-export>
  <timestep time="0.00">
    <vehicle id="east" x="10.0" y="0.0" angle="90.0" type="car4" speed="5.0"/>
    <vehicle id="north" x="0.0" y="20.0" angle="0.0" type="DEFAULT_VEHTYPE" speed="3.0"/>
    <person id="walker" x="5.0" y="5.0" angle="180.0" type="DEFAULT_PEDTYPE" speed="1.2" vehicle=""/>
    <person id="rider" x="10.0" y="0.0" angle="90.0" type="DEFAULT_PEDTYPE" speed="5.0" vehicle="east"/>
  </timestep>
  <timestep time="0.10">
    <vehicle id="east" x="10.5" y="0.0" angle="90.0" type="car4" speed="5.0"/>
  </timestep>
</fcd-export>
"""


def _write(path, text):
    path.write_text(text)
    return path


def test_sumo_command_is_headless_deterministic_and_keeps_stuck_vehicles():
    args = sumo_command("n.net.xml", ["a.rou.xml", "b.rou.xml"], "fcd.xml", duration_s=12, seed=7, step_s=0.1)
    opts = {a: args[i + 1] for i, a in enumerate(args[:-1]) if a.startswith("--")}
    assert opts["--route-files"] == "a.rou.xml,b.rou.xml"
    assert (opts["--begin"], opts["--end"], opts["--step-length"], opts["--seed"]) == ("0", "12", "0.1", "7")
    assert opts["--fcd-output"] == "fcd.xml"
    assert opts["--collision.action"] == "warn"
    assert opts["--time-to-teleport"] == "-1"
    assert "--no-step-log" in args


def test_vtypes_take_their_sizes_or_sumo_defaults(tmp_path):
    routes = _write(tmp_path / "r.rou.xml", """<routes>
        <vType id="car4" length="4.0" width="1.7"/>
        <vTypeDistribution id="mix"><vType id="lorry" vClass="trailer"/></vTypeDistribution>
        <vType id="moto" vClass="moped" width="0.7"/>
        <vType id="walker" vClass="pedestrian"/>
    </routes>""")
    vt = read_vtypes([routes])
    assert vt["car4"] == ("car", 4.0, 1.7)  # no vClass: passenger
    assert vt["lorry"] == ("truck", 16.5, 2.55)
    assert vt["moto"] == ("motorcycle", 2.1, 0.7)
    assert vt["walker"] == ("pedestrian", 0.5, 0.5)
    assert vt["DEFAULT_VEHTYPE"] == ("car", 5.0, 1.8)
    assert vt["DEFAULT_BIKETYPE"] == ("bicycle", 1.6, 0.65)


@pytest.mark.parametrize("vtype, field", [('<vType id="t" vClass="rail"/>', "vType t.vClass"),
                                          ('<vType id="w" width="wide"/>', "vType w.width"),
                                          ('<vType id="z" length="0"/>', "vType z.length")])
def test_bad_vtypes_name_the_file_and_type(tmp_path, vtype, field):
    routes = _write(tmp_path / "bad.rou.xml", f"<routes>{vtype}</routes>")
    with pytest.raises(DataError, match=field) as err:
        read_vtypes([routes])
    assert "bad.rou.xml" in str(err.value)


def test_fcd_becomes_box_centres_in_radians(tmp_path):
    fcd = _write(tmp_path / "fcd.xml", FCD)
    vt = {"car4": ("car", 4.0, 1.8), "DEFAULT_VEHTYPE": ("car", 5.0, 1.8), "DEFAULT_PEDTYPE": ("pedestrian", 0.5, 0.5)}
    log = fcd_to_log(fcd, vt, 0.1)
    validate_log(log)
    rows = {(r.agent_id, r.frame): r for r in log.itertuples()}
    east = rows[("east", 0)]
    # Front bumper at x=10 heading east (90 navigational degrees): the centre is half a length behind.
    assert (east.x, east.y, east.heading, east.length) == pytest.approx((8.0, 0.0, 0.0, 4.0))
    north = rows[("north", 0)]
    assert (north.x, north.y, north.heading) == pytest.approx((0.0, 17.5, np.pi / 2))
    walker = rows[("walker", 0)]
    assert walker.kind == "pedestrian" and walker.heading == pytest.approx(-np.pi / 2)
    assert (walker.x, walker.y, walker.length, walker.width) == pytest.approx((5.0, 5.25, 0.5, 0.5))
    assert ("rider", 0) not in rows  # inside vehicle "east": not a second agent at the same place
    assert rows[("east", 1)].t == pytest.approx(0.1)
    assert len(log) == 4


def test_fcd_with_an_undefined_type_is_rejected(tmp_path):
    fcd = _write(tmp_path / "fcd.xml", FCD)
    with pytest.raises(DataError, match="car4"):
        fcd_to_log(fcd, {"DEFAULT_VEHTYPE": ("car", 5.0, 1.8), "DEFAULT_PEDTYPE": ("pedestrian", 0.5, 0.5)}, 0.1)


@pytest.fixture(scope="module")
def line_net(tmp_path_factory):
    """A 300 m road A -> B -> C, one lane each way, so that random trips have a start and an end."""
    nodes = [{"id": "A", "x": 0, "y": 0}, {"id": "B", "x": 150, "y": 0}, {"id": "C", "x": 300, "y": 0}]
    edges = [{"id": f"{a}{b}", "from": a, "to": b, "speed": 13.89} for a, b in ("AB", "BC", "CB", "BA")]
    return build_plain_net(nodes, edges, tmp_path_factory.mktemp("line") / "line.net.xml",
                           extra_args=["--no-turnarounds"])


@pytest.mark.sumo
def test_record_log_converts_vehicles_and_persons(tmp_path, line_net):
    routes = _write(tmp_path / "r.rou.xml", """<routes>
        <vType id="lorry" vClass="truck" length="8.0" sigma="0"/>
        <person id="p" depart="0"><walk edges="AB BC"/></person>
        <vehicle id="t" type="lorry" depart="0"><route edges="AB BC"/></vehicle>
        <vehicle id="c" depart="2"><route edges="CB BA"/></vehicle>
    </routes>""")
    log = record_log(line_net, [routes], duration_s=6, seed=3)
    assert validate_log(log).equals(log)
    kinds = log.groupby("agent_id")["kind"].first().to_dict()
    assert kinds == {"c": "car", "p": "pedestrian", "t": "truck"}
    sizes = log.groupby("agent_id")[["length", "width"]].first()
    assert tuple(sizes.loc["t"]) == (8.0, 2.4)  # width: SUMO's truck default
    assert log["frame"].max() == 59 and log["t"].max() == pytest.approx(5.9)
    t0 = log[(log.agent_id == "t") & (log.frame == 0)].iloc[0]
    # Inserted with its rear at the start of lane AB_0 (x ~ 0): the centre is half its length ahead.
    assert t0.x == pytest.approx(4.0, abs=0.3) and t0.heading == pytest.approx(0.0)
    c = log[log.agent_id == "c"]
    assert np.allclose(c.heading, np.pi) or np.allclose(c.heading, -np.pi)
    again = record_log(line_net, [routes], duration_s=6, seed=3)
    pd.testing.assert_frame_equal(log, again)


@pytest.mark.sumo
def test_random_trips_give_routes_that_record(tmp_path, tiny_net):
    routes = random_trips(tiny_net, tmp_path / "random.rou.xml", duration_s=10, period_s=2, seed=5)
    text = routes.read_text()
    assert text.count("<vehicle ") == 5 and 'vClass="passenger"' in text
    assert [p.name for p in tmp_path.iterdir()] == ["random.rou.xml"]  # no trip files left behind
    again = random_trips(tiny_net, tmp_path / "again.rou.xml", duration_s=10, period_s=2, seed=5)
    assert _routes_only(again.read_text()) == _routes_only(text)
    log = record_log(tiny_net, [routes], duration_s=20, seed=5)
    assert set(log["kind"]) == {"car"} and log["agent_id"].nunique() == 5


def _routes_only(text):
    """The file without its header comments (they hold the date and the paths)."""
    return text[text.index("<routes"):]


@pytest.mark.sumo
def test_random_trips_without_routable_trips_name_the_net(tmp_path, line_net):
    # On a plain line without turnarounds every trip is between fringe edges, which randomTrips avoids.
    with pytest.raises(DataError, match="line.net.xml"):
        random_trips(line_net, tmp_path / "r.rou.xml", duration_s=10, period_s=2, seed=5)
    assert not (tmp_path / "r.rou.xml").exists()
