"""Hand-built logs on the tiny intersection's net, so that each bridge test's answer is obvious."""

from __future__ import annotations

import numpy as np
import pandas as pd

from sumo_scenarios.recording import RecordingMeta, Scenario, write_recording
from sumo_scenarios.roadmap import load_roadmap
from sumo_scenarios.route import match_lanes

DT_S = 0.1
CAR = {"kind": "car", "length": 4.5, "width": 1.8}


def straight_track(agent_id: str, x0_m: float, y_m: float, speed_mps: float, duration_s: float,
                   heading_rad: float = 0.0, **size) -> list[dict]:
    """Rows of an agent moving at constant speed along its heading from (x0_m, y_m)."""
    rows = []
    for f in range(int(round(duration_s / DT_S)) + 1):
        t = f * DT_S
        d = speed_mps * t
        rows.append({"frame": f, "t": round(t, 6), "agent_id": agent_id, **{**CAR, **size},
                     "x": x0_m + d * np.cos(heading_rad), "y": y_m + d * np.sin(heading_rad),
                     "heading": heading_rad, "speed": speed_mps})
    return rows


def make_recording(root, net, rows: list[dict], ego_id: str = "ego", start_s: float = 1.0,
                   end_s: float = 8.0, history_s: float = 1.0, signals: pd.DataFrame | None = None):
    """A recording of ``rows`` with one scenario for ``ego_id`` from ``start_s`` to ``end_s`` (and a
    signal log, if given)."""
    log = pd.DataFrame(rows)
    roadmap = load_roadmap(net)
    ego = log[log["agent_id"] == ego_id].sort_values("t")
    window = ego[(ego["t"] >= start_s - history_s - 1e-6) & (ego["t"] <= end_s + 1e-6)]
    lanes = match_lanes(roadmap, window[["x", "y"]].to_numpy(), window["heading"].to_numpy())
    final = window.iloc[-1]
    scenario = Scenario(f"hand/{ego_id}@{start_s:.1f}", "hand", ego_id, start_s, end_s, history_s,
                        (float(final["x"]), float(final["y"])), float(final["heading"]), lanes, "test")
    meta = RecordingMeta("hand", "handmade", "hand-built test log", "generated", 1 / DT_S,
                         net.name, "CC0 (generated)", "test")
    return write_recording(root, meta, log, net, [scenario], signals)
