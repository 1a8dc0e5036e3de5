"""Experiment (diagnosis, not a fix): the learned planner told that the ego brakes no harder than
``floor_mps2``, whatever its history says. The control polynomials start at the ego's current
controls, so a plan begins with the deceleration the car has now; if the over-braking after
take-over (docs/results.md, thirteenth round) is the planner copying its own braking back into
its next plan, it goes away here.

    PYTHONPATH=.:docs/results/r14 conplan eval --scenarios ind:val:30 --traffic replay --steps \
        --planners "accel_input:FlooredAccel(checkpoint=planner/checkpoints/collision+offroad+stuck.pt)" ...
"""
from dataclasses import replace

import planner.learned as learned
from planner.learned import LearnedPlanner


class FlooredAccel(LearnedPlanner):
    name = "learned"

    def __init__(self, checkpoint, floor_mps2: float = 0.0, **kwargs):
        super().__init__(checkpoint, **kwargs)
        self.floor_mps2 = float(floor_mps2)

    def plan(self, scene):
        vectorize = learned.vectorize

        def floored(s, config):
            sv = vectorize(s, config)
            return replace(sv, ego_accel_mps2=max(sv.ego_accel_mps2, self.floor_mps2))

        learned.vectorize = floored
        try:
            return super().plan(scene)
        finally:
            learned.vectorize = vectorize
