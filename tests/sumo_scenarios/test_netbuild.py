import numpy as np
import pytest

from sumo_scenarios.errors import DataError
from sumo_scenarios.netbuild import build_plain_net, run_netconvert
from sumo_scenarios.roadmap import load_roadmap

NODES = [{"id": "a", "x": 1000.0, "y": 2000.0}, {"id": "b", "x": 1100.0, "y": 2000.0}]


@pytest.mark.sumo
def test_plain_net_keeps_dataset_coordinates(tmp_path):
    edges = [{"id": "ab", "from": "a", "to": "b", "numLanes": 2, "speed": 13.89}]
    net = build_plain_net(NODES, edges, tmp_path / "line.net.xml")
    rm = load_roadmap(net)  # raises when the net offset is not 0,0
    lanes = sorted(lid for lid in rm.lanes if not lid.startswith(":"))
    assert lanes == ["ab_0", "ab_1"]
    shape = rm.lanes["ab_0"].shape
    # No normalisation: the lane runs from x=1000 to x=1100, just south of y=2000 (right-hand traffic).
    assert shape[:, 0].min() == pytest.approx(1000.0, abs=1.0)
    assert shape[:, 0].max() == pytest.approx(1100.0, abs=1.0)
    assert np.all(shape[:, 1] < 2000.0) and np.all(shape[:, 1] > 1990.0)
    assert rm.lanes["ab_0"].speed_limit_mps == pytest.approx(13.89)


@pytest.mark.sumo
def test_plain_net_escapes_attribute_values_and_writes_lanes(tmp_path):
    edges = [{"id": "ab", "from": "a", "to": "b", "numLanes": 2, "name": 'Main & <1st> "St"',
              "shape": [(1000.0, 2000.0), (1050.0, 2010.0), (1100.0, 2000.0)],
              "lanes": [{"index": 0, "allow": "pedestrian", "width": 2.0}]}]
    net = build_plain_net(NODES, edges, tmp_path / "bent.net.xml", extra_args=["--output.street-names"])
    text = net.read_text()
    assert 'name="Main &amp; &lt;1st&gt; &quot;St&quot;"' in text
    rm = load_roadmap(net)
    assert rm.lanes["ab_0"].allowed == frozenset({"pedestrian"})
    assert rm.lanes["ab_0"].width_m == pytest.approx(2.0)
    assert rm.lanes["ab_1"].shape[:, 1].max() > 2005.0  # follows the bent shape


def test_descriptions_are_checked_before_netconvert_runs(tmp_path):
    with pytest.raises(DataError, match=r"edges\[0\]\.to"):
        build_plain_net(NODES, [{"id": "ax", "from": "a", "to": "x"}], tmp_path / "bad.net.xml")
    with pytest.raises(DataError, match=r"nodes\[1\]\.y"):
        build_plain_net([NODES[0], {"id": "b", "x": 1}], [], tmp_path / "bad.net.xml")


@pytest.mark.sumo
def test_netconvert_failure_names_input_and_error_and_leaves_nothing(tmp_path):
    nod = tmp_path / "broken.nod.xml"
    nod.write_text('<nodes><node id="a" x="0" y="0"/><node id="b" x="oops" y="0"/></nodes>')
    out = tmp_path / "out" / "broken.net.xml"
    with pytest.raises(DataError) as err:
        run_netconvert(["--node-files", str(nod)], out)
    msg = str(err.value)
    assert str(nod) in msg
    assert "Error" in msg
    assert list(out.parent.iterdir()) == []
