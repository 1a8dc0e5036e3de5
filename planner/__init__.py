"""Planners: the scene they see, the plan they return, the rule-based baselines and the learned model.

No libsumo here: a planner can be trained and tested without SUMO.
"""
