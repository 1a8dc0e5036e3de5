"""Closed-loop episodes on hand-built logs whose outcome is obvious, and on the tiny recording."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from bridge.episode import EpisodeConfig, run_episode
from planner.plan import Plan
from planner.rules.expert import ExpertPlanner
from sumo_scenarios.errors import DataError
from sumo_scenarios.recording import load_recording
from tests.bridge.handmade import make_recording, straight_track

pytestmark = pytest.mark.sumo

BRAKE_MPS2 = 5.0


class BrakingPlanner:
    """Brakes at BRAKE_MPS2 along its heading and stays stopped: the 'stopped ego' of the tests."""

    name = "braking"

    def reset(self, scenario, recording):
        pass

    def plan(self, scene):
        x, y, h, v = scene.ego_now
        out = []
        for _ in range(30):
            v = max(0.0, v - BRAKE_MPS2 * scene.dt_s)
            x, y = x + v * np.cos(h) * scene.dt_s, y + v * np.sin(h) * scene.dt_s
            out.append([x, y, h, v])
        return Plan.single(np.array(out))


@pytest.fixture
def follower_recording(tmp_path, tiny_net, southbound_lane_x):
    """The ego drives south at 8 m/s on a one-lane road with a car 15 m behind it, for 10 s."""
    south = -np.pi / 2
    rows = straight_track("ego", southbound_lane_x, 100.0, 8.0, 10.0, heading_rad=south)
    rows += straight_track("follower", southbound_lane_x, 115.0, 8.0, 10.0, heading_rad=south)
    return make_recording(tmp_path / "rec", tiny_net, rows, end_s=8.0)


def test_expert_under_replay_on_a_clean_log_has_no_collision_and_full_progress(follower_recording):
    scenario = follower_recording.scenarios[0]
    result = run_episode(follower_recording, scenario, ExpertPlanner(), EpisodeConfig(traffic="replay"))
    m = result.metrics
    assert not m["collision"] and not m["offroad"] and not m["stuck"]
    assert m["progress"] == pytest.approx(1.0)
    assert m["success"]
    assert m["distance_m"] == pytest.approx(8.0 * (scenario.end_s - scenario.start_s), rel=1e-6)


def test_expert_on_the_tiny_recording_is_clean(tiny_recording):
    for scenario in tiny_recording.scenarios[:3]:
        m = run_episode(tiny_recording, scenario, ExpertPlanner(), EpisodeConfig()).metrics
        assert not m["collision"], scenario.id
        assert m["progress"] == pytest.approx(1.0), scenario.id


def test_replayed_agent_driven_into_the_ego_is_a_collision(tmp_path, tiny_net, eastbound_lane_y):
    # A wrong-way car 30 m ahead of the ego on its lane; the gap closes at 16 m/s.
    rows = straight_track("ego", -100.0, eastbound_lane_y, 8.0, 8.0)
    rows += straight_track("ghost", -70.0, eastbound_lane_y, 8.0, 8.0, heading_rad=np.pi)
    rec = make_recording(tmp_path / "rec", tiny_net, rows, start_s=1.0, end_s=6.0)
    result = run_episode(rec, rec.scenarios[0], ExpertPlanner(), EpisodeConfig())
    m = result.metrics
    assert m["collision"] and m["collisions"] == 1 and not m["success"]
    # Contact when the centres are one car length apart: (30 - 4.5) / 16 = 1.59 s after t = 0,
    # i.e. 0.59 s after the planner took over at 1.0 s.
    assert m["first_collision_step"] == int(np.ceil((25.5 / 16 - 1.0) / 0.1 - 1e-9))
    assert m["at_fault_collision"]  # the ego's front hit it


def test_vehicle_behind_a_stopped_ego_brakes_when_reactive_and_hits_under_replay(follower_recording):
    scenario = follower_recording.scenarios[0]
    replay = run_episode(follower_recording, scenario, BrakingPlanner(), EpisodeConfig(traffic="replay"))
    reactive = run_episode(follower_recording, scenario, BrakingPlanner(), EpisodeConfig(traffic="reactive",
                                                                                          keep_trace=True))
    assert replay.metrics["collision"] and not replay.metrics["at_fault_collision"]  # hit from behind
    assert not reactive.metrics["collision"]
    assert reactive.handed_over == 1
    follower = reactive.trace.agent_ids.index("follower")
    speeds = reactive.trace.agent_states[follower, :, 3]
    assert speeds[-1] < 0.5 < 7.0 < speeds[0]  # SUMO's driver braked to a stop
    assert reactive.metrics["stuck"]  # the ego stood for more than 5 s while the expert drove


def test_same_seed_gives_identical_episodes(tiny_recording):
    scenario = tiny_recording.scenarios[0]
    config = EpisodeConfig(traffic="reactive", seed=3, keep_trace=True)
    a = run_episode(tiny_recording, scenario, BrakingPlanner(), config)
    b = run_episode(tiny_recording, scenario, BrakingPlanner(), config)
    assert a.metrics == b.metrics
    np.testing.assert_array_equal(a.trace.agent_states, b.trace.agent_states)
    np.testing.assert_array_equal(a.trace.ego_states, b.trace.ego_states)


def test_episode_needs_the_ego_over_the_whole_window(follower_recording):
    scenario = dataclasses.replace(follower_recording.scenarios[0], end_s=20.0)
    with pytest.raises(DataError, match="ego"):
        run_episode(follower_recording, scenario, ExpertPlanner(), EpisodeConfig())


def test_missing_net_file_names_the_file(follower_recording):
    follower_recording.net_path.unlink()
    with pytest.raises(DataError, match=r"tiny-cross\.net\.xml"):
        load_recording(follower_recording.root)


def test_log_without_a_column_names_the_file_and_the_column(follower_recording):
    path = follower_recording.root / "log.parquet"
    pd.read_parquet(path).drop(columns=["heading"]).to_parquet(path)
    with pytest.raises(DataError, match=r"log\.parquet.*'heading'"):
        _ = load_recording(follower_recording.root).log


def test_pdm_arriving_a_second_after_the_expert_is_a_success(tmp_path, tiny_net, eastbound_lane_y):
    # The expert drives at 18 m/s on a 13.89 m/s road; pdm keeps to the limit and arrives about 1 s
    # after the expert's end, inside the allowance of max(2 s, 25 % of 7 s).
    from planner.registry import make_planner

    rows = straight_track("ego", -110.0, eastbound_lane_y, 18.0, 12.0)
    rec = make_recording(tmp_path / "rec", tiny_net, rows, end_s=8.0)
    scenario = rec.scenarios[0]
    result = run_episode(rec, scenario, make_planner("pdm"), EpisodeConfig())
    m = result.metrics
    end_step = int(round(scenario.duration_s / 0.1))
    assert m["progress"] < 0.95  # behind the expert at its end: no success by the old rule
    assert 0.8 <= (m["arrival_step"] - end_step) * 0.1 <= 1.2
    assert m["success"]
    assert result.steps == m["arrival_step"]  # the episode ends on arrival


def test_arriving_after_the_allowance_is_no_success(tmp_path, tiny_net, eastbound_lane_y):
    from planner.registry import make_planner

    rows = straight_track("ego", -110.0, eastbound_lane_y, 28.0, 8.0)  # twice the limit
    rec = make_recording(tmp_path / "rec", tiny_net, rows, end_s=7.0)
    scenario = rec.scenarios[0]
    result = run_episode(rec, scenario, make_planner("pdm"), EpisodeConfig())
    assert not result.metrics["success"] and result.metrics["arrival_step"] == -1
    assert result.sim_time_s == pytest.approx(scenario.duration_s + scenario.allowance_s - 1.0)  # log ends at 8 s
