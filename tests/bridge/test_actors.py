import numpy as np
import pytest

from bridge.actors import Actors
from bridge.session import SumoSession

pytestmark = pytest.mark.sumo


@pytest.mark.parametrize("heading_deg", [0.0, 30.0, 90.0, 135.0, 180.0, -60.0, -90.0])
def test_sumo_reports_the_logged_box_centre(tiny_net, heading_deg):
    # On the road, off the road, and inside the junction.
    places = np.array([[-60.0, -1.6], [10.0, 40.0], [1.0, 1.0]])
    heading = np.radians(heading_deg)
    with SumoSession(tiny_net) as session:
        actors = Actors(session.api)
        ids = [f"a{i}" for i in range(len(places))]
        for i, agent_id in enumerate(ids):
            actors.add(agent_id, "car" if i else "truck", 4.5 + 3 * (i == 0), 1.8, 5.0, ["W2C"], 5.0)
        states = np.column_stack([places, np.full(len(places), heading), np.full(len(places), 5.0)])
        for _ in range(3):
            actors.move(ids, states)
            session.api.simulationStep()
        read = dict(zip(*actors.read(), strict=True))
    for i, agent_id in enumerate(ids):
        got = read[agent_id]
        assert np.hypot(*(got[:2] - places[i])) < 0.01
        assert abs(np.angle(np.exp(1j * (got[2] - heading)))) < 1e-6
        assert got[3] == pytest.approx(5.0)


def test_a_ghost_added_without_read_back_is_present_with_no_state(tiny_net):
    with SumoSession(tiny_net) as session:
        actors = Actors(session.api)
        actors.add("kept", "car", 4.5, 1.8, 5.0, ["W2C"], 5.0, read_back=False)
        actors.add("read", "car", 4.5, 1.8, 5.0, ["W2C"], 5.0)
        actors.move(["kept", "read"], np.array([[-60.0, -1.6, 0.0, 5.0], [-30.0, -1.6, 0.0, 5.0]]))
        session.api.simulationStep()
        read = dict(zip(*actors.read(), strict=True))
        actors.remove("kept")
        actors.remove("read")
        session.api.simulationStep()
        assert actors.read()[0] == []
    assert set(read) == {"kept", "read"}
    assert np.isnan(read["kept"]).all()
    assert np.hypot(*(read["read"][:2] - [-30.0, -1.6])) < 0.01
