"""Whether the ego's executed motion is one a car can drive (feasibility) and one its passengers would
sit through (comfort), from its states alone.

The ego follows its plan exactly (perfect tracking), so whatever a planner writes into a trajectory is
what the ego does: a plan that jumps 100 m in a step is executed as a jump. These metrics judge the
motion that was executed, step by step, from positions and headings (the speeds a plan claims are not
trusted: the speed is the distance moved over the step).

- **Feasibility** (after Waymax's kinematics-infeasibility metric, which inverts the bicycle model to
  find the acceleration and steering curvature that each transition needs): per step, the
  acceleration, the jerk, the yaw rate and the curvature must stay within hard bounds that no road
  car exceeds. One step outside makes the episode infeasible.
- **Comfort** (nuPlan's ``ego_is_comfortable`` limits): the longitudinal and lateral acceleration,
  the longitudinal jerk and the jerk's magnitude, the yaw rate and the yaw acceleration of the
  motion smoothed by a Savitzky-Golay filter, as nuPlan smooths them.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from sumo_scenarios.geometry import wrap_angle


@dataclass(frozen=True)
class FeasibilityBounds:
    """Hard limits of a road car, per 0.1 s step.

    ``max_accel_mps2`` and ``max_curvature_1pm`` are Waymax's defaults (10.4 m/s², about 1 g; a
    turning radius of 3.3 m). The yaw rate a car can reach is bounded by both: at speed v it is at
    most ``min(kappa_max v, a_max / v)``, largest at ``sqrt(kappa_max a_max)`` (1.77 rad/s). The jerk
    bound is a full brake application, 0 to 10 m/s², built up within 0.1 s. ``heading_slack_rad``
    is the heading change allowed on top of the curvature bound in one step (rounding of logged
    headings; without it a car standing still could not show the slightest heading change).
    """

    max_accel_mps2: float = 10.4
    max_jerk_mps3: float = 100.0
    max_curvature_1pm: float = 0.3
    max_yaw_rate_radps: float = math.sqrt(0.3 * 10.4)
    heading_slack_rad: float = 0.003

    def __post_init__(self):
        for name in ("max_accel_mps2", "max_jerk_mps3", "max_curvature_1pm", "max_yaw_rate_radps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"FeasibilityBounds.{name} must be positive, got {getattr(self, name)}")
        if self.heading_slack_rad < 0:
            raise ValueError(f"FeasibilityBounds.heading_slack_rad must be >= 0, got {self.heading_slack_rad}")


DEFAULT_FEASIBILITY = FeasibilityBounds()


@dataclass(frozen=True)
class ComfortBounds:
    """nuPlan's comfort limits (``ego_is_comfortable``)."""

    min_lon_accel_mps2: float = -4.05
    max_lon_accel_mps2: float = 2.40
    max_abs_lat_accel_mps2: float = 4.89
    max_abs_lon_jerk_mps3: float = 4.13
    max_abs_jerk_mps3: float = 8.37
    max_abs_yaw_rate_radps: float = 0.95
    max_abs_yaw_accel_radps2: float = 1.93


DEFAULT_COMFORT = ComfortBounds()

SMOOTHING_WINDOW = 7
"""Points of the Savitzky-Golay window of the comfort signals (0.7 s at 0.1 s steps), order 2:
each derivative is taken from the smoothed one before it, as nuPlan's state extractors do."""
SMOOTHING_ORDER = 2


@dataclass(frozen=True)
class StepMotion:
    """The executed motion per step of states (S, 4): ``speed_mps`` (S-1,) the distance moved over
    each step (negative when it moved backwards), ``accel_mps2`` (S-2,), ``jerk_mps3`` (S-3,),
    ``yaw_rate_radps`` (S-1,) and ``step_m`` / ``turn_rad`` (S-1,) each step's length and heading
    change."""

    speed_mps: np.ndarray
    accel_mps2: np.ndarray
    jerk_mps3: np.ndarray
    yaw_rate_radps: np.ndarray
    step_m: np.ndarray
    turn_rad: np.ndarray


def step_motion(states: np.ndarray, dt_s: float, initial_speed_mps: float | None = None) -> StepMotion:
    """Speed, acceleration, jerk and yaw rate of each step from positions and headings (S, 4). With
    ``initial_speed_mps`` (the speed the car had at the first state) the first acceleration is the
    first step's against it, and there is one acceleration per step."""
    disp = np.diff(states[:, :2], axis=0)
    step = np.hypot(disp[:, 0], disp[:, 1])
    turn = wrap_angle(np.diff(states[:, 2]))
    mid = states[:-1, 2] + turn / 2.0
    forward = disp[:, 0] * np.cos(mid) + disp[:, 1] * np.sin(mid) >= 0.0
    speed = np.where(forward, step, -step) / dt_s
    before = speed if initial_speed_mps is None else np.concatenate([[initial_speed_mps], speed])
    accel = np.diff(before) / dt_s
    return StepMotion(speed, accel, np.diff(accel) / dt_s, turn / dt_s, step, turn)


def feasibility(states: np.ndarray, dt_s: float, bounds: FeasibilityBounds = DEFAULT_FEASIBILITY) -> dict:
    """The feasibility columns of executed states (S, 4) from the take-over on (the first state is the
    car's, the rest the planner's): ``infeasible``, ``infeasible_steps`` (steps at which any bound is
    exceeded) and the largest acceleration, jerk, yaw rate and curvature. The first step is judged
    against the speed the car had (the first state's), so that a plan that starts at another speed
    than the car's is a jump too; the log before the take-over is not judged (SUMO's own vehicles
    turn tighter than a car can on small junctions, and their positions and speeds disagree there)."""
    m = step_motion(states, dt_s, initial_speed_mps=float(states[0, 3]) if len(states) else None)
    curvature = np.abs(m.turn_rad) / np.maximum(m.step_m, 1e-9)
    bad_turn = np.abs(m.turn_rad) > bounds.max_curvature_1pm * m.step_m + bounds.heading_slack_rad
    bad = bad_turn | (np.abs(m.yaw_rate_radps) > bounds.max_yaw_rate_radps)
    bad |= np.abs(m.accel_mps2) > bounds.max_accel_mps2
    bad[1:] |= np.abs(m.jerk_mps3) > bounds.max_jerk_mps3
    moving = m.step_m > bounds.heading_slack_rad / bounds.max_curvature_1pm
    return {
        "infeasible": bool(bad.any()),
        "infeasible_steps": int(bad.sum()),
        "max_accel_mps2": _max_abs(m.accel_mps2),
        "max_jerk_mps3": _max_abs(m.jerk_mps3),
        "max_yaw_rate_radps": _max_abs(m.yaw_rate_radps),
        "max_curvature_1pm": _max_abs(curvature[moving]),
    }


def _max_abs(values: np.ndarray) -> float:
    return float(np.abs(values).max()) if values.size else 0.0


@functools.cache
def _savgol_slopes(window: int, order: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The Savitzky-Golay slope weights of a window (per step): the reversed kernel of the centre points
    and the rows of the first and last ``window // 2`` points; made once per window and order."""
    half = window // 2
    offsets = np.arange(-half, half + 1, dtype=float)
    fit = np.linalg.pinv(np.vander(offsets, order + 1, increasing=True))  # (order+1, W): coefficients of y
    powers = np.arange(1, order + 1)

    def slope_rows(at: np.ndarray) -> np.ndarray:  # d/dt of the polynomial at offsets ``at``, per y
        return (powers * at[:, None] ** (powers - 1)) @ fit[1:]

    weights = (slope_rows(np.zeros(1))[0][::-1].copy(), slope_rows(offsets[:half]), slope_rows(offsets[half + 1:]))
    for w in weights:
        w.flags.writeable = False
    return weights


def savgol_derivative(values: np.ndarray, dt_s: float, window: int = SMOOTHING_WINDOW,
                      order: int = SMOOTHING_ORDER) -> np.ndarray:
    """The first derivative of ``values`` (S,) by a Savitzky-Golay filter: at each point the slope of
    the least-squares polynomial of ``order`` over the ``window`` points around it (at the ends, of
    the first or last full window). A shorter series uses all its points, odd-sized."""
    n = len(values)
    window = min(window, n if n % 2 else n - 1)
    if window <= order:
        return np.gradient(values, dt_s) if n > 1 else np.zeros(n)
    half = window // 2
    centre, head, tail = _savgol_slopes(window, order)
    out = np.empty(n)
    out[half: n - half] = np.convolve(values, centre, mode="valid")
    out[:half] = head @ values[:window]
    out[n - half:] = tail @ values[n - window:]
    return out / dt_s


def comfort(states: np.ndarray, dt_s: float, bounds: ComfortBounds = DEFAULT_COMFORT) -> dict:
    """The comfort columns of executed states (S, 4): ``comfortable`` and ``comfort_exceeded``, the
    names of the quantities beyond nuPlan's limits ('' when none)."""
    if len(states) < 2:
        return {"comfortable": True, "comfort_exceeded": ""}
    d = lambda v: savgol_derivative(v, dt_s)  # noqa: E731
    heading = np.unwrap(states[:, 2])
    ax, ay = d(d(states[:, 0])), d(d(states[:, 1]))
    cos, sin = np.cos(heading), np.sin(heading)
    lon, lat = ax * cos + ay * sin, -ax * sin + ay * cos
    yaw_rate = d(heading)
    checks = {
        "lon_accel": (lon < bounds.min_lon_accel_mps2) | (lon > bounds.max_lon_accel_mps2),
        "lat_accel": np.abs(lat) > bounds.max_abs_lat_accel_mps2,
        "lon_jerk": np.abs(d(lon)) > bounds.max_abs_lon_jerk_mps3,
        "jerk": np.hypot(d(ax), d(ay)) > bounds.max_abs_jerk_mps3,
        "yaw_rate": np.abs(yaw_rate) > bounds.max_abs_yaw_rate_radps,
        "yaw_accel": np.abs(d(yaw_rate)) > bounds.max_abs_yaw_accel_radps2,
    }
    exceeded = [name for name, bad in checks.items() if bad.any()]
    return {"comfortable": not exceeded, "comfort_exceeded": ",".join(exceeded)}
