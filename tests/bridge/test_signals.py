"""Traffic lights end to end on a straight road with one light at x = 0 (red 0-20 s, green 20-40 s,
amber 40-43 s): the scene carries the light, idm and pdm stop for red, a planner that drives on is
scored red_light and unsuccessful, and a signal log replaces the net's program."""

import numpy as np
import pandas as pd
import pytest

from bridge.episode import EpisodeConfig, run_episode
from eval.planner_lookup import make_planner
from tests.bridge.handmade import make_recording, straight_track

pytestmark = pytest.mark.sumo

STOP_LINE_X_M = 0.0
EGO_LENGTH_M = 4.5


@pytest.fixture(scope="module")
def approach(signal_net, tmp_path_factory):
    """The ego's log drives at 10 m/s from x = -110 through the light at t = 11 s (on red)."""
    rows = straight_track("ego", -110.0, -1.6, 10.0, 14.0)
    return make_recording(tmp_path_factory.mktemp("red") / "hand", signal_net, rows, end_s=12.0)


class SceneRecorder:
    """Drives like idm and keeps the signals of every scene it is given."""

    def __init__(self):
        self.inner = make_planner("idm", {})
        self.seen = []

    def reset(self, scenario, recording):
        self.inner.reset(scenario, recording)

    def plan(self, scene):
        self.seen.append((scene.time_s, scene.signals))
        return self.inner.plan(scene)


def front_x(result) -> np.ndarray:
    states = result.trace.ego_states
    return states[:, 0] + EGO_LENGTH_M / 2.0 * np.cos(states[:, 2])


def test_the_scene_holds_the_light_its_state_and_the_time_to_its_switch(approach):
    rec = SceneRecorder()
    run_episode(approach, approach.scenarios[0], rec, EpisodeConfig(traffic="replay"))
    t, signals = rec.seen[0]
    assert signals.tls_ids == ("C",) and signals.from_lanes == ("W2C_0",) and signals.to_lanes == ("C2E_0",)
    assert signals.states == "r"
    assert signals.time_to_switch_s[0] == pytest.approx(20.0 - t, abs=0.11)
    np.testing.assert_allclose(signals.stop_xy[0], [STOP_LINE_X_M, -1.6], atol=1e-6)
    assert list(signals.on_route(approach.scenarios[0].route_lanes)) == [0]


@pytest.mark.parametrize("planner", ["idm", "pdm"])
def test_idm_and_pdm_stop_at_the_red_light(approach, planner):
    result = run_episode(approach, approach.scenarios[0], make_planner(planner, {}),
                         EpisodeConfig(traffic="replay", keep_trace=True))
    front = front_x(result)
    assert front.max() < STOP_LINE_X_M and front.max() > STOP_LINE_X_M - 6.0  # waits at the line
    assert result.trace.ego_states[-1, 3] < 1.0  # still creeping up to its stop
    assert not result.metrics["red_light"] and result.metrics["red_light_crossings"] == 0


@pytest.mark.parametrize("planner", ["constant-velocity", "expert"])
def test_driving_through_the_red_light_is_scored_red_light_and_unsuccessful(approach, planner):
    result = run_episode(approach, approach.scenarios[0], make_planner(planner, {}),
                         EpisodeConfig(traffic="replay", keep_trace=True))
    m = result.metrics
    assert front_x(result).max() > STOP_LINE_X_M
    assert m["red_light"] and m["red_light_crossings"] == 1 and not m["success"]
    assert not m["collision"] and not m["offroad"] and m["arrival_step"] >= 0  # it arrived, on red
    assert m["first_red_light_step"] == pytest.approx((-EGO_LENGTH_M / 2 + 110.0) / 1.0 - 10, abs=1.5)


def test_a_signal_log_replaces_the_program_of_the_net(signal_net, tmp_path):
    rows = straight_track("ego", -110.0, -1.6, 10.0, 14.0)
    green = pd.DataFrame({"t": [0.0], "tls_id": ["C"], "state": ["G"]})
    rec = make_recording(tmp_path / "hand", signal_net, rows, end_s=12.0, signals=green)
    assert rec.signals.state("C", 5.0) == "G"
    for planner in ("constant-velocity", "idm"):
        result = run_episode(rec, rec.scenarios[0], make_planner(planner, {}), EpisodeConfig(traffic="replay",
                                                                                              keep_trace=True))
        assert front_x(result).max() > STOP_LINE_X_M and not result.metrics["red_light"], planner
        assert set(result.trace.signal_states.ravel()) == {"G"}
