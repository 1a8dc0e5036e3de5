"""The box clearances of ``planner.model.agent_gaps`` as one compiled loop (numba).

Written with torch broadcasting, the gaps of N candidates to A agents over T steps were a dozen
(B, N, A, T) temporaries and their per-call overhead: a sixth of a closed-loop plan. Here each
agent visits only the candidates of its own scene, with the same float32 formulas in the same order
(the figures are equal bit for bit to a broadcast version: tests/planner/test_gap_kernel.py). Compiled
once and cached on disk (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def box_gaps(xy: np.ndarray, agents: np.ndarray, agent_scene: np.ndarray, ego_size: np.ndarray,
             steps_s: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """(B, N, T) float32: for candidate positions ``xy`` (B, N, T, 2), the smallest over the agents
    of their scene of max(|along| - half length, |across| - half width) in the agent's frame, each
    agent ``[x, y, cos, sin, speed, length, width]`` (A, 7) moved on at its velocity for ``steps_s``
    (T,), boxes grown by the ego's size (B, 2) of the scene ``agent_scene`` (A,); clipped to [lo, hi]
    (hi where a scene has no agent)."""
    b, n, t = xy.shape[0], xy.shape[1], xy.shape[2]
    out = np.full((b, n, t), np.inf, dtype=np.float32)
    two = np.float32(2.0)
    for a in range(agents.shape[0]):
        s = agent_scene[a]
        ax, ay, hc, hs, v = agents[a, 0], agents[a, 1], agents[a, 2], agents[a, 3], agents[a, 4]
        half_l = (agents[a, 5] + ego_size[s, 0]) / two
        half_w = (agents[a, 6] + ego_size[s, 1]) / two
        vc, vs = v * hc, v * hs
        for k in range(t):
            fx = ax + vc * steps_s[k]
            fy = ay + vs * steps_s[k]
            for i in range(n):
                rx = xy[s, i, k, 0] - fx
                ry = xy[s, i, k, 1] - fy
                along = rx * hc + ry * hs
                across = ry * hc - rx * hs
                gap = max(abs(along) - half_l, abs(across) - half_w)
                if gap < out[s, i, k]:
                    out[s, i, k] = gap
    lo32, hi32 = np.float32(lo), np.float32(hi)
    for j in range(b):
        for i in range(n):
            for k in range(t):
                out[j, i, k] = min(max(out[j, i, k], lo32), hi32)
    return out
