"""The kinematic bicycle model that turns control sequences into trajectories.

One implementation for every planner: in torch it is differentiable and batched over any leading
dimensions (the learned planner's gradients flow from the trajectory to the controls);
``rollout_np`` runs it without gradients for numpy callers. The integration ``step`` is written
once against the operations that torch and numpy share, so that ``step_np`` runs the same formulas
on numpy arrays: closed-loop planners call it every step on ~15-element arrays, where torch's
per-call overhead would cost ten times the arithmetic.

A state is ``[x_m, y_m, heading_rad, speed_mps]`` (the box centre, as everywhere in conplan; the
model moves that point along the heading, i.e. it neglects the slip angle between the centre and
the rear axle); the controls are the longitudinal acceleration (m/s^2) and the yaw rate (rad/s).

Integration (one step of ``dt``, exact formulas so that tests can check by hand)::

    a      = clip(accel, -max_decel, max_accel)
    v'     = clip(v + a dt, 0, max_speed)          # no reversing: a braking car stops and stays
    v_mid  = (v + v') / 2                          # mean speed over the step
    w_max  = min(max_yaw_rate, v_mid tan(max_steer) / wheelbase)
    w      = clip(yaw_rate, -w_max, w_max)         # a car cannot turn tighter than its steering allows
    h'     = h + w dt
    x'     = x + v_mid dt cos(h + w dt / 2)        # midpoint rule: moves along the chord of the arc
    y'     = y + v_mid dt sin(h + w dt / 2)

For constant controls this is exact in speed and arc length, and its points lie on a circle whose
radius differs from v/w by a factor 1 / sinc(w dt / 2) (1e-4 at w dt = 0.05). Headings are not
wrapped, so that they stay continuous (and differentiable) along a trajectory.

Smoothing (the paper filters the controls before the bicycle model): each control sequence goes
through a first-order low-pass ``u_f[k] = u_f[k-1] + alpha (u[k] - u_f[k-1])`` with
``alpha = 1 - exp(-dt / tau)`` (the exact discretisation of ``tau du_f/dt = u - u_f``). The filter
starts at the vehicle's current control when it is known (``initial``: the ego's acceleration and
yaw rate from its history), so that a plan continues the motion the car is in; without it,
``u_f[-1] = u[0]`` and a constant sequence passes unchanged. The default ``tau = 0.1 s`` damps
step-to-step jitter while a step input reaches 95 % of its new value after 0.3 s (three time
constants). ``smoothing_tau_s=0`` disables it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import torch

SMOOTHING_TAU_S = 0.1
"""Time constant of the control low-pass: a step reaches 95 % after 3 tau = 0.3 s."""

_MIN_YAW_BOUND_RADPS = 1e-6
"""Floor of the yaw-rate bound in the squashing divisor, so that a standing car gives no 0/0."""


@dataclass(frozen=True)
class BicycleLimits:
    """Physical limits of the ego vehicle (a mid-size car)."""

    wheelbase_m: float = 2.7
    max_accel_mps2: float = 3.0
    max_decel_mps2: float = 6.0  # a firm emergency brake on dry asphalt is 8-9; 6 keeps plans drivable
    max_steer_rad: float = 0.6  # about 34 degrees at the front wheels
    max_speed_mps: float = 30.0
    max_yaw_rate_radps: float = 1.0  # a tight urban turn (radius 5 m at 5 m/s) needs 1 rad/s

    def __post_init__(self):
        for name in ("wheelbase_m", "max_accel_mps2", "max_decel_mps2", "max_steer_rad",
                     "max_speed_mps", "max_yaw_rate_radps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"BicycleLimits.{name} must be positive, got {getattr(self, name)}")
        if self.max_steer_rad >= math.pi / 2:
            raise ValueError(f"BicycleLimits.max_steer_rad must be below pi/2, got {self.max_steer_rad}")

    @property
    def yaw_rate_per_speed(self) -> float:
        """Largest yaw rate per unit speed (rad/m): the tightest curvature the steering allows."""
        return math.tan(self.max_steer_rad) / self.wheelbase_m


DEFAULT_LIMITS = BicycleLimits()


def yaw_rate_bound(speed_mps, limits: BicycleLimits = DEFAULT_LIMITS, xp=torch):
    """Largest feasible |yaw rate| at a speed: min(max_yaw_rate, |v| tan(max_steer) / wheelbase).

    ``xp`` is the array module of ``speed_mps``: torch (default) or numpy.
    """
    return _clip(xp, xp.abs(speed_mps) * limits.yaw_rate_per_speed, 0.0, limits.max_yaw_rate_radps)


class _Floats:
    """The operations ``step`` uses, on Python floats (a tracker steps one state at a time, where
    even numpy's per-call overhead is most of the cost)."""

    maximum, minimum, abs, cos, sin = max, min, abs, math.cos, math.sin

    @staticmethod
    def stack(values, axis):
        return values


def _clip(xp, x, lo: float, hi: float):
    """``x`` clipped to [lo, hi]: torch.clamp on tensors, two ufuncs on numpy (np.clip costs 5x more)."""
    if xp is np or xp is _Floats:
        return xp.minimum(xp.maximum(x, lo), hi)
    return torch.clamp(x, lo, hi)


def bound_controls(
    raw_accel: torch.Tensor,
    raw_yaw_rate: torch.Tensor,
    speed_mps: torch.Tensor | None = None,
    limits: BicycleLimits = DEFAULT_LIMITS,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Squash unbounded network outputs smoothly into the feasible controls, keeping gradients.

    The acceleration maps R onto (-max_decel, max_accel) with ``max_accel tanh(u / max_accel)`` for
    u >= 0 and ``max_decel tanh(u / max_decel)`` below: slope 1 at 0 on both sides, so a raw value
    near zero is already an acceleration in m/s^2. The yaw rate maps onto (-b, b) with
    ``b tanh(u / b)``, where b is ``max_yaw_rate`` or, when ``speed_mps`` (broadcastable to the
    controls) is given, the speed-dependent ``yaw_rate_bound``. ``rollout`` also hard-clips, so
    these are only needed where gradients must not vanish at the bounds.
    """
    amax, dmax = limits.max_accel_mps2, limits.max_decel_mps2
    accel = torch.where(raw_accel >= 0, amax * torch.tanh(raw_accel / amax),
                        dmax * torch.tanh(raw_accel / dmax))
    if speed_mps is None:
        bound = torch.full_like(raw_yaw_rate, limits.max_yaw_rate_radps)
    else:
        speed = torch.as_tensor(speed_mps, dtype=raw_yaw_rate.dtype)
        bound = yaw_rate_bound(speed, limits).expand_as(raw_yaw_rate)
    yaw_rate = bound * torch.tanh(raw_yaw_rate / bound.clamp(min=_MIN_YAW_BOUND_RADPS))
    return accel, yaw_rate


def smooth_controls(controls: torch.Tensor, dt_s: float, tau_s: float = SMOOTHING_TAU_S,
                    initial: torch.Tensor | None = None) -> torch.Tensor:
    """First-order low-pass along the last axis (..., T), started at ``initial`` (...,) or, when it
    is None, at the first value; tau 0 = identity.

    Computed as one matrix product with the filter's lower-triangular impulse response, so that it
    is vectorised over the batch and differentiable.
    """
    if tau_s <= 0:
        return controls
    alpha = 1.0 - math.exp(-dt_s / tau_s)
    weights_t, decay = _filter_matrix(controls.shape[-1], alpha, initial is None, controls.dtype, controls.device)
    if initial is None:
        return controls @ weights_t
    return controls @ weights_t + initial.to(controls.dtype)[..., None] * decay


@functools.lru_cache(maxsize=32)
def _filter_matrix(steps: int, alpha: float, from_first: bool, dtype: torch.dtype,
                   device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    """The low-pass as (T, T) weights (transposed, for ``controls @ weights``) and (T,) the share
    of the filter's initial value left at each step; ``from_first``: the initial value is the first
    control. Built once per shape (a closed-loop plan filters 50 candidates with the same matrix)."""
    with torch.inference_mode(False):  # a plan's cache must serve training's autograd too
        k = torch.arange(steps, dtype=dtype, device=device)
        lag = k[:, None] - k[None, :]
        zero = torch.zeros((), dtype=dtype)
        weights = torch.where(lag >= 0, alpha * (1.0 - alpha) ** lag.clamp(min=0), zero)
        decay = (1.0 - alpha) ** (k + 1)  # how much of the filter's initial value is left at step k
        if from_first:
            weights[:, 0] += decay
        return weights.T, decay


def step(
    state: torch.Tensor,
    accel: torch.Tensor,
    yaw_rate: torch.Tensor,
    dt_s: float,
    limits: BicycleLimits = DEFAULT_LIMITS,
    xp=torch,
) -> torch.Tensor:
    """One integration step (see the module docstring) of states (..., 4) under controls (...).

    The arrays must have matching shapes; ``xp`` is their array module (torch or numpy, or
    ``_Floats`` for a list of four floats), and only operations that all spell alike are used
    (besides ``_clip``).
    """
    x, y, heading, speed = state if xp is _Floats else (state[..., 0], state[..., 1], state[..., 2], state[..., 3])
    a = _clip(xp, accel, -limits.max_decel_mps2, limits.max_accel_mps2)
    speed_next = _clip(xp, speed + a * dt_s, 0.0, limits.max_speed_mps)
    speed_mid = 0.5 * (speed + speed_next)
    bound = yaw_rate_bound(speed_mid, limits, xp)
    w = xp.maximum(xp.minimum(yaw_rate, bound), -bound)
    chord_heading = heading + 0.5 * w * dt_s
    dist = speed_mid * dt_s
    x_next = x + dist * xp.cos(chord_heading)
    y_next = y + dist * xp.sin(chord_heading)
    return xp.stack([x_next, y_next, heading + w * dt_s, speed_next], -1)


def rollout(
    state0: torch.Tensor,
    accel: torch.Tensor,
    yaw_rate: torch.Tensor,
    dt_s: float,
    limits: BicycleLimits = DEFAULT_LIMITS,
    smoothing_tau_s: float = SMOOTHING_TAU_S,
    initial_controls: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> torch.Tensor:
    """States (..., T, 4) at t + dt, ..., t + T dt from states (..., 4) and controls (..., T).

    The leading dimensions of the inputs broadcast against each other. The controls are low-pass
    filtered (``smoothing_tau_s``, 0 disables), started at ``initial_controls`` (the current
    acceleration and yaw rate, each (...,)) when given, and then hard-clipped to the limits at
    every step.
    """
    return rollout_with_controls(state0, accel, yaw_rate, dt_s, limits, smoothing_tau_s, initial_controls)[0]


def rollout_with_controls(
    state0: torch.Tensor,
    accel: torch.Tensor,
    yaw_rate: torch.Tensor,
    dt_s: float,
    limits: BicycleLimits = DEFAULT_LIMITS,
    smoothing_tau_s: float = SMOOTHING_TAU_S,
    initial_controls: tuple[torch.Tensor, torch.Tensor] | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``rollout``'s states (..., T, 4) and the controls the car actually applied (..., T, 2):
    the filtered acceleration and yaw rate after the limits, for the smoothness losses."""
    accel, yaw_rate = torch.broadcast_tensors(accel, yaw_rate)
    if accel.shape[-1] == 0:
        raise ValueError("rollout needs at least one control step")
    dtype = torch.promote_types(state0.dtype, accel.dtype)
    batch = torch.broadcast_shapes(state0.shape[:-1], accel.shape[:-1])
    state = state0.to(dtype).expand(*batch, 4)
    a0, w0 = (None, None) if initial_controls is None else initial_controls
    accel = smooth_controls(accel.to(dtype), dt_s, smoothing_tau_s, a0).expand(*batch, -1)
    yaw_rate = smooth_controls(yaw_rate.to(dtype), dt_s, smoothing_tau_s, w0).expand(*batch, -1)
    # The same formulas as repeated ``step`` calls: only the clipped speed needs a loop; headings and
    # positions are cumulative sums (five times faster for 50 candidates x 30 steps).
    dv = torch.clamp(accel, -limits.max_decel_mps2, limits.max_accel_mps2) * dt_s
    v, speeds = state[..., 3], []
    for k in range(dv.shape[-1]):
        v = torch.clamp(v + dv[..., k], 0.0, limits.max_speed_mps)
        speeds.append(v)
    v_next = torch.stack(speeds, -1)
    v_mid = 0.5 * (torch.cat([state[..., 3:4], v_next[..., :-1]], -1) + v_next)
    bound = yaw_rate_bound(v_mid, limits)
    w = torch.maximum(torch.minimum(yaw_rate, bound), -bound)
    heading = state[..., 2:3] + torch.cumsum(w * dt_s, -1)
    chord = heading - 0.5 * w * dt_s
    x = state[..., 0:1] + torch.cumsum(v_mid * dt_s * torch.cos(chord), -1)
    y = state[..., 1:2] + torch.cumsum(v_mid * dt_s * torch.sin(chord), -1)
    applied_accel = (v_next - torch.cat([state[..., 3:4], v_next[..., :-1]], -1)) / dt_s
    return torch.stack([x, y, heading, v_next], -1), torch.stack([applied_accel, w], -1)


def rollout_np(
    state0: np.ndarray,
    accel: np.ndarray,
    yaw_rate: np.ndarray,
    dt_s: float,
    limits: BicycleLimits = DEFAULT_LIMITS,
    smoothing_tau_s: float = SMOOTHING_TAU_S,
) -> np.ndarray:
    """``rollout`` for numpy callers, in float64 and without gradients."""
    with torch.no_grad():
        out = rollout(_tensor(state0), _tensor(accel), _tensor(yaw_rate), dt_s, limits, smoothing_tau_s)
    return out.numpy()


def step_np(state: np.ndarray, accel: np.ndarray, yaw_rate: np.ndarray, dt_s: float,
            limits: BicycleLimits = DEFAULT_LIMITS) -> np.ndarray:
    """``step`` on numpy arrays (closed-loop controllers), in float64; the inputs broadcast."""
    state, accel, yaw_rate = (np.asarray(a, dtype=np.float64) for a in (state, accel, yaw_rate))
    batch = np.broadcast_shapes(state.shape[:-1], accel.shape, yaw_rate.shape)
    if state.shape[:-1] != batch:
        state = np.broadcast_to(state, batch + (4,))
    if accel.shape != batch:
        accel = np.broadcast_to(accel, batch)
    if yaw_rate.shape != batch:
        yaw_rate = np.broadcast_to(yaw_rate, batch)
    return step(state, accel, yaw_rate, dt_s, limits, np)


def step_floats(state, accel: float, yaw_rate: float, dt_s: float,
                limits: BicycleLimits = DEFAULT_LIMITS) -> list[float]:
    """``step`` on one state of Python floats ``[x, y, heading, speed]``: the same formulas, for
    callers that step a single vehicle many times (planner.tracking)."""
    return step([float(v) for v in state], float(accel), float(yaw_rate), dt_s, limits, _Floats)


def _tensor(a) -> torch.Tensor:
    return torch.as_tensor(np.asarray(a, dtype=np.float64))
