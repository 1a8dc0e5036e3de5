"""Where the rule-based planners stop for a traffic light: the stop line of the next link of their
route whose light shows red or red-amber, or amber while the ego can still stop before the line at
SUMO's deceleration of a passenger car (as SUMO's drivers decide at amber)."""

from __future__ import annotations

import numpy as np

from planner.scene import STOP_STATES, Scene

AMBER_STOP_DECEL_MPS2 = 4.5
"""At amber the ego stops if it can do so braking at most this hard (SUMO's default decel of a car);
closer than that it drives on, as a driver who could not stop in time."""


def signal_stop_s(scene: Scene, front_s_m: float) -> float:
    """Arc length along ``scene.route`` of the stop line the ego must stop at (inf: none), given the
    arc length of its front bumper now. Lines the front has passed are behind it."""
    signals = scene.signals
    links = signals.on_route(scene.route_lanes)
    if not len(links):
        return float("inf")
    stop_s = scene.route.project(signals.stop_xy[links])
    speed = float(scene.ego_now[3])
    best = float("inf")
    for i, s in zip(links, stop_s, strict=True):
        gap = float(s) - front_s_m
        state = signals.states[i]
        if gap < 0 or s >= best:
            continue
        if state in STOP_STATES and (state != "y" or speed**2 <= 2.0 * AMBER_STOP_DECEL_MPS2 * gap):
            best = float(s)
    return best


def stop_array(scene: Scene, front_s_m: float, proposals: int) -> np.ndarray | None:
    """The stop line for every proposal of a rollout (None when there is none to stop at)."""
    stop = signal_stop_s(scene, front_s_m)
    return None if not np.isfinite(stop) else np.full(proposals, stop)
