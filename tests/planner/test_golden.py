"""The planners and the vectorisation give what they gave before issue 11 made them fast
(``tests/planner/golden.py`` wrote the reference from the code before the change)."""

import numpy as np
import pytest

from planner.checkpoint import shipped_checkpoints
from planner.learned import LearnedPlanner
from tests.planner.golden import GOLDEN_FILE, LEARNED_VARIANT, golden_scenes, planner_outputs

FLOAT64_RTOL = 1e-12
"""Rule-based plans in float64: the same maths in another order may differ in the last bits only."""
FLOAT32_TOL = 1e-5
"""Learned outputs: float32 network on float32 inputs rounded from float64 ones, rolled out over 30
steps (absolute and relative: 8.66 m came out 1.1e-5 m apart on another machine's CPU)."""


@pytest.fixture(scope="module")
def golden():
    return dict(np.load(GOLDEN_FILE))


@pytest.fixture(scope="module")
def learned():
    return LearnedPlanner(shipped_checkpoints()[LEARNED_VARIANT])


@pytest.mark.parametrize("name", sorted(golden_scenes()))
def test_outputs_match_the_golden_file(name, golden, learned):
    scene = golden_scenes()[name]
    # Twice: the second plan reuses whatever the first one prepared.
    for _ in range(2):
        out = planner_outputs(scene, learned)
        for key, value in out.items():
            ref = golden[f"{name}/{key}"]
            assert value.shape == ref.shape, key
            if value.dtype.kind in "iubU":
                np.testing.assert_array_equal(value, ref, err_msg=key)
            elif value.dtype == np.float32 or key.startswith("learned"):
                np.testing.assert_allclose(value, ref, rtol=FLOAT32_TOL, atol=FLOAT32_TOL, err_msg=key)
            else:
                np.testing.assert_allclose(value, ref, rtol=FLOAT64_RTOL, atol=1e-12, err_msg=key)


def test_the_golden_file_covers_every_scene_and_output(golden):
    assert {k.split("/")[0] for k in golden} == set(golden_scenes())
    assert all(golden[f"{name}/pdm"].shape[0] == 15 for name in golden_scenes())
