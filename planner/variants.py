"""The planner variants of the paper's Table I, selected by name: which constraint labels train the
constraint head, and whether the head takes part in selection at all."""

from __future__ import annotations

from planner.labels import LabelKinds
from sumo_scenarios.errors import DataError

VARIANTS: dict[str, LabelKinds] = {
    # Reward only (TNT's scoring): the constraint head is not trained and c = 1 at inference.
    "baseline": LabelKinds(collision=False, offroad=False, stuck=False),
    "collision": LabelKinds(collision=True, offroad=False, stuck=False),
    "collision+offroad": LabelKinds(collision=True, offroad=True, stuck=False),
    "collision+offroad+stuck": LabelKinds(collision=True, offroad=True, stuck=True),
}
DEFAULT_VARIANT = "collision+offroad+stuck"


def label_kinds(variant: str) -> LabelKinds:
    """The constraint kinds of a variant; a DataError names the known ones."""
    try:
        return VARIANTS[variant]
    except KeyError:
        raise DataError(None, "variant", f"one of {', '.join(VARIANTS)}", repr(variant)) from None


def uses_constraint(variant: str) -> bool:
    """Whether the constraint head is trained and weighs selection (every variant but the baseline)."""
    return label_kinds(variant).any
