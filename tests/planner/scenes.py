"""Hand-built scenes for the learned planner's tests (no SUMO needed): the package's own synthetic
scenes on the straight road of ``sumo_scenarios.handmade``."""

from planner.synthetic import EGO_SIZE, constant_history, make_scene
from sumo_scenarios.handmade import LANE_WIDTH_M, SPEED_LIMIT_MPS, straight_roadmap

__all__ = ["EGO_SIZE", "LANE_WIDTH_M", "SPEED_LIMIT_MPS", "constant_history", "make_scene", "straight_roadmap"]
