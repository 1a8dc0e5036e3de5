"""Episode frames drawn from hand-built steps on the tiny intersection's net."""

from pathlib import Path

import numpy as np
import pytest

from eval.render import (
    ATTENTION_MIN_RADIUS_M,
    ATTENTION_RADIUS_M,
    COLOURS,
    SIGNAL_COLOURS,
    EpisodeCanvas,
    LoadedEpisode,
    attention_radius_m,
    parse_episode_ref,
    render_frames,
    signal_bars,
    snapshot_step,
    write_gif,
)
from eval.store import EpisodeSteps
from sumo_scenarios.errors import DataError

pytestmark = pytest.mark.sumo  # the tiny net is built with netconvert

STEPS = 5


def _rgb(hex_colour: str) -> np.ndarray:
    return np.array([int(hex_colour[i: i + 2], 16) for i in (1, 3, 5)])


def _pixels(image: np.ndarray, hex_colour: str, tolerance: int = 30) -> int:
    """Pixels of about this colour left of the colour bar (which holds every constraint colour)."""
    scene = image[:, : int(image.shape[1] * 0.84)].astype(int)
    return int((np.abs(scene - _rgb(hex_colour)).max(axis=-1) <= tolerance).sum())


def hand_steps(lane_y: float, attention: bool) -> EpisodeSteps:
    """The ego driving east at 10 m/s with an agent 15 m ahead; one plan of three candidates (c = 0,
    0.5, 1) at step 1, attending to the agent (0.6) and to nothing else."""
    t = np.arange(STEPS) * 0.1
    ego = np.stack([-60 + 10 * t, np.full(STEPS, lane_y), np.zeros(STEPS), np.full(STEPS, 10.0)], axis=-1)
    agent = ego.copy()
    agent[:, 0] += 15.0
    cand = np.zeros((1, 3, 30, 4))
    cand[0, :, :, 0] = ego[1, 0] + np.arange(1, 31) * 1.0
    cand[0, :, :, 1] = lane_y + np.array([-3.0, 0.0, 3.0])[:, None]
    return EpisodeSteps(
        time_s=t, ego_states=ego, ego_size=np.array([4.5, 1.8]), agent_ids=np.array(["ahead"]),
        agent_states=agent[None], agent_valid=np.ones((1, STEPS), bool), agent_sizes=np.array([[4.5, 1.8]]),
        plan_steps=np.array([1]), candidates=cand, n_candidates=np.array([3]), rewards=np.zeros((1, 3)),
        constraints=np.array([[0.0, 0.5, 1.0]]), probabilities=np.full((1, 3), 1 / 3), chosen=np.array([2]),
        planning_time_ms=np.array([1.0]),
        attention_ids=np.array([["ahead", ""]]) if attention else np.array([["", ""]]),
        attention_weights=np.array([[0.6, np.nan]]) if attention else np.full((1, 2), np.nan))


@pytest.fixture(scope="module")
def roadmap(tiny_net):
    from sumo_scenarios.roadmap import load_roadmap

    return load_roadmap(tiny_net)


@pytest.fixture(scope="module")
def eastbound_lane_y(roadmap) -> float:
    """The y of the eastbound lane W2C_0, a straight lane along x."""
    return float(roadmap.lanes["W2C_0"].shape[0, 1])


def test_frame_draws_candidates_by_constraint_and_circles_the_attended_agent(roadmap, eastbound_lane_y):
    image = EpisodeCanvas(hand_steps(eastbound_lane_y, attention=True), roadmap, "hand").frame(2)
    assert image.ndim == 3 and image.shape[2] == 3 and image.dtype == np.uint8
    assert _pixels(image, COLOURS["attention"]) > 50
    assert _pixels(image, COLOURS["ego"]) > 20 and _pixels(image, COLOURS["agent"]) > 20
    assert _pixels(image, "#a50026") > 20  # RdYlGn at c = 0: the violating candidate is red
    plain = EpisodeCanvas(hand_steps(eastbound_lane_y, attention=False), roadmap, "hand").frame(2)
    assert _pixels(plain, COLOURS["attention"]) == 0


def test_frames_before_the_first_plan_have_no_candidates(roadmap, eastbound_lane_y):
    canvas = EpisodeCanvas(hand_steps(eastbound_lane_y, attention=True), roadmap)
    assert _pixels(canvas.frame(0), "#a50026") == 0
    assert _pixels(canvas.frame(1), "#a50026") > 20  # the canvas removed nothing it should keep


def test_gif_holds_every_kth_frame(tmp_path, roadmap, eastbound_lane_y):
    import imageio.v3 as iio

    episode = LoadedEpisode(hand_steps(eastbound_lane_y, attention=True), roadmap, "hand", rerun=False)
    frames = render_frames(episode, every=2)
    assert len(frames) == 3  # steps 0, 2, 4
    path = write_gif(frames, tmp_path / "ep.gif")
    assert iio.imread(path).shape == (3, *frames[0].shape)


def test_snapshot_step_and_episode_refs(eastbound_lane_y):
    steps = hand_steps(eastbound_lane_y, attention=False)
    assert snapshot_step(steps, first_collision_step=2) == 3  # counted from the take-over at step 1
    assert snapshot_step(steps) == 2
    assert parse_episode_ref("/a:b/out:key__s0") == (Path("/a:b/out"), "key__s0")
    with pytest.raises(DataError):
        parse_episode_ref("no-key")


def test_more_attention_draws_a_larger_circle():
    assert attention_radius_m(0.04, 0.04) == ATTENTION_RADIUS_M
    assert attention_radius_m(0.01, 0.04) == pytest.approx(ATTENTION_RADIUS_M / 2)  # a quarter of the area
    assert attention_radius_m(0.0001, 0.04) == ATTENTION_MIN_RADIUS_M


def test_traffic_lights_are_drawn_in_the_colour_of_their_state(signal_net):
    import dataclasses

    from sumo_scenarios.roadmap import load_roadmap

    roadmap = load_roadmap(signal_net)
    bars = signal_bars(roadmap)
    np.testing.assert_allclose(bars, [[[0.0, -1.6], [2.5, -1.6]]], atol=1e-6)  # from the stop line into the junction
    steps = hand_steps(-1.6, attention=False)
    ego = steps.ego_states + [45.0, 0.0, 0.0, 0.0]  # 15 m before the light, which is in view
    states = np.array([["r"], ["r"], ["y"], ["G"], ["G"]], dtype="U1")
    canvas = EpisodeCanvas(dataclasses.replace(steps, ego_states=ego, signal_states=states), roadmap)
    red, green = canvas.frame(0), canvas.frame(4)
    assert _pixels(red, SIGNAL_COLOURS["r"], 10) > 10 and _pixels(red, SIGNAL_COLOURS["G"], 10) == 0
    assert _pixels(green, SIGNAL_COLOURS["G"], 10) > 10 and _pixels(green, SIGNAL_COLOURS["r"], 10) == 0
