import pytest

from eval.closed_loop_validation import PENALTY, closed_loop_figures


def row(success=False, collision=False, offroad=False, stuck=False, progress=1.0):
    return {"status": "ok", "success": success, "at_fault_collision": collision, "offroad": offroad,
            "stuck": stuck, "progress": progress}


def test_the_score_is_success_less_half_of_each_failure_and_errors_fail_everything():
    rows = [row(success=True), row(collision=True, progress=0.5), row(offroad=True, stuck=True, progress=0.2),
            {"status": "error"}]
    f = closed_loop_figures(rows)
    assert f["success"] == 0.25 and f["collision"] == 0.5 and f["offroad"] == 0.5 and f["stuck"] == 0.5
    assert f["progress"] == pytest.approx((1.0 + 0.5 + 0.2) / 4) and f["errors"] == 1.0
    assert f["score"] == pytest.approx(0.25 - PENALTY * 1.5)
