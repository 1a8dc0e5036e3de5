"""Experiment: the learned planner with a tracker that brakes at the gentler of the plan's first-step
deceleration and its mean deceleration over the lookahead (never accelerating where the plan brakes)."""
from dataclasses import replace

import numpy as np

from planner.kinematics import step_floats
from planner.learned import LearnedPlanner
from planner.vectorize import wrap_angle


def gentle_tracked(plan, now, dt_s, lookahead_s, limits):
    plan = np.asarray(plan, dtype=np.float64)
    steps = plan.shape[0]
    ahead = max(1, int(round(lookahead_s / dt_s)))
    planned_speed = [float(now[3]), *plan[:, 3].tolist()]
    headings = plan[:, 2].tolist()
    state = [float(v) for v in now]
    out = []
    for i in range(steps):
        own = (planned_speed[i + 1] - planned_speed[i]) / dt_s
        k = min(i + ahead, steps)
        reach = (planned_speed[k] - state[3]) / ((k - i) * dt_s)
        if own >= 0:
            accel = reach if reach > own else own
        else:
            accel = max(own, min(reach, 0.0))
        yaw_rate = float(wrap_angle(headings[i] - state[2])) / dt_s
        state = step_floats(state, accel, yaw_rate, dt_s, limits)
        out.append(state)
    return np.array(out, dtype=np.float64).reshape(-1, 4)


class GentleBrake(LearnedPlanner):
    name = "learned"

    def plan(self, scene):
        plan = super().plan(scene)
        executed = gentle_tracked(plan.trajectory, scene.ego_now, scene.dt_s, self.track_lookahead_s,
                                  self.model.config.limits)
        return replace(plan, executed=executed)
