import numpy as np

from planner.gap_kernel import box_gaps


def broadcast_gaps(xy, agents, agent_scene, ego_size, steps_s, lo, hi):
    """The same clearances with numpy broadcasting over (B, N, A, T): the oracle."""
    b, n, t = xy.shape[:3]
    out = np.full((b, n, t), np.inf, dtype=np.float32)
    for s in range(b):
        a = agents[agent_scene == s]
        if not len(a):
            continue
        pos, heading, speed, size = a[:, None, 0:2], a[:, None, 2:4], a[:, None, 4:5], a[:, None, 5:7]
        future = pos + speed * heading * steps_s[None, :, None]  # (A, T, 2)
        rel = xy[s][:, None] - future[None]  # (N, A, T, 2)
        along = rel[..., 0] * heading[..., 0] + rel[..., 1] * heading[..., 1]
        across = rel[..., 1] * heading[..., 0] - rel[..., 0] * heading[..., 1]
        half = (size + ego_size[s]) / np.float32(2.0)
        gap = np.maximum(np.abs(along) - half[..., 0], np.abs(across) - half[..., 1])
        out[s] = gap.min(axis=1)
    return np.clip(out, np.float32(lo), np.float32(hi))


def test_box_gaps_equal_the_broadcast_clearances_bit_for_bit():
    rng = np.random.default_rng(0)
    b, n, t, a = 3, 7, 30, 9
    xy = (rng.normal(size=(b, n, t, 2)) * 15).astype(np.float32)
    heading = rng.uniform(-np.pi, np.pi, a)
    agents = np.stack([rng.normal(size=a) * 10, rng.normal(size=a) * 10, np.cos(heading), np.sin(heading),
                       rng.uniform(0, 15, a), rng.uniform(3, 6, a), rng.uniform(1.5, 2.5, a)], axis=1).astype(np.float32)
    scene = np.array([0, 0, 0, 0, 2, 2, 2, 2, 2])  # scene 1 has no agents
    ego = rng.uniform(1.5, 5, (b, 2)).astype(np.float32)
    steps = (np.float32(0.1) * np.arange(1, t + 1, dtype=np.float32))
    got = box_gaps(xy, agents, scene, ego, steps, -5.0, 20.0)
    np.testing.assert_array_equal(got, broadcast_gaps(xy, agents, scene, ego, steps, -5.0, 20.0))
    assert (got[1] == 20.0).all()
    assert (got[0] < 20.0).any() and (got[2] < 20.0).any()  # not all clipped: the comparison means something


def test_a_candidate_inside_an_agent_has_a_negative_gap_and_one_beside_it_its_lateral_clearance():
    agents = np.array([[10.0, 0.0, 1.0, 0.0, 0.0, 4.0, 2.0]], dtype=np.float32)  # standing, 4 x 2 m
    ego = np.array([[4.0, 2.0]], dtype=np.float32)
    xy = np.zeros((1, 2, 1, 2), dtype=np.float32)
    xy[0, 0, 0] = (10.0, 0.0)  # centre on centre: overlaps by the half length 4 m and half width 2 m
    xy[0, 1, 0] = (10.0, 3.5)  # beside it: 3.5 m apart, boxes 2 m wide together
    gaps = box_gaps(xy, agents, np.array([0]), ego, np.array([0.1], dtype=np.float32), -5.0, 20.0)
    assert gaps[0, 0, 0] == -2.0
    assert gaps[0, 1, 0] == 1.5
