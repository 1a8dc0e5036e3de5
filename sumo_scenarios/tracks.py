"""A log as dense arrays over a time window: the form the bridge and training read every step."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from sumo_scenarios.errors import DataError


@dataclass(frozen=True)
class Tracks:
    """Agents x steps arrays of a log window starting at ``t0_s`` with step ``dt_s``.

    ``states`` (A, F, 4) ``[x_m, y_m, heading_rad, speed_mps]`` of the box centre, ``valid`` (A, F),
    ``sizes`` (A, 2) ``[length_m, width_m]``. Step ``k`` is time ``t0_s + k * dt_s``.
    """

    t0_s: float
    dt_s: float
    ids: tuple[str, ...]
    kinds: tuple[str, ...]
    sizes: np.ndarray = field(repr=False)
    states: np.ndarray = field(repr=False)
    valid: np.ndarray = field(repr=False)

    @property
    def steps(self) -> int:
        return self.states.shape[1]

    def step_of(self, time_s: float) -> int:
        return int(round((time_s - self.t0_s) / self.dt_s))

    def index(self, agent_id: str) -> int:
        return self.ids.index(agent_id)

    def window(self, t0_s: float, t1_s: float) -> Tracks:
        """The steps from ``t0_s`` to ``t1_s`` (inside these tracks), of the agents present in them."""
        lo, hi = self.step_of(t0_s), self.step_of(t1_s)
        if lo < 0 or hi >= self.steps or hi < lo:
            raise ValueError(f"window [{t0_s}, {t1_s}] s is outside the tracks' [{self.t0_s}, "
                             f"{self.t0_s + (self.steps - 1) * self.dt_s}] s")
        valid = self.valid[:, lo: hi + 1]
        keep = np.flatnonzero(valid.any(axis=1))
        return Tracks(self.t0_s + lo * self.dt_s, self.dt_s, tuple(self.ids[a] for a in keep),
                      tuple(self.kinds[a] for a in keep), self.sizes[keep], self.states[keep, lo: hi + 1],
                      valid[keep])

    def boxes(self, step: int) -> np.ndarray:
        """Boxes (A, 5) at a step, NaN where an agent is absent."""
        b = np.concatenate([self.states[:, step, :3], self.sizes], axis=1)
        b[~self.valid[:, step]] = np.nan
        return b


def tracks_from_log(log: pd.DataFrame, t0_s: float, t1_s: float, dt_s: float, source: str = "<log>") -> Tracks:
    """Dense tracks of every agent present in [t0_s, t1_s] of a validated log sampled at ``dt_s``."""
    t = log["t"].to_numpy()
    in_window = (t > t0_s - dt_s / 2) & (t < t1_s + dt_s / 2)
    w = log[in_window]
    col_f = (w["t"].to_numpy() - t0_s) / dt_s
    col = np.rint(col_f).astype(int)
    if len(col) and np.abs(col_f - col).max() > 0.05:
        raise DataError(source, "t", f"log times on a {dt_s} s grid (resample the log at conversion)",
                        f"a time {w['t'].iloc[int(np.argmax(np.abs(col_f - col)))]:.4f} s off the grid")
    ids, row = np.unique(w["agent_id"].to_numpy(dtype=str), return_inverse=True)
    steps = int(round((t1_s - t0_s) / dt_s)) + 1
    states = np.zeros((len(ids), steps, 4))
    valid = np.zeros((len(ids), steps), dtype=bool)
    states[row, col] = w[["x", "y", "heading", "speed"]].to_numpy(dtype=float)
    valid[row, col] = True
    sizes = np.zeros((len(ids), 2))
    sizes[row] = w[["length", "width"]].to_numpy(dtype=float)
    kinds = np.empty(len(ids), dtype=object)
    kinds[row] = w["kind"].to_numpy(dtype=str)
    return Tracks(float(t0_s), float(dt_s), tuple(ids.tolist()), tuple(kinds.tolist()), sizes, states, valid)
