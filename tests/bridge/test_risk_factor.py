"""The risk factor's broad phases (issue 11) change no figure: it equals a brute-force count over
every candidate, step and agent on dense random traces."""

import numpy as np
import pytest

from bridge.metrics import EpisodeTrace, agent_boxes, risk_factor
from sumo_scenarios.geometry import boxes_overlap, make_boxes

STEPS = 60
EGO_SIZE = np.array([4.5, 1.8])


def brute_force_risk(trace: EpisodeTrace) -> float:
    """The definition, with no broad phase: every candidate box at every step against every agent."""
    others = agent_boxes(trace.agent_states, trace.agent_valid, trace.agent_sizes)  # (A, S, 5)
    steps = others.shape[1]
    fractions = []
    for k, cand in zip(trace.plan_steps, trace.plan_candidates, strict=True):
        if k >= steps - 1:
            continue
        hit = np.zeros(len(cand), dtype=bool)
        for t in range(cand.shape[1]):
            if k + 1 + t >= steps:
                break
            ego = make_boxes(*cand[:, t, :3].T, *EGO_SIZE)  # (N, 5)
            hit |= boxes_overlap(ego[:, None], others[None, :, k + 1 + t]).any(axis=1)
        fractions.append(hit.mean())
    return float(np.mean(fractions))


def dense_trace(seed: int, n_agents: int = 40) -> EpisodeTrace:
    """Agents in an 80 x 30 m jam moving slowly, plans of 1 and of 15 candidates fanning out from the ego."""
    rng = np.random.default_rng(seed)
    t = np.arange(STEPS) * 0.1
    start = rng.uniform([0.0, -15.0], [80.0, 15.0], size=(n_agents, 2))
    speed = rng.uniform(0.0, 3.0, size=n_agents)
    heading = rng.normal(0.0, 0.3, size=n_agents)
    xy = start[:, None] + (speed[:, None] * t)[..., None] * np.stack([np.cos(heading), np.sin(heading)], -1)[:, None]
    states = np.concatenate([xy, np.broadcast_to(heading[:, None, None], (n_agents, STEPS, 1)),
                             np.broadcast_to(speed[:, None, None], (n_agents, STEPS, 1))], axis=-1)
    valid = rng.random((n_agents, STEPS)) > 0.1
    ego = np.column_stack([2.0 * t, np.zeros(STEPS), np.zeros(STEPS), np.full(STEPS, 2.0)])
    plan_steps, plans = [], []
    for k in range(0, STEPS, 3):
        n = 1 if k % 2 else 15
        yaw = np.linspace(-0.3, 0.3, n)[:, None] * np.arange(1, 31) * 0.1  # (N, 30)
        dist = rng.uniform(0.5, 3.0) * np.arange(1, 31) * 0.1
        cand = np.stack([ego[k, 0] + dist * np.cos(yaw), dist * np.sin(yaw), yaw, np.full_like(yaw, 2.0)], -1)
        plan_steps.append(k)
        plans.append(cand)
    sizes = np.column_stack([rng.uniform(3.5, 12.0, n_agents), rng.uniform(1.6, 2.6, n_agents)])
    return EpisodeTrace(dt_s=0.1, ego_states=ego, ego_size=EGO_SIZE, expert_states=ego,
                        agent_ids=tuple(f"a{i}" for i in range(n_agents)), agent_states=states,
                        agent_valid=valid, agent_sizes=sizes, ego_on_lane=np.ones(STEPS, dtype=bool),
                        plan_steps=tuple(plan_steps), plan_candidates=tuple(plans))


BEFORE_ISSUE_11 = {0: 0.7133333333333333, 2: 0.06999999999999999, 3: 0.7166666666666667, 4: 0.18666666666666668,
                   5: 0.64, 6: 0.22333333333333333}
"""``risk_factor`` of these traces from the code before issue 11's broad phase (bit for bit)."""


@pytest.mark.parametrize("seed", sorted(BEFORE_ISSUE_11))
def test_risk_factor_equals_the_brute_force_count_and_the_figures_before(seed):
    trace = dense_trace(seed)
    expected = brute_force_risk(trace)
    assert 0.0 < expected < 1.0  # the scene exercises both outcomes
    assert risk_factor(trace) == pytest.approx(expected, rel=1e-12)  # the mean sums in another order
    assert risk_factor(trace) == BEFORE_ISSUE_11[seed]
