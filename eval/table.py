"""Plain-text tables for the terminal."""

from __future__ import annotations

from collections.abc import Sequence


def _cell(value) -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3f}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def format_rows(rows: Sequence[dict], columns: Sequence[str] | None = None) -> str:
    """Rows of dicts as an aligned table with a header line."""
    if not rows:
        return "(no rows)"
    columns = list(columns or rows[0].keys())
    cells = [[_cell(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]

    def line(values: list[str]) -> str:  # the first column left-aligned, the others right-aligned
        return "  ".join(v.rjust(w) if i else v.ljust(w) for i, (v, w) in enumerate(zip(values, widths, strict=True)))

    return "\n".join([line(columns), line(["-" * w for w in widths]), *(line(r) for r in cells)])


EPISODE_FIELDS = (
    "scenario_id", "planner", "traffic", "seed", "success", "progress", "collision", "at_fault_collision",
    "offroad", "stuck", "infeasible", "red_light", "wrong_way", "speeding", "comfortable", "comfort_exceeded",
    "max_accel_mps2", "max_jerk_mps3", "max_yaw_rate_radps", "max_curvature_1pm", "overspeed_max_mps", "risk_factor", "distance_m", "steps", "arrival_step", "handed_over", "kept_replayed",
    "vanished", "left_net", "release_pose_error_max_m", "release_overlaps", "emergency_brakes", "drift_5s_m",
    "planner_time_p50_ms", "planner_time_p95_ms", "wall_time_s", "sumo_version",
)


def format_episode(row: dict) -> str:
    """One episode's metrics as a two-column table."""
    return format_rows([{"metric": k, "value": _cell(row[k])} for k in EPISODE_FIELDS if k in row])
