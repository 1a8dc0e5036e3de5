"""Episode rows written by hand, so that the expected tables and differences follow from the test."""

from __future__ import annotations

from pathlib import Path

from eval.batch import episode_key
from eval.store import ResultsStore

OK_DEFAULTS = {
    "recording_id": "rec", "split": "test", "planner_name": "p", "checkpoint_sha256": "", "status": "ok",
    "error_type": "", "error": "", "variant": "", "steps": 80, "planner_time_p50_ms": 1.0,
    "planner_time_p95_ms": 2.0, "wall_time_s": 0.5, "sim_time_s": 8.0, "handed_over": 0, "sumo_collision_steps": 0,
    "sumo_version": "SUMO 1.28.0", "collision": False, "collisions": 0, "at_fault_collision": False,
    "at_fault_collisions": 0, "first_collision_step": -1, "offroad": False, "offroad_steps": 0, "stuck": False,
    "progress": 1.0, "success": True, "distance_m": 100.0, "risk_factor": 0.0, "conplan_version": "0.1.0",
    "git_hash": "",
}


def row(scenario: str, planner: str, traffic: str, seed: int, family: str = "fam", **metrics) -> dict:
    """An ok episode row with the given metrics (the others: a clean, successful episode)."""
    ids = {"key": episode_key(scenario, planner, traffic, seed), "scenario_id": scenario, "family": family,
           "planner": planner, "traffic": traffic, "seed": seed}
    return {**OK_DEFAULTS, **ids, **metrics}


def error_row(scenario: str, planner: str, traffic: str, seed: int, family: str = "fam") -> dict:
    ids = {"key": episode_key(scenario, planner, traffic, seed), "scenario_id": scenario, "family": family,
           "planner": planner, "traffic": traffic, "seed": seed, "recording_id": "rec", "split": "test"}
    return {**ids, "status": "error", "error_type": "EpisodeTimeout", "error": "ran past its limit"}


def write_results(directory: Path, rows: list[dict]) -> Path:
    store = ResultsStore(directory)
    for r in rows:
        store.write_episode(r)
    store.consolidate()
    return directory
