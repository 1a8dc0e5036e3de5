"""Recovery samples (ChauffeurNet's perturbations): the ego put a little off its logged path, with a
smooth way back as the target, so that the planner learns to return to its lane.

Logged driving is perfect lane keeping: a planner trained only on it has never seen a car that is
1 m off its lane or 10 degrees askew, and in closed loop it keeps such an error instead of removing
it (issue 10: +10 degrees gave a plan still +8 degrees off after 1 s). A recovery sample takes a
logged sample and

- shifts the ego's current pose sideways by ``offset_m`` and turns it by ``rotation_rad``, with its
  history bent smoothly into the new pose (the error grows over the last second, as a drift does);
- replaces the logged future by the logged path plus a lateral offset that starts at the ego's new
  offset and slope and returns to 0 (a cubic in time, zero value and slope at ``return_s``), with
  the logged speeds: a feasible lane change back at the logged pace.

Only samples whose ego moves at least ``MIN_SPEED_MPS`` are perturbed sideways: a standing car cannot
move sideways, and its way back would not be drivable.

A speed perturbation (``max_speed_change_mps``, 0 = off) does the same along the path: the ego is
made faster or slower than the log by up to that much (its history's speeds changed by an amount
that grows over the last second, its positions rebuilt from them), and the target returns to the
logged speed over ``return_s`` along the logged path. A planner that stalls in a jam while the log
drives on (or runs faster than the log into the car ahead) has never seen such a state otherwise.
With ``speed_catch_up_s`` the target also makes up the distance: it is back on the logged positions
(not only the logged speed) that long after now, so that a car that braked more than its log still
stops where the log stopped (issue 10: the learned planner's braking compounded over its replans
and it stopped short of the goal on inD; docs/results.md, thirteenth round). With ``speed_ramp_s``
the change grows over the history's last stretch only, so that the perturbed car also accelerates
(or brakes) differently from its log now: the plans start at the ego's current acceleration, and a
car that brakes harder than it needs had never been shown letting go of the brake
(docs/results.md, fourteenth round).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sumo_scenarios.geometry import hermite_to_zero

MIN_SPEED_MPS = 2.0


@dataclass(frozen=True)
class RecoveryConfig:
    """Which samples get a perturbed copy, and how large the perturbations are (uniform draws).

    The bounds reach past the ±1 m and ±10° that the planner must recover from (eval.diagnose), so
    that those are not the rarest draws at the edge of the training distribution; the speed
    perturbation is on because it raised the closed-loop validation success (docs/results.md)."""

    fraction: float = 0.5  # share of the eligible samples that get one perturbed copy; 0 = off
    max_offset_m: float = 1.5
    max_rotation_rad: float = math.radians(15.0)
    return_s: float = 2.0  # the lateral error is gone after this long
    max_speed_change_mps: float = 3.0  # speed perturbations: the ego this much faster or slower; 0 = off
    speed_catch_up_s: float = 0.0  # the speed target is back on the logged positions after this long; 0 = off
    speed_ramp_s: float = 0.0  # the history's speed change grows linearly over this last stretch; 0 = over all of it, smoothly
    seed: int = 0

    def __post_init__(self):
        if not 0.0 <= self.fraction <= 1.0:
            raise ValueError(f"RecoveryConfig.fraction must be in [0, 1], got {self.fraction}")
        if (self.max_offset_m < 0 or self.max_rotation_rad < 0 or not self.return_s > 0 or self.max_speed_change_mps < 0
                or self.speed_catch_up_s < 0 or self.speed_ramp_s < 0):
            raise ValueError(f"bad RecoveryConfig: {self}")


def _smoothstep(u: np.ndarray) -> np.ndarray:
    u = np.clip(u, 0.0, 1.0)
    return u * u * (3.0 - 2.0 * u)


def perturb_history(states: np.ndarray, offset_m: float, rotation_rad: float) -> np.ndarray:
    """A history (H, 4) bent so that it ends ``offset_m`` to the left of its last pose and turned by
    ``rotation_rad``; the bend grows smoothly from nothing at the oldest state (its speeds kept)."""
    out = np.array(states, dtype=float, copy=True)
    h = len(out)
    w = _smoothstep(np.arange(h) / max(h - 1, 1))
    x, y, heading = out[-1, :3]
    normal = np.array([-math.sin(heading), math.cos(heading)])
    rel = out[:, :2] - out[-1, :2]
    c, s = np.cos(rotation_rad * w), np.sin(rotation_rad * w)
    out[:, 0] = x + c * rel[:, 0] - s * rel[:, 1] + offset_m * w * normal[0]
    out[:, 1] = y + s * rel[:, 0] + c * rel[:, 1] + offset_m * w * normal[1]
    out[:, 2] = heading + rotation_rad * w
    return out


def recovery_future(future: np.ndarray, now: np.ndarray, offset_m: float, rotation_rad: float,
                    return_s: float, dt_s: float) -> np.ndarray:
    """The logged future (T, 4) of a car now at ``now`` (4,) turned into the way back for the same car
    perturbed by ``offset_m`` (left) and ``rotation_rad``: the logged points shifted along their
    normals by d(t), the cubic with d(0) = offset, d'(0) = v tan(rotation), d(return) = d'(return) = 0,
    headings turned by the slope of d."""
    t = dt_s * np.arange(1, len(future) + 1)
    r = return_s
    d0, v0 = offset_m, float(now[3]) * math.tan(rotation_rad)
    tau = np.minimum(t, r)
    # Cubic Hermite on [0, r]: value d0 -> 0, slope v0 -> 0.
    d, d_du, _ = hermite_to_zero(tau / r, d0, v0 * r)
    d_dot = d_du / r
    d, d_dot = np.where(t < r, d, 0.0), np.where(t < r, d_dot, 0.0)
    heading = future[:, 2]
    out = np.array(future, dtype=float, copy=True)
    out[:, 0] -= d * np.sin(heading)
    out[:, 1] += d * np.cos(heading)
    out[:, 2] = heading + np.arctan2(d_dot, np.maximum(future[:, 3], MIN_SPEED_MPS))
    return out


def perturb_speed_history(states: np.ndarray, change_mps: float, dt_s: float, ramp_s: float = 0.0) -> np.ndarray:
    """A history (H, 4) whose speeds change by ``change_mps`` (never below 0) and whose positions are
    rebuilt backwards from the last one along its headings, so that they match the new speeds. The
    change grows smoothly from nothing at the oldest state (flattening at the end: over a 1-s
    history the car now accelerates about ``change_mps`` x 0.5 /s more than its log), or
    with ``ramp_s`` > 0 linearly over the last ``ramp_s`` seconds, so that the car now accelerates
    ``change_mps / ramp_s`` more than its log: brakes harder where it is slower."""
    out = np.array(states, dtype=float, copy=True)
    h = len(out)
    if ramp_s > 0:
        w = np.clip(1.0 - dt_s * np.arange(h - 1, -1, -1) / ramp_s, 0.0, 1.0)
    else:
        w = _smoothstep(np.arange(h) / max(h - 1, 1))
    out[:, 3] = np.maximum(states[:, 3] + change_mps * w, 0.0)
    for k in range(h - 1, 0, -1):
        step = 0.5 * (out[k, 3] + out[k - 1, 3]) * dt_s
        out[k - 1, 0] = out[k, 0] - step * np.cos(out[k, 2])
        out[k - 1, 1] = out[k, 1] - step * np.sin(out[k, 2])
    return out


def speed_recovery_future(future: np.ndarray, now: np.ndarray, change_mps: float, return_s: float,
                          dt_s: float, catch_up_s: float = 0.0) -> np.ndarray:
    """The logged future (T, 4) of a car now at ``now`` (4,) driven instead by the same car
    ``change_mps`` faster: its speed returns to the logged one over ``return_s`` (smoothstep), and it
    moves along the logged path (straight on beyond its end) by the distance those speeds cover.
    With ``catch_up_s`` > 0 its speed differs from the logged one by ``change_mps`` g'(t) instead,
    g(t) = C (u - 6 u^3 + 8 u^4 - 3 u^5), u = t / C up to C = ``catch_up_s``: the speed error starts
    at ``change_mps``, changes sign, and the distance gained or lost, ``change_mps`` g(t), is 0 again
    at C, with no jump in acceleration at either end (where the speed would fall below 0 it is 0, and
    the car ends that much short); the acceleration peaks at 3.94 ``change_mps`` / C, 3.9 m/s^2 for
    3 m/s made up over 3 s."""
    t = dt_s * np.arange(1, len(future) + 1)
    if catch_up_s > 0:
        u = np.minimum(t / catch_up_s, 1.0)
        speed = np.maximum(future[:, 3] + change_mps * (1.0 - 18.0 * u**2 + 32.0 * u**3 - 15.0 * u**4), 0.0)
    else:
        speed = np.maximum(future[:, 3] + change_mps * (1.0 - _smoothstep(t / return_s)), 0.0)
    v0 = max(float(now[3]) + change_mps, 0.0)
    s = np.cumsum(0.5 * (np.concatenate([[v0], speed[:-1]]) + speed) * dt_s)
    path = np.concatenate([now[None, :3], future[:, :3]])
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path[:, :2], axis=0), axis=1))])
    beyond = np.maximum(s - arc[-1], 0.0)
    out = np.empty_like(np.asarray(future, dtype=float))
    inside = np.minimum(s, arc[-1])
    out[:, 0] = np.interp(inside, arc, path[:, 0]) + beyond * np.cos(path[-1, 2])
    out[:, 1] = np.interp(inside, arc, path[:, 1]) + beyond * np.sin(path[-1, 2])
    out[:, 2] = np.interp(inside, arc, np.unwrap(path[:, 2]))
    out[:, 3] = speed
    return out


def draw_perturbation(config: RecoveryConfig, rng: np.random.Generator) -> tuple[float, float, float]:
    """(offset_m, rotation_rad, speed_change_mps), each uniform within the configured bounds; the speed
    change is drawn only when it is on, so that the other draws do not depend on that option."""
    offset = float(rng.uniform(-config.max_offset_m, config.max_offset_m))
    rotation = float(rng.uniform(-config.max_rotation_rad, config.max_rotation_rad))
    speed = float(rng.uniform(-config.max_speed_change_mps, config.max_speed_change_mps)) if config.max_speed_change_mps else 0.0
    return offset, rotation, speed
