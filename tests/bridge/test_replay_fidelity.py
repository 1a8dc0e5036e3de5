"""Replaying real recorded traffic through SUMO keeps every agent where the log has it.

The NGSIM I-80 history: 200 recorded vehicles in stop-and-go traffic. Every contact between agents
that the bridge sees while replaying must be one that the log itself has (the file time-aligns
vehicles, so it does have contacts); the bridge must add none.
"""

from pathlib import Path

import numpy as np
import pytest

import sumo_scenarios
from bridge.episode import EpisodeConfig, run_episode
from planner.rules.expert import ExpertPlanner
from sumo_scenarios.convert.smarts import convert_smarts
from sumo_scenarios.extract import replay_scenario
from sumo_scenarios.geometry import boxes_overlap
from sumo_scenarios.tracks import tracks_from_log

pytestmark = [pytest.mark.sumo, pytest.mark.slow]

I80 = Path(sumo_scenarios.__file__).parent / "data" / "ngsim_i80"


def contacts(states, valid, sizes):
    """Set of (step, i, j) with i < j whose boxes overlap; states (A, S, 4)."""
    boxes = np.concatenate([states[..., :3], np.broadcast_to(sizes[:, None], states.shape[:-1] + (2,))], -1)
    boxes = np.where(valid[..., None], boxes, np.nan)
    per_step = np.swapaxes(boxes, 0, 1)  # (S, A, 5)
    hit = boxes_overlap(per_step[:, :, None], per_step[:, None, :])  # (S, A, A)
    s, i, j = np.nonzero(np.triu(hit, k=1))
    return set(zip(s.tolist(), i.tolist(), j.tolist(), strict=True))


def test_replay_adds_no_contact_the_log_does_not_have(tmp_path):
    shf = next(I80.glob("*.shf"))
    recording = convert_smarts(shf, I80 / "i80.net.xml", tmp_path / "i80", split="test").recording
    scenario = replay_scenario(recording.meta.id, recording.log, recording.roadmap)
    tracks = tracks_from_log(recording.log, scenario.start_s - scenario.history_s, scenario.end_s, 0.1)
    result = run_episode(recording, scenario, ExpertPlanner(), EpisodeConfig(keep_trace=True))
    trace = result.trace
    # Everyone, ego included, in the order of the trace's agents.
    sim_states = np.concatenate([trace.ego_states[None], trace.agent_states])
    sim_valid = np.concatenate([np.ones((1, len(trace.ego_states)), bool), trace.agent_valid])
    order = [tracks.ids.index(a) for a in (scenario.ego_id, *trace.agent_ids)]
    log_states, log_valid, sizes = tracks.states[order], tracks.valid[order], tracks.sizes[order]
    assert sim_valid.sum() == log_valid.sum()  # every logged agent was in SUMO at every logged step
    np.testing.assert_allclose(sim_states[sim_valid][:, :2], log_states[sim_valid][:, :2], atol=0.01)
    in_sim = contacts(sim_states, sim_valid, sizes)
    in_log = contacts(log_states, log_valid, sizes)
    assert in_sim <= in_log
    assert len(in_log) > 0  # the check above is not vacuous on this file
